"""The narrow-path ladder: beam width and push size in rungs, each baseline and agent per rung.
Feeds docs/results/index.md#the-narrow-path-ladder and docs/environments/HuskyLine-v0.md.

    python experiments/task_ladder.py [--episodes 20] [--workers 2]
        [--policies pid mpc ppo-narrowpath-push-v2]

Rungs: ``HuskyNarrowPath-v1`` (0.1 m beam), ``HuskyLine-v0`` (0.05 m path), and
``HuskyNarrowPathPush-v2`` with ``push_scale`` 1, 1.5 and 2 (the v1 impulse of 0.8-1.2 N s
times the scale). Each cell runs evaluate.py's episodes (seeds 0 .. N-1, an agent on its
training kwargs, domain randomisation off): success with its 95 % interval, mean RMS roll,
mean speed and the failures.
"""

from __future__ import annotations

import argparse
import warnings

import husky_gym  # noqa: F401
from husky_gym.evaluation import EnvSpec, evaluate, summarise

NOMINAL = {"friction_range": (1.0, 1.0), "trunk_mass_range": (1.0, 1.0),
           "thrust_gain_range": (1.0, 1.0), "beam_width_range": (1.0, 1.0)}
RUNGS = (("beam 0.1 m", "HuskyNarrowPath-v1", {}),
         ("line 0.05 m", "HuskyLine-v0", {}),
         ("pushes x1", "HuskyNarrowPathPush-v2", {"push_scale": 1.0}),
         ("pushes x1.5", "HuskyNarrowPathPush-v2", {"push_scale": 1.5}),
         ("pushes x2", "HuskyNarrowPathPush-v2", {"push_scale": 2.0}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--policies", nargs="+", default=["pid", "mpc", "ppo-narrowpath-push-v2"])
    args = parser.parse_args()
    seeds = list(range(args.episodes))
    print(f"{args.episodes} seeded episodes of 10 s per cell, domain randomisation off")
    print(f"{'rung':<12} {'policy':<24} {'success (95 % CI)':>18} {'RMS roll':>9} "
          f"{'speed':>10}  failures")
    for label, env_id, kwargs in RUNGS:
        spec = EnvSpec(env_id, {**NOMINAL, **kwargs})
        with warnings.catch_warnings():  # an agent on a rung it was not trained on
            warnings.simplefilter("ignore")
            rows = summarise(evaluate(args.policies, [spec], seeds, args.workers,
                                      progress=False))
        for r in rows:
            ci = f"{100 * r['success_rate']:.0f} % ({100 * r['success_low']:.0f}-" \
                 f"{100 * r['success_high']:.0f})"
            print(f"{label:<12} {r['policy']:<24} {ci:>18} {r['rms_roll_deg']:>6.3f}deg "
                  f"{r['mean_speed_mps']:>6.3f}m/s  {r['failures'] or '-'}", flush=True)


if __name__ == "__main__":
    main()
