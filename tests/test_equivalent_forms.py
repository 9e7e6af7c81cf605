"""The locomotion kernels, the sim adapter's readings and the reward and failure kernels give,
to the bit, what their numpy forms give; the divergence check of the sim adapter.

The other kernels' reference forms live in the packages and are checked by tests/test_kernels.py.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401  (registers the envs)
from husky_gym.envs import task
from husky_gym.robot.params import RobotParams

ROBOT = RobotParams()
DT = 0.01


def _same(a, b) -> bool:
    return np.asarray(a).dtype == np.asarray(b).dtype and np.array_equal(a, b)


def _bits(a, b) -> bool:
    """Same dtype, shape and bytes (so -0.0 is not 0.0)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


# -- reward and failure kernels --------------------------------------------------------------

@pytest.mark.parametrize("env_id", ["HuskyNarrowPathPush-v2", "HuskyNarrowPathSpeed-v0"])
def test_reward_terms_and_failures_are_the_former_numpy_forms(env_id: str) -> None:
    env = gym.make_vec(env_id, num_envs=16, vectorization_mode="vector_entry_point")
    batch = env.unwrapped.batch
    cfg = batch.config
    rng = np.random.default_rng(26)
    env.reset(seed=1)
    failed = 0
    for _ in range(150):  # the batch alone: no resets, robots that fail go on
        m, previous = batch.measured, batch.state.previous_action.copy()
        action = rng.uniform(-1, 1, env.action_space.shape)
        x_velocity = rng.normal(0, 0.3, 16)
        command = rng.uniform(0.1, 0.4, 16)
        got = task.reward_terms(m, x_velocity, action, previous, cfg, command)

        def row_sum(a):
            return np.add.accumulate(a, axis=-1)[..., -1]
        error = (x_velocity - command) / cfg.tracking_sigma
        ref = {"forward": cfg.forward_reward_weight * x_velocity,
               "alive": np.full(16, cfg.healthy_reward),
               "roll": -cfg.roll_cost_weight * m.sim.trunk_rpy[:, 0] ** 2,
               "cone": -cfg.cone_cost_weight * row_sum(m.cone.cost),
               "thrust": -cfg.thrust_cost_weight * row_sum(m.thrust_fraction ** 2),
               "action_rate": -cfg.action_rate_cost_weight * row_sum((action - previous) ** 2),
               "tracking": (cfg.tracking_reward_weight * np.exp(-error * error)
                            if cfg.has_speed_command else np.zeros(16))}
        assert list(got) == list(ref)
        for name in ref:
            assert _bits(got[name], ref[name]), name
        total = ref["forward"].copy()
        for name in list(ref)[1:]:
            total += ref[name]
        assert _bits(task.total_reward(got), total)
        z = m.sim.trunk_position[:, 2]
        support = batch._support_z
        checks = [z < support + cfg.min_trunk_clearance, z > batch._max_trunk_z,
                  m.sim.trunk_contact, np.abs(m.sim.trunk_rpy[:, 0]) > cfg.max_roll,
                  m.sim.foot_positions[:, :, 2].min(axis=1) < support - task.BEAM_DROP_M]
        codes = np.zeros(16, dtype=int)
        for code, check in list(enumerate(checks, start=2))[::-1]:
            codes[check] = code
        got_codes = task.failure_codes(m, cfg, support, batch._max_trunk_z, True)
        assert _bits(got_codes, codes)
        failed += int((codes > 0).sum())
        batch.step(batch.check_actions(action))
    env.close()
    assert failed > 0  # the random actions ended some episodes
