"""The open-loop leg pipeline: gait scheduler, residual foot offsets, IK, saturation, rate limit.

One control tick turns each robot's gait clock into 12 joint position targets for its servos
(leg-major, HF HS knee per leg, rad), for a batch of N robots at once: joints (N, 12), feet
(N, 4, 3) in hip frames [m], legs FR, FL, BR, BL. Residual offsets (N, 4, 3) are added to the
Bezier foot targets before IK; a zero residual gives the open-loop gait exactly. Every step is
elementwise per robot (or one fixed-shape product per robot), so robot k of a batch gets the
bits a batch of one fed its inputs gets.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from husky_gym.compiled import clip, kernel, record
from husky_gym.locomotion.gaits import GaitTable
from husky_gym.locomotion.kinematics import LegKinematics
from husky_gym.locomotion.limits import RateLimiter
from husky_gym.locomotion.scheduler import GaitScheduler, GaitTiming
from husky_gym.robot.params import GRAVITY_MPS2, RobotParams

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def leg_kinematics(robot: RobotParams) -> LegKinematics:
    """The leg model of the robot's parameter source."""
    lower, upper = np.array(robot.leg.joint_range_rad).T
    return LegKinematics(robot.leg.thigh_length_m, robot.leg.shank_length_m, lower, upper)


def neutral_stance(robot: RobotParams, width_m: float | None = None) -> np.ndarray:
    """(4, 3) rest foot positions in hip frames at the stance depth: straight under each hip,
    or with ``width_m`` the left and right feet that far apart, centred under the trunk."""
    rest = np.tile([0.0, 0.0, -robot.leg.stance_depth_m], (4, 1))
    if width_m is not None:
        hip_y = np.array(robot.hip_positions_m())[:, 1]
        rest[:, 1] = np.sign(hip_y) * 0.5 * width_m - hip_y
    return rest


def cycles_for(table: GaitTable, seconds: float) -> int:
    """Whole gait cycles whose schedule (half steps included) lasts at least ``seconds``."""
    return max(1, math.ceil(seconds / table.period_s - 1.0))


def capture_offset(velocity_mps: FloatArray, height_m: FloatArray) -> FloatArray:
    """(N,) capture-point offsets [m] of a CoM moving sideways at ``velocity_mps`` (N,) [m/s]
    at ``height_m`` (N,) [m] above its support: v sqrt(h / g), where a foot must land for the
    linear inverted pendulum to come to rest over it (a height below 5 cm counts as 5 cm)."""
    return velocity_mps * np.sqrt(np.maximum(height_m, 0.05) / GRAVITY_MPS2)


@kernel
def _smoothstep(x: float) -> float:  # pragma: no cover - compiled
    """Quintic 0 -> 1 on [0, 1] with zero slope and curvature at both ends (libm's x^3, as
    numpy's power computes it)."""
    return math.pow(x, 3.0) * (10.0 - 15.0 * x + 6.0 * x * x)


class PlacementConstants(NamedTuple):
    """What :class:`PathPlacement`'s kernel and its reference form read of it, fixed at
    construction.

    Attributes:
        smoothing: weight of a tick's heading in the filtered heading (control_dt / period).
        lift_phase: (4,) gait phase at which each foot lifts off.
        swing_width: fraction of the cycle a foot swings (1 - duty).
        gain: lateral gain; heading_x: (4,) heading_gain x landing_x [m].
        depth_m: the legs' depth below the hips [m]; landing_x: (4,) forward distance of each
            foot from the trunk at touch-down [m].
    """

    smoothing: float
    lift_phase: FloatArray
    swing_width: float
    gain: float
    heading_x: FloatArray
    depth_m: float
    landing_x: FloatArray


