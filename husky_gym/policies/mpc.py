"""The thrust MPC as a policy over the env's own (wrench) action space.

Each control step ``MPCPolicy`` reads the observation and ``info`` (never MjData), forms the
state of ``husky_gym.control.thrust_mpc.ThrustMPC`` (model, QP and its options documented
there), runs one update and turns the four EDF forces into the env's normalised wrench action
``(w - bias_wrench) / wrench_scale`` through the env's allocation, clipped to [-1, 1] (the foot
residuals, if any, stay 0).

State: phi is the inverted-pendulum roll error ``info["roll_error"]`` and its rate
``info["roll_error_rate"]``; pitch comes from the observation's ``roll_pitch`` group, the pitch
rate from ``angular_velocity`` and the produced thrust from ``thrust`` (x ``max_thrust``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from husky_gym.control.mpc import MPCParams
from husky_gym.control.thrust_mpc import (
    DISCRETIZATIONS,
    INPUT_SPACES,
    LEVEL_GAIN_PER_S,
    LEVEL_LIMIT_RAD,
    ThrustMPC,
    default_params,
)
from husky_gym.policies.baselines import husky_thrust_env


class MPCPolicy:
    """Linear MPC of the attitude on the thruster wrench (``ThrustMPC`` for the env).

    Args:
        env: a Husky env with ``action_mode`` "wrench" or "wrench+residual" and
            ``base_thrust="none"`` (the MPC is the whole thrust controller).
        params, inputs, pendulum, model_lag, discretization, relinearize, level_gain_per_s,
            level_limit_rad: as ``ThrustMPC``; the bias, the EDF lag and the control period come
            from the env's ``bias_thrust``, ``thrust_lag`` and ``dt``.

    Attributes:
        controller: the ``ThrustMPC`` (its ``diagnostics``, ``timing``, ``fallbacks``).
    """

    name = "mpc"

    def __init__(self, env: gym.Env, params: MPCParams | None = None, *, inputs: str = "edf",
                 pendulum: bool = True, model_lag: bool = True, discretization: str = "zoh",
                 relinearize: bool = False, level_gain_per_s: float = LEVEL_GAIN_PER_S,
                 level_limit_rad: float = LEVEL_LIMIT_RAD) -> None:
        husky = husky_thrust_env(env, self.name)
        cfg = husky.config
        self.controller = ThrustMPC(husky.robot, float(cfg.bias_thrust), float(cfg.thrust_lag),
                                    params, inputs=inputs, pendulum=pendulum,
                                    model_lag=model_lag, discretization=discretization,
                                    relinearize=relinearize, level_gain_per_s=level_gain_per_s,
                                    level_limit_rad=level_limit_rad,
                                    control_period_s=float(husky.dt))
        layout = husky.layout.slices
        self._rp, self._gyro, self._thrust = (layout["roll_pitch"], layout["angular_velocity"],
                                              layout["thrust"])
        self.max_thrust = float(husky.max_thrust)
        self.allocation = husky.allocation  # the env's: torques about the trunk origin
        self.bias_wrench = self.allocation.wrench(np.full(4, float(cfg.bias_thrust)))
        self.scale = np.asarray(cfg.wrench_scale, dtype=float)
        self.size = cfg.action_size
        self.dtype = env.action_space.dtype

    # The controller's diagnostics, read through the policy.
    @property
    def diagnostics(self):
        return self.controller.diagnostics

    @property
    def fallbacks(self) -> int:
        return self.controller.fallbacks

    @property
    def episode_fallbacks(self) -> int:
        return self.controller.episode_fallbacks

    def reset(self, seed: int | None = None) -> None:
        self.controller.reset()

    def state(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The controller's state from the observation and info (see the module doc)."""
        obs = np.asarray(observation, dtype=float)
        rp, gyro = obs[self._rp], obs[self._gyro]
        return self.controller.state(float(info["roll_error"]), rp[1],
                                     float(info["roll_error_rate"]), gyro[1],
                                     obs[self._thrust] * self.max_thrust)

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        forces = self.controller.thrust(self.state(observation, info), float(info["roll"]))
        w_env = self.allocation.wrench(forces)
        action = np.zeros(self.size)
        with np.errstate(divide="ignore", invalid="ignore"):
            action[:3] = np.where(self.scale > 0, (w_env - self.bias_wrench) / self.scale, 0.0)
        return np.clip(action, -1.0, 1.0).astype(self.dtype)


__all__ = ["DISCRETIZATIONS", "INPUT_SPACES", "MPCPolicy", "default_params"]
