"""The model card's reproduce command carries the run's own steps and env kwargs."""

from __future__ import annotations

import shlex
from pathlib import Path

from husky_gym.envs.kwargs import parse_env_kwargs
from husky_gym.training.ship import _overrides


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


def _run_folder(tmp_path: Path, commands: list[str], total: int) -> Path:
    import numpy as np
    import yaml

    run = tmp_path / "HuskyNarrowPathPush-v2_1"
    (run / "checkpoints").mkdir(parents=True)
    (run / "args.yml").write_text(yaml.safe_dump(
        {"env": "HuskyNarrowPathPush-v2", "algo": "ppo", "seed": 0, "timesteps": 2_000_000,
         "env_kwargs": {"foot_placement": "capture"}, "eval_freq": 100000,
         "eval_episodes": 16}))
    (run / "config.yml").write_text(yaml.safe_dump({"n_timesteps": total, "n_envs": 16}))
    (run / "command.txt").write_text("".join(c + "\n" for c in commands))
    np.savez(run / "evaluations.npz", timesteps=np.array([100_000, 200_000]),
             results=np.array([[500.0, 520.0], [900.0, 910.0]]),
             ep_lengths=np.array([[300, 2000], [2000, 2000]]))
    for name in ("best_model.zip", "rl_model_2500608_steps.zip",
                 "rl_model_vecnormalize_2500608_steps.pkl"):
        (run / ("checkpoints" if name.startswith("rl_") else "") / name).write_bytes(b"x")
    return run


def test_a_checkpoint_ships_with_its_own_statistics_and_says_so(tmp_path: Path) -> None:
    from husky_gym.training.ship import chosen_model, model_card

    run = _run_folder(tmp_path, ["train.py --timesteps 2000000",
                                 "train.py --resume RUN --timesteps 4000000"], 4_000_000)
    ckpt = run / "checkpoints" / "rl_model_2500608_steps.zip"
    model, stats, which = chosen_model(run, ckpt)
    assert model == ckpt
    assert stats == run / "checkpoints" / "rl_model_vecnormalize_2500608_steps.pkl"
    assert chosen_model(run)[0] == run / "best_model.zip"
    card = model_card("x", run, which, [], max_steps=2000)
    assert "shipped model: the run's checkpoint at 2,500,608 steps" in card
    # Both commands of a resumed run, and the reproduce line carries the extended total.
    assert "commands run, in turn: `train.py --timesteps 2000000`, then `train.py --resume" in card
    assert "--timesteps 4000000 --env-kwargs foot_placement=capture" in card
    # Without a best model the final one ships, and the card does not call it the best.
    (run / "best_model.zip").rename(run / "model.zip")
    card = model_card("x", run, chosen_model(run)[2], [], max_steps=2000)
    assert "- shipped model: the run's final model\n" in card


def test_a_model_outside_the_run_s_checkpoints_is_refused(tmp_path: Path) -> None:
    import pytest

    from husky_gym.training.ship import chosen_model

    run = _run_folder(tmp_path, ["train.py"], 2_000_000)
    with pytest.raises(ValueError, match="--model must be a checkpoint of the run"):
        chosen_model(run, run / "best_model.zip")
    with pytest.raises(ValueError, match="no such file"):
        chosen_model(run, run / "checkpoints" / "rl_model_7_steps.zip")


def test_a_model_without_the_statistics_its_run_normalises_with_is_refused(tmp_path: Path) -> None:
    import pytest
    import yaml

    from husky_gym.training.ship import ship

    run = _run_folder(tmp_path, ["train.py"], 2_000_000)
    (run / "config.yml").write_text(yaml.safe_dump({"n_timesteps": 2_000_000,
                                                    "normalize": {"norm_obs": True}}))
    (run / "checkpoints" / "rl_model_vecnormalize_2500608_steps.pkl").unlink()
    with pytest.raises(ValueError, match="no VecNormalize statistics"):
        ship(run, "x", [], [], agents_dir=tmp_path / "agents",
             checkpoint=run / "checkpoints" / "rl_model_2500608_steps.zip")
    assert not (tmp_path / "agents").exists()  # nothing written


def test_a_ship_that_fails_leaves_the_agent_shipped_before_as_it_was(tmp_path: Path) -> None:
    import pytest

    from husky_gym.training.ship import ship

    run = _run_folder(tmp_path, ["train.py"], 2_000_000)
    agents = tmp_path / "agents"
    (agents / "x").mkdir(parents=True)
    (agents / "x" / "model.zip").write_bytes(b"shipped before")
    missing = tmp_path / "no-such-card.md"  # --append of a file that is not there
    with pytest.raises(FileNotFoundError):
        ship(run, "x", [], [missing], agents_dir=agents)
    assert (agents / "x" / "model.zip").read_bytes() == b"shipped before"
    assert sorted(p.name for p in agents.iterdir()) == ["x"]  # no partial folder left
    (agents / ".x.old").mkdir()  # left by a ship killed between its two renames
    ship(run, "x", [], [], agents_dir=agents)
    assert (agents / "x" / "model.zip").read_bytes() == b"x"  # the run's best model now
    assert sorted(p.name for p in agents.iterdir()) == ["x"]  # the old agent and leftovers gone
    assert (agents / "x" / "README.md").is_file()
