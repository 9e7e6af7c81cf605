"""The lab set-up: cross feet on every id, the lowering rope, the Stabilize base and policy,
and the servos' power draw."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401  (registers the ids)
from husky_gym import policies
from husky_gym.dynamics.energy import servo_power
from husky_gym.envs import LATEST_IDS
from husky_gym.robot.params import GRAVITY_MPS2, ServoParams


@pytest.mark.parametrize("env_id", sorted(LATEST_IDS))
def test_cross_feet_pass_both_checkers(env_id: str) -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, feet="cross")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env, warn=True)
    assert env.unwrapped.batch.robot.foot.kind == "cross"


@pytest.mark.parametrize("feet", ["point", "cross"])
def test_both_feet_stand_walk_and_leave_the_beam(feet: str) -> None:
    env = gym.make("HuskyNarrowPath-v1", feet=feet, base_thrust="pid")
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    normals = []
    for _ in range(200):
        _, _, terminated, _, info = env.step(zero)
        assert not terminated
        normals.append(info["foot_normal_force"].sum())
    # The feet carry the weight less the thrust (4 x 5 N) on average, whatever their shape.
    weight = env.unwrapped.batch.sim.total_mass_kg[0] * GRAVITY_MPS2
    assert abs(np.mean(normals) - (weight - 20.0)) < 3.0
    assert info["x_position"] > 0.2
    # Pushed off sideways, a foot drops below the beam top: left_beam for both shapes.
    env = gym.make("HuskyNarrowPath-v1", feet=feet, push_magnitude=(60.0, 60.0),
                   push_duration=(0.3, 0.3), push_interval=(0.2, 0.2))
    env.reset(seed=1)
    failure = None
    for _ in range(300):
        _, _, terminated, _, info = env.step(zero)
        if terminated:
            failure = info["failure"]
            break
    assert failure in ("left_beam", "roll_limit", "trunk_contact", "trunk_low")


def test_feet_is_validated() -> None:
    with pytest.raises(ValueError, match=r"feet must be one of \('point', 'cross'\)"):
        gym.make("HuskyWalk-v1", feet="hoof")


def test_the_rope_holds_the_weight_then_lowers_it_to_its_share() -> None:
    env = gym.make("HuskyLabTrot-v0")
    cfg = env.unwrapped.config
    assert (cfg.feet, cfg.gait_name, cfg.base_thrust) == ("cross", "trot", "stabilize")
    batch = env.unwrapped.batch
    env.reset(seed=0)
    weight = batch.sim.total_mass_kg * GRAVITY_MPS2
    stand = np.full(1, batch._stand_z)
    z = batch.measured.sim.trunk_position[:, 2]
    spring = cfg.rope_stiffness * (stand - z)
    for t, share in ((0.0, 1.0), (1.5, 1.0 - 0.5 * (1.0 - cfg.rope_fraction)),
                     (3.0, cfg.rope_fraction), (8.0, cfg.rope_fraction)):
        np.testing.assert_allclose(batch._rope_force(np.array([t])),
                                   np.maximum(0.0, share * weight + spring), rtol=1e-12)
    with pytest.raises(ValueError, match="rope_lowering_s"):
        gym.make("HuskyLabTrot-v0", rope_lowering_s=-1.0)
    # Held by the rope the feet carry nothing; lowered, the weight less the rope's share and the
    # Stabilize's throttle (4 x bias_thrust).
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    loads = []
    for _ in range(500):
        _, _, terminated, _, info = env.step(zero)
        assert not terminated
        loads.append(info["foot_normal_force"].sum())
    assert np.mean(loads[:50]) < 0.2 * weight[0]
    rest = (1.0 - cfg.rope_fraction) * weight[0] - 4 * cfg.bias_thrust
    assert abs(np.mean(loads[-100:]) - rest) < 2.0


def test_the_stabilize_base_and_policy_are_one_controller() -> None:
    based = gym.make("HuskyLabTrot-v0")
    bare = gym.make("HuskyLabTrot-v0", base_thrust="none")
    policy = policies.make("stabilize", bare)
    a_obs, a_info = based.reset(seed=2)
    b_obs, b_info = bare.reset(seed=2)
    policy.reset(2)
    zero = np.zeros(based.action_space.shape, dtype=np.float32)
    for _ in range(150):
        action = policy.act(b_obs, b_info)
        a_obs, _, _, _, a_info = based.step(zero)
        b_obs, _, _, _, b_info = bare.step(action)
    # The policy goes through the wrench action and the allocation, the base does not: equal
    # up to the action's float32 rounding.
    np.testing.assert_allclose(a_info["thrust_command"], b_info["thrust_command"], atol=1e-3)
    np.testing.assert_allclose(a_info["roll"], b_info["roll"], atol=1e-3)
    with pytest.raises(ValueError, match="base_thrust='none'"):
        policies.make("stabilize", based)


def test_servo_power_in_info_is_the_power_model_of_the_servo_torques() -> None:
    env = gym.make("HuskyLabTrot-v0")
    env.reset(seed=0)
    for _ in range(50):
        _, _, _, _, info = env.step(env.action_space.sample() * 0.0)
    reading = env.unwrapped.batch.measured.sim
    power, current = servo_power(reading.joint_torques, reading.joint_velocities,
                                 ServoParams())
    assert info["servo_power_w"] == power[0] and info["servo_current_a"] == current[0]
    servo = ServoParams()
    # No torque: the drives' idle draw, the thesis' 1.7 A at 30 V on the rope.
    idle_power, idle_current = servo_power(np.zeros((1, 12)), np.ones((1, 12)), servo)
    np.testing.assert_allclose(idle_current, [1.7])
    # 1 N m on one joint at rest: the copper loss (1 / k_t)^2 R on top.
    p, _ = servo_power(np.eye(12)[:1], np.zeros((1, 12)), servo)
    np.testing.assert_allclose(p - idle_power,
                               [servo.winding_resistance_ohm / servo.torque_constant_nm_per_a ** 2])
    # Braking (torque against the motion) is not recovered.
    braking, _ = servo_power(-np.eye(12)[:1], np.eye(12)[:1], servo)
    np.testing.assert_array_equal(braking, p)
