"""Deployment export: the TorchScript / ONNX module acts like AgentPolicy.act, CLI, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

import husky_gym  # noqa: F401
from husky_gym.policies.agent import AgentPolicy
from husky_gym.policies.export import build_module, export, load_agent, main, read_metadata
from husky_gym.training.driver import TrainArgs, train

# Separate files: the trainer reads one entry per env id from the file it is given.
TINY_PPO = """
HuskyWalk-v0:
  n_timesteps: 128
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 128
  batch_size: 64
  n_epochs: 1
  policy_kwargs: "dict(net_arch=[32, 32])"
"""
TINY_SAC = """
HuskyNarrowPath-v0:
  n_timesteps: 128
  policy: 'MlpPolicy'
  normalize: true
  learning_starts: 64
  buffer_size: 1000
  batch_size: 32
  policy_kwargs: "dict(net_arch=[32, 32])"
  env_kwargs:
    base_thrust: pid
"""
# The shipped SAC recipe's actor: gSDE, and ResidualSAC's options.
TINY_SAC_SDE = """
HuskyNarrowPath-v0:
  n_timesteps: 128
  policy: 'MlpPolicy'
  normalize: true
  learning_starts: 0
  buffer_size: 1000
  batch_size: 32
  use_sde: true
  residual_l2: 10.0
  mean_init_gain: 0.01
  policy_kwargs: "dict(log_std_init=-4, net_arch=[32, 32])"
  env_kwargs:
    base_thrust: pid
