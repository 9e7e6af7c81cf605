"""Baselines and trained agents behind one interface; ``make(name, env)`` builds any of them."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym

from husky_gym.policies.base import Policy
from husky_gym.policies.baselines import OpenLoopPolicy, RollPIDPolicy

BASELINES: dict[str, Callable[[gym.Env], Policy]] = {
    OpenLoopPolicy.name: OpenLoopPolicy,
    RollPIDPolicy.name: RollPIDPolicy,
}


def make(name: str, env: gym.Env) -> Policy:
    """A policy by name for ``env`` (its action space, its allocation)."""
    if name not in BASELINES:
        raise ValueError(f"unknown policy {name!r}; available: {sorted(BASELINES)}")
    return BASELINES[name](env)


__all__ = ["BASELINES", "OpenLoopPolicy", "Policy", "RollPIDPolicy", "make"]
