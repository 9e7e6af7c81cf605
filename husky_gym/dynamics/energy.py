"""Energy bookkeeping: the EDFs' ideal induced power, the servos' electrical power and the cost
of transport.

EDF power is not published; the ideal (momentum-theory) induced power of a ducted fan,
P = T^1.5 / sqrt(2 rho A) per fan, is a lower bound on the electrical power that ranks
controllers fairly (it rises faster than thrust, so spreading thrust evenly is cheaper).
"""

from __future__ import annotations

import math

import numpy as np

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
    current = np.abs(torque_nm) / servo.torque_constant_nm_per_a
    per_servo = (current * current * servo.winding_resistance_ohm
                 + np.maximum(torque_nm * velocity_rad_s, 0.0))
    # The idle draw, then each servo's column in order (running sums): the same bits for any N.
    terms = np.empty((*per_servo.shape[:-1], per_servo.shape[-1] + 1))
    terms[..., 0] = servo.supply_voltage_v * servo.idle_current_a * per_servo.shape[-1]
    terms[..., 1:] = per_servo
    power = np.add.accumulate(terms, axis=-1)[..., -1].copy()
    return power, power / servo.supply_voltage_v


def cost_of_transport(energy_j: float, mass_kg: float, distance_m: float) -> float:
    """Energy per weight per distance (dimensionless); inf when the robot did not advance."""
    if distance_m <= 0.0:
        return math.inf
    return energy_j / (mass_kg * GRAVITY_MPS2 * distance_m)
