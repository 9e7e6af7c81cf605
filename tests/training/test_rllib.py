"""The RLlib backend (``train.py --backend rllib``): the NEXT_STEP view of the native vector env,
the hyperparameter mapping, the exported actor against RLlib's own action, and a run on a local
Ray cluster with two EnvRunners, one of them killed mid-run, evaluated by evaluate.py.

The tests that need Ray skip where it is not installed (the ``ray`` extra; ``make test-ray``
runs them in a venv of their own).
"""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import threading
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import husky_gym  # noqa: F401  (registers the ids)
from husky_gym.training import hyperparams as hp
from husky_gym.training import rllib as rb
from husky_gym.training.driver import TrainArgs, main, train

ENV = "HuskyNarrowPath-v0"
needs_ray = pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                               reason='Ray RLlib is not installed (pip install "husky-gym[ray]")')

# A tiny recipe: updates of 2 robots x 128 steps, one epoch, a small network.
TINY = {ENV: {"n_timesteps": 1024, "policy": "MlpPolicy", "n_envs": 2, "normalize": True,
              "n_steps": 128, "batch_size": 128, "n_epochs": 1,
              "learning_rate": 1e-4,
              "policy_kwargs": "dict(log_std_init=-2.5, net_arch=dict(pi=[32, 32], "
                               "vf=[32, 32]))",
              "env_kwargs": {"base_thrust": "pid"}}}


# ------------------------------------------------------------------ without Ray


def _native(n: int, steps: int) -> gym.vector.VectorEnv:
    return gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point",
                        max_episode_steps=steps)


def test_next_step_view_ends_episodes_as_rllib_expects() -> None:
    """An episode's last step returns its last observation; the step after it returns the
    robot's state after a fresh reset, with reward 0 and no flags; the next episode then runs
    its full length (the extra reset restarted the time limit)."""
    env, ref = rb.NextStepAutoreset(_native(2, 4)), _native(2, 4)
    obs, info = env.reset(seed=3)
    ref_obs, _ = ref.reset(seed=3)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    np.testing.assert_array_equal(obs, ref_obs)
    assert set(info) == {"failure", "_failure", "x_position", "_x_position"}
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    flags = []
    for t in range(1, 11):
        obs, reward, terminated, truncated, info = env.step(zero)
        ref_obs, ref_reward, _, ref_truncated, ref_info = ref.step(zero)
        flags.append(bool(truncated.all()))
        if t <= 4:  # the first episode, step for step the native env's
            np.testing.assert_array_equal(reward, ref_reward)
            expected = (np.stack(ref_info["final_obs"]) if ref_truncated.any() else ref_obs)
            np.testing.assert_array_equal(obs, expected)
        if t == 5:  # the reset step of NEXT_STEP autoreset
            assert not truncated.any() and not terminated.any()
            np.testing.assert_array_equal(reward, 0.0)
            assert all(f is None for f in info["failure"])
            assert np.isfinite(obs).all()
    # episodes of 4 steps, each followed by one reset step: ends at steps 4 and 9
    assert [t for t, f in enumerate(flags, 1) if f] == [4, 9]
    env.close()
    ref.close()


def test_next_step_view_refuses_a_next_step_env() -> None:
    sync = gym.make_vec(ENV, num_envs=1, vectorization_mode="sync")
    with pytest.raises(ValueError, match="SAME_STEP"):
        rb.NextStepAutoreset(sync)
    sync.close()


def test_the_ppo_entry_maps_to_rllib_settings() -> None:
    params = hp.load("ppo", "HuskyNarrowPathPush-v2")
    s = rb.rllib_settings(params, robots=16, where="test")
    assert s["train_batch_size_per_learner"] == 128 * 16  # n_steps of every robot
    assert (s["minibatch_size"], s["num_epochs"], s["lr"]) == (128, 10, 1e-4)
    assert (s["gamma"], s["lambda_"], s["clip_param"], s["grad_clip"]) == (0.99, 0.95, 0.2, 0.5)
    assert (s["entropy_coeff"], s["vf_loss_coeff"], s["use_kl_loss"]) == (0.0, 0.5, False)
    assert s["fcnet_hiddens"] == [128, 128] and s["free_log_std"] and s["log_std_init"] == -2.5
    assert s["observation_filter"] and s["clip_obs"] == 10.0 and s["vf_clip_param"] == np.inf


