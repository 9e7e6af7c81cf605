"""A thrust controller as a policy: the roll PID and the thrust MPC over the wrench action.

``ThrustPolicy`` forms the controllers' ``BalanceInput`` from the observation and ``info``
(never MjData), runs the same controller objects the envs use under ``base_thrust``, and turns
the four EDF forces into the env's normalised wrench action ``(w - bias_wrench) / wrench_scale``
through the env's allocation, clipped to [-1, 1]; the foot residuals (and a speed entry) stay 0.
That conversion lives here only.

Observation and info may be one robot's, (size,) and scalars, or a batch's, (N, size) and
(N, ...) arrays (a vector env's info): the controller then runs on N robots at once.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from husky_gym.control.protocol import BalanceInput, ThrustController


def husky_thrust_env(env: gym.Env | gym.vector.VectorEnv, policy: str) -> Any:
    """The Husky env (or vector env) under ``env`` if a thrust controller can act on it, else a
    clear error. A thrust policy is the whole thrust controller: it needs the wrench in the
    action and no controller of the env's own underneath."""
    base = env.unwrapped
    if not all(hasattr(base, a) for a in ("batch", "config")):
        raise ValueError(f"expected a Husky environment, got {type(base).__name__}")
    cfg = base.config
    if not cfg.uses_wrench:
        raise ValueError(f"the {policy} policy acts on the thrust wrench; the env's action_mode "
                         f"is {cfg.action_mode!r} (use 'wrench' or 'wrench+residual')")
    if cfg.base_thrust != "none":
        raise ValueError(f"the {policy} policy needs base_thrust='none' (the env would add its "
                         f"own controller on top), got {cfg.base_thrust!r}")
    return base


class ThrustPolicy:
    """``make_controller(n)`` builds the controller for n robots; see the module doc."""

    def __init__(self, env: gym.Env | gym.vector.VectorEnv, name: str,
                 make_controller: Callable[[int], ThrustController]) -> None:
        self.name = name
        husky = husky_thrust_env(env, name)
        batch = husky.batch
        cfg = husky.config
        self._make_controller = make_controller
        self.controller = make_controller(1)
        slices = batch.layout.slices
        self._rp, self._gyro, self._thrust = (slices["roll_pitch"], slices["angular_velocity"],
                                              slices["thrust"])
        self.max_thrust = float(batch.max_thrust)
        self.allocation = batch.allocation  # the env's: torques about the trunk origin
        self.bias_wrench = self.allocation.wrench(np.full(4, float(cfg.bias_thrust)))
        self.scale = batch.wrench_scale  # (Fz, Mx, My[, Mz]) of wrench action 1
        self.size = cfg.action_size
        self.dtype = (env.single_action_space if isinstance(env, gym.vector.VectorEnv)
                      else env.action_space).dtype

    def reset(self, seed: int | None = None) -> None:
        self.controller.reset()

    def balance(self, observation: np.ndarray, info: dict[str, Any]) -> BalanceInput:
        """The controller's input from a batch's (N, size) observation and info."""
        rp, gyro = observation[:, self._rp], observation[:, self._gyro]

        def column(key: str) -> np.ndarray:
            return np.asarray(info[key], dtype=np.float64).reshape(-1)

        return BalanceInput(roll=column("roll"), pitch=rp[:, 1].copy(),
                            roll_rate=gyro[:, 0].copy(), pitch_rate=gyro[:, 1].copy(),
                            yaw=column("yaw"), yaw_rate=gyro[:, 2].copy(),
                            roll_error=column("roll_error"),
                            roll_error_rate=column("roll_error_rate"),
                            thrust=observation[:, self._thrust] * self.max_thrust)

    def wrench_action(self, thrust: np.ndarray) -> np.ndarray:
        """(N, k) actions whose wrench part makes the env produce ``thrust`` (N, 4)."""
        action = np.zeros((thrust.shape[0], self.size))
        with np.errstate(divide="ignore", invalid="ignore"):
            action[:, :self.scale.size] = np.where(self.scale > 0,
                                     (self.allocation.wrench(thrust) - self.bias_wrench)
                                     / self.scale, 0.0)
        return np.clip(action, -1.0, 1.0).astype(self.dtype)

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        obs = np.asarray(observation, dtype=np.float64)
        batched = obs.ndim == 2
        obs = obs if batched else obs[None]
        if self.controller.n != obs.shape[0]:  # a batch of another size: a fresh controller
            self.controller = self._make_controller(obs.shape[0])
        action = self.wrench_action(self.controller(self.balance(obs, info)))
        return action if batched else action[0]


__all__ = ["ThrustPolicy", "husky_thrust_env"]
