"""The per-robot curriculum: levels move with each robot's episodes and set its conditions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401

CURRICULUM = {"curriculum_levels": 3, "curriculum_beam_width": (0.12, 0.06),
              "curriculum_push_scale": (0.0, 2.0), "base_thrust": "pid",
              "stance_width": 0.03}  # feet inside the narrowest beam from the start


def _vec(n: int = 2, episode_steps: int = 20, **kwargs):
    return gym.make_vec("HuskyNarrowPathPush-v2", num_envs=n, max_episode_steps=episode_steps,
                        vectorization_mode="vector_entry_point", **{**CURRICULUM, **kwargs})


def _zeros(env) -> np.ndarray:
    return np.zeros((env.num_envs, *env.single_action_space.shape), dtype=np.float32)


def test_levels_rise_with_completed_episodes_and_set_the_conditions() -> None:
    env = _vec()
    batch = env.unwrapped.batch
    _, info = env.reset(seed=0)
    assert info["curriculum_level"].tolist() == [0.0, 0.0]  # no episode yet
    levels = []
    for _ in range(3):
        for _ in range(20):  # one whole episode: truncated at 20 steps, no failure
            _, _, terminated, truncated, info = env.step(_zeros(env))
            assert not terminated.any()
        assert truncated.all()
        levels.append(info["curriculum_level"].tolist())
    assert levels == [[1.0, 1.0], [2.0, 2.0], [2.0, 2.0]]  # up to the last level, kept there
    np.testing.assert_allclose(batch.push_scale, [2.0, 2.0])
    np.testing.assert_allclose(batch.sim.beam_width(), [0.06, 0.06])
    batch.curriculum_level[:] = 1
    env.step(_zeros(env))
    env.reset(options={"reset_mask": np.array([True, False])})  # an episode cut short counts
    assert batch.curriculum_level.tolist() == [2, 1]
    np.testing.assert_allclose(batch.push_scale, [2.0, 2.0])  # robot 1 keeps its conditions


def test_a_failure_moves_the_robot_down_one_level() -> None:
    env = _vec(min_trunk_clearance=1.0)  # every first step fails (trunk_low)
    batch = env.unwrapped.batch
    env.reset(seed=0)
    batch.curriculum_level[:] = 2
    _, _, terminated, _, info = env.step(_zeros(env))
    assert terminated.all() and info["curriculum_level"].tolist() == [1.0, 1.0]
    np.testing.assert_allclose(batch.push_scale, [1.0, 1.0])
    np.testing.assert_allclose(batch.sim.beam_width(), [0.09, 0.09])
    for _ in range(3):
        env.step(_zeros(env))
    assert batch.curriculum_level.tolist() == [0, 0]  # and not below the first


def test_advance_after_k_episodes_in_a_row_without_a_failure() -> None:
    env = _vec(curriculum_advance_after=2)
    batch = env.unwrapped.batch
    env.reset(seed=0)
    levels = []
    for _ in range(4):
        for _ in range(20):  # one whole episode each, no failure
            _, _, terminated, _, info = env.step(_zeros(env))
            assert not terminated.any()
        levels.append(info["curriculum_level"].tolist())
    assert levels == [[0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [2.0, 2.0]]
    env.step(_zeros(env))  # a step of the next episode, which the reset below cuts short
    batch.curriculum_level[:] = 1
    batch.curriculum_streak[:] = 1  # one more clean episode would move them up
    batch.state.failed[0] = True  # robot 0's episode ends in a failure, robot 1's does not
    env.reset(options={"reset_mask": np.array([True, True])})
    assert batch.curriculum_level.tolist() == [0, 2]
    assert batch.curriculum_streak.tolist() == [0, 0]  # the streak starts again at each move


def test_the_speed_ceiling_follows_the_level() -> None:
    env = gym.make_vec("HuskyNarrowPathSpeed-v0", num_envs=4, max_episode_steps=10,
                       vectorization_mode="vector_entry_point", base_thrust="pid",
                       speed_command_interval=None, curriculum_levels=2,
                       curriculum_speed=(0.15, 0.4))
    batch = env.unwrapped.batch
    _, info = env.reset(seed=0)
    assert (info["speed_command"] <= 0.15).all() and (info["speed_command"] >= 0.1).all()
    for _ in range(10):
        _, _, terminated, _, info = env.step(_zeros(env))
    assert not terminated.any() and batch.speed_ceiling.tolist() == [0.4] * 4
    assert (info["speed_command"] <= 0.4).all()


def _speed_vec(threshold: float, n: int = 2, episode_steps: int = 20):
    return gym.make_vec("HuskyNarrowPathSpeed-v0", num_envs=n, max_episode_steps=episode_steps,
                        vectorization_mode="vector_entry_point", base_thrust="pid",
                        speed_command_interval=None, curriculum_levels=3,
                        curriculum_speed=(0.15, 0.4), curriculum_advance_on="tracking",
                        curriculum_tracking_threshold=threshold)


def _mean_tracking(env, steps: int) -> np.ndarray:
    """Play one whole episode of zero actions; each robot's mean speed tracking over it."""
    cfg = env.unwrapped.batch.config
    total = np.zeros(env.num_envs)
    for step in range(steps):
        _, _, terminated, truncated, info = env.step(_zeros(env))
        assert not terminated.any() and truncated.all() == (step == steps - 1)
        if step == steps - 1:  # same-step autoreset: the finished episode's last info
            info = info["final_info"]
        error = (info["x_velocity"] - info["speed_command"]) / cfg.tracking_sigma
        total += np.exp(-error * error)
    return total / steps