"""
ATOL = 1e-5
ALGOS = ["ppo", "sac", "sac-sde"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("export_runs")
    out = {}
    for key, env, text in (("ppo", "HuskyWalk-v0", TINY_PPO),
                           ("sac", "HuskyNarrowPath-v0", TINY_SAC),
                           ("sac-sde", "HuskyNarrowPath-v0", TINY_SAC_SDE)):
        hp = root / f"{key}.yml"
        hp.write_text(text)
        algo = key.split("-")[0]
        out[key] = train(TrainArgs(env=env, algo=algo, hyperparams=str(hp),
                                    run_dir=str(root), eval_freq=10**9,
                                    checkpoint_freq=10**9, progress_bar=False, verbose=0))
    return out


@pytest.fixture(scope="module")
def agents(runs) -> dict[str, tuple[AgentPolicy, str, dict]]:
    return {algo: load_agent(str(run)) for algo, run in runs.items()}


def _observations(agent: AgentPolicy, env_id: str, env_kwargs: dict,
                  steps: int = 50) -> np.ndarray:
    """Observations of a rollout of the agent, then as many random ones in the obs space."""
    env = gym.make(env_id, **env_kwargs)
    obs, info = env.reset(seed=1)
    seen = []
    for _ in range(steps):
        seen.append(obs)
        obs, _, terminated, truncated, info = env.step(agent.act(obs, info))
        if terminated or truncated:
            obs, info = env.reset()
    env.observation_space.seed(2)
    seen += [env.observation_space.sample() for _ in range(steps)]
    env.close()
    return np.stack(seen)


def _expected(agent: AgentPolicy, batch: np.ndarray) -> np.ndarray:
    return np.stack([agent.act(o, {}) for o in batch])


def test_load_agent_reads_env_id_and_kwargs_from_the_run(agents) -> None:
    ppo, env_ppo, kwargs_ppo = agents["ppo"]
    sac, env_sac, kwargs_sac = agents["sac"]
    assert (env_ppo, kwargs_ppo) == ("HuskyWalk-v0", {})
    assert (env_sac, kwargs_sac) == ("HuskyNarrowPath-v0", {"base_thrust": "pid"})
    assert ppo.obs_mean is not None and sac.obs_mean is not None  # model.zip + vecnormalize


@pytest.mark.parametrize("algo", ALGOS)
def test_torchscript_acts_like_the_agent(algo, runs, agents, tmp_path) -> None:
    agent, env_id, env_kwargs = agents[algo]
    out = export(str(runs[algo]), tmp_path / f"{algo}.pt")
    module = torch.jit.load(str(out))
    batch = _observations(agent, env_id, env_kwargs)
    expected = _expected(agent, batch)
    with torch.no_grad():
        got = module(torch.as_tensor(batch))
        single = module(torch.as_tensor(batch[3]))
        from_float32 = module(torch.as_tensor(batch, dtype=torch.float32))
    assert got.dtype == torch.float32 and got.shape == expected.shape
    np.testing.assert_allclose(got.numpy(), expected, rtol=0, atol=ATOL)
    assert single.shape == expected[3].shape
    np.testing.assert_allclose(single.numpy(), expected[3], rtol=0, atol=ATOL)
    np.testing.assert_allclose(from_float32.numpy(), _expected(agent, batch.astype(np.float32)),
                               rtol=0, atol=ATOL)
    meta = read_metadata(out)
    assert meta == json.loads(module.metadata_json)
    assert meta["algo"] == algo.split("-")[0].upper() and meta["env_id"] == env_id
    assert meta["env_kwargs"] == env_kwargs and meta["normalised"] is True
    assert (meta["obs_dim"], meta["action_dim"]) == (batch.shape[1], expected.shape[1])


@pytest.mark.parametrize("algo", ALGOS)
def test_onnx_acts_like_the_agent(algo, runs, agents, tmp_path) -> None:
    pytest.importorskip("onnx")
    pytest.importorskip("onnxscript")
    ort = pytest.importorskip("onnxruntime")
    agent, env_id, env_kwargs = agents[algo]
    out = export(str(runs[algo]), tmp_path / f"{algo}.onnx")
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    batch = _observations(agent, env_id, env_kwargs).astype(np.float32)
    got = session.run(None, {"obs": batch})[0]
    assert got.dtype == np.float32
    # the ONNX input is float32: compare with act on the same float32 observations
    np.testing.assert_allclose(got, _expected(agent, batch), rtol=0, atol=ATOL)
    np.testing.assert_allclose(session.run(None, {"obs": batch[:1]})[0][0],
                               agent.act(batch[0], {}), rtol=0, atol=ATOL)
    import onnx

    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert props["env_id"] == env_id and props["algo"] == algo.split("-")[0].upper()
    assert read_metadata(out)["env_kwargs"] == env_kwargs


class _BoxEnv(gym.Env):
    """Asymmetric action bounds, to check the clipping and unscaling."""

    observation_space = spaces.Box(-5.0, 5.0, (4,), dtype=np.float64)
    action_space = spaces.Box(np.array([-2.0, 0.0], np.float32),
                              np.array([3.0, 0.5], np.float32))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_general_action_bounds_and_observation_clipping(algo) -> None:
    from stable_baselines3 import PPO, SAC

    env_id = "HuskyExportTestBox-v0"
    gym.register(env_id, entry_point=_BoxEnv)
    try:
        env = gym.make(env_id)
        model = (PPO if algo == "ppo" else SAC)("MlpPolicy", env, seed=0, device="cpu",
                                                policy_kwargs={"net_arch": [8]})
        with torch.no_grad():  # large outputs: PPO's mean leaves the bounds, SAC saturates
            head = model.policy.action_net if algo == "ppo" else model.policy.actor.mu
            head.weight.mul_(20.0)
        rng = np.random.default_rng(0)
        agent = AgentPolicy(model, env, obs_mean=rng.normal(size=4), obs_var=rng.uniform(
            0.01, 2.0, size=4), clip_obs=1.5, epsilon=1e-8)
        module = torch.jit.script(build_module(agent, env_id, {}))
        env.observation_space.seed(0)
        batch = np.stack([env.observation_space.sample() for _ in range(64)])
        expected = _expected(agent, batch)
        with torch.no_grad():
            got = module(torch.as_tensor(batch)).numpy()
        np.testing.assert_allclose(got, expected, rtol=0, atol=ATOL)
        low, high = env.action_space.low, env.action_space.high
        if algo == "ppo":  # the clipping is exercised
            assert np.any((expected == low) | (expected == high))
        else:  # the unscaling is: dimension 0 reaches past 1
            assert np.any(expected[:, 0] > 1.0)
        assert np.all(got >= low) and np.all(got <= high)
        env.close()
    finally:
        del gym.registry[env_id]


def test_cli_writes_a_torchscript_file(runs, tmp_path, capsys) -> None:
    out = tmp_path / "deploy" / "walk.pt"
    main([str(runs["ppo"]), "--out", str(out), "--no-verify"])
    assert "torchscript: PPO on HuskyWalk-v0, obs 60 -> action 15" in capsys.readouterr().out
    module = torch.jit.load(str(out))
    assert module(torch.zeros(60, dtype=torch.float64)).shape == (15,)
    assert module(torch.zeros(3, 60)).shape == (3, 15)


def test_a_lone_zip_needs_env_and_has_no_statistics(runs, tmp_path, capsys) -> None:
    lone = tmp_path / "agent.zip"
    lone.write_bytes((runs["ppo"] / "model.zip").read_bytes())
    with pytest.raises(ValueError, match="pass --env"):
        load_agent(str(lone))
    main([str(lone), "--out", str(tmp_path / "a.pt"), "--env", "HuskyWalk-v0"])
    assert "wrote" in capsys.readouterr().out
    meta = read_metadata(tmp_path / "a.pt")
    assert meta["env_id"] == "HuskyWalk-v0" and meta["normalised"] is False


def test_bad_input_fails_clearly(runs, tmp_path, capsys) -> None:
    with pytest.raises(ValueError, match=r"unknown agent 'nope'.*run folder.*\.zip"):
        load_agent("nope")
    with pytest.raises(SystemExit, match="unknown agent"):
        main(["nope", "--out", str(tmp_path / "x.pt")])
    with pytest.raises(ValueError, match="unknown env id 'Nope-v0'.*HuskyWalk-v0"):
        load_agent(str(runs["ppo"]), "Nope-v0")
    with pytest.raises(ValueError, match="unknown format 'tflite'; formats: torchscript, onnx"):
        export(str(runs["ppo"]), tmp_path / "x.tfl", fmt="tflite")
    with pytest.raises(SystemExit) as exc:
        main([str(runs["ppo"]), "--out", str(tmp_path / "x.pt"), "--format", "tflite"])
    assert exc.value.code == 2
    assert "invalid choice: 'tflite'" in capsys.readouterr().err
    assert not (tmp_path / "x.pt").exists()