@kernel
def _placement_rows(heading, heading_rad, stance, was_stance, offset, lift_offset, phase, block,
                    s, lateral, capture, reach, roll, constants):  # pragma: no cover - compiled
    """``PathPlacement.update`` robot by robot: the new heading filter, lift-off offsets and
    offsets (new arrays). ``capture`` and ``reach`` (with ``roll``) are empty when not used."""
    c = constants[0]
    smoothing, lift_phase, swing_width, gain = c.smoothing, c.lift_phase, c.swing_width, c.gain
    heading_x, depth, landing_x = c.heading_x, c.depth_m, c.landing_x
    n, legs = offset.shape
    heading_out = np.empty(n)
    lift_out, offset_out = np.empty((n, legs)), np.empty((n, legs))
    for i in range(n):
        h = heading[i] + (heading_rad[i] - heading[i]) * smoothing
        heading_out[i] = h
        # libm's tan and sin per robot.
        tan_heading = math.tan(h)
        if reach.shape[0]:
            sin_heading, sin_roll = math.sin(heading_rad[i]), math.sin(roll[i])
        for k in range(legs):
            swinging = not stance[i, k]
            lift = offset[i, k] if (was_stance[i, k] and swinging) else lift_offset[i, k]
            lift_out[i, k] = lift
            if not swinging:  # feet on the ground keep their offsets
                offset_out[i, k] = offset[i, k]
                continue
            if block[i] < 0:  # in the half steps each swing lasts the whole half step
                progress = s[i]
            else:
                since_lift = (phase[i] - lift_phase[k]) % 1.0
                progress = clip(since_lift / swing_width, 0.0, 1.0)
            target = -gain * lateral[i] + heading_x[k] * tan_heading
            if capture.shape[0]:
                target = target + capture[i]
            if reach.shape[0]:
                # Where the foot lands with no offset, world y.
                landing = (lateral[i] + depth * sin_roll) + landing_x[k] * sin_heading
                target = clip(target, -reach[i] - landing, reach[i] - landing)
            offset_out[i, k] = lift + (target - lift) * _smoothstep(progress)
    return heading_out, lift_out, offset_out


