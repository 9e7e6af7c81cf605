"""Gait tables, the named-gait registry, and the thesis block/sequence representation.

This module owns:

* ``LEG_NAMES`` (the one leg order FR, FL, BR, BL of the gait code) and the hip offsets used to
  place feet on the path centre line;
* ``GaitTable``: one gait as a validated, unit-annotated frozen table;
* ``GAITS`` / ``gait(name, **overrides)``: the named gaits (trot, pace, walk, narrow_trot);
* ``GaitSequence`` and ``gait_sequence(table)``: a gait cycle as thesis-style Bezier blocks.

Frames and units: foot positions are in each leg's hip frame (origin at the hip joint, axes
parallel to the trunk frame: x forward, y left, z up), metres; times in seconds; phases are
fractions of the gait period in [0, 1).

Gait phase convention: at gait phase p a foot with lift-off offset ``phase[i]`` is in swing while
``(p - phase[i]) mod 1 < 1 - duty`` and in stance otherwise. Over its stance the foot moves
straight backward at ``step_length_m / period_s``, centred on its neutral position (from
``+L*duty/2`` at touch-down to ``-L*duty/2`` at lift-off); the swing brings it forward again.

Blocks: the period is split at every lift-off and touch-down (and at phase 0). In block b each
leg moves by a Bezier curve of 3 x n control points, displacements relative to the foot's
position at the block start; the four legs stack leg-major into a 12 x n block (rows FR x,y,z,
FL x,y,z, BR x,y,z, BL x,y,z) and k blocks into a 12k x n sequence with k durations [s].
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from math import isfinite
from numbers import Real
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from husky_gym.locomotion import bezier
from husky_gym.robot.names import LEGS
from husky_gym.robot.params import RobotParams

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

LEG_NAMES: tuple[str, ...] = LEGS
N_LEGS = len(LEG_NAMES)
ROWS_PER_BLOCK = 3 * N_LEGS

# Hip joint positions from the trunk centre [m], trunk frame, in LEG_NAMES order.
HIP_OFFSETS_M: FloatArray = np.array(RobotParams().hip_positions_m())
HIP_OFFSETS_M.flags.writeable = False

# Sign of "outward" along y for each leg: right legs (FR, BR) point to -y, left legs to +y.
OUTWARD_Y: FloatArray = np.sign(HIP_OFFSETS_M[:, 1])
OUTWARD_Y.flags.writeable = False

DEFAULT_DEGREE = 7
"""Default Bezier degree of the generated blocks (8 control points per curve)."""
MIN_DEGREE = 6
"""Smallest degree that fits the swing profile: 3 end conditions per end plus a free apex."""

CURVES = ("smooth", "thesis")
"""Swing curve conventions of ``GaitTable.curve``."""
THESIS_DEGREE = 4
"""The thesis' curves: n = 5 control points per trajectory."""
THESIS_APEX = 3.0 / 8.0
"""Apex of a 5-point curve whose middle point alone is raised, as a fraction of that point."""

_EVENT_TOL = 1e-9  # phases closer than this are one event
_FLAT_TOL_M = 1e-12  # a block whose z points stay this close to zero is a stance block


