"""``Measurement``: everything one env step reads, for N robots at once, built by one function.

``measure`` turns the sim's raw reading and the gait's schedule into the quantities the
observation, the reward, the termination check, the info dict and the base thrust controllers
need: friction-cone metrics per foot, the inverted-pendulum roll error and its rate, and the pose
relative to the path. Everything downstream is a pure function of it (``envs/signals.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from husky_gym.control.protocol import BalanceInput
from husky_gym.control.roll_pid import support_lean_of_motion
from husky_gym.dynamics.energy import servo_power
from husky_gym.dynamics.friction import (
    ConeMetricParams,
    ConeMetrics,
    cone_metrics_of_magnitudes,
)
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
    cone = cone_metrics_of_magnitudes(reading.foot_normal, reading.foot_tangential,
                                      reading.foot_velocities, mu[:, None], cone_params)
    roll_error, roll_error_rate = support_lean_of_motion(
        reading.com_position, reading.com_velocity, reading.foot_positions,
        reading.foot_velocities, stance)
    path = np.zeros((len(mu), 2))
    if on_path:
        path[:, 0] = reading.trunk_position[:, 1]
        path[:, 1] = reading.trunk_rpy[:, 2]
    power, current = servo_power(reading.joint_torques, reading.joint_velocities, servo)
    return Measurement(sim=reading, cone=cone, roll_error=roll_error,
                       roll_error_rate=roll_error_rate, path=path, gait_phase=gait_phase,
                       stance=stance, thrust_fraction=reading.thrust / max_thrust_n,
                       servo_power_w=power, servo_current_a=current)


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
