"""``policies.make`` on bad names and on files that hold no usable model: clear ValueErrors."""

from __future__ import annotations

import zipfile
from pathlib import Path

import gymnasium as gym
import pytest

import husky_gym  # noqa: F401
from husky_gym import policies
from husky_gym.evaluation import EnvSpec, env_kwargs_for
from husky_gym.runs import shipped_agents


@pytest.fixture(scope="module")
def env() -> gym.Env:
    env = gym.make("HuskyWalk-v0")
    yield env
    env.close()


def _assert_lists_the_allowed_names(message: str) -> None:
    for name in policies.BASELINES:
        assert name in message
    for name in shipped_agents():
        assert name in message
    assert "a run folder or a model .zip" in message


@pytest.mark.parametrize("name", ["", "   ", "\t\n", None, 3, 1.5, ["pid"]])
def test_make_rejects_an_empty_or_non_string_name(name, env) -> None:
    with pytest.raises(ValueError, match=r"^name must be a non-empty") as err:
        policies.make(name, env)
    _assert_lists_the_allowed_names(str(err.value))
    assert repr(name) in str(err.value)


@pytest.mark.parametrize("name", ["", "  ", None])
def test_env_kwargs_for_rejects_an_empty_name_without_reading_the_cwd(name) -> None:
    with pytest.raises(ValueError, match="name must be a non-empty"):
        env_kwargs_for(name, EnvSpec("HuskyWalk-v0"))


def test_make_names_an_unknown_policy_and_what_is_allowed(env) -> None:
    with pytest.raises(ValueError, match="unknown policy 'rocket'") as err:
        policies.make("rocket", env)
    _assert_lists_the_allowed_names(str(err.value))


def test_make_accepts_a_path_object_for_a_run_folder(tmp_path: Path, env) -> None:
    with pytest.raises(ValueError, match="run folder"):
        policies.make(tmp_path, env)


def test_a_zip_without_a_model_names_the_path_and_what_is_missing(tmp_path: Path, env) -> None:
    text = tmp_path / "a.txt"
    text.write_text("hello")
    path = tmp_path / "notes.zip"
    with zipfile.ZipFile(path, "w") as z:
        z.write(text, "a.txt")
    with pytest.raises(ValueError) as err:
        policies.make(str(path), env)
    message = str(err.value)
    assert str(path) in message
    assert "not a stable-baselines3 model" in message
    assert "'data'" in message and "'policy.pth'" in message and "a.txt" in message


def test_a_truncated_zip_names_the_path(tmp_path: Path, env) -> None:
    model = shipped_agents()["ppo-narrowpath-push"] / "model.zip"
    data = model.read_bytes()
    path = tmp_path / "truncated.zip"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="corrupt or truncated") as err:
        policies.make(str(path), env)
    assert str(path) in str(err.value)


def test_a_run_folder_without_a_model_names_the_folder_and_the_files(tmp_path: Path,
                                                                      env) -> None:
    (tmp_path / "config.yml").write_text("env_kwargs: {}\n")
    with pytest.raises(ValueError) as err:
        policies.make(str(tmp_path), env)
    message = str(err.value)
    assert f"run folder {tmp_path}" in message
    assert "best_model.zip" in message and "model.zip" in message
    assert "config.yml" in message  # what the folder does hold


def test_a_missing_model_zip_is_named(tmp_path: Path, env) -> None:
    path = tmp_path / "missing.zip"
    with pytest.raises(ValueError, match="no such file") as err:
        policies.make(str(path), env)
    assert str(path) in str(err.value)


def test_a_missing_run_folder_is_named(tmp_path: Path, env) -> None:
    path = tmp_path / "runs" / "ppo" / "HuskyWalk-v1_7"
    with pytest.raises(ValueError, match="no such run folder") as err:
        policies.make(str(path), env)
    assert str(path) in str(err.value)
    _assert_lists_the_allowed_names(str(err.value))
