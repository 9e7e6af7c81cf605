"""Tests for husky_gym.locomotion.limits: saturation, rate limiting and argument validation."""

from __future__ import annotations

import numpy as np
import pytest

from husky_gym.locomotion.kinematics import DEFAULT_JOINT_LOWER, DEFAULT_JOINT_UPPER
from husky_gym.locomotion.limits import (
    DEFAULT_MAX_JOINT_SPEED,
    RateLimiter,
    rate_limit,
    saturate,
    within_limits,
)

LO, HI = DEFAULT_JOINT_LOWER, DEFAULT_JOINT_UPPER


def test_saturate_clips_to_ranges() -> None:
    rng = np.random.default_rng(0)
    q = rng.uniform(-4.0, 4.0, size=(1000, 4, 3))
    out = saturate(q)
    assert out.shape == q.shape
    assert (out >= LO).all() and (out <= HI).all()
    inside = (q >= LO) & (q <= HI)
    np.testing.assert_array_equal(out[inside], q[inside])  # in-range joints untouched
    np.testing.assert_array_equal(out[q < LO], np.broadcast_to(LO, q.shape)[q < LO])
    np.testing.assert_array_equal(out[q > HI], np.broadcast_to(HI, q.shape)[q > HI])
    assert within_limits(out).all()
    assert not within_limits(q).all()


def test_saturate_custom_and_open_limits() -> None:
    q = np.array([-5.0, 0.5, 5.0])
    np.testing.assert_array_equal(saturate(q, -1.0, 1.0), [-1.0, 0.5, 1.0])
    np.testing.assert_array_equal(
        saturate(q, [-np.inf, 0.0, 0.0], [0.0, 1.0, np.inf]), [-5, 0.5, 5]
    )
    assert within_limits([0.0, 1.0 + 1e-9, 0.0], -1.0, 1.0, tol=1e-8).all()


