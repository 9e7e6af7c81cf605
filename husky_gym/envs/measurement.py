"""``Measurement``: everything one env step reads, for N robots at once, built by one function.

``measure`` turns the sim's raw reading and the gait's schedule into the quantities the
observation, the reward, the termination check, the info dict and the base thrust controllers
need: friction-cone metrics per foot, the inverted-pendulum roll error and its rate, and the pose
relative to the path. Everything downstream is a pure function of it (``envs/task.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from husky_gym.compiled import kernel
from husky_gym.control.protocol import BalanceInput
from husky_gym.dynamics.energy import servo_power_rows
from husky_gym.dynamics.friction import ConeMetrics, cone_rows
from husky_gym.dynamics.support import support_lean_rows
from husky_gym.sim.batch import SimReading


@dataclass(frozen=True)
class Measurement:
    """One step's measurements of N robots (leading axis N; feet FR FL BR BL).

    Attributes:
        sim: the raw reading (trunk pose and rates, joints, thrust, feet, contacts, CoM).
        cone: friction-cone metrics per foot, (N, 4) each.
        roll_error: (N,) inverted-pendulum lean about the scheduled support feet, rad.
        roll_error_rate: (N,) its rate (CoM velocity relative to the support's), rad/s.
        path: (N, 2) lateral offset from the beam's centre line (m) and heading along it (rad);
            zeros off the beam.
        gait_phase: (N,) gait phase in [0, 1).
        stance: (N, 4) scheduled stance flags.
        thrust_fraction: (N, 4) produced thrust / the EDF maximum.
        servo_power_w: (N,) electrical power the 12 servos draw, W (``servo_power``).
        servo_current_a: (N,) the current that is at the servos' supply voltage, A.
    """

    sim: SimReading
    cone: ConeMetrics
    roll_error: np.ndarray
    roll_error_rate: np.ndarray
    path: np.ndarray
    gait_phase: np.ndarray
    stance: np.ndarray
    thrust_fraction: np.ndarray
    servo_power_w: np.ndarray
    servo_current_a: np.ndarray

    @property
    def n(self) -> int:
        return int(self.roll_error.shape[0])

    def balance(self) -> BalanceInput:
        """What the thrust controllers read."""
        s = self.sim
        return BalanceInput(roll=s.trunk_rpy[:, 0], pitch=s.trunk_rpy[:, 1],
                            roll_rate=s.angvel_body[:, 0], pitch_rate=s.angvel_body[:, 1],
                            yaw=s.trunk_rpy[:, 2], yaw_rate=s.angvel_body[:, 2],
                            roll_error=self.roll_error, roll_error_rate=self.roll_error_rate,
                            thrust=s.thrust)

    def where(self, keep: np.ndarray, other: Measurement) -> Measurement:
        """Rows of ``other`` where ``keep`` is False (a diverged robot keeps its last finite
        measurement), this measurement's rows elsewhere."""
        if keep.all():
            return self
        return _merge(self, other, keep)


class MeasuredInput(NamedTuple):
    """The arrays of one step's ``SimReading`` that ``measured_rows`` reads, with the gait's
    stance and each robot's foot friction (N robots, 4 feet, 12 joints)."""

    foot_normal: np.ndarray  # (N, 4) N
    foot_tangential: np.ndarray  # (N, 4) magnitudes, N
    foot_velocities: np.ndarray  # (N, 4, 3) world, m/s
    mu: np.ndarray  # (N, 1) foot friction coefficient
    com_position: np.ndarray  # (N, 3) world, m
    com_velocity: np.ndarray  # (N, 3) world, m/s
    foot_positions: np.ndarray  # (N, 4, 3) world, m
    stance: np.ndarray  # (N, 4) bool, scheduled stance
    joint_torques: np.ndarray  # (N, 12) N m
    joint_velocities: np.ndarray  # (N, 12) rad/s
    thrust: np.ndarray  # (N, 4) N
    trunk_position: np.ndarray  # (N, 3) world, m
    trunk_rpy: np.ndarray  # (N, 3) rad


class Measured(NamedTuple):
    """What ``measured_rows`` derives, per robot (N, ...)."""

    in_contact: np.ndarray
    utilisation: np.ndarray
    slip: np.ndarray
    cost: np.ndarray
    violation: np.ndarray
    roll_error: np.ndarray
    roll_error_rate: np.ndarray
    servo_power_w: np.ndarray
    servo_current_a: np.ndarray
    path: np.ndarray
    thrust_fraction: np.ndarray


def measure(reading: SimReading, gait_phase: np.ndarray, stance: np.ndarray,
            mu: np.ndarray, max_thrust_n: float, on_path: bool,
            cones: np.ndarray, servo: np.ndarray) -> Measurement:
    """The step's ``Measurement`` from the sim's reading and the gait's schedule.

    ``mu`` (N,) is each robot's foot friction coefficient; ``on_path`` selects the beam's path
    pose (the centre line is world y = 0, heading is the trunk's yaw); ``cones`` are the cone
    metrics' thresholds (the ``ConeThresholds`` record of ``dynamics.friction.cone_thresholds``)
    and ``servo`` the servos' electrical constants (the ``ServoConstants`` record of
    ``dynamics.energy.servo_power_constants``), built once by the caller.
    """
    # The inputs are not checked here: the reading's shapes are fixed, its tangential forces
    # are magnitudes, and the step replaces a diverged robot's row with its last finite one.
    r = reading
    inputs = MeasuredInput(r.foot_normal, r.foot_tangential, r.foot_velocities, mu[:, None],
                           r.com_position, r.com_velocity, r.foot_positions, stance,
                           r.joint_torques, r.joint_velocities, r.thrust, r.trunk_position,
                           r.trunk_rpy)
    out = measured_rows(inputs, cones, servo, float(max_thrust_n), on_path)
    return Measurement(sim=reading,
                       cone=ConeMetrics(out.in_contact, out.utilisation, out.slip, out.cost,
                                        out.violation),
                       roll_error=out.roll_error, roll_error_rate=out.roll_error_rate,
                       path=out.path, gait_phase=gait_phase, stance=stance,
                       thrust_fraction=out.thrust_fraction, servo_power_w=out.servo_power_w,
                       servo_current_a=out.servo_current_a)


@kernel
def measured_rows(x, cone, servo, max_thrust, on_path):  # pragma: no cover - compiled
    """What ``measure`` derives from a trusted ``MeasuredInput`` x, unchecked, in one compiled
    call: the cone metrics (``cone_rows`` with the ``ConeThresholds`` record), the support lean
    and its rate (``support_lean_rows``), the servos' power and current (``servo_power_rows``
    with the ``ServoConstants`` record), the path pose and the thrust fractions; a ``Measured``."""
    n = x.foot_normal.shape[0]
    in_contact, utilisation, slip, cost, violation = cone_rows(
        x.foot_normal, x.foot_tangential, x.foot_velocities, x.mu, cone)
    lean, lean_rate = support_lean_rows(x.com_position, x.com_velocity, x.foot_positions,
                                        x.foot_velocities, x.stance)
    power = servo_power_rows(x.joint_torques, x.joint_velocities, servo)
    supply_v = servo[0].supply_v
    current = np.empty(n)
    path = np.zeros((n, 2))
    thrust = x.thrust
    fraction = np.empty(thrust.shape)
    for i in range(n):
        current[i] = power[i] / supply_v
        if on_path:
            path[i, 0] = x.trunk_position[i, 1]
            path[i, 1] = x.trunk_rpy[i, 2]
        for k in range(thrust.shape[1]):
            fraction[i, k] = thrust[i, k] / max_thrust
    return Measured(in_contact, utilisation, slip, cost, violation, lean, lean_rate, power,
                    current, path, fraction)


def _merge(new: object, old: object, keep: np.ndarray) -> object:
    """Row-wise choice between two measurements (or readings, or cone metrics)."""
    if isinstance(new, np.ndarray):
        mask = keep.reshape((-1,) + (1,) * (new.ndim - 1))
        return np.where(mask, new, old)
    if isinstance(new, tuple):  # ConeMetrics
        return type(new)(*(_merge(a, b, keep) for a, b in zip(new, old)))
    fields = {name: _merge(getattr(new, name), getattr(old, name), keep)
              for name in new.__dataclass_fields__}  # type: ignore[attr-defined]
    return type(new)(**fields)


__all__ = ["Measured", "MeasuredInput", "Measurement", "measure", "measured_rows"]
