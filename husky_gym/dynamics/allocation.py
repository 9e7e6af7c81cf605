"""The one thruster allocation shared by the environments and the controllers.

Frames and units: everything is in the trunk frame (x forward, y left, z up), forces in N,
torques in N m about a reference point (the trunk origin unless told otherwise, e.g. the CoM).
EDF order is the leg order FR, FL, BR, BL. Each EDF pushes along its own axis only, with a force
in [0, max_thrust_n]. The maps and the allocation take a leading batch axis (one row per robot)
and treat every row alike: row k of a batch gives, to the bit, what row k alone gives.

The controlled wrench is ``w = (Fz, Mx, My)``: vertical force, roll torque, pitch torque, or with
``yaw=True`` ``(Fz, Mx, My, Mz)``. The remaining components of the full wrench are whatever the
layout makes them: zero for vertical axes without rotor drag, a lateral force and a yaw twist
for tilted ones. Each EDF's rotor drag torque (``drag_torque_m``: N m per N of thrust about its
own axis, signed, alternating as on an X quadrotor) makes the twist pattern (FR + BL) - (FL +
BR) a yaw torque.

Reachable set of the default layout (vertical axes, EDFs at (+-x, +-y) = (+-0.12, +-0.15) m,
F = max_thrust_n = 20 N each). Writing L and R for the left and right side totals and Fr, Bk for
the front and back totals::

    Fz = L + R = Fr + Bk,   Mx = y (L - R) = 0.15 (L - R),   My = -x (Fr - Bk) = -0.12 (Fr - Bk)

The fourth combination of forces, the twist (FR + BL) - (FL + BR), does not enter (Fz, Mx, My).
Eliminating it gives the exact reachable set, with h(Fz) = min(Fz, 4 F - Fz)::

    0 <= Fz <= 4 F = 80 N
    |Mx| <= y h(Fz)                    = 0.15 min(Fz, 80 - Fz)   (at most 6.0 N m, at Fz = 40 N)
    |My| <= x h(Fz)                    = 0.12 min(Fz, 80 - Fz)   (at most 4.8 N m, at Fz = 40 N)
    |Mx| / y + |My| / x <= 2 F         = 40 N

So at a given Fz the (Mx, My) slice is a rectangle, cut to an octagon by the diamond for
F < Fz < 3 F (20 to 60 N); at Fz = 40 N it is the diamond itself. With My = 0 the largest roll
torque is ``max_roll_torque(Fz) = 0.15 min(Fz, 80 - Fz)`` N m. Tilting each axis outward by t
leaves Fz scaled by cos t and shrinks the roll lever to y cos t - z sin t (the EDFs sit z = 0.30 m
above the origin, so their thrust lines pass closer to it): 0.038 m instead of 0.15 m at 20 deg.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from husky_gym.compiled import kernel, maximum, minimum
from husky_gym.robot.params import ThrusterParams

N_THRUSTERS = 4
DEFAULT_PRIORITY: tuple[float, float, float] = (1.0, 10.0, 3.0)
# With yaw: roll first still; 1 N m of yaw error counts like 1 N of vertical force.
DEFAULT_PRIORITY_YAW: tuple[float, float, float, float] = (1.0, 10.0, 3.0, 1.0)

# Row indices of (Fz, Mx, My) and (Fz, Mx, My, Mz) in the full wrench (Fx, Fy, Fz, Mx, My, Mz).
_CONTROLLED_ROWS = (2, 3, 4)
_CONTROLLED_ROWS_YAW = (2, 3, 4, 5)

# Every EDF is either free or held at its lower or upper bound: 3**4 = 81 patterns; the first
# (all free) is the unconstrained solution that allocate() tries before the rest.
_FREE, _LOW, _HIGH = 0, 1, 2
_PATTERNS = np.array(list(itertools.product((_FREE, _LOW, _HIGH), repeat=N_THRUSTERS)))
_FREE_IN_PATTERN = _PATTERNS == _FREE  # (81, 4)

# Relative tolerances: rounding in the 4-variable solves is ~1e-15, these sit well above it and
# well below anything a caller can measure.
_BOX_TOL = 1e-12
_TIE_TOL = 1e-12
_RANK_TOL = 1e-12
# Requests beyond this (N, N m) are scaled down uniformly; the layout's reach is ~1e2.
_HUGE = 1e12

_PriorityKey = tuple[float, ...]


class AllocationTables(NamedTuple):
    """Per-pattern affine maps of one priority (``ThrusterAllocation.tables``); ``n`` patterns
    (81), ``m`` controlled wrench components.

    Attributes:
        p: (m,) the priority normalised to a largest entry of 1.
        weighted_b: (m, 4) p B.
        equal_dir: (m,) p B (1, 1, 1, 1): the weighted wrench of one unit of equal sharing.
        equal_norm2: its squared length (0 only for EDFs that cannot act on the wrench).
        box_scale: fmax times the sum of |p B|, N: the size of the box in wrench units.
        gain: (n * 4, m) K per pattern and EDF: the free forces' correction per weighted request.
        base0: (n, 4) each pattern's forces of a zero request with no equal share.
        base1: (n, 4) their change per unit of equal share.
    """

    p: np.ndarray
    weighted_b: np.ndarray
    equal_dir: np.ndarray
    equal_norm2: float
    box_scale: float
    gain: np.ndarray
    base0: np.ndarray
    base1: np.ndarray


def _array(parameter: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a finite float array of exactly ``shape``, or ValueError naming it."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{parameter} must be numbers of shape {shape}, got {value!r}") from exc
    if a.shape != shape:
        raise ValueError(f"{parameter} must have shape {shape}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{parameter} must be finite, got {a.tolist()!r}")
    return a


def _batch(parameter: str, value: object, last: int) -> np.ndarray:
    """``value`` as a finite float array of shape (..., last), or ValueError naming it."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{parameter} must be numbers of shape (..., {last})") from exc
    if a.ndim == 0 or a.shape[-1] != last:
        raise ValueError(f"{parameter} must have shape (..., {last}), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{parameter} must be finite")
    return a


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@kernel
def _into_box(f: float, fmax: float) -> float:  # pragma: no cover - compiled
    """One force clipped to [0, fmax] as ``np.clip`` does on floats: a value moves only when
    strictly outside (-0.0 stays -0.0)."""
    return 0.0 if f < 0.0 else (fmax if f > fmax else f)


