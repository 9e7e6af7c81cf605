"""Time per control tick of the gait pipeline: scheduler + IK for all four legs + rate limit.

    python benchmarks/gait_tick.py [--ticks 5000] [--repeats 7]

Prints the median over repeats of the mean microseconds per tick, for each gait, and the parts.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from husky_gym.locomotion.gaits import GAITS, gait
from husky_gym.locomotion.pipeline import LegPipeline, leg_kinematics, neutral_stance
from husky_gym.locomotion.scheduler import GaitScheduler
from husky_gym.robot.params import RobotParams


def per_tick_us(fn, ticks: int, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(ticks):
            fn()
        samples.append((time.perf_counter() - start) / ticks * 1e6)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ticks", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    robot = RobotParams()
    dt = 0.01
    seconds = args.ticks * dt * (args.repeats + 1)
    kin = leg_kinematics(robot)
    targets = np.tile([0.0, 0.0, -robot.leg.stance_depth_m], (4, 1))
    print(f"{'gait':<12} {'pipeline us':>11} {'scheduler us':>12} {'IK us':>7}")
    for name in GAITS:
        table = gait(name)
        pipeline = LegPipeline(table, robot, dt, seconds)
        scheduler = GaitScheduler(table, neutral_stance(robot), 10 ** 6)
        full = per_tick_us(pipeline.step, args.ticks, args.repeats)
        sched = per_tick_us(lambda s=scheduler: s.step(dt), args.ticks, args.repeats)
        ik = per_tick_us(lambda: kin.inverse(targets), args.ticks, args.repeats)
        print(f"{name:<12} {full:>11.1f} {sched:>12.1f} {ik:>7.1f}")


if __name__ == "__main__":
    main()
