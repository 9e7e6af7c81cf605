"""Ways to step N Husky beam models per batch step, and the cost of reading them.

    python benchmarks/physics_threads.py [--repeats 5] [--substeps 5] [--sizes 1 16 64 256]

Each robot has its own MjModel copy and MjData; every batch step sets random-ish servo targets
(the standing pose +- 0.1 rad, outside the timed region) and advances every robot ``substeps``
physics steps. Ways:

- loop: a plain Python loop of mj_step(nstep=...) over the robots' MjData (one thread)
- py-threads: persistent Python threads, one contiguous chunk of robots each, around mj_step
  (which releases the GIL); the calling thread steps the first chunk
- sim-batch: ``HuskySimBatch.step``, MuJoCo's ``mujoco.batch.Batch`` (persistent) that the
  envs run on, at 1 and 2 threads; its robots' models are equal here, so it steps them all on
  one (``benchmarks/model_sharing.py`` compares that with a copy per robot)
- rollout: ``mujoco.rollout.Rollout(nthread=...)`` on the per-robot models, the state in (time,
  qpos, qvel, act, warm start, controls) and out (mj_setState) copied every batch step; it
  leaves the MjData without contacts, forces or kinematics of the new state, so it is timed as
  a bound only

Prints the median over repeats of the time per batch step and the ratio
N x substeps x (single mj_step time) / (batch step time): 1 is a loop without overhead, above 1
is a parallel gain. Then ``HuskySimBatch.read()`` per robot against ``HuskySim``'s individual
getters on lone robots.
"""

from __future__ import annotations

import argparse
import copy
import queue
import statistics
import threading
import time

import mujoco
import mujoco.rollout
import numpy as np

from husky_gym.robot.model import build_model
from husky_gym.sim.adapter import HuskySim
from husky_gym.sim.batch import HuskySimBatch

_TARGET_SPREAD_RAD = 0.1
_MIN_REPEAT_S = 0.1  # each way runs about this long per repeat
_STEP_GUESS_S = 15e-6  # one mj_step of the beam model, for sizing the runs


class _Way:
    """One way of stepping N robots: ``run`` times ``steps`` batch steps from the standing
    pose, new servo targets set (untimed) before each."""

    def __init__(self, name: str, threads: int, model: mujoco.MjModel, n: int,
                 substeps: int) -> None:
        self.name, self.threads, self.n, self.substeps = name, threads, n, substeps
        self.sims = [HuskySim(copy.copy(model)) for _ in range(n)]
        self.servos = self.sims[0]._servos
        self.stand = self.sims[0].model.key_qpos[self.sims[0].keyframe_id][7:].copy()

    def reset(self) -> None:
        for s in self.sims:
            s.reset()
            s.step(20)  # settle onto the feet

    def set_targets(self, q: np.ndarray) -> None:
        for s, row in zip(self.sims, q):
            s.data.ctrl[self.servos] = row

    def step(self) -> None:
        for s in self.sims:
            mujoco.mj_step(s.model, s.data, nstep=self.substeps)

    def close(self) -> None:
        pass

    def run(self, steps: int, seed: int) -> float:
        """Mean time of one batch step, s."""
        rng = np.random.default_rng(seed)
        targets = self.stand + rng.uniform(-_TARGET_SPREAD_RAD, _TARGET_SPREAD_RAD,
                                           (steps, self.n, 12))
        self.reset()
        total = 0.0
        for q in targets:
            self.set_targets(q)
            start = time.perf_counter()
            self.step()
            total += time.perf_counter() - start
        return total / steps


class _Single(_Way):
    """One robot, one mj_step call per batch step: the reference per-step cost."""

    def __init__(self, model: mujoco.MjModel, substeps: int) -> None:
        super().__init__("single", 1, model, 1, substeps)


