"""The thesis' roll PID on the thrusters (ch. 5.1): inverted-pendulum roll error in, EDF thrust out.

The robot is treated as an inverted pendulum pivoting on its support feet; the roll error is the
pendulum's lean in the world y-z plane. The PID output is a left/right thrust difference on top
of a bias thrust, distributed over the four EDFs (order FR, FL, BR, BL) and kept inside the
one-directional limits [0, max]. Sign: a positive roll error (robot leaning towards its right,
-y) raises the thrust on the right side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# +1 for EDFs on the right side (-y): order FR, FL, BR, BL.
_RIGHT_SIDE = np.array([1.0, -1.0, 1.0, -1.0])


def inverted_pendulum_roll(com_world: np.ndarray, support_world: np.ndarray) -> float:
    """Lean of the support->CoM line from vertical in the world y-z plane, rad.

    Positive when the CoM lies on the -y side of the support point, the same sign as a
    positive trunk roll (left side up).
    """
    dy = float(com_world[1] - support_world[1])
    dz = float(com_world[2] - support_world[2])
    return math.atan2(-dy, dz)


def inverted_pendulum_roll_rate(com_world: np.ndarray, com_velocity: np.ndarray,
                                support_world: np.ndarray, support_velocity: np.ndarray) -> float:
    """Time derivative of ``inverted_pendulum_roll``, rad/s (0 when CoM and support coincide).

    With d = CoM - support in the y-z plane and its rate d': (-d'_y d_z + d_y d'_z) / |d|^2.
    This is the rate of the lean, which on compliant legs is not the trunk's roll rate: a push
    moves the CoM sideways over the feet while the trunk rotates much less.
    """
    dy = float(com_world[1] - support_world[1])
    dz = float(com_world[2] - support_world[2])
    vy = float(com_velocity[1] - support_velocity[1])
    vz = float(com_velocity[2] - support_velocity[2])
    norm2 = dy * dy + dz * dz
    return (dy * vz - vy * dz) / norm2 if norm2 > 0.0 else 0.0


@dataclass(frozen=True)
class RollPIDGains:
    """Gains of the roll PID; the output u is the right-minus-left total thrust, N."""

    kp_n_per_rad: float = 500.0
    ki_n_per_rad_s: float = 200.0
    kd_ns_per_rad: float = 70.0
    bias_thrust_n: float = 5.0  # per EDF; what the controller sends at zero roll error
    integral_limit_rad_s: float = 0.2  # anti-windup clamp on the error integral

    def __post_init__(self) -> None:
        for name in ("kp_n_per_rad", "ki_n_per_rad_s", "kd_ns_per_rad", "bias_thrust_n",
                     "integral_limit_rad_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


class RollPID:
    """Discrete roll PID at a fixed control period, producing four EDF thrust commands."""

    def __init__(self, gains: RollPIDGains, max_thrust_n: float, dt: float) -> None:
        if not (math.isfinite(max_thrust_n) and max_thrust_n >= 0):
            raise ValueError(f"max_thrust_n must be a finite number >= 0, got {max_thrust_n!r}")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite number > 0 (s), got {dt!r}")
        if gains.bias_thrust_n > max_thrust_n:
            raise ValueError(f"bias_thrust_n must be <= max_thrust_n ({max_thrust_n} N), "
                             f"got {gains.bias_thrust_n}")
        self.gains = gains
        self.max_thrust_n = float(max_thrust_n)
        self.dt = float(dt)
        self.reset()

    def reset(self) -> None:
        self._integral = 0.0
        self._previous_error: float | None = None

    def differential(self, roll_error: float, roll_rate: float | None = None) -> float:
        """Right-minus-left total thrust u (N) for this tick; advances the integral."""
        g = self.gains
        if roll_rate is None:
            prev = roll_error if self._previous_error is None else self._previous_error
            roll_rate = (roll_error - prev) / self.dt
        self._previous_error = roll_error
        self._integral = float(np.clip(self._integral + roll_error * self.dt,
                                       -g.integral_limit_rad_s, g.integral_limit_rad_s))
        return g.kp_n_per_rad * roll_error + g.ki_n_per_rad_s * self._integral \
            + g.kd_ns_per_rad * roll_rate

    def __call__(self, roll_error: float, roll_rate: float | None = None) -> np.ndarray:
        """Four thrust commands (N, FR FL BR BL) inside [0, max_thrust_n]."""
        return self.distribute(self.differential(roll_error, roll_rate))

    def distribute(self, u: float) -> np.ndarray:
        """Split u over the sides on top of the bias; the difference wins over the bias.

        Each side has two EDFs, so each carries a quarter of u. When one side would go below
        zero or above the limit, both sides shift together so the difference is kept as far as
        the limits allow.
        """
        bias, top = self.gains.bias_thrust_n, self.max_thrust_n
        half_span = min(abs(u) / 4.0, top / 2.0)
        delta = math.copysign(half_span, u)
        level = float(np.clip(bias, half_span, top - half_span))
        return np.clip(level + delta * _RIGHT_SIDE, 0.0, top)