class PathPlacement:
    """Steers the swing feet so the gait stays on the path's centre line, for N robots.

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

    - Beam edges (``reach_m`` given): each landing stays within ``reach_m`` of the centre line,
      in the world. Where a foot lands with the offset o is predicted from the trunk's lateral
      offset y, its heading psi and its roll phi: y + x sin(psi) + d sin(phi) + o, x the
      foot's forward distance from the trunk at touch-down and d = ``depth_m`` the leg's depth
      below the hips (a rolled trunk swings its legs sideways); o is clipped so that stays
      inside. Without it a push that yaws or rolls the trunk lands a foot off a narrow beam.
    - Capture (``capture_m`` given): an offset added to every landing before the clip, the
      capture point's distance from the trunk (``LegPipeline.step``'s caller computes it).

    State per robot (rows of N): ``heading`` (N,) filtered heading [rad] (``heading_set`` (N,)
    False until the first update after a reset), ``offset`` (N, 4) lateral foot offsets [m],
    ``lift_offset`` (N, 4) each foot's offset at its last lift-off [m], ``was_stance`` (N, 4).
    """

    def __init__(self, table: GaitTable, hip_offsets_m: np.ndarray, control_dt: float,
                 gain: float = 0.2, heading_gain: float = 1.0, n: int = 1,
                 depth_m: float = 0.0) -> None:
        for name, value in (("gain", gain), ("heading_gain", heading_gain)):  # dimensionless
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise ValueError(f"{name} must be in [0, 1], got {value!r}")
        self.table = table
        self.gain = gain
        self.heading_gain = heading_gain
        self.n = _robot_count(n)
        self._smoothing = min(1.0, control_dt / table.period_s)
        self.hip_x = np.asarray(hip_offsets_m)[:, 0]
        self.landing_x = self.hip_x + table.step_length_m * table.duty / 2.0
        self._heading_x = self.heading_gain * self.landing_x  # (4,) [m]
        self.depth_m = float(depth_m)
        self.constants = PlacementConstants(
            self._smoothing, np.asarray(self.table.phase, dtype=np.float64),
            1.0 - self.table.duty, self.gain, self._heading_x, self.depth_m, self.landing_x)
        self.record = record(self.constants)  # what the kernel takes (compiled.record)
        self.heading = np.zeros(self.n)
        self.heading_set = np.zeros(self.n, dtype=bool)
        self.offset = np.zeros((self.n, 4))
        self.lift_offset = np.zeros((self.n, 4))
        self.was_stance = np.ones((self.n, 4), dtype=bool)
        self._fresh = True  # some robot has no filtered heading yet

    def reset(self, mask: ArrayLike | None = None) -> None:
        """Forget the heading and the offsets of the robots where mask (N,) is True (all: None)."""
        rows = _rows(mask, self.n)
        self.heading[rows] = 0.0
        self.heading_set[rows] = False
        self.offset[rows] = 0.0
        self.lift_offset[rows] = 0.0
        self.was_stance[rows] = True
        self._fresh = True

    def update(self, timing: GaitTiming, lateral_offset_m: FloatArray,
               heading_rad: FloatArray, roll_rad: FloatArray | None = None,
               reach_m: FloatArray | None = None,
               capture_m: FloatArray | None = None) -> FloatArray:
        """Lateral foot offsets (N, 4) [m] for this tick, from (N,) timing arrays, the trunk's
        lateral offsets from the centre line (N,) [m] and its headings along the path (N,)
        [rad]; with ``reach_m`` (N,) [m] the landings stay that close to the centre line, which
        needs the trunk's roll ``roll_rad`` (N,) [rad]; ``capture_m`` (N,) [m] is added to each
        landing. Inputs are trusted (the pipeline validates them)."""
        if self._fresh:  # a robot's first heading after a reset starts its filter
            np.copyto(self.heading, heading_rad, where=~self.heading_set)
            self.heading_set[:] = True
            self._fresh = False
        timing_stance = timing.stance
        none = np.empty(0)
        self.heading, self.lift_offset, self.offset = _placement_rows(
            self.heading, heading_rad, timing_stance, self.was_stance, self.offset,
            self.lift_offset, timing.phase, timing.block, timing.s, lateral_offset_m,
            none if capture_m is None else capture_m, none if reach_m is None else reach_m,
            none if roll_rad is None else roll_rad, self.record)
        self.was_stance = timing_stance.copy()
        return self.offset.copy()


