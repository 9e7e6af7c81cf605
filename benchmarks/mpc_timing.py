"""Wall time of the thrust MPC's control update along closed-loop episodes, and HROM vs MuJoCo.

    python benchmarks/mpc_timing.py [--episodes 3] [--steps 1000] [--seed 0] [--repeats 21]
                                    [--inner 200] [--solver daqp] [--json PATH]

1. Control updates. ``MPCPolicy`` drives HuskyNarrowPathPush-v0 (one env per configuration) in
   three configurations: the fixed model (the default, linearised once at construction),
   ``relinearize=True`` with ``discretization="euler"`` (the thesis' scheme) and with ``"zoh"``.
   Each configuration runs seeds seed .. seed+episodes-1 for ``--steps`` control steps each; an
   episode that ends earlier (termination or the 10 s time limit) is restarted (``env.reset()``
   without a seed) until the seed's steps are done. The configurations are interleaved seed by
   seed, so a change of the machine's load hits all three alike. Per update (``ThrustMPC.timing``
   and ``MPCDiagnostics``, one robot): linearisation + discretisation + model update (0 for the
   fixed model), the QP (the whole ``LinearMPC`` solve call), the QP solver's own solve time
   (part of the QP; DAQP unless ``--solver osqp``), the whole update, and the policy's ``act``
   (state, update, allocation); median and 99th percentile in microseconds, solver iterations
   (median), fallbacks, and the realtime factor of the MPC alone: env step (10 ms of simulated
   time) / median update. ``benchmarks/mpc_batch.py`` times the update for batches of robots.
2. Control quality per configuration over the same steps: seeds that ran all their steps
   without a termination, terminations and their causes, RMS and max trunk roll (degrees).
3. Model steps (median over ``--repeats`` blocks of ``--inner`` calls, each call from the same
   state): one HROM RK4 step of a single state at dt = 2 ms (the MuJoCo step; the cost of an
   RK4 step does not depend on dt), with the ground model (default options) and in free flight
   (the MPC's model); the batched attitude dynamics of one linearisation (16 states: central
   differences in 4 states and 4 EDF forces); ``linearize_attitude`` and the discretisation of
   the 8-state model; and MuJoCo's step of the same robot on the beam through
   ``HuskySim.step(1)`` (from the standing keyframe at the bias thrust), with the ratio. Also
   MuJoCo's step as the episodes above ran it (the env's ``sim.step(frame_skip)``, per 2 ms).

The issue's aims (whole update median <= 1 ms, p99 <= 3 ms) are printed beside the numbers.
Timings are wall clock on a shared machine: compare the ratios measured in one run.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import statistics
import time

import gymnasium as gym
import numpy as np
from timing import per_call_s

import husky_gym  # noqa: F401
from husky_gym.control.linearize import (
    attitude_dynamics,
    attitude_state,
    discretize_euler,
    discretize_zoh,
    linearize_attitude,
)
from husky_gym.control.mpc import SOLVERS
from husky_gym.control.thrust_mpc import default_params
from husky_gym.dynamics.hrom import HROM
from husky_gym.policies.mpc import MPCPolicy
from husky_gym.robot.model import build_model
from husky_gym.sim import HuskySim, HuskySimBatch

ENV_ID = "HuskyNarrowPathPush-v0"
CONFIGS: dict[str, dict] = {
    "fixed": {},
    "relin euler": {"relinearize": True, "discretization": "euler"},
    "relin zoh": {"relinearize": True, "discretization": "zoh"},
}
AIM_MEDIAN_US = 1000.0
AIM_P99_US = 3000.0
HROM_DT_S = 0.002
FIELDS = ("linearize", "qp", "solver", "update", "act")


class Record:
    """Per-update samples (s) and the episode bookkeeping of one configuration."""

    def __init__(self) -> None:
        self.samples: dict[str, list[float]] = {f: [] for f in FIELDS}
        self.iterations: list[int] = []
        self.rolls: list[float] = []
        self.fallbacks = 0
        self.clean_seeds = 0
        self.seeds = 0
        self.failures: collections.Counter = collections.Counter()


def _timed_step(sim: HuskySimBatch, sink: list[float]) -> None:
    """Make ``sim.step`` record its wall time per physics step (one robot) in ``sink``."""
    step = sim.step

    def timed(n: int = 1) -> None:
        start = time.perf_counter()
        step(n)
        sink.append((time.perf_counter() - start) / n)

    sim.step = timed


def run_seed(env: gym.Env, policy: MPCPolicy, seed: int, steps: int, rec: Record) -> None:
    """``steps`` control steps from ``env.reset(seed)``, restarting episodes that end."""
    obs, info = env.reset(seed=seed)
    policy.reset(seed)
    fallbacks0 = int(np.sum(policy.fallbacks))  # (1,) per robot, counted in place
    clean = True
    for _ in range(steps):
        start = time.perf_counter()
        action = policy.act(obs, info)
        act_s = time.perf_counter() - start
        timing, diag = policy.controller.timing, policy.diagnostics
        s = rec.samples
        s["linearize"].append(timing.linearize_s)
        s["qp"].append(timing.qp_s)
        s["solver"].append(float(diag.solve_time_s[0]))
        s["update"].append(timing.total_s)
        s["act"].append(act_s)
        rec.iterations.append(int(diag.iterations[0]))
        obs, _, terminated, truncated, info = env.step(action)
        rec.rolls.append(float(info["roll"]))
        if terminated:
            clean = False
            rec.failures[info.get("failure") or "unknown"] += 1
        if terminated or truncated:
            obs, info = env.reset()
            policy.reset()
    rec.fallbacks += int(np.sum(policy.fallbacks)) - fallbacks0
    rec.seeds += 1
    rec.clean_seeds += clean


def closed_loop(episodes: int, steps: int, seed: int, solver: str = "daqp"
                ) -> tuple[dict[str, Record], list[float], float]:
    """All configurations, interleaved seed by seed; also MuJoCo's in-loop step times."""
    mj_steps: list[float] = []
    envs, policies, records = {}, {}, {}
    params = dataclasses.replace(default_params(), solver=solver)
    for name, kwargs in CONFIGS.items():
        env = gym.make(ENV_ID)
        _timed_step(env.unwrapped.batch.sim, mj_steps)
        envs[name], policies[name], records[name] = env, MPCPolicy(env, params, **kwargs), \
            Record()
    env_dt = float(next(iter(envs.values())).unwrapped.dt)
    for s in range(seed, seed + episodes):
        for name in CONFIGS:
            run_seed(envs[name], policies[name], s, steps, records[name])
    for env in envs.values():
        env.close()
    return records, mj_steps, env_dt


