"""Roll PID: signs, limits and the inverted-pendulum error, without MuJoCo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_gym.control.roll_pid import (
    RollPID,
    RollPIDGains,
    inverted_pendulum_roll,
    inverted_pendulum_roll_rate,
)

RIGHT, LEFT = [0, 2], [1, 3]  # FR, BR and FL, BL


def test_inverted_pendulum_roll_sign_and_value() -> None:
    support = np.zeros(3)
    assert inverted_pendulum_roll(np.array([0.0, 0.0, 0.5]), support) == 0.0
    # CoM on the right (-y) of the support: positive, like a positive trunk roll.
    lean = inverted_pendulum_roll(np.array([0.0, -0.05, 0.5]), support)
    assert lean == pytest.approx(math.atan2(0.05, 0.5))


@pytest.mark.parametrize("seed", range(5))
def test_roll_rate_is_the_derivative_of_the_roll(seed: int) -> None:
    rng = np.random.default_rng(seed)
    com, support = rng.normal(0.0, 0.05, 3) + [0.0, 0.0, 0.5], rng.normal(0.0, 0.02, 3)
    com_v, support_v = rng.normal(0.0, 0.3, 3), rng.normal(0.0, 0.1, 3)
    h = 1e-6
    numeric = (inverted_pendulum_roll(com + h * com_v, support + h * support_v)
               - inverted_pendulum_roll(com - h * com_v, support - h * support_v)) / (2 * h)
    rate = inverted_pendulum_roll_rate(com, com_v, support, support_v)
    assert rate == pytest.approx(numeric, rel=1e-6, abs=1e-9)
    # Only the relative motion counts: moving CoM and support together leaves the lean.
    assert inverted_pendulum_roll_rate(com, support_v, support, support_v) == 0.0


def test_roll_rate_of_a_sideways_com_is_minus_speed_over_height() -> None:
    # CoM above the support moving towards +y at 0.2 m/s, 0.5 m up: the lean (positive
    # towards -y) falls at 0.2 / 0.5 rad/s; coincident points give 0, not a division by 0.
    rate = inverted_pendulum_roll_rate(np.array([0.0, 0.0, 0.5]), np.array([0.0, 0.2, 0.0]),
                                       np.zeros(3), np.zeros(3))
    assert rate == pytest.approx(-0.4)
    assert inverted_pendulum_roll_rate(np.zeros(3), np.ones(3), np.zeros(3), np.zeros(3)) == 0.0


def test_zero_error_gives_the_bias_on_every_edf() -> None:
    pid = RollPID(RollPIDGains(bias_thrust_n=6.0), max_thrust_n=20.0, dt=0.01)
    np.testing.assert_allclose(pid(0.0, 0.0), 6.0)


def test_positive_roll_raises_the_right_side() -> None:
    pid = RollPID(RollPIDGains(ki_n_per_rad_s=0.0, kd_ns_per_rad=0.0), 20.0, 0.01)
    thrust = pid(0.02, 0.0)
    u = 500.0 * 0.02
    np.testing.assert_allclose(thrust[RIGHT] - thrust[LEFT], u / 2)
    np.testing.assert_allclose(thrust.sum(), 4 * 5.0)  # the bias total is kept


def test_limits_hold_and_the_difference_wins_over_the_bias() -> None:
    pid = RollPID(RollPIDGains(bias_thrust_n=2.0), 20.0, 0.01)
    rng = np.random.default_rng(0)
    for error, rate in rng.normal(0.0, 0.3, size=(500, 2)):
        thrust = pid(float(error), float(rate))
        assert np.all(thrust >= 0.0) and np.all(thrust <= 20.0)
    # A demand beyond the bias shifts the level up instead of cutting the difference.
    thrust = pid.distribute(16.0)
    np.testing.assert_allclose(thrust[RIGHT], 4.0 + 4.0)
    np.testing.assert_allclose(thrust[LEFT], 0.0)
    # Beyond what the EDFs can do: full span, one side off, the other at the limit.
    np.testing.assert_allclose(pid.distribute(-1e3)[LEFT], 20.0)
    np.testing.assert_allclose(pid.distribute(-1e3)[RIGHT], 0.0)


def test_integral_is_clamped_and_reset() -> None:
    gains = RollPIDGains(kp_n_per_rad=0.0, kd_ns_per_rad=0.0, ki_n_per_rad_s=100.0,
                         integral_limit_rad_s=0.05)
    pid = RollPID(gains, 20.0, 0.01)
    for _ in range(1000):
        u = pid.differential(1.0, 0.0)
    assert u == pytest.approx(100.0 * 0.05)
    pid.reset()
    assert pid.differential(0.0, 0.0) == 0.0


def test_derivative_from_differences_when_no_rate_is_given() -> None:
    gains = RollPIDGains(kp_n_per_rad=0.0, ki_n_per_rad_s=0.0, kd_ns_per_rad=10.0)
    pid = RollPID(gains, 20.0, 0.01)
    assert pid.differential(0.0) == 0.0
    assert pid.differential(0.01) == pytest.approx(10.0 * 0.01 / 0.01)


@pytest.mark.parametrize(
    ("make", "parameter"),
    [
        (lambda: RollPIDGains(kp_n_per_rad=-1.0), "kp_n_per_rad"),
        (lambda: RollPIDGains(kd_ns_per_rad=float("nan")), "kd_ns_per_rad"),
        (lambda: RollPID(RollPIDGains(), max_thrust_n=-1.0, dt=0.01), "max_thrust_n"),
        (lambda: RollPID(RollPIDGains(), max_thrust_n=20.0, dt=0.0), "dt"),
        (lambda: RollPID(RollPIDGains(bias_thrust_n=30.0), 20.0, 0.01), "bias_thrust_n"),
    ],
)
def test_bad_arguments_name_the_parameter(make, parameter: str) -> None:
    with pytest.raises(ValueError, match=parameter):
        make()
