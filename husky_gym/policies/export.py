"""Deployment export of a trained agent: its actor and observation normalisation in one file.

``python -m husky_gym.policies.export NAME --out FILE [--format torchscript|onnx] [--env ID]``
writes a module that a robot computer runs as ``action = module(obs)`` with only torch
(TorchScript, ``torch.jit.load``) or only onnxruntime (ONNX). It computes what
``AgentPolicy.act`` does for the deterministic action, step by step as stable-baselines3 does:

1. ``z = clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)`` with the run's
   VecNormalize statistics, in float64 like numpy does (skipped when the run has none);
2. ``z`` cast to float32, the actor network: PPO's ``mlp_extractor.policy_net`` and
   ``action_net`` (the Gaussian mean), SAC's ``latent_pi`` and ``mu`` then ``tanh``;
3. PPO's action clipped to the action bounds; SAC's unscaled from [-1, 1] to them.

Input: float observations of shape (batch, obs_dim) - TorchScript also takes (obs_dim,) and
float64 (exactly the numbers ``act`` sees); ONNX takes float32 (batch, obs_dim), named
``obs``. Output: float32 actions, (batch, action_dim) (or (action_dim,)), named ``action``.

Metadata (env id, env kwargs, dims, bounds, algo, observation layout) travel in the file:
TorchScript as the extra file ``metadata.json`` and the attribute ``metadata_json``, ONNX as
``metadata_props``; ``read_metadata(path)`` reads either. The env applies the env kwargs on
the robot side (e.g. ``base_thrust="pid"``: the action is a residual on the env's roll PID,
which the module does not contain).

NAME is anything ``AgentPolicy.load`` accepts (a run folder or a model .zip); ``load_agent`` is
the one place that turns a name into an agent.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from husky_gym import runs
from husky_gym.policies.agent import AgentPolicy

FORMATS = ("torchscript", "onnx")
METADATA_FILE = runs.METADATA_FILE
FORMAT_VERSION = runs.EXPORT_FORMAT_VERSION


def _husky_ids() -> list[str]:
    import husky_gym  # noqa: F401  (registers the ids)

    return sorted(k for k in gym.registry if k.startswith("Husky"))


def load_agent(name: str, env_id: str | None = None) -> tuple[AgentPolicy, str, dict[str, Any]]:
    """(agent, env id, env kwargs) for an agent name: shipped, a run folder or a model .zip.

    The env id is ``env_id`` if given, else the one the run was trained on (its args.yml);
    the env kwargs are those of the run's config.yml ({} for a zip outside a run).
    """
    import husky_gym  # noqa: F401  (registers the ids)

    path = runs.resolve(name)
    if not (path.is_dir() or (path.suffix == ".zip" and path.is_file())):
        raise ValueError(f"unknown agent {name!r}: expected a shipped agent "
                         f"{sorted(runs.shipped_agents())}, a run folder (holding best_model.zip "
                         "or model.zip) or a model .zip file")
    if env_id is None:
        env_id = runs.trained_env_id(path, gym.registry)
        if env_id is None:
            raise ValueError(f"cannot tell which env {name} was trained on (no args.yml "
                             f"beside it); pass --env, one of {_husky_ids()}")
    if env_id not in gym.registry:
        raise ValueError(f"unknown env id {env_id!r}; Husky ids: {_husky_ids()}")
    env_kwargs = runs.training_env_kwargs(path)
    env = gym.make(env_id, **env_kwargs)
    try:
        agent = AgentPolicy.load(path, env)
    finally:
        env.close()
    return agent, env_id, env_kwargs


class DeployedActor(nn.Module):
    """Observation normalisation + deterministic actor + action bounds, float32 out."""

    def __init__(self, net: nn.Module, obs_dim: int, action_low: np.ndarray,
                 action_high: np.ndarray, squash: bool, obs_mean: np.ndarray | None = None,
                 obs_var: np.ndarray | None = None, clip_obs: float = 10.0,
                 epsilon: float = 1e-8, metadata_json: str = "{}") -> None:
        super().__init__()
        self.net = net
        self.obs_dim = obs_dim
        self.normalise = obs_mean is not None
        mean = np.zeros(obs_dim) if obs_mean is None else np.asarray(obs_mean, np.float64)
        # np.sqrt in float64, as AgentPolicy.normalise computes it on every call
        std = (np.ones(obs_dim) if obs_var is None
               else np.sqrt(np.asarray(obs_var, np.float64) + epsilon))
        self.register_buffer("obs_mean", torch.as_tensor(mean, dtype=torch.float64))
        self.register_buffer("obs_std", torch.as_tensor(std, dtype=torch.float64))
        self.clip_obs = float(clip_obs)
        self.squash = squash
        low = np.asarray(action_low, np.float32)
        high = np.asarray(action_high, np.float32)
        self.register_buffer("action_low", torch.as_tensor(low))
        self.register_buffer("action_high", torch.as_tensor(high))
        self.register_buffer("action_span", torch.as_tensor(high - low))  # float32, as numpy
        self.metadata_json = metadata_json

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """Actions for a (batch, obs_dim) batch of observations."""
        x = obs.to(torch.float64)
        if self.normalise:
            x = torch.clamp((x - self.obs_mean) / self.obs_std, -self.clip_obs, self.clip_obs)
        a = self.net(x.to(torch.float32))
        if self.squash:
            a = torch.tanh(a)
            # policy.unscale_action: low + (0.5 * (a + 1) * (high - low)), in float32
            return self.action_low + (0.5 * (a + 1.0) * self.action_span)
        # np.clip(a, low, high) is minimum(maximum(a, low), high)
        return torch.minimum(torch.maximum(a, self.action_low), self.action_high)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if obs.dim() == 1:
            return self.act(obs.unsqueeze(0)).squeeze(0)
        return self.act(obs)


def _actor_net(model: Any) -> tuple[nn.Module, bool, str]:
    """(features -> latent -> mean action network, whether it squashes, algo name)."""
    from gymnasium import spaces
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.distributions import (
        DiagGaussianDistribution,
        StateDependentNoiseDistribution,
    )
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if not isinstance(model.action_space, spaces.Box):
        raise ValueError(f"only Box action spaces can be exported, got {model.action_space}")
    if not (isinstance(model.observation_space, spaces.Box)
            and len(model.observation_space.shape) == 1):
        raise ValueError("only flat Box observation spaces can be exported, got "
                         f"{model.observation_space}")
    policy = model.policy
    if isinstance(model, PPO):
        if not isinstance(policy.action_dist, (DiagGaussianDistribution,
                                               StateDependentNoiseDistribution)):
            raise ValueError(f"unsupported PPO action distribution {policy.action_dist}")
        parts, algo = [policy.pi_features_extractor, policy.mlp_extractor.policy_net,
                       policy.action_net], "PPO"
        # the Gaussian's mode is its mean; with gSDE and squash_output, tanh of it
        squash = bool(policy.squash_output)
    elif isinstance(model, SAC):
        actor = policy.actor
        parts, algo = [actor.features_extractor, actor.latent_pi, actor.mu], "SAC"
        squash = True  # tanh-squashed Gaussian, unscaled by predict (policy.squash_output)
    else:
        raise ValueError(f"only PPO and SAC agents can be exported, got {type(model).__name__}")
    import copy

    parts = [nn.Flatten() if isinstance(p, FlattenExtractor) else copy.deepcopy(p)
             for p in parts]
    net = nn.Sequential(*parts).to("cpu").float().eval()
    for p in net.parameters():
        p.requires_grad_(False)
    return net, squash, algo


def jsonable(value: Any) -> Any:
    """A value as JSON holds it: numpy arrays and scalars as lists and numbers, tuples as
    lists, keys as strings, anything else as its repr."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)