@kernel
def _dot(a, x):  # pragma: no cover - compiled
    """a (m,) . x (m,), the products added in index order onto +0.0."""
    total = 0.0
    for k in range(x.shape[0]):
        total += a[k] * x[k]
    return total


@kernel
def _allocate_rows(w, t, free, fmax, lo, hi, tie_tol):  # pragma: no cover - compiled
    """Optimal forces (rows, 4) of the requests w (rows, m), row by row (see ``allocate``);
    ``t`` is the priority's ``AllocationTables``.

    Per row: the weighted request pw = p w; the equal share c (clipped to [0, fmax]); the
    all-free forces base0 + c base1 + K pw of pattern 0, which are the answer where they lie
    in the box [lo, hi]. Otherwise every pattern's forces, clipped into the box
    (``_into_box``); among the candidates that lay in the box, the smallest wrench error, and
    among those within rounding of it (``tie_tol`` relative to the request's size) the one
    closest to equal sharing, the first of equals. ``free`` (patterns, 4) says which forces
    each pattern leaves free."""
    p, weighted_b, equal_dir, equal_norm2 = t.p, t.weighted_b, t.equal_dir, t.equal_norm2
    gain, base0, base1 = t.gain, t.base0, t.base1
    rows, m = w.shape
    patterns, k = base0.shape
    forces = np.empty((rows, k))
    pw = np.empty(m)
    cand = np.empty((patterns, k))
    resid = np.empty(patterns)
    error = np.zeros(m)
    apart = np.empty(k)
    for i in range(rows):
        for r in range(m):
            pw[r] = p[r] * w[i, r]
        # equal_norm2 is 0 only for a layout whose EDFs cannot act on the wrench at all.
        share = (minimum(maximum(_dot(equal_dir, pw) / equal_norm2, 0.0), fmax)
                 if equal_norm2 > 0.0 else 0.0)
        outside = False
        for j in range(k):
            f = base0[0, j] + share * base1[0, j] + _dot(gain[j], pw)
            outside = outside or f < lo or f > hi
            forces[i, j] = _into_box(f, fmax)
        if not outside:  # the common case
            continue
        least = np.inf
        for q in range(patterns):
            resid[q] = np.inf  # a candidate outside the box is never picked
            inside = True
            for j in range(k):
                f = base0[q, j] + share * base1[q, j]
                # A force held at a bound has a zero gain row: its product is +-0, which
                # changes no sum but an exact -0.0, and this one is never -0.0.
                if free[q, j]:
                    f += _dot(gain[q * k + j], pw)
                if f < lo or f > hi:
                    inside = False
                    break
                cand[q, j] = _into_box(f, fmax)
            if inside:
                for r in range(m):
                    error[r] = _dot(cand[q], weighted_b[r]) - pw[r]
                resid[q] = math.sqrt(_dot(error, error))
            least = min(least, resid[q])
        scale = math.sqrt(_dot(pw, pw)) + t.box_scale
        limit = least + tie_tol * maximum(scale, 1.0)
        pick, closest = 0, np.inf
        for q in range(patterns):
            if resid[q] <= limit:
                for j in range(k):
                    apart[j] = cand[q, j] - share
                spread = _dot(apart, apart)
                if spread < closest:
                    pick, closest = q, spread
        for j in range(k):
            forces[i, j] = cand[pick, j]
    return forces


