"""Baselines and trained agents behind one interface; ``make(name, env)`` builds any of them."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import gymnasium as gym

from husky_gym.policies.base import Policy
from husky_gym.policies.baselines import OpenLoopPolicy, RollPIDPolicy
from husky_gym.policies.erg import GovernedPolicy
from husky_gym.policies.mpc import MPCPolicy
from husky_gym.policies.shipped import shipped_agents

BASELINES: dict[str, Callable[[gym.Env], Policy]] = {
    OpenLoopPolicy.name: OpenLoopPolicy,
    RollPIDPolicy.name: RollPIDPolicy,
    MPCPolicy.name: MPCPolicy,
    # The explicit reference governor on the gait's speed (envs with speed_action=True).
    "mpc+erg": lambda env: GovernedPolicy(env, MPCPolicy(env)),
    "pid+erg": lambda env: GovernedPolicy(env, RollPIDPolicy(env)),
}


def make(name: str, env: gym.Env) -> Policy:
    """A policy for ``env``: a baseline or shipped agent by name, or a trained agent by run
    folder or model zip."""
    if name in BASELINES:
        return BASELINES[name](env)
    if name in shipped_agents() or name.endswith(".zip") or Path(name).is_dir():
        from husky_gym.policies.agent import AgentPolicy

        return AgentPolicy.load(name, env)
    raise ValueError(f"unknown policy {name!r}; available: {sorted(BASELINES)}, shipped "
                     f"agents {sorted(shipped_agents())}, a run folder or a model .zip")


__all__ = ["BASELINES", "GovernedPolicy", "MPCPolicy", "OpenLoopPolicy", "Policy", "RollPIDPolicy",
           "make"]