@pytest.mark.parametrize(
    ("args", "name"),
    [
        (([0.0, np.nan, 0.0],), "q"),
        (([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 1.0, 0.0]), "lower must be < upper"),
        (([0.0, 0.0, 0.0], [np.nan, 0.0, 0.0], [1.0, 1.0, 1.0]), "lower"),
        (([0.0, 0.0, 0.0], [0.0, 0.0], [1.0, 1.0]), "lower"),
        (([0.0, 0.0, 0.0], [[0.0] * 3] * 2, [1.0] * 3), "lower"),
    ],
)
def test_saturate_rejects_bad_arguments(args: tuple, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        saturate(*args)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_rate_limiter_bounds_hold_over_random_sequences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    dt = 0.002
    rate = rng.uniform(5.0, DEFAULT_MAX_JOINT_SPEED, size=3)
    limiter = RateLimiter(dt=dt, max_rate=rate)
    prev = limiter.reset(rng.uniform(LO, HI, size=(4, 3)))
    step = rate * dt
    reached = 0
    for _ in range(1500):
        kind = rng.integers(3)
        if kind == 0:  # wild targets, far outside the ranges
            target = rng.uniform(-10.0, 10.0, size=(4, 3))
        elif kind == 1:  # small moves that the limiter must pass through unchanged
            target = np.clip(prev + rng.uniform(-1.0, 1.0, size=(4, 3)) * step, LO, HI)
        else:  # moderate in-range jumps
            target = rng.uniform(LO, HI, size=(4, 3))
        cmd = limiter(target)
        assert (np.abs(cmd - prev) <= step * (1 + 1e-12)).all()
        assert (cmd >= LO).all() and (cmd <= HI).all()
        if kind == 1:
            np.testing.assert_allclose(cmd, target, rtol=0, atol=1e-15)
            reached += 1
        # Not over-conservative: each joint moves a full step or ends where it is told to be.
        wanted = np.clip(target, LO, HI)
        full_step = np.isclose(np.abs(cmd - prev), step)
        assert (full_step | np.isclose(cmd, wanted, rtol=0, atol=1e-12)).all()
        np.testing.assert_array_equal(limiter.last_command, cmd)
        prev = cmd
    assert reached > 300


def test_rate_limiter_converges_in_expected_ticks() -> None:
    limiter = RateLimiter(dt=0.01, q0=np.array([0.0, 0.0, 0.5]))
    target = np.array([0.5, -1.0, 2.0])
    ticks = int(np.ceil(np.max(np.abs(target - [0.0, 0.0, 0.5])) / (25.0 * 0.01)))
    for _ in range(ticks - 1):
        cmd = limiter(target)
    assert not np.allclose(cmd, target)
    np.testing.assert_allclose(limiter(target), target, atol=1e-12)


def test_rate_limiter_reset_saturates_and_returned_arrays_are_copies() -> None:
    limiter = RateLimiter(dt=0.01)
    start = limiter.reset([1.0, 0.0, 0.0])  # hf beyond 35 deg
    assert start[0] == pytest.approx(HI[0])
    cmd = limiter(np.array([1.0, 0.0, 0.0]))
    cmd[:] = 99.0  # must not leak into the limiter state
    assert limiter.last_command is not None and limiter.last_command[0] == pytest.approx(HI[0])
    np.testing.assert_allclose(limiter.max_step, np.full(3, 0.25))


def test_rate_limiter_per_leg_rates_broadcast() -> None:
    rates = np.array([[10.0], [20.0], [30.0], [40.0]])  # one speed per leg, shape (4, 1)
    limiter = RateLimiter(dt=0.01, max_rate=rates, q0=np.tile([0.0, 0.0, 1.0], (4, 1)))
    cmd = limiter(np.tile([0.5, 0.5, 2.0], (4, 1)))
    np.testing.assert_allclose(cmd - [0.0, 0.0, 1.0], np.broadcast_to(rates * 0.01, (4, 3)))


def test_rate_limit_function() -> None:
    out = rate_limit([1.0, -1.0, 0.001], [0.0, 0.0, 0.0], max_rate=10.0, dt=0.01)
    np.testing.assert_allclose(out, [0.1, -0.1, 0.001])
    np.testing.assert_allclose(rate_limit([5.0], [0.0], max_rate=np.inf, dt=0.01), [5.0])


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.01}, "dt"),
        ({"dt": np.nan}, "dt"),
        ({"dt": np.inf}, "dt"),
        ({"dt": "fast"}, "dt"),
        ({"dt": 0.01, "max_rate": 0.0}, "max_rate"),
        ({"dt": 0.01, "max_rate": -25.0}, "max_rate"),
        ({"dt": 0.01, "max_rate": [25.0, np.nan, 25.0]}, "max_rate"),
        ({"dt": 0.01, "max_rate": [25.0, 0.0, 25.0]}, "max_rate"),
        ({"dt": 0.01, "lower": [0.0, 0.0, 3.0]}, "lower must be < upper"),
        ({"dt": 0.01, "upper": [np.nan, 1.0, 1.0]}, "upper"),
        ({"dt": 0.01, "max_rate": [1.0, 2.0], "q0": np.zeros(3)}, "max_rate"),
        ({"dt": 0.01, "q0": [0.0, np.inf, 1.0]}, "q0"),
    ],
)
def test_rate_limiter_rejects_bad_arguments(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        RateLimiter(**kwargs)


def test_rate_limiter_call_errors() -> None:
    limiter = RateLimiter(dt=0.01)
    with pytest.raises(RuntimeError, match="reset"):
        limiter(np.zeros(3))
    limiter.reset(np.tile([0.0, 0.0, 1.0], (4, 1)))
    with pytest.raises(ValueError, match="q_target"):
        limiter(np.zeros(3))
    with pytest.raises(ValueError, match="q_target"):
        limiter(np.full((4, 3), np.nan))
    with pytest.raises(ValueError, match="dt"):
        rate_limit([0.0], [0.0], max_rate=1.0, dt=0.0)
    with pytest.raises(ValueError, match="q_prev"):
        rate_limit([0.0], [0.0, 1.0], max_rate=1.0, dt=0.1)


# -- batches of robots ---------------------------------------------------------------------------

@pytest.mark.parametrize("shape", [(5, 4, 3), (5, 12)])
def test_masked_reset_restarts_some_robots_and_leaves_the_others(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(4)
    limiter = RateLimiter(dt=0.01)  # (3,) ranges and one rate: they serve (N, 12) too
    bent = np.tile([0.0, 0.0, 1.0], (5, 4)).reshape(shape)  # knees at 1 rad
    start = limiter.reset(bent + rng.uniform(-0.3, 0.3, shape))
    for _ in range(5):
        cmd = limiter(start + rng.normal(0.0, 1.0, shape))
    mask = np.array([True, False, True, False, False])
    q0 = np.full(shape, np.nan)  # rows not reset are not read
    q0[mask] = 5.0  # beyond every upper limit: the reset saturates
    out = limiter.reset(q0, mask)
    np.testing.assert_array_equal(out[~mask], cmd[~mask])
    hi = np.broadcast_to(HI, (5, 4, 3)).reshape(shape)
    np.testing.assert_array_equal(out[mask], hi[mask])
    np.testing.assert_array_equal(limiter.last_command, out)
    # The next command moves from there, per robot.
    target = rng.normal(0.0, 1.0, shape)
    step = np.broadcast_to(limiter.max_step, shape)
    expected = np.clip(np.clip(target, out - step, out + step), np.broadcast_to(LO, (5, 4, 3))
                       .reshape(shape), hi)
    np.testing.assert_array_equal(limiter(target), expected)


def test_a_batch_is_limited_robot_by_robot() -> None:
    rng = np.random.default_rng(5)
    batch = RateLimiter(dt=0.01, q0=np.zeros((8, 12)))
    singles = [RateLimiter(dt=0.01, q0=np.zeros((1, 12))) for _ in range(8)]
    for _ in range(20):
        target = rng.normal(0.0, 1.0, (8, 12))
        out = batch(target)
        for k, single in enumerate(singles):
            np.testing.assert_array_equal(single(target[k : k + 1])[0], out[k])


def test_masked_reset_errors() -> None:
    limiter = RateLimiter(dt=0.01)
    with pytest.raises(ValueError, match="earlier reset"):
        limiter.reset(np.zeros((2, 12)), np.array([True, False]))
    limiter.reset(np.zeros((2, 12)))
    with pytest.raises(ValueError, match="mask"):
        limiter.reset(np.zeros((2, 12)), np.array([1, 0]))
    with pytest.raises(ValueError, match="mask"):
        limiter.reset(np.zeros((2, 12)), np.array([True]))
    with pytest.raises(ValueError, match="joint shape"):
        limiter.reset(np.zeros((2, 4, 3)), np.array([True, False]))
    with pytest.raises(ValueError, match="q0"):
        limiter.reset(np.full((2, 12), np.nan), np.array([True, False]))
    with pytest.raises(ValueError, match="max_rate"):
        RateLimiter(dt=0.01, max_rate=[1.0, 2.0]).reset(np.zeros((2, 12)))
