"""``HuskySB3VecEnv``: a ``HuskyVectorEnv`` as a stable-baselines3 ``VecEnv``.

SB3's vector-env convention differs from Gymnasium's: ``reset()`` returns observations only,
``step_wait`` returns a list of per-robot info dicts, and a robot whose episode ended reports its
last observation in ``info["terminal_observation"]`` and a time-limit end in
``info["TimeLimit.truncated"]``. The wrapped env already resets finished robots in the same step
(``AutoresetMode.SAME_STEP``), which is what SB3 expects. Episode returns and lengths for the
logger come from wrapping this in ``VecMonitor`` (``make_sb3_vec_env`` does).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from husky_gym.envs.vector_env import HuskyVectorEnv


def _rows(info: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Per-robot dicts from a Gymnasium vector info (masks and final_* left out)."""
    keys = [k for k in info if not k.startswith("_") and not k.startswith("final_")]
    return [{k: info[k][i] for k in keys} for i in range(n)]


class HuskySB3VecEnv(VecEnv):
    """SB3 view of a ``HuskyVectorEnv``; see the module doc."""

    def __init__(self, env: HuskyVectorEnv) -> None:
        self.env = env
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self.render_mode = env.render_mode
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seeds = self._seeds
        seed = None if all(s is None for s in seeds) else list(seeds)
        options = self._options[0] if self._options and self._options[0] else None
        obs, info = self.env.reset(seed=seed, options=options)
        self.reset_infos = _rows(info, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, reward, terminated, truncated, info = self.env.step(self._actions)
        dones = terminated | truncated
        infos = _rows(info, self.num_envs)
        if dones.any():
            finals = _rows(info["final_info"], self.num_envs)
            for i in np.flatnonzero(dones):
                final = finals[i]
                final["terminal_observation"] = info["final_obs"][i]
                final["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                infos[i] = final
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [self.env.render()]

    def render(self, mode: str | None = None) -> np.ndarray | None:
        return self.env.render()

    def _targets(self, indices: Any) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The vector env's attribute, once per robot asked for (they share one object)."""
        value = getattr(self.env, attr_name)
        return [value for _ in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        if self._targets(indices) != list(range(self.num_envs)):
            raise ValueError("set_attr applies to every robot of the batch at once")
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        result = getattr(self.env, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._targets(indices)]


def make_sb3_vec_env(env_id: str, n_envs: int, seed: int | None = None,
                     env_kwargs: dict[str, Any] | None = None, threads: int = 1) -> VecEnv:
    """``n_envs`` robots of ``env_id`` in one process, as SB3 trains on them (with VecMonitor)."""
    import gymnasium as gym

    import husky_gym  # noqa: F401  (registers the ids)

    vec = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
                       threads=threads, **(env_kwargs or {}))
    env = HuskySB3VecEnv(vec)
    if seed is not None:
        env.seed(seed)
    return VecMonitor(env)


__all__ = ["HuskySB3VecEnv", "make_sb3_vec_env"]
