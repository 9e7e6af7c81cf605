"""Kinematics of one Husky Carbon leg (HF, HS, knee) in its hip frame.

This module owns the leg geometry and joint-range model (:class:`LegKinematics`): forward
kinematics, closed-form inverse kinematics with an exact Euclidean projection of unreachable
targets onto the joint-limited workspace, the analytic Jacobian, and the neutral-stance helper.
Joint saturation and rate limiting of commands live in :mod:`husky_gym.locomotion.limits`.

Frames and conventions (fixed project-wide; the MuJoCo model is built to match):

* Leg order FR, FL, BR, BL (index 0..3). Trunk frame: x forward, y left, z up.
* Hip frame: origin at the hip joint, where the hip-frontal (HF) and hip-sagittal (HS) axes
  intersect; axes parallel to the trunk frame at zero joint angles. All four legs share the same
  model in their own hip frame, so one :class:`LegKinematics` serves a ``(4, 3)`` batch.
* Joints ``q = (hf, hs, knee)`` in rad. HF rotates about the hip x axis, then HS about the
  rotated y axis at the same point, then the knee about the y axis at the end of the thigh::

      p_foot = Rx(hf) @ Ry(hs) @ ([0, 0, -l1] + Ry(knee) @ [0, 0, -l2])

  Positive hs swings the foot backward (-x), positive knee folds the shank backward (the knee
  points forward), positive hf moves the foot toward +y.
* Positions are in metres in the hip frame. Every method is vectorised over any leading batch
  shape ``(..., 3)`` with no Python loop over legs.

Inverse kinematics uses the knee-positive branch (the knee range lies in (0, pi]) and, for a
target outside the workspace, returns in-range joints whose foot position is the nearest
reachable point (see :meth:`LegKinematics.inverse`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from husky_gym.compiled import clip, kernel, record
from husky_gym.robot.names import JOINT_KINDS
from husky_gym.robot.params import LegParams

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

JOINT_NAMES: tuple[str, ...] = JOINT_KINDS
"""Joint order along the last axis of every joint array."""

_LEG = LegParams()  # the defaults come from the robot's one parameter source
DEFAULT_THIGH_LENGTH = _LEG.thigh_length_m
"""Hip-to-knee length l1 in m."""

DEFAULT_SHANK_LENGTH = _LEG.shank_length_m
"""Knee-to-foot-centre length l2 in m."""


def _readonly(values: ArrayLike) -> FloatArray:
    arr = np.array(values, dtype=np.float64)
    arr.setflags(write=False)
    return arr


DEFAULT_JOINT_LOWER: FloatArray = _readonly([lo for lo, _ in _LEG.joint_range_rad])
"""Default lower joint limits (hf, hs, knee) in rad."""

DEFAULT_JOINT_UPPER: FloatArray = _readonly([hi for _, hi in _LEG.joint_range_rad])
"""Default upper joint limits (hf, hs, knee) in rad."""

# A reachable target computed from in-range joints can land a few ulps outside a limit; this
# tolerance keeps such targets "reachable" while the final clip moves the joints by at most
# ~1e-10 rad (~5e-11 m at the foot), far below any physical resolution.
_ANGLE_TOL = 1e-10  # rad

# Targets farther than this (m, per coordinate) are shrunk along their direction before solving so
# that squares cannot overflow; the nearest workspace point then differs by ~R^2/|p| ~ 1e-100 m.
_HUGE = 1e100


class WorkspaceArcs(NamedTuple):
    """The four circular arcs that bound the planar (hs, knee) workspace, one entry per arc
    ((4,) arrays): knee at its lower and upper limit, then hs at its lower and upper limit.

    In planar coordinates (a, b) = (depth, -x) [m] an arc has centre (``ca``, ``cb``), radius
    ``r``, mid angle ``mid`` and half width ``half`` [rad]; along it the free joint is the arc
    angle minus a constant: at arc angle ``mid + d`` the joints are (``hs0 + d * dhs``,
    ``k0 + d * dk``) [rad], ``dhs`` and ``dk`` 1 for the free joint and 0 for the fixed one.
    """

    ca: FloatArray
    cb: FloatArray
    r: FloatArray
    mid: FloatArray
    half: FloatArray
    hs0: FloatArray
    k0: FloatArray
    dhs: FloatArray
    dk: FloatArray


class LegConstants(NamedTuple):
    """What the IK kernels and their reference forms (``locomotion.reference``) read of a
    :class:`LegKinematics`, derived once from its lengths [m] and ranges [rad].

    Attributes:
        l1, l2: thigh and shank lengths [m].
        sum_sq: l1^2 + l2^2 [m^2]; inv_2l1l2: 1 / (2 l1 l2) [1/m^2] (the knee's cosine law).
        hf_mid: centre of the hf range [rad], with its cosine and sine.
        hf_half: half width of the hf range [rad].
        lower, upper: (3,) joint limits (hf, hs, knee) [rad].
        arcs: the planar workspace's boundary.
    """

    l1: float
    l2: float
    sum_sq: float
    inv_2l1l2: float
    hf_mid: float
    cos_hf_mid: float
    sin_hf_mid: float
    hf_half: float
    lower: FloatArray
    upper: FloatArray
    arcs: WorkspaceArcs



def _positive_length(value: Any, name: str) -> float:
    try:
        length = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive finite length in m, got {value!r}") from None
    if not (math.isfinite(length) and length > 0.0):
        raise ValueError(f"{name} must be a positive finite length in m, got {value!r}")
    return length


def _joint_vector(value: Any, name: str) -> FloatArray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 joint angles (hf, hs, knee) in rad") from None
    if arr.shape != (3,):
        raise ValueError(f"{name} must have shape (3,) (hf, hs, knee) in rad, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    arr.setflags(write=False)
    return arr


def _as_batch(value: ArrayLike, name: str) -> tuple[FloatArray, float]:
    """Convert to a float array of shape (..., 3); also return max |value| (0 when empty)."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {arr.shape}")
    if arr.size == 0:
        return arr, 0.0
    # One reduction serves both checks: max() propagates NaN and inf.
    peak = float(np.abs(arr).max())
    if not math.isfinite(peak):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr, peak