def test_unmapped_hyperparameters_are_refused() -> None:
    params = hp.load("ppo", ENV)
    params.algo_kwargs["target_kl"] = 0.02
    with pytest.raises(ValueError, match="target_kl"):
        rb.rllib_settings(params, robots=2, where="test")
    params = hp.load("ppo", ENV)
    params.policy_kwargs["net_arch"] = {"pi": [64], "vf": [128]}
    with pytest.raises(ValueError, match="differ"):
        rb.rllib_settings(params, robots=2, where="test")


def test_rllib_flags_need_the_rllib_backend(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--num-env-runners", "2", "--env", ENV])
    assert "--backend rllib only" in str(exit_info.value)
    with pytest.raises(SystemExit) as exit_info:
        main(["--backend", "rllib", "--n-envs", "4"])
    assert "--envs-per-runner" in str(exit_info.value)
    with pytest.raises(SystemExit) as exit_info:
        main(["--backend", "rllib", "--algo", "sac"])
    assert "backend rllib trains ['ppo'], not sac" in str(exit_info.value)


# ------------------------------------------------------------------ with Ray


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray (2 CPUs) for the module's tests; train() joins it and leaves it up."""
    ray = pytest.importorskip("ray")
    import logging

    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING)
    yield ray
    ray.shutdown()


@pytest.fixture
def tiny_hyperparams(tmp_path: Path) -> Path:
    path = tmp_path / "ppo.yml"
    path.write_text(yaml.safe_dump(TINY))
    return path


@needs_ray
def test_the_exported_actor_is_rllibs_deterministic_action(local_ray, tmp_path: Path,
                                                           tiny_hyperparams: Path) -> None:
    import torch
    from ray.rllib.utils.filter import MeanStdFilter, RunningStat
    from ray.rllib.utils.spaces.space_utils import unsquash_action

    args = rb.RLlibBackend().layout(TrainArgs(env=ENV, backend="rllib",
                                              hyperparams=str(tiny_hyperparams), seed=0,
                                              num_env_runners=1, envs_per_runner=2), 2)
    params = hp.load("ppo", ENV, tiny_hyperparams)
    settings = rb.rllib_settings(params, robots=2, where="test")
    rb.register_env_creator(ENV)
    algo = rb.ppo_config(settings, ENV, params.env_kwargs, args, seed=0).build_algo()
    try:
        rb.init_module(algo, settings["log_std_init"], settings["ortho_init"])
        # the EnvRunners sample their first batch with SB3's initialisation already
        stds = algo.env_runner_group.foreach_env_runner(
            lambda r: float(r.module.pi.log_std.mean()), local_env_runner=False)
        assert stds == [pytest.approx(-2.5)]
        algo.train()  # the filter has statistics, the weights moved
        algo.train()
        actor = rb.actor_module(algo, ENV, params.env_kwargs, "test")
        path = tmp_path / "actor.pt"
        rb.save_actor(actor, path)

        env = gym.make(ENV, **params.env_kwargs)
        obs, _ = env.reset(seed=1)
        env.observation_space.seed(1)
        batch = np.stack([obs] + [env.observation_space.sample() for _ in range(31)])
        space = env.action_space
        env.close()

        # RLlib's own path: its MeanStdFilter on the merged statistics, the module's inference
        # forward pass, the deterministic sample of its action distribution, unsquashed
        state = algo.env_runner.get_state(components="env_to_module_connector")
        (filter_state,) = state["env_to_module_connector"]["MeanStdFilter"].values()
        filt = MeanStdFilter(batch.shape[1:], clip=filter_state["clip_by_value"])
        filt.running_stats = RunningStat.from_state(filter_state["running_stats"][0])
        module = algo.get_module()
        with torch.no_grad():
            z = torch.as_tensor(filt(batch, update=False), dtype=torch.float32)
            out = module.forward_inference({"obs": z})
            dist = module.get_inference_action_dist_cls().from_logits(out["action_dist_inputs"])
            expected = unsquash_action(dist.to_deterministic().sample().numpy(), space)
        assert np.abs(expected).max() > 1e-3  # a real action, not all zeros
        with torch.no_grad():
            eager = actor(torch.as_tensor(batch)).numpy()
            loaded = torch.jit.load(str(path))(torch.as_tensor(batch)).numpy()
        assert np.max(np.abs(eager - expected)) <= 1e-5
        assert np.max(np.abs(loaded - expected)) <= 1e-5
    finally:
        algo.stop()


