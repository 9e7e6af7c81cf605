"""The linear MPC on the thrusters against the roll PID, on the same seeded episodes.
Feeds docs/results/index.md#mpc-against-the-roll-pid and docs/results/tuning.md#thrust-mpc.

    python experiments/mpc_vs_pid.py [--episodes 20] [--seed 0] [--envs ID ...]

Runs seeds seed .. seed+N-1 of each policy on HuskyNarrowPath-v1, HuskyNarrowPathPush-v2 and -v0
(env + policy interface only) and prints, per env and policy: success rate (full 10 s),
median episode length, RMS trunk roll (median and mean over episodes of each episode's RMS,
and pooled over all steps), max |roll| (median over episodes and worst), median distance,
mean control time per step (the policy's ``act``, wall clock) and, for the MPC, the solves
that fell back to the bias thrust.
"""

from __future__ import annotations

import argparse
import collections
import statistics
import time

import gymnasium as gym
import numpy as np

import husky_gym  # noqa: F401
from husky_gym import policies
from husky_gym.policies.mpc import MPCPolicy

ENVS = ("HuskyNarrowPath-v1", "HuskyNarrowPathPush-v2", "HuskyNarrowPathPush-v0")


def episode(env: gym.Env, policy, seed: int) -> dict:
    obs, info = env.reset(seed=seed)
    policy.reset(seed)
    x0, rolls, steps, control_s = info["x_position"], [], 0, 0.0
    while True:
        start = time.perf_counter()
        action = policy.act(obs, info)
        control_s += time.perf_counter() - start
        obs, _, terminated, truncated, info = env.step(action)
        rolls.append(info["roll"])
        steps += 1
        if terminated or truncated:
            break
    rolls = np.asarray(rolls)
    return {"steps": steps, "success": not terminated, "failure": info.get("failure"),
            "rolls": rolls, "rms_roll_deg": float(np.degrees(np.sqrt(np.mean(rolls**2)))),
            "max_roll_deg": float(np.degrees(np.abs(rolls).max())),
            "distance_m": info["x_position"] - x0, "control_us": 1e6 * control_s / steps,
            "fallbacks": getattr(policy, "episode_fallbacks", 0)}


def summary(runs: list[dict]) -> dict:
    rolls = np.concatenate([r["rolls"] for r in runs])
    return {
        "success": float(np.mean([r["success"] for r in runs])),
        "steps": statistics.median(r["steps"] for r in runs),
        "rms_roll_deg": statistics.median(r["rms_roll_deg"] for r in runs),
        "rms_roll_mean_deg": statistics.fmean(r["rms_roll_deg"] for r in runs),
        "rms_roll_pooled_deg": float(np.degrees(np.sqrt(np.mean(rolls**2)))),
        "max_roll_deg": statistics.median(r["max_roll_deg"] for r in runs),
        "worst_roll_deg": max(r["max_roll_deg"] for r in runs),
        "distance_m": statistics.median(r["distance_m"] for r in runs),
        "control_us": float(np.mean([r["control_us"] for r in runs])),
        "fallbacks": sum(r["fallbacks"] for r in runs),
        "failures": dict(collections.Counter(r["failure"] for r in runs if r["failure"])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", nargs="+", default=list(ENVS))
    args = parser.parse_args()
    seeds = range(args.seed, args.seed + args.episodes)
    makers = {"pid": lambda env: policies.make("pid", env), "mpc": MPCPolicy}
    print(f"seeds {seeds.start}..{seeds.stop - 1}")
    print(f"{'env':<24} {'policy':<6} {'success':>7} {'steps':>6} {'RMS roll':>9} "
          f"{'mean':>7} {'pooled':>7} {'max roll':>9} {'worst':>6} {'distance':>8} {'ctrl us':>8} "
          f"{'fallbk':>6}  failures")
    for env_id in args.envs:
        env = gym.make(env_id)
        for name, make in makers.items():
            policy = make(env)
            s = summary([episode(env, policy, seed) for seed in seeds])
            print(f"{env_id:<24} {name:<6} {s['success']:>7.0%} {s['steps']:>6.0f} "
                  f"{s['rms_roll_deg']:>8.3f}d {s['rms_roll_mean_deg']:>6.3f}d "
                  f"{s['rms_roll_pooled_deg']:>6.3f}d "
                  f"{s['max_roll_deg']:>8.2f}d {s['worst_roll_deg']:>5.1f}d "
                  f"{s['distance_m']:>7.2f}m {s['control_us']:>8.0f} "
                  f"{s['fallbacks'] if name == 'mpc' else '-':>6}  {s['failures']}", flush=True)
        env.close()


if __name__ == "__main__":
    main()
