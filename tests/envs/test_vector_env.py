"""``HuskyVectorEnv``: robot k equals a single env seeded like it, to the bit; Gymnasium's vector
conventions (spaces, seeding, SAME_STEP autoreset, ``_key`` masks, close); the SB3 adapter."""

from __future__ import annotations

import gc
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import husky_gym  # noqa: F401  (registers the ids)
from husky_gym.envs import LATEST_IDS
from husky_gym.envs.task import INFO_KEYS

# Everything that draws random numbers or carries state between steps, one set per base thrust.
REALISM = {"push_magnitude": (8.0, 12.0), "push_duration": (0.1, 0.1),
           "push_interval": (0.3, 0.6), "friction_range": (0.8, 1.2),
           "trunk_mass_range": (0.9, 1.1), "thrust_gain_range": (0.9, 1.1),
           "servo_gain_range": (0.9, 1.1), "beam_width_range": (0.9, 1.1),
           "action_latency": 2, "observation_noise_scale": 1.0}


def _vec(env_id: str, n: int, **kwargs) -> gym.vector.VectorEnv:
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


# Randomisation off: the robots' models agree and the batch steps them all on one.
NOMINAL = {k: v for k, v in REALISM.items() if not k.endswith("_range")}


@pytest.mark.parametrize(("base_thrust", "realism"), [("none", REALISM), ("pid", REALISM),
                                                      ("mpc", REALISM), ("none", NOMINAL),
                                                      ("none", {**REALISM,
                                                                "foot_placement": "capture"})])
def test_robot_k_equals_a_single_env_with_the_same_seed(base_thrust: str,
                                                        realism: dict) -> None:
    n, seed, steps = 3, 11, 1000
    kwargs = {**realism, "base_thrust": base_thrust, "max_roll": 0.3}
    vec = _vec("HuskyNarrowPath-v1", n, **kwargs)
    singles = [gym.make("HuskyNarrowPath-v1", **kwargs) for _ in range(n)]
    obs, info = vec.reset(seed=seed)
    assert vec.unwrapped.batch.sim.shares_model == (realism is NOMINAL)
    assert vec.unwrapped.batch.captures == ("foot_placement" in realism)
    for k, env in enumerate(singles):
        o, i = env.reset(seed=seed + k)
        assert np.array_equal(obs[k], o)
        _assert_row_is(info, k, i)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(steps):
        actions = rng.uniform(-0.3, 0.3, vec.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = vec.step(actions)
        for k, env in enumerate(singles):
            o, r, term, trunc, i = env.step(actions[k])
            assert r == reward[k] and term == terminated[k] and trunc == truncated[k]
            if term or trunc:
                ends += 1
                assert np.array_equal(info["final_obs"][k], o)
                _assert_row_is(info["final_info"], k, i)
                o, i = env.reset()
            assert np.array_equal(obs[k], o), k
            _assert_row_is(info, k, i)  # the robots that ended and those still running
    assert ends > 0  # the comparison crossed episode ends (max_roll 0.3 rad with pushes)


def _assert_row_is(info: dict, k: int, single: dict) -> None:
    """Every key of a single env's info is robot k's row of the vector env's, to the bit."""
    for key, value in single.items():
        row = info[key][k]
        assert (row == value if key == "failure" else np.array_equal(row, value)), key


def test_spaces_dtypes_and_bounds() -> None:
    vec = _vec("HuskyNarrowPathPush-v2", 4)
    single = gym.make("HuskyNarrowPathPush-v2")
    assert vec.single_observation_space == single.observation_space
    assert vec.single_action_space == single.action_space
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (4, *single.observation_space.shape) and obs.dtype == np.float64
    assert obs in vec.observation_space
    for _ in range(20):
        obs, reward, terminated, truncated, info = vec.step(vec.action_space.sample())
        assert obs in vec.observation_space
        assert reward.shape == (4,) and reward.dtype == np.float64
        assert terminated.dtype == bool and truncated.dtype == bool


def test_every_info_key_with_its_mask_on_every_step() -> None:
    vec = _vec("HuskyWalk-v1", 2)
    _, info = vec.reset(seed=0)
    for _ in range(3):
        assert {k for k in info if not k.startswith(("_", "final_"))} == set(INFO_KEYS)
        for key in INFO_KEYS:
            assert key in info and info[f"_{key}"].all() and len(info[key]) == 2
        _, _, _, _, info = vec.step(vec.action_space.sample())


def test_same_step_autoreset_reports_the_last_observation_and_info() -> None:
    vec = _vec("HuskyNarrowPath-v1", 3, max_roll=0.05)
    vec.reset(seed=1)
    zero = np.zeros(vec.action_space.shape, dtype=np.float32)
    for _ in range(500):
        obs, _, terminated, truncated, info = vec.step(zero)
        if terminated.any():
            break
    done = terminated | truncated
    assert done.any() and np.array_equal(info["_final_obs"], done)
    for k in np.flatnonzero(done):
        assert info["final_info"]["failure"][k] == "roll_limit"
        assert info["final_obs"][k].shape == obs[k].shape
        assert info["failure"][k] is None  # the new episode's first info
        assert info["reward_alive"][k] == 0.0
    for k in np.flatnonzero(~done):
        assert info["final_obs"][k] is None


def test_truncation_after_the_registered_length() -> None:
    vec = _vec("HuskyWalk-v1", 2, max_episode_steps=5)
    vec.reset(seed=0)
    zero = np.zeros(vec.action_space.shape, dtype=np.float32)
    for step in range(1, 6):
        _, _, terminated, truncated, _ = vec.step(zero)
        assert not terminated.any()
        assert truncated.all() == (step == 5)
    assert gym.make_vec("HuskyWalk-v1", num_envs=1).unwrapped.max_episode_steps == 1000


def test_seeding_lists_and_partial_reset() -> None:
    vec = _vec("HuskyWalk-v1", 3)
    obs_a, _ = vec.reset(seed=[5, 6, 7])
    obs_b, _ = vec.reset(seed=5)
    assert np.array_equal(obs_a, obs_b)
    stepped, *_ = vec.step(vec.action_space.sample())
    obs, _ = vec.reset(seed=[None, 16, None],
                       options={"reset_mask": np.array([False, True, False])})
    assert np.array_equal(obs[1], gym.make("HuskyWalk-v1").reset(seed=16)[0])
    assert np.array_equal(obs[[0, 2]], stepped[[0, 2]])  # the others are left as they were
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.array([True])})
    fresh = _vec("HuskyWalk-v1", 2)
    with pytest.raises(ValueError, match="first reset"):
        fresh.reset(options={"reset_mask": np.array([True, False])})