@kernel
def _planar(a: float, b: float, d2: float, c: LegConstants
            ) -> tuple[float, float]:  # pragma: no cover - compiled
    """(hs, knee) of one planar target; see ``LegKinematics.planar_ik``."""
    cos_k = (d2 - c.sum_sq) * c.inv_2l1l2
    ck = clip(cos_k, -1.0, 1.0)
    knee = math.acos(ck) + (ck - cos_k)
    big_a = c.l1 + c.l2 * ck
    big_b = c.l2 * math.sqrt(1.0 - ck * ck)
    # (a + ib) = e^{i hs} (A + iB): one atan2 of (a + ib)(A - iB) gives hs in (-pi, pi].
    return math.atan2(b * big_a - a * big_b, a * big_a + b * big_b), knee


@kernel
def _planar_rows(a, b, d2, constants):  # pragma: no cover - compiled
    c = constants[0]
    hs, knee = np.empty(a.shape[0]), np.empty(a.shape[0])
    for i in range(a.shape[0]):
        hs[i], knee[i] = _planar(a[i], b[i], d2[i], c)
    return hs, knee


@kernel
def _inverse_rows(p, c):  # pragma: no cover - compiled
    """Clipped joints (m, 3) and reachability (m,) of targets p (m, 3), target by target; c
    the leg's ``LegConstants`` record (one element of ``LegKinematics.record``)."""
    m = p.shape[0]
    hf_mid, lower, upper = c.hf_mid, c.lower, c.upper
    q, ok = np.empty((m, 3)), np.empty(m, np.bool_)
    raw = np.empty(3)
    for i in range(m):
        x, y, z = p[i, 0], p[i, 1], p[i, 2]
        if hf_mid == 0.0:
            u, v = -z, y
        else:
            u, v = y * c.sin_hf_mid - z * c.cos_hf_mid, y * c.cos_hf_mid + z * c.sin_hf_mid
        # (u, v) is the target's (depth, lateral) pair seen from the hf range centre. Flipping
        # both keeps the plane angle within +-pi/2 of the centre, the only half that can hold
        # an in-range hf; the in-plane depth then changes sign (foot above the hip there).
        sgn = math.copysign(1.0, u)
        r = np.hypot(y, z)
        raw[0] = math.atan2(v * sgn, u * sgn)
        if hf_mid != 0.0:
            raw[0] += hf_mid
        raw[1], raw[2] = _planar(r * sgn, -x, x * x + r * r, c)
        # Reachable iff the unclipped solution is in range; the deviation is summed over the
        # three joints in order.
        dev = 0.0
        for j in range(3):
            q[i, j] = clip(raw[j], lower[j], upper[j])
            dev = dev + abs(raw[j] - q[i, j]) if j else abs(raw[j] - q[i, j])
        ok[i] = dev <= _ANGLE_TOL
    return q, ok


