"""PPO's training speed on the old path (SB3's DummyVecEnv of one env) and on the native vector env.

    python benchmarks/train_speed.py [--env HuskyNarrowPathPush-v2] [--steps 12288]
        [--robots 16 64] [--sim-threads 1 2] [--repeats 1]

The env's PPO recipe (hyperparams/ppo.yml, with its env kwargs) for each way, rollouts of 2048
steps in all of them (n_steps = 2048 / robots), one torch thread, after a warm-up rollout;
env steps/s and the ratio to the old path, measured in the same run. The native vector env
once per number of MuJoCo threads (``--sim-threads``); with ``--repeats`` the ways take turns
and each figure is a median.
"""

from __future__ import annotations

import argparse
import statistics

import torch
from timing import learn_rate

from husky_gym.training import hyperparams as hp
from husky_gym.training.sb3 import make_envs as _make_envs


def fps(env_id: str, vec_env: str, robots: int, steps: int, sim_threads: int = 1) -> float:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    params = hp.load("ppo", env_id)
    kwargs = {**params.algo_kwargs, "n_steps": max(2048 // robots, 16)}
    env = _make_envs(env_id, vec_env, robots, params.env_kwargs, 0, sim_threads)
    if params.normalize is not None:
        env = VecNormalize(env, **params.normalize)
    model = PPO(params.policy, env, seed=0, policy_kwargs=params.policy_kwargs or None, **kwargs)
    rate = learn_rate(model, 2048, steps)
    env.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="HuskyNarrowPathPush-v2")
    parser.add_argument("--steps", type=int, default=12_288)
    parser.add_argument("--robots", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--sim-threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(1)
    ways = [("dummy", 1, 1)] + [("native", n, t) for n in args.robots for t in args.sim_threads]
    rates: dict[tuple[str, int, int], list[float]] = {way: [] for way in ways}
    for _ in range(args.repeats):
        for way in ways:
            vec_env, n, threads = way
            rates[way].append(fps(args.env, vec_env, n, args.steps, threads))
    old = statistics.median(rates[ways[0]])
    print(f"{args.env}: dummy, 1 env: {old:.0f} env steps/s")
    for way in ways[1:]:
        _, n, threads = way
        rate = statistics.median(rates[way])
        print(f"{args.env}: native, {n} robots, {threads} MuJoCo thread(s): {rate:.0f} env "
              f"steps/s ({rate / old:.1f} x)")


if __name__ == "__main__":
    main()
