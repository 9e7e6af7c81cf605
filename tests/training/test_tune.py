"""The Optuna search: two worker processes writing one study in a journal file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

optuna = pytest.importorskip("optuna", reason="the tune extra")

ROOT = Path(__file__).resolve().parents[2]


def test_two_workers_write_their_trials_into_one_journal(tmp_path: Path) -> None:
    storage = tmp_path / "study.log"
    cmd = [sys.executable, "-m", "husky_gym.training.tune", "--algo", "ppo",
           "--env", "HuskyWalk-v1", "--storage", str(storage), "--study-name", "two",
           "--n-trials", "2", "--workers", "2", "--timesteps", "64", "--evaluations", "1",
           "--eval-episodes", "1", "--n-envs", "2", "--run-dir", str(tmp_path / "runs")]
    result = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    from husky_gym.training.tune import storage_for

    study = optuna.load_study(study_name="two", storage=storage_for(str(storage)))
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(complete) == 2
    # Each trial trained its own run, with its own sampled hyperparameters, in its folder.
    runs = {Path(t.user_attrs["run"]) for t in complete}
    assert len(runs) == 2 and all((run / "evaluations.npz").exists() for run in runs)
    assert {"learning_rate", "gamma", "ent_coef"} <= set(complete[0].params)
    assert "2 trials, 2 complete" in result.stdout


def test_bad_arguments_fail_before_any_worker(tmp_path: Path) -> None:
    base = [sys.executable, "-m", "husky_gym.training.tune", "--storage",
            str(tmp_path / "s.log"), "--study-name", "bad"]
    result = subprocess.run(base + ["--n-trials", "0"], capture_output=True, text=True,
                            cwd=ROOT)
    assert result.returncode != 0 and "--n-trials must be >= 1" in result.stderr
    result = subprocess.run(base + ["--env", "HuskyNope-v0"], capture_output=True, text=True,
                            cwd=ROOT)
    assert result.returncode != 0 and "HuskyNope-v0" in result.stderr
    assert not (tmp_path / "s.log").exists()


def test_ctrl_c_stops_with_130_and_keeps_the_study(tmp_path: Path) -> None:
    import signal
    import time

    storage = tmp_path / "study.log"
    cmd = [sys.executable, "-m", "husky_gym.training.tune", "--algo", "ppo",
           "--env", "HuskyWalk-v1", "--storage", str(storage), "--study-name", "stop",
           "--n-trials", "3", "--timesteps", "64", "--evaluations", "1", "--eval-episodes", "1",
           "--n-envs", "2", "--run-dir", str(tmp_path / "runs")]
    import os

    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    from husky_gym.training.tune import storage_for

    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:  # interrupt once a trial's training has started
        line = proc.stdout.readline()
        if not line or line.startswith("train:"):
            break
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err[-2000:]
    assert "interrupted" in err
    study = optuna.load_study(study_name="stop", storage=storage_for(str(storage)))
    assert study.trials and all(t.state != optuna.trial.TrialState.RUNNING
                                for t in study.trials)
