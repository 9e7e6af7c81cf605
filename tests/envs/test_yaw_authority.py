"""EDF yaw authority in the env: rotor drag in the model, Mz in the action, the Stabilize's
heading hold."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401
from husky_gym.robot import names
from husky_gym.robot.params import EDF_DRAG_TORQUE_PER_THRUST_M


def _yaw_after(env: gym.Env, mz: float, steps: int = 50) -> float:
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    action[3] = mz
    for _ in range(steps):
        _, _, _, _, info = env.step(action)
    return float(info["yaw"])


def test_the_model_carries_the_rotor_drag_with_alternating_signs() -> None:
    env = gym.make("HuskyLabTrot-v0")
    model = env.unwrapped.sim.model
    gears = [model.actuator(names.thruster(leg)).gear for leg in names.LEGS]
    k = EDF_DRAG_TORQUE_PER_THRUST_M
    np.testing.assert_allclose([g[5] for g in gears], [k, -k, -k, k])
    plain = gym.make("HuskyWalk-v1").unwrapped.sim.model
    assert all(plain.actuator(names.thruster(leg)).gear[5] == 0.0 for leg in names.LEGS)


def test_the_mz_action_yaws_the_robot_both_ways_only_with_drag() -> None:
    env = gym.make("HuskyLabTrot-v0", base_thrust="none")
    assert env.action_space.shape == (4 + 12,)
    left, right = _yaw_after(env, 1.0), _yaw_after(env, -1.0)
    assert left > np.radians(5.0) and right < -np.radians(5.0)
    # Without rotor drag the same commands (the twist pattern) turn it far less.
    bare = gym.make("HuskyLabTrot-v0", base_thrust="none", edf_drag_torque=0.0)
    assert abs(_yaw_after(bare, 1.0)) < 0.2 * left


def test_the_released_ids_keep_their_three_wrench_entries() -> None:
    for env_id in ("HuskyWalk-v1", "HuskyNarrowPath-v1", "HuskyNarrowPathPush-v2"):
        cfg = gym.make(env_id).unwrapped.config
        assert (cfg.wrench_axes, cfg.edf_drag_torque, cfg.action_size) == ("Fz Mx My", 0.0, 15)
    cfg = gym.make("HuskyWalk-v1", wrench_axes="Fz Mx My Mz", action_mode="wrench").unwrapped.config
    assert cfg.action_size == 4 and cfg.residual_slice == slice(4, 16)


def test_stabilize_holds_the_heading_better_with_yaw_authority() -> None:
    drift = {}
    for k in (EDF_DRAG_TORQUE_PER_THRUST_M, 0.0):
        env = gym.make("HuskyLabTrot-v0", edf_drag_torque=k)
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        yaws = []
        for _ in range(600):
            _, _, _, _, info = env.step(zero)
            yaws.append(info["yaw"])
        drift[k] = np.abs(np.array(yaws) - yaws[0]).max()
    assert drift[EDF_DRAG_TORQUE_PER_THRUST_M] < drift[0.0]


@pytest.mark.parametrize("kwargs, match", [
    ({"wrench_axes": "Fz Mz"}, "wrench_axes must be one of"),
    ({"edf_drag_torque": 0.5}, "edf_drag_torque"),
    ({"yaw_torque_scale": -1.0}, "yaw_torque_scale"),
])
def test_bad_yaw_kwargs_name_themselves(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make("HuskyWalk-v1", **kwargs)