def build_module(agent: AgentPolicy, env_id: str, env_kwargs: dict[str, Any],
                 fmt: str = "torchscript") -> DeployedActor:
    """The eager module for an agent, with its metadata."""
    import stable_baselines3

    model = agent.model
    net, squash, algo = _actor_net(model)
    obs_dim = int(model.observation_space.shape[0])
    space = model.action_space
    env = gym.make(env_id, **env_kwargs)
    try:
        structure = getattr(env.unwrapped, "observation_structure", None)
        units = getattr(env.unwrapped, "observation_units", None)
        obs_low, obs_high = env.observation_space.low, env.observation_space.high
    finally:
        env.close()
    metadata = {
        "format_version": FORMAT_VERSION,
        "format": fmt,
        "algo": algo,
        "source": agent.name,
        "env_id": env_id,
        "env_kwargs": jsonable(env_kwargs),
        "obs_dim": obs_dim,
        "action_dim": int(space.shape[0]),
        "action_low": jsonable(space.low),
        "action_high": jsonable(space.high),
        "observation_low": jsonable(obs_low),
        "observation_high": jsonable(obs_high),
        "observation_structure": jsonable(structure),
        "observation_units": jsonable(units),
        "normalised": agent.obs_mean is not None,
        "clip_obs": float(agent.clip_obs),
        "input": "obs: float32 (batch, obs_dim), in the env's layout and units, clipped to "
                 "observation_low/high as the env does",
        "output": "action: float32 (batch, action_dim), the env's action",
        "torch_version": torch.__version__,
        "stable_baselines3_version": stable_baselines3.__version__,
    }
    return DeployedActor(net, obs_dim, space.low, space.high, squash, agent.obs_mean,
                         agent.obs_var, agent.clip_obs, agent.epsilon,
                         json.dumps(metadata, sort_keys=True)).eval()


