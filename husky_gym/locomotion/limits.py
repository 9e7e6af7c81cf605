"""Joint-command limits as the Husky Carbon firmware applies them.

This module owns joint saturation to the joint ranges (:func:`saturate`, :func:`within_limits`),
the stateless per-tick speed limit (:func:`rate_limit`) and the stateful firmware rate limiter
(:class:`RateLimiter`): every control tick the command moves at most ``max_rate * dt`` rad per
joint from the previous command, and is then saturated to the joint ranges.

Joint arrays are in rad with the joints along the last axis in the order (hf, hs, knee), e.g.
``(4, 3)`` for legs FR, FL, BR, BL, ``(N, 4, 3)`` for N robots, or leg-major ``(N, 12)``. Limits
broadcast against the joint arrays, so a ``(3,)`` range serves all legs (of a leg-major
``(..., 12)`` array too, read as ``(..., 4, 3)``). The defaults are those of
:mod:`husky_gym.locomotion.kinematics` (hf +-35 deg, hs +-90 deg, knee 10..160 deg; 25 rad/s).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from husky_gym.compiled import clip, kernel
from husky_gym.locomotion.kinematics import DEFAULT_JOINT_LOWER, DEFAULT_JOINT_UPPER
from husky_gym.robot.params import ServoParams

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

DEFAULT_MAX_JOINT_SPEED = ServoParams().max_speed_rad_s
"""Firmware joint speed limit, rad/s, applied to every joint."""


def _finite_array(value: ArrayLike, name: str) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric array in rad") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def _range_arrays(lower: ArrayLike, upper: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Validate a joint range; infinite bounds are allowed and mean "no limit on that side"."""
    try:
        lo = np.array(lower, dtype=np.float64)
        hi = np.array(upper, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("lower and upper must be numeric arrays in rad") from None
    if np.any(np.isnan(lo)):
        raise ValueError("lower must not contain NaN")
    if np.any(np.isnan(hi)):
        raise ValueError("upper must not contain NaN")
    try:
        below = lo < hi
    except ValueError:
        raise ValueError(
            f"lower {lo.shape} and upper {hi.shape} must have broadcastable shapes"
        ) from None
    if not np.all(below):
        raise ValueError("lower must be < upper for every joint")
    lo.setflags(write=False)
    hi.setflags(write=False)
    return lo, hi


def _positive_scalar(value: Any, name: str, unit: str) -> float:
    message = f"{name} must be a positive finite number in {unit}, got {value!r}"
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(message) from None
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(message)
    return number


def _positive_rates(value: ArrayLike) -> FloatArray:
    try:
        rate = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("max_rate must be positive joint speeds in rad/s") from None
    # +inf is allowed on purpose: it disables the speed limit on that joint.
    if rate.size == 0 or np.any(np.isnan(rate)) or np.any(rate <= 0.0):
        raise ValueError(f"max_rate must be positive joint speeds in rad/s, got {value!r}")
    rate.setflags(write=False)
    return rate


def _broadcast_to_joints(value: FloatArray, shape: tuple[int, ...], name: str) -> FloatArray:
    try:
        return np.broadcast_to(value, shape)
    except ValueError:
        pass
    if shape and shape[-1] % 3 == 0:
        # Leg-major (..., 3k) joints: a per-joint-kind (3,) or per-leg (k, 3) value.
        try:
            legs = np.broadcast_to(value, (*shape[:-1], shape[-1] // 3, 3))
            return np.ascontiguousarray(legs).reshape(shape)
        except ValueError:
            pass
    raise ValueError(
        f"{name} of shape {value.shape} does not broadcast to the joint shape {shape}"
    )


def _row_mask(mask: ArrayLike, n: int) -> BoolArray:
    rows = np.asarray(mask)
    if rows.shape != (n,) or rows.dtype != np.bool_:
        raise ValueError(
            f"mask must be a bool array of shape ({n},) (True: reset that robot), got "
            f"{rows.dtype} {rows.shape}"
        )
    return rows


def saturate(
    q: ArrayLike,
    lower: ArrayLike = DEFAULT_JOINT_LOWER,
    upper: ArrayLike = DEFAULT_JOINT_UPPER,
) -> FloatArray:
    """Clip joint angles to their ranges.

    Args:
        q: joint angles, rad, shape (..., n_joints).
        lower: lower limits, rad, broadcastable to q (default: the leg defaults, shape (3,)).
        upper: upper limits, rad, broadcastable to q; must exceed lower everywhere.

    Returns:
        A new array of q's shape with every joint inside [lower, upper].

    Raises:
        ValueError: q not finite, limits not ordered or shapes not broadcastable.
    """
    qa = _finite_array(q, "q")
    lo, hi = _range_arrays(lower, upper)
    try:
        fits = np.broadcast_shapes(qa.shape, lo.shape, hi.shape) == qa.shape
    except ValueError:
        fits = False
    if not fits:
        raise ValueError(
            f"lower {lo.shape} and upper {hi.shape} must broadcast to the shape of q {qa.shape}"
        )
    return np.minimum(np.maximum(qa, lo), hi)


def within_limits(
    q: ArrayLike,
    lower: ArrayLike = DEFAULT_JOINT_LOWER,
    upper: ArrayLike = DEFAULT_JOINT_UPPER,
    tol: float = 0.0,
) -> BoolArray:
    """Elementwise test ``lower - tol <= q <= upper + tol`` (rad); same shape as q broadcast."""
    qa = _finite_array(q, "q")
    lo, hi = _range_arrays(lower, upper)
    if not (math.isfinite(tol) and tol >= 0.0):
        raise ValueError(f"tol must be a non-negative finite angle in rad, got {tol!r}")
    return (qa >= lo - tol) & (qa <= hi + tol)


def rate_limit(
    q_target: ArrayLike, q_prev: ArrayLike, max_rate: ArrayLike, dt: float
) -> FloatArray:
    """Move from q_prev toward q_target by at most ``max_rate * dt`` per joint (no saturation).

    Args:
        q_target: desired joint angles, rad.
        q_prev: previous command, rad, same shape as q_target.
        max_rate: joint speed limits, rad/s (> 0, may be inf), broadcastable to q_target.
        dt: control period, s (> 0).

    Returns:
        The rate-limited command, rad, shape of q_target.

    Raises:
        ValueError: bad dt or max_rate, non-finite angles or mismatched shapes.
    """
    step_dt = _positive_scalar(dt, "dt", "s")
    rate = _positive_rates(max_rate)
    target = _finite_array(q_target, "q_target")
    prev = _finite_array(q_prev, "q_prev")
    if target.shape != prev.shape:
        raise ValueError(
            f"q_target {target.shape} and q_prev {prev.shape} must have the same shape"
        )
    step = _broadcast_to_joints(rate * step_dt, target.shape, "max_rate")
    return np.minimum(np.maximum(target, prev - step), prev + step)


class JointBounds(NamedTuple):
    """A :class:`RateLimiter`'s per-value bounds, broadcast to the joint shape of its reset:
    the largest change per call ``step`` (max_rate * dt) and the ranges ``lower`` and
    ``upper``, rad, each a C-contiguous array."""

    step: FloatArray
    lower: FloatArray
    upper: FloatArray


class RateLimiter:
    """Stateful joint-command rate limiter followed by saturation, as in the firmware.

    Each call returns ``saturate(clip(q_target, q_prev - max_rate*dt, q_prev + max_rate*dt))``
    and remembers it as the next ``q_prev``. Because the stored command is always inside the
    ranges (``reset`` saturates it too), the saturation never undoes the speed bound: every
    command satisfies ``|q_cmd - q_prev| <= max_rate * dt`` and ``lower <= q_cmd <= upper``.

    Args:
        dt: control period, s (> 0).
        max_rate: joint speed limit, rad/s (> 0; inf disables it), scalar or broadcastable to
            the joint shape, e.g. (3,) per joint or (4, 3) per leg and joint.
        lower: lower joint limits, rad, broadcastable to the joint shape (-inf: none).
        upper: upper joint limits, rad, broadcastable to the joint shape (inf: none).
        q0: optional initial command; the same as calling :meth:`reset` with it.

    The joint shape is fixed by :meth:`reset` (e.g. (4, 3) for all legs, (N, 4, 3) or (N, 12)
    for N robots); calling the limiter before any reset raises RuntimeError, because the
    firmware needs a starting command. ``reset(q0, mask)`` restarts some robots of a batch
    and leaves the others' previous commands as they are. Every operation is elementwise, so
    a robot's commands do not depend on the batch.
    """

    def __init__(
        self,
        dt: float,
        max_rate: ArrayLike = DEFAULT_MAX_JOINT_SPEED,
        lower: ArrayLike = DEFAULT_JOINT_LOWER,
        upper: ArrayLike = DEFAULT_JOINT_UPPER,
        q0: ArrayLike | None = None,
    ) -> None:
        self._dt = _positive_scalar(dt, "dt", "s")
        self._max_rate = _positive_rates(max_rate)
        self._lower, self._upper = _range_arrays(lower, upper)
        self._prev: FloatArray | None = None
        self._bounds: JointBounds | None = None
        # The same arrays raveled and stacked (3, values), for the kernel: one array argument
        # is typed in C, a NamedTuple in Python on every call. Its length follows the batch,
        # so a record (whose dtype would differ per N) does not fit.
        self._flat: FloatArray | None = None
        if q0 is not None:
            self.reset(q0)

    @property
    def dt(self) -> float:
        """Control period, s."""
        return self._dt

    @property
    def max_rate(self) -> FloatArray:
        """Joint speed limits, rad/s (read-only)."""
        return self._max_rate

    @property
    def lower(self) -> FloatArray:
        """Lower joint limits, rad (read-only)."""
        return self._lower

    @property
    def upper(self) -> FloatArray:
        """Upper joint limits, rad (read-only)."""
        return self._upper

    @property
    def max_step(self) -> FloatArray:
        """Largest change per call, rad: ``max_rate * dt`` (broadcast once reset)."""
        return self._max_rate * self._dt if self._bounds is None else self._bounds.step.copy()

    @property
    def bounds(self) -> JointBounds | None:
        """The step and ranges broadcast to the joint shape (read-only), or None before the
        first reset."""
        return self._bounds

    @property
    def last_command(self) -> FloatArray | None:
        """Copy of the previous command, rad, or None before the first reset."""
        return None if self._prev is None else self._prev.copy()

    def reset(self, q0: ArrayLike, mask: ArrayLike | None = None) -> FloatArray:
        """Set the previous command (typically the measured joint angles, rad).

        The stored command is q0 saturated to the ranges, so the first commands after a reset
        from outside the ranges start at the nearest limit. Returns a copy of it.

        Args:
            q0: joint angles, rad. Without a mask it fixes the joint shape; with one it must
                have the joint shape of the earlier reset, e.g. (N, 4, 3) or (N, 12).
            mask: optional (N,) bool, True for the robots (rows of q0) to reset; the other
                rows keep their previous command, and their q0 rows are not read.

        Raises:
            ValueError: q0 not finite (in the rows reset) or its shape incompatible with the
                limits, rates or the earlier reset; mask of the wrong shape or type.
        """
        if mask is not None:
            if self._prev is None or self._bounds is None:
                raise ValueError("reset with a mask needs an earlier reset(q0) of the batch")
            rows = _row_mask(mask, self._prev.shape[0] if self._prev.ndim else -1)
            try:
                start = np.asarray(q0, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError("q0 must be a numeric array in rad") from None
            if start.shape != self._prev.shape:
                raise ValueError(
                    f"q0 must have the joint shape {self._prev.shape} of the earlier reset, "
                    f"got {start.shape}"
                )
            picked = _finite_array(start[rows], "q0")
            self._prev[rows] = np.minimum(np.maximum(picked, self._bounds.lower[rows]),
                                          self._bounds.upper[rows])
            return self._prev.copy()
        start = _finite_array(q0, "q0")
        shape = start.shape
        lo = _broadcast_to_joints(self._lower, shape, "lower")
        hi = _broadcast_to_joints(self._upper, shape, "upper")
        step = _broadcast_to_joints(self._max_rate * self._dt, shape, "max_rate")
        # Contiguous, so that the kernel reads them raveled without a copy.
        bounds = JointBounds(*(np.ascontiguousarray(a) for a in (step, lo, hi)))
        for array in bounds:
            array.flags.writeable = False
        self._bounds = bounds
        self._flat = np.stack([a.ravel() for a in bounds])
        self._flat.flags.writeable = False
        self._prev = np.minimum(np.maximum(start, bounds.lower), bounds.upper)
        return self._prev.copy()

    def restart(self, rows: BoolArray, command: FloatArray) -> FloatArray:
        """``reset(q0, rows)`` for a trusted q0 already inside the ranges: ``command`` (the
        joint shape of one robot) in the rows where ``rows`` (N,) is True. Returns a copy."""
        self._prev = np.where(rows.reshape((-1,) + (1,) * (self._prev.ndim - 1)), command,
                              self._prev)
        return self._prev.copy()

    def __call__(self, q_target: ArrayLike) -> FloatArray:
        """Rate-limit then saturate one command.

        Args:
            q_target: desired joint angles, rad, with the joint shape given to :meth:`reset`.

        Returns:
            q_cmd: the command sent this tick, rad (a new array; also kept as q_prev).

        Raises:
            RuntimeError: called before :meth:`reset`.
            ValueError: q_target not finite or of the wrong shape.
        """
        if self._prev is None or self._flat is None:
            raise RuntimeError("RateLimiter needs reset(q0) (or q0=...) before the first call")
        target = _finite_array(q_target, "q_target")
        if target.shape != self._prev.shape:
            raise ValueError(
                f"q_target must have the joint shape {self._prev.shape}, got {target.shape}"
            )
        return self.limit_trusted(target)

    def limit_trusted(self, q_target: FloatArray) -> FloatArray:
        """The limit of a trusted target, unchecked: finite, of the joint shape, after a
        reset (``__call__`` checks all three)."""
        cmd = _limit_values(q_target.ravel(), self._prev.ravel(), self._flat).reshape(
            self._prev.shape)
        self._prev = cmd
        return cmd.copy()


@kernel
def _limit_values(target, prev, bounds):  # pragma: no cover - compiled
    """Each value moved at most ``step`` from ``prev`` towards ``target``, then saturated to
    [lower, upper]: ``bounds`` (3, values) is the ``JointBounds`` raveled, row by row."""
    step, lower, upper = bounds[0], bounds[1], bounds[2]
    cmd = np.empty(target.shape[0])
    for i in range(target.shape[0]):
        c = clip(target[i], prev[i] - step[i], prev[i] + step[i])
        cmd[i] = clip(c, lower[i], upper[i])
    return cmd
