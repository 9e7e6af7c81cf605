"""Roll PID: signs, limits, the inverted-pendulum error and the batch, without MuJoCo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_gym.control.protocol import BalanceInput, ThrustController
from husky_gym.control.roll_pid import RollPID, RollPIDGains
from husky_gym.dynamics.support import (
    inverted_pendulum_roll,
    inverted_pendulum_roll_rate,
    support_lean,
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
    np.testing.assert_allclose(pid.command(0.0, 0.0), 6.0)


def test_positive_roll_raises_the_right_side() -> None:
    pid = RollPID(RollPIDGains(ki_n_per_rad_s=0.0, kd_ns_per_rad=0.0), 20.0, 0.01)
    thrust = pid.command(0.02, 0.0)[0]
    u = 500.0 * 0.02
    np.testing.assert_allclose(thrust[RIGHT] - thrust[LEFT], u / 2)
    np.testing.assert_allclose(thrust.sum(), 4 * 5.0)  # the bias total is kept


def test_limits_hold_and_the_difference_wins_over_the_bias() -> None:
    pid = RollPID(RollPIDGains(bias_thrust_n=2.0), 20.0, 0.01)
    rng = np.random.default_rng(0)
    for error, rate in rng.normal(0.0, 0.3, size=(500, 2)):
        thrust = pid.command(float(error), float(rate))
        assert np.all(thrust >= 0.0) and np.all(thrust <= 20.0)
    # A demand beyond the bias shifts the level up instead of cutting the difference.
    thrust = pid.distribute(16.0)[0]
    np.testing.assert_allclose(thrust[RIGHT], 4.0 + 4.0)
    np.testing.assert_allclose(thrust[LEFT], 0.0)
    # Beyond what the EDFs can do: full span, one side off, the other at the limit.
    np.testing.assert_allclose(pid.distribute(-1e3)[0, LEFT], 20.0)
    np.testing.assert_allclose(pid.distribute(-1e3)[0, RIGHT], 0.0)


def test_integral_is_clamped_and_reset() -> None:
    gains = RollPIDGains(kp_n_per_rad=0.0, kd_ns_per_rad=0.0, ki_n_per_rad_s=100.0,
                         integral_limit_rad_s=0.05)
    pid = RollPID(gains, 20.0, 0.01)
    for _ in range(1000):
        u = pid.differential(1.0, 0.0)
    assert u.shape == (1,)
    assert u[0] == pytest.approx(100.0 * 0.05)
    pid.reset()
    assert pid.differential(0.0, 0.0)[0] == 0.0


def test_derivative_from_differences_when_no_rate_is_given() -> None:
    gains = RollPIDGains(kp_n_per_rad=0.0, ki_n_per_rad_s=0.0, kd_ns_per_rad=10.0)
    pid = RollPID(gains, 20.0, 0.01)
    assert pid.differential(0.0)[0] == 0.0
    assert pid.differential(0.01)[0] == pytest.approx(10.0 * 0.01 / 0.01)


def _lean_inputs(**changes: np.ndarray) -> tuple[np.ndarray, ...]:
    """Valid support_lean inputs of two robots, with some replaced."""
    inputs = {"com": np.array([[0.0, 0.0, 0.5]] * 2), "com_v": np.zeros((2, 3)),
              "feet": np.zeros((2, 4, 3)), "feet_v": np.zeros((2, 4, 3)),
              "stance": np.ones((2, 4), dtype=bool)} | changes
    return tuple(inputs.values())


@pytest.mark.parametrize(
    ("make", "parameter"),
    [
        (lambda: RollPIDGains(kp_n_per_rad=-1.0), "kp_n_per_rad"),
        (lambda: RollPIDGains(kd_ns_per_rad=float("nan")), "kd_ns_per_rad"),
        (lambda: RollPID(RollPIDGains(), max_thrust_n=-1.0, dt=0.01), "max_thrust_n"),
        (lambda: RollPID(RollPIDGains(), max_thrust_n=20.0, dt=0.0), "dt"),
        (lambda: RollPID(RollPIDGains(bias_thrust_n=30.0), 20.0, 0.01), "bias_thrust_n"),
        (lambda: RollPID(RollPIDGains(), 20.0, 0.01, bias_thrust_n=21.0), "bias_thrust_n"),
        (lambda: RollPID(RollPIDGains(), 20.0, 0.01, bias_thrust_n=-1.0), "bias_thrust_n"),
        (lambda: RollPID(RollPIDGains(), 20.0, 0.01, n=0), "n must"),
        (lambda: RollPID(RollPIDGains(), 20.0, 0.01, n=2.0), "n must"),
        (lambda: RollPID(RollPIDGains(), 20.0, 0.01, n=3).differential(np.zeros(2)),
         "roll_error"),
        (lambda: RollPID(RollPIDGains(), 20.0, 0.01).differential(np.nan), "roll_error"),
        (lambda: RollPID(RollPIDGains(), 20.0, 0.01).differential("x"), "roll_error"),
        (lambda: RollPID(RollPIDGains(), 20.0, 0.01, n=2).differential(np.zeros(2), [0.0, np.inf]),
         "roll_rate"),
        (lambda: RollPID(RollPIDGains(), 20.0, 0.01, n=2).distribute(np.zeros((2, 1))), "u must"),
        (lambda: RollPID(RollPIDGains(), 20.0, 0.01, n=2).reset(np.ones(3, dtype=bool)), "mask"),
        (lambda: RollPID(RollPIDGains(), 20.0, 0.01, n=2).reset(np.ones(2)), "mask"),
        (lambda: inverted_pendulum_roll(np.zeros((2, 3)), np.zeros((3, 3))), "support_world"),
        (lambda: inverted_pendulum_roll(np.zeros((2, 2)), np.zeros((2, 2))), "com_world"),
        (lambda: inverted_pendulum_roll([0.0, np.nan, 1.0], np.zeros(3)), "com_world"),
        (lambda: inverted_pendulum_roll_rate(np.zeros(3), np.zeros(2), np.zeros(3), np.zeros(3)),
         "com_velocity"),
        (lambda: inverted_pendulum_roll_rate(np.zeros(3), np.zeros(3), np.zeros(3),
                                             [np.inf, 0, 0]), "support_velocity"),
        (lambda: support_lean(*_lean_inputs(com=np.zeros(3))), "com_world"),
        (lambda: support_lean(*_lean_inputs(com_v=np.zeros((3, 3)))), "com_velocity"),
        (lambda: support_lean(*_lean_inputs(feet=np.zeros((2, 3, 3)))), "feet_world"),
        (lambda: support_lean(*_lean_inputs(feet_v=np.full((2, 4, 3), np.nan))),
         "feet_velocity"),
        (lambda: support_lean(*_lean_inputs(stance=np.ones((2, 4)))), "stance"),
        (lambda: support_lean(*_lean_inputs(stance=np.ones((2, 3), dtype=bool))), "stance"),
    ],
)
def test_bad_arguments_name_the_parameter(make, parameter: str) -> None:
    with pytest.raises(ValueError, match=parameter):
        make()


# -- the batch -----------------------------------------------------------------------------------

def _bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _random_robots(rng: np.random.Generator, n: int):
    """CoM, CoM velocity, feet, feet velocities and stance of n robots, a few degenerate."""
    com = rng.normal(0.0, 0.05, (n, 3)) + [0.0, 0.0, 0.5]
    com_v = rng.normal(0.0, 0.3, (n, 3))
    feet = rng.normal(0.0, 0.1, (n, 4, 3)) + [0.0, 0.0, 0.02]
    feet_v = rng.normal(0.0, 0.1, (n, 4, 3))
    stance = rng.random((n, 4)) < 0.5
    stance[::5] = False  # flight: pivot on all four
    stance[1::7] = True
    feet_v[2::9] = 0.0
    # CoM right above a single support foot, and on it (the rate's 0 / 0 case).
    if n > 3:
        stance[3] = [True, False, False, False]
        com[3, 1:] = feet[3, 0, 1:]
        com[3, 2] += 0.4
    if n > 4:
        stance[4] = [False, True, False, False]
        com[4] = feet[4, 1]
    # Signed zeros: the lean's sign (and +-pi for a CoM below the feet) depends on them.
    if n > 6:
        stance[5:7] = [[False, False, True, False], [False, True, False, True]]
        feet[5:7, :, 1] = -0.0
        com[5:7, 1] = -0.0
        com[6, 2] = -0.5
        feet_v[5:7, :, 1:] = -0.0
        com_v[5:7, 1:] = -0.0
    return com, com_v, feet, feet_v, stance


def _env_roll_error(com, com_velocity, feet, foot_velocities, stance) -> tuple[float, float]:
    """HuskyEnv's lean of one robot as the single env computes it (floats, math.atan2)."""
    feet = feet.tolist()
    stance = stance.tolist()
    if not any(stance):
        stance = [True] * 4
    support = [f for f, on_ground in zip(feet, stance) if on_ground]
    n = len(support)
    x, y, z = support[0]
    for fx, fy, fz in support[1:]:
        x += fx
        y += fy
        z += fz
    point = (x / n, y / n, z / n)
    support_velocity = foot_velocities[np.asarray(stance)].mean(axis=0)
    dy = float(com[1] - point[1])
    dz = float(com[2] - point[2])
    vy = float(com_velocity[1] - support_velocity[1])
    vz = float(com_velocity[2] - support_velocity[2])
    norm2 = dy * dy + dz * dz
    return math.atan2(-dy, dz), (dy * vz - vy * dz) / norm2 if norm2 > 0.0 else 0.0


