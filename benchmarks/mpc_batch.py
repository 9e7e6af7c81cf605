"""Control-update time of the batched thrust MPC against the number of robots, per QP solver.

    python benchmarks/mpc_batch.py [--robots 1 16 64 256] [--steps 20] [--repeats 5]
                                   [--options daqp osqp proxsuite] [--threads 1] [--json PATH]

Each N runs N robots through the same closed-loop-like measurements (each robot its own random
walk of lean, pitch, rates and EDF thrust with pushes, as ``BalanceInput``): a few warm-up
updates, then ``--repeats`` blocks of ``--steps`` updates, the options interleaved block by
block so a change of the machine's load hits them alike. Reported per option: the median over
the blocks of each block's median update time (the whole ``ThrustMPC`` call: state, levelling,
QP, forces), the same per robot, the QP alone, and the largest difference of the option's
first inputs from DAQP's (the exact QP solution), N.

Options:
  daqp       ``ThrustMPC`` default: the condensed QP, one Hessian factorised once for the batch,
             DAQP per robot warm-started from its own previous active set.
  osqp       ``ThrustMPC`` with ``solver="osqp"``: the sparse QP, one OSQP workspace per robot
             warm-started from its previous solution (the single-robot scheme, N times).
  proxsuite  the same condensed QP in ProxSuite's dense ``BatchQP``, ``solve_in_parallel`` on
             ``--threads`` threads, each QP warm-started from its previous result, eps 1e-6
             (QP alone: gradient, update, solve, read-out; not a ``ThrustMPC`` option). Skipped
             when proxsuite is not installed (``pip install proxsuite``).
Timings are wall clock on a shared machine: compare the options within one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import time

import numpy as np

from husky_gym.control.protocol import BalanceInput
from husky_gym.control.thrust_mpc import ThrustMPC, default_params
from husky_gym.robot.params import RobotParams

OPTIONS = ("daqp", "osqp", "proxsuite")
WARMUP = 3
PROXSUITE_EPS = 1e-6


def measurements(n: int, steps: int, seed: int = 0) -> list[BalanceInput]:
    """Closed-loop-like measurements of n robots (module doc), each from its own generator."""
    rngs = [np.random.default_rng([seed, k]) for k in range(n)]
    level = np.array([0.0, 0.0, 0.0, 0.0, 5.0])
    state = np.array([r.normal(level, [0.01, 0.005, 0.1, 0.05, 0.5]) for r in rngs])
    out = []
    for step in range(steps):
        kick = np.array([r.normal(0.0, [0.002, 0.001, 0.08, 0.03, 0.6]) for r in rngs])
        state = 0.9 * state + 0.1 * level + kick
        if step % 7 == 3:  # a push: a jump of the lean rate
            state[:, 2] += np.array([r.choice([-0.6, 0.6]) for r in rngs])
        thrust = np.clip(state[:, 4:5] + np.array([r.normal(0.0, 2.0, 4) for r in rngs]),
                         0.0, 20.0)
        out.append(BalanceInput(roll=np.array([r.normal(0.0, 0.01) for r in rngs]),
                                pitch=state[:, 1].copy(), roll_rate=0.3 * state[:, 2],
                                pitch_rate=state[:, 3].copy(), yaw=np.zeros(len(rngs)),
                                yaw_rate=np.zeros(len(rngs)), roll_error=state[:, 0].copy(),
                                roll_error_rate=state[:, 2].copy(), thrust=thrust))
    return out


class ThrustOption:
    """A ``ThrustMPC`` option: the time of the whole call and of its QP."""

    def __init__(self, n: int, solver: str) -> None:
        params = dataclasses.replace(default_params(), solver=solver)
        self.controller = ThrustMPC(RobotParams(), 5.0, 0.06, params, control_period_s=0.01,
                                    n=n)

    def update(self, m: BalanceInput) -> tuple[float, float, np.ndarray]:
        start = time.perf_counter()
        self.controller(m)
        total = time.perf_counter() - start
        return total, self.controller.timing.qp_s, self.controller.last_input


class ProxSuiteOption:
    """The condensed QP of ``reference`` (a DAQP ``ThrustMPC`` fed the same measurements, for
    its states and phi references) in ProxSuite's dense BatchQP."""

    def __init__(self, reference: ThrustMPC, threads: int) -> None:
        # Idle OpenMP threads would spin and slow the other options on a small machine; the
        # runtime reads this when proxsuite loads it.
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
        import proxsuite

        self.proxsuite, self.reference, self.threads = proxsuite, reference, threads
        qp_data = reference.mpc._daqp
        self.hessian, self.gt = qp_data._hessian, qp_data._gt[0]
        nv = self.hessian.shape[0]
        self.lower, self.upper = qp_data._lower, qp_data._upper
        self.batch = proxsuite.proxqp.dense.BatchQP(reference.n)
        self.qps = []
        for _ in range(reference.n):
            qp = self.batch.init_qp_in_place(nv, 0, nv)
            qp.settings.eps_abs = PROXSUITE_EPS
            qp.settings.eps_rel = 0.0
            qp.settings.verbose = False
            qp.init(self.hessian, np.zeros(nv), None, None, np.eye(nv), self.lower,
                    self.upper)
            self.qps.append(qp)
        self.warm = False

    def update(self, z: np.ndarray) -> tuple[float, float, np.ndarray]:
        """QP alone for the states z (N, nx) at the reference's current phi references."""
        start = time.perf_counter()
        c = self.reference
        n, nx = z.shape
        p = np.empty((n, 2 * nx + c.nu + 1))
        p[:, :nx], p[:, nx:2 * nx], p[:, 2 * nx:-1], p[:, -1] = z, c._x_ref, c._u_ref, 1.0
        g = np.matmul(p[:, None, :], self.gt)[:, 0, :]
        for k, qp in enumerate(self.qps):
            qp.update(g=g[k])
        self.proxsuite.proxqp.dense.solve_in_parallel(self.batch, num_threads=self.threads)
        if not self.warm:
            # Warm starts from the previous result only once there is one: ProxSuite 0.8's
            # solve_in_parallel crashes on such a warm start before a first solve.
            for qp in self.qps:
                qp.settings.initial_guess = \
                    self.proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self.warm = True
        first = np.array([qp.results.x[:c.nu] for qp in self.qps])
        u = np.minimum(np.maximum(first, 0.0), c.max_thrust)
        total = time.perf_counter() - start
        return total, total, u