class ThrusterAllocation:
    """Forward wrench map and bounded allocation for four one-directional EDFs.

    Args:
        positions_m: (4, 3) EDF positions in the trunk frame, m, order FR, FL, BR, BL.
        axes: (4, 3) thrust directions in the trunk frame (normalised here; must be non-zero).
        max_thrust_n: upper force bound of every EDF, N (the lower bound is 0).
        reference_m: (3,) point in the trunk frame the torques are taken about, m.
        drag_torque_m: (4,) rotor drag torque of each EDF about its own axis per N of thrust,
            N m / N, signed (0: none).
        yaw: control (Fz, Mx, My, Mz) instead of (Fz, Mx, My).
    """

    def __init__(
        self,
        positions_m: Sequence[Sequence[float]] | np.ndarray,
        axes: Sequence[Sequence[float]] | np.ndarray,
        max_thrust_n: float,
        reference_m: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
        drag_torque_m: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0, 0.0),
        yaw: bool = False,
    ) -> None:
        positions = _array("positions_m", positions_m, (N_THRUSTERS, 3))
        directions = _array("axes", axes, (N_THRUSTERS, 3))
        norms = np.linalg.norm(directions, axis=1)
        if np.any(norms < 1e-9):
            raise ValueError(f"axes must be non-zero directions, got {directions.tolist()!r}")
        directions = directions / norms[:, None]
        fmax = float(_array("max_thrust_n", max_thrust_n, ()))
        if fmax < 0:
            raise ValueError(f"max_thrust_n must be >= 0 N, got {fmax!r}")
        reference = _array("reference_m", reference_m, (3,))
        drag = _array("drag_torque_m", drag_torque_m, (N_THRUSTERS,))
        if not isinstance(yaw, (bool, np.bool_)):
            raise ValueError(f"yaw must be True or False, got {yaw!r}")

        self._positions = _frozen(positions)
        self._axes = _frozen(directions)
        self._reference = _frozen(reference)
        self._fmax = fmax
        levers = positions - reference
        torques = np.cross(levers, directions) + drag[:, None] * directions
        self._full = _frozen(np.vstack([directions.T, torques.T]))
        self.yaw = bool(yaw)
        self._m = 4 if yaw else 3  # controlled wrench components
        self._default_priority = DEFAULT_PRIORITY_YAW if yaw else DEFAULT_PRIORITY
        rows = _CONTROLLED_ROWS_YAW if yaw else _CONTROLLED_ROWS
        self._b = _frozen(self._full[list(rows)].copy())
        self._box_tol = _BOX_TOL * max(fmax, 1.0)
        self._cache: dict[_PriorityKey, AllocationTables] = {}
        self._roll_table = self._roll_vertices()

    @classmethod
    def from_params(
        cls, thruster: ThrusterParams, reference_m: Sequence[float] = (0.0, 0.0, 0.0),
        yaw: bool = False,
    ) -> ThrusterAllocation:
        """The allocation of a ``ThrusterParams`` layout (its rotor drag included), torques
        about ``reference_m``; ``yaw`` controls Mz too."""
        return cls(thruster.positions_m(), thruster.axes(), thruster.max_thrust_n, reference_m,
                   thruster.drag_torques_m(), yaw)

    # -- layout -----------------------------------------------------------------------------

    @property
    def max_thrust_n(self) -> float:
        """Upper force bound of each EDF, N."""
        return self._fmax

    @property
    def positions_m(self) -> np.ndarray:
        """(4, 3) EDF positions in the trunk frame, m (read-only)."""
        return self._positions

    @property
    def axes(self) -> np.ndarray:
        """(4, 3) unit thrust directions in the trunk frame (read-only)."""
        return self._axes

    @property
    def reference_m(self) -> np.ndarray:
        """(3,) point the torques are taken about, trunk frame, m (read-only)."""
        return self._reference

    @property
    def matrix(self) -> np.ndarray:
        """(3, 4) B: EDF forces [N] to (Fz [N], Mx [N m], My [N m]); (4, 4) with Mz for
        ``yaw`` (read-only)."""
        return self._b

    @property
    def full_matrix(self) -> np.ndarray:
        """(6, 4) EDF forces [N] to (Fx, Fy, Fz [N], Mx, My, Mz [N m]) (read-only)."""
        return self._full

    # -- forward map ------------------------------------------------------------------------

    def wrench(self, forces_n: Sequence[float] | np.ndarray) -> np.ndarray:
        """(..., 3) controlled wrench (Fz [N], Mx, My [N m]) of (..., 4) EDF forces [N]; (..., 4)
        with Mz for ``yaw``.

        Each set of four forces is one BLAS vector-matrix product, the same call for a (4,)
        input as for every row of an (N, 4) one, so row k of a batch is the wrench of row k
        alone, to the bit (one matrix product over the whole batch rounds differently).
        """
        return self._forward("forces_n", forces_n, self._b)

    def full_wrench(self, forces_n: Sequence[float] | np.ndarray) -> np.ndarray:
        """(..., 6) full wrench (F [N]; M [N m]) of (..., 4) EDF forces [N], trunk frame.

        Batched row by row as ``wrench`` is.
        """
        return self._forward("forces_n", forces_n, self._full)

    @staticmethod
    def _forward(parameter: str, forces_n: object, matrix: np.ndarray) -> np.ndarray:
        f = _batch(parameter, forces_n, N_THRUSTERS)
        return np.matmul(f[..., None, :], matrix.T)[..., 0, :]

    # -- allocation -------------------------------------------------------------------------

    def allocate(
        self,
        wrench: Sequence[float] | np.ndarray,
        priority: Sequence[float] | np.ndarray | None = None,
    ) -> np.ndarray:
        """EDF forces (N, 4) [N] in [0, max_thrust_n] that best produce each of N wrenches.

        Args:
            wrench: (N, 3) requested (Fz [N], Mx [N m], My [N m]) about the reference point, one
                row per robot; a (3,) request gives (4,) forces. (N, 4) with Mz for ``yaw``.
            priority: (3,) (or (4,) for ``yaw``) weights p >= 0 of the wrench error, the same for
                every row; the result minimises sum_k (p_k (B f - w)_k)^2. None: the default,
                which trades 1 N m of roll error like 10 N of vertical force (roll is what keeps
                the robot on the beam) and, with yaw, 1 N m of yaw error like 1 N.

        Among the forces that minimise that error equally well (B has a null space: the twist
        pattern for the default layout) it returns the one closest to equal sharing, i.e. to
        c (1, 1, 1, 1) with c in [0, max_thrust_n] the single force that best meets the weighted
        wrench on its own. The tie-break is lexicographic, not a penalty, so a reachable wrench
        is met exactly rather than up to a penalty weight.

        Method: with four variables the bounded least-squares problem is solved exactly by
        enumeration. At the optimum every EDF is free or at a bound; for each of the 3**4
        patterns the free forces are the minimum-distance least-squares solution (a precomputed
        pseudo-inverse), and the optimum is the best of the candidates that stay in the box.
        The 16 all-bound patterns are the box vertices, so a candidate always exists. Requests
        larger than 1e12 in any component are scaled down uniformly first (at that size the box
        is below rounding next to the request, so only its direction can matter). The all-free
        solution is computed for every row; only the rows it leaves outside the box go through
        the enumeration (one compiled pass over the rows, ``_allocate_rows``).

        Rows are independent: row k of the result is, to the bit, the result for row k alone.
        """
        m = self._m
        try:
            w = np.asarray(wrench, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"wrench must be numbers of shape ({m},) or (N, {m}), got "
                             f"{wrench!r}") from exc
        if w.shape != (m,) and (w.ndim != 2 or w.shape[1] != m):
            raise ValueError(f"wrench must have shape ({m},) or (N, {m}), got shape {w.shape}")
        rows = w.reshape(-1, m)
        # One reduction checks finiteness and size at once (NaN fails the comparison).
        if not np.abs(rows).max(initial=0.0) <= _HUGE:
            if not np.isfinite(rows).all():
                bad = np.flatnonzero(~np.isfinite(rows).all(axis=1)).tolist()
                raise ValueError(f"wrench must be finite; rows {bad} are not")
            # The box is below rounding next to such a request: keep only its direction.
            big = np.abs(rows).max(axis=1)
            huge = big > _HUGE
            rows = np.where(huge[:, None], rows * (_HUGE / np.where(huge, big, 1.0))[:, None],
                            rows)
        if priority is None:
            priority = self._default_priority
        tables = None
        if isinstance(priority, tuple):
            try:
                tables = self._cache.get(priority)
            except TypeError:  # unhashable entries: let validation name the problem
                tables = None
        if tables is None:
            p_key = self._priority_key(priority)
            tables = self._cache.get(p_key) or self._tables(p_key)
        if len(rows) == 0:
            return np.zeros((0, N_THRUSTERS))
        forces = self.solve_rows(rows, tables)
        return forces[0] if w.ndim == 1 else forces

    def solve_rows(self, w: np.ndarray, tables: AllocationTables) -> np.ndarray:
        """Optimal forces (N, 4) of trusted requests: a finite (N, m) float array, N >= 1,
        entries at most 1e12 in size (``allocate`` checks and scales), and the tables of a
        validated priority (``tables``). One compiled pass, row by row (``_allocate_rows``),
        so the rounding of a row does not depend on N or on the other rows."""
        return _allocate_rows(w, tables, _FREE_IN_PATTERN, self._fmax, -self._box_tol,
                              self._fmax + self._box_tol, _TIE_TOL)

    @property
    def box_tolerance(self) -> float:
        """How far outside [0, max_thrust_n] a candidate force may lie and still count as in
        the box, N (rounding of the solves; the result is clipped into the box)."""
        return self._box_tol

    def tables(self, priority: Sequence[float] | np.ndarray | None = None) -> AllocationTables:
        """The per-pattern maps ``allocate`` uses for ``priority`` (None: the default),
        validated and cached."""
        p_key = self._priority_key(self._default_priority if priority is None else priority)
        return self._cache.get(p_key) or self._tables(p_key)

    def _priority_key(self, priority: object) -> _PriorityKey:
        p = _array("priority", priority, (self._m,))
        if np.any(p < 0) or not np.any(p > 0):
            raise ValueError(f"priority must be >= 0 with at least one > 0, got {p.tolist()!r}")
        return tuple(float(v) for v in p)

    def _tables(self, p_key: _PriorityKey) -> AllocationTables:
        """Per-pattern affine maps for one validated priority, cached under it.

        Controllers reuse one priority, so the cache is looked up with the caller's tuple before
        any validation; only validated keys are ever stored, and NaN never compares equal.
        """
        # Only the ratios of the priorities matter; normalising keeps p * w from overflowing.
        p = np.array(p_key) / max(p_key)
        weighted_b = p[:, None] * self._b
        pinvs = {}
        for free in itertools.product((False, True), repeat=N_THRUSTERS):
            idx = np.flatnonzero(free)
            k = np.zeros((N_THRUSTERS, self._m))
            if idx.size:
                k[idx] = np.linalg.pinv(weighted_b[:, idx], rcond=_RANK_TOL)
            pinvs[free] = k
        n = len(_PATTERNS)
        gain = np.empty((n, N_THRUSTERS, self._m))
        base0 = np.empty((n, N_THRUSTERS))
        base1 = np.empty((n, N_THRUSTERS))
        eye = np.eye(N_THRUSTERS)
        for i, pattern in enumerate(_PATTERNS):
            free_mask = pattern == _FREE
            k = pinvs[tuple(bool(v) for v in free_mask)]
            fixed = np.where(pattern == _HIGH, self._fmax, 0.0)
            # Free forces start at c and are corrected by K (pw - A f_start).
            project = eye - k @ weighted_b
            gain[i] = k
            base0[i] = project @ fixed
            base1[i] = project @ free_mask.astype(float)
        equal_dir = weighted_b @ np.ones(N_THRUSTERS)
        box_scale = self._fmax * float(np.abs(weighted_b).sum())
        gain = gain.reshape(n * N_THRUSTERS, self._m)
        tables = AllocationTables(p, weighted_b, equal_dir, float(equal_dir @ equal_dir),
                                  box_scale, gain, base0, base1)
        if len(self._cache) >= 16:
            self._cache.clear()
        self._cache[p_key] = tables
        return tables

    # -- reachable set ----------------------------------------------------------------------

    def max_roll_torque(self, fz_n: float | Sequence[float] | np.ndarray) -> float | np.ndarray:
        """Largest |Mx| [N m] reachable with total vertical force ``fz_n`` [N] and My = 0.

        Exact for any layout: it is a linear programme over the force box with two equality
        constraints (Fz = fz, My = 0), so the optimum sits on a vertex, where at most rank (<= 2)
        forces lie strictly inside their bounds. Those vertices are enumerated once at
        construction, each as forces affine in fz with the fz interval on which they are
        feasible. A force ``fz_n`` no forces in the box can produce together with My = 0 gets 0.
        Accepts a scalar (returns a float) or an array (returns an array of its shape).
        """
        fz = np.asarray(fz_n, dtype=float)
        if not np.all(np.isfinite(fz)):
            raise ValueError(f"fz_n must be finite, got {fz_n!r}")
        lo, hi, m0, m1 = self._roll_table
        tol = 1e-9 * max(self._fmax, 1.0)
        f = fz[..., None]
        ok = (f >= lo - tol) & (f <= hi + tol)
        best = np.max(np.where(ok, np.abs(m0 + f * m1), 0.0), axis=-1)
        return float(best) if best.ndim == 0 else best

    def _roll_vertices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Vertices of {f in box: Fz = fz, My = 0} as f = x0 + fz x1, with their fz range."""
        constraints = self._b[[0, 2]]  # rows Fz, My
        roll = self._b[1]
        u, s, vt = np.linalg.svd(constraints)
        rank = int(np.sum(s > _RANK_TOL * max(float(s[0]), 1e-300))) if s[0] > 0 else 0
        reduced = s[:rank, None] * vt[:rank]  # independent rows of the constraints
        rhs_per_fz = u[0, :rank]  # reduced right-hand side is fz * this
        # If (1, 0) is not in the constraints' range, only fz = 0 can be met (e.g. My ~ Fz).
        only_zero = float(np.linalg.norm(u[0, rank:])) > 1e-9
        tol = _BOX_TOL * max(self._fmax, 1.0)
        rows: list[tuple[float, float, float, float]] = []
        for basis in itertools.combinations(range(N_THRUSTERS), rank):
            b_idx = list(basis)
            n_idx = [j for j in range(N_THRUSTERS) if j not in basis]
            sub = reduced[:, b_idx]
            if rank and np.linalg.matrix_rank(sub, tol=_RANK_TOL * np.abs(reduced).max()) < rank:
                continue
            inv = np.linalg.inv(sub) if rank else np.zeros((0, 0))
            for bounds in itertools.product((0.0, self._fmax), repeat=len(n_idx)):
                x0 = np.zeros(N_THRUSTERS)
                x1 = np.zeros(N_THRUSTERS)
                x0[n_idx] = bounds
                if rank:
                    x0[b_idx] = -inv @ (reduced[:, n_idx] @ np.array(bounds))
                    x1[b_idx] = inv @ rhs_per_fz
                lo, hi = (0.0, 0.0) if only_zero else (-np.inf, np.inf)
                for j in b_idx:  # 0 <= x0_j + fz x1_j <= fmax
                    if abs(x1[j]) < 1e-15:
                        if not -tol <= x0[j] <= self._fmax + tol:
                            lo, hi = np.inf, -np.inf
                        continue
                    a, b = (-x0[j]) / x1[j], (self._fmax - x0[j]) / x1[j]
                    lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
                if lo <= hi:
                    rows.append((lo, hi, float(roll @ x0), float(roll @ x1)))
        table = np.array(rows, dtype=float).reshape(-1, 4)
        return table[:, 0], table[:, 1], table[:, 2], table[:, 3]