def model_steps(repeats: int, inner: int) -> dict[str, float]:
    """Median time per call (s) of the HROM, linearisation and MuJoCo pieces (module doc)."""
    env = gym.make(ENV_ID)
    base = env.unwrapped
    policy = MPCPolicy(env)
    ctrl = policy.controller
    bias = np.full(4, float(base.config.bias_thrust))
    out: dict[str, float] = {}

    full = HROM(base.robot)  # default options: ground on
    feet = full.standing_feet()
    x_full = full.equilibrium_state(feet)
    out["hrom_ground"] = per_call_s(lambda: full.step(x_full, bias, feet, HROM_DT_S),
                                    repeats, inner)
    free = ctrl.hrom  # the MPC's free-flight model
    x_free = free.equilibrium_state(feet)
    out["hrom_free"] = per_call_s(lambda: free.step(x_free, bias, feet, HROM_DT_S),
                                  repeats, inner)

    # One linearisation's batch, as ``jacobians`` builds it: 2 (4 + 4) perturbed points.
    fn = attitude_dynamics(free, x_free, feet, "edf")
    z0, h = attitude_state(x_free), 1e-5
    n, m = z0.size, bias.size
    zb = np.concatenate([z0 + h * np.eye(n), z0 - h * np.eye(n), np.tile(z0, (2 * m, 1))])
    ub = np.concatenate([np.tile(bias, (2 * n, 1)), bias + h * np.eye(m), bias - h * np.eye(m)])
    out["batch"] = per_call_s(lambda: fn(zb, ub), repeats, inner)
    out["batch_rows"] = float(zb.shape[0])
    out["linearize_attitude"] = per_call_s(
        lambda: linearize_attitude(free, x_free, bias, feet, inputs="edf"), repeats, inner)
    # The 8-state model the relinearising MPC discretises: attitude + the EDFs' lag.
    nx = ctrl.nx
    a8, b8, c8 = np.zeros((nx, nx)), np.zeros((nx, 4)), np.zeros(nx)
    a8[:4, :4], a8[:4, 4:] = ctrl.continuous_a, ctrl.continuous_b
    a8[4:, 4:], b8[4:] = -np.eye(4) / ctrl.tau, np.eye(4) / ctrl.tau
    dt = float(ctrl.user_params.dt_s)
    out["discretize_euler"] = per_call_s(lambda: discretize_euler(a8, b8, c8, dt), repeats, inner)
    out["discretize_zoh"] = per_call_s(lambda: discretize_zoh(a8, b8, c8, dt), repeats, inner)

    sim = HuskySim(build_model(base.robot, base.scene))

    def stand() -> None:
        sim.reset()
        sim.set_thrust(bias)
        sim.set_thrust_state(bias)

    stand()
    out["mujoco"] = per_call_s(lambda: sim.step(1), repeats, inner, prepare=stand)
    out["mujoco_dt"] = sim.timestep
    env.close()
    return out


