"""Evaluation: policies side by side on identical seeded episodes, with tables, plots and video.

Every policy (baseline name, run folder or model zip) runs the same seeds on each env spec:
as vector envs of many robots where the policy acts on batches (``run_batch``, the same episodes
to the bit as ``run_episode`` one at a time), else one at a time; either way tasks can be spread
over worker processes. Metrics per episode come only from the observation
and ``info``, as a policy sees them.
"""

from __future__ import annotations

import csv
import json
import math
import multiprocessing as mp
import time
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

_FRAME_EVERY = 4  # video at a quarter of the control rate: 25 frames/s
METRICS = ("success", "distance_m", "mean_speed_mps", "rms_roll_deg", "max_roll_deg",
           "cone_violation_rate", "mean_slip_mps", "thrust_impulse_ns", "thrust_energy_j",
           "cost_of_transport", "control_time_us")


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
                            husky.sim.total_mass_kg)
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
    masses = [float(robot.total_mass_kg) for robot in batch.sim.robots]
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
    the evaluation's own kwargs on top (pushes, friction...)."""
    from husky_gym import policies

    name = policies.check_name(name)
    kwargs = {} if name in policies.BASELINES else _training_kwargs(name)
    return {**kwargs, **spec.kwargs}


def _training_kwargs(name: str) -> dict[str, Any]:
    from husky_gym.policies.agent import training_env_kwargs

    return training_env_kwargs(name)


BATCH_SIZE = 64  # robots per vector env on the batched path


def batchable(name: str) -> bool:
    """Whether the policy ``name`` runs on the batched path (``run_batch``): the baselines that
    act on batches and trained agents; the governed ``+erg`` policies run one at a time."""
    from husky_gym import policies

    return not (name in policies.BASELINES and name.endswith("+erg"))


def _worker(task: tuple[str, EnvSpec, list[int], bool]) -> list[Episode]:
    import gymnasium as gym

    import husky_gym  # noqa: F401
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


def evaluate(policy_names: list[str], specs: list[EnvSpec], seeds: list[int],
             workers: int = 1, progress: bool = True, batched: bool = True) -> list[Episode]:
    """Every policy on every spec over the same seeds. With ``batched``, a policy that acts on
    batches (``batchable``) runs its seeds as vector envs of at most ``BATCH_SIZE`` robots
    (``run_batch``: the same episodes, metric for metric, as one at a time), split over
    ``workers`` processes when more than one; the others run one episode at a time, their seeds
    spread over ``workers`` processes."""
    seeds = [int(s) for s in seeds]
    tasks = []
    for spec in specs:
        for name in policy_names:
            batch = batched and batchable(name)
            chunks = (max(math.ceil(len(seeds) / BATCH_SIZE), min(len(seeds), workers))
                      if batch else max(1, min(len(seeds), workers * 2)))
            tasks += [(name, spec, [int(x) for x in part], batch)
                      for part in np.array_split(np.asarray(seeds), chunks) if len(part)]
    bar = _progress(len(tasks), progress)
    results: list[Episode] = []
    if workers <= 1:
        for task in tasks:
            results.extend(_worker(task))
            bar.update(1)
    else:
        context = mp.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=context) as pool:
            for episodes in pool.map(_worker, tasks):
                results.extend(episodes)
                bar.update(1)
    bar.close()
    return results


def _progress(total: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc="episodes", unit="task", disable=not enabled)


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def summarise(episodes: Iterable[Episode]) -> list[dict[str, Any]]:
    """One row per (env, policy): means of each metric and the success interval."""
    groups: dict[tuple[str, str], list[Episode]] = {}
    for e in episodes:
        groups.setdefault((e.env, e.policy), []).append(e)
    rows = []
    for (env, policy), eps in groups.items():
        n, wins = len(eps), sum(e.success for e in eps)
        low, high = wilson_interval(wins, n)
        row: dict[str, Any] = {"env": env, "policy": policy, "episodes": n,
                               "success_rate": wins / n, "success_low": low,
                               "success_high": high}
        for metric in METRICS[1:]:
            values = np.array([getattr(e, metric) for e in eps], dtype=float)
            finite = values[np.isfinite(values)]
            row[metric] = float(finite.mean()) if finite.size else math.inf
        failures: dict[str, int] = {}
        for e in eps:
            if e.failure:
                failures[e.failure] = failures.get(e.failure, 0) + 1
        row["failures"] = failures
        rows.append(row)
    return rows


_COLUMNS = (("policy", "policy", "{}"), ("success_rate", "success", "{:.0%}"),
            ("distance_m", "distance m", "{:.2f}"), ("mean_speed_mps", "speed m/s", "{:.3f}"),
            ("rms_roll_deg", "RMS roll deg", "{:.2f}"), ("max_roll_deg", "max roll deg",
                                                          "{:.2f}"),
            ("cone_violation_rate", "cone viol.", "{:.3f}"), ("mean_slip_mps", "slip m/s",
                                                               "{:.4f}"),
            ("thrust_impulse_ns", "impulse N s", "{:.1f}"), ("thrust_energy_j", "EDF energy J",
                                                              "{:.0f}"),
            ("cost_of_transport", "CoT", "{:.1f}"), ("control_time_us", "control us",
                                                     "{:.0f}"))


