"""Resuming a run: what it restores, where it continues from, its evaluation history and best
model, and the input it refuses (with nothing written to the run folder)."""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

import husky_gym  # noqa: F401
from husky_gym.training.driver import TrainArgs, main, parse_args, train
from husky_gym.training.sb3 import find_checkpoint

ROOT = Path(__file__).resolve().parents[2]
# 64-step rollouts; evaluations and checkpoints every 128 steps; 50-step episodes.
TINY = """
HuskyWalk-v0:
  n_timesteps: 512
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 64
  batch_size: 32
  n_epochs: 1
  policy_kwargs: "dict(net_arch=[16, 16])"
"""
ENV_KWARGS = {"max_episode_steps": 50}


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _start(tmp: Path, hp: Path, **kw) -> TrainArgs:
    base = dict(env="HuskyWalk-v0", algo="ppo", hyperparams=str(hp), run_dir=str(tmp / "runs"),
                eval_freq=128, eval_episodes=1, checkpoint_freq=128,
                env_kwargs=dict(ENV_KWARGS), progress_bar=False, verbose=0)
    base.update(kw)
    return TrainArgs(**base)


def _resume(run: Path, **kw) -> TrainArgs:
    return TrainArgs(resume=str(run), progress_bar=False, verbose=0, **kw)


def _steps(model: Path) -> int:
    with zipfile.ZipFile(model) as archive:
        return int(yaml.safe_load(archive.read("data").decode())["num_timesteps"])


def _evaluations(run: Path) -> dict[str, np.ndarray]:
    with np.load(run / "evaluations.npz") as data:
        return {k: data[k] for k in data.files}


