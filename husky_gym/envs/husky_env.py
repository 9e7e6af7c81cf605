"""``HuskyEnv``: the Husky Carbon walking a Bezier trot, with thrust and foot corrections to learn.

A single env is a batch of one robot (``envs/batch.py``), on the same code as
``HuskyVectorEnv``; it never indexes MjData itself.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from husky_gym.envs.batch import HuskyBatch
from husky_gym.envs.config import EnvConfig
from husky_gym.envs.signals import FAILURES, REWARD_TERMS
from husky_gym.sim.render import display_available

_ONE = np.ones(1, dtype=bool)


class HuskyEnv(gym.Env):
    """Husky Carbon on flat ground or a narrow beam; see the README for the full tables.

    ## Action space
    ``Box(-1, 1, (k,))``, scaled inside. ``action_mode="wrench"`` (k = 3): the thruster wrench
    (vertical force Fz, roll torque Mx, pitch torque My in the trunk frame), added to the base
    wrench and scaled by ``wrench_scale``, then mapped to the four EDFs by bounded allocation
    (each EDF in [0, 20] N). ``"residual"`` (k = 12): foot offsets in the hip frames (x, y, z
    per leg, FR FL BR BL) scaled by ``residual_scale`` metres and added to the Bezier gait
    targets before IK. ``"wrench+residual"`` (default, k = 15): both, wrench first. With
    ``speed_action=True`` one more entry comes last: the gait's clock runs at
    ``gait_rate x (1 + a)`` (-1 stops the gait, 0 keeps its speed, 1 doubles it), the channel a
    reference governor (``mpc+erg``) or an agent uses to change the forward-speed reference.

    A zero action is the open-loop gait with the base thrust: with ``base_thrust="none"`` every
    EDF idles at ``bias_thrust`` (5 N by default), with ``"pid"`` the roll PID's thrust, with
    ``"mpc"`` the thrust MPC's (``husky_gym.control.thrust_mpc``, defaults): the wrench action
    is then a residual on top of a model-based controller.

    ## Observation space
    ``Box`` with finite bounds per group (readings beyond them are clipped), float64, groups
    in ``observation_structure`` (units in ``observation_units``): gravity in the trunk frame,
    roll and pitch, angular and linear velocity (trunk frame), 12 joint positions and
    velocities, sin/cos of the gait phase, foot contact flags, produced thrust, the previous
    action, and on the beam the lateral offset and heading relative to the path.

    ## Rewards
    reward = forward + alive + roll + cone + thrust + action_rate, each term in
    ``info["reward_<term>"]``: ``forward_reward_weight`` x forward velocity (m/s),
    ``healthy_reward`` per step, ``-roll_cost_weight`` x roll^2 (rad^2), ``-cone_cost_weight`` x
    sum over feet of the friction-cone cost (utilisation above 0.8 of mu, and slip),
    ``-thrust_cost_weight`` x sum (thrust / max)^2, ``-action_rate_cost_weight`` x
    ||a - a_prev||^2. ``info["cost"]`` is the number of feet violating the cone this step.

    ## Episode end
    Terminated with ``info["failure"]`` (None before) in ``FAILURES``: the state diverged, the
    trunk fell below ``min_trunk_clearance``, rose more than ``max_trunk_rise`` above its
    standing height (the four EDFs can lift 80 N against the robot's 43 N: a walking env is not
    a flying one), trunk or propulsion unit touched the scene, |roll| passed ``max_roll``, or a
    foot dropped off the beam. Truncation at 10 s is the registered TimeLimit.

    ## Version history
    - HuskyWalk-v1, HuskyNarrowPath-v1, HuskyNarrowPathPush-v2: the observation's
      ``previous_action`` is the action passed to the step that produced it (the ids as
      released showed the action of the step before, ``previous_action_delay=1``; they stay
      registered as they were). Every ``info`` has every key, ``failure`` included (None
      while the episode runs); a ``physics_diverged`` step reports the last finite state.
    - v1 (HuskyNarrowPathPush only): pushes of 8-12 N for 0.1 s, which the roll PID survives
      part of the time (v0's 20-30 N for 0.1-0.2 s carry every controller measured off the
      beam). All ids: a push lasts exactly ``push_duration`` (before, one 10 ms step more),
      and the episode ends when the thrust lifts the trunk ``max_trunk_rise`` above its
      standing height (``trunk_high``; before, a policy could fly along the path). Since:
      ``info["roll_error_rate"]``; with ``base_thrust="mpc"`` the MPC uses the lean rate and
      levels the trunk (agents trained on the earlier MPC base need retraining).
    - v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 100}


    def __init__(self, **kwargs: Any) -> None:
        self.config = cfg = EnvConfig.from_kwargs(**kwargs)
        self._rngs = [self.np_random]
        self.batch = HuskyBatch(cfg, 1, self._rngs)
        self._check_rendering(cfg)
        self.dt = self.batch.dt
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self.robot, self.scene = self.batch.robot, self.batch.scene
        self.table = self.batch.pipeline.scheduler.table
        self.allocation = self.batch.allocation
        self.cone_params = self.batch.cone_params
        self.max_thrust = self.batch.max_thrust
        self.mpc = self.batch.controller if cfg.base_thrust == "mpc" else None
        self.sim = self.batch.sim.robots[0]  # robot 0's named adapter (rendering, tests)
        self.layout = self.batch.layout
        self.on_path = self.batch.on_path
        self.observation_structure = dict(self.layout.structure)
        self.observation_units = dict(self.layout.units)
        self.action_space = spaces.Box(-1.0, 1.0, (cfg.action_size,), dtype=np.float32)
        self.observation_space = spaces.Box(self.layout.low, self.layout.high,
                                            dtype=np.float64)
        self.render_mode = cfg.render_mode
        self._renderer = None

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._rngs[0] = self.np_random
        obs, info = self.batch.reset(_ONE)
        if self.render_mode == "human":
            self.render()
        return obs[0], _row(info)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        a = self.batch.check_actions(a[None])
        obs, reward, terminated, info = self.batch.step(a)
        if self.render_mode == "human":
            self.render()
        return obs[0], float(reward[0]), bool(terminated[0]), False, _row(info)

    # -- rendering -------------------------------------------------------------------------------
    def _check_rendering(self, cfg: EnvConfig) -> None:
        """Declare the render modes that work on this machine and check the camera and size,
        so that a bad option fails at ``make`` and not in OpenGL at the first frame."""
        modes = list(self.metadata["render_modes"])
        if not display_available():
            modes.remove("human")  # a window needs a display; offscreen modes do not
            if cfg.render_mode == "human":
                raise ValueError("render_mode='human' opens a window and needs a display "
                                 "(DISPLAY or WAYLAND_DISPLAY); none is set. Use "
                                 "render_mode='rgb_array' for frames or videos.")
        self.metadata = {**self.metadata, "render_modes": modes}
        sim = self.batch.sim.robots[0]
        cameras = sim.camera_names()
        if cfg.camera_name is not None and cfg.camera_name not in cameras:
            raise ValueError(f"camera_name must be one of {cameras} or None (MuJoCo's free "
                             f"camera), got {cfg.camera_name!r}")
        sim.ensure_offscreen_size(cfg.width, cfg.height)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make()")
            return None
        if self._renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            self._renderer = MujocoRenderer(self.sim.model, self.sim.data,
                                            width=self.config.width, height=self.config.height,
                                            camera_name=self.config.camera_name)
        return self._renderer.render(self.render_mode)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- pickling: the renderer holds an OpenGL context and is rebuilt on demand ------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state


def _row(info: dict[str, Any]) -> dict[str, Any]:
    """Robot 0's info from the batch's: scalars as numpy scalars, per-foot values as arrays."""
    return {key: (value[0].copy() if value.ndim > 1 else value[0]) for key, value in info.items()}


__all__ = ["FAILURES", "REWARD_TERMS", "HuskyEnv"]
