"""evaluate.py on bad flags and on episodes that end in a failed step."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import pytest

import husky_gym  # noqa: F401
from husky_gym.evaluation import cli as evaluate_cli


@pytest.fixture
def no_env(monkeypatch):
    """Making any env fails the test: flag errors must come first."""

    def refuse(*args, **kwargs):
        raise AssertionError("an env was made before the flags were checked")

    monkeypatch.setattr(gym, "make", refuse)


@pytest.mark.parametrize(("flag", "value"), [("--workers", "0"), ("--workers", "-2"),
                                             ("--episodes", "0"), ("--episodes", "-1")])
def test_counts_below_one_are_argparse_errors(flag: str, value: str, no_env, capsys,
                                              tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as exit_:
        evaluate_cli.main([flag, value, "--out", str(tmp_path), "--no-progress-bar"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {flag}: must be an integer >= 1, got {value}" in err
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("value", ["two", "1.5"])
def test_counts_that_are_not_integers_are_argparse_errors(value: str, no_env, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        evaluate_cli.parse_args(["--workers", value])
    assert exit_.value.code == 2
    assert f"argument --workers: must be an integer >= 1, got {value}" in capsys.readouterr().err


def test_a_negative_seed_is_an_argparse_error(no_env, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        evaluate_cli.parse_args(["--seed", "-1"])
    assert exit_.value.code == 2
    assert "argument --seed: must be an integer >= 0, got -1" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["", "  "])
def test_an_empty_policy_name_is_an_argparse_error(name: str, no_env, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        evaluate_cli.parse_args(["--policies", "pid", name])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "argument --policies:" in err and "a run folder or a model .zip" in err


def test_a_diverged_episode_is_recorded_as_a_physics_failure(tmp_path: Path) -> None:
    """Needs every info key on the step that ends a diverged episode (the env's contract)."""
    out = tmp_path / "eval"
    evaluate_cli.main(["--policies", "open-loop", "--envs", "HuskyNarrowPath-v0",
                       "--env-kwargs", "thrust_gain_range=(1e6,1e6)", "--episodes", "1",
                       "--out", str(out), "--no-progress-bar"])
    results = json.loads((out / "results.json").read_text())
    (episode,) = results["episodes"]
    assert episode["failure"] == "physics_diverged"
    assert episode["success"] is False
    assert results["summary"][0]["failures"] == {"physics_diverged": 1}


@pytest.mark.parametrize("every", [1, 3])
def test_run_episode_renders_the_first_step_and_every_nth_after(every: int) -> None:
    from husky_gym import policies
    from husky_gym.evaluation import run_episode

    env = gym.make("HuskyNarrowPath-v0", render_mode="rgb_array", width=32, height=24)
    frames: list = []
    episode, _ = run_episode(env, policies.make("open-loop", env), seed=0, frames=frames,
                             frame_every=every)
    env.close()
    assert len(frames) == -(-episode.steps // every)
    assert frames[0].shape == (24, 32, 3)