def test_a_tracking_curriculum_passes_episodes_on_their_mean_tracking() -> None:
    probe = _speed_vec(threshold=1.0)
    probe.reset(seed=3)
    tracking = _mean_tracking(probe, 20)  # what these seeded episodes track, 0 < t < 1
    assert ((tracking > 0.0) & (tracking < 1.0)).all()
    assert probe.unwrapped.batch.curriculum_level.tolist() == [0, 0]  # no level passed at 1.0
    for threshold, level in ((tracking.max() + 1e-9, [0, 0]), (tracking.min() - 1e-9, [1, 1])):
        env = _speed_vec(threshold=threshold)
        env.reset(seed=3)
        np.testing.assert_allclose(_mean_tracking(env, 20), tracking)  # the same episodes
        assert env.unwrapped.batch.curriculum_level.tolist() == level
    middle = float(np.sort(tracking).mean())  # one robot above, one below
    env = _speed_vec(threshold=middle)
    env.reset(seed=3)
    _mean_tracking(env, 20)
    passed = (tracking >= middle).astype(int)
    assert env.unwrapped.batch.curriculum_level.tolist() == passed.tolist()


def test_without_a_curriculum_nothing_moves() -> None:
    env = gym.make_vec("HuskyNarrowPathPush-v2", num_envs=2, max_episode_steps=5,
                       vectorization_mode="vector_entry_point", base_thrust="pid")
    env.reset(seed=0)
    for _ in range(12):
        _, _, _, _, info = env.step(_zeros(env))
    assert info["curriculum_level"].tolist() == [0.0, 0.0]
    assert env.unwrapped.batch.push_scale.tolist() == [1.0, 1.0]


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"curriculum_levels": 1, "curriculum_push_scale": (0.0, 1.0)}, "curriculum_levels"),
    ({"curriculum_levels": -2, "curriculum_push_scale": (0.0, 1.0)}, "curriculum_levels"),
    ({"curriculum_levels": True, "curriculum_push_scale": (0.0, 1.0)}, "curriculum_levels"),
    ({"curriculum_levels": 3}, "curriculum_levels"),
    ({"curriculum_push_scale": (0.0, 1.0)}, "curriculum_levels"),
    ({"curriculum_levels": 3, "curriculum_push_scale": (-1.0, 1.0)}, "curriculum_push_scale"),
    ({"curriculum_levels": 3, "curriculum_beam_width": (0.1, 0.0)}, "curriculum_beam_width"),
    ({"curriculum_levels": 3, "curriculum_beam_width": (0.1,)}, "curriculum_beam_width"),
    ({"curriculum_levels": 3, "curriculum_speed": (0.1, 0.3)}, "curriculum_speed"),
    ({"curriculum_levels": 3, "curriculum_push_scale": (0.0, 1.0),
      "curriculum_advance_after": 0}, "curriculum_advance_after"),
    ({"curriculum_levels": 3, "curriculum_push_scale": (0.0, 1.0),
      "curriculum_advance_after": 2.5}, "curriculum_advance_after"),
    ({"curriculum_advance_after": 3}, "curriculum_advance_after"),
    ({"curriculum_levels": 3, "curriculum_push_scale": (0.0, 1.0),
      "curriculum_advance_on": "distance"}, "curriculum_advance_on"),
    ({"curriculum_levels": 3, "curriculum_push_scale": (0.0, 1.0),
      "curriculum_advance_on": "tracking"}, "curriculum_advance_on"),
    ({"curriculum_levels": 3, "curriculum_push_scale": (0.0, 1.0),
      "curriculum_tracking_threshold": 0.5}, "curriculum_tracking_threshold"),
])
def test_bad_curriculum_kwargs_fail_clearly(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        gym.make("HuskyNarrowPathPush-v2", **kwargs)


def test_a_beam_curriculum_needs_the_beam() -> None:
    with pytest.raises(ValueError, match="curriculum_beam_width"):
        gym.make("HuskyWalk-v1", curriculum_levels=2, curriculum_beam_width=(0.1, 0.05))
    with pytest.raises(ValueError, match="curriculum_speed"):
        gym.make("HuskyNarrowPathSpeed-v0", curriculum_levels=2, curriculum_speed=(0.05, 0.3))
    with pytest.raises(ValueError, match="curriculum_tracking_threshold"):
        gym.make("HuskyNarrowPathSpeed-v0", curriculum_levels=2, curriculum_speed=(0.1, 0.3),
                 curriculum_advance_on="tracking", curriculum_tracking_threshold=0.0)


def test_evaluation_leaves_a_trained_curriculum_out(monkeypatch) -> None:
    from husky_gym.evaluation import EnvSpec, runner

    trained = {"base_thrust": "mpc", "curriculum_levels": 5,
               "curriculum_push_scale": (1.0, 2.0), "curriculum_beam_width": (0.1, 0.08)}
    monkeypatch.setattr(runner, "_training_kwargs", lambda name: dict(trained))
    kwargs = runner.env_kwargs_for("ppo-narrowpath-push-v2",
                                   EnvSpec("HuskyNarrowPathPush-v2", {"push_scale": 2.0}))
    assert kwargs == {"base_thrust": "mpc", "push_scale": 2.0}


def test_training_evaluations_leave_the_curriculum_out(monkeypatch, tmp_path) -> None:
    """The training env moves each robot's level; its evaluation env runs the kwargs' own
    conditions, so evaluation returns (and the best model picked from them) compare."""
    from husky_gym.training import driver, sb3

    made = []
    make = sb3.make_envs

    def recording(env_id, vec_env, n, env_kwargs, *args, **kwargs):
        made.append(dict(env_kwargs))
        return make(env_id, vec_env, n, env_kwargs, *args, **kwargs)

    monkeypatch.setattr(sb3, "make_envs", recording)
    hp = tmp_path / "tiny.yml"
    hp.write_text("HuskyNarrowPathPush-v2:\n  n_timesteps: 64\n  policy: 'MlpPolicy'\n"
                  "  n_envs: 2\n  n_steps: 32\n  batch_size: 32\n  n_epochs: 1\n"
                  "  policy_kwargs: \"dict(net_arch=[8])\"\n")
    driver.train(driver.TrainArgs(
        env="HuskyNarrowPathPush-v2", algo="ppo", hyperparams=str(hp), run_dir=str(tmp_path),
        env_kwargs=dict(CURRICULUM), eval_freq=32, eval_episodes=1, progress_bar=False,
        verbose=0))
    assert len(made) == 2
    assert set(made[0]) == set(CURRICULUM)  # the training env: all of it
    assert made[1] == {"base_thrust": "pid", "stance_width": 0.03}
