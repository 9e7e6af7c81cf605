"""The one interface of baselines and trained agents: ``reset(seed)`` and ``act(obs, info)``.

A policy acts over its env's own action space and reads only the observation and ``info`` (never
MjData), so anything a baseline does an agent could learn, and evaluation treats them alike.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    name: str

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (controllers clear their state)."""

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The action for this step, inside the env's action space."""
