"""``husky_gym.control.push_limits``: the combined capture bound reduces to its one-mechanism
bounds and orders its per-episode ceilings as the physics says it must."""

from __future__ import annotations

import numpy as np
import pytest

from husky_gym.control import push_limits as pl
from husky_gym.envs import EPISODE_S, PUSHES


def _episodes(half_width_m: float, push_scale: float, step: bool = True) -> float:
    return pl.episode_ceiling(half_width_m, push_scale, 0.5, PUSHES, EPISODE_S, step=step,
                              episodes=4000)


def test_the_combined_bound_is_the_pendulum_bound_without_a_step() -> None:
    one = pl.bounds(0.0, pl.BIAS_FZ_N, 0.05)
    no_step = pl.capture_ceiling(0.05, np.array([0.0, 0.2]), step=False)
    np.testing.assert_allclose(no_step, one["pendulum_ns"], rtol=1e-12)


def test_a_later_landing_and_a_narrower_path_capture_less() -> None:
    delays = np.linspace(0.0, 0.25, 6)
    beam = pl.capture_ceiling(0.05, delays)
    line = pl.capture_ceiling(0.025, delays)
    assert np.all(np.diff(beam) < 0) and np.all(line < beam)
    # An immediate landing at the edge adds the whole stepping bound to the lean's, unless
    # stopping the robot's momentum within the half-width needs more friction than the feet have.
    one = pl.bounds(0.0, pl.BIAS_FZ_N, 0.05)
    m = pl.HROM(pl.RobotParams(), options=pl.HROMOptions(ground=False)).mass_kg
    stop = np.sqrt(2 * m * pl.MU * (m * pl.GRAVITY_MPS2 - pl.BIAS_FZ_N) * 0.05)
    assert beam[0] == pytest.approx(min(one["pendulum_ns"] + one["stepping_ns"], stop),
                                    rel=1e-9)
    # The best constant thrust can only do as well or better than the bias thrust.
    assert np.all(pl.capture_ceiling(0.05, delays, best_thrust=True) >= beam - 1e-12)


def test_episode_ceilings_fall_with_the_push_rung() -> None:
    rates = [_episodes(0.05, k) for k in (1.0, 1.5, 2.0)]
    assert rates[0] == 1.0 and rates[1] == 1.0  # 0.8-1.8 N s: inside 1.86 N s at any delay
    assert 0.2 < rates[2] < 0.5  # 1.6-2.4 N s: 33 % in the docs' 100,000 episodes
    assert _episodes(0.05, 1.5, step=False) < 0.25
