"""``HuskyVectorEnv``: N Husky robots in one process, a native Gymnasium vector env.

Made by ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` (or by default,
since every id registers it as its ``vector_entry_point``). It is the same batch as ``HuskyEnv``
(``envs/batch_step.py``), so robot i seeded with s + i equals ``gym.make(id)`` reset with seed
s + i.

Autoreset: ``AutoresetMode.SAME_STEP``. A robot whose episode ends (terminated, or truncated after
``max_episode_steps``) is reset within the same ``step``: the returned observation and info are
its new episode's first ones, and ``info["final_obs"]`` / ``info["final_info"]`` hold the last
ones, masked by ``info["_final_obs"]`` / ``info["_final_info"]``, as Gymnasium's own vector envs
do in this mode. Every info key is present for every robot on every step, with its ``_key``
mask (all True).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from husky_gym.envs.batch_step import HuskyBatch
from husky_gym.envs.config import EnvConfig
from husky_gym.envs.task import STEP_INFO_KEYS


def _count(name: str, value: object, low: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
            or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _with_masks(info: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in info.items():
        out[key] = value
        out[f"_{key}"] = mask
    return out


class HuskyVectorEnv(gym.vector.VectorEnv):
    """N robots of one Husky env id; see the module doc and ``HuskyEnv`` for the task.

    Args:
        num_envs: robots in the batch (>= 1).
        max_episode_steps: truncation length in steps (the id's registered length when made by
            ``gym.make_vec``); None: no truncation.
        threads: C threads that step MuJoCo (1: the calling thread only).
        **kwargs: the env kwargs of ``HuskyEnv`` (``EnvConfig``).
    """

    metadata = {"render_modes": ["rgb_array", "depth_array"], "render_fps": 100,
                "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None,
                 threads: int = 1, **kwargs: Any) -> None:
        self.num_envs = _count("num_envs", num_envs, 1)
        if max_episode_steps is not None:
            max_episode_steps = _count("max_episode_steps", max_episode_steps, 1)
        self.max_episode_steps = max_episode_steps
        self.threads = _count("threads", threads, 1)
        self.config = cfg = EnvConfig.from_kwargs(**kwargs)
        if cfg.render_mode == "human":
            raise ValueError("HuskyVectorEnv renders robot 0 offscreen: render_mode must be "
                             f"'rgb_array', 'depth_array' or None, got {cfg.render_mode!r}")
        self._rngs = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self.batch = HuskyBatch(cfg, self.num_envs, self._rngs, threads=self.threads)
        self.batch.sim.robot(0).ensure_offscreen_size(cfg.width, cfg.height)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.batch.dt))}
        layout = self.batch.layout
        self.observation_structure = dict(layout.structure)
        self.single_action_space = spaces.Box(-1.0, 1.0, (cfg.action_size,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.single_observation_space = spaces.Box(layout.low, layout.high, dtype=np.float64)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = cfg.render_mode
        self._renderer = None
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._all = np.ones(self.num_envs, dtype=bool)
        self._started = False

    # -- seeding and reset ----------------------------------------------------------------------
    def _seed(self, seed: int | list[int | None] | None) -> None:
        if seed is None:
            return
        seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, (int, np.integer)) \
            else list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed must be an int or a list of {self.num_envs} seeds, got "
                             f"{len(seeds)}")
        for i, s in enumerate(seeds):
            if s is not None:
                self._rngs[i] = seeding.np_random(int(s))[0]

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every robot (robot i seeded with ``seed + i``), or the robots of
        ``options["reset_mask"]`` ((N,) bool)."""
        self._seed(seed)
        mask = self._all
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(f"options['reset_mask'] must have shape ({self.num_envs},), "
                                 f"got {mask.shape}")
        if not self._started and not mask.all():
            raise ValueError("the first reset must reset every robot: options['reset_mask'] "
                             "must be all True (or left out)")
        obs, info = self.batch.reset(mask)
        self._elapsed[mask] = 0
        self._started = True
        return obs, _with_masks(info, self._all)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = self.batch.check_actions(actions)
        obs, reward, terminated, info = self.batch.step(a)
        self._elapsed += 1
        truncated = (self._elapsed >= self.max_episode_steps if self.max_episode_steps
                     else np.zeros(self.num_envs, dtype=bool))
        done = terminated | truncated
        if done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = obs[i].copy()
            final_info = _with_masks(info, done)
            obs, reset_info = self.batch.reset(done)
            self._elapsed[done] = 0
            for key in STEP_INFO_KEYS:  # the others' rows are the step's already
                reset_info[key] = _rows_where(done, reset_info[key], info[key])
            info = _with_masks(reset_info, self._all)
            info.update(final_obs=final_obs, _final_obs=done, final_info=final_info,
                        _final_info=done)
        else:
            info = _with_masks(info, self._all)
        return obs, reward, terminated, truncated, info

    # -- rendering and closing --------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """A frame of robot 0."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to "
                            "make_vec()")
            return None
        sim = self.batch.sim.robot(0)  # the frame shows the state now
        if self._renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            self._renderer = MujocoRenderer(sim.model, sim.data, width=self.config.width,
                                            height=self.config.height,
                                            camera_name=self.config.camera_name)
        return self._renderer.render(self.render_mode)

    def close_extras(self, **kwargs: Any) -> None:
        # A constructor that raised (bad kwargs) leaves an env without them; Gymnasium's
        # VectorEnv.__del__ closes it all the same.
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None
        if getattr(self, "batch", None) is not None:
            self.batch.sim.close()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state


def _rows_where(mask: np.ndarray, new: np.ndarray, old: np.ndarray) -> np.ndarray:
    return np.where(mask.reshape((-1,) + (1,) * (old.ndim - 1)), new, old)


__all__ = ["HuskyVectorEnv"]