def run(n: int, steps: int, repeats: int, threads: int, chosen: list[str]
        ) -> dict[str, dict]:
    """Per option: median update and QP time per step (s) and the largest deviation (N).

    DAQP always runs: it is the exact answer the others are compared with."""
    seq = measurements(n, WARMUP + steps * repeats)
    exact_option = ThrustOption(n, "daqp")
    osqp_option = ThrustOption(n, "osqp") if "osqp" in chosen else None
    prox: ProxSuiteOption | None = None
    if "proxsuite" in chosen:
        try:
            prox = ProxSuiteOption(exact_option.controller, threads)
        except ImportError:
            print("proxsuite is not installed: skipped")
    names = ["daqp"] + (["osqp"] if osqp_option is not None else []) + \
        (["proxsuite"] if prox is not None else [])
    blocks: dict[str, dict[str, list[float]]] = {
        name: {"update": [], "qp": []} for name in names}
    deviation = dict.fromkeys(names, 0.0)
    for block in range(-1, repeats):  # block -1: the warm-up, not timed
        lo = 0 if block < 0 else WARMUP + block * steps
        part = seq[lo:WARMUP if block < 0 else lo + steps]
        times: dict[str, dict[str, list[float]]] = {
            name: {"update": [], "qp": []} for name in names}
        exact = []
        for m in part:
            total, qp, u = exact_option.update(m)
            times["daqp"]["update"].append(total)
            times["daqp"]["qp"].append(qp)
            exact.append(u.copy())
            if prox is not None:  # the same QP: DAQP's states and phi references
                _, qp, u = prox.update(exact_option.controller.diagnostics.x0)
                times["proxsuite"]["qp"].append(qp)
                deviation["proxsuite"] = max(deviation["proxsuite"],
                                             float(np.abs(u - exact[-1]).max()))
        for m, u_exact in zip(part, exact) if osqp_option is not None else ():
            total, qp, u = osqp_option.update(m)
            times["osqp"]["update"].append(total)
            times["osqp"]["qp"].append(qp)
            deviation["osqp"] = max(deviation["osqp"], float(np.abs(u - u_exact).max()))
        if block >= 0:
            for name in names:
                for field, values in times[name].items():
                    blocks[name][field].append(statistics.median(values) if values
                                               else float("nan"))
    return {name: {"update_s": statistics.median(blocks[name]["update"]),
                   "qp_s": statistics.median(blocks[name]["qp"]),
                   "max_deviation_n": deviation[name]} for name in names}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, nargs="+", default=[1, 16, 64, 256])
    parser.add_argument("--steps", type=int, default=20, help="updates per timed block")
    parser.add_argument("--repeats", type=int, default=5, help="timed blocks per option")
    parser.add_argument("--options", nargs="+", choices=OPTIONS, default=list(OPTIONS))
    parser.add_argument("--threads", type=int, default=1, help="ProxSuite's solver threads")
    parser.add_argument("--json", default=None, help="also write the results to this file")
    args = parser.parse_args(argv)
    if min(args.robots) < 1 or args.steps < 1 or args.repeats < 1 or args.threads < 1:
        parser.error("--robots, --steps, --repeats and --threads must be >= 1")
    results = {}
    for n in args.robots:
        results[n] = run(n, args.steps, args.repeats, args.threads, args.options)
    print(f"thrust MPC control update, median over {args.repeats} blocks of each block's "
          f"median of {args.steps} updates; us")
    print(f"{'N':>5} {'option':<10} {'update':>10} {'per robot':>10} {'QP':>10} "
          f"{'QP/robot':>10} {'max |du| vs daqp N':>19}")
    for n, per in results.items():
        for name, r in per.items():
            update = 1e6 * r["update_s"]
            up = f"{update:>10.0f} {update / n:>10.1f}" if update == update else \
                f"{'-':>10} {'-':>10}"
            print(f"{n:>5} {name:<10} {up} {1e6 * r['qp_s']:>10.0f} "
                  f"{1e6 * r['qp_s'] / n:>10.1f} {r['max_deviation_n']:>19.2e}")
    report = {"robots": args.robots, "steps": args.steps, "repeats": args.repeats,
              "threads": args.threads, "results": {str(n): r for n, r in results.items()}}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)
    return report


if __name__ == "__main__":
    main()
