"""The thrust MPC as a policy over the env's own (wrench) action space.

Each control step ``MPCPolicy`` runs one update of ``husky_gym.control.thrust_mpc.ThrustMPC``
(model, QP and its options documented there) on the observation and ``info`` (never MjData),
through ``ThrustPolicy``: phi is the inverted-pendulum roll error ``info["roll_error"]`` and its
rate ``info["roll_error_rate"]``; pitch comes from the observation's ``roll_pitch`` group, the
pitch rate from ``angular_velocity``, the produced thrust from ``thrust`` (x ``max_thrust``) and
the trunk roll for the levelling loop from ``info["roll"]``.
"""

from __future__ import annotations

import gymnasium as gym

from husky_gym.control.mpc import MPCParams
from husky_gym.control.thrust_mpc import (
    DISCRETIZATIONS,
    INPUT_SPACES,
    LEVEL_GAIN_PER_S,
    LEVEL_LIMIT_RAD,
    ThrustMPC,
    default_params,
)
from husky_gym.policies.thrust import ThrustPolicy, husky_thrust_env


class MPCPolicy(ThrustPolicy):
    """Linear MPC of the attitude on the thruster wrench (``ThrustMPC`` for the env).

    ``params``, ``inputs``, ``pendulum``, ``model_lag``, ``discretization``,
    ``relinearize``, ``level_gain_per_s`` and ``level_limit_rad`` are ``ThrustMPC``'s; the
    bias, the EDF lag and the control period come from the env's ``bias_thrust``,
    ``thrust_lag`` and ``dt``.

    Args:
        env: a Husky env (or vector env) with ``action_mode`` "wrench" or "wrench+residual"
            and ``base_thrust="none"`` (the MPC is the whole thrust controller).

    Attributes:
        controller: the ``ThrustMPC`` (its ``diagnostics``, ``timing``, ``fallbacks``).
    """

    name = "mpc"

    def __init__(self, env: gym.Env, params: MPCParams | None = None, *, inputs: str = "edf",
                 pendulum: bool = True, model_lag: bool = True, discretization: str = "zoh",
                 relinearize: bool = False, level_gain_per_s: float = LEVEL_GAIN_PER_S,
                 level_limit_rad: float = LEVEL_LIMIT_RAD) -> None:
        husky = husky_thrust_env(env, self.name)
        cfg, batch = husky.config, husky.batch

        def controller(n: int) -> ThrustMPC:
            return ThrustMPC(batch.robot, float(cfg.bias_thrust), float(cfg.thrust_lag),
                             params, inputs=inputs, pendulum=pendulum, model_lag=model_lag,
                             discretization=discretization, relinearize=relinearize,
                             level_gain_per_s=level_gain_per_s,
                             level_limit_rad=level_limit_rad, control_period_s=float(batch.dt),
                             n=n)

        super().__init__(env, self.name, controller)

    # The controller's diagnostics, read through the policy.
    @property
    def diagnostics(self):
        return self.controller.diagnostics

    @property
    def fallbacks(self) -> int:
        return int(self.controller.fallbacks.sum())

    @property
    def episode_fallbacks(self) -> int:
        return int(self.controller.episode_fallbacks.sum())


class SteppingMPCPolicy(MPCPolicy):
    """``mpc+step``: the thrust MPC on an env whose gait steps, ``foot_placement="capture"``.

    The MPC picks the wrench as ``mpc`` does; the legs land each swing foot at half the
    capture point of the CoM's lateral velocity, kept inside the beam (``PathPlacement``). The
    stepping is the env's, so the policy's foot residuals stay 0 and the evaluation makes the
    env with ``ENV_KWARGS`` (``husky_gym.policies.BASELINE_ENV_KWARGS``).
    """

    name = "mpc+step"
    ENV_KWARGS = {"foot_placement": "capture"}

    def __init__(self, env: gym.Env, params: MPCParams | None = None, **options) -> None:
        placement = husky_thrust_env(env, self.name).config.foot_placement
        if placement != "capture":
            raise ValueError("the mpc+step policy steps through the env's gait: make the env "
                             f"with foot_placement='capture' (got {placement!r})")
        super().__init__(env, params, **options)


__all__ = ["DISCRETIZATIONS", "INPUT_SPACES", "MPCPolicy", "SteppingMPCPolicy",
           "default_params"]
