"""Invariants of every registered Husky environment (Gymnasium and SB3 checkers, determinism,
reward bookkeeping, pickling, vector envs) and its bad-input handling."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401  (registers the ids)
from husky_gym.envs import ENV_IDS
from husky_gym.envs.husky_env import FAILURES, REWARD_TERMS
from husky_gym.locomotion.pipeline import LegPipeline

IDS = sorted(ENV_IDS)


def _rollout(env: gym.Env, seed: int, steps: int, action_seed: int = 0):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out = [(obs, 0.0, info)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(
            rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        out.append((obs, reward, info))
        if terminated or truncated:
            break
    return out


def _same_info(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_env_checker(env_id: str) -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_stable_baselines3_env_checker(env_id: str) -> None:
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_actions_same_everything(env_id: str) -> None:
    a = _rollout(gym.make(env_id), seed=3, steps=150)
    b = _rollout(gym.make(env_id), seed=3, steps=150)
    assert len(a) == len(b)
    for (oa, ra, ia), (ob, rb, ib) in zip(a, b):
        assert np.array_equal(oa, ob) and ra == rb and _same_info(ia, ib)
    c = _rollout(gym.make(env_id), seed=4, steps=5)
    assert not np.array_equal(a[0][0], c[0][0])  # the seed matters (reset noise)


@pytest.mark.parametrize("env_id", IDS)
def test_reward_is_the_sum_of_its_terms_and_observations_are_fresh(env_id: str) -> None:
    env = gym.make(env_id)
    rollout = _rollout(env, seed=0, steps=100)
    for (obs, reward, info), (next_obs, _, _) in zip(rollout[1:], rollout[2:]):
        total = 0.0
        for name in REWARD_TERMS:
            total += info[f"reward_{name}"]
        assert reward == total  # to the last bit
        assert not np.shares_memory(obs, next_obs)
        assert env.observation_space.contains(obs)
    assert sum(env.unwrapped.observation_structure.values()) == env.observation_space.shape[0]


@pytest.mark.parametrize("env_id", IDS)
def test_pickling_round_trips_mid_episode(env_id: str) -> None:
    env = gym.make(env_id)
    _rollout(env, seed=1, steps=30)
    clone = pickle.loads(pickle.dumps(env))
    action = np.full(env.action_space.shape, 0.3, dtype=np.float32)
    for _ in range(20):
        oa, ra, *_ , ia = env.step(action)
        ob, rb, *_ , ib = clone.step(action)
        assert np.array_equal(oa, ob) and ra == rb and _same_info(ia, ib)


@pytest.mark.parametrize("env_id", IDS)
def test_zero_residual_reproduces_the_open_loop_gait(env_id: str) -> None:
    env = gym.make(env_id, action_mode="residual", reset_noise_scale=0.0)
    husky = env.unwrapped
    reference = LegPipeline(husky.table, husky.robot, husky.dt, 3600.0,
                            stance_width_m=husky.config.stance_width)
    obs, _ = env.reset(seed=0)
    reference.reset()
    for _ in range(120):
        path = husky.layout.group(obs, "path") if husky.on_path else (0.0, 0.0)
        expected = reference.step(None, float(path[0]), float(path[1]))[0]
        obs, *_ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        np.testing.assert_array_equal(husky.sim.joint_targets(), expected)


@pytest.mark.parametrize("vector", ["sync", "async"])
def test_vector_envs_run(vector: str) -> None:
    make = gym.vector.SyncVectorEnv if vector == "sync" else gym.vector.AsyncVectorEnv
    envs = make([lambda: gym.make("HuskyNarrowPath-v0") for _ in range(2)])
    envs.reset(seed=0)
    for _ in range(100):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert obs.shape == (2, envs.single_observation_space.shape[0]) and np.isfinite(obs).all()
    envs.close()


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"action_mode": "foo"}, "action_mode"),
        ({"push_magnitude": (-1.0, 5.0)}, "push_magnitude"),
        ({"beam_width": 0.0}, "beam_width"),
        ({"base_thrust": "lqr"}, "base_thrust"),
        ({"frame_skip": 0}, "frame_skip"),
        ({"friction_range": (0.8, 0.5)}, "friction_range"),
        ({"not_a_kwarg": 1}, "not_a_kwarg"),
        ({"foot_placement": "edge"}, "foot_placement must be one of"),
        ({"foot_placement": "capture", "gait": "trot"}, "foot_placement='capture' steers"),
    ],
)
def test_bad_kwargs_raise_value_error_naming_the_parameter(kwargs: dict, parameter: str) -> None:
    with pytest.raises(ValueError, match=parameter):
        gym.make("HuskyNarrowPath-v0", **kwargs)


def test_nan_action_raises_and_leaves_the_env_usable() -> None:
    env = gym.make("HuskyNarrowPath-v0")
    env.reset(seed=0)
    bad = np.zeros(env.action_space.shape, dtype=np.float32)
    bad[4] = np.nan
    with pytest.raises(ValueError, match="finite"):
        env.step(bad)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, dtype=np.float32))
    obs, *_ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert np.isfinite(obs).all()
    env.reset(seed=1)


def test_diverged_physics_ends_the_episode_with_a_reason_and_reset_works() -> None:
    env = gym.make("HuskyWalk-v0")
    env.reset(seed=0)
    sim = env.unwrapped.batch.sim
    sim.set_velocity(np.full((1, sim.robot(0).model.nv), 1e12))
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert terminated and info["failure"] == "physics_diverged" and np.isfinite(obs).all()
    assert "physics_diverged" in FAILURES
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, *_ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert np.isfinite(obs).all() and not terminated


def test_pushes_and_randomisation_are_seeded() -> None:
    kwargs = dict(push_interval=(0.2, 0.3), friction_range=(0.5, 1.0),
                  trunk_mass_range=(0.85, 1.15), thrust_gain_range=(0.9, 1.1),
                  servo_gain_range=(0.8, 1.2), observation_noise_scale=1.0, action_latency=2,
                  rope_fraction=0.3)
    a = _rollout(gym.make("HuskyNarrowPathPush-v0", **kwargs), seed=5, steps=80)
    b = _rollout(gym.make("HuskyNarrowPathPush-v0", **kwargs), seed=5, steps=80)
    for (oa, ra, _), (ob, rb, _) in zip(a, b):
        assert np.array_equal(oa, ob) and ra == rb
    env = gym.make("HuskyNarrowPathPush-v0", **kwargs)
    env.reset(seed=6)
    masses = {round(env.unwrapped.sim.total_mass_kg, 6)}
    env.reset(seed=7)
    masses.add(round(env.unwrapped.sim.total_mass_kg, 6))
    assert len(masses) == 2


def test_action_latency_delays_the_action() -> None:
    env = gym.make("HuskyWalk-v0", action_mode="wrench", action_latency=2)
    env.reset(seed=0)
    commands = []
    for k in range(4):
        action = np.array([1.0 if k == 0 else 0.0, 0.0, 0.0], dtype=np.float32)
        *_, info = env.step(action)
        commands.append(info["thrust_command"].sum())
    assert commands[0] == commands[1] < commands[2]  # the k = 0 action lands two steps later


@pytest.mark.parametrize("mode", ["rgb_array", "depth_array"])
def test_rendering_headless(mode: str) -> None:
    env = gym.make("HuskyNarrowPath-v0", render_mode=mode, width=96, height=64)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape[:2] == (64, 96) and np.isfinite(frame).all()


def test_mpc_base_thrust_passes_the_checkers_and_pickles() -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make("HuskyNarrowPathPush-v0", base_thrust="mpc")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    _rollout(env, seed=1, steps=30)
    # The OSQP workspace is rebuilt; every solve starts from the same step size, so the clone
    # repeats the original.
    clone = pickle.loads(pickle.dumps(env))
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(20):
        oa, ra, *_, ia = env.step(action)
        ob, rb, *_, ib = clone.step(action)
        assert np.array_equal(oa, ob) and ra == rb and _same_info(ia, ib)


def test_beam_width_is_randomised_per_episode_and_seeded() -> None:
    env = gym.make("HuskyNarrowPath-v0", beam_width_range=(0.8, 1.2))
    widths = []
    for seed in range(5):
        env.reset(seed=seed)
        widths.append(env.unwrapped.sim.beam_width())
    assert 0.08 <= min(widths) < max(widths) <= 0.12
    env.reset(seed=3)
    assert env.unwrapped.sim.beam_width() == widths[3]
    with pytest.raises(ValueError, match="beam_width_range"):
        gym.make("HuskyWalk-v0", beam_width_range=(0.8, 1.2))


def test_thrust_that_lifts_the_robot_off_ends_the_episode() -> None:
    """80 N of thrust against 43 N of weight: the robot flies, and the episode ends."""
    env = gym.make("HuskyNarrowPath-v0", action_mode="wrench", bias_thrust=20.0)
    husky = env.unwrapped
    obs, info = env.reset(seed=0)
    standing = husky.sim.trunk_position()[2] - husky.scene.support_height_m
    assert standing == pytest.approx(husky.robot.stance_height_m, abs=0.03)
    for _ in range(300):
        obs, _, terminated, _, info = env.step(np.zeros(3, dtype=np.float32))
        if terminated:
            break
    assert terminated and info["failure"] == "trunk_high", info.get("failure")
    with pytest.raises(ValueError, match="max_trunk_rise"):
        gym.make("HuskyNarrowPath-v0", max_trunk_rise=0.0)


def test_roll_error_rate_is_the_rate_of_the_roll_error() -> None:
    """info's lean rate against finite differences of the lean, between stance switches (the
    support changes at a switch, and the lean with it); under the mpc baseline with pushes."""
    from husky_gym import policies

    env = gym.make("HuskyNarrowPathPush-v1")
    policy = policies.make("mpc", env)
    obs, info = env.reset(seed=2)
    policy.reset(2)
    infos = [info]
    for _ in range(600):
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        infos.append(info)
        if terminated or truncated:
            break
    lean = np.array([i["roll_error"] for i in infos])
    rate = np.array([i["roll_error_rate"] for i in infos])
    stance = np.array([i["stance"] for i in infos])
    same = np.all(stance[1:] == stance[:-1], axis=1)
    assert same.sum() > 400
    differences = np.diff(lean)[same] / env.unwrapped.dt
    mean_rate = 0.5 * (rate[1:] + rate[:-1])[same]
    assert np.corrcoef(differences, mean_rate)[0, 1] > 0.99
    scale = np.sqrt(np.mean(differences**2))
    assert np.median(np.abs(differences - mean_rate)) < 0.05 * scale