def _save_torchscript(module: DeployedActor, out: Path) -> None:
    scripted = torch.jit.script(module)
    torch.jit.save(scripted, str(out), _extra_files={METADATA_FILE: module.metadata_json})


def _save_onnx(module: DeployedActor, out: Path) -> None:
    try:
        import onnx
    except ImportError as err:
        raise ValueError("ONNX export needs the onnx and onnxscript packages: "
                         "pip install 'husky-gym[export]'") from err
    import logging
    import warnings

    example = torch.zeros(2, module.obs_dim, dtype=torch.float32)
    onnx_log = logging.getLogger("torch.onnx")
    level = onnx_log.level
    onnx_log.setLevel(logging.ERROR)  # "torchvision is not installed. Skipping ..."
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        try:
            program = torch.onnx.export(
                module, (example,), dynamo=True, input_names=["obs"],
                output_names=["action"], dynamic_shapes=({0: torch.export.Dim("batch")},),
                external_data=False, verbose=False)
        except ImportError as err:
            raise ValueError("ONNX export needs the onnx and onnxscript packages: "
                             f"pip install 'husky-gym[export]' ({err})") from err
        finally:
            onnx_log.setLevel(level)
    proto = program.model_proto
    metadata = json.loads(module.metadata_json)
    for key, value in metadata.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value if isinstance(value, str) else json.dumps(value)
    entry = proto.metadata_props.add()
    entry.key, entry.value = METADATA_FILE, module.metadata_json
    onnx.save(proto, str(out))


def read_metadata(path: str | Path) -> dict[str, Any]:
    """The metadata stored in an exported TorchScript or ONNX file."""
    import zipfile

    path = Path(path)
    if not zipfile.is_zipfile(path):  # TorchScript files are zip archives, ONNX protobuf
        import onnx

        props = {p.key: p.value for p in onnx.load(str(path), load_external_data=False)
                 .metadata_props}
        return json.loads(props[METADATA_FILE])
    extra = {METADATA_FILE: ""}
    torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
    return json.loads(extra[METADATA_FILE])


