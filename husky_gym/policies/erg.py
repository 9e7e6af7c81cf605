"""A thrust policy with the explicit reference governor on the gait's speed (``mpc+erg``).

``GovernedPolicy`` runs any thrust policy (``mpc``, ``pid``) for the wrench and sets the env's
speed entry (``speed_action=True``) from ``husky_gym.control.erg.SpeedGovernor``: each step
the governor reads the feet's friction-cone utilisation (``info["cone_utilisation"]``) and
contact flags (observation group ``foot_contacts``) and returns the applied speed reference v;
the action's last entry is v - 1 (the gait's clock runs at ``gait_rate x v``). In an env with
a speed command (``speed_command``) the governor scales the clock that walks at the commanded
speed instead of the nominal one: v x c(v_cmd) - 1, c from ``CLOCK_FOR_SPEED``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from husky_gym.control.erg import ERGParams, SpeedGovernor
from husky_gym.policies.base import Policy

# Forward speed (m/s) of the open-loop gait on the 0.1 m beam under the thrust MPC at clocks of
# 0.5-1.5 x nominal (``python experiments/speed_clock.py``, 8 seeded robots, 10 s): the feed-
# forward map from a commanded speed to the clock, interpolated linearly, held at the ends.
CLOCK_FOR_SPEED = ((0.5, 0.101), (0.75, 0.143), (1.0, 0.185), (1.25, 0.282), (1.5, 0.453))


def clock_for_speed(speed_mps: np.ndarray | float) -> np.ndarray:
    """The gait clock (x nominal) that walks at ``speed_mps``, from ``CLOCK_FOR_SPEED``."""
    clocks, speeds = np.array(CLOCK_FOR_SPEED).T
    return np.interp(speed_mps, speeds, clocks)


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
        self._commanded = cfg.has_speed_command

    def reset(self, seed: int | None = None) -> None:
        self.inner.reset(seed)
        self.governor.reset()

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        action = np.array(self.inner.act(observation, info), copy=True)
        contact = np.asarray(observation[self._contact]) > 0.5
        v = self.governor.update(info["cone_utilisation"], contact)
        clock = float(clock_for_speed(info["speed_command"])) if self._commanded else 1.0
        action[-1] = v * clock - 1.0
        return action


__all__ = ["CLOCK_FOR_SPEED", "GovernedPolicy", "clock_for_speed"]
