"""The envs kernels' readable reference forms, in whole-array numpy.

Each function computes what a compiled kernel of this package computes, written as the formula
reads; tests/test_kernels.py holds each kernel to its form here on random and edge-case inputs.
They are not on the step's path.
"""

from __future__ import annotations

import numpy as np

from husky_gym.envs.measurement import Measurement
from husky_gym.envs.observation import ObservationLayout


def observation(m: Measurement, previous_action: np.ndarray, layout: ObservationLayout,
                noise: np.ndarray | None = None,
                speed_command: np.ndarray | None = None) -> np.ndarray:
    """``task.observation``: the groups concatenated in layout order, noise added, clipped."""
    s = m.sim
    phase = 2.0 * np.pi * m.gait_phase
    parts = [s.gravity_body, s.trunk_rpy[:, :2], s.angvel_body, s.linvel_body,
             s.joint_positions, s.joint_velocities, np.sin(phase)[:, None],
             np.cos(phase)[:, None], m.cone.in_contact, m.thrust_fraction, previous_action]
    if "path" in layout.structure:
        parts.append(m.path)
    if "speed_command" in layout.structure:
        parts.append(speed_command[:, None])
    obs = np.concatenate(parts, axis=1, dtype=np.float64)
    if noise is not None:
        obs = obs + noise
    return np.clip(obs, layout.low, layout.high)


def clipped_actions(a: np.ndarray) -> tuple[np.ndarray, bool]:
    """``batch_step.clipped_actions``."""
    return np.clip(a, -1.0, 1.0), bool(np.isfinite(a).all())


def push_forces(t: np.ndarray, push_ends: np.ndarray, push_force: np.ndarray,
                dt: float) -> np.ndarray:
    """``batch_step.push_forces``."""
    force = np.zeros((len(t), 3))
    force[:, 1] = np.where(t < push_ends - 0.5 * dt, push_force, 0.0)
    return force


__all__ = ["clipped_actions", "observation", "push_forces"]
