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
        self._lift_offset = [0.0] * 4
        self._was_stance = [True] * 4
        self._lift_phase = np.asarray(self.table.phase, dtype=float).tolist()

    def update(self, timing: GaitTiming, lateral_offset_m: float,
               heading_rad: float) -> np.ndarray:
        # Four feet: the per-foot arithmetic runs on floats (numpy's per-call cost dwarfs it);
        # the smoothstep stays in numpy, whose power rounds differently from Python's.
        if self._heading is None:
            self._heading = heading_rad
        self._heading += (heading_rad - self._heading) * self._smoothing
        heading_rad = self._heading
        stance = np.asarray(timing.stance).tolist()
        offset, lift = self.offset.tolist(), self._lift_offset
        for i, (was, now) in enumerate(zip(self._was_stance, stance)):
            if was and not now:
                lift[i] = offset[i]
        self._was_stance = stance
        if timing.done or all(stance):
            return self.offset.copy()
        if timing.block < 0:  # half steps: one swing over the whole half step
            progress = [timing.s] * 4
        else:
            width = 1.0 - self.table.duty
            progress = [min(max(((timing.phase - lift_phase) % 1.0) / width, 0.0), 1.0)
                        for lift_phase in self._lift_phase]
        lateral = -self.gain * lateral_offset_m
        tan_heading = math.tan(heading_rad)
        landing_x = self.landing_x.tolist()
        swing = [i for i, on_ground in enumerate(stance) if not on_ground]
        blend = _smoothstep(np.array([progress[i] for i in swing])).tolist()
        for i, b in zip(swing, blend):
            target = lateral + self.heading_gain * landing_x[i] * tan_heading
            offset[i] = lift[i] + (target - lift[i]) * b
        self.offset = np.array(offset)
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
             path_heading_rad: float = 0.0, rate: float = 1.0) -> np.ndarray:
        """Advance one control period; returns the 12 joint targets (rad) for the servos.

        ``residual_m`` (4, 3) is added to the foot targets [m, hip frames]. For gaits on the
        centre line, ``path_offset_m`` and ``path_heading_rad`` are the trunk's lateral offset
        from the path's centre line and its heading relative to the path. ``rate`` (>= 0)
        scales the gait's clock over this period: 0.5 walks the same steps at half the cadence
        and half the speed, 0 holds the current targets.
        """
        if not 0.0 <= rate < float("inf"):
            raise ValueError(f"rate must be a finite number >= 0, got {rate!r}")
        return self._step(residual_m, path_offset_m, path_heading_rad, rate, checked=True)

    def step_unchecked(self, residual_m: np.ndarray | None, path_offset_m: float,
                       path_heading_rad: float, rate: float = 1.0) -> np.ndarray:
        """:meth:`step` without input validation in IK and the rate limiter, for callers whose
        inputs are finite by construction: a (4, 3) float residual of at most metres (the env
        clips its actions), finite path measurements and a rate >= 0. The same result."""
        return self._step(residual_m, path_offset_m, path_heading_rad, rate, checked=False)

    def _step(self, residual_m: np.ndarray | None, path_offset_m: float,
              path_heading_rad: float, rate: float, checked: bool) -> np.ndarray:
        targets, self.timing = self.scheduler.step(self.control_dt * rate)
        if self.placement is not None:
            targets[:, 1] += self.placement.update(self.timing, path_offset_m, path_heading_rad)
        if residual_m is not None:
            targets = targets + residual_m
        self.foot_targets = targets
        if checked:
            q, self.reachable = self.kinematics.inverse(targets)
            self.command = self.limiter(q).ravel()
        else:
            q, self.reachable = self.kinematics.inverse_unchecked(targets)
            self.command = self.limiter.limit_unchecked(q).ravel()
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
