"""Wall time of the batched allocation and cone metrics for N robots against N calls of one.

    python benchmarks/dynamics_batch.py [--repeats 5] [--calls 200] [--seed 0]

For N = 1, 16, 64, 256 robots: ``ThrusterAllocation.allocate`` on an (N, 3) batch of wrenches
against N calls on its (1, 3) rows, and ``cone_metrics`` on (N, 4) feet against N calls on
(1, 4) rows: the batch's cost against the per-robot cost times N. Two wrench sets:
"inside", requests the all-free solution meets (the common case of a walking robot), and
"mixed", where every other row (the first included) asks for more roll than the EDFs can
give at its Fz and goes through the pattern enumeration.
Each figure is the median over ``--repeats`` blocks of ``--calls`` calls, in microseconds per
call (a call covers all N robots), with the ratio rows x N / batched. Wall clock on a shared
machine: compare the ratios of one run. Prints only; nothing is asserted.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

from husky_gym.dynamics.allocation import ThrusterAllocation
from husky_gym.dynamics.friction import ConeMetricParams, cone_metrics
from husky_gym.robot.params import RobotParams

SIZES = (1, 16, 64, 256)


def per_call_us(fn: Callable[[], object], calls: int, repeats: int) -> float:
    """Median over ``repeats`` blocks of the mean time of one of ``calls`` calls, us."""
    fn()  # warm caches (priority tables, lazy imports)
    blocks = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        blocks.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(blocks)


def wrenches(alloc: ThrusterAllocation, n: int, mixed: bool,
             rng: np.random.Generator) -> np.ndarray:
    inside = alloc.wrench(rng.uniform(3.0, 12.0, (n, 4)))
    if not mixed:
        return inside
    # Fz 60-75 N with 4-8 N m of roll: beyond the reachable octagon (|Mx| <= 3 N m there).
    beyond = rng.uniform([60.0, 4.0, -2.0], [75.0, 8.0, 2.0], (n, 3))
    beyond[:, 1] *= rng.choice([-1.0, 1.0], n)
    return np.where((np.arange(n) % 2 == 0)[:, None], beyond, inside)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--calls", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    robot = RobotParams()
    alloc = ThrusterAllocation.from_params(robot.thruster)
    mu, params = robot.contact.friction, ConeMetricParams()

    def row(name: str, n: int, batched: Callable[[], object],
            rows: Callable[[], object]) -> None:
        calls = max(args.calls // n, 5)
        t_batch = per_call_us(batched, calls, args.repeats)
        t_rows = per_call_us(rows, calls, args.repeats)
        print(f"{name:24s} {n:5d} {t_batch:12.1f} {t_rows:14.1f} {t_rows / t_batch:8.1f}")

    print(f"median of {args.repeats} repeats, us per call (all N robots)")
    print(f"{'function':24s} {'N':>5s} {'batched':>12s} {'rows x N':>14s} {'ratio':>8s}")
    for mixed in (False, True):
        for n in SIZES:
            w = wrenches(alloc, n, mixed, rng)
            rows = [w[k : k + 1] for k in range(n)]
            row(f"allocate ({'mixed' if mixed else 'inside'})", n, lambda w=w: alloc.allocate(w),
                lambda rows=rows: [alloc.allocate(r) for r in rows])
    for n in SIZES:
        normal = rng.uniform(0.0, 20.0, (n, 4)) * (rng.random((n, 4)) < 0.8)
        tangential = rng.uniform(0.0, 8.0, (n, 4))
        v = rng.normal(0.0, 0.05, (n, 4, 3))
        feet = [(normal[k : k + 1], tangential[k : k + 1], v[k : k + 1]) for k in range(n)]
        row("cone_metrics", n, lambda a=(normal, tangential, v): cone_metrics(*a, mu, params),
            lambda feet=feet: [cone_metrics(f, t, u, mu, params) for f, t, u in feet])


if __name__ == "__main__":
    main()