def _real(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or not isfinite(float(value)):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class GaitTable:
    """One periodic gait.

    Attributes:
        period_s: gait cycle duration [s], > 0.
        duty: stance fraction of the cycle, in (0, 1).
        phase: lift-off phase of each foot (FR, FL, BR, BL) as a fraction of the period, each in
            [0, 1).
        step_length_m: stride length [m], >= 0: distance a foot advances over the ground per
            cycle, equal to the body advance per cycle; body speed = step_length_m / period_s.
        step_height_m: swing apex above the stance height [m], >= 0, reached at mid-swing.
        swing_out_m: lateral outward excursion at mid-swing [m], >= 0 (0 for normal gaits).
        on_centre_line: feet are placed on the path centre line under the trunk
            (y = -hip_y in each hip frame) instead of under the hips.
        curve: swing convention, one of ``CURVES``: ``smooth`` (degree-7 curves joining the
            stance with continuous velocity and acceleration, the apex at ``step_height_m``)
            or ``thesis`` (the thesis' firmware: n = 5 control points per trajectory, x
            evenly spaced, only the middle point raised to ``step_height_m``, so the apex is
            3/8 of it and the feet change velocity at touch-down and lift-off).
    """

    period_s: float
    duty: float
    phase: tuple[float, float, float, float]
    step_length_m: float
    step_height_m: float
    swing_out_m: float = 0.0
    on_centre_line: bool = False
    curve: str = "smooth"

    def __post_init__(self) -> None:
        period = _real("period_s", self.period_s)
        if period <= 0.0:
            raise ValueError(f"period_s must be > 0 s, got {period}")
        duty = _real("duty", self.duty)
        if not 0.0 < duty < 1.0:
            raise ValueError(f"duty must be in the open interval (0, 1), got {duty}")
        try:
            phase = tuple(self.phase)
        except TypeError:
            raise ValueError(
                f"phase must be a sequence of {N_LEGS} floats in [0, 1) ordered {LEG_NAMES}, "
                f"got {self.phase!r}"
            ) from None
        if len(phase) != N_LEGS:
            raise ValueError(
                f"phase must have {N_LEGS} entries ordered {LEG_NAMES}, got {len(phase)}"
            )
        pairs = tuple(zip(LEG_NAMES, phase, strict=True))
        phase = tuple(_real(f"phase[{leg}]", p) for leg, p in pairs)
        for leg, p in zip(LEG_NAMES, phase, strict=True):
            if not 0.0 <= p < 1.0:
                raise ValueError(f"phase[{leg}] must be in [0, 1), got {p}")
        values = {}
        for name in ("step_length_m", "step_height_m", "swing_out_m"):
            values[name] = _real(name, getattr(self, name))
            if values[name] < 0.0:
                raise ValueError(f"{name} must be >= 0 m, got {values[name]}")
        if self.curve not in CURVES:
            raise ValueError(f"curve must be one of {CURVES}, got {self.curve!r}")
        if not isinstance(self.on_centre_line, (bool, np.bool_)):
            raise ValueError(f"on_centre_line must be a bool, got {self.on_centre_line!r}")
        # Frozen: store the normalised values through object.__setattr__.
        object.__setattr__(self, "period_s", period)
        object.__setattr__(self, "duty", duty)
        object.__setattr__(self, "phase", phase)
        for name, value in values.items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "on_centre_line", bool(self.on_centre_line))

    @property
    def apex_fraction(self) -> float:
        """Peak of a swing's lift (and swing-out) as a fraction of its control value."""
        return THESIS_APEX if self.curve == "thesis" else 1.0

    @property
    def apex_m(self) -> float:
        """Highest lift of a swinging foot above the stance [m]."""
        return self.step_height_m * self.apex_fraction

    @property
    def swing_s(self) -> float:
        """Swing duration of each foot [s]."""
        return (1.0 - self.duty) * self.period_s

    @property
    def stance_s(self) -> float:
        """Stance duration of each foot [s]."""
        return self.duty * self.period_s

    @property
    def body_speed_mps(self) -> float:
        """Forward body speed [m/s] = step_length_m / period_s."""
        return self.step_length_m / self.period_s

    @property
    def stance_velocity_mps(self) -> float:
        """x velocity of a stance foot in its hip frame [m/s] (negative: backward)."""
        return -self.body_speed_mps

    def in_stance(self, gait_phase: float) -> BoolArray:
        """Per-foot stance flags (FR, FL, BR, BL) at gait phase ``gait_phase`` in [0, 1)."""
        p = _real("gait_phase", gait_phase)
        local = (p - np.asarray(self.phase)) % 1.0
        return local >= 1.0 - self.duty

    def events(self) -> tuple[float, ...]:
        """Sorted phases in [0, 1) of all lift-offs, touch-downs and phase 0 (block starts)."""
        raw = [0.0]
        for p in self.phase:
            raw += [p, (p + 1.0 - self.duty) % 1.0]
        out: list[float] = []
        for e in sorted(raw):
            if 1.0 - e < _EVENT_TOL:
                continue  # same instant as phase 0 of the next cycle
            if not out or e - out[-1] > _EVENT_TOL:
                out.append(e)
        return tuple(out)


_TROT_PHASE = (0.0, 0.5, 0.5, 0.0)  # diagonal couplets: FR+BL, then FL+BR

