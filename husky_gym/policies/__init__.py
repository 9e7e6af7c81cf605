"""Baselines and trained agents behind one interface; ``make(name, env)`` builds any of them."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym

from husky_gym.policies.base import Policy
from husky_gym.policies.baselines import OpenLoopPolicy, RollPIDPolicy, StabilizePolicy
from husky_gym.policies.erg import GovernedPolicy
from husky_gym.policies.mpc import MPCPolicy, SteppingMPCPolicy
from husky_gym.runs import shipped_agents

BASELINES: dict[str, Callable[[gym.Env], Policy]] = {
    OpenLoopPolicy.name: OpenLoopPolicy,
    RollPIDPolicy.name: RollPIDPolicy,
    MPCPolicy.name: MPCPolicy,
    # The thrust MPC with the gait stepping to the capture point inside the beam.
    SteppingMPCPolicy.name: SteppingMPCPolicy,
    StabilizePolicy.name: StabilizePolicy,
    # The explicit reference governor on the gait's speed (envs with speed_action=True).
    "mpc+erg": lambda env: GovernedPolicy(env, MPCPolicy(env)),
    "pid+erg": lambda env: GovernedPolicy(env, RollPIDPolicy(env)),
}

# What a baseline needs of the env beyond the evaluation's kwargs (its own stepping gait).
BASELINE_ENV_KWARGS: dict[str, dict[str, Any]] = {
    SteppingMPCPolicy.name: SteppingMPCPolicy.ENV_KWARGS,
}


def allowed_names() -> str:
    """What a policy name may be, in words, for error messages."""
    return (f"a baseline {sorted(BASELINES)}, a shipped agent {sorted(shipped_agents())}, "
            "a run folder or a model .zip (or an exported TorchScript actor .pt)")


def check_name(name: Any, argument: str = "name") -> str:
    """``name`` as a string if it can name a policy (a baseline, a shipped agent, an existing run
    folder or a path ending in .zip or .pt), else a ValueError naming ``argument`` and what is
    allowed. Path objects are accepted as paths."""
    if isinstance(name, os.PathLike):
        name = os.fspath(name)
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"{argument} must be a non-empty policy name: {allowed_names()}; "
                         f"got {name!r}")
    if name in BASELINES or name in shipped_agents() or name.endswith((".zip", ".pt")) \
            or Path(name).is_dir():
        return name
    if "/" in name or os.sep in name:
        raise ValueError(f"policy {name!r}: no such run folder; {argument} must be "
                         f"{allowed_names()}")
    raise ValueError(f"unknown policy {name!r}; {argument} must be {allowed_names()}")


def make(name: str | os.PathLike, env: gym.Env) -> Policy:
    """A policy for ``env``: a baseline or shipped agent by name, a trained agent by run
    folder or model zip, or an exported TorchScript actor (``husky_gym.policies.exported``: a
    ``.pt`` file, or a run folder of the RLlib backend). A trained agent compares ``env`` (its
    id and ``config``) with the env it was trained on: different spaces raise a ValueError,
    other differences that change what the agent sees or does warn
    (``husky_gym.policies.agent.EnvMismatchWarning``)."""
    name = check_name(name)
    if name in BASELINES:
        return BASELINES[name](env)
    from husky_gym.policies.exported import ExportedPolicy, actor_path

    if actor_path(name) is not None:
        return ExportedPolicy.load(name, env)
    from husky_gym.policies.agent import AgentPolicy

    return AgentPolicy.load(name, env)


__all__ = ["BASELINES", "BASELINE_ENV_KWARGS", "GovernedPolicy", "MPCPolicy", "OpenLoopPolicy",
           "Policy", "RollPIDPolicy", "StabilizePolicy", "SteppingMPCPolicy", "allowed_names",
           "check_name", "make"]