def _us(values: list[float], q: float | None = None) -> float:
    a = 1e6 * np.asarray(values)
    return float(np.median(a) if q is None else np.percentile(a, q))


def summarise(rec: Record, env_dt: float) -> dict:
    s = {f: {"median_us": _us(v), "p99_us": _us(v, 99)} for f, v in rec.samples.items()}
    rolls = np.degrees(np.asarray(rec.rolls))
    update = s["update"]
    return {
        **s,
        "updates": len(rec.samples["update"]),
        "solver_iterations_median": float(np.median(rec.iterations)),
        "fallbacks": rec.fallbacks,
        "realtime_factor": 1e6 * env_dt / update["median_us"],
        "aim_median_met": update["median_us"] <= AIM_MEDIAN_US,
        "aim_p99_met": update["p99_us"] <= AIM_P99_US,
        "clean_seeds": rec.clean_seeds,
        "seeds": rec.seeds,
        "terminations": sum(rec.failures.values()),
        "failures": dict(rec.failures),
        "rms_roll_deg": float(np.sqrt(np.mean(rolls**2))),
        "max_roll_deg": float(np.abs(rolls).max()),
    }


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3, help="seeds per configuration")
    parser.add_argument("--steps", type=int, default=1000, help="control steps per seed")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=21, help="blocks per model-step timing")
    parser.add_argument("--inner", type=int, default=200, help="calls per block")
    parser.add_argument("--solver", choices=SOLVERS, default="daqp", help="the QP solver")
    parser.add_argument("--json", default=None, help="also write the results to this file")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.steps < 1 or args.repeats < 1 or args.inner < 1:
        parser.error("--episodes, --steps, --repeats and --inner must be >= 1")

    wall = time.perf_counter()
    records, mj_in_loop, env_dt = closed_loop(args.episodes, args.steps, args.seed, args.solver)
    results = {name: summarise(rec, env_dt) for name, rec in records.items()}
    steps = model_steps(args.repeats, args.inner)
    steps["mujoco_in_episodes"] = statistics.median(mj_in_loop)

    fixed = results["fixed"]["update"]["median_us"]
    print(f"{ENV_ID}, MPCPolicy ({args.solver}): seeds {args.seed}.."
          f"{args.seed + args.episodes - 1} x "
          f"{args.steps} control steps per configuration (configurations interleaved by seed)")
    print(f"control step {1e3 * env_dt:.0f} ms; times in us per update, median / p99; "
          f"aims: update median <= {AIM_MEDIAN_US:.0f} us, p99 <= {AIM_P99_US:.0f} us")
    print(f"{'config':<12} {'linearize':>13} {'QP wall':>13} {'solver':>13} {'update':>13} "
          f"{'act':>13} {'vs fixed':>8} {'RT x':>6} {'iters':>5} {'fallbk':>6}  aims med/p99")
    for name, r in results.items():
        cells = " ".join(f"{r[f]['median_us']:>6.0f}/{r[f]['p99_us']:<6.0f}" for f in FIELDS)
        aims = (f"{'ok' if r['aim_median_met'] else 'MISS'}/"
                f"{'ok' if r['aim_p99_met'] else 'MISS'}")
        print(f"{name:<12} {cells} {r['update']['median_us'] / fixed:>8.2f} "
              f"{r['realtime_factor']:>6.1f} {r['solver_iterations_median']:>5.0f} "
              f"{r['fallbacks']:>6}  {aims}")
    print("RT x = 10 ms of simulated time / median update (the MPC alone); act = the policy's "
          "act (state + update + allocation)")
    print()
    print(f"{'config':<12} {'clean seeds':>11} {'terminations':>12} {'RMS roll':>9} "
          f"{'max roll':>9}  failures")
    for name, r in results.items():
        print(f"{name:<12} {r['clean_seeds']:>5}/{r['seeds']:<5} {r['terminations']:>12} "
              f"{r['rms_roll_deg']:>8.3f}d {r['max_roll_deg']:>8.2f}d  {r['failures']}")
    print()
    mj = steps["mujoco"]
    rows = (
        ("HROM RK4 step, ground on, 1 state", HROM_DT_S, steps["hrom_ground"]),
        ("HROM RK4 step, free flight (MPC model), 1 state", HROM_DT_S, steps["hrom_free"]),
        (f"HROM attitude batch, {steps['batch_rows']:.0f} states (one linearisation)", None,
         steps["batch"]),
        ("linearize_attitude (batch + differences)", None, steps["linearize_attitude"]),
        ("discretize_euler, 8 states", None, steps["discretize_euler"]),
        ("discretize_zoh, 8 states", None, steps["discretize_zoh"]),
        ("MuJoCo HuskySim.step(1), standing on the beam", steps["mujoco_dt"], mj),
        ("MuJoCo in the episodes above, per 2 ms step", steps["mujoco_dt"],
         steps["mujoco_in_episodes"]),
    )
    title = f"model step (median of {args.repeats} x {args.inner} calls)"
    print(f"{title:<57} {'dt ms':>6} {'us/call':>9} {'vs mj_step':>10}")
    for label, dt, t in rows:
        dt_txt = f"{1e3 * dt:.1f}" if dt else "-"
        print(f"{label:<57} {dt_txt:>6} {1e6 * t:>9.1f} {t / mj:>10.2f}")
    print(f"HROM (ground on) / MuJoCo per 2 ms step: {steps['hrom_ground'] / mj:.2f}; "
          f"total run {time.perf_counter() - wall:.0f} s")

    report = {"env": ENV_ID, "solver": args.solver,
              "seeds": list(range(args.seed, args.seed + args.episodes)),
              "steps": args.steps, "env_dt_s": env_dt, "hrom_dt_s": HROM_DT_S,
              "aims_us": {"median": AIM_MEDIAN_US, "p99": AIM_P99_US},
              "configs": results, "model_steps_s": steps}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)
    return report


if __name__ == "__main__":
    main()