def markdown_table(rows: list[dict[str, Any]]) -> str:
    out = []
    for env in dict.fromkeys(r["env"] for r in rows):
        out.append(f"### {env}\n")
        out.append("| " + " | ".join(h for _, h, _ in _COLUMNS) + " | 95 % CI | failures |")
        out.append("|" + "---|" * (len(_COLUMNS) + 2))
        for r in (r for r in rows if r["env"] == env):
            cells = [fmt.format(r[key]) for key, _, fmt in _COLUMNS]
            ci = f"{r['success_low']:.0%}-{r['success_high']:.0%}"
            out.append("| " + " | ".join(cells) + f" | {ci} | {r['failures'] or '-'} |")
        out.append("")
    return "\n".join(out)


def write_report(episodes: list[Episode], out_dir: Path) -> dict[str, Path]:
    """results.md, results.csv (one row per episode), results.json (summary and episodes)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = summarise(episodes)
    paths = {"markdown": out_dir / "results.md", "csv": out_dir / "results.csv",
             "json": out_dir / "results.json"}
    paths["markdown"].write_text(markdown_table(rows))
    with open(paths["csv"], "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(asdict(episodes[0])))
        writer.writeheader()
        for e in episodes:
            writer.writerow(asdict(e))
    paths["json"].write_text(json.dumps({"summary": rows,
                                         "episodes": [asdict(e) for e in episodes]},
                                        indent=1, default=_json_default))
    return paths


def _json_default(value: Any) -> Any:
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return str(value)


def plot_comparison(rows: list[dict[str, Any]], out_dir: Path) -> Path:
    """Bars of the main metrics per policy, one figure per env."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = ("success_rate", "distance_m", "rms_roll_deg", "cone_violation_rate",
               "thrust_energy_j")
    envs = list(dict.fromkeys(r["env"] for r in rows))
    fig, axes = plt.subplots(len(envs), len(metrics), figsize=(3.2 * len(metrics),
                                                              2.8 * len(envs)), squeeze=False)
    for i, env in enumerate(envs):
        sub = [r for r in rows if r["env"] == env]
        names = [Path(r["policy"]).name or r["policy"] for r in sub]
        for j, metric in enumerate(metrics):
            ax = axes[i, j]
            ax.bar(names, [r[metric] for r in sub], color="tab:blue")
            ax.set_title(metric.replace("_", " "), fontsize=9)
            ax.tick_params(axis="x", labelrotation=30, labelsize=7)
        axes[i, 0].set_ylabel(env, fontsize=8)
    fig.tight_layout()
    path = out_dir / "comparison.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_traces(traces: dict[str, Trace], out_dir: Path, title: str) -> Path:
    """Roll, lateral position, thrust and foot forces against time, one line per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(8, 8))
    for name, tr in traces.items():
        label = Path(name).name or name
        axes[0].plot(tr.t, tr.roll_deg, label=label, linewidth=1)
        axes[1].plot(tr.t, tr.y_m, linewidth=1)
        axes[2].plot(tr.t, np.sum(tr.thrust_n, axis=1), linewidth=1)
        axes[3].plot(tr.t, np.sum(tr.normal_n, axis=1), linewidth=1)
    for ax, label in zip(axes, ("roll (deg)", "lateral y (m)", "total thrust (N)",
                                "total foot normal force (N)")):
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = out_dir / "traces.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def record_showcase(policy_names: list[str], spec: EnvSpec, seed: int, out_dir: Path,
                    video: bool, width: int = 480, height: int = 352) -> dict[str, Any]:
    """One episode per policy with its time series (and frames when ``video``)."""
    import gymnasium as gym

    import husky_gym  # noqa: F401
    from husky_gym import policies

    traces: dict[str, Trace] = {}
    videos: list[Path] = []
    for name in policy_names:
        kwargs = env_kwargs_for(name, spec)
        if video:
            kwargs.update(render_mode="rgb_array", width=width, height=height)
        env = gym.make(spec.env_id, **kwargs)
        frames: list | None = [] if video else None
        _, trace = run_episode(env, policies.make(name, env), seed, trace=True, frames=frames,
                               frame_every=_FRAME_EVERY)
        traces[name] = trace
        if frames:
            fps = env.unwrapped.metadata["render_fps"] // _FRAME_EVERY
            videos.append(_write_video(frames, out_dir, name, fps=fps))
        env.close()
    plot = plot_traces(traces, out_dir, f"{spec.label}, seed {seed}")
    return {"traces": plot, "videos": videos}


def _write_video(frames: list, out_dir: Path, name: str, fps: int) -> Path:
    import imageio.v3 as iio

    stem = (Path(name).name or name).replace("/", "_")
    try:
        path = out_dir / f"{stem}.mp4"
        iio.imwrite(path, np.stack(frames), fps=fps, codec="libx264")
    except Exception:  # no ffmpeg plugin: a GIF needs only pillow
        path = out_dir / f"{stem}.gif"
        iio.imwrite(path, np.stack(frames), duration=1000 / fps, loop=0)
    return path
