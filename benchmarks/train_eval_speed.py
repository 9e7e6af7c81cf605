"""PPO training fps on a Husky env against PPO on Ant-v5 in the same run, and evaluate.py's
wall time with 1 and 2 workers.

    python benchmarks/train_eval_speed.py [--steps 10000] [--episodes 20] [--agent RUN]
    python benchmarks/train_eval_speed.py --threads-only [--steps 10000]

Training uses each env's hyperparameters (ours from hyperparams/ppo.yml; Ant with the same
PPO settings), one env, CPU, one torch thread (train.py's default). The evaluation runs
open-loop, pid, mpc (and --agent if given) on the same seeds. ``--threads-only`` measures
PPO's fps on HuskyNarrowPath-v1 with 1 torch thread and with torch's default (one per core),
each alone and beside a CPU-bound process (a busy loop on one core).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import gymnasium as gym
from timing import learn_rate, seconds

import husky_gym  # noqa: F401
from husky_gym.training import hyperparams as hp

ROOT = Path(__file__).resolve().parents[1]


def ppo_fps(env_id: str, steps: int) -> float:
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    params = hp.load("ppo", "HuskyNarrowPath-v1")
    kwargs = params.env_kwargs if env_id.startswith("Husky") else {}
    env = VecNormalize(make_vec_env(env_id, n_envs=1, seed=0, env_kwargs=kwargs))
    model = PPO(params.policy, env, seed=0, device="cpu", verbose=0,
                policy_kwargs=params.policy_kwargs, **params.algo_kwargs)
    return learn_rate(model, params.algo_kwargs["n_steps"], steps)


def threads_table(steps: int) -> None:
    import torch

    default = os.cpu_count() or 1
    for busy in (False, True):
        hog = (subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy else None)
        try:
            for threads in (1, default):
                torch.set_num_threads(threads)
                fps = ppo_fps("HuskyNarrowPath-v1", steps)
                print(f"PPO fps, {threads} torch thread(s), "
                      f"{'beside a busy process' if busy else 'alone'}: {fps:.0f}", flush=True)
        finally:
            if hog is not None:
                hog.kill()
                hog.wait()


def eval_wall_s(policies: list[str], episodes: int, workers: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, str(ROOT / "evaluate.py"), "--policies", *policies,
                   "--envs", "HuskyNarrowPath-v1", "--episodes", str(episodes),
                   "--workers", str(workers), "--out", out, "--no-plots", "--no-progress-bar"]
        return seconds(lambda: subprocess.run(command, check=True, capture_output=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--agent", default=None, help="a run folder to evaluate as well")
    parser.add_argument("--threads-only", action="store_true",
                        help="only the torch-threads comparison")
    args = parser.parse_args()
    if args.threads_only:
        threads_table(args.steps)
        return
    import torch

    torch.set_num_threads(1)
    assert "Ant-v5" in gym.registry
    ours = ppo_fps("HuskyNarrowPath-v1", args.steps)
    ant = ppo_fps("Ant-v5", args.steps)
    print(f"PPO fps: HuskyNarrowPath-v1 {ours:.0f}, Ant-v5 {ant:.0f}, ratio {ours / ant:.2f}")
    policies = ["open-loop", "pid", "mpc"] + ([args.agent] if args.agent else [])
    for workers in (1, 2):
        wall = eval_wall_s(policies, args.episodes, workers)
        print(f"evaluate.py {args.episodes} episodes x {len(policies)} policies, "
              f"{workers} worker(s): {wall:.1f} s")


if __name__ == "__main__":
    main()
