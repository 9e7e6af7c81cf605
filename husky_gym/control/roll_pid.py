"""The thesis' roll PID on the thrusters (ch. 5.1): inverted-pendulum roll error in, EDF thrust out.

The robot is treated as an inverted pendulum pivoting on its support feet; the roll error is the
pendulum's lean in the world y-z plane. The PID output is a left/right thrust difference on top
of a bias thrust, distributed over the four EDFs (order FR, FL, BR, BL) and kept inside the
one-directional limits [0, max]. Sign: a positive roll error (robot leaning towards its right,
-y) raises the thrust on the right side.

Everything is batched over a leading axis of N robots and elementwise per robot, so robot k of a
batch gets, to the bit, what it gets alone. The roll error itself, the lean about the support
feet, is geometry of the support: ``husky_gym.dynamics.support``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from husky_gym.control.protocol import BalanceInput, check_controller

# +1 for EDFs on the right side (-y): order FR, FL, BR, BL.
_RIGHT_SIDE = np.array([1.0, -1.0, 1.0, -1.0])

@dataclass(frozen=True)
class RollPIDGains:
    """Gains of the roll PID; the output u is the right-minus-left total thrust, N."""

    kp_n_per_rad: float = 500.0
    ki_n_per_rad_s: float = 200.0
    kd_ns_per_rad: float = 70.0
    bias_thrust_n: float = 5.0  # per EDF, unless RollPID is given its own bias
    integral_limit_rad_s: float = 0.2  # anti-windup clamp on the error integral

    def __post_init__(self) -> None:
        for name in ("kp_n_per_rad", "ki_n_per_rad_s", "kd_ns_per_rad", "bias_thrust_n",
                     "integral_limit_rad_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


class RollPID:
    """Discrete roll PID of N robots at a fixed control period; a ``ThrustController``.

    Args:
        gains: the PID gains, the same for every robot.
        max_thrust_n: upper limit of each EDF, N.
        dt: control period, s.
        n: number of robots.
        bias_thrust_n: per-EDF thrust at zero roll error, N, in [0, max_thrust_n]; None takes
            ``gains.bias_thrust_n``.

    State (robot k in row k): ``integral`` (N,) the clamped error integral, rad s;
    ``previous_error`` (N,) the last roll error, rad, and ``has_previous`` (N,) whether there
    is one (the difference quotient of the first tick after a reset is 0).
    """

    def __init__(self, gains: RollPIDGains, max_thrust_n: float, dt: float, n: int = 1,
                 bias_thrust_n: float | None = None) -> None:
        check_controller("max_thrust_n", max_thrust_n, dt, n)
        bias = gains.bias_thrust_n if bias_thrust_n is None else bias_thrust_n
        if not (isinstance(bias, (int, float)) and math.isfinite(bias)
                and 0 <= bias <= max_thrust_n):
            raise ValueError(f"bias_thrust_n must be a number in [0, max_thrust_n] "
                             f"([0, {max_thrust_n}] N), got {bias!r}")
        self.gains = gains
        self.max_thrust_n = float(max_thrust_n)
        self.dt = float(dt)
        self.n = int(n)
        self.bias_thrust_n = float(bias)
        self.integral = np.zeros(self.n)
        self.previous_error = np.zeros(self.n)
        self.has_previous = np.zeros(self.n, dtype=bool)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear the memory of the robots where the (N,) bool ``mask`` is True (all if None)."""
        if mask is None:
            self.integral[:] = 0.0
            self.previous_error[:] = 0.0
            self.has_previous[:] = False
            return
        m = np.asarray(mask)
        if m.shape != (self.n,) or m.dtype != bool:
            raise ValueError(f"mask must be booleans of shape ({self.n},), "
                             f"got {m.dtype} of shape {m.shape}")
        self.integral[m] = 0.0
        self.previous_error[m] = 0.0
        self.has_previous[m] = False

    def _per_robot(self, parameter: str, value: object) -> np.ndarray:
        """(N,) finite floats from an (N,) array or one number for every robot."""
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{parameter} must be numbers of shape ({self.n},)") from exc
        if a.shape != (self.n,):
            if a.ndim:
                raise ValueError(f"{parameter} must have shape ({self.n},) or be a number, "
                                 f"got shape {a.shape}")
            a = np.full(self.n, a)
        if not np.isfinite(a).all():
            raise ValueError(f"{parameter} must be finite; robots "
                             f"{np.flatnonzero(~np.isfinite(a)).tolist()} are not")
        return a

    def differential(self, roll_error: object, roll_rate: object = None) -> np.ndarray:
        """Right-minus-left total thrust u (N,), N, for this tick; advances the integral.

        Args:
            roll_error: (N,) roll error, rad (one number: the same for every robot).
            roll_rate: (N,) its rate, rad/s; None: the difference quotient of the errors.
        """
        g = self.gains
        error = self._per_robot("roll_error", roll_error)
        if roll_rate is None:
            previous = np.where(self.has_previous, self.previous_error, error)
            rate = (error - previous) / self.dt
        else:
            rate = self._per_robot("roll_rate", roll_rate)
        self.previous_error[:] = error
        self.has_previous[:] = True
        np.clip(self.integral + error * self.dt, -g.integral_limit_rad_s,
                g.integral_limit_rad_s, out=self.integral)
        return g.kp_n_per_rad * error + g.ki_n_per_rad_s * self.integral \
            + g.kd_ns_per_rad * rate

    def distribute(self, u: object) -> np.ndarray:
        """(N, 4) thrust: u (N,) split over the sides on top of the bias; the difference wins.

        Each side has two EDFs, so each carries a quarter of u. When one side would go below
        zero or above the limit, both sides shift together so the difference is kept as far as
        the limits allow.
        """
        return self._split(self._per_robot("u", u))

    def _split(self, u: np.ndarray) -> np.ndarray:
        top = self.max_thrust_n
        half_span = np.minimum(np.abs(u) / 4.0, top / 2.0)
        delta = np.copysign(half_span, u)
        level = np.clip(self.bias_thrust_n, half_span, top - half_span)
        return np.clip(level[:, None] + delta[:, None] * _RIGHT_SIDE, 0.0, top)

    def command(self, roll_error: object, roll_rate: object = None) -> np.ndarray:
        """(N, 4) EDF thrust (N, FR FL BR BL) in [0, max_thrust_n] for this tick.

        ``distribute(differential(roll_error, roll_rate))``: for callers that hold the error
        and the rate rather than a ``BalanceInput``.
        """
        return self._split(self.differential(roll_error, roll_rate))

    def __call__(self, measured: BalanceInput) -> np.ndarray:
        """(N, 4) EDF thrust from the lean (``roll_error``) and the gyro's ``roll_rate``."""
        return self.command(measured.roll_error, measured.roll_rate)
