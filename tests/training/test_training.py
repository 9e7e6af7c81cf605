"""train.py and evaluate.py on tiny budgets: files, resuming, statistics, bad input."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401
from husky_gym import policies
from husky_gym.envs.kwargs import parse_env_kwargs
from husky_gym.evaluation import METRICS, EnvSpec, evaluate, write_report
from husky_gym.policies.agent import AgentPolicy
from husky_gym.training.driver import TrainArgs, train
from husky_gym.training.sb3 import find_checkpoint

ROOT = Path(__file__).resolve().parents[2]
TINY = """
HuskyWalk-v0:
  n_timesteps: 512
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 128
  batch_size: 64
  n_epochs: 2
  policy_kwargs: "dict(net_arch=[32, 32])"
HuskyNarrowPath-v0:
  n_timesteps: 400
  policy: 'MlpPolicy'
  learning_starts: 100
  buffer_size: 2000
  batch_size: 32
  policy_kwargs: "dict(net_arch=[32, 32])"
"""
RUN_FILES = ("model.zip", "vecnormalize.pkl", "best_model.zip", "best_vecnormalize.pkl",
             "evaluations.npz", "config.yml", "args.yml", "command.txt")


@pytest.fixture(scope="module")
def tiny_hyperparams(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("hp") / "tiny.yml"
    path.write_text(TINY)
    return path


def _args(tmp: Path, hp: Path, **kw) -> TrainArgs:
    base = dict(env="HuskyWalk-v0", algo="ppo", hyperparams=str(hp), run_dir=str(tmp),
                eval_freq=256, eval_episodes=1, checkpoint_freq=256, progress_bar=False,
                verbose=0)
    base.update(kw)
    return TrainArgs(**base)


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory, tiny_hyperparams) -> Path:
    return train(_args(tmp_path_factory.mktemp("runs"), tiny_hyperparams))


def test_ppo_run_folder_has_every_file(ppo_run: Path) -> None:
    for name in RUN_FILES:
        assert (ppo_run / name).is_file(), name
    assert list((ppo_run / "checkpoints").glob("rl_model_*_steps.zip"))
    assert list((ppo_run / "checkpoints").glob("rl_model_vecnormalize_*_steps.pkl"))
    assert any((ppo_run / "tb").rglob("events.out.tfevents.*"))


def test_resume_continues_the_step_count(ppo_run: Path, tiny_hyperparams: Path) -> None:
    from stable_baselines3 import PPO

    _, checkpoint, stats = find_checkpoint(ppo_run)
    steps_before = PPO.load(str(checkpoint)).num_timesteps
    assert stats is not None and steps_before >= 512
    run = train(TrainArgs(resume=str(ppo_run), timesteps=steps_before + 256,
                          progress_bar=False, verbose=0))
    assert run == ppo_run
    assert PPO.load(str(run / "model.zip")).num_timesteps >= steps_before + 256
    assert len((run / "command.txt").read_text().splitlines()) == 2


def test_a_run_recorded_without_a_backend_resumes_on_stable_baselines3(
        ppo_run: Path, tmp_path: Path) -> None:
    import shutil

    import yaml
    from stable_baselines3 import PPO

    run = tmp_path / "ppo" / ppo_run.name
    shutil.copytree(ppo_run, run)
    recorded = yaml.safe_load((run / "args.yml").read_text())
    recorded.pop("backend", None)  # runs from before SBX record none
    (run / "args.yml").write_text(yaml.safe_dump(recorded))
    steps = PPO.load(str(find_checkpoint(run)[1])).num_timesteps
    train(TrainArgs(resume=str(run), timesteps=steps + 128, progress_bar=False, verbose=0))
    assert PPO.load(str(run / "model.zip")).num_timesteps >= steps + 128
    with pytest.raises(ValueError, match="--backend is 'sbx' but the run's is 'sb3'"):
        train(TrainArgs(resume=str(run), backend="sbx", progress_bar=False, verbose=0))


def test_sac_trains_saves_and_loads(tmp_path, tiny_hyperparams: Path) -> None:
    run = train(_args(tmp_path, tiny_hyperparams, env="HuskyNarrowPath-v0", algo="sac"))
    env = gym.make("HuskyNarrowPath-v0")
    agent = policies.make(str(run), env)
    obs, info = env.reset(seed=0)
    assert env.action_space.contains(agent.act(obs, info))


def test_interrupt_saves_a_resumable_checkpoint(tmp_path, tiny_hyperparams, monkeypatch) -> None:
    from stable_baselines3 import PPO

    from husky_gym.training.callbacks import EnvSignalsCallback
    from husky_gym.training.driver import TrainingInterrupted

    real_on_step = EnvSignalsCallback._on_step

    def ctrl_c_at_200(self) -> bool:
        if self.model.num_timesteps == 200:
            os.kill(os.getpid(), signal.SIGINT)
        return real_on_step(self)

    monkeypatch.setattr(EnvSignalsCallback, "_on_step", ctrl_c_at_200)
    with pytest.raises(TrainingInterrupted) as stop:
        train(_args(tmp_path, tiny_hyperparams))
    monkeypatch.undo()
    run = stop.value.run
    _, checkpoint, stats = find_checkpoint(run)
    # saved at the end of the rollout the signal came in (128-step rollouts)
    assert checkpoint == stop.value.saved == run / "checkpoints" / "rl_model_256_steps.zip"
    assert PPO.load(str(checkpoint)).num_timesteps == 256 and stats is not None
    train(TrainArgs(resume=str(run), progress_bar=False, verbose=0))
    assert PPO.load(str(run / "model.zip")).num_timesteps == 512


def test_vecnormalize_statistics_shape_the_agent_input(ppo_run: Path) -> None:
    env = gym.make("HuskyWalk-v0")
    agent = AgentPolicy.load(ppo_run / "model.zip", env)
    assert agent.obs_mean is not None
    obs, info = env.reset(seed=0)
    expected = np.clip((obs - agent.obs_mean) / np.sqrt(agent.obs_var + agent.epsilon),
                       -agent.clip_obs, agent.clip_obs)
    np.testing.assert_allclose(agent.normalise(obs), expected)
    assert not np.allclose(agent.normalise(obs), obs)
    direct, _ = agent.model.predict(expected, deterministic=True)
    np.testing.assert_array_equal(agent.act(obs, info), direct)


def test_evaluate_writes_every_metric_finite(ppo_run: Path, tmp_path: Path) -> None:
    episodes = evaluate(["open-loop", "pid", str(ppo_run)], [EnvSpec("HuskyWalk-v0")],
                        seeds=[0, 1], workers=1, progress=False)
    assert len(episodes) == 6
    paths = write_report(episodes, tmp_path)
    summary = json.loads(paths["json"].read_text())["summary"]
    assert {row["policy"] for row in summary} == {"open-loop", "pid", str(ppo_run)}
    for row in summary:
        for metric in METRICS[1:]:
            value = row[metric]
            assert isinstance(value, float) and math.isfinite(value), (row["policy"], metric)
    assert "| pid |" in paths["markdown"].read_text()
    assert len(paths["csv"].read_text().splitlines()) == 7


def test_evaluate_command_writes_table_csv_json_and_plots(tmp_path: Path) -> None:
    out = tmp_path / "eval"
    subprocess.run([sys.executable, str(ROOT / "evaluate.py"), "--policies", "open-loop",
                    "pid", "--envs", "HuskyWalk-v0", "--episodes", "2", "--workers", "2",
                    "--out", str(out), "--no-progress-bar"], check=True, capture_output=True,
                   cwd=ROOT)
    for name in ("results.md", "results.csv", "results.json", "comparison.png", "traces.png"):
        assert (out / name).stat().st_size > 0, name


@pytest.mark.parametrize(("argv", "message"), [
    (["--policies", "rocket"], "unknown policy"),
    (["--envs", "NoSuchEnv-v0"], "unknown env id"),
    (["--env-kwargs", "frame_skip"], "name=value"),
    (["--env-kwargs", "action_mode=foo"], "action_mode"),
    (["--policies", "mpc+step", "--envs", "HuskyWalk-v1"],
     "policy mpc+step on HuskyWalk-v1: foot_placement='capture' steers a gait on the centre"),
])
def test_evaluate_bad_input(argv: list[str], message: str, tmp_path: Path) -> None:
    result = subprocess.run([sys.executable, str(ROOT / "evaluate.py"), *argv, "--out",
                             str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode != 0 and message in result.stderr


def test_agents_are_evaluated_with_their_training_env_kwargs(tmp_path, tiny_hyperparams) -> None:
    from husky_gym.evaluation import env_kwargs_for

    run = train(_args(tmp_path, tiny_hyperparams, timesteps=256,
                      env_kwargs={"base_thrust": "pid", "push_magnitude": (1.0, 2.0)}))
    spec = EnvSpec("HuskyWalk-v0", {"push_magnitude": (3.0, 4.0)})
    assert env_kwargs_for(str(run), spec) == {"base_thrust": "pid",
                                              "push_magnitude": (3.0, 4.0)}
    assert env_kwargs_for("pid", spec) == {"push_magnitude": (3.0, 4.0)}
    # A baseline brings what it needs of the env: mpc+step its stepping gait.
    beam = EnvSpec("HuskyNarrowPathPush-v2", {"push_scale": 1.5})
    assert env_kwargs_for("mpc+step", beam) == {"foot_placement": "capture", "push_scale": 1.5}
    episodes = evaluate([str(run)], [spec], seeds=[0], progress=False)
    assert episodes[0].steps > 0


def test_mismatched_and_corrupt_models_fail_clearly(ppo_run: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="observation space"):
        policies.make(str(ppo_run), gym.make("HuskyNarrowPath-v0"))
    with pytest.raises(ValueError, match="space has shape"):
        policies.make(str(ppo_run), gym.make("HuskyWalk-v0", action_mode="wrench"))
    corrupt = tmp_path / "broken.zip"
    corrupt.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="corrupt"):
        policies.make(str(corrupt), gym.make("HuskyWalk-v0"))
    with pytest.raises(ValueError, match="run folder or a model"):
        find_checkpoint(tmp_path / "missing")


def test_bad_training_input(tmp_path: Path, tiny_hyperparams: Path) -> None:
    with pytest.raises(ValueError, match="algo"):
        train(_args(tmp_path, tiny_hyperparams, algo="dqn"))
    with pytest.raises(ValueError, match="unknown env id"):
        train(_args(tmp_path, tiny_hyperparams, env="NoSuchEnv-v0"))
    with pytest.raises(ValueError, match="no entry"):
        train(_args(tmp_path, tiny_hyperparams, env="HuskyNarrowPathPush-v0"))
    with pytest.raises(ValueError, match="beam_width"):
        train(_args(tmp_path, tiny_hyperparams, env_kwargs={"beam_width": -1.0}))
    with pytest.raises(ValueError, match="threads"):
        train(_args(tmp_path, tiny_hyperparams, threads=0))
    with pytest.raises(ValueError, match="name=value"):
        parse_env_kwargs(["frame_skip"])
    assert parse_env_kwargs(["frame_skip=4", "action_mode=wrench", "push_magnitude=(1, 2)"]) \
        == {"frame_skip": 4, "action_mode": "wrench", "push_magnitude": (1, 2)}
    result = subprocess.run([sys.executable, str(ROOT / "train.py"), "--algo", "dqn"],
                            capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 2 and "dqn" in result.stderr


def test_default_hyperparameter_files_cover_every_id() -> None:
    from husky_gym.envs import ENV_IDS
    from husky_gym.training import hyperparams

    for algo in hyperparams.BACKEND_ALGOS["sb3"]:  # SBX's files: tests/training/test_sbx.py
        for env_id in ENV_IDS:
            assert hyperparams.load(algo, env_id).n_timesteps > 0
