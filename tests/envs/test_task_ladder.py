"""The rungs of the narrow-path ladder: the 0.05 m line (a narrow stance to start from) and
scaled pushes."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401
from husky_gym import policies


def test_the_line_starts_within_its_width_and_the_pid_walks_it() -> None:
    env = gym.make("HuskyLine-v0")
    cfg = env.unwrapped.config
    assert (cfg.beam_width, cfg.stance_width) == (0.05, 0.03)
    env.reset(seed=0)
    feet_y = env.unwrapped.batch.measured.sim.foot_positions[0, :, 1]
    # The feet stand 3 cm apart (up to the reset noise: 0.01 rad on a 0.5 m leg is 5 mm),
    # inside the line's 2.5 cm half-width.
    assert np.abs(feet_y).max() < 0.025
    assert abs(np.abs(feet_y).mean() - 0.015) < 0.004
    pid = policies.make("pid", env)
    obs, info = env.reset(seed=1)
    pid.reset(1)
    for _ in range(1000):
        obs, _, terminated, truncated, info = env.step(pid.act(obs, info))
        assert not terminated, info["failure"]
    assert info["x_position"] > 1.5


def test_without_the_narrow_stance_the_line_is_left_at_once() -> None:
    env = gym.make("HuskyLine-v0", stance_width=None)
    env.reset(seed=0)
    steps, terminated = 0, False
    while not terminated and steps < 100:
        _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
        steps += 1
    assert terminated and info["failure"] == "left_beam" and steps < 50


def test_the_default_stance_is_the_keyframe_bit_for_bit() -> None:
    a = gym.make("HuskyNarrowPath-v1")
    b = gym.make("HuskyNarrowPath-v1", stance_width=None)
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    assert np.array_equal(oa, ob)


def test_push_scale_scales_every_push() -> None:
    forces = {}
    for scale in (1.0, 2.0):
        env = gym.make("HuskyNarrowPathPush-v2", push_scale=scale, base_thrust="pid")
        env.reset(seed=0)
        state = env.unwrapped.batch.state
        seen = []
        for _ in range(600):
            env.step(np.zeros(env.action_space.shape, np.float32))
            if state.push_force[0] != 0.0 and (not seen or seen[-1] != state.push_force[0]):
                seen.append(float(state.push_force[0]))
        forces[scale] = seen
    assert forces[1.0] and len(forces[1.0]) == len(forces[2.0])
    np.testing.assert_allclose(forces[2.0], 2.0 * np.array(forces[1.0]), rtol=1e-12)


@pytest.mark.parametrize("kwargs, match", [({"stance_width": 0.01}, "stance_width"),
                                           ({"push_scale": -1.0}, "push_scale")])
def test_bad_ladder_kwargs_name_themselves(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make("HuskyLine-v0", **kwargs)


def test_edf_tilt_reaches_the_model_and_the_allocation() -> None:
    env = gym.make("HuskyNarrowPath-v1", edf_tilt_deg=-15.0)
    batch = env.unwrapped.batch
    assert batch.robot.thruster.tilt_deg == -15.0
    # Inward tilt: the thrust lines pass farther from the trunk origin, a longer roll lever
    # (y cos t - z sin t = 0.222 m against 0.15 m) and a lateral force from the left/right
    # difference.
    full = batch.allocation.full_matrix
    np.testing.assert_allclose(abs(full[3, 1]), 0.15 * np.cos(np.radians(15.0))
                               + 0.30 * np.sin(np.radians(15.0)), rtol=1e-9)
    assert abs(full[1, 1]) > 0.2
    vertical = gym.make("HuskyNarrowPath-v1").unwrapped.batch.allocation.full_matrix
    assert not vertical[1].any()  # vertical EDFs: no lateral force
    with pytest.raises(ValueError, match="edf_tilt_deg"):
        gym.make("HuskyNarrowPath-v1", edf_tilt_deg=60.0)
