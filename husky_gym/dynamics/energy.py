"""Energy bookkeeping: the EDFs' ideal induced power, the servos' electrical power and the cost
of transport.

EDF power is not published; the ideal (momentum-theory) induced power of a ducted fan,
P = T^1.5 / sqrt(2 rho A) per fan, is a lower bound on the electrical power that ranks
controllers fairly (it rises faster than thrust, so spreading thrust evenly is cheaper).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from husky_gym.compiled import kernel, maximum, record
from husky_gym.robot.params import GRAVITY_MPS2, ServoParams, ThrusterParams


def edf_ideal_power_w(thrust_n: np.ndarray, thruster: ThrusterParams) -> float:
    """Total ideal induced power of the fans producing ``thrust_n`` (N each), W."""
    area = math.pi * (thruster.duct_diameter_m / 2.0) ** 2
    t = np.clip(np.asarray(thrust_n, dtype=float), 0.0, None)
    return float(np.sum(t**1.5) / math.sqrt(2.0 * thruster.air_density_kg_m3 * area))


def servo_power(torque_nm: np.ndarray, velocity_rad_s: np.ndarray,
                servo: ServoParams) -> tuple[np.ndarray, np.ndarray]:
    """Electrical power the servos draw and the supply current it means, per robot.

    Each servo's motor current is |torque| / k_t (``servo.torque_constant_nm_per_a``); it costs
    the copper loss I^2 R plus the mechanical power it delivers (braking is not recovered), and
    each drive idles at ``idle_current_a`` from the supply. Args are (N, 12) joint torques, N m,
    and joint velocities, rad/s. Returns (N,) total power, W, and (N,) current at
    ``supply_voltage_v``, A. Every parameter is assumed (``ServoParams``): a ranking and an
    order of magnitude, not a measurement.
    """
    torque = np.asarray(torque_nm, dtype=np.float64)
    joints = torque.shape[-1]
    constants = servo_power_constants(servo, joints)
    power = servo_power_rows(torque.reshape(-1, joints),
                             np.asarray(velocity_rad_s, dtype=np.float64).reshape(-1, joints),
                             constants)
    power = power.reshape(torque.shape[:-1])
    return power, power / constants[0]["supply_v"]


class ServoConstants(NamedTuple):
    """What ``servo_power`` reads of the servos' parameters, as plain floats for the kernel."""

    torque_constant: float  # N m / A
    resistance: float  # winding resistance, ohm
    idle_w: float  # idle draw of all the servos together, W
    supply_v: float  # supply voltage, V


def servo_power_constants(servo: ServoParams, joints: int) -> np.ndarray:
    """The ``ServoConstants`` of ``joints`` servos with parameters ``servo``, as the record
    ``servo_power_rows`` takes (``compiled.record``)."""
    return record(ServoConstants(float(servo.torque_constant_nm_per_a),
                                 float(servo.winding_resistance_ohm),
                                 float(servo.supply_voltage_v * servo.idle_current_a * joints),
                                 float(servo.supply_voltage_v)))


@kernel
def servo_power_rows(torque, velocity, constants):  # pragma: no cover - compiled
    """Each row's power of trusted (rows, joints) float arrays and the ``ServoConstants``
    record ``constants`` (``servo_power_constants``), unchecked: the idle draw, then each
    servo's copper loss plus the mechanical power it delivers (none recovered), added in column
    order."""
    c = constants[0]
    rows, joints = torque.shape
    power = np.empty(rows)
    for i in range(rows):
        p = c.idle_w
        for j in range(joints):
            current = abs(torque[i, j]) / c.torque_constant
            p += current * current * c.resistance + maximum(torque[i, j] * velocity[i, j], 0.0)
        power[i] = p
    return power


def cost_of_transport(energy_j: float, mass_kg: float, distance_m: float) -> float:
    """Energy per weight per distance (dimensionless); inf when the robot did not advance."""
    if distance_m <= 0.0:
        return math.inf
    return energy_j / (mass_kg * GRAVITY_MPS2 * distance_m)
