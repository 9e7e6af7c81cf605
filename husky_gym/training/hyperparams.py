"""Hyperparameters in RL Zoo's format: one YAML file per algorithm, keyed by env id.

Each entry may hold ``n_timesteps``, ``policy``, ``n_envs``, ``normalize`` (bool, or a
``dict(...)`` string of VecNormalize arguments), ``policy_kwargs`` (a ``dict(...)`` string),
``env_kwargs`` and any keyword of the algorithm's constructor.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ALGOS = ("ppo", "sac")
HYPERPARAMS_DIR = Path(__file__).resolve().parents[2] / "hyperparams"
_SPECIAL = ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "policy_kwargs",
            "env_wrapper", "frame_stack", "callback")


@dataclass
class Hyperparams:
    """One env id's settings, split into what the trainer uses and the algorithm's kwargs."""

    n_timesteps: int
    policy: str = "MlpPolicy"
    n_envs: int = 1
    normalize: dict[str, Any] | None = None  # VecNormalize kwargs, or None for no normalising
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)


def parse_dict_string(text: str, what: str) -> dict[str, Any]:
    """A ``dict(a=1, b=[2, 3])`` string (RL Zoo's format) as a dict, without ``eval``."""
    try:
        node = ast.parse(text.strip(), mode="eval").body
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "dict" \
                and not node.args:
            return {kw.arg: _literal(kw.value) for kw in node.keywords}
        value = ast.literal_eval(node)
        if isinstance(value, dict):
            return value
    except (SyntaxError, ValueError) as err:
        raise ValueError(f"{what} must be a dict(...) string of literals, got {text!r}: "
                         f"{err}") from err
    raise ValueError(f"{what} must be a dict(...) string of literals, got {text!r}")


def _literal(node: ast.expr) -> Any:
    if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "dict":
        return {kw.arg: _literal(kw.value) for kw in node.keywords}
    return ast.literal_eval(node)


def load(algo: str, env_id: str, path: Path | None = None) -> Hyperparams:
    """The entry for ``env_id`` in ``path`` (default ``hyperparams/<algo>.yml``)."""
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    path = HYPERPARAMS_DIR / f"{algo}.yml" if path is None else Path(path)
    if not path.is_file():
        raise ValueError(f"hyperparameter file {path} does not exist")
    table = yaml.safe_load(path.read_text()) or {}
    if env_id not in table:
        raise ValueError(f"{path} has no entry for {env_id!r}; it has {sorted(table)}")
    entry = dict(table[env_id])
    if "n_timesteps" not in entry:
        raise ValueError(f"{path}: {env_id} needs n_timesteps")
    normalize = entry.get("normalize", False)
    if isinstance(normalize, str):
        normalize = parse_dict_string(normalize, "normalize")
    elif normalize is True:
        normalize = {"norm_obs": True, "norm_reward": True}
    else:
        normalize = None
    policy_kwargs = entry.get("policy_kwargs", {})
    if isinstance(policy_kwargs, str):
        policy_kwargs = parse_dict_string(policy_kwargs, "policy_kwargs")
    env_kwargs = entry.get("env_kwargs", {}) or {}
    unsupported = [k for k in ("env_wrapper", "frame_stack", "callback") if k in entry]
    if unsupported:
        raise ValueError(f"{path}: {env_id} uses {unsupported}, which train.py does not support")
    return Hyperparams(
        n_timesteps=int(float(entry["n_timesteps"])),
        policy=entry.get("policy", "MlpPolicy"),
        n_envs=int(entry.get("n_envs", 1)),
        normalize=normalize,
        env_kwargs=dict(env_kwargs),
        policy_kwargs=policy_kwargs,
        algo_kwargs={k: v for k, v in entry.items() if k not in _SPECIAL},
    )
