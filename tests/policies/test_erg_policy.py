"""``mpc+erg``: the MPC's thrust with the speed governor, and the env's speed channel."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401
from husky_gym import policies

SLIPPERY_FAST = {"friction_range": (0.5, 0.5), "gait_rate": 1.5, "speed_action": True}


def test_speed_entry_scales_the_gait_clock() -> None:
    env = gym.make("HuskyNarrowPath-v0", speed_action=True)
    assert env.action_space.shape == (16,)
    env.reset(seed=0)
    action = np.zeros(16, dtype=np.float32)
    for _ in range(60):  # past the start's half step
        env.step(action)
    phases = {}
    for a in (-1.0, -0.5, 0.0, 1.0):
        action[-1] = a
        _, _, _, _, first = env.step(action)
        _, _, _, _, second = env.step(action)
        phases[a] = (second["gait_phase"] - first["gait_phase"]) % 1.0
        assert second["gait_rate"] == pytest.approx(1.0 + a)
    period = env.unwrapped.table.period_s
    assert phases[-1.0] == pytest.approx(0.0)  # -1 stops the gait
    for a in (-0.5, 0.0, 1.0):
        assert phases[a] == pytest.approx((1.0 + a) * 0.01 / period, rel=1e-6)


def test_erg_needs_the_speed_channel() -> None:
    with pytest.raises(ValueError, match="speed_action"):
        policies.make("mpc+erg", gym.make("HuskyNarrowPath-v0"))
    with pytest.raises(ValueError, match="gait_rate"):
        gym.make("HuskyNarrowPath-v0", gait_rate=0.0)


def test_erg_slows_a_fast_gait_on_slippery_ground_and_lowers_violations() -> None:
    """Friction 0.3 and the narrow trot at 1.5x: the MPC alone slides off the beam."""
    results = {}
    for name in ("mpc", "mpc+erg"):
        env = gym.make("HuskyNarrowPath-v0", **SLIPPERY_FAST)
        policy = policies.make(name, env)
        obs, info = env.reset(seed=0)
        policy.reset(0)
        violations, rates = [], []
        for _ in range(400):
            action = policy.act(obs, info)
            assert env.action_space.contains(action)
            obs, _, terminated, _, info = env.step(action)
            violations.append(info["cost"])
            rates.append(info["gait_rate"])
            if terminated:
                break
        results[name] = (np.mean(violations), np.mean(rates), terminated)
    assert results["mpc+erg"][0] < results["mpc"][0]
    assert results["mpc"][1] == pytest.approx(1.5)
    assert results["mpc+erg"][1] < 1.5
    assert not results["mpc+erg"][2]
