"""PPO's training speed on the old path (SB3's DummyVecEnv of one env) and on the native vector env.

    python benchmarks/train_speed.py [--env HuskyNarrowPathPush-v2] [--steps 12288]
        [--robots 16 64]

The env's PPO recipe (hyperparams/ppo.yml, with its env kwargs) for each way, rollouts of 2048
steps in all of them (n_steps = 2048 / robots), one torch thread, after a warm-up rollout;
env steps/s and the ratio to the old path, measured in the same run.
"""

from __future__ import annotations

import argparse
import time

import torch

from husky_gym.training import hyperparams as hp
from husky_gym.training.trainer import _make_envs


def fps(env_id: str, vec_env: str, robots: int, steps: int) -> float:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    params = hp.load("ppo", env_id)
    kwargs = {**params.algo_kwargs, "n_steps": max(2048 // robots, 16)}
    env = _make_envs(env_id, vec_env, robots, params.env_kwargs, 0)
    if params.normalize is not None:
        env = VecNormalize(env, **params.normalize)
    model = PPO(params.policy, env, seed=0, policy_kwargs=params.policy_kwargs or None, **kwargs)
    model.learn(2048)
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="HuskyNarrowPathPush-v2")
    parser.add_argument("--steps", type=int, default=12_288)
    parser.add_argument("--robots", type=int, nargs="+", default=[16, 64])
    args = parser.parse_args()
    torch.set_num_threads(1)
    old = fps(args.env, "dummy", 1, args.steps)
    print(f"{args.env}: dummy, 1 env: {old:.0f} env steps/s")
    for n in args.robots:
        rate = fps(args.env, "native", n, args.steps)
        print(f"{args.env}: native, {n} robots: {rate:.0f} env steps/s ({rate / old:.1f} x)")


if __name__ == "__main__":
    main()
