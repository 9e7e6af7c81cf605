"""Batched central-difference Jacobians, discretisation and the HROM attitude error-state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_gym.control.linearize import (
    DEFAULT_STEP,
    attitude_dynamics,
    attitude_state,
    discretize_euler,
    discretize_zoh,
    jacobians,
    jacobians_looped,
    linearize_attitude,
)
from husky_gym.dynamics.hrom import (
    HROM,
    HROMOptions,
    euler_rates,
    pack,
    rotation_from_euler,
    unpack,
)

G, LENGTH, MASS, DAMPING = 9.81, 0.5, 2.0, 0.3


def pendulum(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Damped pendulum, angle from hanging down, torque input; batched."""
    return np.stack([x[:, 1], -G / LENGTH * np.sin(x[:, 0]) - DAMPING * x[:, 1]
                     + u[:, 0] / (MASS * LENGTH**2)], 1)


def test_pendulum_jacobians_match_the_analytic_ones() -> None:
    for angle in (0.0, 0.7, 2.5):
        x, u = np.array([angle, -1.3]), np.array([0.4])
        a, b = jacobians(pendulum, x, u)
        a_exact = np.array([[0.0, 1.0], [-G / LENGTH * math.cos(angle), -DAMPING]])
        b_exact = np.array([[0.0], [1.0 / (MASS * LENGTH**2)]])
        np.testing.assert_allclose(a, a_exact, atol=1e-6)
        np.testing.assert_allclose(b, b_exact, atol=1e-6)


def test_linear_system_jacobians_are_its_matrices() -> None:
    rng = np.random.default_rng(0)
    a_true, b_true = rng.normal(size=(5, 5)), rng.normal(size=(5, 3))

    def linear(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return x @ a_true.T + u @ b_true.T

    a, b = jacobians(linear, rng.normal(size=5), rng.normal(size=3))
    np.testing.assert_allclose(a, a_true, atol=1e-9)
    np.testing.assert_allclose(b, b_true, atol=1e-9)


def test_jacobians_use_one_batch_call() -> None:
    calls = []

    def counted(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        calls.append(x.shape[0])
        return pendulum(x, u)

    jacobians(counted, np.array([0.2, 0.1]), np.array([0.0]))
    assert calls == [2 * (2 + 1)]


def test_batched_equals_looped_on_the_hrom() -> None:
    model = HROM()
    feet = model.standing_feet()
    x_op = model.equilibrium_state(feet)
    x_op[15:18] = [0.3, -0.2, 0.1]
    fn = attitude_dynamics(model, x_op, feet, "edf")
    z0, u0 = attitude_state(x_op), np.array([4.0, 6.0, 5.0, 3.0])
    a, b = jacobians(fn, z0, u0)
    a_loop, b_loop = jacobians_looped(fn, z0, u0)
    # The batched and the one-row calls of fn may round differently in the last bits (numpy
    # picks its kernels by shape), and a central difference divides that by 2h: the two agree
    # to the rounding bound eps |fn| / h, far below the difference's truncation error.
    bound = 16 * np.finfo(float).eps * np.abs(fn(z0[None], u0[None])).max() / DEFAULT_STEP
    np.testing.assert_allclose(a, a_loop, rtol=0, atol=bound)
    np.testing.assert_allclose(b, b_loop, rtol=0, atol=bound)


def test_free_flight_attitude_model_is_a_double_integrator_through_the_inertia() -> None:
    model = HROM(options=HROMOptions(ground=False))
    x_op = model.equilibrium_state()
    lin = linearize_attitude(model, x_op, np.array([20.0, 0.0, 0.0]), model.standing_feet())
    a_exact = np.zeros((4, 4))
    a_exact[0, 2] = a_exact[1, 3] = 1.0
    inv = np.linalg.inv(model.inertia)
    b_exact = np.zeros((4, 3))
    b_exact[2:, 1:] = inv[:2, :2]
    np.testing.assert_allclose(lin.a, a_exact, atol=1e-8)
    np.testing.assert_allclose(lin.b, b_exact, atol=1e-8)
    np.testing.assert_allclose(lin.c, 0.0, atol=1e-8)


def test_attitude_model_predicts_the_hrom() -> None:
    """Off equilibrium (tilted, spinning, torqued): the affine model tracks a short rollout."""
    model = HROM(options=HROMOptions(ground=False))
    feet = model.standing_feet()
    x0 = pack(np.array([0.0, 0.0, 0.6]), rotation_from_euler(np.array([0.05, -0.03, 0.4])),
              np.zeros(3), np.array([0.2, -0.1, 0.3]))
    wrench = np.array([30.0, 0.2, -0.1])
    lin = linearize_attitude(model, x0, wrench, feet)
    dt, steps = 1e-3, 20
    a_d, b_d, c_d = lin.discretize(dt, "zoh")
    z = attitude_state(x0)
    x = x0
    full = np.zeros(6)
    full[2:5] = wrench
    for _ in range(steps):
        z = a_d @ z + b_d @ wrench + c_d
        x = model.step_wrench(x, full, feet, dt)
    # The rollout also moves the frozen yaw and yaw rate, hence a small second-order gap.
    np.testing.assert_allclose(z, attitude_state(x), atol=2e-4)
    # The operating point's drift is the Euler-angle kinematics plus the Euler equation.
    s = unpack(x0)
    expected = euler_rates(np.array([0.05, -0.03, 0.4]), s.w)[:2]
    np.testing.assert_allclose(lin.z_dot0[:2], expected, atol=1e-12)


def test_discretisations() -> None:
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.array([[0.0], [1.0]])
    c = np.array([0.0, -9.81])
    dt = 0.02
    a_e, b_e, c_e = discretize_euler(a, b, c, dt)
    np.testing.assert_allclose(a_e, np.eye(2) + dt * a)
    np.testing.assert_allclose(b_e, dt * b)
    np.testing.assert_allclose(c_e, dt * c)
    a_z, b_z, c_z = discretize_zoh(a, b, c, dt)
    np.testing.assert_allclose(a_z, [[1.0, dt], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(b_z[:, 0], [dt * dt / 2, dt], atol=1e-15)
    np.testing.assert_allclose(c_z, [-9.81 * dt * dt / 2, -9.81 * dt], atol=1e-15)
    # Stiff scalar decay: exp(-k dt) where Euler would blow up.
    k = 3e4
    a_s, b_s, _ = discretize_zoh(np.array([[-k]]), np.array([[k]]), np.zeros(1), dt)
    assert a_s[0, 0] == pytest.approx(math.exp(-k * dt), abs=1e-15)
    assert b_s[0, 0] == pytest.approx(1.0 - math.exp(-k * dt), rel=1e-12)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="h must be"):
        jacobians(pendulum, np.zeros(2), np.zeros(1), h=0.0)
    with pytest.raises(ValueError, match="x must be"):
        jacobians(pendulum, np.zeros((2, 2)), np.zeros(1))
    with pytest.raises(ValueError, match="fn must return"):
        jacobians(lambda x, u: x[0], np.zeros(2), np.zeros(1))
    with pytest.raises(ValueError, match="dt_s"):
        discretize_euler(np.eye(2), np.ones((2, 1)), np.zeros(2), -1.0)
    model = HROM()
    with pytest.raises(ValueError, match="inputs"):
        attitude_dynamics(model, model.equilibrium_state(), model.standing_feet(), "torque")
    with pytest.raises(ValueError, match="u_op"):
        linearize_attitude(model, model.equilibrium_state(), np.zeros(4), model.standing_feet())
