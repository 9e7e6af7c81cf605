"""SBX (JAX) backend: the residual options on SAC, TQC and CrossQ, and train.py/evaluate.py with
``--backend sbx``. Skipped where the jax extra is not installed."""

from __future__ import annotations

import inspect
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("sbx")

import husky_gym  # noqa: E402,F401
from husky_gym.policies.agent import AgentPolicy  # noqa: E402
from husky_gym.training import hyperparams as hp  # noqa: E402
from husky_gym.training.driver import TrainArgs, train  # noqa: E402
from husky_gym.training.residual_sbx import SBX_CLASSES  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TINY = """
HuskyNarrowPath-v0:
  n_timesteps: 300
  policy: 'MlpPolicy'
  n_envs: 4
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_starts: 0
  buffer_size: 2000
  batch_size: 32
  residual_l2: 10.0
  mean_init_gain: 0.01
  policy_kwargs: "dict(log_std_init=-4, net_arch=[16, 16])"
"""


def _model(algo: str, **kwargs):
    return SBX_CLASSES[algo]("MlpPolicy", "Pendulum-v1", seed=0, learning_starts=0,
                             batch_size=32, buffer_size=1000, verbose=0,
                             policy_kwargs=dict(net_arch=[16, 16],
                                                **kwargs.pop("policy_kwargs", {})),
                             **kwargs)


def _heads(model) -> tuple[dict, dict]:
    params = model.policy.actor_state.params
    params = params.get("params", params)
    dense = sorted((k for k in params if k.startswith("Dense_")), key=lambda k: int(k[6:]))
    return params[dense[-2]], params[dense[-1]]


@pytest.mark.parametrize("algo", sorted(SBX_CLASSES))
def test_signature_lists_the_algorithms_keywords_and_the_new_ones(algo: str) -> None:
    names = inspect.signature(SBX_CLASSES[algo].__init__).parameters
    for name in ("learning_rate", "gamma", "policy_delay", "mean_init_gain", "residual_l2"):
        assert name in names


@pytest.mark.parametrize("algo", sorted(SBX_CLASSES))
def test_initialisation_starts_at_the_base_controller_with_small_noise(algo: str) -> None:
    plain = _model(algo)
    small = _model(algo, mean_init_gain=0.01, policy_kwargs=dict(log_std_init=-4.0))
    (mean_p, _), (mean_s, log_std_s) = _heads(plain), _heads(small)
    np.testing.assert_allclose(np.asarray(mean_s["kernel"]),
                               0.01 * np.asarray(mean_p["kernel"]), rtol=1e-6)
    assert not np.any(np.asarray(mean_s["bias"]))
    assert np.all(np.asarray(log_std_s["bias"]) == -4.0)
    obs = np.random.default_rng(0).normal(size=(64, 3)).astype(np.float32)
    deterministic = np.abs(small.predict(obs, deterministic=True)[0])
    sampled = np.abs(small.predict(obs, deterministic=False)[0])
    plain_sampled = np.abs(plain.predict(obs, deterministic=False)[0])
    plain_deterministic = np.abs(plain.predict(obs, deterministic=True)[0])
    assert deterministic.max() < 0.05 * max(plain_deterministic.max(), 1e-3) + 1e-4
    assert sampled.mean() < 0.1 * plain_sampled.mean()


def test_residual_cost_keeps_actions_small() -> None:
    # The cost enters every algorithm's actor step the same way (_actor_step); SAC's is checked.
    free = _model("sac", mean_init_gain=0.01)
    held = _model("sac", mean_init_gain=0.01, residual_l2=100.0)
    for m in (free, held):
        m.learn(600)
    obs = np.random.default_rng(0).normal(size=(64, 3)).astype(np.float32)
    size = [np.abs(m.predict(obs, deterministic=True)[0]).mean() for m in (free, held)]
    assert size[1] < 0.5 * size[0], size


def test_crossq_trains_with_the_options() -> None:
    model = _model("crossq", mean_init_gain=0.01, residual_l2=10.0)
    before = np.asarray(_heads(model)[0]["kernel"]).copy()
    model.learn(150)
    assert model._n_updates > 0
    assert not np.array_equal(before, np.asarray(_heads(model)[0]["kernel"]))


@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf"), True, "1"])
@pytest.mark.parametrize("name", ["residual_l2", "mean_init_gain"])
def test_bad_options_are_named(name: str, value) -> None:
    with pytest.raises(ValueError, match=name):
        _model("sac", **{name: value})


def test_saved_model_loads_with_its_options_and_acts_the_same(tmp_path: Path) -> None:
    model = _model("sac", residual_l2=3.0, mean_init_gain=0.01)
    model.learn(100)
    model.save(tmp_path / "m.zip")
    loaded = SBX_CLASSES["sac"].load(tmp_path / "m.zip")
    assert loaded.residual_l2 == 3.0 and loaded.mean_init_gain == 0.01
    obs = np.random.default_rng(1).normal(size=(8, 3)).astype(np.float32)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0],
                                  model.predict(obs, deterministic=True)[0])
    loaded.set_env(model.get_env())
    loaded.learn(50, reset_num_timesteps=False)  # the loaded model trains on