class LegPipeline:
    """Gait scheduler -> (+ residual) -> IK -> saturation and rate limit, per control tick.

    Runs N robots (``n``) on one gait, each with its own clock ``t`` (N,) [s]: ``reset(mask)``
    restarts some, ``step`` advances each by ``control_dt * rate`` and returns the joint targets
    (N, 12) [rad]. After a step, ``foot_targets`` (N, 4, 3) [m], ``reachable`` (N, 4),
    ``command`` (N, 12) [rad], ``timing`` (a GaitTiming of (N,) arrays), ``stance`` (N, 4),
    ``phase`` (N,) and ``done`` (N,) describe it.
    """

    def __init__(self, table: GaitTable, robot: RobotParams, control_dt: float,
                 seconds: float, n: int = 1, stance_width_m: float | None = None) -> None:
        if not (isinstance(control_dt, (int, float, np.floating)) and
                0.0 < control_dt < float("inf")):
            raise ValueError(f"control_dt must be a finite number > 0 s, got {control_dt!r}")
        self.robot = robot
        self.control_dt = float(control_dt)
        self.n = _robot_count(n)
        self.kinematics = leg_kinematics(robot)
        if stance_width_m is not None and not (isinstance(stance_width_m, (int, float))
                                               and 0.0 < stance_width_m < 1.0):
            raise ValueError(f"stance_width_m must be in (0, 1) m or None, got "
                             f"{stance_width_m!r}")
        self.scheduler = GaitScheduler(table, neutral_stance(robot, stance_width_m),
                                       cycles_for(table, seconds))
        self.limiter = RateLimiter(control_dt, robot.servo.max_speed_rad_s,
                                   self.kinematics.joint_lower, self.kinematics.joint_upper)
        self.placement = (PathPlacement(table, np.array(robot.hip_positions_m()), control_dt,
                                        n=self.n, depth_m=robot.leg.stance_depth_m)
                          if table.on_centre_line else None)
        self._t = np.zeros(self.n)
        # The rest stance at t = 0, the same for every robot: what a reset restores.
        rest, self.timing = self.scheduler.targets_at(self._t)
        self.foot_targets = rest
        q, _ = self.kinematics.inverse(rest)
        self.command = self.limiter.reset(q).reshape(self.n, 12)
        self.reachable = np.ones((self.n, 4), dtype=bool)
        self._rest_targets = rest[0].copy()
        self._rest_command = self.command[0].reshape(4, 3).copy()  # inside the ranges
        self._rest_timing = GaitTiming(*(np.array(field[0]) for field in self.timing))

    @property
    def t(self) -> FloatArray:
        """(N,) gait clock of each robot [s] (a copy)."""
        return self._t.copy()

    def reset(self, mask: ArrayLike | None = None) -> FloatArray:
        """Restart the clocks of the robots where mask (N,) is True (all when None).

        Returns the joint targets (N, 12) [rad] of every robot: the rest stance for those
        reset, the last command for the others (whose state is left as it was).
        """
        rows = _rows(mask, self.n)
        self._t[rows] = 0.0
        # New arrays, not writes into the old ones: callers may hold those.
        self.timing = GaitTiming(*(_with_rows(field, rows, rest)
                                   for field, rest in zip(self.timing, self._rest_timing)))
        if self.placement is not None:
            self.placement.reset(mask)
        self.foot_targets = _with_rows(self.foot_targets, rows, self._rest_targets)
        self.command = self.limiter.restart(rows, self._rest_command).reshape(self.n, 12)
        self.reachable = self.reachable | rows[:, None]
        return self.command.copy()

    def step(self, residual_m: ArrayLike | None = None, path_offset_m: ArrayLike = 0.0,
             path_heading_rad: ArrayLike = 0.0, rate: ArrayLike = 1.0,
             roll_rad: ArrayLike | None = None, reach_m: ArrayLike | None = None,
             capture_m: ArrayLike | None = None) -> FloatArray:
        """Advance one control period; returns the joint targets (N, 12) [rad] for the servos.

        Args:
            residual_m: (N, 4, 3) offsets added to the foot targets [m, hip frames], or None.
            path_offset_m: (N,) trunk lateral offsets from the path's centre line [m] (gaits
                on the centre line only; a number serves every robot).
            path_heading_rad: (N,) trunk headings relative to the path [rad] (likewise).
            rate: (N,) factors (>= 0) on each robot's gait clock over this period: 0.5 walks
                the same steps at half the cadence and half the speed, 0 holds the targets.
            roll_rad: (N,) trunk rolls [rad], read with ``reach_m`` (a number serves every
                robot; None: 0).
            reach_m: (N,) furthest the feet may land from the centre line [m], >= 0, or None
                (no limit); see ``PathPlacement``.
            capture_m: (N,) offset added to every landing [m] (``PathPlacement``), or None.

        Raises:
            ValueError: an input not finite, of the wrong shape, or a rate < 0 (the pipeline
                is unchanged then).
        """
        offset = _per_robot(path_offset_m, self.n, "path_offset_m")
        heading = _per_robot(path_heading_rad, self.n, "path_heading_rad")
        speed = _per_robot(rate, self.n, "rate")
        if not speed.min() >= 0.0:
            raise ValueError(f"rate must be >= 0 for every robot, got {rate!r}")
        residual = None
        if residual_m is not None:
            residual = np.asarray(residual_m, dtype=np.float64)
            if residual.shape != (self.n, 4, 3):
                raise ValueError(f"residual_m must have shape ({self.n}, 4, 3) (robots, legs "
                                 f"FR FL BR BL, x y z in hip frames [m]), got {residual.shape}")
            if not np.isfinite(residual).all():
                raise ValueError("residual_m must be finite (no NaN or inf)")
        roll = reach = capture = None
        if reach_m is not None:
            reach = _per_robot(reach_m, self.n, "reach_m")
            if not reach.min() >= 0.0:
                raise ValueError(f"reach_m must be >= 0 for every robot, got {reach_m!r}")
            roll = _per_robot(0.0 if roll_rad is None else roll_rad, self.n, "roll_rad")
        if capture_m is not None:
            capture = _per_robot(capture_m, self.n, "capture_m")
        return self.step_trusted(residual, offset, heading, speed, roll, reach, capture)

    def step_trusted(self, residual: FloatArray | None, offset: FloatArray,
                     heading: FloatArray, rate: FloatArray, roll: FloatArray | None = None,
                     reach: FloatArray | None = None,
                     capture: FloatArray | None = None) -> FloatArray:
        """``step`` of trusted inputs, unchecked: (N, 4, 3) finite residuals or None, (N,)
        float offsets, headings and clock rates, and (N,) roll, reach and capture or None,
        as ``step`` validates them (the batched env validates its actions once and calls
        this)."""
        self._t += self.control_dt * rate
        # The inputs were checked at the edge: the inner functions of each part from here.
        targets, self.timing = self.scheduler.targets_trusted(self._t)
        if self.placement is not None:
            targets[:, :, 1] += self.placement.update(self.timing, offset, heading, roll, reach,
                                                      capture)
        if residual is not None:
            targets += residual
        self.foot_targets = targets
        q, self.reachable = self.kinematics.inverse_trusted(targets)
        self.command = self.limiter.limit_trusted(q).reshape(self.n, 12)
        return self.command.copy()

    @property
    def stance(self) -> BoolArray:
        """(N, 4) scheduled stance flags of the current tick (read-only)."""
        return self.timing.stance

    @property
    def phase(self) -> FloatArray:
        """(N,) gait phase in [0, 1) of the current tick."""
        return self.timing.phase

    @property
    def done(self) -> BoolArray:
        """(N,) True where the schedule is over (targets held at the rest stance)."""
        return self.timing.done

    def __repr__(self) -> str:
        return f"LegPipeline(n={self.n}, dt={self.control_dt} s)"


