"""Run the open-loop Bezier gait on the MuJoCo model, with or without the roll PID on the EDFs.

    python -m husky_gym.locomotion.walk --scene {flat,beam} --thrust {none,pid} --seconds 10 \
        [--gait trot|pace|walk|narrow_trot] [--plots DIR]

Prints one JSON line: distance_m, duration_s, fell (and failure: why), max_abs_roll_deg,
rms_roll_deg, self_contacts (most at once), min_foot_normal_force_n (lowest normal force of a
foot in mid-stance, 20-80 % of its stance, after the first gait cycle), mean_thrust_n, and the
joint sweeps (peak-to-peak, deg, mean over legs) over the whole gait and over stance only.
With --plots it writes the thesis-style figures (roll error, foot normal forces, thrust, joint
angles, CoM position against time) and a snapshot from the tracking camera half way through.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from husky_gym.control.roll_pid import RollPID, RollPIDGains, inverted_pendulum_roll
from husky_gym.locomotion.gaits import GAITS, gait
from husky_gym.locomotion.pipeline import LegPipeline
from husky_gym.robot import names
from husky_gym.robot.model import build_model
from husky_gym.robot.params import SCENES, RobotParams, SceneParams
from husky_gym.sim import HuskySim

THRUST_MODES = ("none", "pid")
DEFAULT_GAIT = {"flat": "trot", "beam": "narrow_trot"}
CONTROL_DT_S = 0.01  # 100 Hz, as the gait and PID run on the robot
MIN_TRUNK_CLEARANCE_M = 0.3  # trunk this close to its support surface: fallen
MAX_ROLL_RAD = np.radians(60.0)
BEAM_DROP_M = 0.05  # a foot this far below the beam top has left the beam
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


def _mid_stance(pipeline: LegPipeline) -> np.ndarray:
    """(4,) feet well inside their scheduled stance in the gait (half steps excluded)."""
    table = pipeline.scheduler.table
    if table is None or pipeline.timing.block[0] < 0:
        return np.zeros(4, dtype=bool)
    since_touchdown = (pipeline.phase[0] - np.asarray(table.phase) - (1 - table.duty)) % 1.0
    frac = since_touchdown / table.duty
    return pipeline.stance[0] & (frac > _MID_STANCE[0]) & (frac < _MID_STANCE[1])


def _failure(sim: HuskySim, scene: SceneParams) -> str | None:
    if not sim.state_is_finite():
        return "physics_diverged"
    support = scene.support_height_m
    if sim.trunk_position()[2] < support + MIN_TRUNK_CLEARANCE_M:
        return "trunk_low"
    if abs(sim.trunk_rpy()[0]) > MAX_ROLL_RAD:
        return "roll_limit"
    if scene.name == "beam" and sim.foot_positions_world()[:, 2].min() < support - BEAM_DROP_M:
        return "left_beam"
    return None


def walk(scene: str = "flat", thrust: str = "pid", seconds: float = 10.0,
         gait_name: str | None = None, robot: RobotParams | None = None,
         scene_params: SceneParams | None = None,
         snapshot_at_s: float | None = None) -> tuple[dict, WalkLog]:
    """Walk the open-loop gait for ``seconds``; returns the summary and the time series.

    With ``snapshot_at_s`` the log also holds one RGB frame from the tracking camera.
    """
    if thrust not in THRUST_MODES:
        raise ValueError(f"thrust must be one of {THRUST_MODES}, got {thrust!r}")
    if not seconds > 0:
        raise ValueError(f"seconds must be > 0, got {seconds!r}")
    robot = RobotParams() if robot is None else robot
    scene_params = SceneParams(name=scene) if scene_params is None else scene_params
    gait_name = DEFAULT_GAIT[scene_params.name] if gait_name is None else gait_name
    table = gait(gait_name)
    sim = HuskySim(build_model(robot, scene_params))
    sim.reset()
    frame_skip = int(round(CONTROL_DT_S / sim.timestep))
    pipeline = LegPipeline(table, robot, CONTROL_DT_S, seconds)
    sim.set_joint_targets(pipeline.reset()[0])
    pid = RollPID(RollPIDGains(), robot.thruster.max_thrust_n, CONTROL_DT_S)
    log = WalkLog()
    x0 = sim.trunk_position()[0]
    self_contacts, failure = 0, None
    snapshot_tick = None if snapshot_at_s is None else int(snapshot_at_s / CONTROL_DT_S)
    for tick in range(int(round(seconds / CONTROL_DT_S))):
        # The beam runs along world x through y = 0: the path frame is the world frame.
        sim.set_joint_targets(pipeline.step(path_offset_m=sim.trunk_position()[1],
                                            path_heading_rad=sim.trunk_rpy()[2])[0])
        feet = sim.foot_positions_world()
        stance = pipeline.stance[0]
        support = feet[stance].mean(axis=0) if stance.any() else feet.mean(axis=0)
        error = inverted_pendulum_roll(sim.com_position(), support)
        if thrust == "pid":
            sim.set_thrust(pid.command(error, sim.trunk_angvel_body()[0])[0])
        for _ in range(frame_skip):
            sim.step()
            self_contacts = max(self_contacts, sim.self_contact_count())
        normal, _ = sim.foot_contact_forces()
        log.t.append(sim.time)
        log.roll_error.append(error)
        log.roll.append(sim.trunk_rpy()[0])
        log.normal_force.append(normal)
        log.thrust.append(sim.thrust())
        log.joints.append(sim.joint_positions())
        log.com.append(sim.com_position())
        log.mid_stance.append(_mid_stance(pipeline))
        if tick == snapshot_tick:
            from husky_gym.sim.render import FrameRenderer

            renderer = FrameRenderer(sim.model)
            log.snapshot = renderer.rgb(sim.data)
            renderer.close()
        failure = _failure(sim, scene_params)
        if failure:
            break
    return _summary(sim, scene_params, gait_name, thrust, x0, failure, self_contacts,
                    log), log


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


def _summary(sim: HuskySim, scene: SceneParams, gait_name: str, thrust: str, x0: float,
             failure: str | None, self_contacts: int, log: WalkLog) -> dict:
    a = log.arrays()
    roll = a["roll"]
    in_gait = a["t"] >= gait(gait_name).period_s  # after the start transition
    loaded = a["normal_force"][a["mid_stance"] & in_gait[:, None]]
    return {
        "scene": scene.name, "gait": gait_name, "thrust": thrust,
        "distance_m": round(float(sim.trunk_position()[0] - x0), 4),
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
    parser = argparse.ArgumentParser(prog="python -m husky_gym.locomotion.walk",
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
        scene = SceneParams(name=args.scene, beam_width_m=args.beam_width)
        summary, log = walk(args.scene, args.thrust, args.seconds, args.gait,
                            scene_params=scene,
                            snapshot_at_s=None if args.plots is None else args.seconds / 2)
    except ValueError as err:
        parser.error(str(err))
    if args.plots is not None:
        title = f"{summary['gait']} on {args.scene}, thrust {args.thrust}"
        summary["plots"] = [str(p) for p in write_plots(log, args.plots, title)]
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
