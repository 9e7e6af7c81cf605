"""Trained stable-baselines3 and SBX agents behind the policy interface, with their VecNormalize
stats.

``AgentPolicy.load(path, env)`` accepts a shipped agent's name (``husky_gym.policies.shipped``),
a run folder (its best model if present, else the final one) or a model zip; the observation
statistics saved beside the model are applied to every observation, as during training.

The env an agent is made for is checked against the env it was trained on: the run's env id
(args.yml) and env kwargs (config.yml) over the defaults that id registers. Observation or
action spaces of other shapes raise a ValueError. Same spaces with another env id or other
kwargs that change what the agent observes or what its actions do (``base_thrust``,
``action_mode``, ``residual_scale``, ``frame_skip``, ``gait``, ...) warn with an
``EnvMismatchWarning`` naming each difference. Kwargs that evaluation sets on purpose do not
warn: randomisation ranges (``*_range``), pushes (``push_*``), observation and reset noise,
reward weights and termination limits (they score an episode; the agent never sees them),
speed commands (observed), the curriculum (``curriculum_*``) and rendering. A model zip
outside a run folder carries no env record and is checked on spaces only.
"""

from __future__ import annotations

import dataclasses
import pickle
import re
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from husky_gym.policies.shipped import resolve

_MODEL_FILES = ("best_model.zip", "model.zip")
# What a stable-baselines3 model zip holds: the data and the torch policy's weights (an SBX zip
# keeps its JAX parameters in the data).
_SB3_MEMBERS = ("data", "policy.pth")
_SBX_POLICY_MODULES = {"sbx.sac.policies": "sac", "sbx.tqc.policies": "tqc",
                       "sbx.crossq.policies": "crossq"}
_RUN_NAME_RE = re.compile(r"(.+)_\d+$")

# EnvConfig fields that evaluation varies on purpose; any other difference warns.
_EVALUATION_KWARGS = frozenset({
    "observation_noise_scale", "reset_noise_scale",
    "healthy_reward",  # the reward weights end in _weight
    "max_roll", "min_trunk_clearance", "max_trunk_rise",
    "render_mode", "width", "height", "camera_name",
    # the commanded speeds an evaluation asks for (the agent observes the command)
    "speed_command", "speed_command_interval", "tracking_sigma",
})


class EnvMismatchWarning(UserWarning):
    """A trained agent is made for an env configured unlike the env it was trained on."""


def check_fit(kind: str, name: str, mismatched: list[str], differences: list[str]) -> None:
    """For a trained ``kind`` ("agent", "actor") called ``name``: a ValueError for spaces that
    do not fit (``mismatched``), naming the differences from its training env; an
    ``EnvMismatchWarning`` for differences alone."""
    if mismatched:
        why = ("; ".join(differences) if differences
               else "it was trained on another env or action_mode")
        raise ValueError(f"{name}: {'; '.join(mismatched)}, so it cannot act on this env. "
                         f"Differences from its training env: {why}")
    if differences:
        warnings.warn(f"{kind} {name} is made for an env unlike the one it was trained on: "
                      f"{'; '.join(differences)}. What it observes or what its actions do "
                      "may differ here and its episodes may fail; make the env with the "
                      "run's env id (args.yml) and env kwargs (config.yml) to evaluate it "
                      "as trained.", EnvMismatchWarning, stacklevel=2)


def _is_evaluation_kwarg(name: str) -> bool:
    return (name in _EVALUATION_KWARGS or name.endswith("_range") or name.startswith("push_")
            or name.endswith("_weight") or name.startswith("curriculum_"))


def run_folder(path: Path) -> Path:
    """The run folder of a run folder or of a model zip inside one (checkpoints/ included)."""
    if path.is_dir():
        return path
    return path.parent.parent if path.parent.name == "checkpoints" else path.parent