_GAITS: dict[str, GaitTable] = {
    "trot": GaitTable(
        period_s=0.5, duty=0.5, phase=_TROT_PHASE, step_length_m=0.1, step_height_m=0.1
    ),
    # Lateral couplets: FR+BR, then FL+BL.
    "pace": GaitTable(
        period_s=0.5, duty=0.5, phase=(0.0, 0.5, 0.0, 0.5), step_length_m=0.1, step_height_m=0.1
    ),
    # Three-point walk, one foot in the air at a time: FR, BL, FL, BR.
    "walk": GaitTable(
        period_s=1.0,
        duty=0.75,
        phase=(0.0, 0.5, 0.75, 0.25),
        step_length_m=0.1,
        step_height_m=0.1,
    ),
    "narrow_trot": GaitTable(
        period_s=0.5,
        duty=0.5,
        phase=_TROT_PHASE,
        step_length_m=0.08,
        step_height_m=0.1,
        swing_out_m=0.07,
        on_centre_line=True,
    ),
}

GAITS: Mapping[str, GaitTable] = MappingProxyType(_GAITS)
"""Named gaits, read-only. Use ``gait(name, **overrides)`` to get a modified copy."""


def gait(name: str, **overrides: Any) -> GaitTable:
    """Named gait from ``GAITS`` with any ``GaitTable`` fields replaced (re-validated)."""
    if name not in GAITS:
        raise ValueError(f"name must be one of {sorted(GAITS)}, got {name!r}")
    allowed = {f.name for f in dataclasses.fields(GaitTable)}
    unknown = sorted(set(overrides) - allowed)
    if unknown:
        raise ValueError(f"unknown GaitTable field(s) {unknown}; allowed: {sorted(allowed)}")
    return dataclasses.replace(GAITS[name], **overrides)


@dataclass(frozen=True, eq=False)
class GaitSequence:
    """A gait cycle as k Bezier blocks, repeated ``repeats`` times.

    Attributes:
        blocks_m: (12k, n) displacement control points [m], hip frames; block b is rows
            ``12b : 12b + 12``, leg-major (FR x,y,z, FL x,y,z, BR x,y,z, BL x,y,z); each curve
            is relative to the foot's position at the start of its block, so its first column
            is zero.
        durations_s: (k,) block durations [s], each > 0.
        repeats: number of times the sequence is walked, >= 1.
        contact: (k, 4) stance flags per block and leg; None infers stance from a block curve
            whose z control points are all zero.
        start_offset_m: (4, 3) foot positions at the sequence start relative to the neutral
            stance [m]; None puts each foot's cycle-mean x on neutral and starts y and z at
            neutral.

    Arrays are copied and made read-only.
    """

    blocks_m: FloatArray
    durations_s: FloatArray
    repeats: int = 1
    contact: BoolArray | None = field(default=None)
    start_offset_m: FloatArray | None = field(default=None)

    def __post_init__(self) -> None:
        blocks = np.array(self.blocks_m, dtype=np.float64)
        if blocks.ndim != 2 or blocks.shape[0] == 0 or blocks.shape[0] % ROWS_PER_BLOCK:
            raise ValueError(
                f"blocks_m must be 2-D with 12k rows (k >= 1 blocks of {ROWS_PER_BLOCK} x n), "
                f"got shape {blocks.shape}"
            )
        if blocks.shape[1] < 2:
            raise ValueError(f"blocks_m needs n >= 2 control points, got n = {blocks.shape[1]}")
        if not np.all(np.isfinite(blocks)):
            raise ValueError("blocks_m must be finite")
        k = blocks.shape[0] // ROWS_PER_BLOCK
        durations = np.array(self.durations_s, dtype=np.float64).reshape(-1)
        if durations.shape != (k,):
            raise ValueError(
                f"durations_s must have one entry per block: expected {k}, got {durations.size}"
            )
        if not np.all(np.isfinite(durations)) or np.any(durations <= 0.0):
            raise ValueError(f"durations_s must be finite and > 0 s, got {durations}")
        if (
            isinstance(self.repeats, bool)
            or not isinstance(self.repeats, (int, np.integer))
            or self.repeats < 1
        ):
            raise ValueError(f"repeats must be an int >= 1, got {self.repeats!r}")
        per_leg = blocks.reshape(k, N_LEGS, 3, -1)
        if self.contact is None:
            contact = np.all(np.abs(per_leg[:, :, 2, :]) <= _FLAT_TOL_M, axis=-1)
        else:
            contact = np.array(self.contact, dtype=bool)
            if contact.shape != (k, N_LEGS):
                raise ValueError(f"contact must have shape ({k}, {N_LEGS}), got {contact.shape}")
        if self.start_offset_m is None:
            start = np.zeros((N_LEGS, 3))
            start[:, 0] = -_cycle_mean(per_leg, durations)[:, 0]
        else:
            start = np.array(self.start_offset_m, dtype=np.float64)
            if start.shape != (N_LEGS, 3) or not np.all(np.isfinite(start)):
                raise ValueError(
                    f"start_offset_m must be a finite ({N_LEGS}, 3) array, got shape {start.shape}"
                )
        for name, arr in (
            ("blocks_m", blocks),
            ("durations_s", durations),
            ("contact", contact),
            ("start_offset_m", start),
        ):
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "repeats", int(self.repeats))

    @property
    def n_blocks(self) -> int:
        """Number of blocks k in one pass of the sequence."""
        return self.durations_s.shape[0]

    @property
    def n_points(self) -> int:
        """Control points per curve n (degree n - 1)."""
        return self.blocks_m.shape[1]

    @property
    def period_s(self) -> float:
        """Duration of one pass of the sequence [s]."""
        return float(self.durations_s.sum())

    def block(self, index: int) -> FloatArray:
        """Block ``index`` as its (12, n) displacement control points [m]."""
        if not -self.n_blocks <= index < self.n_blocks:
            raise ValueError(f"index must be in [0, {self.n_blocks}), got {index}")
        index %= self.n_blocks
        return self.blocks_m[ROWS_PER_BLOCK * index : ROWS_PER_BLOCK * (index + 1)]

    def leg_curves(self) -> FloatArray:
        """All blocks as (k, 4, 3, n): block, leg, axis (x, y, z), control point."""
        return self.blocks_m.reshape(self.n_blocks, N_LEGS, 3, self.n_points)


