"""``Measurement``: everything one env step reads, for N robots at once, built by one function.

``measure`` turns the sim's raw reading and the gait's schedule into the quantities the
observation, the reward, the termination check, the info dict and the base thrust controllers
need: friction-cone metrics per foot, the inverted-pendulum roll error and its rate, and the pose
relative to the path. Everything downstream is a pure function of it (``envs/signals.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from husky_gym.compiled import kernel
from husky_gym.control.protocol import BalanceInput
from husky_gym.control.roll_pid import _support_leans
from husky_gym.dynamics.energy import _servo_power_rows, servo_power_constants
from husky_gym.dynamics.friction import ConeMetricParams, ConeMetrics, _cone_rows
from husky_gym.robot.params import ServoParams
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


def measure(reading: SimReading, gait_phase: np.ndarray, stance: np.ndarray,
            mu: np.ndarray, max_thrust_n: float, on_path: bool,
            cone_params: ConeMetricParams, servo: ServoParams) -> Measurement:
    """The step's ``Measurement`` from the sim's reading and the gait's schedule.

    ``mu`` (N,) is each robot's foot friction coefficient; ``on_path`` selects the beam's path
    pose (the centre line is world y = 0, heading is the trunk's yaw); ``servo`` holds the
    servos' electrical parameters.
    """
    # The inputs are not checked here: the reading's shapes are fixed, its tangential forces
    # are magnitudes, and the step replaces a diverged robot's row with its last finite one.
    c, r = cone_params, reading
    (in_contact, utilisation, slip, cost, violation, roll_error, roll_error_rate, power,
     current, path, thrust_fraction) = _measured_rows(
        r.foot_normal, r.foot_tangential, r.foot_velocities, mu[:, None],
        float(c.min_normal_n), float(c.utilisation_margin), float(c.slip_speed_ref_mps),
        float(c.violation_utilisation), float(c.violation_slip_mps), r.com_position,
        r.com_velocity, r.foot_positions, stance, r.joint_torques, r.joint_velocities,
        *servo_power_constants(servo, r.joint_torques.shape[1]), r.thrust, float(max_thrust_n),
        r.trunk_position, r.trunk_rpy, on_path)
    return Measurement(sim=reading,
                       cone=ConeMetrics(in_contact, utilisation, slip, cost, violation),
                       roll_error=roll_error, roll_error_rate=roll_error_rate, path=path,
                       gait_phase=gait_phase, stance=stance, thrust_fraction=thrust_fraction,
                       servo_power_w=power, servo_current_a=current)


@kernel
def _measured_rows(normal, tangential, foot_velocity, mu, min_normal, margin, slip_ref,
                   violation_u, violation_slip, com, com_velocity, feet, stance, torque,
                   joint_velocity, torque_constant, resistance, idle_w, supply_v, thrust,
                   max_thrust, trunk_position, trunk_rpy, on_path):  # pragma: no cover
    """What ``measure`` derives, in one compiled call: the cone metrics
    (``cone_metrics_of_magnitudes``), the support lean and its rate
    (``support_lean_of_motion``), the servos' power and current (``servo_power``), the path
    pose and the thrust fractions."""
    n = normal.shape[0]
    in_contact, utilisation, slip, cost, violation = _cone_rows(
        normal, tangential, foot_velocity, mu, min_normal, margin, slip_ref, violation_u,
        violation_slip)
    lean, lean_rate = _support_leans(com, com_velocity, feet, foot_velocity, stance)
    power = _servo_power_rows(torque, joint_velocity, torque_constant, resistance, idle_w)
    current = np.empty(n)
    path = np.zeros((n, 2))
    fraction = np.empty(thrust.shape)
    for i in range(n):
        current[i] = power[i] / supply_v
        if on_path:
            path[i, 0] = trunk_position[i, 1]
            path[i, 1] = trunk_rpy[i, 2]
        for k in range(thrust.shape[1]):
            fraction[i, k] = thrust[i, k] / max_thrust
    return (in_contact, utilisation, slip, cost, violation, lean, lean_rate, power, current,
            path, fraction)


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


__all__ = ["Measurement", "measure"]