def _check_zip(path: Path) -> None:
    """A ValueError naming ``path`` unless it is a zip file holding a stable-baselines3 model."""
    if not path.is_file():
        raise ValueError(f"model {path}: no such file; a policy path must be a run folder or "
                         "a model .zip")
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.namelist()
    except (zipfile.BadZipFile, EOFError, OSError) as err:
        raise ValueError(f"model {path} is corrupt or truncated: not a readable zip file "
                         f"({err})") from err
    if _sbx_algo(path) is not None:  # SBX keeps everything in its data
        return
    missing = [m for m in _SB3_MEMBERS if m not in members]
    if missing:
        shown = members[:10] + (["..."] if len(members) > 10 else [])
        raise ValueError(f"model {path} is a zip file but not a stable-baselines3 model: it "
                         f"lacks {' and '.join(map(repr, missing))} (it holds {shown})")


def _sbx_algo(path: Path) -> str | None:
    """"sac", "tqc" or "crossq" for an SBX model zip (its data names the policy's module),
    None for any other zip."""
    import json

    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
        module = data["policy_class"]["__module__"]
    except (KeyError, TypeError, ValueError, OSError, zipfile.BadZipFile, EOFError):
        return None
    return _SBX_POLICY_MODULES.get(module)


def _model_classes(path: Path) -> list[type]:
    """The classes that may load the model zip ``path``: its SBX class, else SB3's PPO and SAC
    (SAC also loads ResidualSAC's zips)."""
    algo = _sbx_algo(path)
    if algo is None:
        from stable_baselines3 import PPO, SAC

        return [PPO, SAC]
    from husky_gym.training import hyperparams as hp

    return [hp.algo_class(algo, "sbx")]


def _resolve(path: Path) -> tuple[Path, Path | None]:
    """Model zip and its statistics file (or None) for a run folder or a zip."""
    if path.is_dir():
        for model, stats in (("best_model.zip", "best_vecnormalize.pkl"),
                             ("model.zip", "vecnormalize.pkl")):
            if (path / model).is_file():
                stats_path = path / stats
                return path / model, stats_path if stats_path.is_file() else None
        held = sorted(p.name for p in path.iterdir())
        shown = held[:10] + (["..."] if len(held) > 10 else [])
        raise ValueError(f"run folder {path} holds no model: expected best_model.zip or "
                         f"model.zip in it (it holds {shown or 'nothing'})")
    if path.suffix != ".zip":
        raise ValueError(f"a policy path must be a run folder or a model .zip, got {path}")
    _check_zip(path)
    from husky_gym.training.trainer import vecnormalize_for

    return path, vecnormalize_for(path)


def training_env_kwargs(path: str | Path) -> dict[str, Any]:
    """The env kwargs a run was trained with (its config.yml), {} for a zip outside a run."""
    kwargs = _recorded_env_kwargs(run_folder(resolve(path)))
    return {} if kwargs is None else kwargs


def _recorded_env_kwargs(run: Path) -> dict[str, Any] | None:
    config = run / "config.yml"
    if not config.is_file():
        return None
    import yaml

    return dict((yaml.safe_load(config.read_text()) or {}).get("env_kwargs") or {})


def trained_env_id(path: str | Path) -> str | None:
    """The env id a run was trained on: its args.yml, else the folder name ``<env>_<n>`` when
    that is a registered id, else None."""
    run = run_folder(resolve(path))
    args = run / "args.yml"
    if args.is_file():
        import yaml

        env = (yaml.safe_load(args.read_text()) or {}).get("env")
        if env:
            return str(env)
    m = _RUN_NAME_RE.fullmatch(run.name)
    if m and m.group(1) in gym.registry:
        return m.group(1)
    return None