def _snapshot(run: Path) -> dict[str, str]:
    """Every file of the run with a hash of its bytes."""
    return {str(p.relative_to(run)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(run.rglob("*")) if p.is_file()}


def _interrupt_at(monkeypatch, steps: int) -> None:
    """Ctrl-C (SIGINT to this process) once training passes ``steps``."""
    from husky_gym.training.callbacks import EnvSignalsCallback

    real = EnvSignalsCallback._on_step
    sent: list[bool] = []

    def on_step(self) -> bool:
        if not sent and self.model.num_timesteps >= steps:
            sent.append(True)
            os.kill(os.getpid(), signal.SIGINT)
        return real(self)

    monkeypatch.setattr(EnvSignalsCallback, "_on_step", on_step)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    return _write(tmp_path_factory.mktemp("hp") / "tiny.yml", TINY)


@pytest.fixture(scope="module")
def done_run(tmp_path_factory, tiny: Path) -> Path:
    """A finished 512-step run (read-only: tests that change a run copy it)."""
    return train(_start(tmp_path_factory.mktemp("done"), tiny))


@pytest.fixture
def run_copy(done_run: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "runs" / "ppo" / done_run.name
    shutil.copytree(done_run, copy)
    return copy


# ------------------------------------------------------------------ 1: the run as recorded


def test_resume_command_restores_the_run_as_recorded(tmp_path, monkeypatch) -> None:
    hp = _write(tmp_path / "custom.yml", TINY.replace("n_timesteps: 512", "n_timesteps: 384"))
    kwargs = {**ENV_KWARGS, "base_thrust": "pid", "residual_scale": (0.01, 0.01, 0.01)}
    _interrupt_at(monkeypatch, 150)
    with contextlib.suppress(KeyboardInterrupt):  # the run saved at the interrupt
        train(_start(tmp_path, hp, seed=3, env_kwargs=kwargs))
    monkeypatch.undo()
    (run,) = (tmp_path / "runs" / "ppo").iterdir()
    config, args = (run / "config.yml").read_bytes(), (run / "args.yml").read_bytes()
    hp.unlink()  # the run's config.yml holds the file's contents
    # the command Ctrl-C prints
    result = subprocess.run([sys.executable, "train.py", "--resume", str(run),
                             "--no-progress-bar", "--verbose", "0"], cwd=ROOT,
                            capture_output=True, text=True, timeout=90)
    assert result.returncode == 0, result.stderr
    assert _steps(run / "model.zip") == 384
    assert (run / "config.yml").read_bytes() == config
    assert (run / "args.yml").read_bytes() == args
    recorded = yaml.safe_load(config)
    assert recorded["env_kwargs"] == {**ENV_KWARGS, "base_thrust": "pid",
                                      "residual_scale": [0.01, 0.01, 0.01]}
    assert recorded["n_timesteps"] == 384 and recorded["algo_kwargs"]["n_steps"] == 64
    assert list(_evaluations(run)["timesteps"]) == [128, 256, 384]


@pytest.mark.parametrize(("given", "flag", "runs", "value"), [
    ({"env": "HuskyNarrowPath-v0"}, "--env", "'HuskyWalk-v0'", "'HuskyNarrowPath-v0'"),
    ({"algo": "sac"}, "--algo", "'ppo'", "'sac'"),
    ({"seed": 7}, "--seed", "0", "7"),
    ({"n_envs": 2}, "--n-envs", "1", "2"),
    ({"eval_freq": 100}, "--eval-freq", "128", "100"),
    ({"eval_episodes": 3}, "--eval-episodes", "1", "3"),
    ({"checkpoint_freq": 64}, "--checkpoint-freq", "128", "64"),
    ({"env_kwargs": {"max_episode_steps": 60}}, "--env-kwargs max_episode_steps", "50", "60"),
    ({"env_kwargs": {"base_thrust": "pid"}}, "--env-kwargs base_thrust", "without base_thrust",
     "'pid'"),
    ({"run_dir": "elsewhere"}, "--run-dir", "", "'elsewhere'"),
    ({"hyperparams": "LR"}, "--hyperparams", "learning_rate", "0.001"),
    ({"hyperparams": "ENV"}, "--hyperparams", "env_kwargs base_thrust", "'<unset>'"),
    ({"timesteps": 448}, "--timesteps 448", "total of 512", "448"),
    ({"timesteps": 100}, "--timesteps 100", "512 steps the run has already trained", "100"),
])
def test_resume_flags_that_contradict_the_run_are_errors(run_copy, tmp_path, given, flag, runs,
                                                         value) -> None:
    if given.get("hyperparams") == "LR":
        given = {"hyperparams": str(_write(tmp_path / "lr.yml",
                                           TINY + "  learning_rate: 0.001\n"))}
    if given.get("hyperparams") == "ENV":  # an env kwarg of the file the run did not have
        given = {"hyperparams": str(_write(tmp_path / "env.yml",
                                           TINY + "  env_kwargs: {base_thrust: pid}\n"))}
    if given.get("timesteps") == 448:  # a run stopped at 256 of its 512 steps
        for p in [run_copy / "model.zip", *run_copy.glob("checkpoints/*_384_*"),
                  *run_copy.glob("checkpoints/*_512_*")]:
            p.unlink()
    before = _snapshot(run_copy)
    with pytest.raises(ValueError) as err:
        train(_resume(run_copy, **given))
    message = str(err.value)
    assert flag in message and runs in message and value in message, message
    assert _snapshot(run_copy) == before


def test_resume_accepts_the_run_own_values_and_run_independent_flags(run_copy, tiny) -> None:
    before = _snapshot(run_copy)
    same = dict(env="HuskyWalk-v0", algo="ppo", seed=0, n_envs=1, eval_freq=128,
                eval_episodes=1, checkpoint_freq=128, env_kwargs=dict(ENV_KWARGS),
                hyperparams=str(tiny), run_dir=str(run_copy.parent.parent), timesteps=512)
    train(_resume(run_copy, device="cpu", threads=2, **same))
    assert _snapshot(run_copy) == before  # nothing left to train, nothing written


def test_timesteps_extends_the_run_and_says_so(run_copy, capsys) -> None:
    config = (run_copy / "config.yml").read_text()
    args = (run_copy / "args.yml").read_bytes()
    train(_resume(run_copy, timesteps=640))
    assert _steps(run_copy / "model.zip") == 640
    assert (run_copy / "config.yml").read_text() == config.replace("n_timesteps: 512",
                                                                   "n_timesteps: 640")
    assert (run_copy / "args.yml").read_bytes() == args
    assert "from 512 to 640 steps" in capsys.readouterr().out
    assert list(_evaluations(run_copy)["timesteps"]) == [128, 256, 384, 512, 640]
    assert len((run_copy / "command.txt").read_text().splitlines()) == 2


# ------------------------------------------------------------------ 2: the newest state


def test_resume_continues_from_model_zip_when_it_is_newer(run_copy) -> None:
    # A run whose model.zip is newer than its last checkpoint: its statistics are those
    # beside model.zip.
    ckpts = run_copy / "checkpoints"
    (ckpts / "rl_model_512_steps.zip").unlink()
    (ckpts / "rl_model_vecnormalize_512_steps.pkl").unlink()
    assert find_checkpoint(run_copy) == (run_copy, run_copy / "model.zip",
                                         run_copy / "vecnormalize.pkl")
    train(_resume(run_copy, timesteps=640))
    assert not (ckpts / "rl_model_512_steps.zip").exists()  # 384..512 not trained again
    assert _steps(run_copy / "model.zip") == 640
    # a second resume continues from the newest state again
    assert find_checkpoint(run_copy)[1] == ckpts / "rl_model_640_steps.zip"
    train(_resume(run_copy, timesteps=768))
    timesteps = list(_evaluations(run_copy)["timesteps"])
    assert timesteps == [128, 256, 384, 512, 640, 768]
    assert _steps(run_copy / "model.zip") == 768


def test_resume_from_an_older_checkpoint_than_the_newest_is_an_error(run_copy) -> None:
    before = _snapshot(run_copy)
    with pytest.raises(ValueError, match="newer state.*512 steps against 256"):
        train(_resume(run_copy / "checkpoints" / "rl_model_256_steps.zip"))
    assert _snapshot(run_copy) == before


# ------------------------------------------------------------------ 3: history and best model


def test_resume_keeps_the_evaluation_history_and_the_best_model(tmp_path, tiny) -> None:
    run = train(_start(tmp_path, tiny, timesteps=256))
    history = _evaluations(run)
    assert list(history["timesteps"]) == [128, 256]
    # An outstanding first evaluation, and one after the resumed step (as a killed session
    # leaves it): that step is trained again, so its entry goes.
    results = history["results"].copy()
    results[0] = 1e6
    np.savez(run / "evaluations.npz", timesteps=[128, 256, 384],
             results=np.vstack([results, [[1e9]]]),
             ep_lengths=np.vstack([history["ep_lengths"], [[50]]]))
    best = (run / "best_model.zip").read_bytes()
    best_stats = (run / "best_vecnormalize.pkl").read_bytes()
    train(_resume(run, timesteps=512))
    after = _evaluations(run)
    assert list(after["timesteps"]) == [128, 256, 384, 512]
    assert after["results"][0, 0] == 1e6 and after["results"][2, 0] < 1e9
    assert (run / "best_model.zip").read_bytes() == best  # nothing beat the best of the run
    assert (run / "best_vecnormalize.pkl").read_bytes() == best_stats


# ------------------------------------------------------------------ 4: bad input, Ctrl-C


@pytest.mark.parametrize("argv", [["--timesteps", "0"], ["--timesteps", "-5"],
                                  ["--n-envs", "0"], ["--eval-freq", "0"],
                                  ["--eval-episodes", "0"], ["--checkpoint-freq", "-1"],
                                  ["--threads", "0"], ["--seed", "-1"]])
def test_count_flags_must_be_positive(argv, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        parse_args(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {argv[0]}: must be an integer >=" in err and argv[1] in err


@pytest.mark.parametrize(("kw", "message"), [
    ({"timesteps": 0}, "--timesteps must be an integer >= 1, got 0"),
    ({"timesteps": -5}, "--timesteps must be an integer >= 1, got -5"),
    ({"n_envs": 0}, "--n-envs must be an integer >= 1"),
    ({"eval_freq": 0}, "--eval-freq must be an integer >= 1"),
    ({"eval_episodes": -1}, "--eval-episodes must be an integer >= 1"),
    ({"checkpoint_freq": 0}, "--checkpoint-freq must be an integer >= 1"),
])
def test_count_arguments_must_be_positive(tmp_path, tiny, kw, message) -> None:
    with pytest.raises(ValueError, match=message):
        train(_start(tmp_path, tiny, **kw))
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(("edit", "message"), [
    (("learning_rate", "learning_rat"), "unknown hyperparameter 'learning_rat' (did you mean "
                                        "'learning_rate'?); PPO's constructor accepts"),
    (("net_arch=[16, 16]", "net_arch=[16, 16], log_std_int=-2"),
     "unknown hyperparameter policy_kwargs key 'log_std_int' (did you mean 'log_std_init'?)"),
    (("normalize: true", 'normalize: "dict(norm_obs=True, norm_rewrd=False)"'),
     "unknown hyperparameter normalize key 'norm_rewrd' (did you mean 'norm_reward'?); "
     "VecNormalize accepts"),
    (("n_epochs: 1", "n_epochs: [1"), "is not valid YAML"),
    (("n_timesteps: 512", "n_timesteps: 0"), "n_timesteps must be an integer >= 1, got 0"),
    (("n_epochs: 1", "n_epochs: 1\n  seed: 3"), "seed is set by --seed"),
    (("policy: 'MlpPolicy'", "policy: 'MlpPolcy'"), "policy must be one of"),
])
def test_hyperparameter_typos_fail_before_a_run_folder(tmp_path, edit, message) -> None:
    hp = _write(tmp_path / "typo.yml", (TINY + "  learning_rate: 0.0003\n").replace(*edit))
    with pytest.raises(ValueError) as err:
        train(_start(tmp_path, hp))
    assert message in str(err.value) and str(hp) in str(err.value), str(err.value)
    assert not (tmp_path / "runs").exists()


def _place_as_newest(run: Path, model) -> Path:
    """Save ``model`` as the run's newest checkpoint, with the run's statistics beside it."""
    ckpts = run / "checkpoints"
    target = ckpts / "rl_model_100000_steps.zip"
    if isinstance(model, bytes):
        target.write_bytes(model)
    else:
        model.num_timesteps = 100_000
        model.save(str(target))
    shutil.copy(ckpts / "rl_model_vecnormalize_512_steps.pkl",
                ckpts / "rl_model_vecnormalize_100000_steps.pkl")
    return target


def test_resume_refuses_garbage_other_algorithms_and_other_spaces(run_copy) -> None:
    import gymnasium as gym
    from stable_baselines3 import PPO, SAC

    cases = [
        (b"not a zip at all", "is not a stable-baselines3 model zip"),
        (SAC("MlpPolicy", gym.make("HuskyWalk-v0", **ENV_KWARGS), buffer_size=10,
             learning_starts=0),
         "is not a PPO model: its policy is stable_baselines3.sac.policies.SACPolicy"),
        (PPO("MlpPolicy", gym.make("HuskyWalk-v0", action_mode="wrench"), n_steps=64),
         "does not fit HuskyWalk-v0: observation space Box(..., ..., (48,), float64) of the "
         "model vs Box(..., ..., (60,), float64) of the env"),
    ]
    for model, message in cases:
        target = _place_as_newest(run_copy, model)
        before = _snapshot(run_copy)
        for resume in (run_copy, target):
            with pytest.raises(ValueError) as err:
                train(_resume(resume))
            assert message in str(err.value) and str(target) in str(err.value), str(err.value)
            assert _snapshot(run_copy) == before


def test_ctrl_c_saves_at_a_rollout_boundary_and_exits_130(tmp_path, tiny, monkeypatch,
                                                          capsys) -> None:
    _interrupt_at(monkeypatch, 100)
    argv = ["--env", "HuskyWalk-v0", "--hyperparams", str(tiny), "--run-dir",
            str(tmp_path / "runs"), "--eval-freq", "128", "--eval-episodes", "1",
            "--checkpoint-freq", "128", "--env-kwargs", "max_episode_steps=50",
            "--no-progress-bar", "--verbose", "0"]
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 130
    run = tmp_path / "runs" / "ppo" / "HuskyWalk-v0_1"
    out = capsys.readouterr().out
    assert f"Continue with: train.py --resume {run}\n" in out
    assert _steps(run / "model.zip") == 128  # the rollout the signal came in, completed
    assert (run / "checkpoints" / "rl_model_128_steps.zip").is_file()


def test_a_failing_save_leaves_the_previous_files_whole(run_copy, monkeypatch) -> None:
    import torch

    real_save = torch.save

    def failing_save(obj, f, *args, **kwargs):
        f.write(b"half a tensor")
        raise OSError("disk full")

    before = {name: (run_copy / name).read_bytes()
              for name in ("model.zip", "vecnormalize.pkl", "best_model.zip")}
    monkeypatch.setattr(torch, "save", failing_save)
    with pytest.raises(OSError, match="disk full"):
        train(_resume(run_copy, timesteps=640))
    monkeypatch.setattr(torch, "save", real_save)
    for name, content in before.items():
        assert (run_copy / name).read_bytes() == content, name
    for zip_path in run_copy.rglob("*.zip"):
        with zipfile.ZipFile(zip_path) as archive:
            assert archive.testzip() is None, zip_path
    assert not [p for p in run_copy.rglob("*") if p.name.endswith(".tmp")]


@pytest.mark.parametrize("record", ["args.yml", "config.yml"])
def test_an_empty_record_is_refused(run_copy, record) -> None:
    (run_copy / record).write_text("")
    with pytest.raises(ValueError, match=f"{record} is empty"):
        train(_resume(run_copy))


def test_the_run_records_the_command_line_as_given(done_run) -> None:
    """args.yml holds the flags as given (None: not given); the resolved values are in
    config.yml, so a resume tells the run's own kwargs from the file's."""
    recorded = yaml.safe_load((done_run / "args.yml").read_text())
    assert recorded["env_kwargs"] == ENV_KWARGS and recorded["timesteps"] is None
    assert yaml.safe_load((done_run / "config.yml").read_text())["n_timesteps"] == 512
