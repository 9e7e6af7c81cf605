"""The batched evaluation path (vector envs) gives the one-at-a-time path's episodes exactly."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401
from husky_gym import evaluation, policies
from husky_gym.evaluation import (
    EnvSpec,
    batchable,
    evaluate,
    run_batch,
    run_episode,
    runner,
)

ENV = "HuskyNarrowPathPush-v2"
TIMED = "control_time_us"  # a wall-clock measurement: the one field that may differ


def _fields(episode: evaluation.Episode) -> dict:
    return {k: v for k, v in dataclasses.asdict(episode).items() if k != TIMED}


def _assert_same(one: list, batched: list) -> None:
    assert [(e.policy, e.env, e.seed) for e in one] == [(e.policy, e.env, e.seed)
                                                         for e in batched]
    for a, b in zip(one, batched):
        fa, fb = _fields(a), _fields(b)
        for key in fa:
            assert type(fa[key]) is type(fb[key]), (a.policy, a.seed, key)
            assert fa[key] == fb[key], (a.policy, a.seed, key, fa[key], fb[key])
        assert np.isfinite(b.control_time_us) and b.control_time_us > 0


@pytest.mark.filterwarnings("ignore::husky_gym.policies.agent.EnvMismatchWarning")
@pytest.mark.parametrize(("name", "steps", "seeds"), [
    ("open-loop", 109, [0, 1, 2, 3]),
    ("pid", 150, [0, 1, 2]),
    ("mpc", 150, [0, 1, 2]),
    ("ppo-narrowpath-push", 60, [0, 1]),
])
def test_batched_episodes_equal_one_at_a_time(name: str, steps: int, seeds: list[int],
                                              monkeypatch) -> None:
    monkeypatch.setattr(runner, "BATCH_SIZE", 3)  # 4 seeds: two vector envs of 2
    spec = EnvSpec(ENV, {"max_episode_steps": steps})
    assert batchable(name)
    one = evaluate([name], [spec], seeds, progress=False, batched=False)
    batched = evaluate([name], [spec], seeds, progress=False, batched=True)
    _assert_same(one, batched)
    assert all(e.steps <= steps for e in batched)


def test_run_batch_records_each_robot_until_its_own_end() -> None:
    """Robots ending on different steps (terminated, truncated) each keep only their episode."""
    kwargs = {"max_episode_steps": 109}
    env = gym.make(ENV, **kwargs)
    policy = policies.make("open-loop", env)
    seeds = [5, 6, 7, 8]
    one = [run_episode(env, policy, s)[0] for s in seeds]
    vec = gym.make_vec(ENV, num_envs=len(seeds), vectorization_mode="vector_entry_point",
                       **kwargs)
    batched = run_batch(vec, policy, seeds)
    vec.close()
    env.close()
    _assert_same(one, batched)
    assert max(e.steps for e in batched) == 109


def test_governed_policies_stay_one_at_a_time() -> None:
    assert not batchable("mpc+erg") and not batchable("pid+erg")
    assert batchable("mpc") and batchable("ppo-narrowpath-push")


def test_run_batch_needs_a_seed_per_robot() -> None:
    vec = gym.make_vec(ENV, num_envs=2, vectorization_mode="vector_entry_point")
    env = gym.make(ENV)
    with pytest.raises(ValueError, match="2 robots need 2 seeds"):
        run_batch(vec, policies.make("open-loop", env), [0])
    vec.close()
    env.close()
