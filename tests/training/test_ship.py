"""The model card's reproduce command carries the run's own steps and env kwargs."""

from __future__ import annotations

import shlex

from husky_gym.training.ship import _overrides
from husky_gym.training.trainer import parse_env_kwargs


def test_the_reproduce_command_gives_train_py_the_run_s_env_kwargs_back() -> None:
    args = {"timesteps": 2_000_000,
            "env_kwargs": {"friction_range": [0.55, 1.4], "residual_scale": [0.01, 0.02, 0.01],
                           "push_scale": 1.25, "action_mode": "wrench"}}
    words = shlex.split(_overrides(args))
    assert words[:2] == ["--timesteps", "2000000"] and words[2] == "--env-kwargs"
    assert parse_env_kwargs(words[3:]) == {"friction_range": (0.55, 1.4),
                                           "residual_scale": (0.01, 0.02, 0.01),
                                           "push_scale": 1.25, "action_mode": "wrench"}
    assert "action_mode=wrench" in words  # a bare word stays bare, unquoted
    # A string that is not a bare word keeps its quotes and still reads back as itself.
    spaced = shlex.split(_overrides({"env_kwargs": {"wrench_axes": "Fz Mx My", "gait": "None"}}))
    assert parse_env_kwargs(spaced[1:]) == {"wrench_axes": "Fz Mx My", "gait": "None"}


def test_a_run_on_the_file_s_own_recipe_adds_nothing() -> None:
    assert _overrides({"timesteps": None, "env_kwargs": {}}) == ""
