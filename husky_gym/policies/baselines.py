"""Baselines over the env's own action space: the open-loop gait and the thesis' roll PID."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from husky_gym.control.roll_pid import RollPID, RollPIDGains


def husky_thrust_env(env: gym.Env, policy: str) -> Any:
    """The Husky env under ``env`` if a thrust controller can act on it, else a clear error.

    A thrust policy is the whole thrust controller: it needs the wrench in the action and no
    controller of the env's own underneath.
    """
    base = env.unwrapped
    if not all(hasattr(base, a) for a in ("allocation", "layout", "config")):
        raise ValueError(f"expected a Husky environment, got {type(base).__name__}")
    cfg = base.config
    if not cfg.uses_wrench:
        raise ValueError(f"the {policy} policy acts on the thrust wrench; the env's action_mode "
                         f"is {cfg.action_mode!r} (use 'wrench' or 'wrench+residual')")
    if cfg.base_thrust != "none":
        raise ValueError(f"the {policy} policy needs base_thrust='none' (the env would add its "
                         f"own controller on top), got {cfg.base_thrust!r}")
    return base


class OpenLoopPolicy:
    """Zero action: the Bezier gait as scheduled, thrust at the env's base (bias or PID)."""

    name = "open-loop"

    def __init__(self, env: gym.Env) -> None:
        self._zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        return self._zero.copy()


class RollPIDPolicy:
    """The roll PID expressed as a wrench action on top of the env's base thrust.

    Reads the inverted-pendulum roll error from ``info["roll_error"]`` and the roll rate from
    the observation's gyro; its four EDF forces become a wrench through the env's allocation.
    """

    name = "pid"

    def __init__(self, env: gym.Env, gains: RollPIDGains | None = None) -> None:
        husky = husky_thrust_env(env, self.name)
        cfg = husky.config
        self.pid = RollPID(gains or RollPIDGains(), husky.max_thrust, husky.dt)
        self.allocation = husky.allocation
        self.base_wrench = husky.allocation.wrench(np.full(4, cfg.bias_thrust))
        self.scale = np.asarray(cfg.wrench_scale, dtype=float)
        self.gyro = husky.layout.slices["angular_velocity"]
        self.size = cfg.action_size
        self.dtype = env.action_space.dtype

    def reset(self, seed: int | None = None) -> None:
        self.pid.reset()

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        thrust = self.pid.command(float(info["roll_error"]), float(observation[self.gyro][0]))[0]
        wrench = self.allocation.wrench(thrust)
        action = np.zeros(self.size)
        with np.errstate(divide="ignore", invalid="ignore"):
            action[:3] = np.where(self.scale > 0, (wrench - self.base_wrench) / self.scale, 0.0)
        return np.clip(action, -1.0, 1.0).astype(self.dtype)
