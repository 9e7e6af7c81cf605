"""Env steps per second of the batched Husky envs against the physics limit, and Ant-v5 beside.

    python benchmarks/env_step_rate.py [--robots 1 16 64 256] [--steps 20000] [--repeats 3]
        [--ids HuskyNarrowPath-v1] [--bases none]

For each id (HuskyNarrowPath-v1, HuskyNarrowPathPush-v2), base thrust (none, mpc) and number of
robots N: aggregate env steps/s (N robots x steps / wall time; N = 1 is ``gym.make``, N > 1
``gym.make_vec``'s native vector env), with one and two MuJoCo threads, random actions, the
median of ``--repeats``. ratio = N x frame_skip x (single-threaded bare ``mj_step`` time,
measured in the same run) / (batched step time): 1.0 means no overhead beyond the physics, above
1 needs the threads. Resident memory per robot, measured first: the process's growth when a
vector env of 256 robots is made and stepped beside one of 16 (imports and shared state already
paid), / 256.
Gymnasium's Ant-v5, single and in its SyncVectorEnv of 16, in the same run.
"""

from __future__ import annotations

import argparse
import resource

import gymnasium as gym
from timing import ant_model, env_steps_per_second, mj_steps_per_second

import husky_gym  # noqa: F401
from husky_gym.robot.model import build_model
from husky_gym.robot.params import RobotParams, SceneParams

ENVS = ("HuskyNarrowPath-v1", "HuskyNarrowPathPush-v2")


def _rss_mb() -> float:
    """Current resident set size (Linux /proc), else the peak."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, nargs="+", default=[1, 16, 64, 256])
    parser.add_argument("--steps", type=int, default=20_000, help="robot steps per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--ids", nargs="+", default=list(ENVS), help="env ids to time")
    parser.add_argument("--bases", nargs="+", default=["none", "mpc"],
                        help="base thrust controllers to time")
    args = parser.parse_args()

    # First, while no env has been made and closed: memory they freed would be reused and
    # hide the growth.
    small = gym.make_vec(ENVS[0], num_envs=16, vectorization_mode="vector_entry_point")
    env_steps_per_second(small, 16, 20, 1)
    before = _rss_mb()
    large = gym.make_vec(ENVS[0], num_envs=256, vectorization_mode="vector_entry_point")
    env_steps_per_second(large, 256, 20, 1)
    print(f"resident memory per robot ({ENVS[0]}): {(_rss_mb() - before) / 256:.2f} MB")
    small.close()
    large.close()
    beam = build_model(RobotParams(), SceneParams(name="beam"))
    mj_s = 1.0 / mj_steps_per_second(beam)
    print(f"bare mj_step, beam model, one thread: {mj_s * 1e6:.1f} us")
    print(f"{'env':<24} {'base':<5} {'N':>4} {'threads':>7} {'steps/s':>9} {'ratio':>6}")
    for env_id in args.ids:
        for base in args.bases:
            for n in args.robots:
                for threads in (args.threads if n > 1 else [1]):
                    if n == 1:
                        env = gym.make(env_id, base_thrust=base)
                    else:
                        env = gym.make_vec(env_id, num_envs=n, base_thrust=base,
                                           vectorization_mode="vector_entry_point",
                                           threads=threads)
                    frame_skip = env.unwrapped.config.frame_skip
                    rate = env_steps_per_second(env, n, max(args.steps // n, 20), args.repeats)
                    ratio = rate * frame_skip * mj_s
                    print(f"{env_id:<24} {base:<5} {n:>4} {threads:>7} {rate:>9.0f} "
                          f"{ratio:>6.2f}", flush=True)
                    env.close()
    ant_s = 1.0 / mj_steps_per_second(ant_model())
    ant = gym.make("Ant-v5")
    rate = env_steps_per_second(ant, 1, args.steps, args.repeats)
    print(f"{'Ant-v5':<24} {'-':<5} {1:>4} {1:>7} {rate:>9.0f} {rate * 5 * ant_s:>6.2f}")
    ants = gym.vector.SyncVectorEnv([lambda: gym.make("Ant-v5") for _ in range(16)])
    rate = env_steps_per_second(ants, 16, args.steps // 16, args.repeats)
    print(f"{'Ant-v5 SyncVectorEnv':<24} {'-':<5} {16:>4} {1:>7} {rate:>9.0f} "
          f"{rate * 5 * ant_s:>6.2f}")


if __name__ == "__main__":
    main()
