"""Baselines behind the one policy interface."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401
from husky_gym import policies


def run_episode(env: gym.Env, policy, seed: int) -> tuple[int, dict]:
    obs, info = env.reset(seed=seed)
    policy.reset(seed)
    steps = 0
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        steps += 1
        if terminated or truncated:
            return steps, info


@pytest.mark.parametrize("seed", range(5))
def test_pid_survives_the_narrow_path(seed: int) -> None:
    env = gym.make("HuskyNarrowPath-v0")
    steps, info = run_episode(env, policies.make("pid", env), seed)
    assert steps == 1000 and info["failure"] is None


def test_open_loop_falls_off_the_narrow_path() -> None:
    env = gym.make("HuskyNarrowPath-v0")
    steps, info = run_episode(env, policies.make("open-loop", env), seed=0)
    assert steps < 1000 and info["failure"] in ("roll_limit", "trunk_low", "left_beam",
                                                "trunk_contact")


# The MPC's thrust matches up to OSQP's tolerance and the action's float32 rounding.
@pytest.mark.parametrize(("name", "env_id", "steps", "atol"),
                         [("pid", "HuskyNarrowPath-v0", 50, 1e-6),
                          ("mpc", "HuskyNarrowPathPush-v1", 300, 2e-3)])
def test_policy_equals_the_env_s_own_base_thrust(name: str, env_id: str, steps: int,
                                                 atol: float) -> None:
    a = gym.make(env_id, action_mode="wrench", reset_noise_scale=0.0)
    b = gym.make(env_id, action_mode="wrench", reset_noise_scale=0.0, base_thrust=name)
    policy = policies.make(name, a)
    obs_a, info_a = a.reset(seed=0)
    b.reset(seed=0)
    policy.reset(0)
    for _ in range(steps):
        obs_a, _, terminated, _, info_a = a.step(policy.act(obs_a, info_a))
        _, _, _, _, info_b = b.step(np.zeros(3, dtype=np.float32))
        assert not terminated
        np.testing.assert_allclose(info_a["thrust_command"], info_b["thrust_command"],
                                   atol=atol)
    if name == "mpc":
        assert b.unwrapped.mpc.episode_fallbacks == 0


def test_policies_act_inside_the_action_space() -> None:
    plain = gym.make("HuskyNarrowPathPush-v1")
    with_speed = gym.make("HuskyNarrowPathPush-v1", speed_action=True)
    for name in policies.BASELINES:
        env = with_speed if name.endswith("+erg") else plain
        if name in policies.BASELINE_ENV_KWARGS:  # a baseline that needs its own env
            env = gym.make("HuskyNarrowPathPush-v1", **policies.BASELINE_ENV_KWARGS[name])
        policy = policies.make(name, env)
        obs, info = env.reset(seed=0)
        for _ in range(20):
            action = policy.act(obs, info)
            assert env.action_space.contains(action)
            obs, _, _, _, info = env.step(action)


def test_unknown_policy_and_unfit_env_fail_clearly() -> None:
    env = gym.make("HuskyWalk-v0")
    with pytest.raises(ValueError, match="unknown policy"):
        policies.make("rocket", env)
    with pytest.raises(ValueError, match="action_mode"):
        policies.make("pid", gym.make("HuskyWalk-v0", action_mode="residual"))
    with pytest.raises(ValueError, match="base_thrust"):
        policies.make("pid", gym.make("HuskyWalk-v0", base_thrust="pid"))
