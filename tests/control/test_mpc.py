"""Linear MPC: LQR equivalence, hard bounds in closed loop, fallback, updates and validation, and
the batch (rows independent to the bit, masked reset, pickling), for both solvers."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from husky_gym.control.linearize import linearize_attitude
from husky_gym.control.mpc import SOLVERS, LinearMPC, MPCParams
from husky_gym.dynamics.hrom import HROM, HROMOptions

DT = 0.1
A_DI = np.array([[1.0, DT], [0.0, 1.0]])
B_DI = np.array([[0.5 * DT * DT], [DT]])
Q_DI, R_DI, QF_DI = np.diag([1.0, 0.1]), np.array([[0.01]]), np.diag([5.0, 1.0])
ACCURATE = dict(eps_abs=1e-9, eps_rel=1e-9, polish=True, time_limit_s=None, max_iter=100000)
# How close each solver gets to the exact answer with ACCURATE settings: DAQP is exact.
EXACT_ATOL = {"daqp": 1e-9, "osqp": 1e-4}


def lqr_first_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, qf: np.ndarray,
                   horizon: int) -> np.ndarray:
    """K_0 of the finite-horizon LQR by the backward Riccati recursion (u_0 = -K_0 x_0)."""
    p = qf
    k = np.zeros((b.shape[1], a.shape[0]))
    for _ in range(horizon):
        k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
        p = q + a.T @ p @ (a - b @ k)
    return k


def _double_integrator_params(horizon: int, bound: float, solver: str = "daqp",
                              **kw: object) -> MPCParams:
    settings = dict(horizon=horizon, dt_s=DT, q=(1.0, 0.1), r=(0.01,), terminal=(5.0, 1.0),
                    u_min=(-bound,), u_max=(bound,), time_limit_s=None, solver=solver)
    settings.update(kw)  # no time limit unless asked: a loaded test machine must not fall back
    return MPCParams(**settings)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("horizon", [1, 5, 20])
def test_loose_bounds_give_the_finite_horizon_lqr_input(horizon: int, solver: str) -> None:
    starts = np.array([[1.0, 0.5], [-2.0, 0.3], [0.1, -1.0]])
    mpc = LinearMPC(_double_integrator_params(horizon, 1e4, solver, **ACCURATE), A_DI, B_DI,
                    fallback_input=[0.0], n=3)
    k0 = lqr_first_gain(A_DI, B_DI, Q_DI, R_DI, QF_DI, horizon)
    u, diag = mpc.solve(starts)
    assert u.shape == (3, 1) and not diag.fallback_used.any()
    assert np.all(diag.status == "solved")
    np.testing.assert_allclose(u, -starts @ k0.T, atol=EXACT_ATOL[solver])


@pytest.mark.parametrize("solver", SOLVERS)
def test_affine_term_and_input_reference_shift_the_lqr_answer(solver: str) -> None:
    """x+ = A x + B u + c with c = -B u_h: in (x, u - u_h) it is the plain LQR problem."""
    u_h = np.array([9.81])
    c = -B_DI @ u_h
    mpc = LinearMPC(_double_integrator_params(15, 1e4, solver, **ACCURATE), A_DI, B_DI, c,
                    fallback_input=u_h)
    k0 = lqr_first_gain(A_DI, B_DI, Q_DI, R_DI, QF_DI, 15)
    x0 = np.array([[0.4, -0.2]])
    u, diag = mpc.solve(x0, u_ref=u_h)
    np.testing.assert_allclose(u[0], u_h - k0 @ x0[0], atol=EXACT_ATOL[solver])
    # The reported cost is J of the returned plan, a plan that the model's rollout reproduces.
    assert diag.cost.shape == (1,) and diag.cost[0] >= 0 and math.isfinite(diag.cost[0])
    np.testing.assert_allclose(diag.states[0, 1], A_DI @ x0[0] + B_DI @ u[0] + c, atol=1e-12)


@pytest.mark.parametrize("solver", SOLVERS)
def test_tight_bounds_hold_over_a_closed_loop_run_and_it_reaches_the_reference(
        solver: str) -> None:
    bound = 0.5
    mpc = LinearMPC(_double_integrator_params(20, bound, solver), A_DI, B_DI,
                    fallback_input=[0.0])
    x = np.array([[-3.0, 0.0]])
    target = np.array([1.0, 0.0])
    saturated = 0
    for _ in range(200):
        u, diag = mpc.solve(x, x_ref=target)
        assert not diag.fallback_used.any()
        assert -bound <= u[0, 0] <= bound
        assert np.all(diag.inputs >= -bound) and np.all(diag.inputs <= bound)
        saturated += abs(abs(u[0, 0]) - bound) < 1e-9
        x = x @ A_DI.T + u @ B_DI.T
    assert saturated > 5  # the bound was active, not just loose
    np.testing.assert_allclose(x[0], target, atol=1e-3)


@pytest.mark.parametrize("solver", SOLVERS)
def test_warm_start_cuts_iterations_in_closed_loop(solver: str) -> None:
    mpc = LinearMPC(_double_integrator_params(20, 0.5, solver), A_DI, B_DI,
                    fallback_input=[0.0])
    x = np.array([[-3.0, 0.0]])
    iterations = []
    for _ in range(30):
        u, diag = mpc.solve(x)
        iterations.append(diag.iterations[0])
        x = x @ A_DI.T + u @ B_DI.T
    cold = LinearMPC(_double_integrator_params(20, 0.5, solver), A_DI, B_DI,
                     fallback_input=[0.0])
    _, cold_diag = cold.solve(x)
    assert np.median(iterations[5:]) <= cold_diag.iterations[0]


@pytest.mark.parametrize(("solver", "limits"), [
    ("osqp", dict(max_iter=1, time_limit_s=1e-9)), ("osqp", dict(max_iter=1)),
    ("osqp", dict(time_limit_s=1e-9)), ("daqp", dict(max_iter=1))])
def test_failed_solves_return_the_flagged_fallback(solver: str, limits: dict) -> None:
    fallback = np.array([0.3])
    mpc = LinearMPC(_double_integrator_params(20, 1.0, solver, **limits), A_DI, B_DI,
                    fallback_input=fallback, n=2)
    u, diag = mpc.solve(np.array([[1.0, 0.5], [-2.0, 1.0]]))
    assert diag.fallback_used.all() and np.all(diag.status != "solved")
    np.testing.assert_array_equal(u, np.tile(fallback, (2, 1)))
    assert np.isnan(diag.cost).all()
    np.testing.assert_array_equal(diag.inputs, np.tile(fallback, (2, 20, 1)))


@pytest.mark.parametrize("solver", SOLVERS)
def test_model_updates_keep_the_pattern_and_change_the_answer(solver: str) -> None:
    params = _double_integrator_params(10, 1e4, solver, **ACCURATE)
    mpc = LinearMPC(params, np.eye(2), np.zeros((2, 1)), fallback_input=[0.0])  # all zeros in B
    mpc.update_model(a=A_DI, b=B_DI)
    x0 = np.array([[1.0, 0.5]])
    u, _ = mpc.solve(x0)
    k0 = lqr_first_gain(A_DI, B_DI, Q_DI, R_DI, QF_DI, 10)
    np.testing.assert_allclose(u[0], -k0 @ x0[0], atol=EXACT_ATOL[solver])
    # Time-varying: a horizon of the same matrices is the same problem.
    mpc.update_model(a=np.tile(A_DI, (10, 1, 1)), b=np.tile(B_DI, (10, 1, 1)))
    np.testing.assert_allclose(mpc.solve(x0)[0], u, atol=1e-6)


@pytest.mark.parametrize("solver", SOLVERS)
def test_attitude_mpc_on_the_hrom_linearisation(solver: str) -> None:
    """The intended use: 4 states, 3 wrench inputs, Euler-discretised free-flight HROM."""
    model = HROM(options=HROMOptions(ground=False))
    feet = model.standing_feet()
    bias = np.array([20.0, 0.0, 0.0])
    lin = linearize_attitude(model, model.equilibrium_state(feet), bias, feet)
    params = MPCParams(time_limit_s=None, solver=solver)
    a_d, b_d, c_d = lin.discretize(params.dt_s)
    mpc = LinearMPC(params, a_d, b_d, c_d, fallback_input=bias)
    z = np.array([[0.1, -0.05, 0.0, 0.0]])
    for _ in range(100):
        u, diag = mpc.solve(z, u_ref=bias)
        assert not diag.fallback_used.any()
        assert np.all(u >= np.array(params.u_min)) and np.all(u <= np.array(params.u_max))
        z = z @ a_d.T + u @ b_d.T + c_d
    np.testing.assert_allclose(z, 0.0, atol=1e-3)
    assert u[0, 0] == pytest.approx(20.0, abs=1e-2)  # Fz does not move the attitude: at bias


def test_solvers_agree_with_references_per_robot_and_per_stage() -> None:
    """Per-robot (N, nx) and per-stage (N, H+1, nx) references, equal-bound inputs: DAQP's
    answer is OSQP's accurate one."""
    h = 8
    kw = dict(horizon=h, dt_s=DT, q=(1.0, 0.1), r=(0.01, 0.1), u_min=(-0.5, 0.2),
              u_max=(0.5, 0.2), time_limit_s=None)
    b = np.array([[0.5 * DT * DT, 0.0], [DT, 0.01]])
    rng = np.random.default_rng(3)
    x0 = rng.normal(size=(4, 2))
    for x_ref, u_ref in ((rng.normal(size=(4, 2)), np.array([0.0, 0.2])),
                         (rng.normal(size=(4, h + 1, 2)), rng.normal(size=(4, h, 2)))):
        out = {}
        for solver in SOLVERS:
            mpc = LinearMPC(MPCParams(solver=solver, **{**kw, **ACCURATE}), A_DI, b,
                            fallback_input=[0.0, 0.2], n=4)
            u, diag = mpc.solve(x0, x_ref, u_ref)
            assert not diag.fallback_used.any()
            out[solver] = diag.inputs
        assert np.all(out["daqp"][..., 1] == 0.2)  # the fixed input is held exactly
        np.testing.assert_allclose(out["daqp"], out["osqp"], atol=1e-5)


