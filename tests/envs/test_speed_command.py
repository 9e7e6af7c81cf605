"""HuskyNarrowPathSpeed-v0 and the speed-command kwargs: drawn, observed, tracked, redrawn."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401

ID = "HuskyNarrowPathSpeed-v0"
BALANCED = {"base_thrust": "pid"}  # the roll PID keeps the open-loop gait on the beam


def test_the_command_is_drawn_observed_and_in_info() -> None:
    env = gym.make(ID)
    husky = env.unwrapped
    commands = []
    for seed in range(8):
        obs, info = env.reset(seed=seed)
        command = float(husky.layout.group(obs, "speed_command")[0])
        assert 0.1 <= command <= 0.4 and command == info["speed_command"]
        commands.append(command)
    assert len(set(commands)) == 8  # drawn per episode
    env.reset(seed=3)
    assert float(env.unwrapped.batch.state.speed_command[0]) == commands[3]  # seeded
    plain = gym.make("HuskyNarrowPath-v1")
    assert "speed_command" not in plain.unwrapped.observation_structure
    assert env.observation_space.shape[0] == plain.observation_space.shape[0] + 2  # + a, cmd
    _, info = plain.reset(seed=0)
    assert info["speed_command"] == 0.0 and info["reward_tracking"] == 0.0


def test_the_reward_tracks_the_command() -> None:
    env = gym.make(ID, tracking_sigma=0.1, tracking_reward_weight=2.0, **BALANCED)
    env.reset(seed=0)
    seen = []
    for _ in range(200):
        _, reward, terminated, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
        error = (info["x_velocity"] - info["speed_command"]) / 0.1
        assert info["reward_tracking"] == pytest.approx(2.0 * np.exp(-error ** 2), rel=1e-12)
        assert info["reward_forward"] == 0.0
        seen.append(info["reward_tracking"])
        assert not terminated
    assert 0.0 < min(seen) < max(seen) <= 2.0


def test_the_command_changes_mid_episode_after_its_interval() -> None:
    env = gym.make(ID, speed_command_interval=(0.3, 0.5), **BALANCED)
    env.reset(seed=1)
    commands, times = [], []
    for step in range(300):
        _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
        if not commands or info["speed_command"] != commands[-1]:
            commands.append(float(info["speed_command"]))
            times.append(step * env.unwrapped.dt)
        assert not terminated
    gaps = np.diff(times)
    assert len(commands) >= 6 and all(0.1 <= c <= 0.4 for c in commands)
    assert gaps.min() >= 0.3 - 1e-9 and gaps.max() <= 0.5 + 0.011
    once = gym.make(ID, speed_command_interval=None, **BALANCED)
    once.reset(seed=1)
    held = {float(once.step(np.zeros(once.action_space.shape, np.float32))[4]["speed_command"])
            for _ in range(300)}
    assert len(held) == 1


def test_robot_k_of_a_batch_gets_the_single_envs_commands() -> None:
    kwargs = dict(speed_command_interval=(0.2, 0.4), **BALANCED)
    vec = gym.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    vec.reset(seed=10)
    single = gym.make(ID, **kwargs)
    single.reset(seed=12)
    for _ in range(150):
        a = np.zeros((3, *single.action_space.shape), np.float32)
        _, _, vterminated, _, vinfo = vec.step(a)
        _, _, terminated, _, info = single.step(a[2])
        assert not terminated and not vterminated[2]
        assert vinfo["speed_command"][2] == info["speed_command"]


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"tracking_reward_weight": 1.0}, "speed_command"),
    ({"speed_command_interval": (1.0, 2.0)}, "speed_command"),
    ({"speed_command": (0.4, 0.2)}, "speed_command"),
    ({"speed_command": (0.0, 0.2)}, "speed_command"),
    ({"speed_command": (0.1, 1.5)}, "speed_command"),
    ({"speed_command": (0.1, 0.2), "speed_command_interval": (0.0, 1.0)},
     "speed_command_interval"),
    ({"speed_command": (0.1, 0.2), "tracking_sigma": 0.0}, "tracking_sigma"),
])
def test_bad_speed_kwargs_fail_clearly(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        gym.make("HuskyNarrowPath-v1", **kwargs)


def test_mpc_erg_scales_the_clock_of_the_commanded_speed() -> None:
    from husky_gym import policies
    from husky_gym.policies.erg import CLOCK_FOR_SPEED, clock_for_speed

    clocks, speeds = np.array(CLOCK_FOR_SPEED).T
    assert np.all(np.diff(speeds) > 0) and clock_for_speed(0.185) == 1.0
    assert clock_for_speed(0.453) == 1.5 and clock_for_speed(0.05) == 0.5  # held at the ends
    env = gym.make(ID, speed_command=(0.3, 0.3), speed_command_interval=None)
    policy = policies.make("mpc+erg", env)
    obs, info = env.reset(seed=0)
    policy.reset(0)
    for _ in range(50):
        action = policy.act(obs, info)
        v = policy.governor.v
        assert action[-1] == pytest.approx(v * float(clock_for_speed(0.3)) - 1.0)
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