def _cycle_mean(per_leg: FloatArray, durations: FloatArray) -> FloatArray:
    """Time-averaged (4, 3) foot offset over one pass, relative to the sequence start [m]."""
    # Absolute offsets: each block starts where the previous one ended.
    starts = np.cumsum(per_leg[:, :, :, -1], axis=0) - per_leg[:, :, :, -1]
    # The mean of a Bezier curve over s is the mean of its control points.
    means = starts + per_leg.mean(axis=-1)
    return np.tensordot(durations, means, axes=1) / durations.sum()


def bump_points(degree: int) -> FloatArray:
    """Control points of a unit bump: 0 with zero slope and curvature at both ends, maximum 1
    at s = 0.5 (symmetric, unimodal). Needs degree >= 6."""
    pts = np.zeros(degree + 1)
    pts[3 : degree - 2] = 1.0
    return pts / float(bezier.evaluate(pts, 0.5))


def swing_curves(table: GaitTable, degree: int = DEFAULT_DEGREE) -> FloatArray:
    """Each foot's whole swing as (4, 3, degree + 1) control points relative to neutral [m].

    The swing runs from lift-off at x = -L*duty/2 to touch-down at x = +L*duty/2 over its own
    s in [0, 1] (duration ``table.swing_s``). At both ends it matches the stance: x velocity
    -L/period, zero y/z velocity and zero acceleration, so joins with stance are C2. z rises to
    ``step_height_m`` and y moves outward by ``swing_out_m`` with a maximum exactly at mid-swing.
    """
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)):
        raise ValueError(f"degree must be an int >= {MIN_DEGREE}, got {degree!r}")
    if degree < MIN_DEGREE:
        raise ValueError(f"degree must be an int >= {MIN_DEGREE}, got {degree}")
    half = 0.5 * table.step_length_m * table.duty
    dx_ds = table.stance_velocity_mps * table.swing_s  # stance velocity in swing-s units
    x = bezier.from_end_derivatives([-half, dx_ds, 0.0], [half, dx_ds, 0.0], degree)
    bump = bump_points(degree)
    curves = np.empty((N_LEGS, 3, degree + 1))
    curves[:, 0] = x
    curves[:, 1] = OUTWARD_Y[:, None] * table.swing_out_m * bump
    curves[:, 2] = table.step_height_m * bump
    return curves


