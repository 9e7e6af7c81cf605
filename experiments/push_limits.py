"""The largest lateral push the robot absorbs on the beam: the physics' bounds and the sim's.
Feeds docs/physics-limits.md (the bounds, the capture ceilings per rung, the sim's cliffs).

    python experiments/push_limits.py [--episodes 20] [--policies mpc] [--bounds-only]

Bounds (printed first; ``husky_gym.control.push_limits``, which derives them): the pendulum,
friction and stepping bounds for vertical and tilted EDFs at the bias thrust (Fz 20 N) and at
Fz 40 N; roll torque, an ideal step and friction together on the 0.1 m and 0.08 m beams and
the 0.05 m line, for a landing right after the push, a quarter and half a period later; and
the most episodes any controller finishes per rung of the v1 pushes (``push_scale`` 1, 1.5,
2; Monte Carlo over 100,000 episodes), without and with ideal steps, at the bias thrust and at
the best constant thrust.

Sim: one push of 0.1 s at t = 3 s (random sign), the episode scored at 5 s, on the 0.1 m beam
(``HuskyNarrowPath-v1``) and the 0.05 m line (``HuskyLine-v0``), EDFs vertical and tilted
(``edf_tilt_deg``, outward positive), seeds 0 .. N-1, each impulse's success rate.
"""

from __future__ import annotations

import argparse
import warnings

import gymnasium as gym
import numpy as np

import husky_gym  # noqa: F401
from husky_gym.control.push_limits import (
    BIAS_FZ_N,
    bounds,
    capture_ceiling,
    episode_ceiling,
)
from husky_gym.envs import EPISODE_S, PUSHES
from husky_gym.evaluation import EnvSpec, evaluate, summarise

IMPULSES_NS = (0.6, 0.9, 1.2, 1.5, 1.8, 2.1, 2.4)
RUNGS = (1.0, 1.5, 2.0)  # push_scale of the v1 pushes (HuskyNarrowPathPush-v2's ladder)
PATHS = (("beam 0.1 m", "HuskyNarrowPath-v1", 0.1), ("line 0.05 m", "HuskyLine-v0", 0.05))
TILTS_DEG = (0.0, -15.0, 15.0)


def _share(width_m: float, push_scale: float, period_s: float, step: bool, best: bool) -> float:
    """The per-episode ceiling of one rung of the v1 pushes on a path, %."""
    return 100 * episode_ceiling(width_m / 2, push_scale, period_s, PUSHES, EPISODE_S, step,
                                 best)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--policies", nargs="+", default=["mpc"])
    parser.add_argument("--bounds-only", action="store_true", help="print the bounds, no sim")
    args = parser.parse_args()
    print("bounds at the bias thrust (Fz 20 N) and at Fz 40 N:")
    for tilt in TILTS_DEG:
        for fz in (BIAS_FZ_N, 40.0):
            b = bounds(tilt, fz, 0.05)
            print(f"  tilt {tilt:+5.1f} deg, Fz {fz:4.0f} N: roll torque "
                  f"{b['roll_torque_nm']:.2f} N m, pendulum J <= {b['pendulum_ns']:.2f} N s, "
                  f"friction F <= {b['friction_n']:.1f} N")
    for label, _, width in PATHS:
        step = bounds(0.0, BIAS_FZ_N, width / 2)["stepping_ns"]
        print(f"  stepping on the {label}: J <= {step:.2f} N s")
    period = gym.make("HuskyNarrowPathPush-v2").unwrapped.batch.pipeline.placement.table.period_s
    widths = (("beam 0.1 m", 0.1), ("beam 0.08 m", 0.08), ("line 0.05 m", 0.05))
    delays = np.array([0.0, period / 4, period / 2])
    for best, thrust in ((False, f"at the bias thrust ({BIAS_FZ_N:.0f} N)"),
                         (True, "at the best constant thrust")):
        print(f"\nroll torque, an ideal step and friction together, vertical EDFs {thrust}; "
              f"a landing every {period / 2:.2f} s: J <= ... N s")
        for label, width in widths:
            caps = capture_ceiling(width / 2, delays, best_thrust=best)
            alone = float(capture_ceiling(width / 2, np.array(0.0), False, best))
            print(f"  {label}: no step {alone:.2f}; a landing after "
                  + ", ".join(f"{t:.3f} s {c:.2f}" for t, c in zip(delays, caps)))
        print("  most episodes any controller finishes per rung of the v1 pushes "
              "(push_scale), no step / ideal steps:")
        for label, width in widths:
            cells = ", ".join(f"x{k:g} {_share(width, k, period, False, best):.0f}"
                              f" / {_share(width, k, period, True, best):.0f} %" for k in RUNGS)
            print(f"    {label}: {cells}")
    if args.bounds_only:
        return
    seeds = list(range(args.episodes))
    print(f"\nsim: one 0.1 s push at 3 s, success at 5 s, {args.episodes} seeds per cell")
    print(f"{'path':<12} {'tilt':>6} {'policy':<8} "
          + " ".join(f"{j:>5.1f}" for j in IMPULSES_NS) + "  (N s)")
    for label, env_id, _ in PATHS:
        for tilt in TILTS_DEG:
            for name in args.policies:
                rates = []
                for j in IMPULSES_NS:
                    f = j / 0.1
                    spec = EnvSpec(env_id, {"push_magnitude": (f, f),
                                            "push_duration": (0.1, 0.1),
                                            "push_interval": (3.0, 3.0), "edf_tilt_deg": tilt,
                                            "max_episode_steps": 500})
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        row = summarise(evaluate([name], [spec], seeds, progress=False))[0]
                    rates.append(row["success_rate"])
                print(f"{label:<12} {tilt:>+6.1f} {name:<8} "
                      + " ".join(f"{100 * r:>4.0f}%" for r in rates), flush=True)


if __name__ == "__main__":
    main()