@dataclass(frozen=True)
class TrainedEnv:
    """The env a run was trained on, as far as its folder records it (None: not recorded)."""

    env_id: str | None
    env_kwargs: dict[str, Any] | None

    @classmethod
    def of(cls, path: str | Path) -> TrainedEnv:
        run = run_folder(resolve(path))
        return cls(trained_env_id(run), _recorded_env_kwargs(run))

    def differences(self, env: gym.Env) -> list[str]:
        """``"<kwarg>: trained <value>, given <value>"`` for the env id and each kwarg that
        differs and matters to the agent; [] when nothing is recorded to compare."""
        out = []
        given_id = _env_id(env)
        if self.env_id is not None and given_id is not None and self.env_id != given_id:
            out.append(f"env id: trained {self.env_id!r}, given {given_id!r}")
        given = getattr(env.unwrapped, "config", None)
        if self.env_kwargs is None or not dataclasses.is_dataclass(given) \
                or not hasattr(given, "from_kwargs"):
            return out
        registered = gym.registry.get(self.env_id) if self.env_id is not None else None
        if registered is not None:
            base = dict(registered.kwargs)
        else:  # the id is unknown: only the recorded kwargs can be compared
            base = {f.name: getattr(given, f.name) for f in dataclasses.fields(given)}
        try:
            trained = type(given).from_kwargs(**{**base, **self.env_kwargs})
        except (TypeError, ValueError) as err:
            out.append(f"the training env kwargs {self.env_kwargs} no longer make an env "
                       f"({err})")
            return out
        for f in dataclasses.fields(given):
            if _is_evaluation_kwarg(f.name):
                continue
            ours, theirs = _value(given, f.name), _value(trained, f.name)
            if ours != theirs:
                out.append(f"{f.name}: trained {theirs!r}, given {ours!r}")
        return out


def _env_id(env: gym.Env) -> str | None:
    spec = env.spec or getattr(env.unwrapped, "spec", None)
    return spec.id if spec is not None else None


def _value(config: Any, name: str) -> Any:
    if name == "gait":  # None picks the scene's default gait
        return getattr(config, "gait_name", config.gait)
    return getattr(config, name)


class AgentPolicy:
    """A trained agent: normalises the observation like training did, then acts greedily.

    With ``trained`` (what ``load`` reads from the run folder), ``env`` is checked against it:
    see the module docstring."""

    def __init__(self, model: Any, env: gym.Env, obs_mean: np.ndarray | None = None,
                 obs_var: np.ndarray | None = None, clip_obs: float = 10.0,
                 epsilon: float = 1e-8, name: str = "agent",
                 trained: TrainedEnv | None = None) -> None:
        self.model = model
        self.name = name
        differences = trained.differences(env) if trained is not None else []
        mismatched = [f"the model's {what} space has shape {theirs.shape}, the env's "
                      f"{ours.shape}"
                      for what, theirs, ours in (("observation", model.observation_space,
                                                  env.observation_space),
                                                 ("action", model.action_space,
                                                  env.action_space))
                      if theirs.shape != ours.shape]
        check_fit("agent", name, mismatched, differences)
        self.obs_mean, self.obs_var = obs_mean, obs_var
        self.clip_obs, self.epsilon = clip_obs, epsilon

    @classmethod
    def load(cls, path: str | Path, env: gym.Env, device: str = "cpu") -> AgentPolicy:
        model_path, stats_path = _resolve(resolve(path))
        model = None
        errors = []
        classes = _model_classes(model_path)
        for algo in classes:
            try:
                model = algo.load(str(model_path), device=device)
                break
            except (zipfile.BadZipFile, EOFError) as err:
                raise ValueError(f"model {model_path} is corrupt or truncated: {err}") from err
            except (KeyError, ValueError, TypeError, RuntimeError, AssertionError) as err:
                errors.append(f"{algo.__name__}: {err}")
        if model is None:
            names = "/".join(c.__name__ for c in classes)
            raise ValueError(f"model {model_path} is not a {names} model ({errors})")
        mean = var = None
        clip_obs, epsilon = 10.0, 1e-8
        if stats_path is not None:
            try:
                with open(stats_path, "rb") as f:
                    stats = pickle.load(f)
            except (pickle.UnpicklingError, EOFError) as err:
                raise ValueError(f"{stats_path} is corrupt: {err}") from err
            if getattr(stats, "norm_obs", False):
                mean, var = stats.obs_rms.mean, stats.obs_rms.var
                clip_obs, epsilon = stats.clip_obs, stats.epsilon
        return cls(model, env, mean, var, clip_obs, epsilon, name=str(path),
                   trained=TrainedEnv.of(path))

    def normalise(self, observation: np.ndarray) -> np.ndarray:
        if self.obs_mean is None:
            return observation
        z = (observation - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs)

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        action, _ = self.model.predict(self.normalise(observation), deterministic=True)
        return action


__all__ = ["AgentPolicy", "EnvMismatchWarning", "TrainedEnv", "run_folder", "trained_env_id",
           "training_env_kwargs"]
