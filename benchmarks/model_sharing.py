"""Physics only: N Husky beam robots on their own MjModel copies against one shared MjModel.

    python benchmarks/model_sharing.py [--robots 64] [--substeps 5] [--repeats 7]
        [--threads 1 2]

Every batch step sets random-ish servo targets (the standing pose +- 0.1 rad, outside the timed
region) and advances every robot ``substeps`` physics steps, from the standing keyframe settled
for 20 steps. Ways, which take turns within each repeat:

- batch-own: ``mujoco.batch.Batch`` (persistent) with ``set_models`` given one copy per robot,
  as ``HuskySimBatch`` runs robots whose models may differ
- batch-one: the same batch given one MjModel for every robot (``set_models(model)``)
- batch-same: the same MjModel object repeated N times in the list
- batch-own-model: no ``set_models``: the batch's own copy of the model
- loop-own / loop-one: a Python loop of ``mj_step(nstep=substeps)`` over N MjData, each on its
  own model copy / all on one model (one thread)
- hot: one MjData on one model steps each robot's run in turn (the same targets, so the same
  trajectories to the bit as the batch's robots), the model and data in cache throughout
- single: one robot, one ``mj_step(nstep=substeps)`` per batch step for ~0.15 s
  (physics_threads' reference; its robot runs long enough to walk off its start)

Prints the median time per batch step and per mj_step, the median over repeats of each way's
time / batch-own's time at the same thread count in the same repeat ("/own"), and the ratio
N x substeps x (bare mj_step) / (batch step) per repeat, where "bare" is env_step_rate's
reference: one MjData stepped 20,000 steps in one call from the keyframe (hot cache), measured
in every repeat between the ways.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import mujoco
import mujoco.batch
import numpy as np

from husky_gym.robot.model import build_model

_TARGET_SPREAD_RAD = 0.1
_BARE_STEPS = 20_000
_MIN_REPEAT_S = 0.15  # each way runs about this long per repeat
_STEP_GUESS_S = 15e-6


def _bare_s(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """One mj_step, s, as benchmarks/env_step_rate.py times its reference."""
    mujoco.mj_resetDataKeyframe(model, data, 0)
    start = time.perf_counter()
    mujoco.mj_step(model, data, nstep=_BARE_STEPS)
    return (time.perf_counter() - start) / _BARE_STEPS


class _Loop:
    """N MjData stepped by a Python loop, on the given models (one per robot)."""

    def __init__(self, name: str, models: list[mujoco.MjModel], substeps: int) -> None:
        self.name, self.threads, self.substeps = name, 1, substeps
        self.models = models
        self.datas = [mujoco.MjData(m) for m in models]
        self.n = len(models)
        self.servos = np.arange(12)

    def reset(self) -> None:
        for m, d in zip(self.models, self.datas):
            mujoco.mj_resetDataKeyframe(m, d, 0)
            mujoco.mj_step(m, d, nstep=20)

    def set_targets(self, q: np.ndarray) -> None:
        for d, row in zip(self.datas, q):
            d.ctrl[:12] = row

    def step(self) -> None:
        for m, d in zip(self.models, self.datas):
            mujoco.mj_step(m, d, nstep=self.substeps)


class _Batch:
    """``mujoco.batch.Batch`` on ``threads`` threads; ``models`` goes to set_models (None: the
    batch's own copy of the template)."""

    def __init__(self, name: str, template: mujoco.MjModel, n: int, threads: int,
                 models: object, substeps: int) -> None:
        self.name, self.threads, self.n, self.substeps = name, threads, n, substeps
        self.batch = mujoco.batch.Batch(template, n, nthread=threads, persistent=True)
        if models is not None:
            self.batch.set_models(models)
        self.ctrl = self.batch.bind("ctrl")
        self.batch.bind("sensordata")  # the env reads these outputs every step
        self.batch.bind("xmat")
        self.batch.bind("actuator_force")

    def reset(self) -> None:
        self.batch.reset(keyframe=0)
        self.batch.step(nstep=20)

    def set_targets(self, q: np.ndarray) -> None:
        self.ctrl[:, :12] = q

    def step(self) -> None:
        self.batch.step(nstep=self.substeps)


class _Hot(_Loop):
    """One MjData on one model stepping N robots' runs one after the other."""

    def __init__(self, model: mujoco.MjModel, n: int, substeps: int) -> None:
        super().__init__("hot", [model], substeps)
        self.robots = n

    def run(self, targets: np.ndarray) -> float:
        """Mean time of one batch step of all the robots, s."""
        total = 0.0
        for k in range(self.robots):
            self.reset()
            for q in targets[:, k:k + 1]:
                self.set_targets(q)
                start = time.perf_counter()
                self.step()
                total += time.perf_counter() - start
        return total / len(targets)


def _run(way, stand: np.ndarray, steps: int, seed: int) -> float:
    """Mean time of one batch step, s, the servo targets drawn around ``stand``."""
    rng = np.random.default_rng(seed)
    robots = getattr(way, "robots", way.n)
    targets = stand + rng.uniform(-_TARGET_SPREAD_RAD, _TARGET_SPREAD_RAD, (steps, robots, 12))
    if isinstance(way, _Hot):
        return way.run(targets)
    way.reset()
    total = 0.0
    for q in targets:
        way.set_targets(q)
        start = time.perf_counter()
        way.step()
        total += time.perf_counter() - start
    return total / steps


def _ways(model: mujoco.MjModel, n: int, substeps: int, threads: list[int]) -> list:
    own = [copy.copy(model) for _ in range(n)]
    one = copy.copy(model)
    ways: list = [_Loop("single", [copy.copy(model)], substeps),
                  _Hot(copy.copy(model), n, substeps)]
    for t in threads:
        ways += [_Batch("batch-own", model, n, t, own, substeps),
                 _Batch("batch-one", model, n, t, one, substeps),
                 _Batch("batch-same", model, n, t, [one] * n, substeps),
                 _Batch("batch-own-model", model, n, t, None, substeps)]
    ways += [_Loop("loop-own", [copy.copy(model) for _ in range(n)], substeps),
             _Loop("loop-one", [one] * n, substeps)]
    return ways


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, default=64)
    parser.add_argument("--substeps", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    model = build_model(scene="beam")
    stand = model.key_ctrl[0][:12].copy()  # the servos are actuators 0-11
    n, sub = args.robots, args.substeps
    ways = _ways(model, n, sub, args.threads)
    bare_data = mujoco.MjData(model)
    steps = max(5, int(_MIN_REPEAT_S / (n * sub * _STEP_GUESS_S)))
    single_steps = max(10, int(_MIN_REPEAT_S / (sub * _STEP_GUESS_S)))
    times: dict[int, list[float]] = {i: [] for i in range(len(ways))}
    ratios: dict[int, list[float]] = {i: [] for i in range(len(ways))}
    bares: list[float] = []
    for r in range(args.repeats):
        bare = _bare_s(model, bare_data)
        bares.append(bare)
        for i, way in enumerate(ways):
            robots = getattr(way, "robots", way.n)
            t = _run(way, stand, single_steps if robots == 1 else steps, seed=r)
            times[i].append(t)
            ratios[i].append(robots * sub * bare / t)
    print(f"beam model, N = {n}, {sub} substeps per batch step, {args.repeats} repeats "
          f"(ways alternate); bare mj_step median {statistics.median(bares) * 1e6:.2f} us "
          f"(min {min(bares) * 1e6:.2f}, max {max(bares) * 1e6:.2f})")
    print(f"{'way':<16} {'threads':>7} {'batch step ms':>13} {'us/mj_step':>10} "
          f"{'/own':>6} {'ratio':>6}")
    own = {way.threads: i for i, way in enumerate(ways) if way.name == "batch-own"}
    for i, way in enumerate(ways):
        t, robots = statistics.median(times[i]), getattr(way, "robots", way.n)
        base = times[own[way.threads]]
        paired = statistics.median(a / b for a, b in zip(times[i], base))
        print(f"{way.name:<16} {way.threads:>7} {t * 1e3:>13.3f} "
              f"{t / (robots * sub) * 1e6:>10.2f} {paired:>6.3f} "
              f"{statistics.median(ratios[i]):>6.3f}")


if __name__ == "__main__":
    main()