def _with_rows(values: np.ndarray, rows: BoolArray, row: np.ndarray) -> np.ndarray:
    """A copy of ``values`` (N, ...) with ``row`` in the rows where ``rows`` is True (read-only
    where ``values`` is)."""
    out = np.where(rows.reshape((-1,) + (1,) * (values.ndim - 1)), row, values)
    out.flags.writeable = values.flags.writeable
    return out


def _robot_count(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n (number of robots) must be an int >= 1, got {n!r}")
    return int(n)


def _rows(mask: ArrayLike | None, n: int) -> BoolArray:
    """(n,) bool rows to reset: all for None."""
    if mask is None:
        return np.ones(n, dtype=bool)
    rows = np.asarray(mask)
    if rows.shape != (n,) or rows.dtype != np.bool_:
        raise ValueError(f"mask must be a bool array of shape ({n},) (True: reset that robot), "
                         f"got {rows.dtype} {rows.shape}")
    return rows


def _per_robot(value: ArrayLike, n: int, name: str) -> FloatArray:
    """A finite (n,) float array from a number or an (n,) array."""
    if isinstance(value, (float, int)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite (no NaN or inf), got {value!r}")
        return np.full(n, float(value))
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or an ({n},) array, got {value!r}") from None
    if arr.shape != (n,):
        if arr.ndim != 0:
            raise ValueError(f"{name} must be a number or an ({n},) array, got {arr.shape}")
        arr = np.full(n, arr)
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite (no NaN or inf), got {value!r}")
    return arr


__all__ = ["LegPipeline", "PathPlacement", "GaitTiming", "capture_offset", "leg_kinematics",
           "neutral_stance", "cycles_for"]
