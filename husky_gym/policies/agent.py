"""Trained stable-baselines3 agents behind the policy interface, with their VecNormalize stats.

``AgentPolicy.load(path, env)`` accepts a shipped agent's name (``husky_gym.policies.shipped``),
a run folder (its best model if present, else the final one) or a model zip; the observation
statistics saved beside the model are applied to every observation, as during training. Spaces
that do not match the env fail with a clear message.
"""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from husky_gym.policies.shipped import resolve

_ALGOS = ("PPO", "SAC")


def _resolve(path: Path) -> tuple[Path, Path | None]:
    """Model zip and its statistics file (or None) for a run folder or a zip."""
    if path.is_dir():
        for model, stats in (("best_model.zip", "best_vecnormalize.pkl"),
                             ("model.zip", "vecnormalize.pkl")):
            if (path / model).is_file():
                stats_path = path / stats
                return path / model, stats_path if stats_path.is_file() else None
        raise ValueError(f"{path} holds neither best_model.zip nor model.zip")
    if path.suffix != ".zip" or not path.is_file():
        raise ValueError(f"a policy path must be a run folder or a model .zip, got {path}")
    from husky_gym.training.trainer import vecnormalize_for

    return path, vecnormalize_for(path)


def training_env_kwargs(path: str | Path) -> dict[str, Any]:
    """The env kwargs a run was trained with (its config.yml), {} for a zip outside a run."""
    path = resolve(path)
    if path.is_dir():
        run = path
    else:
        run = path.parent.parent if path.parent.name == "checkpoints" else path.parent
    config = run / "config.yml"
    if not config.is_file():
        return {}
    import yaml

    return dict((yaml.safe_load(config.read_text()) or {}).get("env_kwargs") or {})


class AgentPolicy:
    """A trained agent: normalises the observation like training did, then acts greedily."""

    def __init__(self, model: Any, env: gym.Env, obs_mean: np.ndarray | None = None,
                 obs_var: np.ndarray | None = None, clip_obs: float = 10.0,
                 epsilon: float = 1e-8, name: str = "agent") -> None:
        self.model = model
        self.name = name
        for what, theirs, ours in (("observation", model.observation_space,
                                    env.observation_space),
                                   ("action", model.action_space, env.action_space)):
            if theirs.shape != ours.shape:
                raise ValueError(f"{name}: the model's {what} space has shape {theirs.shape}, "
                                 f"the env's {ours.shape}; it was trained on another env or "
                                 "action_mode")
        self.obs_mean, self.obs_var = obs_mean, obs_var
        self.clip_obs, self.epsilon = clip_obs, epsilon

    @classmethod
    def load(cls, path: str | Path, env: gym.Env, device: str = "cpu") -> AgentPolicy:
        from stable_baselines3 import PPO, SAC

        model_path, stats_path = _resolve(resolve(path))
        model = None
        errors = []
        for algo in (PPO, SAC):
            try:
                model = algo.load(str(model_path), device=device)
                break
            except (zipfile.BadZipFile, EOFError) as err:
                raise ValueError(f"{model_path} is corrupt: {err}") from err
            except (KeyError, ValueError, TypeError, RuntimeError) as err:
                errors.append(f"{algo.__name__}: {err}")
        if model is None:
            raise ValueError(f"{model_path} is not a {'/'.join(_ALGOS)} model ({errors})")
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
        return cls(model, env, mean, var, clip_obs, epsilon, name=str(path))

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
