"""Time per call of the batched leg pipeline's step for N robots, against the single-robot one.

    python benchmarks/pipeline_batch.py [--gait narrow_trot] [--calls 1000] [--repeats 5]

Prints the median over repeats of the mean microseconds per ``LegPipeline.step`` call (and per
robot) for N = 1, 16, 64, 256 in the steady gait, with small random residuals and path
measurements, and the same for the single-robot ``step_unchecked`` of the pipeline before
batching (commit 8c5813c, loaded from git into a temporary package; skipped where git or the
commit is missing).
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from husky_gym.locomotion.gaits import GAITS, gait
from husky_gym.locomotion.pipeline import LegPipeline
from husky_gym.robot.params import RobotParams

ROOT = Path(__file__).resolve().parents[1]
BASELINE_COMMIT = "8c5813c"
MODULES = ("scheduler", "kinematics", "limits", "pipeline")
DT = 0.01
WARMUP_CALLS = 300  # past the start half step and the move onto the centre line: steady gait


def per_call_us(fn, calls: int, repeats: int) -> float:
    for _ in range(WARMUP_CALLS):
        fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(samples)


def baseline_pipeline(commit: str):
    """The LegPipeline class of ``commit``, or None when git cannot provide it."""
    folder = Path(tempfile.mkdtemp(prefix="pipeline_baseline_"))
    package = folder / "baseline_locomotion"
    package.mkdir()
    (package / "__init__.py").write_text("")
    for name in MODULES:
        try:
            source = subprocess.run(
                ["git", "show", f"{commit}:husky_gym/locomotion/{name}.py"], cwd=ROOT,
                capture_output=True, text=True, check=True).stdout
        except (OSError, subprocess.CalledProcessError):
            return None
        for other in MODULES:
            source = source.replace(f"husky_gym.locomotion.{other}", f"baseline_locomotion.{other}")
        (package / f"{name}.py").write_text(source)
    sys.path.insert(0, str(folder))
    return importlib.import_module("baseline_locomotion.pipeline").LegPipeline


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--gait", default="narrow_trot", choices=sorted(GAITS))
    parser.add_argument("--calls", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    robot, table = RobotParams(), gait(args.gait)
    seconds = 1e6  # the schedule never ends while timing
    rng = np.random.default_rng(0)
    print(f"gait {args.gait}; median of {args.repeats} repeats of {args.calls} calls")
    print(f"{'call':<34} {'N':>4} {'us/call':>9} {'us/robot':>9}")
    for n in (1, 16, 64, 256):
        pipeline = LegPipeline(table, robot, DT, seconds, n=n)
        pipeline.reset()
        residual = rng.uniform(-0.02, 0.02, (n, 4, 3))
        offset, heading = rng.normal(0.0, 0.01, n), rng.normal(0.0, 0.02, n)
        rate = np.ones(n)
        us = per_call_us(lambda p=pipeline, r=residual, o=offset, h=heading, s=rate:
                         p.step(r, o, h, s), args.calls, args.repeats)
        print(f"{'LegPipeline.step':<34} {n:>4} {us:>9.1f} {us / n:>9.2f}")
    residual = rng.uniform(-0.02, 0.02, (4, 3))
    old = baseline_pipeline(BASELINE_COMMIT)
    if old is None:
        print(f"single-robot step_unchecked of {BASELINE_COMMIT}: not available (git)")
        return
    pipeline = old(table, robot, DT, seconds)
    pipeline.reset()
    us = per_call_us(lambda: pipeline.step_unchecked(residual, 0.005, 0.01, 1.0), args.calls,
                     args.repeats)
    print(f"{f'step_unchecked ({BASELINE_COMMIT}, 1 robot)':<34} {1:>4} {us:>9.1f} {us:>9.2f}")


if __name__ == "__main__":
    main()
