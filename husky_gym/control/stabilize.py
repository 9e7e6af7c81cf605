"""A flight controller's "Stabilize" mode on the four EDFs: attitude PIDs and a quad X mixer.

The lab ran the Husky's EDFs from a Pixhawk in "Stabilize" (thesis ch. 6): the trunk's roll,
pitch and yaw from the IMU's Euler angles are held at level (yaw at its heading when engaged)
by one PID per axis, and the three torque demands are mixed onto the four EDFs around a
throttle, as on an X quadrotor. There is no model of the legs or of the inverted pendulum they
form, which is what separates it from the roll PID (``roll_pid``) and the thrust MPC.

Mixer: thrust f_i = T + Mx y_i / (4 y^2) - My x_i / (4 x^2) + Mz s_i / (4 k) for an EDF at
(x_i, y_i) with spin sign s_i and drag-torque ratio k (N m per N), the least-squares inverse of
vertical thrusts on the layout; within [0, max] the throttle T moves before the torques do (as a
flight controller favours attitude over throttle). With k = 0 (no rotor drag modelled) the yaw
demand has no effect and is left out.

Batched over a leading axis of N robots, elementwise per robot; a ``ThrustController``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from husky_gym.control.protocol import BalanceInput, check_controller
from husky_gym.robot.params import ThrusterParams


@dataclass(frozen=True)
class AxisGains:
    """One attitude axis: torque = -(kp e + ki integral(e) + kd rate), N m."""

    kp_nm_per_rad: float
    ki_nm_per_rad_s: float = 0.0
    kd_nms_per_rad: float = 0.0
    integral_limit_rad_s: float = 0.2  # anti-windup clamp on the error integral

    def __post_init__(self) -> None:
        for name in ("kp_nm_per_rad", "ki_nm_per_rad_s", "kd_nms_per_rad",
                     "integral_limit_rad_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class StabilizeGains:
    """Gains of the three attitude loops (assumed; the lab's Pixhawk tuning is not published).

    Roll matches the roll PID's loop gain through the EDFs' lever arm (500 N/rad x 0.15 m);
    pitch is softer, since the legs hold most of it; yaw acts only through rotor drag.
    """

    roll: AxisGains = field(default_factory=lambda: AxisGains(75.0, 30.0, 10.0))
    pitch: AxisGains = field(default_factory=lambda: AxisGains(20.0, 0.0, 2.0))
    yaw: AxisGains = field(default_factory=lambda: AxisGains(2.0, 0.0, 0.5))


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles to [-pi, pi)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


class Stabilize:
    """Attitude hold of N robots on the EDFs at a fixed control period; see the module doc.

    Args:
        gains: the three axes' gains, the same for every robot.
        positions_m: (4, 3) EDF positions in the trunk frame, order FR FL BR BL.
        max_thrust_n: upper limit of each EDF, N.
        dt: control period, s.
        n: number of robots.
        throttle_n: thrust per EDF at zero attitude error, N, in [0, max_thrust_n].
        spin: (4,) spin sign of each EDF (+1 / -1), for the yaw mix.
        drag_torque_per_thrust_m: rotor drag torque per N of thrust, N m / N, >= 0 (0: none).

    State per robot: ``integral`` (N, 3) of the roll, pitch and yaw errors, rad s;
    ``heading`` (N,) the yaw held, rad, taken at the first call after a reset.
    """

    def __init__(self, gains: StabilizeGains, positions_m: np.ndarray, max_thrust_n: float,
                 dt: float, n: int = 1, throttle_n: float = 5.0,
                 spin: tuple[float, ...] = (1.0, -1.0, -1.0, 1.0),
                 drag_torque_per_thrust_m: float = 0.0) -> None:
        check_controller("max_thrust_n", max_thrust_n, dt, n)
        if not (math.isfinite(throttle_n) and 0 <= throttle_n <= max_thrust_n):
            raise ValueError(f"throttle_n must be in [0, max_thrust_n] ([0, {max_thrust_n}] N), "
                             f"got {throttle_n!r}")
        if not (math.isfinite(drag_torque_per_thrust_m) and drag_torque_per_thrust_m >= 0):
            raise ValueError("drag_torque_per_thrust_m must be a finite number >= 0, got "
                             f"{drag_torque_per_thrust_m!r}")
        p = np.asarray(positions_m, dtype=float)
        if p.shape != (4, 3) or not np.isfinite(p).all():
            raise ValueError(f"positions_m must be finite of shape (4, 3), got {p.shape}")
        s = np.asarray(spin, dtype=float)
        if s.shape != (4,) or not np.all(np.abs(s) == 1.0):
            raise ValueError(f"spin must be four signs (+1 or -1), got {spin!r}")
        x, y = p[:, 0], p[:, 1]
        if not (np.dot(x, x) > 0 and np.dot(y, y) > 0):
            raise ValueError("positions_m must spread the EDFs in both x and y")
        self.gains = gains
        self.max_thrust_n = float(max_thrust_n)
        self.dt = float(dt)
        self.n = int(n)
        self.throttle_n = float(throttle_n)
        # (3, 4): thrust per EDF of a unit roll, pitch and yaw torque demand.
        yaw_mix = s / (4.0 * drag_torque_per_thrust_m) if drag_torque_per_thrust_m > 0 \
            else np.zeros(4)
        self.mix = np.stack([y / np.dot(y, y), -x / np.dot(x, x), yaw_mix])
        self.integral = np.zeros((self.n, 3))
        self.heading = np.zeros(self.n)
        self.heading_set = np.zeros(self.n, dtype=bool)
        self._limits = np.array([[g.integral_limit_rad_s for g in self._axes]])

    @classmethod
    def for_thrusters(cls, thruster: ThrusterParams, dt: float, n: int, throttle_n: float,
                      gains: StabilizeGains | None = None) -> Stabilize:
        """The attitude hold on a ``ThrusterParams`` layout: its positions, limit, rotor drag
        and spin signs."""
        return cls(gains or StabilizeGains(), np.array(thruster.positions_m()),
                   thruster.max_thrust_n, dt, n=n, throttle_n=throttle_n,
                   spin=thruster.drag_torque_sign,
                   drag_torque_per_thrust_m=thruster.drag_torque_per_thrust_m)

    @property
    def _axes(self) -> tuple[AxisGains, AxisGains, AxisGains]:
        return self.gains.roll, self.gains.pitch, self.gains.yaw

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear the integrals and the held heading of the robots in ``mask`` (all if None)."""
        rows = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask)
        if rows.shape != (self.n,) or rows.dtype != bool:
            raise ValueError(f"mask must be booleans of shape ({self.n},), got {rows.dtype} of "
                             f"shape {rows.shape}")
        self.integral[rows] = 0.0
        self.heading[rows] = 0.0
        self.heading_set[rows] = False

    def torques(self, measured: BalanceInput) -> np.ndarray:
        """(N, 3) roll, pitch and yaw torque demands, N m; advances the integrals."""
        np.copyto(self.heading, measured.yaw, where=~self.heading_set)
        self.heading_set[:] = True
        error = np.stack([measured.roll, measured.pitch, _wrap(measured.yaw - self.heading)],
                         axis=1)
        rate = np.stack([measured.roll_rate, measured.pitch_rate, measured.yaw_rate], axis=1)
        np.clip(self.integral + error * self.dt, -self._limits, self._limits,
                out=self.integral)
        kp, ki, kd = (np.array([getattr(g, name) for g in self._axes]) for name in
                      ("kp_nm_per_rad", "ki_nm_per_rad_s", "kd_nms_per_rad"))
        return -(kp * error + ki * self.integral + kd * rate)

    def mixed(self, torques: np.ndarray) -> np.ndarray:
        """(N, 4) EDF thrust of (N, 3) torque demands around the throttle, in [0, max]."""
        # Term by term, not a matrix product: robot k's bits do not depend on N.
        delta = (torques[:, 0:1] * self.mix[0] + torques[:, 1:2] * self.mix[1]
                 + torques[:, 2:3] * self.mix[2])
        top = self.max_thrust_n
        # The throttle moves first: as far as [0, max] allows, the differences stay whole.
        low, high = -delta.min(axis=1), top - delta.max(axis=1)
        level = np.where(low <= high, np.clip(self.throttle_n, low, high), 0.5 * (low + high))
        return np.clip(level[:, None] + delta, 0.0, top)

    def __call__(self, measured: BalanceInput) -> np.ndarray:
        """(N, 4) EDF thrust, N, FR FL BR BL, for this control period."""
        return self.mixed(self.torques(measured))


__all__ = ["AxisGains", "Stabilize", "StabilizeGains"]