def test_support_lean_is_the_env_lean_to_the_bit() -> None:
    com, com_v, feet, feet_v, stance = _random_robots(np.random.default_rng(0), 400)
    roll, rate = support_lean(com, com_v, feet, feet_v, stance)
    assert roll.shape == rate.shape == (400,)
    for k in range(400):
        expected = _env_roll_error(com[k], com_v[k], feet[k], feet_v[k], stance[k])
        assert _bits(roll[k], expected[0]) and _bits(rate[k], expected[1]), k
    assert rate[4] == 0.0  # CoM on the only support foot
    assert abs(roll[6]) == math.pi  # the CoM below the support, at exactly y = -0.0


@pytest.mark.parametrize("n", [1, 3, 64])
def test_support_lean_is_batch_consistent(n: int) -> None:
    inputs = _random_robots(np.random.default_rng(n), n)
    roll, rate = support_lean(*inputs)
    for k in range(n):
        one = support_lean(*(a[k:k + 1] for a in inputs))
        assert _bits(one[0], roll[k:k + 1]) and _bits(one[1], rate[k:k + 1])


@pytest.mark.parametrize("n", [1, 3, 64])
def test_pendulum_functions_are_batched_and_match_the_single_robot(n: int) -> None:
    rng = np.random.default_rng(10 + n)
    com, support = rng.normal(0.0, 0.05, (n, 3)) + [0.0, 0.0, 0.5], rng.normal(0.0, 0.02, (n, 3))
    com_v, support_v = rng.normal(0.0, 0.3, (n, 3)), rng.normal(0.0, 0.1, (n, 3))
    roll = inverted_pendulum_roll(com, support)
    rate = inverted_pendulum_roll_rate(com, com_v, support, support_v)
    assert roll.shape == rate.shape == (n,)
    for k in range(n):
        assert isinstance(inverted_pendulum_roll(com[k], support[k]), float)
        assert _bits(inverted_pendulum_roll(com[k], support[k]), roll[k])
        assert _bits(inverted_pendulum_roll(com[k:k + 1], support[k:k + 1]), roll[k:k + 1])
        assert _bits(inverted_pendulum_roll_rate(com[k], com_v[k], support[k], support_v[k]),
                     rate[k])
        # The former single-robot formula, on floats.
        dy, dz = float(com[k, 1] - support[k, 1]), float(com[k, 2] - support[k, 2])
        assert _bits(roll[k], math.atan2(-dy, dz))