@pytest.mark.parametrize("kwargs, message", [
    ({"num_envs": 0}, "num_envs"), ({"threads": 0}, "threads"),
    ({"num_envs": 2, "render_mode": "human"}, "render_mode"),
    ({"num_envs": 2, "bogus": 1}, "bogus"),
])
def test_bad_arguments_name_the_parameter(kwargs: dict, message: str,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    unraisable: list = []
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    with pytest.raises(ValueError, match=message):
        gym.make_vec("HuskyWalk-v1", vectorization_mode="vector_entry_point", **kwargs)
    gc.collect()  # the half-built env is closed when collected, without an error
    assert [u.exc_value for u in unraisable] == []


def test_bad_actions_are_errors_and_change_nothing() -> None:
    vec = _vec("HuskyWalk-v1", 2)
    obs, _ = vec.reset(seed=0)
    bad = np.zeros(vec.action_space.shape)
    bad[1, 3] = np.nan
    with pytest.raises(ValueError, match=r"finite.*\(1, 3\)"):
        vec.step(bad)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, vec.single_action_space.shape[0])))
    again, _ = vec.reset(seed=0)
    assert np.array_equal(obs, again)


def test_render_of_robot_0_and_close() -> None:
    vec = _vec("HuskyWalk-v1", 2, render_mode="rgb_array", width=64, height=48)
    vec.reset(seed=0)
    frame = vec.render()
    assert frame.shape == (48, 64, 3) and frame.max() > 0
    vec.close()


@pytest.mark.parametrize("env_id", sorted(LATEST_IDS))
def test_every_latest_id_has_the_vector_entry_point(env_id: str) -> None:
    vec = gym.make_vec(env_id, num_envs=2)
    from husky_gym.envs.vector_env import HuskyVectorEnv

    assert isinstance(vec.unwrapped, HuskyVectorEnv)
    vec.close()


def test_sb3_adapter_trains_and_reports_terminal_observations() -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from husky_gym.training.sb3_vec_env import make_sb3_vec_env

    env = VecNormalize(make_sb3_vec_env("HuskyNarrowPath-v1", 4, seed=0,
                                        env_kwargs={"max_roll": 0.05}))
    obs = env.reset()
    assert obs.shape == (4, env.observation_space.shape[0])
    seen_terminal = False
    for _ in range(300):
        obs, reward, dones, infos = env.step(np.zeros((4, env.action_space.shape[0])))
        for done, info in zip(dones, infos):
            if done:
                seen_terminal = True
                assert info["terminal_observation"].shape == obs.shape[1:]
                assert "episode" in info and info["failure"] == "roll_limit"
        if seen_terminal:
            break
    assert seen_terminal
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=1, seed=0)
    model.learn(64)
    assert model.num_timesteps >= 64
    env.close()
