"""A thrust policy with the explicit reference governor on the gait's speed (``mpc+erg``).

``GovernedPolicy`` runs any thrust policy (``mpc``, ``pid``) for the wrench and sets the env's
speed entry (``speed_action=True``) from ``husky_gym.control.erg.SpeedGovernor``: each step
the governor reads the feet's friction-cone utilisation (``info["cone_utilisation"]``) and
contact flags (observation group ``foot_contacts``) and returns the applied speed reference v;
the action's last entry is v - 1 (the gait's clock runs at ``gait_rate x v``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from husky_gym.control.erg import ERGParams, SpeedGovernor
from husky_gym.policies.base import Policy


class GovernedPolicy:
    """``inner`` for the thrust, the speed governor for the gait's speed reference."""

    def __init__(self, env: gym.Env, inner: Policy, params: ERGParams | None = None) -> None:
        husky = env.unwrapped
        cfg = getattr(husky, "config", None)
        if cfg is None or not hasattr(husky, "table"):
            raise ValueError(f"expected a Husky environment, got {type(husky).__name__}")
        if not cfg.speed_action:
            raise ValueError(f"{inner.name}+erg sets the gait's speed: make the env with "
                             "speed_action=True (one more action entry)")
        self.inner = inner
        self.name = f"{inner.name}+erg"
        self.governor = SpeedGovernor(husky.table.period_s / cfg.gait_rate, husky.dt, params)
        self._contact = husky.layout.slices["foot_contacts"]

    def reset(self, seed: int | None = None) -> None:
        self.inner.reset(seed)
        self.governor.reset()

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        action = np.array(self.inner.act(observation, info), copy=True)
        contact = np.asarray(observation[self._contact]) > 0.5
        v = self.governor.update(info["cone_utilisation"], contact)
        action[-1] = v - 1.0
        return action


__all__ = ["GovernedPolicy"]
