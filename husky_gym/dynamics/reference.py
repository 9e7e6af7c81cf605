"""The dynamics kernels' readable reference forms, in whole-array numpy.

Each function here computes what a compiled kernel of this package computes, written as the
formula reads rather than as a loop over robots; tests/test_kernels.py holds each kernel to its
form here on random and edge-case inputs (to 1e-12 relative; flags and choices exactly). They
are not on the step's path.
"""

from __future__ import annotations

import math

import numpy as np

from husky_gym.dynamics.allocation import ThrusterAllocation
from husky_gym.dynamics.friction import ConeMetricParams
from husky_gym.robot.params import ServoParams


def allocate(alloc: ThrusterAllocation, wrench: np.ndarray,
             priority: tuple[float, ...] | None = None) -> np.ndarray:
    """``alloc.allocate`` of one (m,) request: every pattern's candidate, the residual inf
    outside the box, the smallest residual, and of those within rounding of it the closest to
    equal sharing."""
    t = alloc.tables(priority)
    fmax = alloc.max_thrust_n
    w = np.asarray(wrench, dtype=float)
    big = float(np.abs(w).max())
    if big > 1e12:
        w = w * (1e12 / big)
    pw = t.p * w
    c = min(max(float(t.equal_dir @ pw) / t.equal_norm2, 0.0), fmax) if t.equal_norm2 > 0 \
        else 0.0
    lo, hi = -alloc.box_tolerance, fmax + alloc.box_tolerance
    cand = t.base0 + c * t.base1 + (t.gain @ pw).reshape(-1, 4)
    inside = (cand.min(axis=1) >= lo) & (cand.max(axis=1) <= hi)
    cand = np.clip(cand, 0.0, fmax)
    if inside[0]:
        return cand[0]
    r = cand @ t.weighted_b.T - pw
    resid = np.where(inside, np.sqrt(np.einsum("ij,ij->i", r, r)), np.inf)
    scale = float(np.sqrt(pw @ pw)) + t.box_scale
    ties = resid <= resid.min() + 1e-12 * max(scale, 1.0)
    d = cand - c
    return cand[np.argmin(np.where(ties, np.einsum("ij,ij->i", d, d), np.inf))]


def cone_metrics(normal: np.ndarray, tangential: np.ndarray, velocity: np.ndarray,
                 mu: float | np.ndarray, params: ConeMetricParams
                 ) -> tuple[np.ndarray, ...]:
    """``friction.cone_metrics`` of (N, 4) normal forces and tangential magnitudes, (N, 4, 3)
    velocities and mu broadcasting against the forces: (in_contact, utilisation, slip, cost,
    violation)."""
    contact = normal >= params.min_normal_n
    u = np.where(contact, tangential / (mu * np.where(contact, normal, 1.0)), 0.0)
    slip = np.where(contact, np.hypot(velocity[..., 0], velocity[..., 1]), 0.0)
    ramp = (u - params.utilisation_margin) / (1.0 - params.utilisation_margin)
    cost = np.clip(ramp, 0.0, 1.0) + np.minimum(slip / params.slip_speed_ref_mps, 1.0)
    violation = contact & ((u >= params.violation_utilisation)
                           | (slip >= params.violation_slip_mps))
    return contact, u, slip, cost, violation


def servo_power(torque: np.ndarray, velocity: np.ndarray,
                servo: ServoParams) -> tuple[np.ndarray, np.ndarray]:
    """``energy.servo_power`` of (N, joints) torques and velocities: (power W, current A)."""
    current = np.abs(torque) / servo.torque_constant_nm_per_a
    per_servo = current * current * servo.winding_resistance_ohm \
        + np.maximum(torque * velocity, 0.0)
    idle = servo.supply_voltage_v * servo.idle_current_a * torque.shape[-1]
    power = idle + per_servo.sum(axis=-1)
    return power, power / servo.supply_voltage_v


def support_lean(com: np.ndarray, com_v: np.ndarray, feet: np.ndarray, feet_v: np.ndarray,
                 stance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``support.support_lean``: the lean of the support feet's mean -> CoM line and its rate
    (0 for a zero lever); a robot with no foot in stance pivots on all four."""
    on = stance | ~stance.any(axis=1, keepdims=True)
    weight = on / on.sum(axis=1, keepdims=True)
    d = com - np.einsum("nk,nkj->nj", weight, feet)
    v = com_v - np.einsum("nk,nkj->nj", weight, feet_v)
    dy, dz, vy, vz = d[:, 1], d[:, 2], v[:, 1], v[:, 2]
    lean = np.array([math.atan2(-y, z) for y, z in zip(dy.tolist(), dz.tolist())])
    norm2 = dy * dy + dz * dz
    moving = norm2 > 0.0
    return lean, np.where(moving, (dy * vz - vy * dz) / np.where(moving, norm2, 1.0), 0.0)


__all__ = ["allocate", "cone_metrics", "servo_power", "support_lean"]
