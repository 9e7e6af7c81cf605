"""``HuskyEnv``: the Husky Carbon walking a Bezier trot, with thrust and foot corrections to learn.

A single env is a batch of one robot (``envs/batch_step.py``), on the same code as
``HuskyVectorEnv``; it never indexes MjData itself.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from husky_gym.envs.batch_step import HuskyBatch
from husky_gym.envs.config import EnvConfig
from husky_gym.envs.task import FAILURES, REWARD_TERMS
from husky_gym.sim.adapter import HuskySim
from husky_gym.sim.render import display_available

_ONE = np.ones(1, dtype=bool)


class HuskyEnv(gym.Env):
    """The Husky Carbon walking the open-loop Bezier gait, with thrust and foot corrections to
    learn; on flat ground or a 0.1 m beam, with pushes and domain randomisation as kwargs.

    The action (``Box(-1, 1)``) is the thruster wrench added to the base thrust
    (``base_thrust``) and foot offsets added to the gait's targets, so a zero action walks the
    open-loop gait. Keyword arguments are ``EnvConfig``'s. The docs' page of each registered id
    has the action, observation, reward, termination, info and argument tables (generated from
    ``EnvConfig``, the observation layout and ``envs.task``) and the version history.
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
        sim = self.batch.sim.robot(0)
        cameras = sim.camera_names()
        if cfg.camera_name is not None and cfg.camera_name not in cameras:
            raise ValueError(f"camera_name must be one of {cameras} or None (MuJoCo's free "
                             f"camera), got {cfg.camera_name!r}")
        sim.ensure_offscreen_size(cfg.width, cfg.height)

    @property
    def sim(self) -> HuskySim:
        """The robot's named adapter, its MjData a copy of the simulation's now (reads,
        rendering; writes to it do not reach the simulation)."""
        return self.batch.sim.robot(0)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make()")
            return None
        sim = self.sim  # the frame shows the state now
        if self._renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            self._renderer = MujocoRenderer(sim.model, sim.data,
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
