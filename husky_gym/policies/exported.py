"""Exported actors behind the policy interface: TorchScript files of ``husky_gym.policies.export``.

The same file a robot computer runs (``action = module(obs)``, observation normalisation and
action bounds inside) acts in evaluation, with only torch: an agent exported from a
stable-baselines3 run, or a run of the RLlib backend (``train.py --backend rllib``), whose run
folder holds ``best_actor.pt`` (its best evaluation) and ``actor.pt`` (the final actor) and
whose checkpoints each have ``checkpoints/actor_<steps>_steps.pt``. A name is exported when it
is a ``.pt`` file, or a run folder with such an actor and no stable-baselines3 model zip.

The env is checked as for ``AgentPolicy``: observation and action sizes must match the
file's, and a run folder's recorded env id and kwargs (args.yml, config.yml) are compared with
the env's (``EnvMismatchWarning``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from husky_gym import runs

ACTOR_FILES = ("best_actor.pt", "actor.pt")  # a run folder's actors, preferred first


def actor_path(name: str | os.PathLike) -> Path | None:
    """The TorchScript actor that ``name`` stands for, or None when it names none: a ``.pt``
    file, or a run folder holding ``best_actor.pt`` / ``actor.pt`` and no SB3 model zip."""
    path = runs.resolve(os.fspath(name))
    if path.suffix == ".pt":
        return path
    if path.is_dir() and not any((path / m).is_file() for m in runs.MODEL_FILES):
        for file in ACTOR_FILES:
            if (path / file).is_file():
                return path / file
    return None


class ExportedPolicy:
    """A TorchScript actor acting on float64 observations, as the exported file computes."""

    def __init__(self, module: Any, metadata: dict[str, Any], env: gym.Env, name: str,
                 trained: Any = None) -> None:
        self.module = module
        self.metadata = metadata
        self.name = name
        differences = trained.differences(env) if trained is not None else []
        obs_dim = int(np.prod(env.observation_space.shape))
        action_dim = int(np.prod(env.action_space.shape))
        mismatched = [f"the actor's {what} size is {theirs}, the env's {ours}"
                      for what, theirs, ours in (("observation", metadata.get("obs_dim"), obs_dim),
                                                 ("action", metadata.get("action_dim"),
                                                  action_dim))
                      if theirs is not None and int(theirs) != ours]
        from husky_gym.policies.agent import check_fit

        check_fit("actor", name, mismatched, differences)

    @classmethod
    def load(cls, name: str | os.PathLike, env: gym.Env) -> ExportedPolicy:
        import torch

        from husky_gym.policies.agent import TrainedEnv

        path = actor_path(name)
        if path is None or not path.is_file():
            raise ValueError(f"actor {name}: no such TorchScript file (a run folder of the "
                             "RLlib backend holds best_actor.pt or actor.pt)")
        extra = {runs.METADATA_FILE: ""}
        try:
            module = torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
        except (RuntimeError, ValueError) as err:
            raise ValueError(f"actor {path} is not a TorchScript file ({err})") from err
        try:
            metadata = json.loads(extra[runs.METADATA_FILE] or "{}")
        except json.JSONDecodeError as err:
            raise ValueError(f"actor {path}: its {runs.METADATA_FILE} is not JSON ({err})") from err
        module.eval()
        return cls(module, metadata, env, name=os.fspath(name), trained=TrainedEnv.of(path))

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        import torch

        with torch.no_grad():
            obs = torch.as_tensor(np.asarray(observation, dtype=np.float64))
            return self.module(obs).numpy()


__all__ = ["ACTOR_FILES", "ExportedPolicy", "actor_path"]
