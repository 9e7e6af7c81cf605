"""The envs kernels' readable reference forms, in whole-array numpy.

Each function computes what a compiled kernel of this package computes, written as the formula
reads; tests/test_kernels.py holds each kernel to its form here on random and edge-case inputs.
They are not on the step's path.
"""

from __future__ import annotations

import numpy as np

from husky_gym.envs.measurement import Measurement
from husky_gym.envs.observation import ObservationLayout
from husky_gym.envs.task import FAILURES, REWARD_TERMS, FailureLimits, RewardWeights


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


def _row_sum(a: np.ndarray) -> np.ndarray:
    """Each row summed from its first column on, in column order."""
    return np.add.accumulate(a, axis=-1)[..., -1]


def reward_terms(m: Measurement, x_velocity: np.ndarray, action: np.ndarray,
                 previous_action: np.ndarray, weights: np.ndarray,
                 speed_command: np.ndarray) -> dict[str, np.ndarray]:
    """``task.reward_terms``: each term scaled, costs negative, in REWARD_TERMS order."""
    w = RewardWeights(*weights[0].item())
    n = len(x_velocity)
    error = (x_velocity - speed_command) / w.tracking_sigma
    terms = {"forward": w.forward * x_velocity,
             "alive": np.full(n, w.healthy),
             "roll": -w.roll * m.sim.trunk_rpy[:, 0] ** 2,
             "cone": -w.cone * _row_sum(m.cone.cost),
             "thrust": -w.thrust * _row_sum(m.thrust_fraction ** 2),
             "action_rate": -w.action_rate * _row_sum((action - previous_action) ** 2),
             "tracking": (w.tracking * np.exp(-error * error) if w.has_command
                          else np.zeros(n))}
    assert tuple(terms) == REWARD_TERMS
    return terms


def total_reward(terms: dict[str, np.ndarray]) -> np.ndarray:
    """``task.total_reward``: the terms added in REWARD_TERMS order."""
    total = terms[REWARD_TERMS[0]].copy()
    for name in REWARD_TERMS[1:]:
        total += terms[name]
    return total


def failure_codes(m: Measurement, record: np.ndarray) -> np.ndarray:
    """``task.failure_codes``: per robot the code (1 + index in FAILURES) of the first check
    that fails, in FAILURES order (physics_diverged is the step's, not a state's: never here);
    0 for none."""
    limits = FailureLimits(*record[0].item())
    z = m.sim.trunk_position[:, 2]
    checks = {"trunk_low": z < limits.min_z, "trunk_high": z > limits.max_z,
              "trunk_contact": m.sim.trunk_contact,
              "roll_limit": np.abs(m.sim.trunk_rpy[:, 0]) > limits.max_roll,
              "left_beam": limits.on_path & (m.sim.foot_positions[:, :, 2].min(axis=1)
                                             < limits.min_foot_z)}
    codes = np.zeros(len(z), dtype=np.int64)
    for name in reversed(FAILURES[1:]):  # the first match wins: written last
        codes[checks[name]] = 1 + FAILURES.index(name)
    return codes


def clipped_actions(a: np.ndarray) -> tuple[np.ndarray, bool]:
    """``batch_step.clipped_actions``."""
    return np.clip(a, -1.0, 1.0), bool(np.isfinite(a).all())


def push_forces(t: np.ndarray, push_ends: np.ndarray, push_force: np.ndarray,
                dt: float) -> np.ndarray:
    """``batch_step.push_forces``."""
    force = np.zeros((len(t), 3))
    force[:, 1] = np.where(t < push_ends - 0.5 * dt, push_force, 0.0)
    return force


__all__ = ["clipped_actions", "failure_codes", "observation", "push_forces", "reward_terms",
           "total_reward"]
