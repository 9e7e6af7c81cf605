"""The timed loop the env-speed benchmarks share: step an env through given actions.

A single env (``gym.make``) is reset when an episode ends; a vector env resets its own robots
(SAME_STEP autoreset).
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np


def step_through(env: Any, actions: np.ndarray) -> float:
    """Step ``env`` once per row of ``actions``; the wall time, s."""
    vector = isinstance(env, gym.vector.VectorEnv)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if not vector and (terminated or truncated):
            env.reset()
    return time.perf_counter() - start