def test_sbx_hyperparameter_files_cover_every_id_and_check_keys(tmp_path: Path) -> None:
    from husky_gym.envs import ENV_IDS

    for algo in hp.BACKEND_ALGOS["sbx"]:
        for env_id in ENV_IDS:
            assert hp.load(algo, env_id, backend="sbx").n_timesteps > 0
    bad = tmp_path / "bad.yml"
    bad.write_text(TINY.replace("residual_l2", "residual_l3"))
    with pytest.raises(ValueError, match="residual_l3.*did you mean 'residual_l2'"):
        hp.load("tqc", "HuskyNarrowPath-v0", bad, backend="sbx")


@pytest.fixture(scope="module")
def tqc_run(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sbx")
    path = folder / "tiny.yml"
    path.write_text(TINY)
    args = TrainArgs(env="HuskyNarrowPath-v0", algo="tqc", hyperparams=str(path),
                     run_dir=str(folder / "runs"), eval_freq=200, eval_episodes=2,
                     checkpoint_freq=200, progress_bar=False, verbose=0)
    return train(args)


def test_tqc_trains_on_sbx_by_default_into_its_own_folder(tqc_run: Path) -> None:
    assert tqc_run.parent.name == "sbx-tqc"
    recorded = yaml.safe_load((tqc_run / "args.yml").read_text())
    assert recorded["algo"] == "tqc" and recorded["backend"] == "sbx"
    for name in ("model.zip", "vecnormalize.pkl", "best_model.zip", "evaluations.npz"):
        assert (tqc_run / name).is_file(), name


def test_sbx_run_resumes_and_extends(tqc_run: Path, tmp_path: Path) -> None:
    import shutil

    run = tmp_path / "sbx-tqc" / tqc_run.name
    shutil.copytree(tqc_run, run)
    args = TrainArgs(resume=str(run), timesteps=500, progress_bar=False, verbose=0)
    train(args)
    from husky_gym import runs

    assert runs.num_timesteps(run / "model.zip") >= 500
    with pytest.raises(ValueError, match="--backend is 'sb3' but the run's is 'sbx'"):
        train(TrainArgs(resume=str(run), backend="sb3", progress_bar=False, verbose=0))


def test_evaluate_loads_an_sbx_run(tqc_run: Path) -> None:
    import gymnasium as gym

    env = gym.make("HuskyNarrowPath-v0")
    policy = AgentPolicy.load(tqc_run, env)
    obs, info = env.reset(seed=0)
    action = policy.act(obs, info)
    assert action.shape == env.action_space.shape and np.all(np.isfinite(action))
    env.close()


@pytest.mark.parametrize("argv, message", [
    (["--algo", "tqc", "--backend", "sb3"], "backend sb3 does not train tqc"),
    (["--algo", "ppo", "--backend", "sbx"], "backend sbx does not train ppo"),
])
def test_algorithms_a_backend_does_not_train_are_errors(argv: list[str], message: str) -> None:
    result = subprocess.run([sys.executable, str(ROOT / "train.py"), *argv],
                            capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 1 and message in result.stderr, result.stderr


def test_ctrl_c_of_an_sbx_run_saves_and_the_resume_finishes_it(tqc_run: Path, tmp_path: Path,
                                                               monkeypatch, capsys) -> None:
    """SIGINT while SBX trains: the driver stops at the next rollout boundary, saves that
    state and raises TrainingInterrupted; a resume continues from it to the total."""
    import os
    import shutil
    import signal

    from husky_gym import runs
    from husky_gym.training.callbacks import EnvSignalsCallback
    from husky_gym.training.driver import TrainingInterrupted

    run = tmp_path / "sbx-tqc" / tqc_run.name
    shutil.copytree(tqc_run, run)
    start = runs.num_timesteps(run / "model.zip")
    real, sent = EnvSignalsCallback._on_step, []

    def on_step(self) -> bool:
        if not sent and self.model.num_timesteps >= start + 50:
            sent.append(self.model.num_timesteps)
            os.kill(os.getpid(), signal.SIGINT)
        return real(self)

    monkeypatch.setattr(EnvSignalsCallback, "_on_step", on_step)
    total = start + 400
    with pytest.raises(TrainingInterrupted) as stopped:
        train(TrainArgs(resume=str(run), timesteps=total, progress_bar=False, verbose=0))
    assert sent and sent[0] <= stopped.value.num_timesteps < total
    assert stopped.value.saved is not None and stopped.value.saved.is_file()
    assert runs.num_timesteps(run / "model.zip") == stopped.value.num_timesteps
    assert f"Continue with: train.py --resume {run}" in capsys.readouterr().out
    monkeypatch.setattr(EnvSignalsCallback, "_on_step", real)
    train(TrainArgs(resume=str(run), progress_bar=False, verbose=0))
    assert runs.num_timesteps(run / "model.zip") >= total
