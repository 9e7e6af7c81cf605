"""Training runs killed (SIGKILL) or interrupted (SIGINT) at seeded random moments, then
resumed with ``train.py --resume RUN`` until they finish: each ends as an uninterrupted run
does (same final step count, same evaluation steps, config.yml byte for byte), with every
file whole."""

from __future__ import annotations

import json
import os
import pickle
import random
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
# 64-step rollouts, so 1500 steps end at 1536; evaluations every 250 steps (one 50-step
# episode), checkpoints at the first rollout boundary after every 300.
HP = """
HuskyWalk-v0:
  n_timesteps: 1500
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 64
  batch_size: 32
  n_epochs: 1
  policy_kwargs: "dict(net_arch=[16, 16])"
"""
TOTAL, ROLLOUT, EVAL_FREQ = 1500, 64, 250
FINAL = -(-TOTAL // ROLLOUT) * ROLLOUT
FLAGS = ["--eval-freq", str(EVAL_FREQ), "--eval-episodes", "1", "--checkpoint-freq", "300",
         "--no-progress-bar", "--verbose", "0"]
TIMEOUT_S = 120


def _env() -> dict[str, str]:
    return {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _start(tmp: Path) -> subprocess.Popen:
    hp = tmp / "hp.yml"
    hp.write_text(HP)
    return subprocess.Popen(
        [sys.executable, "train.py", "--env", "HuskyWalk-v0", "--hyperparams", str(hp),
         "--run-dir", str(tmp / "runs"), "--env-kwargs", "max_episode_steps=50", *FLAGS],
        cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _resume(run: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "train.py", "--resume", str(run),
                             "--no-progress-bar", "--verbose", "0"],
                            cwd=ROOT, env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _finish(proc: subprocess.Popen) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=TIMEOUT_S)
    return proc.returncode, out, err


def _wait_until(predicate, proc: subprocess.Popen) -> bool:
    """Poll until ``predicate()`` holds (True) or the process has exited (False)."""
    deadline = time.monotonic() + TIMEOUT_S
    while time.monotonic() < deadline:
        if predicate():
            return True
        if proc.poll() is not None:
            return predicate()
        time.sleep(0.01)
    raise TimeoutError("training made no progress")


def _commands(run: Path) -> int:
    """Sessions that got as far as training: each adds its command line to command.txt."""
    path = run / "command.txt"
    return len(path.read_text().splitlines()) if path.is_file() else 0


def _checkpoints(run: Path) -> set[str]:
    return {p.name for p in (run / "checkpoints").glob("rl_model_*_steps.zip")}


def _steps(model: Path) -> int:
    with zipfile.ZipFile(model) as archive:
        return int(json.loads(archive.read("data").decode())["num_timesteps"])


def _eval_steps(run: Path) -> list[int]:
    with np.load(run / "evaluations.npz") as data:
        return [int(t) for t in data["timesteps"]]


def _all_files_whole(run: Path, killed: bool = False) -> None:
    """Every zip and pickle of the run loads; temporary files only after a kill (the next
    resume removes them)."""
    if not killed:
        assert not [p for p in run.rglob("*") if p.name.endswith(".tmp")]
    for path in run.rglob("*.zip"):
        with zipfile.ZipFile(path) as archive:
            assert archive.testzip() is None, path
    for path in run.rglob("*.pkl"):
        with open(path, "rb") as f:
            pickle.load(f)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict:
    """An uninterrupted run: its files, and how long it trained after its folder appeared."""
    tmp = tmp_path_factory.mktemp("reference")
    run = tmp / "runs" / "ppo" / "HuskyWalk-v0_1"
    rc, out, err = _finish(_start(tmp))
    assert rc == 0, err
    seconds = (run / "model.zip").stat().st_mtime - (run / "args.yml").stat().st_mtime
    return {"run": run, "seconds": seconds,
            "config": (run / "config.yml").read_bytes(), "evals": _eval_steps(run)}


def _interrupt(proc: subprocess.Popen, run: Path, sig: int, trigger: str, rng: random.Random,
               seconds: float) -> bool:
    """Send ``sig`` at a random moment after ``trigger``: "folder" (the session has set up
    the run folder and starts training) or "checkpoint" (a checkpoint newer than those at the
    start of the session exists), within the time the rest of the run takes. False if the
    session finished first."""
    if trigger == "folder":
        sessions = _commands(run)
        ready = _wait_until(lambda: _commands(run) > sessions, proc)
        fraction = 0.6
    else:
        before = _checkpoints(run) if run.is_dir() else set()
        ready = _wait_until(lambda: run.is_dir() and bool(_checkpoints(run) - before), proc)
        fraction = 0.3
    if not ready:
        return False
    done = max((int(name.split("_")[2]) for name in _checkpoints(run)), default=0)
    time.sleep(rng.uniform(0.0, fraction) * seconds * (FINAL - done) / FINAL)
    if proc.poll() is not None or _finished(run):
        return False
    proc.send_signal(sig)
    return True


def _finished(run: Path) -> bool:
    return (run / "model.zip").is_file() and _steps(run / "model.zip") == FINAL


def _check_interrupted(proc: subprocess.Popen, run: Path, sig: int) -> bool:
    """Whether the signal stopped the session (not so if it came as the session ended)."""
    rc, out, err = _finish(proc)
    if sig == signal.SIGKILL:
        assert rc == -signal.SIGKILL
        return True
    if "run folder:" in out and _finished(run):
        return False  # the run had finished when the signal came
    assert rc == 130, (rc, out, err)
    assert (f"Continue with: train.py --resume {run}" in out
            or "interrupted before training started" in err), (out, err)
    return True


CASES = {
    # killed, then the resumed session killed too
    "sigkill-twice": [(signal.SIGKILL, "folder"), (signal.SIGKILL, "checkpoint")],
    "sigint": [(signal.SIGINT, "checkpoint")],
}
SLOW_CASES = {
    "sigint-early-then-sigint": [(signal.SIGINT, "folder"), (signal.SIGINT, "checkpoint")],
    "sigint-then-sigkill": [(signal.SIGINT, "checkpoint"), (signal.SIGKILL, "folder")],
    "four-interruptions": [(signal.SIGKILL, "checkpoint"), (signal.SIGINT, "folder"),
                           (signal.SIGKILL, "folder"), (signal.SIGINT, "checkpoint")],
}


@pytest.mark.parametrize("case", [
    *CASES, *(pytest.param(name, marks=pytest.mark.slow) for name in SLOW_CASES)])
def test_interrupted_runs_resume_to_what_an_uninterrupted_run_holds(case, reference,
                                                                   tmp_path) -> None:
    interruptions = {**CASES, **SLOW_CASES}[case]
    rng = random.Random(f"{case}-0")
    run = tmp_path / "runs" / "ppo" / "HuskyWalk-v0_1"
    proc = _start(tmp_path)
    config = args = None
    for i, (sig, trigger) in enumerate(interruptions):
        sent = _interrupt(proc, run, sig, trigger, rng, reference["seconds"])
        if config is None and (run / "args.yml").is_file():
            config, args = (run / "config.yml").read_bytes(), (run / "args.yml").read_bytes()
        if sent:
            sent = _check_interrupted(proc, run, sig)
        else:
            rc, _, err = _finish(proc)
            assert rc == 0, err
        assert sent or i > 0, "the first session finished before it was interrupted"
        _all_files_whole(run, killed=sent and sig == signal.SIGKILL)
        proc = _resume(run)
    rc, out, err = _finish(proc)
    assert rc == 0, (out, err)

    assert _steps(run / "model.zip") == FINAL
    assert config == reference["config"] == (run / "config.yml").read_bytes()
    assert (run / "args.yml").read_bytes() == args
    evals = _eval_steps(run)
    assert all(b > a for a, b in zip(evals, evals[1:])), evals
    assert evals == reference["evals"] == list(range(EVAL_FREQ, FINAL + 1, EVAL_FREQ))
    _all_files_whole(run)
