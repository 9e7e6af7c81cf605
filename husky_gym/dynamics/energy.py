"""Energy bookkeeping: the EDFs' ideal induced power and the cost of transport.

EDF power is not published; the ideal (momentum-theory) induced power of a ducted fan,
P = T^1.5 / sqrt(2 rho A) per fan, is a lower bound on the electrical power that ranks
controllers fairly (it rises faster than thrust, so spreading thrust evenly is cheaper).
"""

from __future__ import annotations

import math

import numpy as np

from husky_gym.robot.params import GRAVITY_MPS2, ThrusterParams


def edf_ideal_power_w(thrust_n: np.ndarray, thruster: ThrusterParams) -> float:
    """Total ideal induced power of the fans producing ``thrust_n`` (N each), W."""
    area = math.pi * (thruster.duct_diameter_m / 2.0) ** 2
    t = np.clip(np.asarray(thrust_n, dtype=float), 0.0, None)
    return float(np.sum(t**1.5) / math.sqrt(2.0 * thruster.air_density_kg_m3 * area))


def cost_of_transport(energy_j: float, mass_kg: float, distance_m: float) -> float:
    """Energy per weight per distance (dimensionless); inf when the robot did not advance."""
    if distance_m <= 0.0:
        return math.inf
    return energy_j / (mass_kg * GRAVITY_MPS2 * distance_m)
