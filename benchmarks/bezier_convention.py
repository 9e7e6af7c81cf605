"""The gaits' swing curves: the suite's smooth 8-point curves against the thesis' 5-point ones.

    python benchmarks/bezier_convention.py [--seconds 10]

For the trot on flat ground (``HuskyWalk-v1``, roll PID base, zero action, seed 0) under each
``gait_curve``: the sweep (max - min over the steady cycles, after the first second) of the
hip-sagittal (HS) and knee joints, measured and commanded, averaged over the legs; the feet's
highest lift above their stance height; and the distance walked in ``--seconds``. The thesis'
Simscape runs show sweeps of about 10 deg (HS) and 16 deg (knee).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import husky_gym  # noqa: F401


def measure(curve: str, seconds: float) -> dict[str, float]:
    env = gym.make("HuskyWalk-v1", gait_curve=curve, base_thrust="pid",
                   max_episode_steps=int(seconds * 100))
    env.reset(seed=0)
    batch = env.unwrapped.batch
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    q, cmd, feet = [], [], []
    for k in range(int(seconds * 100)):
        _, _, terminated, truncated, info = env.step(zero)
        if terminated:
            raise RuntimeError(f"{curve}: the walk ended early ({info['failure']})")
        if k >= 100:
            q.append(batch.measured.sim.joint_positions[0].copy())
            cmd.append(batch.pipeline.command[0].copy())
            feet.append(batch.measured.sim.foot_positions[0, :, 2].copy())
    q, cmd, feet = np.degrees(np.array(q)), np.degrees(np.array(cmd)), np.array(feet)
    sweep = q.max(axis=0) - q.min(axis=0)
    sweep_cmd = cmd.max(axis=0) - cmd.min(axis=0)
    lift = (feet - feet.min(axis=0)).max(axis=0)
    return {"HS": sweep[1::3].mean(), "knee": sweep[2::3].mean(),
            "HS cmd": sweep_cmd[1::3].mean(), "knee cmd": sweep_cmd[2::3].mean(),
            "lift mm": 1000 * lift.mean(), "walked m": float(info["x_position"])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    print(f"{'curve':<8} {'HS deg':>7} {'knee deg':>9} {'HS cmd':>7} {'knee cmd':>9} "
          f"{'lift mm':>8} {'walked m':>9}")
    for curve in ("smooth", "thesis"):
        r = measure(curve, args.seconds)
        print(f"{curve:<8} {r['HS']:>7.1f} {r['knee']:>9.1f} {r['HS cmd']:>7.1f} "
              f"{r['knee cmd']:>9.1f} {r['lift mm']:>8.1f} {r['walked m']:>9.2f}")
    print("thesis (Simscape): HS ~10 deg, knee ~16 deg")


if __name__ == "__main__":
    main()
