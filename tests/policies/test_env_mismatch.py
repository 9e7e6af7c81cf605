"""A trained agent made for an env unlike its training env: other spaces refuse, other control
kwargs or another env id warn, evaluation's own kwargs (randomisation, pushes, noise) do not."""

from __future__ import annotations

import warnings
from pathlib import Path

import gymnasium as gym
import pytest
import yaml

import husky_gym  # noqa: F401
from husky_gym import policies
from husky_gym.evaluation import EnvSpec, evaluate
from husky_gym.runs import training_env_kwargs

SHIPPED = "ppo-narrowpath-push"
SHIPPED_ID = "HuskyNarrowPathPush-v1"


def _mismatch_messages(caught: list[warnings.WarningMessage]) -> list[str]:
    return [str(w.message) for w in caught
            if issubclass(w.category, UserWarning) and "trained on" in str(w.message)]


def _make_quietly(name: str | Path, env: gym.Env) -> list[str]:
    """The env-mismatch warnings that ``policies.make`` raises."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        policies.make(name, env)
    return _mismatch_messages(caught)


def _differences(message: str) -> list[str]:
    """The "<kwarg>: trained ..., given ..." items of a mismatch warning."""
    body = message.split("trained on: ", 1)[1].split(". What it observes", 1)[0]
    return body.split("; ")


def _run(folder: Path, env_id: str, env_kwargs: dict, record_config: bool = True,
         record_args: bool = True) -> Path:
    """A run folder with an untrained PPO model made on ``env_id`` with ``env_kwargs``."""
    from stable_baselines3 import PPO

    folder.mkdir(parents=True)
    env = gym.make(env_id, **env_kwargs)
    PPO("MlpPolicy", env, n_steps=64, batch_size=64, device="cpu",
        policy_kwargs={"net_arch": [8]}).save(folder / "model.zip")
    env.close()
    if record_config:
        (folder / "config.yml").write_text(yaml.safe_dump({"env_kwargs": env_kwargs}))
    if record_args:
        (folder / "args.yml").write_text(yaml.safe_dump({"env": env_id, "algo": "ppo"}))
    return folder


def test_shipped_agent_without_its_training_kwargs_warns_naming_each_difference() -> None:
    env = gym.make(SHIPPED_ID)
    with pytest.warns(UserWarning, match="trained on") as caught:
        policies.make(SHIPPED, env)
    (message,) = _mismatch_messages(caught.list)
    assert SHIPPED in message
    assert sorted(_differences(message)) == [
        "base_thrust: trained 'mpc', given 'none'",
        "residual_scale: trained (0.01, 0.01, 0.01), given (0.03, 0.03, 0.03)",
    ]
    assert type(caught.list[0].message).__name__ == "EnvMismatchWarning"


def test_shipped_agent_on_its_training_env_ignores_evaluation_kwargs() -> None:
    env = gym.make(SHIPPED_ID, **{
        **training_env_kwargs(SHIPPED), "friction_range": (1.0, 1.0),
        "thrust_gain_range": (0.5, 0.5), "push_magnitude": (0.0, 0.0),
        "push_interval": (1.0, 1.0), "observation_noise_scale": 1.0, "reset_noise_scale": 0.0,
        "cone_cost_weight": 0.0, "healthy_reward": 2.0, "max_roll": 0.4,
        "render_mode": "rgb_array", "width": 64, "height": 48, "gait": "narrow_trot"})
    assert _make_quietly(SHIPPED, env) == []


def test_another_id_with_the_same_kwargs_warns_about_the_id_only() -> None:
    copy = "HuskyMismatchTestCopy-v0"
    gym.register(copy, entry_point="husky_gym.envs.husky_env:HuskyEnv",
                 max_episode_steps=1000, kwargs=dict(gym.spec(SHIPPED_ID).kwargs))
    try:
        messages = _make_quietly(SHIPPED, gym.make(copy, **training_env_kwargs(SHIPPED)))
    finally:
        del gym.registry[copy]
    (message,) = messages
    assert _differences(message) == [f"env id: trained {SHIPPED_ID!r}, given {copy!r}"]


def test_shipped_agent_on_the_path_without_pushes_warns_about_the_id_only() -> None:
    env = gym.make("HuskyNarrowPath-v0", **training_env_kwargs(SHIPPED))
    (message,) = _make_quietly(SHIPPED, env)
    assert _differences(message) == [
        f"env id: trained {SHIPPED_ID!r}, given 'HuskyNarrowPath-v0'"]


@pytest.mark.parametrize(("kwargs", "what"), [
    ({"action_mode": "residual"}, "action space has shape (15,), the env's (12,)"),
    ({"speed_action": True}, "action space has shape (15,), the env's (16,)"),
])
def test_other_spaces_refuse_naming_both_shapes_and_the_differences(kwargs, what) -> None:
    env = gym.make(SHIPPED_ID, **{**training_env_kwargs(SHIPPED), **kwargs})
    with pytest.raises(ValueError, match="cannot act on this env") as err:
        policies.make(SHIPPED, env)
    message = str(err.value)
    assert what in message
    ((key, value),) = kwargs.items()
    assert f"{key}: trained " in message and f"given {value!r}" in message


def test_other_scene_refuses_with_the_observation_shapes(tmp_path: Path) -> None:
    run = _run(tmp_path / "walk", "HuskyWalk-v0", {})
    with pytest.raises(ValueError, match="observation space has shape") as err:
        policies.make(str(run), gym.make("HuskyNarrowPath-v0"))
    assert "scene: trained 'flat', given 'beam'" in str(err.value)


@pytest.fixture(scope="module")
def walk_run(tmp_path_factory) -> Path:
    return _run(tmp_path_factory.mktemp("runs") / "walk", "HuskyWalk-v0",
                {"frame_skip": 4, "base_thrust": "pid", "wrench_scale": [10.0, 3.0, 1.5],
                 "gait": "pace", "friction_range": [0.8, 1.2]})


@pytest.mark.parametrize(("given", "difference"), [
    ({"frame_skip": 5}, "frame_skip: trained 4, given 5"),
    ({"base_thrust": "mpc"}, "base_thrust: trained 'pid', given 'mpc'"),
    ({"wrench_scale": (20.0, 6.0, 3.0)},
     "wrench_scale: trained (10.0, 3.0, 1.5), given (20.0, 6.0, 3.0)"),
    ({"gait": None}, "gait: trained 'pace', given 'trot'"),
    ({"residual_scale": (0.05, 0.05, 0.05)},
     "residual_scale: trained (0.03, 0.03, 0.03), given (0.05, 0.05, 0.05)"),
])
def test_a_run_on_its_env_with_one_control_kwarg_changed_warns(walk_run: Path, given: dict,
                                                               difference: str) -> None:
    kwargs = {**training_env_kwargs(walk_run), **given}
    (message,) = _make_quietly(str(walk_run), gym.make("HuskyWalk-v0", **kwargs))
    assert _differences(message) == [difference]


def test_a_run_on_its_env_with_its_kwargs_does_not_warn(walk_run: Path) -> None:
    kwargs = {**training_env_kwargs(walk_run), "friction_range": (1.0, 1.0)}
    assert _make_quietly(str(walk_run), gym.make("HuskyWalk-v0", **kwargs)) == []
    assert _make_quietly(walk_run / "model.zip", gym.make("HuskyWalk-v0", **kwargs)) == []


def test_a_zip_outside_a_run_is_checked_on_spaces_only(tmp_path: Path) -> None:
    run = _run(tmp_path / "solo", "HuskyWalk-v0", {"frame_skip": 4}, record_config=False,
               record_args=False)
    assert _make_quietly(run / "model.zip", gym.make("HuskyWalk-v0")) == []


def test_an_unregistered_training_id_compares_the_recorded_kwargs(tmp_path: Path) -> None:
    run = _run(tmp_path / "old", "HuskyWalk-v0", {"frame_skip": 4})
    (run / "args.yml").write_text(yaml.safe_dump({"env": "HuskyRetired-v0"}))
    (message,) = _make_quietly(str(run), gym.make("HuskyWalk-v0", gait="pace"))
    assert _differences(message) == ["env id: trained 'HuskyRetired-v0', given 'HuskyWalk-v0'",
                                      "frame_skip: trained 4, given 5"]


def test_evaluation_with_a_control_kwarg_overridden_warns() -> None:
    spec = EnvSpec(SHIPPED_ID, {"base_thrust": "none"})
    with pytest.warns(UserWarning, match="base_thrust: trained 'mpc', given 'none'"):
        episodes = evaluate([SHIPPED], [spec], seeds=[0], progress=False)
    assert len(episodes) == 1