@kernel
def _wrapped(angle: float) -> float:  # pragma: no cover - compiled
    """The angle (rad) wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@kernel
def _project_rows(p, c):  # pragma: no cover - compiled
    """The nearest reachable point of each target p (n, 3) [m]: in-range joints (n, 3) [rad]
    and whether the target itself was reachable (n,); see ``LegKinematics.inverse``.

    With the foot at planar point (a, b) = (w, -x) and hf, the squared distance is
    (x_f - x)^2 + (w - c)^2 + r^2 - c^2, c = r cos(hf - theta), theta the target's plane angle.
    Given the sign of w the best hf maximises +-c, i.e. is the range point nearest to theta
    (w > 0) or to theta + pi (w < 0): two candidates. Angles are relative to the hf range
    centre. A planar target outside the planar workspace lands on the nearest point of one of
    the four boundary arcs, found by clipping its angle about the arc's centre to the arc.
    Costs are squared distances minus |p|^2 (the same ordering, without losing resolution for
    far targets); per candidate, option 0 is the in-plane solution (only for a reachable planar
    target; -inf for an exact one, which always wins) and 1..4 the arcs; the first lowest of
    the ten wins.
    """
    n = p.shape[0]
    half, lower, upper, arcs = c.hf_half, c.lower, c.upper, c.arcs
    cos_hf_mid, sin_hf_mid = c.cos_hf_mid, c.sin_hf_mid
    q, exact_any = np.empty((n, 3)), np.zeros(n, np.bool_)
    d_clip, hs_in, k_in = np.empty(2), np.empty(2), np.empty(2)
    d_arc = np.empty((2, 4))
    for i in range(n):
        x, y, z = p[i, 0], p[i, 1], p[i, 2]
        theta = math.atan2(y * cos_hf_mid + z * sin_hf_mid, y * sin_hf_mid - z * cos_hf_mid)
        r = np.hypot(y, z)
        b = -x
        best_cost, best = 0.0, 0
        for cand in range(2):
            d_cand = _wrapped(theta + (0.0 if cand == 0 else math.pi))
            d_clip[cand] = clip(d_cand, -half, half)
            w = r * math.cos(d_clip[cand] - theta)
            d2 = w * w + b * b
            hs_in[cand], k_in[cand] = _planar(w, b, d2, c)
            ok_in = (hs_in[cand] >= lower[1] - _ANGLE_TOL and hs_in[cand] <= upper[1] + _ANGLE_TOL
                     and k_in[cand] >= lower[2] - _ANGLE_TOL
                     and k_in[cand] <= upper[2] + _ANGLE_TOL)
            exact = ok_in and abs(d_cand) <= half + _ANGLE_TOL
            exact_any[i] = exact_any[i] or exact
            cost = -math.inf if exact else (-d2 if ok_in else math.inf)
            if cand == 0 or cost < best_cost:
                best_cost, best = cost, cand * 5
            for arc in range(4):
                phi = math.atan2(b - arcs.cb[arc], w - arcs.ca[arc])
                d = clip(_wrapped(phi - arcs.mid[arc]), -arcs.half[arc], arcs.half[arc])
                d_arc[cand, arc] = d
                ang = arcs.mid[arc] + d
                pa = arcs.ca[arc] + arcs.r[arc] * math.cos(ang)
                pb = arcs.cb[arc] + arcs.r[arc] * math.sin(ang)
                cost = pa * pa + pb * pb - 2.0 * (pa * w + pb * b)
                if cost < best_cost:
                    best_cost, best = cost, cand * 5 + 1 + arc
        cand, opt = best // 5, best % 5
        arc = max(opt - 1, 0)
        q[i, 0] = d_clip[cand] + c.hf_mid
        if opt == 0:
            q[i, 1], q[i, 2] = hs_in[cand], k_in[cand]
        else:
            q[i, 1] = arcs.hs0[arc] + d_arc[cand, arc] * arcs.dhs[arc]
            q[i, 2] = arcs.k0[arc] + d_arc[cand, arc] * arcs.dk[arc]
        for j in range(3):
            q[i, j] = clip(q[i, j], lower[j], upper[j])
    return q, exact_any


@kernel
def _solve_rows(p, constants):  # pragma: no cover - compiled
    """Joints (m, 3) and reachability (m,) of targets p (m, 3) for the leg of ``constants``
    (``LegKinematics.record``): ``_inverse_rows``, and the targets it finds out of reach
    projected (``_project_rows``)."""
    c = constants[0]
    q, ok = _inverse_rows(p, c)
    bad = np.flatnonzero(~ok)
    if bad.size:
        q_bad, ok_bad = _project_rows(p[bad], c)
        for row, i in enumerate(bad):
            q[i] = q_bad[row]
            ok[i] = ok_bad[row]
    return q, ok


@dataclass(frozen=True, eq=False)
class LegKinematics:
    """Geometry and joint ranges of one leg; vectorised FK, IK and Jacobian in the hip frame.

    Attributes:
        thigh_length: l1, hip joint to knee joint, m (> 0).
        shank_length: l2, knee joint to foot centre, m (> 0).
        joint_lower: lower limits (hf, hs, knee), rad, shape (3,).
        joint_upper: upper limits (hf, hs, knee), rad, shape (3,).

    Requirements checked at construction (ValueError naming the field): positive finite lengths,
    finite limits in [-pi, pi] with lower < upper, an hf range narrower than pi (so each target
    has one leg plane), and a knee range inside (0, pi] (the knee-positive IK branch).

    Instances are immutable and hashable; the limit arrays are read-only copies.
    """

    thigh_length: float = DEFAULT_THIGH_LENGTH
    shank_length: float = DEFAULT_SHANK_LENGTH
    joint_lower: FloatArray = field(default_factory=lambda: DEFAULT_JOINT_LOWER.copy())
    joint_upper: FloatArray = field(default_factory=lambda: DEFAULT_JOINT_UPPER.copy())

    constants: LegConstants = field(init=False, repr=False)
    """The derived constants the IK kernels read (see :class:`LegConstants`)."""
    record: np.ndarray = field(init=False, repr=False)
    """``constants`` as the record the IK kernels take (``compiled.record``)."""
    # Derived in __post_init__ for forward and jacobian (plain arrays combine fastest).
    _links: FloatArray = field(init=False, repr=False)
    _neg_links: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        l1 = _positive_length(self.thigh_length, "thigh_length")
        l2 = _positive_length(self.shank_length, "shank_length")
        lower = _joint_vector(self.joint_lower, "joint_lower")
        upper = _joint_vector(self.joint_upper, "joint_upper")
        bad = [JOINT_NAMES[i] for i in range(3) if not lower[i] < upper[i]]
        if bad:
            raise ValueError(
                f"joint_lower must be < joint_upper for every joint; violated for {bad}"
            )
        if np.any(np.abs(lower) > np.pi) or np.any(np.abs(upper) > np.pi):
            raise ValueError("joint_lower and joint_upper must lie in [-pi, pi] rad")
        if upper[0] - lower[0] >= np.pi:
            raise ValueError(
                "joint_lower/joint_upper: the hf range must be narrower than pi rad so that a "
                "target lies in a single leg plane"
            )
        if lower[2] <= 0.0:
            raise ValueError(
                "joint_lower: the knee lower limit must be > 0 rad (knee-positive IK branch)"
            )
        object.__setattr__(self, "thigh_length", l1)
        object.__setattr__(self, "shank_length", l2)
        object.__setattr__(self, "joint_lower", lower)
        object.__setattr__(self, "joint_upper", upper)
        self._precompute()

    def _precompute(self) -> None:
        """Derive the cached constants from the validated geometry and ranges."""
        l1, l2 = self.thigh_length, self.shank_length
        lo, hi = self.joint_lower, self.joint_upper
        hf_mid = 0.5 * (lo[0] + hi[0])
        hs_mid = 0.5 * (lo[1] + hi[1])
        k_mid = 0.5 * (lo[2] + hi[2])
        # The planar workspace (see inverse) is bounded by four circular arcs, the images of the
        # edges of the (hs, knee) box. In planar coordinates (a, b) = (depth, -x):
        #   knee fixed at k:  centre 0, radius |l1 + l2 e^{ik}|, angle hs + arg(l1 + l2 e^{ik})
        #   hs fixed at h:    centre l1 e^{ih}, radius l2, angle h + knee
        # so along every arc the free joint equals (arc angle - constant).
        arcs = []
        for k in (lo[2], hi[2]):
            d = math.hypot(l1 + l2 * math.cos(k), l2 * math.sin(k))
            beta = math.atan2(l2 * math.sin(k), l1 + l2 * math.cos(k))
            arcs.append((0.0, 0.0, d, hs_mid + beta, 0.5 * (hi[1] - lo[1]), hs_mid, k, 1.0, 0.0))
        for h in (lo[1], hi[1]):
            arcs.append(
                (
                    l1 * math.cos(h),
                    l1 * math.sin(h),
                    l2,
                    h + k_mid,
                    0.5 * (hi[2] - lo[2]),
                    h,
                    k_mid,
                    0.0,
                    1.0,
                )
            )
        table = np.array(arcs, dtype=np.float64).T
        constants = LegConstants(
            l1=l1, l2=l2, sum_sq=l1 * l1 + l2 * l2, inv_2l1l2=1.0 / (2.0 * l1 * l2),
            hf_mid=float(hf_mid), cos_hf_mid=math.cos(hf_mid), sin_hf_mid=math.sin(hf_mid),
            hf_half=float(0.5 * (hi[0] - lo[0])), lower=lo, upper=hi,
            arcs=WorkspaceArcs(*(_readonly(row) for row in table)))
        object.__setattr__(self, "constants", constants)
        object.__setattr__(self, "record", record(constants))
        object.__setattr__(self, "_links", _readonly([l1, l2]))
        object.__setattr__(self, "_neg_links", _readonly([-l1, -l2]))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LegKinematics):
            return NotImplemented
        return (
            self.thigh_length == other.thigh_length
            and self.shank_length == other.shank_length
            and bool(np.array_equal(self.joint_lower, other.joint_lower))
            and bool(np.array_equal(self.joint_upper, other.joint_upper))
        )

    def __hash__(self) -> int:
        return hash(
            (
                self.thigh_length,
                self.shank_length,
                tuple(self.joint_lower.tolist()),
                tuple(self.joint_upper.tolist()),
            )
        )

    # ------------------------------------------------------------------ workspace facts

    @property
    def max_reach(self) -> float:
        """Largest hip-to-foot distance, m (knee at its lower limit)."""
        return float(self.constants.arcs.r[0])

    @property
    def min_reach(self) -> float:
        """Smallest hip-to-foot distance, m (knee at its upper limit)."""
        return float(self.constants.arcs.r[1])

    def in_range(self, q: ArrayLike, tol: float = 0.0) -> BoolArray:
        """Whether joint angles q (..., 3) in rad lie within the ranges (widened by tol rad)."""
        qa, _ = _as_batch(q, "q")
        ok = (qa >= self.joint_lower - tol) & (qa <= self.joint_upper + tol)
        return np.all(ok, axis=-1)

    # ------------------------------------------------------------------ forward / Jacobian

    def _leg_plane(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Return (sin, cos, x, w) for q of shape (..., 3).

        sin and cos are of (hf, hs, hs + knee); (x, w) is the foot in the leg plane, m, with w
        the depth along the plane's down axis, so that p = (x, w sin hf, -w cos hf).
        """
        angles = q.copy()
        # Column 2 becomes the absolute shank pitch hs + knee so that sin and cos each take one
        # ufunc call, and the two-link sums become one small matmul each.
        angles[..., 2] += q[..., 1]
        sn = np.sin(angles)
        cs = np.cos(angles)
        x = sn[..., 1:] @ self._neg_links
        w = cs[..., 1:] @ self._links
        return sn, cs, x, w

    def forward(self, q: ArrayLike) -> FloatArray:
        """Foot-centre position in the hip frame, m.

        Args:
            q: joint angles (hf, hs, knee) in rad, shape (..., 3). Not checked against the
                ranges: FK is defined everywhere.

        Returns:
            p: shape (..., 3), hip frame (x forward, y left, z up), m.

        Raises:
            ValueError: q has the wrong shape or is not finite.
        """
        qa, _ = _as_batch(q, "q")
        sn, cs, x, w = self._leg_plane(qa)
        out = np.empty_like(qa)
        out[..., 0] = x
        np.multiply(w, sn[..., 0], out=out[..., 1])
        np.multiply(w, cs[..., 0], out=out[..., 2])
        np.negative(out[..., 2], out=out[..., 2])
        return out

    def jacobian(self, q: ArrayLike) -> FloatArray:
        """Analytic Jacobian dp/dq of :meth:`forward`.

        Args:
            q: joint angles (hf, hs, knee) in rad, shape (..., 3).

        Returns:
            J: shape (..., 3, 3) in m/rad; ``J[..., i, j] = d p_i / d q_j`` with p in the hip
            frame, columns ordered (hf, hs, knee).

        Raises:
            ValueError: q has the wrong shape or is not finite.
        """
        qa, _ = _as_batch(q, "q")
        sn, cs, x, w = self._leg_plane(qa)
        sf, cf = sn[..., 0], cs[..., 0]
        l2s = self.constants.l2 * sn[..., 2]
        l2c = self.constants.l2 * cs[..., 2]
        # p = (x, w sf, -w cf) with dx/dhs = -w, dw/dhs = x, dx/dk = -l2 c, dw/dk = -l2 s.
        jac = np.empty((*qa.shape, 3), dtype=np.float64)
        jac[..., 0, 0] = 0.0
        jac[..., 1, 0] = w * cf
        jac[..., 2, 0] = w * sf
        jac[..., 0, 1] = -w
        jac[..., 1, 1] = x * sf
        jac[..., 2, 1] = -x * cf
        jac[..., 0, 2] = -l2c
        jac[..., 1, 2] = -l2s * sf
        jac[..., 2, 2] = l2s * cf
        return jac

    # ------------------------------------------------------------------ inverse kinematics

    def planar_ik(
        self, a: FloatArray, b: FloatArray, d2: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Knee-positive 2-link IK for planar targets (a, b) = (depth, -x), m; d2 = a^2 + b^2.

        Returns unclipped (hs, knee) in rad. A target too far or too close has no knee angle;
        its knee is pushed past 0 or pi by the cos-domain excess, so that a range check on the
        returned angles alone tells whether the target is reachable. hs is the exact value for
        the in-domain part of that knee.
        """
        a, b, d2 = np.broadcast_arrays(a, b, d2)
        hs, knee = _planar_rows(a.ravel(), b.ravel(), d2.ravel(), self.record)
        return hs.reshape(a.shape), knee.reshape(a.shape)

    def inverse(self, p: ArrayLike) -> tuple[FloatArray, BoolArray]:
        """Closed-form IK for foot targets in the hip frame, with workspace projection.

        The target is split into its leg plane (hf, from ``atan2(y, -z)``; a target above the
        hip in that plane uses the opposite plane orientation when that keeps hf in range) and a
        knee-positive 2-link solution in that plane.

        Projection rule: if the target is not reachable with in-range joints (too far, too
        close, above the hip, laterally beyond the hf range, ...), the returned joints are in
        range and their foot position ``forward(q)`` is the point of the joint-limited workspace
        nearest to the target in Euclidean distance (exact, not iterative). It is found by
        reducing the problem to the leg plane: for a fixed hf the squared distance is the
        in-plane distance plus a constant, the optimal hf is the range point angularly nearest
        to the target's plane or to its opposite, and the nearest point of the planar
        workspace is the target itself or lies on one of the four arcs that are the images of
        the joint-range edges. Ties are broken towards the first candidate found.

        Args:
            p: foot targets in the hip frame, m, shape (..., 3), e.g. (N, 4, 3) for N robots'
                legs. Coordinates beyond 1e100 m are shrunk along their direction first, which
                changes the answer by ~1e-100 m. Each target is solved alone (elementwise
                arithmetic, the projection row by row), so a target's result does not depend
                on the batch it came in.

        Returns:
            q: joint angles (hf, hs, knee), rad, shape (..., 3), always finite and in range.
            reachable: bool, shape (...); True where ``forward(q)`` equals p (to ~1e-10 m).

        Raises:
            ValueError: p has the wrong shape or is not finite.
        """
        pa, peak = _as_batch(p, "p")  # the one check: a single max over |p|
        if peak > _HUGE:
            row_peak = np.abs(pa).max(axis=-1, keepdims=True)
            pa = pa * np.where(row_peak > _HUGE, _HUGE / np.maximum(row_peak, _HUGE), 1.0)
        return self.inverse_trusted(pa)

    def inverse_trusted(self, pa: FloatArray) -> tuple[FloatArray, BoolArray]:
        """``inverse`` of trusted targets, unchecked: finite float, (..., 3), no coordinate
        beyond 1e100 m (``inverse`` checks and scales)."""
        q, ok = _solve_rows(pa.reshape(-1, 3), self.record)
        return q.reshape(pa.shape), ok.reshape(pa.shape[:-1])

    def neutral(self, height: ArrayLike) -> FloatArray:
        """Joint angles that put the foot straight under the hip, at ``p = (0, 0, -height)``.

        Args:
            height: depth of the foot centre below the hip joint, m (> 0); any shape.

        Returns:
            q: (hf, hs, knee) in rad, shape ``height.shape + (3,)``; hf = 0 for the default
            symmetric hf range, hs < 0 (thigh forward) and knee > 0.

        Raises:
            ValueError: height is not positive and finite, or that depth is not reachable.
        """
        h = np.asarray(height, dtype=np.float64)
        if h.size and not (np.all(np.isfinite(h)) and np.all(h > 0.0)):
            raise ValueError(f"height must be positive and finite (m), got {height!r}")
        target = np.zeros((*h.shape, 3), dtype=np.float64)
        target[..., 2] = -h
        q, ok = self.inverse(target)
        if not np.all(ok):
            raise ValueError(
                f"height {height!r} m is not reachable straight under the hip with the joint ranges"
            )
        return q