def _former_pid(gains: RollPIDGains, top: float, dt: float):
    """The single-robot PID as written before the batch (floats), as a closure per tick."""
    state = {"integral": 0.0, "previous": None}

    def tick(error: float, rate: float | None) -> np.ndarray:
        if rate is None:
            prev = error if state["previous"] is None else state["previous"]
            rate = (error - prev) / dt
        state["previous"] = error
        state["integral"] = float(np.clip(state["integral"] + error * dt,
                                          -gains.integral_limit_rad_s, gains.integral_limit_rad_s))
        u = gains.kp_n_per_rad * error + gains.ki_n_per_rad_s * state["integral"] \
            + gains.kd_ns_per_rad * rate
        half_span = min(abs(u) / 4.0, top / 2.0)
        delta = math.copysign(half_span, u)
        level = float(np.clip(gains.bias_thrust_n, half_span, top - half_span))
        return np.clip(level + delta * np.array([1.0, -1.0, 1.0, -1.0]), 0.0, top)

    return tick


@pytest.mark.parametrize("with_rate", [True, False])
def test_batched_pid_is_the_former_pid_per_robot_and_batch_consistent(with_rate: bool) -> None:
    gains, n, ticks = RollPIDGains(bias_thrust_n=3.0), 64, 120
    rng = np.random.default_rng(7)
    errors = rng.normal(0.0, 0.05, (ticks, n))
    errors[:, 0] = 0.0
    errors[:, 1] = 1.0  # winds the integral up to its clamp
    rates = rng.normal(0.0, 0.5, (ticks, n)) if with_rate else [None] * ticks
    batch = RollPID(gains, 20.0, 0.01, n=n)
    singles = [RollPID(gains, 20.0, 0.01) for _ in range(n)]
    former = [_former_pid(gains, 20.0, 0.01) for _ in range(n)]
    for t in range(ticks):
        thrust = batch.command(errors[t], None if rates[t] is None else rates[t])
        assert thrust.shape == (n, 4)
        for k in range(n):
            rate = None if rates[t] is None else rates[t][k]
            assert _bits(singles[k].command(errors[t][k:k + 1],
                                            None if rate is None else [rate]), thrust[k:k + 1])
            assert _bits(former[k](float(errors[t][k]), None if rate is None else float(rate)),
                         thrust[k])