class _PyThreads(_Way):
    """Persistent Python threads around mj_step, a contiguous chunk of robots each."""

    def __init__(self, threads: int, model: mujoco.MjModel, n: int, substeps: int) -> None:
        super().__init__("py-threads", threads, model, n, substeps)
        bounds = [n * i // threads for i in range(threads + 1)]
        self.chunks = [self.sims[a:b] for a, b in zip(bounds, bounds[1:])]
        self.jobs = [queue.SimpleQueue() for _ in self.chunks[1:]]
        self.done: queue.SimpleQueue = queue.SimpleQueue()
        self.workers = [threading.Thread(target=self._work, args=(chunk, jobs), daemon=True)
                        for chunk, jobs in zip(self.chunks[1:], self.jobs)]
        for w in self.workers:
            w.start()

    def _work(self, chunk: list[HuskySim], jobs: queue.SimpleQueue) -> None:
        while jobs.get():
            for s in chunk:
                mujoco.mj_step(s.model, s.data, nstep=self.substeps)
            self.done.put(True)

    def step(self) -> None:
        for jobs in self.jobs:
            jobs.put(True)
        for s in self.chunks[0]:
            mujoco.mj_step(s.model, s.data, nstep=self.substeps)
        for _ in self.jobs:
            self.done.get()

    def close(self) -> None:
        for jobs in self.jobs:
            jobs.put(False)


class _SimBatch(_Way):
    """HuskySimBatch: MuJoCo's batch on the robots' models, as the envs step them."""

    def __init__(self, threads: int, model: mujoco.MjModel, n: int, substeps: int) -> None:
        super().__init__("sim-batch", threads, model, 1, substeps)
        self.n = n
        self.batch = HuskySimBatch(model, n, threads=threads)

    def reset(self) -> None:
        self.batch.reset()
        self.batch.step(20)

    def set_targets(self, q: np.ndarray) -> None:
        self.batch.set_joint_targets(q)

    def step(self) -> None:
        self.batch.step(self.substeps)


class _Rollout(_Way):
    """mujoco.rollout on the per-robot models, the MjData state copied in and out."""

    def __init__(self, threads: int, model: mujoco.MjModel, n: int, substeps: int) -> None:
        super().__init__("rollout", threads, model, n, substeps)
        nthread = 0 if threads == 1 else threads
        self.rollout = mujoco.rollout.Rollout(nthread=nthread)
        self.models = [s.model for s in self.sims]
        self.datas = [s.data for s in self.sims]
        m = self.models[0]
        self.work = [mujoco.MjData(m) for _ in range(max(1, nthread))]
        self.full = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.user = int(mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED)
        self.state0 = np.empty((n, mujoco.mj_stateSize(m, self.full)))
        self.warm = np.empty((n, m.nv))
        self.control = np.empty((n, substeps, mujoco.mj_stateSize(m, self.user)))
        self.state = np.empty((n, substeps, self.state0.shape[1]))
        self.sensors = np.empty((n, substeps, m.nsensordata))

    def step(self) -> None:
        for k, (m, d) in enumerate(zip(self.models, self.datas)):
            mujoco.mj_getState(m, d, self.state0[k], self.full)
            mujoco.mj_getState(m, d, self.control[k, 0], self.user)
            self.warm[k] = d.qacc_warmstart
        self.control[:, 1:] = self.control[:, :1]
        self.rollout.rollout(self.models, self.work, self.state0, self.control,
                             control_spec=self.user, skip_checks=True, nstep=self.substeps,
                             initial_warmstart=self.warm, state=self.state,
                             sensordata=self.sensors)
        for k, (m, d) in enumerate(zip(self.models, self.datas)):
            mujoco.mj_setState(m, d, self.state[k, -1], self.full)


def _ways(model: mujoco.MjModel, n: int, substeps: int) -> list[_Way]:
    ways: list[_Way] = [_Single(model, substeps), _Way("loop", 1, model, n, substeps),
                        _PyThreads(2, model, n, substeps)]
    ways += [_SimBatch(t, model, n, substeps) for t in (1, 2)]
    ways += [_Rollout(t, model, n, substeps) for t in (1, 2)]
    return ways


def read_s(model: mujoco.MjModel, n: int, reads: int, repeats: int) -> tuple[float, float]:
    """Median time of one ``HuskySimBatch.read()`` of n robots and of the individual getters
    of n lone robots."""
    batch = HuskySimBatch(model, n)
    batch.reset()
    batch.step(50)
    sims = [HuskySim(copy.copy(model)) for _ in range(n)]
    for s in sims:
        s.reset()
        s.step(50)

    def getters() -> None:
        for s in sims:
            s.scan_contacts(), s.foot_velocities_world(), s.trunk_rpy(), s.trunk_position()
            s.trunk_angvel_body(), s.trunk_linvel_body(), s.gravity_body(), s.thrust()
            s.joint_positions(), s.joint_velocities(), s.foot_positions_world()
            s.com_position(), s.com_velocity(), s.time

    times: tuple[list[float], list[float]] = ([], [])
    for _ in range(repeats):  # the two take turns, so that both see the same machine load
        for f, out in zip((batch.read, getters), times):
            start = time.perf_counter()
            for _ in range(reads):
                f()
            out.append((time.perf_counter() - start) / reads)
    return statistics.median(times[0]), statistics.median(times[1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--substeps", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="*", default=[1, 16, 64, 256],
                        help="robot counts to step (none: only the read table)")
    args = parser.parse_args()
    model = build_model(scene="beam")
    sub, reps = args.substeps, args.repeats
    if args.sizes:
        print(f"beam model; batch step = {sub} substeps per robot; the ways take turns within "
              f"each of {reps} repeats; medians over repeats; ratio = N x {sub} x single "
              "mj_step / batch step, per repeat")
        print(f"{'N':>4} {'way':<13} {'threads':>7} {'batch step ms':>13} {'us/robot':>9} "
              f"{'ratio':>6}")
    for n in args.sizes:
        ways = _ways(model, n, sub)
        single_steps = max(10, int(_MIN_REPEAT_S / (sub * _STEP_GUESS_S)))
        steps = max(5, int(_MIN_REPEAT_S / (n * sub * _STEP_GUESS_S)))
        times: dict[int, list[float]] = {i: [] for i in range(len(ways))}
        ratios: dict[int, list[float]] = {i: [] for i in range(len(ways))}
        for r in range(reps):
            single = ways[0].run(single_steps, seed=r) / sub
            for i, way in enumerate(ways[1:], start=1):
                t = way.run(steps, seed=r)
                times[i].append(t)
                ratios[i].append(n * sub * single / t)
            times[0].append(single)
        print(f"{n:>4} {'single mj_step':<21} {statistics.median(times[0]) * 1e3:>13.4f}")
        for i, way in enumerate(ways[1:], start=1):
            t = statistics.median(times[i])
            print(f"{n:>4} {way.name:<13} {way.threads:>7} {t * 1e3:>13.3f} "
                  f"{t / n * 1e6:>9.1f} {statistics.median(ratios[i]):>6.2f}")
        for way in ways:
            way.close()
    print(f"\nread(): median of {reps}; getters: HuskySim's individual getters, robot by robot")
    print(f"{'N':>4} {'read() us/robot':>16} {'getters us/robot':>17}")
    for n in (1, 64):
        r, g = read_s(model, n, max(20, 2000 // n), reps)
        print(f"{n:>4} {r / n * 1e6:>16.1f} {g / n * 1e6:>17.1f}")


if __name__ == "__main__":
    main()
