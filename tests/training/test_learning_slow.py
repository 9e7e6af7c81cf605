"""Learning, not just running: PPO must beat the open-loop gait. Slow: run with -m slow."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401
from husky_gym import policies
from husky_gym.training.driver import TrainArgs, train

BUDGET_STEPS = 60_000  # about 3-4 minutes on 2 cores


def mean_return(env: gym.Env, policy, seeds: range) -> float:
    returns = []
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        policy.reset(seed)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy.act(obs, info))
            total += reward
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


@pytest.mark.slow
def test_ppo_beats_open_loop_on_flat_ground(tmp_path) -> None:
    run = train(TrainArgs(env="HuskyWalk-v0", algo="ppo", timesteps=BUDGET_STEPS,
                          run_dir=str(tmp_path), eval_freq=20_000, eval_episodes=3,
                          checkpoint_freq=BUDGET_STEPS, progress_bar=False, verbose=0))
    env = gym.make("HuskyWalk-v0")
    seeds = range(100, 105)
    agent = mean_return(env, policies.make(str(run / "model.zip"), env), seeds)
    open_loop = mean_return(env, policies.make("open-loop", env), seeds)
    print(f"PPO {BUDGET_STEPS} steps: mean return {agent:.1f}; open-loop {open_loop:.1f}")
    assert agent > open_loop