def test_masked_reset_clears_only_the_masked_robots() -> None:
    rng = np.random.default_rng(8)
    pid = RollPID(RollPIDGains(), 20.0, 0.01, n=5)
    twin = RollPID(RollPIDGains(), 20.0, 0.01, n=5)
    for _ in range(20):
        e = rng.normal(0.0, 0.1, 5)
        pid.differential(e)
        twin.differential(e)
    mask = np.array([True, False, True, False, False])
    pid.reset(mask)
    for name in ("integral", "previous_error", "has_previous"):
        got, kept = getattr(pid, name), getattr(twin, name)
        assert _bits(got[~mask], kept[~mask])
        assert not np.any(got[mask])
    # The reset robots start over as new ones: the next tick equals a fresh PID's.
    e = rng.normal(0.0, 0.1, 5)
    u = pid.differential(e)
    assert _bits(u[mask], RollPID(RollPIDGains(), 20.0, 0.01, n=2).differential(e[mask]))
    assert _bits(u[~mask], twin.differential(e)[~mask])
    pid.reset()
    assert not np.any(pid.integral) and not np.any(pid.has_previous)


def test_bias_argument_overrides_the_gains() -> None:
    pid = RollPID(RollPIDGains(), 20.0, 0.01, n=2, bias_thrust_n=7.5)
    assert pid.bias_thrust_n == 7.5
    np.testing.assert_array_equal(pid.command(0.0, 0.0), np.full((2, 4), 7.5))
    assert RollPID(RollPIDGains(), 20.0, 0.01).bias_thrust_n == 5.0


def test_the_pid_is_a_thrust_controller_on_the_gyro() -> None:
    n = 3
    rng = np.random.default_rng(9)
    pid = RollPID(RollPIDGains(), 20.0, 0.01, n=n)
    twin = RollPID(RollPIDGains(), 20.0, 0.01, n=n)
    controller: ThrustController = pid
    assert controller.n == n
    for _ in range(10):
        fields = {name: rng.normal(0.0, 0.1, n) for name in
                  ("roll", "pitch", "roll_rate", "pitch_rate", "yaw", "yaw_rate", "roll_error",
                   "roll_error_rate")}
        measured = BalanceInput(thrust=np.full((n, 4), 5.0), **fields)
        thrust = controller(measured)
        # The lean and the gyro's roll rate; not the lean rate.
        assert _bits(thrust, twin.command(fields["roll_error"], fields["roll_rate"]))
