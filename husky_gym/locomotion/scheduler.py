"""Gait scheduler: turns a gait table or a block sequence into foot targets over time.

This module owns ``GaitScheduler`` and its per-tick output ``GaitTiming``. Queries take one
time or an (N,) array of times, one per robot (each robot on its own clock): targets (N, 4, 3),
timing of (N,) arrays. A robot's result is the same to the bit whatever the batch.

Timeline (t in seconds since ``reset``)::

    [start half step][block 0 .. block k-1] x repeats [end half step] -> done

* Start half step (``half_step_s``, default half a period): from rest at the neutral stance
  (zero velocity and acceleration) to the gait state at gait phase 0.
* Gait blocks: each block's displacement curves are added to the foot positions at that block's
  start, so blocks chain continuously. Because a sequence must be closed (every foot ends a pass
  where it started) the additions are done once at construction and every pass reuses them;
  this keeps a tick O(1) and lets ``targets_at(t)`` be a pure function of t.
* End half step (same duration): from the state at the end of the last pass back to rest at the
  neutral stance; after it ``done`` is True and targets stay at neutral.

Position, velocity and acceleration are continuous everywhere, including the joins between the
half steps and the blocks. In a half step a foot lifts (rises by the step height, and moves out
by the swing-out of narrow gaits) when it has to move forward in its hip frame or starts/ends
in the air; the other feet stay on the ground and slide backward with the accelerating body.
For trot and pace the ground feet share one motion; for the walk they move by different amounts,
so the start and end of a walk are kinematic transitions, not slip-free steps.

Neutral and the centre line: ``neutral_m`` is (4, 3), each foot's rest position in its own hip
frame [m] (x forward, y left, z up); the schedule starts and ends at rest there. For
``on_centre_line`` gaits the gait itself runs on the centre line (y = -hip_y in each hip frame,
x and z of the neutral kept): a rest stance on the line would put the two front (and the two
back) feet on one spot. Each foot therefore moves from its rest y onto the line during its first
swing and back during its last swing (a quintic blend with zero velocity and acceleration at
both ends), so no foot slides sideways while it is on the ground.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from math import isfinite
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from husky_gym.compiled import clip, kernel, minimum, record
from husky_gym.locomotion import bezier
from husky_gym.locomotion.gaits import (
    DEFAULT_DEGREE,
    HIP_OFFSETS_M,
    N_LEGS,
    OUTWARD_Y,
    GaitSequence,
    GaitTable,
    bump_points,
    gait_sequence,
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

HALF_STEP_DEGREE = 7
"""Degree of the half-step curves: value, velocity and acceleration fixed at both ends."""

_CLOSURE_TOL_M = 1e-9  # allowed drift of a foot over one pass of a sequence
_LIFT_TOL_M = 1e-12  # forward motion / height above which a half-step foot is lifted


class GaitTiming(NamedTuple):
    """Where the schedule is at time t, for one robot (scalars) or N robots ((N,) arrays).

    Attributes:
        t: time since reset [s].
        segment: 0 = start half step, 1 .. repeats*k = gait blocks in order,
            repeats*k + 1 = end half step, repeats*k + 2 = done.
        block: index of the gait block within the sequence (0 .. k-1); -1 in the half steps
            and after done.
        s: curve parameter within the segment, in [0, 1].
        phase: gait phase in [0, 1); a uniform clock of period ``period_s`` that is 0 at the
            start of every pass (it also runs through the half steps, so sin/cos of it is smooth).
        stance: (4,) or (N, 4) per-foot stance flags (FR, FL, BR, BL), read-only.
        done: True once the end half step is over.

    ``targets_at(t)`` with a float t gives Python scalars (int segment and block, bool done);
    with an (N,) array, (N,) arrays of float64, intp and bool.
    """

    t: Any
    segment: Any
    block: Any
    s: Any
    phase: Any
    stance: BoolArray
    done: Any


class ScheduleClock(NamedTuple):
    """Where each time falls in a schedule: what ``GaitScheduler``'s lookup kernel and its
    reference form (``locomotion.reference.locate``) read, fixed at construction.

    Attributes:
        half_s: duration of each half step [s]; period_s: one pass of the sequence [s].
        repeats: passes of the sequence; blocks: blocks per pass (k).
        walk_s: repeats * period_s [s].
        part_starts: (3,) first times [s] of the gait, the end half step and done, as the
            floating-point tests of the timeline decide them.
        later_block_starts: (k - 1,) starts of blocks 1 .. k-1 within a pass [s].
        block_starts, durations: (k,) start within a pass and duration of each block [s].
        part_piece, part_segment: (4,) piece and segment of each part (start, gait, end,
            done); the gait's entries are placeholders, filled per robot.
        width: coefficients per polynomial (the powers s^0 .. s^(width-1)).
    """

    half_s: float
    period_s: float
    repeats: int
    blocks: int
    walk_s: float
    part_starts: FloatArray
    later_block_starts: FloatArray
    block_starts: FloatArray
    durations: FloatArray
    part_piece: IntArray
    part_segment: IntArray
    width: int


class ScheduleTables(NamedTuple):
    """Per piece (0 start half step, 1..k the blocks, k+1 end half step, k+2 done) the
    power-basis coefficients of the twelve foot coordinates (legs FR, FL, BR, BL; x, y, z in hip
    frames) and the feet's stance flags; read-only.

    Attributes:
        position: (k + 3, 12, width) [m]; velocity: (k + 3, 12, width) [m/s];
        contact: (k + 3, 4) bool.
    """

    position: FloatArray
    velocity: FloatArray
    contact: BoolArray


class CentreLine(NamedTuple):
    """The blend of an ``on_centre_line`` gait's feet from their rest y onto the centre line
    and back (see the module docstring).

    Attributes:
        shift: (4,) rest y minus centre-line y per foot [m].
        windows: (4, 4) per foot the start and end of its first swing, then of its last [s].
        on_line_starts: (2,) the first time every foot is on the line and the first time
            after that one is not [s] (a search finds index 1 between them).
        ramp_start, ramp_length: (8,) start and length [s] of each foot's ramp onto the line
            (feet 0..3), then of its ramp back (4..7).
    """

    shift: FloatArray
    windows: FloatArray
    on_line_starts: FloatArray
    ramp_start: FloatArray
    ramp_length: FloatArray


def _as_neutral(neutral_m: ArrayLike) -> FloatArray:
    arr = np.array(neutral_m, dtype=np.float64)
    if arr.shape != (N_LEGS, 3):
        raise ValueError(
            f"neutral_m must have shape ({N_LEGS}, 3) (legs FR, FL, BR, BL; x, y, z in hip "
            f"frames [m]), got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError("neutral_m must be finite")
    return arr


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    value = float(value)
    if not isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value}")
    return value


def _non_negative(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    value = float(value)
    if not isfinite(value) or value < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value}")
    return value


def _smoothstep(x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Quintic 0 -> 1 on [0, 1] with zero slope and curvature at both ends, and its slope."""
    return x**3 * (10.0 - 15.0 * x + 6.0 * x * x), 30.0 * x * x * (1.0 - x) ** 2


