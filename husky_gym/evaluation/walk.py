"""Walk the open-loop Bezier gait in the env, with or without the roll PID on the EDFs.

    python -m husky_gym.evaluation.walk --scene {flat,beam} --thrust {none,pid} --seconds 10 \
        [--gait trot|pace|walk|narrow_trot] [--beam-width M] [--plots DIR]

The walk is an episode of ``HuskyWalk-v1`` (flat) or ``HuskyNarrowPath-v1`` (beam): the
open-loop policy (zero action, every EDF off) or the ``pid`` policy, so it ends as an episode
of the env does (``info["failure"]``). Prints one JSON line: distance_m, duration_s, fell (and
failure: why), max_abs_roll_deg, rms_roll_deg, self_contacts (most at once, read after each
control step), min_foot_normal_force_n (lowest normal force of a foot in mid-stance, 20-80 %
of its stance, after the first gait cycle), mean_thrust_n, and the joint sweeps (peak-to-peak,
deg, mean over legs) over the whole gait and over stance only. With --plots it writes the
thesis-style figures (roll error, foot normal forces, thrust, joint angles, CoM position
against time) and a snapshot from the tracking camera half way through.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

import husky_gym  # noqa: F401  (registers the ids)
from husky_gym import policies
from husky_gym.envs.config import DEFAULT_GAIT
from husky_gym.locomotion.gaits import GAITS, GaitTable, gait
from husky_gym.robot import names
from husky_gym.robot.params import SCENES, SceneParams

THRUST_MODES = ("none", "pid")
ENV_OF_SCENE = {"flat": "HuskyWalk-v1", "beam": "HuskyNarrowPath-v1"}
# Only mid-stance counts for the minimum foot force: touch-down and lift-off pass through zero.
_MID_STANCE = (0.2, 0.8)


@dataclass
class WalkLog:
    """Time series of one walk, one row per control tick."""

    t: list[float] = field(default_factory=list)
    roll_error: list[float] = field(default_factory=list)
    roll: list[float] = field(default_factory=list)
    normal_force: list[np.ndarray] = field(default_factory=list)
    thrust: list[np.ndarray] = field(default_factory=list)
    joints: list[np.ndarray] = field(default_factory=list)
    com: list[np.ndarray] = field(default_factory=list)
    mid_stance: list[np.ndarray] = field(default_factory=list)
    snapshot: np.ndarray | None = None

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.__dict__.items() if k != "snapshot"}


def _mid_stance(table: GaitTable, info: dict, t: float) -> np.ndarray:
    """(4,) feet well inside their scheduled stance in the gait (the start half step, before
    the first cycle, excluded)."""
    if t < table.period_s / 2.0:
        return np.zeros(4, dtype=bool)
    since_touchdown = (info["gait_phase"] - np.asarray(table.phase) - (1 - table.duty)) % 1.0
    frac = since_touchdown / table.duty
    return info["stance"] & (frac > _MID_STANCE[0]) & (frac < _MID_STANCE[1])


def walk(scene: str = "flat", thrust: str = "pid", seconds: float = 10.0,
         gait_name: str | None = None, beam_width_m: float = SceneParams.beam_width_m,
         snapshot_at_s: float | None = None) -> tuple[dict, WalkLog]:
    """Walk the open-loop gait for ``seconds`` (one env episode); the summary and the series.

    With ``snapshot_at_s`` the log also holds one RGB frame from the tracking camera.
    """
    if scene not in SCENES:
        raise ValueError(f"scene must be one of {SCENES}, got {scene!r}")
    if thrust not in THRUST_MODES:
        raise ValueError(f"thrust must be one of {THRUST_MODES}, got {thrust!r}")
    if not seconds > 0:
        raise ValueError(f"seconds must be > 0, got {seconds!r}")
    gait_name = DEFAULT_GAIT[scene] if gait_name is None else gait_name
    kwargs = {"gait": gait_name, "action_mode": "wrench", "reset_noise_scale": 0.0}
    if scene == "beam":
        kwargs["beam_width"] = beam_width_m
    if thrust == "none":
        kwargs["bias_thrust"] = 0.0  # the EDFs off
    env = gym.make(ENV_OF_SCENE[scene], max_episode_steps=10**9, **kwargs)
    husky = env.unwrapped
    policy = policies.make("open-loop" if thrust == "none" else "pid", env)
    table = gait(gait_name)
    obs, info = env.reset(seed=0)
    policy.reset(0)
    joints = husky.layout.slices["joint_positions"]
    log = WalkLog()
    x0 = info["x_position"]
    self_contacts = 0
    ticks = int(round(seconds / husky.dt))
    snapshot_tick = None if snapshot_at_s is None else int(snapshot_at_s / husky.dt)
    for tick in range(ticks):
        obs, _, terminated, _, info = env.step(policy.act(obs, info))
        t = (tick + 1) * husky.dt
        self_contacts = max(self_contacts, husky.sim.self_contact_count())
        log.t.append(t)
        log.roll_error.append(info["roll_error"])
        log.roll.append(info["roll"])
        log.normal_force.append(info["foot_normal_force"])
        log.thrust.append(info["thrust"])
        log.joints.append(obs[joints])
        log.com.append(husky.sim.com_position())
        log.mid_stance.append(_mid_stance(table, info, t))
        if tick == snapshot_tick:
            from husky_gym.sim.render import FrameRenderer

            renderer = FrameRenderer(husky.sim.model)
            log.snapshot = renderer.rgb(husky.sim.data)
            renderer.close()
        if terminated:
            break
    summary = _summary(scene, gait_name, thrust, info["x_position"] - x0, info["failure"],
                       self_contacts, log)
    env.close()
    return summary, log


def _joint_sweeps_deg(joints: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """Peak-to-peak range of each joint kind over the ticks in ``mask`` (ticks x 4 legs),
    averaged over the legs, deg."""
    per_leg = joints.reshape(len(joints), 4, 3)
    ptp = []
    for leg in range(4):
        rows = per_leg[mask[:, leg], leg]
        ptp.append(np.ptp(rows, axis=0) if len(rows) else np.zeros(3))
    mean = np.degrees(np.mean(ptp, axis=0))
    return {kind: round(float(v), 2) for kind, v in zip(names.JOINT_KINDS, mean)}


def _summary(scene: str, gait_name: str, thrust: str, distance_m: float,
             failure: str | None, self_contacts: int, log: WalkLog) -> dict:
    a = log.arrays()
    roll = a["roll"]
    in_gait = a["t"] >= gait(gait_name).period_s  # after the start transition
    loaded = a["normal_force"][a["mid_stance"] & in_gait[:, None]]
    return {
        "scene": scene, "gait": gait_name, "thrust": thrust,
        "distance_m": round(float(distance_m), 4),
        "duration_s": round(float(a["t"][-1]), 3),
        "fell": failure is not None, "failure": failure,
        "max_abs_roll_deg": round(float(np.degrees(np.abs(roll).max())), 3),
        "rms_roll_deg": round(float(np.degrees(np.sqrt(np.mean(roll**2)))), 3),
        "self_contacts": self_contacts,
        "min_foot_normal_force_n": round(float(loaded.min()) if loaded.size else 0.0, 3),
        "mean_thrust_n": round(float(a["thrust"].sum(axis=1).mean()), 3),
        "joint_sweep_deg": _joint_sweeps_deg(a["joints"], np.tile(in_gait[:, None], (1, 4))),
        "stance_joint_sweep_deg": _joint_sweeps_deg(a["joints"], a["mid_stance"]),
    }


def write_plots(log: WalkLog, out_dir: Path, title: str) -> list[Path]:
    """Thesis-style figures of one walk as PNG files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = log.arrays()
    t = a["t"]
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = {
        "roll_error": [("inverted-pendulum roll error (deg)", np.degrees(a["roll_error"]), None),
                       ("trunk roll (deg)", np.degrees(a["roll"]), None)],
        "foot_forces": [(f"{leg} normal force (N)", a["normal_force"][:, i], None)
                        for i, leg in enumerate(names.LEGS)],
        "thrust": [(f"{leg} EDF thrust (N)", a["thrust"][:, i], None)
                   for i, leg in enumerate(names.LEGS)],
        "joint_angles": [(f"{kind} (deg)", np.degrees(a["joints"][:, i::3]), list(names.LEGS))
                         for i, kind in enumerate(names.JOINT_KINDS)],
        "com_position": [(f"CoM {axis} (m)", a["com"][:, i], None)
                         for i, axis in enumerate("xyz")],
    }
    paths = []
    for name, panels in figures.items():
        fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(8, 1.9 * len(panels)))
        for ax, (label, values, legend) in zip(np.atleast_1d(axes), panels):
            ax.plot(t, values, linewidth=1)
            ax.set_ylabel(label, fontsize=8)
            ax.grid(alpha=0.3)
            if legend:
                ax.legend(legend, fontsize=7, ncol=4, loc="upper right")
        np.atleast_1d(axes)[-1].set_xlabel("time (s)")
        fig.suptitle(f"{title}: {name.replace('_', ' ')}", fontsize=10)
        fig.tight_layout()
        path = out_dir / f"{name}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    if log.snapshot is not None:
        import imageio.v3 as iio

        path = out_dir / "snapshot.png"
        iio.imwrite(path, log.snapshot)
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m husky_gym.evaluation.walk",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="flat", choices=SCENES)
    parser.add_argument("--thrust", default="pid", choices=THRUST_MODES)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--gait", default=None, choices=sorted(GAITS),
                        help="default: trot on flat, narrow_trot on the beam")
    parser.add_argument("--beam-width", type=float, default=SceneParams.beam_width_m)
    parser.add_argument("--plots", type=Path, default=None, help="folder for PNG figures")
    args = parser.parse_args(argv)
    try:
        summary, log = walk(args.scene, args.thrust, args.seconds, args.gait,
                            beam_width_m=args.beam_width,
                            snapshot_at_s=None if args.plots is None else args.seconds / 2)
    except ValueError as err:
        parser.error(str(err))
    if args.plots is not None:
        title = f"{summary['gait']} on {args.scene}, thrust {args.thrust}"
        summary["plots"] = [str(p) for p in write_plots(log, args.plots, title)]
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
