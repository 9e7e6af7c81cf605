"""Linear MPC: LQR equivalence, hard bounds in closed loop, fallback, updates and validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_gym.control.linearize import linearize_attitude
from husky_gym.control.mpc import LinearMPC, MPCParams
from husky_gym.dynamics.hrom import HROM, HROMOptions

DT = 0.1
A_DI = np.array([[1.0, DT], [0.0, 1.0]])
B_DI = np.array([[0.5 * DT * DT], [DT]])
Q_DI, R_DI, QF_DI = np.diag([1.0, 0.1]), np.array([[0.01]]), np.diag([5.0, 1.0])
ACCURATE = dict(eps_abs=1e-9, eps_rel=1e-9, polish=True, time_limit_s=None, max_iter=100000)


def lqr_first_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, qf: np.ndarray,
                   horizon: int) -> np.ndarray:
    """K_0 of the finite-horizon LQR by the backward Riccati recursion (u_0 = -K_0 x_0)."""
    p = qf
    k = np.zeros((b.shape[1], a.shape[0]))
    for _ in range(horizon):
        k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
        p = q + a.T @ p @ (a - b @ k)
    return k


def _double_integrator_params(horizon: int, bound: float, **kw: object) -> MPCParams:
    settings = dict(horizon=horizon, dt_s=DT, q=(1.0, 0.1), r=(0.01,), terminal=(5.0, 1.0),
                    u_min=(-bound,), u_max=(bound,), time_limit_s=None)
    settings.update(kw)  # no time limit unless asked: a loaded test machine must not fall back
    return MPCParams(**settings)


@pytest.mark.parametrize("horizon", [1, 5, 20])
def test_loose_bounds_give_the_finite_horizon_lqr_input(horizon: int) -> None:
    mpc = LinearMPC(_double_integrator_params(horizon, 1e4, **ACCURATE), A_DI, B_DI,
                    fallback_input=[0.0])
    k0 = lqr_first_gain(A_DI, B_DI, Q_DI, R_DI, QF_DI, horizon)
    for x0 in ([1.0, 0.5], [-2.0, 0.3], [0.1, -1.0]):
        u, diag = mpc.solve(x0)
        assert not diag.fallback_used and diag.status == "solved"
        np.testing.assert_allclose(u, -k0 @ np.array(x0), atol=1e-4)


def test_affine_term_and_input_reference_shift_the_lqr_answer() -> None:
    """x+ = A x + B u + c with c = -B u_h: in (x, u - u_h) it is the plain LQR problem."""
    u_h = np.array([9.81])
    c = -B_DI @ u_h
    mpc = LinearMPC(_double_integrator_params(15, 1e4, **ACCURATE), A_DI, B_DI, c,
                    fallback_input=u_h)
    k0 = lqr_first_gain(A_DI, B_DI, Q_DI, R_DI, QF_DI, 15)
    x0 = np.array([0.4, -0.2])
    u, diag = mpc.solve(x0, u_ref=u_h)
    np.testing.assert_allclose(u, u_h - k0 @ x0, atol=1e-4)
    # The reported cost is J of the returned plan, a plan that the model's rollout reproduces.
    assert diag.cost >= 0 and math.isfinite(diag.cost)
    np.testing.assert_allclose(diag.states[1], A_DI @ x0 + B_DI @ u + c, atol=1e-12)


def test_tight_bounds_hold_over_a_closed_loop_run_and_it_reaches_the_reference() -> None:
    bound = 0.5
    mpc = LinearMPC(_double_integrator_params(20, bound), A_DI, B_DI, fallback_input=[0.0])
    x = np.array([-3.0, 0.0])
    target = np.array([1.0, 0.0])
    saturated = 0
    for _ in range(200):
        u, diag = mpc.solve(x, x_ref=target)
        assert not diag.fallback_used
        assert -bound <= u[0] <= bound
        assert np.all(diag.inputs >= -bound) and np.all(diag.inputs <= bound)
        saturated += abs(abs(u[0]) - bound) < 1e-9
        x = A_DI @ x + B_DI @ u
    assert saturated > 5  # the bound was active, not just loose
    np.testing.assert_allclose(x, target, atol=1e-3)


def test_warm_start_cuts_iterations_in_closed_loop() -> None:
    mpc = LinearMPC(_double_integrator_params(20, 0.5), A_DI, B_DI, fallback_input=[0.0])
    x = np.array([-3.0, 0.0])
    iterations = []
    for _ in range(30):
        u, diag = mpc.solve(x)
        iterations.append(diag.iterations)
        x = A_DI @ x + B_DI @ u
    cold = LinearMPC(_double_integrator_params(20, 0.5), A_DI, B_DI, fallback_input=[0.0])
    _, cold_diag = cold.solve(x)
    assert np.median(iterations[5:]) <= cold_diag.iterations


@pytest.mark.parametrize("limits", [dict(max_iter=1, time_limit_s=1e-9), dict(max_iter=1),
                                    dict(time_limit_s=1e-9)])
def test_failed_solves_return_the_flagged_fallback(limits: dict) -> None:
    fallback = np.array([0.3])
    mpc = LinearMPC(_double_integrator_params(20, 1.0, **limits), A_DI, B_DI,
                    fallback_input=fallback)
    u, diag = mpc.solve([1.0, 0.5])
    assert diag.fallback_used and diag.status != "solved"
    np.testing.assert_array_equal(u, fallback)
    assert math.isnan(diag.cost)
    np.testing.assert_array_equal(diag.inputs, np.tile(fallback, (20, 1)))


def test_model_updates_keep_the_pattern_and_change_the_answer() -> None:
    params = _double_integrator_params(10, 1e4, **ACCURATE)
    mpc = LinearMPC(params, np.eye(2), np.zeros((2, 1)), fallback_input=[0.0])  # all zeros in B
    mpc.update_model(a=A_DI, b=B_DI)
    x0 = np.array([1.0, 0.5])
    u, _ = mpc.solve(x0)
    k0 = lqr_first_gain(A_DI, B_DI, Q_DI, R_DI, QF_DI, 10)
    np.testing.assert_allclose(u, -k0 @ x0, atol=1e-4)
    # Time-varying: a horizon of the same matrices is the same problem.
    mpc.update_model(a=np.tile(A_DI, (10, 1, 1)), b=np.tile(B_DI, (10, 1, 1)))
    np.testing.assert_allclose(mpc.solve(x0)[0], u, atol=1e-6)


def test_attitude_mpc_on_the_hrom_linearisation() -> None:
    """The intended use: 4 states, 3 wrench inputs, Euler-discretised free-flight HROM."""
    model = HROM(options=HROMOptions(ground=False))
    feet = model.standing_feet()
    bias = np.array([20.0, 0.0, 0.0])
    lin = linearize_attitude(model, model.equilibrium_state(feet), bias, feet)
    params = MPCParams(time_limit_s=None)
    a_d, b_d, c_d = lin.discretize(params.dt_s)
    mpc = LinearMPC(params, a_d, b_d, c_d, fallback_input=bias)
    z = np.array([0.1, -0.05, 0.0, 0.0])
    for _ in range(100):
        u, diag = mpc.solve(z, u_ref=bias)
        assert not diag.fallback_used
        assert np.all(u >= np.array(params.u_min)) and np.all(u <= np.array(params.u_max))
        z = a_d @ z + b_d @ u + c_d
    np.testing.assert_allclose(z, 0.0, atol=1e-3)
    assert u[0] == pytest.approx(20.0, abs=1e-2)  # Fz does not move the attitude: kept at bias


def test_params_validation_names_the_parameter() -> None:
    with pytest.raises(ValueError, match="horizon"):
        MPCParams(horizon=0)
    with pytest.raises(ValueError, match="horizon"):
        MPCParams(horizon=2.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="dt_s"):
        MPCParams(dt_s=0.0)
    with pytest.raises(ValueError, match="^q must be non-negative"):
        MPCParams(q=(1.0, -1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="^q must be a non-empty vector"):
        MPCParams(q=np.ones((4, 3)))
    with pytest.raises(ValueError, match="^q must be positive semi-definite"):
        MPCParams(q=[[1.0, 2.0], [2.0, 1.0]])
    with pytest.raises(ValueError, match="^r must be non-negative"):
        MPCParams(r=(-1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="terminal"):
        MPCParams(terminal=(1.0, 1.0))
    with pytest.raises(ValueError, match="u_min"):
        MPCParams(u_min=(0.0, 7.0, 0.0))
    with pytest.raises(ValueError, match="u_max"):
        MPCParams(u_max=(1.0, 1.0))
    with pytest.raises(ValueError, match="time_limit_s"):
        MPCParams(time_limit_s=0.0)
    with pytest.raises(ValueError, match="max_iter"):
        MPCParams(max_iter=0)
    with pytest.raises(ValueError, match="eps_abs"):
        MPCParams(eps_abs=-1.0)
    # Full PSD matrices are accepted.
    assert MPCParams(q=np.diag([1.0, 2.0, 3.0, 4.0])).nx == 4


def test_bad_model_and_call_arguments() -> None:
    params = _double_integrator_params(5, 1.0)
    with pytest.raises(ValueError, match="^a must have shape"):
        LinearMPC(params, np.eye(3), B_DI, fallback_input=[0.0])
    with pytest.raises(ValueError, match="^b must have shape"):
        LinearMPC(params, A_DI, np.ones((2, 2)), fallback_input=[0.0])
    with pytest.raises(ValueError, match="fallback_input"):
        LinearMPC(params, A_DI, B_DI, fallback_input=[2.0])
    mpc = LinearMPC(params, A_DI, B_DI, fallback_input=[0.0])
    with pytest.raises(ValueError, match="x0"):
        mpc.solve([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="x0"):
        mpc.solve([math.nan, 0.0])
    with pytest.raises(ValueError, match="x_ref"):
        mpc.solve([0.0, 0.0], x_ref=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="c must be finite"):
        mpc.update_model(a=2.0 * A_DI, c=[math.inf, 0.0])
    np.testing.assert_array_equal(mpc._a[0], A_DI)  # the failed update changed nothing