def _first_time(reached: Callable[[float], bool], guess: float) -> float:
    """The smallest float t with reached(t), for a test that is monotone in t, near guess."""
    t = guess
    while not reached(t):
        t = float(np.nextafter(t, np.inf))
    while reached(float(np.nextafter(t, -np.inf))):
        t = float(np.nextafter(t, -np.inf))
    return t


def centre_line_neutral(
    neutral_m: ArrayLike, hip_offsets_m: ArrayLike = HIP_OFFSETS_M
) -> FloatArray:
    """Neutral (4, 3) with y moved to the path centre line, y = -hip_y in each hip frame [m]."""
    out = _as_neutral(neutral_m)
    hips = np.asarray(hip_offsets_m, dtype=np.float64)
    if hips.shape != (N_LEGS, 3) or not np.all(np.isfinite(hips)):
        raise ValueError(f"hip_offsets_m must be a finite ({N_LEGS}, 3) array, got {hips.shape}")
    out[:, 1] = -hips[:, 1]
    return out


def _half_step_points(
    start: tuple[FloatArray, FloatArray, FloatArray],
    end: tuple[FloatArray, FloatArray, FloatArray],
    duration_s: float,
    neutral_m: FloatArray,
    lift_m: float,
    swing_out_m: float,
) -> tuple[FloatArray, BoolArray]:
    """(4, 3, 8) control points of a half step and its (4,) stance flags.

    ``start`` and ``end`` are (position [m], velocity [m/s], acceleration [m/s^2]) of all feet,
    each (4, 3), in hip frames. A foot that must move forward, or starts or ends off the stance
    height, is lifted by ``lift_m`` (and moved out by ``swing_out_m``) with a bump that has zero
    value, slope and curvature at both ends, so the end conditions are kept.
    """
    scale = np.array([1.0, duration_s, duration_s**2])[:, None, None]  # time -> s derivatives
    pts = bezier.from_end_derivatives(
        np.stack(start) * scale, np.stack(end) * scale, HALF_STEP_DEGREE
    )
    p0, p1 = start[0], end[0]
    off_ground = np.maximum(np.abs(p0[:, 2] - neutral_m[:, 2]), np.abs(p1[:, 2] - neutral_m[:, 2]))
    lifted = (p1[:, 0] - p0[:, 0] > _LIFT_TOL_M) | (off_ground > _LIFT_TOL_M)
    bump = bump_points(HALF_STEP_DEGREE)
    pts[:, 2] += (lifted * lift_m)[:, None] * bump
    pts[:, 1] += (lifted * OUTWARD_Y * swing_out_m)[:, None] * bump
    return pts, ~lifted


