"""Seeded episodes of the baselines on every registered id: how long each survives.
Feeds docs/results/index.md#baselines.

    python experiments/baseline_episodes.py [--episodes 10]

Prints, per id and policy: success rate (full 10 s), median episode length, median RMS roll,
median distance, and the failure reasons seen. The same seeds serve every policy.
"""

from __future__ import annotations

import argparse
import collections
import statistics

import gymnasium as gym
import numpy as np

import husky_gym  # noqa: F401
from husky_gym import policies
from husky_gym.envs import ENV_IDS


def episode(env: gym.Env, policy, seed: int) -> dict:
    obs, info = env.reset(seed=seed)
    policy.reset(seed)
    x0, rolls, steps = info["x_position"], [], 0
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        rolls.append(info["roll"])
        steps += 1
        if terminated or truncated:
            break
    return {"steps": steps, "success": not terminated, "failure": info.get("failure"),
            "rms_roll_deg": float(np.degrees(np.sqrt(np.mean(np.square(rolls))))),
            "distance_m": info["x_position"] - x0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    print(f"{'env':<24} {'policy':<10} {'success':>7} {'steps':>6} {'RMS roll':>9} "
          f"{'distance':>9}  failures")
    for env_id in sorted(ENV_IDS):
        env = gym.make(env_id)
        for name in policies.BASELINES:
            policy = policies.make(name, env)
            runs = [episode(env, policy, seed) for seed in range(args.episodes)]
            failures = collections.Counter(r["failure"] for r in runs if r["failure"])
            print(f"{env_id:<24} {name:<10} {np.mean([r['success'] for r in runs]):>7.0%} "
                  f"{statistics.median(r['steps'] for r in runs):>6.0f} "
                  f"{statistics.median(r['rms_roll_deg'] for r in runs):>8.2f}d "
                  f"{statistics.median(r['distance_m'] for r in runs):>8.2f}m  "
                  f"{dict(failures)}")


if __name__ == "__main__":
    main()
