"""Trained stable-baselines3 and SBX agents behind the policy interface, with their VecNormalize
stats.

``AgentPolicy.load(path, env)`` accepts a shipped agent's name (``husky_gym.runs.shipped_agents``),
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
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from husky_gym import runs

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


def _model_classes(path: Path) -> list[type]:
    """The classes that may load the model zip ``path`` for acting: its SBX class, else SB3's
    PPO and SAC (SAC also loads ResidualSAC's zips; the residual options shape training only)."""
    algo = runs.sbx_algo(path)
    if algo is None:
        from stable_baselines3 import PPO, SAC

        return [PPO, SAC]
    try:
        import sbx
    except ImportError as err:
        raise ValueError(f"model {path} is an SBX ({algo}) model; loading it needs SBX (JAX): "
                         f'pip install "husky-gym[jax]" ({err})') from None
    return [{"sac": sbx.SAC, "tqc": sbx.TQC, "crossq": sbx.CrossQ}[algo]]


@dataclass(frozen=True)
class TrainedEnv:
    """The env a run was trained on, as far as its folder records it (None: not recorded)."""

    env_id: str | None
    env_kwargs: dict[str, Any] | None

    @classmethod
    def of(cls, path: str | Path) -> TrainedEnv:
        run = runs.run_folder_of(runs.resolve(path))
        return cls(runs.trained_env_id(run, gym.registry), runs.recorded_env_kwargs(run))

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
        model_path, stats_path = runs.model_files(runs.resolve(path))
        model = None
        errors = []
        classes = _model_classes(model_path)
        # A residual SBX model saves its entropy target with the residual cost's weight (a
        # pair, husky_gym.training.residual_sbx); the plain class loading it to act needs no
        # entropy target, so a number stands in.
        custom = {"target_entropy": 0.0} if runs.sbx_algo(model_path) else None
        for algo in classes:
            try:
                model = algo.load(str(model_path), device=device, custom_objects=custom)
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


__all__ = ["AgentPolicy", "EnvMismatchWarning", "TrainedEnv"]