def thesis_swing_curves(table: GaitTable) -> FloatArray:
    """Each foot's swing in the thesis' convention, (4, 3, 5) control points relative to
    neutral [m]: x evenly from -L*duty/2 to +L*duty/2, z (0, 0, h, 0, 0), y likewise with the
    swing-out; the apex is 3/8 of h and of the swing-out."""
    half = 0.5 * table.step_length_m * table.duty
    middle = np.zeros(THESIS_DEGREE + 1)
    middle[THESIS_DEGREE // 2] = 1.0
    curves = np.empty((N_LEGS, 3, THESIS_DEGREE + 1))
    curves[:, 0] = np.linspace(-half, half, THESIS_DEGREE + 1)
    curves[:, 1] = OUTWARD_Y[:, None] * table.swing_out_m * middle
    curves[:, 2] = table.step_height_m * middle
    return curves


def _cycle_curves(table: GaitTable, degree: int) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Per-block curves relative to neutral (k, 4, 3, n), durations (k,), contact (k, 4)."""
    events = table.events()
    bounds = [*events, 1.0]
    if table.curve == "thesis":
        degree, swing = THESIS_DEGREE, thesis_swing_curves(table)
    else:
        swing = swing_curves(table, degree)
    swing_frac = 1.0 - table.duty
    half = 0.5 * table.step_length_m * table.duty
    phase = np.asarray(table.phase)
    k = len(events)
    curves = np.zeros((k, N_LEGS, 3, degree + 1))
    contact = np.zeros((k, N_LEGS), dtype=bool)
    for b in range(k):
        width = bounds[b + 1] - bounds[b]
        # Classify by the block middle so rounding at the events cannot flip the state.
        q_mid = (0.5 * (bounds[b] + bounds[b + 1]) - phase) % 1.0
        q_start = q_mid - 0.5 * width
        for leg in range(N_LEGS):
            if q_mid[leg] >= swing_frac:  # stance: straight back at constant speed
                x0 = half - table.step_length_m * (q_start[leg] - swing_frac)
                x1 = x0 - table.step_length_m * width
                curves[b, leg, 0] = np.linspace(x0, x1, degree + 1)
                contact[b, leg] = True
            else:  # a piece of the swing, which may span several blocks
                u0 = min(max(q_start[leg] / swing_frac, 0.0), 1.0)
                u1 = min(max((q_start[leg] + width) / swing_frac, 0.0), 1.0)
                curves[b, leg] = bezier.segment(swing[leg], u0, u1)
    durations = np.diff(bounds) * table.period_s
    return curves, durations, contact


def gait_sequence(table: GaitTable, repeats: int = 1, degree: int = DEFAULT_DEGREE) -> GaitSequence:
    """Build the thesis blocks of ``table``: one block between consecutive gait events.

    Position is continuous across every block boundary and across repeats, velocity and
    acceleration too for ``curve="smooth"`` (``degree`` is the smooth curves'; the thesis' have
    5 points). ``start_offset_m`` is each foot's position at gait phase 0 relative to neutral.
    """
    curves, durations, contact = _cycle_curves(table, degree)
    start = curves[0, :, :, 0].copy()
    disp = curves - curves[:, :, :, :1]
    blocks = disp.reshape(-1, curves.shape[-1])
    return GaitSequence(blocks, durations, repeats, contact, start)


def validate_block(block: ArrayLike) -> FloatArray:
    """Check that ``block`` is one finite (12, n) block with n >= 2 and return it as floats."""
    arr = np.asarray(block, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] != ROWS_PER_BLOCK or arr.shape[1] < 2:
        raise ValueError(
            f"block must have shape ({ROWS_PER_BLOCK}, n) with n >= 2, got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError("block must be finite")
    return arr


def stack_blocks(blocks: list[ArrayLike] | tuple[ArrayLike, ...]) -> FloatArray:
    """Stack (12, n) blocks with equal n into one (12k, n) sequence array."""
    if len(blocks) == 0:
        raise ValueError("blocks must contain at least one (12, n) block")
    arrs = [validate_block(b) for b in blocks]
    widths = {a.shape[1] for a in arrs}
    if len(widths) != 1:
        raise ValueError(f"blocks must all have the same n control points, got {sorted(widths)}")
    return np.concatenate(arrs, axis=0)