def _verify(run: Any, agent: AgentPolicy, env_id: str, env_kwargs: dict[str, Any],
            dtype: type = np.float64, n: int = 16, tolerance: float = 1e-5) -> None:
    """Compare ``run(obs batch)`` with ``agent.act`` on a reset and random observations."""
    env = gym.make(env_id, **env_kwargs)
    try:
        obs, _ = env.reset(seed=0)
        env.observation_space.seed(0)
        batch = np.stack([obs] + [env.observation_space.sample() for _ in range(n)])
    finally:
        env.close()
    batch = batch.astype(dtype)
    expected = np.stack([agent.act(o, {}) for o in batch])
    error = float(np.max(np.abs(np.asarray(run(batch)) - expected)))
    if not error <= tolerance:
        raise RuntimeError(f"the exported module differs from the agent by {error:.3g} "
                           f"(tolerance {tolerance}); this stable-baselines3 version may "
                           "compute actions differently")


def _torch_runner(module: nn.Module) -> Any:
    def run(batch: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return module(torch.as_tensor(batch)).numpy()

    return run


def _onnx_runner(path: Path) -> Any:
    import onnxruntime

    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return lambda batch: session.run(None, {"obs": batch.astype(np.float32)})[0]


def export(name: str, out: str | Path, fmt: str | None = None, env_id: str | None = None,
           verify: bool = True) -> Path:
    """Write the deployment module of agent ``name`` to ``out``; returns ``out``.

    ``fmt`` is "torchscript" or "onnx"; by default onnx for a ``.onnx`` file, else torchscript.
    """
    out = Path(out)
    if fmt is None:
        fmt = "onnx" if out.suffix == ".onnx" else "torchscript"
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; formats: {', '.join(FORMATS)}")
    if fmt == "onnx":
        import importlib.util

        missing = [m for m in ("onnx", "onnxscript") if importlib.util.find_spec(m) is None]
        if missing:
            raise ValueError(f"ONNX export needs {' and '.join(missing)}: "
                             "pip install 'husky-gym[export]'")
    agent, env_id, env_kwargs = load_agent(name, env_id)
    module = build_module(agent, env_id, env_kwargs, fmt)
    if verify:  # the eager module, on the exact (float64) observations act sees
        _verify(_torch_runner(module), agent, env_id, env_kwargs)
    out.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "torchscript":
        _save_torchscript(module, out)
        if verify:
            _verify(_torch_runner(torch.jit.load(str(out))), agent, env_id, env_kwargs)
    else:
        _save_onnx(module, out)
        if verify:
            try:
                runner = _onnx_runner(out)
            except ImportError:
                runner = None  # onnxruntime is the robot's; the eager module was checked
            if runner is not None:
                _verify(runner, agent, env_id, env_kwargs, dtype=np.float32)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m husky_gym.policies.export",
        description="Export a trained agent's actor and observation normalisation for "
                    "deployment: action = module(obs).")
    parser.add_argument("name", help="a run folder or a model .zip")
    parser.add_argument("--out", required=True, help="file to write (.pt, .onnx)")
    parser.add_argument("--format", choices=FORMATS, default=None,
                        help="default: onnx for a .onnx file, else torchscript")
    parser.add_argument("--env", default=None,
                        help="env id; default: the one the run was trained on (args.yml)")
    parser.add_argument("--no-verify", action="store_true",
                        help="skip comparing the module with the agent's actions")
    args = parser.parse_args(argv)
    try:
        out = export(args.name, args.out, args.format, args.env, verify=not args.no_verify)
    except (ValueError, RuntimeError) as err:
        sys.exit(f"{parser.prog}: error: {err}")
    meta = read_metadata(out)
    print(f"wrote {out} ({meta['format']}: {meta['algo']} on {meta['env_id']}, obs "
          f"{meta['obs_dim']} -> action {meta['action_dim']})")

if __name__ == "__main__":
    main()
