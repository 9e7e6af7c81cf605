"""Running episodes: every policy on the same seeded episodes of each env spec.

A policy that acts on batches runs its seeds as vector envs (``run_batch``: the same episodes,
metric for metric, as ``run_episode`` one at a time); the others run one at a time. Either way
tasks can be spread over worker processes. Metrics come only from the observation and
``info``, as a policy sees them.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import time
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from husky_gym.envs.config import without_curriculum

METRICS = ("success", "distance_m", "mean_speed_mps", "rms_roll_deg", "max_roll_deg",
           "cone_violation_rate", "mean_slip_mps", "thrust_impulse_ns", "thrust_energy_j",
           "cost_of_transport", "servo_power_w", "servo_current_a", "control_time_us")


@dataclass(frozen=True)
class EnvSpec:
    env_id: str
    kwargs: dict[str, Any] = field(default_factory=dict)

    @property
    def label(self) -> str:
        extra = ",".join(f"{k}={v}" for k, v in sorted(self.kwargs.items()))
        return f"{self.env_id}[{extra}]" if extra else self.env_id


@dataclass
class Episode:
    policy: str
    env: str
    seed: int
    steps: int
    failure: str | None
    success: bool
    distance_m: float
    mean_speed_mps: float
    rms_roll_deg: float
    max_roll_deg: float
    cone_violation_rate: float
    mean_slip_mps: float
    thrust_impulse_ns: float
    thrust_energy_j: float
    cost_of_transport: float
    servo_power_w: float  # mean over the episode (``info["servo_power_w"]``)
    servo_current_a: float  # mean at the servos' supply voltage
    control_time_us: float


@dataclass
class Trace:
    """Time series of one episode, for the thesis-style plots."""

    t: list[float] = field(default_factory=list)
    roll_deg: list[float] = field(default_factory=list)
    y_m: list[float] = field(default_factory=list)
    x_m: list[float] = field(default_factory=list)
    thrust_n: list[list[float]] = field(default_factory=list)
    normal_n: list[list[float]] = field(default_factory=list)


class _EpisodeMeter:
    """The running sums of one robot's episode; ``add`` takes that robot's info of one step
    (scalars and per-foot arrays), ``episode`` turns them into its ``Episode``."""

    def __init__(self, dt: float, thruster: Any, min_normal_n: float, x0: float,
                 trace: bool = False) -> None:
        self.dt, self.thruster, self.min_normal_n, self.x0 = dt, thruster, min_normal_n, x0
        self.rolls: list[float] = []
        self.act_s: list[float] = []
        self.impulse = self.energy = 0.0
        self.contact_feet = self.violations = 0
        self.slip_sum = 0.0
        self.servo_power_sum = self.servo_current_sum = 0.0
        self.steps = 0
        self.record = Trace() if trace else None

    def add(self, info: dict[str, Any], act_s: float) -> None:
        from husky_gym.dynamics.energy import edf_ideal_power_w

        dt = self.dt
        self.act_s.append(act_s)
        self.steps += 1
        self.rolls.append(info["roll"])
        thrust = info["thrust"]
        self.impulse += float(np.sum(thrust)) * dt
        self.energy += edf_ideal_power_w(thrust, self.thruster) * dt
        in_contact = info["foot_normal_force"] > self.min_normal_n
        self.contact_feet += int(in_contact.sum())
        self.violations += int(info["cost"])
        self.slip_sum += float(info["foot_slip"][in_contact].sum())
        self.servo_power_sum += float(info["servo_power_w"])
        self.servo_current_sum += float(info["servo_current_a"])
        if self.record is not None:
            record = self.record
            record.t.append(self.steps * dt)
            record.roll_deg.append(math.degrees(info["roll"]))
            record.x_m.append(info["x_position"])
            record.y_m.append(info["y_position"])
            record.thrust_n.append(list(map(float, thrust)))
            record.normal_n.append(list(map(float, info["foot_normal_force"])))

    def episode(self, policy: str, env: str, seed: int, info: dict[str, Any], terminated: bool,
                total_mass_kg: float) -> Episode:
        """The episode ended with ``info`` (its last step's)."""
        from husky_gym.dynamics.energy import cost_of_transport

        distance = info["x_position"] - self.x0
        duration = self.steps * self.dt
        roll = np.asarray(self.rolls)
        contact = max(self.contact_feet, 1)
        return Episode(
            policy=policy, env=env, seed=seed, steps=self.steps, failure=info.get("failure"),
            success=not terminated, distance_m=float(distance),
            mean_speed_mps=float(distance / duration),
            rms_roll_deg=float(np.degrees(np.sqrt(np.mean(roll**2)))),
            max_roll_deg=float(np.degrees(np.abs(roll).max())),
            cone_violation_rate=self.violations / contact,
            mean_slip_mps=self.slip_sum / contact,
            thrust_impulse_ns=self.impulse, thrust_energy_j=self.energy,
            cost_of_transport=cost_of_transport(self.energy, total_mass_kg, distance),
            servo_power_w=self.servo_power_sum / self.steps,
            servo_current_a=self.servo_current_sum / self.steps,
            control_time_us=float(np.median(self.act_s) * 1e6),
        )


def run_episode(env: Any, policy: Any, seed: int, trace: bool = False,
                frames: list | None = None, frame_every: int = 4) -> tuple[Episode, Trace | None]:
    """One seeded episode; metrics from info only. With ``frames``, every ``frame_every``-th
    step is rendered into it."""
    husky = env.unwrapped
    obs, info = env.reset(seed=seed)
    policy.reset(seed)
    meter = _EpisodeMeter(husky.dt, husky.robot.thruster, husky.cone_params.min_normal_n,
                          info["x_position"], trace)
    terminated = truncated = False
    while not (terminated or truncated):
        start = time.perf_counter()
        action = policy.act(obs, info)
        act_s = time.perf_counter() - start
        obs, _, terminated, truncated, info = env.step(action)
        meter.add(info, act_s)
        if frames is not None and (meter.steps - 1) % frame_every == 0:
            frames.append(env.render())
    episode = meter.episode(getattr(policy, "name", str(policy)),
                            husky.spec.id if husky.spec else "", seed, info, terminated,
                            float(husky.batch.sim.total_mass_kg[0]))
    return episode, meter.record


def _row(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Robot i's info from a vector env's (N, ...) info, as ``gym.make``'s env gives it."""
    return {key: (value[i].copy() if value.ndim > 1 else value[i]) for key, value in info.items()
            if not key.startswith("_") and isinstance(value, np.ndarray)}


class _RowByRow:
    """A policy acting on a batch one robot at a time: ``act`` of row i's observation and info.

    For trained agents: a network's float32 products over a batch of N rows round unlike the
    same products over one row, so batched predictions differ from one-at-a-time ones in the
    last bits; row by row they are the same numbers (the env still steps as one batch)."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.name = getattr(policy, "name", str(policy))

    def reset(self, seed: int | None = None) -> None:
        self.policy.reset(seed)

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        return np.stack([self.policy.act(observation[i], _row(info, i))
                         for i in range(len(observation))])


def run_batch(vec_env: Any, policy: Any, seeds: list[int], name: str | None = None,
              env_label: str | None = None) -> list[Episode]:
    """The episodes of ``seeds`` at once, robot i of ``vec_env`` (a ``HuskyVectorEnv`` of
    ``len(seeds)`` robots) running exactly the episode of ``seeds[i]``; each equals
    ``run_episode`` on ``gym.make`` with the same kwargs and seed, metric for metric.

    ``policy`` acts on the batch's (N, size) observations and (N, ...) info and is reset once,
    with ``seeds[0]``. A robot's values are taken until its first termination or truncation
    (its terminal step's from ``info["final_info"]``); its autoreset continuation is ignored.
    The loop ends when every robot has finished. ``control_time_us`` is the median over the
    robot's steps of the batch's ``act`` time divided by the number of robots.
    """
    seeds = [int(s) for s in seeds]
    n = vec_env.num_envs
    if len(seeds) != n:
        raise ValueError(f"{n} robots need {n} seeds, got {len(seeds)}")
    husky = vec_env.unwrapped
    batch, dt = husky.batch, husky.batch.dt
    obs, info = vec_env.reset(seed=seeds)
    policy.reset(seeds[0])
    meters = [_EpisodeMeter(dt, batch.robot.thruster, batch.cone_params.min_normal_n,
                            info["x_position"][i]) for i in range(n)]
    # read now: a finished robot's autoreset draws its next episode's mass
    masses = batch.sim.total_mass_kg.tolist()
    episodes: list[Episode | None] = [None] * n
    running = np.ones(n, dtype=bool)
    name = name if name is not None else getattr(policy, "name", str(policy))
    label = env_label if env_label is not None else (husky.spec.id if husky.spec else "")
    while running.any():
        start = time.perf_counter()
        action = policy.act(obs, info)
        act_s = (time.perf_counter() - start) / n
        obs, _, terminated, truncated, info = vec_env.step(action)
        done = terminated | truncated
        final = info["final_info"] if done.any() else None
        for i in np.flatnonzero(running):
            row = _row(final if done[i] else info, i)
            meters[i].add(row, act_s)
            if done[i]:
                episodes[i] = meters[i].episode(name, label, seeds[i], row,
                                                bool(terminated[i]), masses[i])
        running &= ~done
    return [e for e in episodes if e is not None]


def env_kwargs_for(name: str, spec: EnvSpec) -> dict[str, Any]:
    """A trained agent meets the env as it was trained (its action mode, base thrust...), then
    the evaluation's own kwargs on top (pushes, friction...). A training curriculum stays out:
    it would move each robot's beam width, pushes and commands away from what the evaluation
    sets. A baseline brings what it needs of the env (``mpc+step`` its stepping gait)."""
    from husky_gym import policies

    name = policies.check_name(name)
    if name in policies.BASELINES:
        kwargs = dict(policies.BASELINE_ENV_KWARGS.get(name, {}))
    else:
        kwargs = without_curriculum(_training_kwargs(name))
    return {**kwargs, **spec.kwargs}


def _training_kwargs(name: str) -> dict[str, Any]:
    from husky_gym.runs import training_env_kwargs

    return training_env_kwargs(name)


BATCH_SIZE = 64  # robots per vector env on the batched path


def batchable(name: str) -> bool:
    """Whether the policy ``name`` runs on the batched path (``run_batch``): the baselines that
    act on batches and trained agents; the governed ``+erg`` policies run one at a time."""
    from husky_gym import policies

    return not (name in policies.BASELINES and name.endswith("+erg"))


def _worker(task: tuple[str, EnvSpec, list[int], bool]) -> list[Episode]:
    import husky_gym  # noqa: F401
    from husky_gym.policies.agent import EnvMismatchWarning

    # The caller showed them once (evaluate.py makes every policy on every env before it runs
    # them); a task per worker and batch would repeat them.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EnvMismatchWarning)
        return _run_task(task)


def _run_task(task: tuple[str, EnvSpec, list[int], bool]) -> list[Episode]:
    import gymnasium as gym

    from husky_gym import policies

    name, spec, seeds, batched = task
    if name not in policies.BASELINES:
        import torch

        torch.set_num_threads(1)  # one worker per core: torch's own threads would contend
    kwargs = env_kwargs_for(name, spec)
    env = gym.make(spec.env_id, **kwargs)
    policy = policies.make(name, env)
    out = []
    if batched:
        if name not in policies.BASELINES:
            policy = _RowByRow(policy)
        for start in range(0, len(seeds), BATCH_SIZE):
            part = seeds[start:start + BATCH_SIZE]
            vec = gym.make_vec(spec.env_id, num_envs=len(part),
                               vectorization_mode="vector_entry_point", **kwargs)
            out.extend(run_batch(vec, policy, part, name=name, env_label=spec.label))
            vec.close()
    else:
        for seed in seeds:
            episode, _ = run_episode(env, policy, seed)
            episode.policy, episode.env = name, spec.label
            out.append(episode)
    env.close()
    return out


def _warn_mismatches(policy_names: list[str], specs: list[EnvSpec]) -> None:
    """Each trained agent made once on each spec in this process: its mismatch warnings."""
    import gymnasium as gym

    from husky_gym import policies

    for spec in specs:
        for name in policy_names:
            if name in policies.BASELINES:
                continue
            env = gym.make(spec.env_id, **env_kwargs_for(name, spec))
            policies.make(name, env)
            env.close()


def evaluate(policy_names: list[str], specs: list[EnvSpec], seeds: list[int],
             workers: int = 1, progress: bool = True, batched: bool = True,
             log: Callable[[str], None] | None = None) -> list[Episode]:
    """Every policy on every spec over the same seeds, in (spec, policy, seed) order.

    With ``batched``, a policy that acts on batches (``batchable``) runs its seeds as vector
    envs of at most ``BATCH_SIZE`` robots (``run_batch``); the others run one episode at a
    time. Tasks are spread over ``workers`` processes. ``progress`` shows a bar; without it,
    ``log`` (e.g. ``print``) gets one line per finished task with the time left. An agent
    made for an env unlike its training env warns once per spec, here (``EnvMismatchWarning``),
    not in every task.
    """
    seeds = [int(s) for s in seeds]
    _warn_mismatches(policy_names, specs)
    tasks = []
    for spec in specs:
        for name in policy_names:
            batch = batched and batchable(name)
            chunks = (max(math.ceil(len(seeds) / BATCH_SIZE), min(len(seeds), workers))
                      if batch else max(1, min(len(seeds), workers * 2)))
            tasks += [(name, spec, [int(x) for x in part], batch)
                      for part in np.array_split(np.asarray(seeds), chunks) if len(part)]
    bar = _progress(len(tasks), progress)
    done = _TaskLog(len(tasks), None if progress else log)
    results: list[list[Episode]] = [[] for _ in tasks]
    if workers <= 1:
        for i, task in enumerate(tasks):
            results[i] = _worker(task)
            bar.update(1)
            done.finished(task)
    else:
        context = mp.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=context) as pool:
            futures = {pool.submit(_worker, task): i for i, task in enumerate(tasks)}
            for future in as_completed(futures):
                i = futures[future]
                results[i] = future.result()
                bar.update(1)
                done.finished(tasks[i])
    bar.close()
    return [episode for part in results for episode in part]


class _TaskLog:
    """One line per finished evaluation task: count, episodes, elapsed time and ETA."""

    def __init__(self, total: int, log: Callable[[str], None] | None) -> None:
        self.total, self.log, self.count = total, log, 0
        self.start = time.monotonic()

    def finished(self, task: tuple[str, EnvSpec, list[int], bool]) -> None:
        self.count += 1
        if self.log is None:
            return
        name, spec, seeds, _ = task
        elapsed = time.monotonic() - self.start
        eta = elapsed / self.count * (self.total - self.count)
        self.log(f"evaluate: {self.count}/{self.total} tasks done ({name} on {spec.env_id}, "
                 f"{len(seeds)} episodes), {format_seconds(elapsed)} elapsed, "
                 f"ETA {format_seconds(eta)}")


def format_seconds(seconds: float) -> str:
    """``75.2`` as ``1 min 15 s``; under a minute ``42 s``."""
    seconds = max(0, int(round(seconds)))
    if seconds < 60:
        return f"{seconds} s"
    minutes, seconds = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes} min {seconds:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


def _progress(total: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc="episodes", unit="task", disable=not enabled)
