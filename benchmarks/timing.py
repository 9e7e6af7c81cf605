"""The timing the speed benchmarks share: an env stepped through given actions, the median of
repeated blocks of calls, and the bare-physics reference every ratio is taken against.

The scripts of this folder import it as a sibling module (``from timing import ...``): Python
puts a script's own folder first on the import path.

- ``step_through``: one timed run of an env; a single env (``gym.make``) is reset when an
  episode ends, a vector env resets its own robots (SAME_STEP autoreset).
- ``env_steps_per_second``: aggregate robot steps/s of an env under random actions, the median
  of repeated runs, each from ``reset(seed=repeat)``.
- ``per_call_s``: the median over blocks of the wall time per call of a function.
- ``bare_step_s`` / ``mj_steps_per_second``: single-threaded ``mj_step`` of one MjData in one
  call of ``nstep`` steps from the keyframe (caches hot): the physics limit an env's
  N x frame_skip x bare time / step time ratio is measured against.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

BARE_STEPS = 20_000


def step_through(env: Any, actions: np.ndarray) -> float:
    """Step ``env`` once per row of ``actions``; the wall time, s."""
    vector = isinstance(env, gym.vector.VectorEnv)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if not vector and (terminated or truncated):
            env.reset()
    return time.perf_counter() - start


def random_actions(env: Any, steps: int, seed: int = 0) -> np.ndarray:
    """``steps`` uniform actions in [-1, 1] of the env's action shape, float32."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (steps, *env.action_space.shape)).astype(np.float32)


def env_steps_per_second(env: Any, n: int, batch_steps: int, repeats: int) -> float:
    """Aggregate robot steps/s of ``n`` robots: median of ``repeats`` runs of ``batch_steps``
    env steps of random actions (one fixed draw), each from ``reset(seed=repeat)``."""
    actions = random_actions(env, batch_steps)
    rates = []
    for r in range(repeats):
        env.reset(seed=r)
        rates.append(n * batch_steps / step_through(env, actions))
    return statistics.median(rates)


def per_call_s(fn: Callable[[], object], repeats: int, inner: int,
               prepare: Callable[[], object] | None = None) -> float:
    """Median over ``repeats`` blocks of the time per call of ``inner`` calls of ``fn``, s,
    after one warm-up call; ``prepare`` runs before each block, outside the timed region."""
    fn()
    blocks = []
    for _ in range(repeats):
        if prepare is not None:
            prepare()
        start = time.perf_counter()
        for _ in range(inner):
            fn()
        blocks.append((time.perf_counter() - start) / inner)
    return statistics.median(blocks)


def bare_step_s(model: mujoco.MjModel, data: mujoco.MjData | None = None,
                steps: int = BARE_STEPS) -> float:
    """Seconds per ``mj_step`` of ``steps`` steps in one call, from the first keyframe (or the
    default state when the model has none)."""
    data = mujoco.MjData(model) if data is None else data
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    else:
        mujoco.mj_resetData(model, data)
    start = time.perf_counter()
    mujoco.mj_step(model, data, nstep=steps)
    return (time.perf_counter() - start) / steps


def mj_steps_per_second(model: mujoco.MjModel, steps: int = BARE_STEPS,
                        repeats: int = 5) -> float:
    """The bare ``mj_step`` rate, steps/s: the median of ``repeats`` runs on one MjData."""
    data = mujoco.MjData(model)
    return statistics.median(1.0 / bare_step_s(model, data, steps) for _ in range(repeats))


def ant_model() -> mujoco.MjModel:
    """Gymnasium's Ant-v5 model, the reference the Husky's rates are set beside."""
    import gymnasium.envs.mujoco as gym_mujoco

    return mujoco.MjModel.from_xml_path(str(Path(gym_mujoco.__file__).parent / "assets/ant.xml"))


def seconds(fn: Callable[[], object]) -> float:
    """Wall time of one call of ``fn``, s."""
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def learn_rate(model: Any, warmup_steps: int, steps: int) -> float:
    """Env steps/s of an SB3-style ``model.learn(steps)`` after ``model.learn(warmup_steps)``
    outside the timing (imports, JAX compilation, the first update)."""
    model.learn(warmup_steps)
    return steps / seconds(lambda: model.learn(steps, reset_num_timesteps=False))