@kernel
def _locate_rows(t, clock_record):  # pragma: no cover - compiled
    """``GaitScheduler.locate`` robot by robot; ``clock_record`` the ``ScheduleClock`` as a
    record (``compiled.record``)."""
    clock = clock_record[0]
    half, period, repeats, k, walk_s = (clock.half_s, clock.period_s, clock.repeats,
                                        clock.blocks, clock.walk_s)
    part_starts, later_block_starts = clock.part_starts, clock.later_block_starts
    block_starts, durations = clock.block_starts, clock.durations
    part_piece, part_segment, width = clock.part_piece, clock.part_segment, clock.width
    n = t.shape[0]
    piece, segment = np.empty(n, np.intp), np.empty(n, np.intp)
    block, s, phase = np.empty(n, np.intp), np.empty(n), np.empty(n)
    powers = np.empty((n, width))
    for i in range(n):
        tau = t[i] - half
        # 0 start half step, 1 gait, 2 end half step, 3 done.
        part = np.searchsorted(part_starts, t[i], side="right")
        if part == 1:
            cycle = minimum(tau // period, repeats - 1.0)
            local = tau - cycle * period
            # The last block starting at or before local (block 0 for local < 0).
            b = np.searchsorted(later_block_starts, local, side="right")
            block[i], piece[i] = b, b + 1
            segment[i] = int(cycle) * k + b + 1
            s[i] = clip((local - block_starts[b]) / durations[b], 0.0, 1.0)
        else:
            block[i], piece[i], segment[i] = -1, part_piece[part], part_segment[part]
            s[i] = 1.0 if part == 3 else (t[i] if part == 0 else tau - walk_s) / half
        ph = tau / period % 1.0
        phase[i] = 0.0 if ph >= 1.0 else ph  # x % 1.0 rounds to 1.0 for tiny negative x
        powers[i, 0] = 1.0
        for j in range(1, width):
            powers[i, j] = powers[i, j - 1] * s[i]
    return piece, segment, block, s, phase, powers


@kernel
def _shift_off_line(targets, t, done, line_record):  # pragma: no cover - compiled
    """Add to the targets' y (N, legs, 3) the rest-y shift of the robots whose feet are not all
    on the centre line at t (and not done): ``line.shift`` times the weight 1 - (ramp onto the
    line) + (ramp off it), each ramp the quintic of ``_line_blend`` (libm's x^3); ``line`` the
    ``CentreLine`` of the record ``line_record``."""
    line = line_record[0]
    on_line_starts, ramp_start, ramp_length = line.on_line_starts, line.ramp_start, \
        line.ramp_length
    line_shift = line.shift
    legs = line_shift.shape[0]
    for i in range(t.shape[0]):
        if np.searchsorted(on_line_starts, t[i], side="right") == 1 or done[i]:
            continue
        for k in range(legs):
            weight = 1.0
            for r in (k, k + legs):
                x = clip((t[i] - ramp_start[r]) / ramp_length[r], 0.0, 1.0)
                ramp = math.pow(x, 3.0) * (10.0 - 15.0 * x + 6.0 * x * x)
                weight = weight - ramp if r == k else weight + ramp
            targets[i, k, 1] += line_shift[k] * weight


class GaitScheduler:
    """Foot targets and velocities in hip frames over a start half step, the gait, an end half step.

    Construct from a gait table::

        GaitScheduler(gait("trot"), neutral_m, cycles=10)

    or from an explicit sequence with ``from_sequence`` / ``from_blocks``. Then call ``reset()``
    and ``step(dt)`` per control tick (one clock), or query ``targets_at(t)`` /
    ``velocities_at(t)`` with a time or an (N,) array of times (N robots' clocks, as the leg
    pipeline does).
    """

    def __init__(
        self,
        table: GaitTable,
        neutral_m: ArrayLike,
        cycles: int,
        *,
        degree: int = DEFAULT_DEGREE,
        half_step_s: float | None = None,
        hip_offsets_m: ArrayLike = HIP_OFFSETS_M,
    ) -> None:
        """Schedule ``cycles`` gait cycles of ``table``.

        Args:
            table: the gait.
            neutral_m: (4, 3) rest foot positions in hip frames [m]; see the module docstring
                for on_centre_line gaits.
            cycles: number of full gait cycles between the half steps, >= 1.
            degree: Bezier degree of the gait blocks (>= 6).
            half_step_s: duration of each half step [s]; default half the period.
            hip_offsets_m: (4, 3) hip positions from the trunk centre [m], for the centre line.
        """
        if not isinstance(table, GaitTable):
            raise ValueError(f"table must be a GaitTable, got {type(table).__name__}")
        if isinstance(cycles, bool) or not isinstance(cycles, (int, np.integer)) or cycles < 1:
            raise ValueError(f"cycles must be an int >= 1, got {cycles!r}")
        self._table: GaitTable | None = table
        self._setup(
            gait_sequence(table, int(cycles), degree),
            neutral_m,
            half_step_s=table.period_s / 2.0 if half_step_s is None else half_step_s,
            lift_m=table.apex_m,
            swing_out_m=table.swing_out_m * table.apex_fraction,
            on_centre_line=table.on_centre_line,
            hip_offsets_m=hip_offsets_m,
        )

    @classmethod
    def from_sequence(
        cls,
        sequence: GaitSequence,
        neutral_m: ArrayLike,
        *,
        half_step_s: float | None = None,
        step_height_m: float | None = None,
        swing_out_m: float = 0.0,
        on_centre_line: bool = False,
        hip_offsets_m: ArrayLike = HIP_OFFSETS_M,
    ) -> GaitScheduler:
        """Schedule an explicit sequence, walked ``sequence.repeats`` times.

        Args:
            sequence: the blocks; must be closed (each foot's displacements over one pass sum
                to zero within 1e-9 m).
            neutral_m: (4, 3) rest foot positions in hip frames [m].
            half_step_s: duration of each half step [s]; default half the sequence period.
            step_height_m: lift of a swinging foot in the half steps [m]; default the highest
                foot rise within the sequence (sampled at 257 points per block).
            swing_out_m: outward lateral excursion of a swinging foot in the half steps [m].
            on_centre_line: move neutral y to the centre line (y = -hip_y).
            hip_offsets_m: (4, 3) hip positions from the trunk centre [m].
        """
        if not isinstance(sequence, GaitSequence):
            raise ValueError(f"sequence must be a GaitSequence, got {type(sequence).__name__}")
        if step_height_m is None:
            per_leg = sequence.leg_curves()
            z_start = np.cumsum(per_leg[:, :, 2, -1], axis=0) - per_leg[:, :, 2, -1]
            # Sampled, not the control points: those bound the curve but overshoot its apex.
            z = z_start[:, :, None] + bezier.evaluate(per_leg[:, :, 2], np.linspace(0, 1, 257))
            step_height_m = float(np.max(z.max(axis=(0, 2)) - z.min(axis=(0, 2))))
        sched = cls.__new__(cls)
        sched._table = None
        sched._setup(
            sequence,
            neutral_m,
            half_step_s=sequence.period_s / 2.0 if half_step_s is None else half_step_s,
            lift_m=step_height_m,
            swing_out_m=swing_out_m,
            on_centre_line=on_centre_line,
            hip_offsets_m=hip_offsets_m,
        )
        return sched

    @classmethod
    def from_blocks(
        cls,
        blocks_m: ArrayLike,
        durations_s: ArrayLike,
        repeats: int,
        neutral_m: ArrayLike,
        **kwargs: object,
    ) -> GaitScheduler:
        """Schedule a (12k, n) block array with k durations [s], repeated ``repeats`` times.

        Keyword arguments go to ``from_sequence``. The sequence starts with y and z at neutral
        and each foot's cycle-mean x on neutral (see ``GaitSequence``).
        """
        sequence = GaitSequence(np.asarray(blocks_m), np.asarray(durations_s), repeats)
        return cls.from_sequence(sequence, neutral_m, **kwargs)  # type: ignore[arg-type]

    # ----------------------------------------------------------------------------------------
    def _setup(
        self,
        sequence: GaitSequence,
        neutral_m: ArrayLike,
        *,
        half_step_s: float,
        lift_m: float,
        swing_out_m: float,
        on_centre_line: bool,
        hip_offsets_m: ArrayLike,
    ) -> None:
        half = _positive("half_step_s", half_step_s)
        lift = _non_negative("step_height_m", lift_m)
        swing_out = _non_negative("swing_out_m", swing_out_m)
        rest = _as_neutral(neutral_m)
        neutral = centre_line_neutral(rest, hip_offsets_m) if on_centre_line else rest.copy()
        per_leg = sequence.leg_curves()  # (k, 4, 3, n) displacements
        ends = per_leg[:, :, :, -1]
        drift = ends.sum(axis=0)
        if np.max(np.abs(drift)) > _CLOSURE_TOL_M:
            raise ValueError(
                "sequence must be closed: each foot's displacements over one pass must sum to "
                f"zero (within {_CLOSURE_TOL_M} m), got max drift {np.max(np.abs(drift)):.3g} m"
            )
        durations = sequence.durations_s
        k, n = sequence.n_blocks, sequence.n_points
        p_cycle = neutral + sequence.start_offset_m
        starts = p_cycle + np.cumsum(ends, axis=0) - ends  # foot position at each block start
        cycle = starts[..., None] + per_leg  # (k, 4, 3, n) absolute curves in hip frames

        # State at the start of a pass (s = 0 of block 0) and its end (s = 1 of block k-1),
        # converted from s-derivatives to time derivatives.
        d0, d1 = durations[0], durations[-1]
        v_first = bezier.evaluate(per_leg[0], 0.0, 1) / d0
        a_first = bezier.evaluate(per_leg[0], 0.0, 2) / d0**2
        p_last = cycle[-1, :, :, -1]
        v_last = bezier.evaluate(per_leg[-1], 1.0, 1) / d1
        a_last = bezier.evaluate(per_leg[-1], 1.0, 2) / d1**2
        zero = np.zeros_like(neutral)

        start_pts, start_contact = _half_step_points(
            (neutral, zero, zero), (p_cycle, v_first, a_first), half, neutral, lift, swing_out
        )
        end_pts, end_contact = _half_step_points(
            (p_last, v_last, a_last), (neutral, zero, zero), half, neutral, lift, swing_out
        )

        # Pieces: 0 = start half step, 1..k = the blocks of one pass, k+1 = end half step,
        # k+2 = done (the rest stance as a constant, so every tick is one table lookup).
        width = max(n, HALF_STEP_DEGREE + 1)
        pieces = [start_pts] + [cycle[b] for b in range(k)] + [end_pts]
        piece_s = np.concatenate([[half], durations, [half]])
        pos = np.zeros((k + 3, 3 * N_LEGS, width))
        vel = np.zeros((k + 3, 3 * N_LEGS, width))
        for i, pts in enumerate(pieces):
            coef = bezier.power_coefficients(pts.reshape(3 * N_LEGS, -1))
            m = coef.shape[-1]
            pos[i, :, :m] = coef
            # d/dt of sum c_j s^j with s = (t - t0) / D is sum j c_j s^(j-1) / D.
            vel[i, :, : m - 1] = coef[:, 1:] * np.arange(1, m) / piece_s[i]
        pos[k + 2, :, 0] = rest.ravel()
        contact = np.concatenate(
            [start_contact[None], sequence.contact, end_contact[None], np.ones((1, N_LEGS), bool)]
        )
        for table in (pos, vel, contact):
            table.flags.writeable = False
        rest.flags.writeable = False

        self._sequence = sequence
        self._neutral = rest
        self._half = half
        self._k = k
        self._repeats = sequence.repeats
        self._period = sequence.period_s
        self._block_starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
        self._later_block_starts = self._block_starts[1:]
        self._durations = np.array(durations, dtype=np.float64)
        self._walk_s = self._repeats * self._period
        self._duration = 2.0 * half + self._walk_s
        self._pos = pos
        self._vel = vel
        self._contact = contact  # (k + 3, 4), indexed by piece
        # Piece and segment of each part of the schedule (start, gait, end, done); the gait's
        # entries are placeholders, filled per robot from its block and cycle.
        end_segment = 1 + self._repeats * k
        self._part_piece = np.array([0, 0, k + 1, k + 2], dtype=np.intp)
        self._part_segment = np.array([0, 0, end_segment, end_segment + 1], dtype=np.intp)
        # First times [s] of the gait, the end half step and done, exactly as the tests
        # t - half >= walk and (t - half) - walk >= half decide them in floating point, so
        # that one search finds a robot's part of the schedule.
        self._part_starts = np.array([
            half,
            _first_time(lambda t: t - half >= self._walk_s, half + self._walk_s),
            _first_time(lambda t: (t - half) - self._walk_s >= half, self._duration),
        ])
        self._width = width
        self._t = 0.0
        # Lateral blend from rest onto the centre line: (4,) shift and each foot's first and last
        # swing window [s].
        self._line_shift = (rest - neutral)[:, 1] if on_centre_line else None
        if self._line_shift is not None:
            self._line_windows = self._first_and_last_swings()
            # Between these times every foot is on the line: no blend to compute.
            self._all_on_line = (float(self._line_windows[:, 1].max()),
                                 float(self._line_windows[:, 2].min()))
            # Searched like _part_starts: index 1 is the closed interval of _all_on_line.
            lo, hi = self._all_on_line
            self._on_line_starts = np.array([lo, np.nextafter(hi, np.inf)])
            # Both ramps of every foot side by side, so a tick's weight takes one pass.
            w = self._line_windows
            self._ramp_start = np.concatenate([w[:, 0], w[:, 2]])
            self._ramp_length = np.concatenate([w[:, 1] - w[:, 0], w[:, 3] - w[:, 2]])
        self._centre_line = None if self._line_shift is None else CentreLine(
            self._line_shift, self._line_windows, self._on_line_starts, self._ramp_start,
            self._ramp_length)
        self._clock = ScheduleClock(
            self._half, self._period, self._repeats, self._k, self._walk_s, self._part_starts,
            self._later_block_starts, self._block_starts, self._durations, self._part_piece,
            self._part_segment, self._width)
        self._tables = ScheduleTables(self._pos, self._vel, self._contact)
        for array in (*self._clock[5:11], *(() if self._centre_line is None
                                            else self._centre_line)):
            array.flags.writeable = False
        # What the kernels take (compiled.record).
        self._clock_record = record(self._clock)
        self._line_record = None if self._centre_line is None else record(self._centre_line)

    def _first_and_last_swings(self) -> FloatArray:
        """(4, 4) per foot: start and end of its first swing, start and end of its last [s]."""
        bounds = self.boundaries_s()
        segments = len(bounds) - 1
        stance = np.array([self._contact[self._piece_of_segment(g)] for g in range(segments)])
        windows = np.empty((N_LEGS, 4))
        for leg in range(N_LEGS):
            swing = np.flatnonzero(~stance[:, leg])
            if swing.size == 0:
                raise ValueError(f"on_centre_line needs every foot to swing; foot {leg} never does")
            first_end = swing[0]
            while first_end + 1 < segments and not stance[first_end + 1, leg]:
                first_end += 1
            last_start = swing[-1]
            while last_start > 0 and not stance[last_start - 1, leg]:
                last_start -= 1
            windows[leg] = (bounds[swing[0]], bounds[first_end + 1], bounds[last_start],
                            bounds[swing[-1] + 1])
        return windows

    def _piece_of_segment(self, segment: int) -> int:
        if segment == 0:
            return 0
        if segment > self._repeats * self._k:
            return self._k + 1
        return 1 + (segment - 1) % self._k

    def _line_blend(self, t: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(..., 4) weight of the rest-y shift at times t (...) [s] and its rate [1/s]."""
        w = self._line_windows
        t = np.asarray(t, dtype=np.float64)[..., None]
        into = np.clip((t - w[:, 0]) / (w[:, 1] - w[:, 0]), 0.0, 1.0)
        back = np.clip((t - w[:, 2]) / (w[:, 3] - w[:, 2]), 0.0, 1.0)
        on_line, d_on = _smoothstep(into)
        off_line, d_off = _smoothstep(back)
        weight = 1.0 - on_line + off_line
        rate = -d_on / (w[:, 1] - w[:, 0]) + d_off / (w[:, 3] - w[:, 2])
        return weight, rate

    def _off_line(self, t: FloatArray, done: BoolArray) -> BoolArray | None:
        """(N,) robots whose feet are not all on the centre line (and not done) at t, or None
        when there are none."""
        off = self._on_line_starts.searchsorted(t, "right") != 1
        if not off.any():
            return None
        off &= ~done
        return off

    # ----------------------------------------------------------------------------------------
    @property
    def table(self) -> GaitTable | None:
        """The gait table, or None when built from an explicit sequence."""
        return self._table

    @property
    def clock(self) -> ScheduleClock:
        """The timeline's constants the lookup reads (see :class:`ScheduleClock`)."""
        return self._clock

    @property
    def tables(self) -> ScheduleTables:
        """The coefficient and stance tables per piece (see :class:`ScheduleTables`)."""
        return self._tables

    @property
    def centre_line(self) -> CentreLine | None:
        """The centre-line blend of an ``on_centre_line`` gait, or None."""
        return self._centre_line

    @property
    def sequence(self) -> GaitSequence:
        """The block sequence being walked."""
        return self._sequence

    @property
    def neutral_m(self) -> FloatArray:
        """Effective (4, 3) neutral stance in hip frames [m] (read-only; centre line applied)."""
        return self._neutral

    @property
    def half_step_s(self) -> float:
        """Duration of each half step [s]."""
        return self._half

    @property
    def period_s(self) -> float:
        """Duration of one pass of the sequence (one gait cycle) [s]."""
        return self._period

    @property
    def duration_s(self) -> float:
        """Total schedule length [s]: start half step + repeats * period + end half step."""
        return self._duration

    @property
    def t(self) -> float:
        """Current time of the ``step`` clock [s]."""
        return self._t

    def boundaries_s(self) -> FloatArray:
        """Start times [s] of every segment (half steps and blocks) followed by ``duration_s``."""
        blocks = (
            self._half
            + np.arange(self._repeats)[:, None] * self._period
            + np.asarray(self._block_starts)[None, :]
        ).ravel()
        return np.concatenate([[0.0], blocks, [self._half + self._walk_s, self._duration]])

    # ----------------------------------------------------------------------------------------
    def reset(self) -> tuple[FloatArray, GaitTiming]:
        """Restart the clock at t = 0 and return the targets there (the neutral stance)."""
        self._t = 0.0
        return self.targets_at(0.0)

    def step(self, dt: float) -> tuple[FloatArray, GaitTiming]:
        """Advance the clock by ``dt`` [s] (>= 0) and return targets and timing at the new time."""
        if not 0.0 <= dt < float("inf"):
            raise ValueError(f"dt must be a finite number >= 0 s, got {dt!r}")
        self._t += dt
        return self.targets_at(self._t)

    @staticmethod
    def _times(t: ArrayLike) -> tuple[FloatArray, bool]:
        """t as an (N,) float array [s], and whether it came as a single number; validated."""
        try:
            arr = np.asarray(t, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(
                f"t must be a number or an (N,) array of times [s], got {t!r}"
            ) from None
        if arr.ndim == 0:
            if not 0.0 <= float(arr) < float("inf"):
                raise ValueError(f"t must be a finite number >= 0 s, got {t!r}")
            return arr.reshape(1), True
        if arr.ndim != 1:
            raise ValueError(f"t must be a number or an (N,) array of times [s], got {arr.shape}")
        if arr.size and not (arr.min() >= 0.0 and arr.max() < float("inf")):
            raise ValueError("t must be finite times >= 0 s (got NaN, inf or a negative time)")
        return arr, False

    def locate(self, t: FloatArray) -> tuple[IntArray, IntArray, IntArray, FloatArray,
                                             FloatArray, FloatArray]:
        """(piece, segment, block, s, phase, powers) at trusted times t (N,) >= 0 [s]: piece
        indexes the coefficient tables, block is -1 in the half steps, phase is in [0, 1) and
        powers (N, width) are s^0 .. s^(width-1). The arithmetic per robot is that of a scalar
        schedule (time within the pass, then within the block)."""
        return _locate_rows(t, self._clock_record)

    @staticmethod
    def _polynomial(table: FloatArray, piece: IntArray, pw: FloatArray) -> FloatArray:
        """(N, 4, 3) of each robot's (12, width) coefficients times its powers.

        A stacked matmul runs one (12, width) x (width,) product per robot, of the same shape
        whatever N, so a robot's bits do not depend on the batch.
        """
        return np.matmul(table.take(piece, axis=0), pw[:, :, None]).reshape(-1, N_LEGS, 3)

    def targets_trusted(self, t: FloatArray) -> tuple[FloatArray, GaitTiming]:
        """Targets (N, 4, 3) [m] and timing of (N,) arrays at trusted times t, unchecked: a
        finite (N,) float array >= 0, s (``targets_at`` checks them)."""
        piece, segment, block, s, phase, powers = self.locate(t)
        targets = self._polynomial(self._pos, piece, powers)
        done = piece == self._k + 2
        if self._line_shift is not None:
            _shift_off_line(targets, t, done, self._line_record)
        stance = self._contact.take(piece, axis=0)
        stance.flags.writeable = False
        return targets, GaitTiming(t.copy(), segment, block, s, phase, stance, done)

    def targets_at(self, t: ArrayLike) -> tuple[FloatArray, GaitTiming]:
        """Foot targets in hip frames [m] and timing at time t [s] >= 0 (pure).

        t is a number (targets (4, 3), timing of scalars) or an (N,) array, one time per robot
        (targets (N, 4, 3), timing of (N,) arrays, stance (N, 4)).
        """
        times, single = self._times(t)
        targets, timing = self.targets_trusted(times)
        if not single:
            return targets, timing
        return targets[0], GaitTiming(
            float(timing.t[0]), int(timing.segment[0]), int(timing.block[0]),
            float(timing.s[0]), float(timing.phase[0]), timing.stance[0], bool(timing.done[0]),
        )

    def velocities_at(self, t: ArrayLike) -> FloatArray:
        """Foot velocities in hip frames [m/s] at time t [s] >= 0 (zero once done).

        (4, 3) for a number t, (N, 4, 3) for an (N,) array of times.
        """
        times, single = self._times(t)
        piece, *_, powers = self.locate(times)
        velocities = self._polynomial(self._vel, piece, powers)
        if self._line_shift is not None:
            off = self._off_line(times, piece == self._k + 2)
            if off is not None:
                velocities[off, :, 1] += self._line_shift * self._line_blend(times[off])[1]
        return velocities[0] if single else velocities