@needs_ray
def test_a_run_survives_a_killed_env_runner_and_evaluate_loads_it(
        local_ray, tmp_path: Path, tiny_hyperparams: Path) -> None:
    """Two EnvRunners on a local Ray cluster; after the first iteration one runner process
    is killed (SIGKILL, while the next iteration samples); Ray restarts it, the run reaches its
    total, checkpoints, and evaluate.py evaluates the run folder beside a baseline."""
    from husky_gym.evaluation.cli import main as evaluate_main

    total = 10 * 256
    killed: list[int] = []
    health: list[dict] = []

    def on_iteration(algo, result) -> None:
        health.append(dict(result["fault_tolerance"]))
        if not killed:
            pids = algo.env_runner_group.foreach_env_runner(lambda r: os.getpid(),
                                                            local_env_runner=False)
            assert len(pids) == 2 and os.getpid() not in pids
            killed.append(pids[0])
            threading.Timer(0.2, os.kill, (pids[0], signal.SIGKILL)).start()

    args = TrainArgs(backend="rllib", env=ENV, hyperparams=str(tiny_hyperparams),
                     timesteps=total, run_dir=str(tmp_path / "runs"), num_env_runners=2,
                     envs_per_runner=1, eval_freq=total, eval_episodes=1,
                     checkpoint_freq=total // 2, progress_bar=False, verbose=0)
    run = train(args, on_iteration=on_iteration)
    assert run == tmp_path / "runs" / "rllib-ppo" / f"{ENV}_1"
    assert killed, "no runner was killed"
    assert min(h["num_healthy_workers"] for h in health) == 1, health  # the dead one dropped
    assert health[-1]["num_healthy_workers"] == 2, health  # and came back
    assert health[-1]["num_remote_worker_restarts"] >= 1, health
    steps = [n for n, _ in rb.checkpoints(run)]
    assert steps and steps[-1] >= total and any(n < total for n in steps), steps
    for name in ("actor.pt", "best_actor.pt", "config.yml", "args.yml", "evaluations.npz"):
        assert (run / name).is_file(), name
    assert (run / "checkpoints" / f"actor_{steps[-1]}_steps.pt").is_file()
    assert list((run / "tb").glob("*/events.out.tfevents.*"))
    assert yaml.safe_load((run / "args.yml").read_text())["backend"] == "rllib"

    # resuming extends the run from its newest checkpoint
    train(TrainArgs(resume=str(run), timesteps=total + 256, progress_bar=False, verbose=0))
    assert rb.checkpoints(run)[-1][0] >= total + 256

    out = tmp_path / "eval"
    evaluate_main(["--policies", "pid", str(run), "--envs", ENV, "--episodes", "1",
                   "--no-plots", "--no-progress-bar", "--out", str(out)])
    episodes = json.loads((out / "results.json").read_text())["episodes"]
    assert sorted(e["policy"] for e in episodes) == sorted(["pid", str(run)])
    ours = next(e for e in episodes if e["policy"] == str(run))
    assert ours["steps"] > 0 and ours["env"] == ENV


@needs_ray
def test_ctrl_c_saves_a_checkpoint_and_the_run_resumes_from_it(
        local_ray, tmp_path: Path, tiny_hyperparams: Path, capsys) -> None:
    """SIGINT during an iteration: the driver's handler asks to stop, the backend checkpoints
    at the end of that iteration and raises TrainingInterrupted; a resume continues from that
    checkpoint to the run's total."""
    from husky_gym.training.driver import TrainingInterrupted

    total = 8 * 256
    sent: list[int] = []

    def on_iteration(algo, result) -> None:
        if not sent:
            sent.append(int(result["num_env_steps_sampled_lifetime"]))
            os.kill(os.getpid(), signal.SIGINT)

    args = TrainArgs(backend="rllib", env=ENV, hyperparams=str(tiny_hyperparams),
                     timesteps=total, run_dir=str(tmp_path / "runs"), num_env_runners=1,
                     envs_per_runner=2, eval_freq=total, eval_episodes=1,
                     checkpoint_freq=total, progress_bar=False, verbose=0)
    with pytest.raises(TrainingInterrupted) as interrupted:
        train(args, on_iteration=on_iteration)
    run = interrupted.value.run
    assert sent and interrupted.value.num_timesteps == sent[0] < total
    assert interrupted.value.saved == rb.checkpoints(run)[-1][1]
    assert rb.checkpoints(run)[-1][0] == sent[0]
    assert (run / "actor.pt").is_file()  # the interrupted session's actor, for evaluate.py
    assert "Continue with: train.py --resume" in capsys.readouterr().out
    train(TrainArgs(resume=str(run), progress_bar=False, verbose=1))
    assert f"resuming {run} at step {sent[0]}" in capsys.readouterr().out
    assert rb.checkpoints(run)[-1][0] >= total