def test_daqp_refuses_a_singular_hessian_and_osqp_takes_it() -> None:
    """An input that costs nothing and moves nothing leaves the condensed Hessian singular."""
    free = dict(r=(0.0,), **ACCURATE)
    with pytest.raises(ValueError, match="singular.*r positive"):
        LinearMPC(_double_integrator_params(5, 1.0, **free), A_DI, np.zeros((2, 1)),
                  fallback_input=[0.0])
    mpc = LinearMPC(_double_integrator_params(5, 1.0, **free), A_DI, B_DI, fallback_input=[0.0])
    with pytest.raises(ValueError, match="singular"):
        mpc.update_model(b=np.zeros((2, 1)))
    np.testing.assert_array_equal(mpc.model.b[0], B_DI)  # the refused update changed nothing
    LinearMPC(_double_integrator_params(5, 1.0, "osqp", **free), A_DI, np.zeros((2, 1)),
              fallback_input=[0.0])


def _step(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The double integrator for (N, 2) states and (N, 1) inputs, row by row (explicit sums: a
    matrix product over the batch would round by the batch's shape)."""
    return np.stack([x[:, 0] + DT * x[:, 1] + 0.5 * DT * DT * u[:, 0],
                     x[:, 1] + DT * u[:, 0]], axis=1)


def _batch_run(solver: str, x0: np.ndarray, steps: int, reset_at: int | None = None,
               mask: np.ndarray | None = None) -> list[np.ndarray]:
    """A closed-loop-like run of len(x0) robots of the double integrator under a tight bound,
    each driven by its own random disturbances; the inputs of every step."""
    n = x0.shape[0]
    mpc = LinearMPC(_double_integrator_params(12, 0.4, solver), A_DI, B_DI,
                    fallback_input=[0.0], n=n)
    x = x0.copy()
    out = []
    for step in range(steps):
        if step == reset_at:
            mpc.reset(mask)
        u, _ = mpc.solve(x, x_ref=np.array([1.0, 0.0]))
        out.append(u)
        x = _step(x, u)
        x[:, 1] += 0.05 * ((3 * step) % 5 - 2) * np.sign(x0[:, 0])  # per robot: its own kicks
    return out


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("n", [1, 3, 64])
def test_robot_k_of_a_batch_equals_a_batch_of_one_to_the_bit(solver: str, n: int) -> None:
    rng = np.random.default_rng(n)
    x0 = rng.uniform(-3.0, 3.0, (n, 2))
    steps = 12 if solver == "osqp" and n == 64 else 25
    batch = np.stack(_batch_run(solver, x0, steps))
    for k in sorted({0, n // 2, n - 1}):
        alone = np.stack(_batch_run(solver, x0[k:k + 1], steps))
        assert np.array_equal(batch[:, k], alone[:, 0]), (solver, n, k)


@pytest.mark.parametrize("solver", SOLVERS)
def test_masked_reset_clears_only_the_masked_robots(solver: str) -> None:
    x0 = np.array([[-3.0, 0.0], [2.0, 1.0], [0.5, -1.0]])
    mask = np.array([False, True, False])
    plain = np.stack(_batch_run(solver, x0, 20))
    reset = np.stack(_batch_run(solver, x0, 20, reset_at=10, mask=mask))
    all_reset = np.stack(_batch_run(solver, x0, 20, reset_at=10, mask=None))
    # The others are untouched; the masked robot forgot its warm start like a full reset.
    assert np.array_equal(reset[:, ~mask], plain[:, ~mask])
    assert np.array_equal(reset[:, mask], all_reset[:, mask])
    np.testing.assert_allclose(reset[:, mask], plain[:, mask], atol=1e-3)


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_pickled_controller_repeats_the_original(solver: str) -> None:
    mpc = LinearMPC(_double_integrator_params(12, 0.4, solver), A_DI, B_DI,
                    fallback_input=[0.0], n=2)
    x = np.array([[-3.0, 0.0], [2.0, 0.5]])
    for _ in range(5):
        u, _ = mpc.solve(x)
        x = x @ A_DI.T + u @ B_DI.T
    clone = pickle.loads(pickle.dumps(mpc))
    for _ in range(10):
        u, diag = mpc.solve(x)
        v, _ = clone.solve(x)
        assert np.array_equal(u, v)
        x = x @ A_DI.T + u @ B_DI.T
    assert pickle.loads(pickle.dumps(diag)).cost.shape == (2,)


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
    with pytest.raises(ValueError, match="solver"):
        MPCParams(solver="cvxpy")
    with pytest.raises(ValueError, match="time_limit_s"):
        MPCParams(time_limit_s=0.0)
    with pytest.raises(ValueError, match="max_iter"):
        MPCParams(max_iter=0)
    with pytest.raises(ValueError, match="eps_abs"):
        MPCParams(eps_abs=-1.0)
    # Full PSD matrices are accepted.
    assert MPCParams(q=np.diag([1.0, 2.0, 3.0, 4.0])).nx == 4


@pytest.mark.parametrize("solver", SOLVERS)
def test_bad_model_and_call_arguments(solver: str) -> None:
    params = _double_integrator_params(5, 1.0, solver)
    with pytest.raises(ValueError, match="^a must have shape"):
        LinearMPC(params, np.eye(3), B_DI, fallback_input=[0.0])
    with pytest.raises(ValueError, match="^b must have shape"):
        LinearMPC(params, A_DI, np.ones((2, 2)), fallback_input=[0.0])
    with pytest.raises(ValueError, match="fallback_input"):
        LinearMPC(params, A_DI, B_DI, fallback_input=[2.0])
    with pytest.raises(ValueError, match="^n must be"):
        LinearMPC(params, A_DI, B_DI, fallback_input=[0.0], n=0)
    mpc = LinearMPC(params, A_DI, B_DI, fallback_input=[0.0], n=2)
    with pytest.raises(ValueError, match="x0"):
        mpc.solve(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="x0"):
        mpc.solve(np.zeros(2))  # one robot's state for a batch of two
    with pytest.raises(ValueError, match="x0"):
        mpc.solve([[math.nan, 0.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match="x_ref"):
        mpc.solve(np.zeros((2, 2)), x_ref=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="u_ref"):
        mpc.solve(np.zeros((2, 2)), u_ref=[math.inf])
    with pytest.raises(ValueError, match="mask"):
        mpc.reset(np.array([True]))
    with pytest.raises(ValueError, match="c must be finite"):
        mpc.update_model(a=2.0 * A_DI, c=[math.inf, 0.0])
    np.testing.assert_array_equal(mpc.model.a[0], A_DI)  # the failed update changed nothing

