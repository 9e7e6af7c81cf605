"""Roll PID: signs, limits and the inverted-pendulum error, without MuJoCo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_gym.control.roll_pid import RollPID, RollPIDGains, inverted_pendulum_roll

RIGHT, LEFT = [0, 2], [1, 3]  # FR, BR and FL, BL


def test_inverted_pendulum_roll_sign_and_value() -> None:
    support = np.zeros(3)
    assert inverted_pendulum_roll(np.array([0.0, 0.0, 0.5]), support) == 0.0
    # CoM on the right (-y) of the support: positive, like a positive trunk roll.
    lean = inverted_pendulum_roll(np.array([0.0, -0.05, 0.5]), support)
    assert lean == pytest.approx(math.atan2(0.05, 0.5))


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
