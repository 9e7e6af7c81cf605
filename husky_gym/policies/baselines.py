"""Baselines over the env's own action space: the open-loop gait and the thesis' roll PID."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from husky_gym.control.roll_pid import RollPID, RollPIDGains
from husky_gym.control.stabilize import Stabilize, StabilizeGains
from husky_gym.policies.thrust import ThrustPolicy, husky_thrust_env


class OpenLoopPolicy:
    """Zero action: the Bezier gait as scheduled, thrust at the env's base (bias or PID); for
    one robot or a batch's (N, size) observations."""

    name = "open-loop"

    def __init__(self, env: gym.Env | gym.vector.VectorEnv) -> None:
        space = (env.single_action_space if isinstance(env, gym.vector.VectorEnv)
                 else env.action_space)
        self._shape, self._dtype = space.shape, space.dtype

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        batch = np.shape(observation)[:-1]
        return np.zeros(batch + self._shape, dtype=self._dtype)


class RollPIDPolicy(ThrustPolicy):
    """The roll PID expressed as a wrench action on top of the env's base thrust.

    Reads the inverted-pendulum roll error from ``info["roll_error"]`` and the roll rate from
    the observation's gyro (``ThrustPolicy``); the same ``RollPID`` as ``base_thrust="pid"``,
    biased at the env's ``bias_thrust``.
    """

    name = "pid"

    def __init__(self, env: gym.Env, gains: RollPIDGains | None = None) -> None:
        husky = husky_thrust_env(env, self.name)
        cfg, batch = husky.config, husky.batch

        def controller(n: int) -> RollPID:
            return RollPID(gains or RollPIDGains(), batch.max_thrust, batch.dt, n=n,
                           bias_thrust_n=cfg.bias_thrust)

        super().__init__(env, self.name, controller)


class StabilizePolicy(ThrustPolicy):
    """A flight controller's "Stabilize" (attitude hold on roll, pitch and yaw, mixed onto the
    EDFs as on an X quadrotor) as a wrench action: the lab's Pixhawk set-up, the same
    ``Stabilize`` as ``base_thrust="stabilize"``, its throttle at the env's ``bias_thrust``.
    Reads roll and yaw from ``info``, pitch and the gyro from the observation."""

    name = "stabilize"

    def __init__(self, env: gym.Env, gains: StabilizeGains | None = None) -> None:
        husky = husky_thrust_env(env, self.name)
        cfg, batch = husky.config, husky.batch

        def controller(n: int) -> Stabilize:
            return Stabilize.for_thrusters(batch.robot.thruster, batch.dt, n, cfg.bias_thrust,
                                           gains)

        super().__init__(env, self.name, controller)
