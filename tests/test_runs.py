"""The run folder's format (husky_gym.runs): where a path's run folder is, what a run records,
and the errors for records that are not mappings. No training, no MuJoCo."""

from __future__ import annotations

from pathlib import Path

import pytest

from husky_gym import runs


def _run(tmp_path: Path) -> Path:
    run = tmp_path / "ppo" / "HuskyWalk-v1_3"
    (run / runs.CHECKPOINTS_DIR / "rllib_512_steps").mkdir(parents=True)
    (run / runs.CHECKPOINTS_DIR / "rl_model_512_steps.zip").write_bytes(b"")
    (run / runs.MODEL_FILE).write_bytes(b"")
    return run


def test_the_run_folder_of_every_path_inside_a_run(tmp_path: Path) -> None:
    run = _run(tmp_path)
    for path in (run, run / runs.MODEL_FILE,
                 run / runs.CHECKPOINTS_DIR / "rl_model_512_steps.zip",
                 run / runs.CHECKPOINTS_DIR / "rllib_512_steps"):
        assert runs.run_folder_of(path) == run, path


def test_records_are_read_as_mappings_with_clear_errors(tmp_path: Path) -> None:
    run = _run(tmp_path)
    (run / runs.ARGS_FILE).write_text("env: HuskyWalk-v1\nseed: 7\n")
    (run / runs.CONFIG_FILE).write_text("env_kwargs: {base_thrust: pid}\nnormalize: null\n")
    assert runs.trained_env_id(run / runs.MODEL_FILE) == "HuskyWalk-v1"
    assert runs.training_env_kwargs(run) == {"base_thrust": "pid"}
    assert not runs.run_normalizes(run)
    (run / runs.ARGS_FILE).write_text("- a list\n")
    with pytest.raises(ValueError, match="must hold a mapping, got list"):
        runs.trained_env_id(run)
    (run / runs.ARGS_FILE).write_text("env: [unclosed\n")
    with pytest.raises(ValueError, match="is not valid YAML"):
        runs.trained_env_id(run)


def test_the_folder_name_gives_the_env_id_when_args_are_missing(tmp_path: Path) -> None:
    run = _run(tmp_path)
    assert runs.trained_env_id(run, registered={"HuskyWalk-v1"}) == "HuskyWalk-v1"
    assert runs.trained_env_id(run, registered=()) is None


def test_new_run_folders_count_up(tmp_path: Path) -> None:
    first = runs.new_run_folder(tmp_path, "ppo", "HuskyWalk-v1")
    second = runs.new_run_folder(tmp_path, "ppo", "HuskyWalk-v1")
    assert (first.name, second.name) == ("HuskyWalk-v1_1", "HuskyWalk-v1_2")


def test_killed_writers_leave_temporaries_the_next_resume_removes(tmp_path: Path) -> None:
    run = _run(tmp_path)
    stale_file = run / ".model.zip.123.tmp"
    stale_folder = run / runs.CHECKPOINTS_DIR / ".rllib_768_steps.123.tmp"
    stale_file.write_bytes(b"half")
    stale_folder.mkdir()
    assert sorted(runs.remove_temporary_files(run)) == sorted([stale_file, stale_folder])
    assert not stale_file.exists() and not stale_folder.exists()
    assert (run / runs.MODEL_FILE).is_file()
