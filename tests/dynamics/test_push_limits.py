"""``benchmarks/push_limits.py``'s combined capture bound reduces to its one-mechanism bounds and
orders its per-episode ceilings as the physics says it must."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("push_limits")


def test_the_combined_bound_is_the_pendulum_bound_without_a_step(bench) -> None:
    one = bench.bounds(0.0, bench.BIAS_FZ_N, 0.05)
    no_step = bench.capture_ceiling(0.05, np.array([0.0, 0.2]), step=False)
    np.testing.assert_allclose(no_step, one["pendulum_ns"], rtol=1e-12)


def test_a_later_landing_and_a_narrower_path_capture_less(bench) -> None:
    delays = np.linspace(0.0, 0.25, 6)
    beam = bench.capture_ceiling(0.05, delays)
    line = bench.capture_ceiling(0.025, delays)
    assert np.all(np.diff(beam) < 0) and np.all(line < beam)
    # An immediate landing at the edge adds the whole stepping bound to the lean's, unless
    # stopping the robot's momentum within the half-width needs more friction than the feet have.
    one = bench.bounds(0.0, bench.BIAS_FZ_N, 0.05)
    m = bench.HROM(bench.RobotParams(), options=bench.HROMOptions(ground=False)).mass_kg
    stop = np.sqrt(2 * m * bench.MU * (m * bench.GRAVITY_MPS2 - bench.BIAS_FZ_N) * 0.05)
    assert beam[0] == pytest.approx(min(one["pendulum_ns"] + one["stepping_ns"], stop),
                                    rel=1e-9)
    # The best constant thrust can only do as well or better than the bias thrust.
    assert np.all(bench.capture_ceiling(0.05, delays, best_thrust=True) >= beam - 1e-12)


def test_episode_ceilings_fall_with_the_push_rung(bench) -> None:
    rates = [bench.episode_ceiling(0.05, k, 0.5, episodes=4000) for k in (1.0, 1.5, 2.0)]
    assert rates[0] == 1.0 and rates[1] == 1.0  # 0.8-1.8 N s: inside 1.86 N s at any delay
    assert 0.2 < rates[2] < 0.5  # 1.6-2.4 N s: 33 % in the docs' 100,000 episodes
    assert bench.episode_ceiling(0.05, 1.5, 0.5, step=False, episodes=4000) < 0.25
