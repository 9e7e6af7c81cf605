"""The open-loop leg pipeline: gait scheduler, residual foot offsets, IK, saturation, rate limit.

One control tick turns the gait clock into 12 joint position targets for the servos (leg-major,
HF HS knee per leg, rad). Residual offsets (4, 3) in hip frames [m] are added to the Bezier foot
targets before IK; a zero residual gives the open-loop gait exactly.
"""

from __future__ import annotations

import math

import numpy as np

from husky_gym.locomotion.gaits import GaitTable
from husky_gym.locomotion.kinematics import LegKinematics
from husky_gym.locomotion.limits import RateLimiter
from husky_gym.locomotion.scheduler import GaitScheduler, GaitTiming
from husky_gym.robot.params import RobotParams


def leg_kinematics(robot: RobotParams) -> LegKinematics:
    """The leg model of the robot's parameter source."""
    lower, upper = np.array(robot.leg.joint_range_rad).T
    return LegKinematics(robot.leg.thigh_length_m, robot.leg.shank_length_m, lower, upper)


def neutral_stance(robot: RobotParams) -> np.ndarray:
    """(4, 3) rest foot positions in hip frames: straight under each hip at the stance depth."""
    return np.tile([0.0, 0.0, -robot.leg.stance_depth_m], (4, 1))


def cycles_for(table: GaitTable, seconds: float) -> int:
    """Whole gait cycles whose schedule (half steps included) lasts at least ``seconds``."""
    return max(1, math.ceil(seconds / table.period_s - 1.0))


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """Quintic 0 -> 1 on [0, 1] with zero slope and curvature at both ends."""
    return x**3 * (10.0 - 15.0 * x + 6.0 * x * x)


class PathPlacement:
    """Steers the swing feet so the gait stays on the path's centre line.

    An open-loop gait on a beam has nothing that holds it over the beam: a small lateral velocity
    or heading error carries the robot off (the open-loop narrow trot drifts 6 mm/s sideways and
    leaves the beam after 7 s). Each swing therefore aims at a lateral offset (hip frames, m)
    made of two parts, measured against the path: the trunk's lateral offset from the centre
    line and its heading along it. Stance feet keep the offset they landed with, so nothing
    slides on the ground.

    - Lateral: ``-gain`` x offset. A full correction every step overshoots (the trunk keeps
      moving while the foot swings); a fraction pulls the gait back over a few steps.
    - Heading: ``+heading_gain`` x landing x x tan(heading): the front feet land towards the
      side the trunk points to and the hind feet to the other side. The sign was set by
      experiment: from a 3 deg heading error this turns the trunk back to 0 in 2.5 s, while
      landing the feet geometrically on the line (the opposite sign) turned it further until it
      fell after 2.9 s. The heading used is averaged over about one gait period, because the
      trot rocks the trunk in yaw every half cycle and placing feet against the rocking pumps it.
    """

    def __init__(self, table: GaitTable, hip_offsets_m: np.ndarray, control_dt: float,
                 gain: float = 0.2, heading_gain: float = 1.0) -> None:
        for name, value in (("gain", gain), ("heading_gain", heading_gain)):  # dimensionless
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise ValueError(f"{name} must be in [0, 1], got {value!r}")
        self.table = table
        self.gain = gain
        self.heading_gain = heading_gain
        self._smoothing = min(1.0, control_dt / table.period_s)
        self.hip_x = np.asarray(hip_offsets_m)[:, 0]
        self.landing_x = self.hip_x + table.step_length_m * table.duty / 2.0
        self.reset()

    def reset(self) -> None:
        self._heading: float | None = None
        self.offset = np.zeros(4)
        self._lift_offset = np.zeros(4)
        self._was_stance = np.ones(4, dtype=bool)

    def update(self, timing: GaitTiming, lateral_offset_m: float,
               heading_rad: float) -> np.ndarray:
        if self._heading is None:
            self._heading = heading_rad
        self._heading += (heading_rad - self._heading) * self._smoothing
        heading_rad = self._heading
        stance = np.asarray(timing.stance)
        lifted = self._was_stance & ~stance
        self._lift_offset[lifted] = self.offset[lifted]
        self._was_stance = stance.copy()
        if timing.done or stance.all():
            return self.offset.copy()
        if timing.block < 0:  # half steps: one swing over the whole half step
            progress = np.full(4, timing.s)
        else:
            since_lift = (timing.phase - np.asarray(self.table.phase)) % 1.0
            progress = np.clip(since_lift / (1.0 - self.table.duty), 0.0, 1.0)
        target = (-self.gain * lateral_offset_m
                  + self.heading_gain * self.landing_x * math.tan(heading_rad))
        swing = ~stance
        blend = _smoothstep(progress[swing])
        self.offset[swing] = self._lift_offset[swing] + (target[swing]
                                                         - self._lift_offset[swing]) * blend
        return self.offset.copy()


class LegPipeline:
    """Gait scheduler -> (+ residual) -> IK -> saturation and rate limit, per control tick."""

    def __init__(self, table: GaitTable, robot: RobotParams, control_dt: float,
                 seconds: float) -> None:
        self.robot = robot
        self.control_dt = control_dt
        self.kinematics = leg_kinematics(robot)
        self.scheduler = GaitScheduler(table, neutral_stance(robot), cycles_for(table, seconds))
        self.limiter = RateLimiter(control_dt, robot.servo.max_speed_rad_s,
                                   self.kinematics.joint_lower, self.kinematics.joint_upper)
        self.placement = (PathPlacement(table, np.array(robot.hip_positions_m()), control_dt)
                          if table.on_centre_line else None)
        self.reset()

    def reset(self) -> np.ndarray:
        """Back to t = 0; returns the joint targets of the rest stance, (12,)."""
        targets, self.timing = self.scheduler.reset()
        if self.placement is not None:
            self.placement.reset()
        self.foot_targets = targets
        q, _ = self.kinematics.inverse(targets)
        self.command = self.limiter.reset(q).ravel()
        self.reachable = np.ones(4, dtype=bool)
        return self.command.copy()

    def step(self, residual_m: np.ndarray | None = None, path_offset_m: float = 0.0,
             path_heading_rad: float = 0.0) -> np.ndarray:
        """Advance one control period; returns the 12 joint targets (rad) for the servos.

        ``residual_m`` (4, 3) is added to the foot targets [m, hip frames]. For gaits on the
        centre line, ``path_offset_m`` and ``path_heading_rad`` are the trunk's lateral offset
        from the path's centre line and its heading relative to the path.
        """
        targets, self.timing = self.scheduler.step(self.control_dt)
        if self.placement is not None:
            targets[:, 1] += self.placement.update(self.timing, path_offset_m, path_heading_rad)
        if residual_m is not None:
            targets = targets + residual_m
        self.foot_targets = targets
        q, self.reachable = self.kinematics.inverse(targets)
        self.command = self.limiter(q).ravel()
        return self.command.copy()

    @property
    def stance(self) -> np.ndarray:
        """(4,) scheduled stance flags of the current tick."""
        return np.asarray(self.timing.stance)

    @property
    def phase(self) -> float:
        return float(self.timing.phase)

    @property
    def done(self) -> bool:
        return bool(self.timing.done)

    def __repr__(self) -> str:
        return f"LegPipeline(t={self.timing.t:.3f} s, dt={self.control_dt} s)"


__all__ = ["LegPipeline", "GaitTiming", "leg_kinematics", "neutral_stance", "cycles_for"]
