"""ThrustMPC without MuJoCo: the batch (shapes, rows independent to the bit, masked reset,
pickling), the solver's answer against a tight reference, and the trunk-levelling loop."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest

from husky_gym.control.mpc import SOLVERS, LinearMPC
from husky_gym.control.protocol import BalanceInput
from husky_gym.control.thrust_mpc import ThrustMPC, default_params
from husky_gym.robot.params import RobotParams

ROBOT = RobotParams()
RIGHT, LEFT = [0, 2], [1, 3]  # FR, BR and FL, BL


def _controller(n: int = 1, solver: str = "daqp", **kwargs) -> ThrustMPC:
    params = dataclasses.replace(default_params(), solver=solver)
    return ThrustMPC(ROBOT, 5.0, 0.06, params, control_period_s=0.01, n=n, **kwargs)


def _level(c: ThrustMPC) -> np.ndarray:
    """The states at the level attitude with the EDFs producing the bias."""
    return c.state(0.0, 0.0, 0.0, 0.0, c.bias_forces)


def _measurements(n: int, steps: int, seed: int = 0) -> list[BalanceInput]:
    """Closed-loop-like measurements of n robots: each robot's own random walk of lean, pitch,
    rates and thrust, with pushes (drawn per robot, so robot k's sequence is the same in any
    batch)."""
    out = []
    rngs = [np.random.default_rng([seed, k]) for k in range(n)]
    state = np.array([r.normal([0.0, 0.0, 0.0, 0.0, 5.0], [0.01, 0.005, 0.1, 0.05, 0.5])
                      for r in rngs])
    for step in range(steps):
        kick = np.array([r.normal(0.0, [0.002, 0.001, 0.08, 0.03, 0.6]) for r in rngs])
        state = 0.9 * state + 0.1 * np.array([0.0, 0.0, 0.0, 0.0, 5.0]) + kick
        if step % 7 == 3:
            state[:, 2] += np.array([r.choice([-0.6, 0.6]) for r in rngs])
        thrust = np.clip(state[:, 4:5] + np.array([r.normal(0.0, 2.0, 4) for r in rngs]),
                         0.0, 20.0)
        out.append(BalanceInput(roll=np.array([r.normal(0.0, 0.01) for r in rngs]),
                                pitch=state[:, 1].copy(), roll_rate=state[:, 2] * 0.3,
                                pitch_rate=state[:, 3].copy(), yaw=np.zeros(len(rngs)),
                                yaw_rate=np.zeros(len(rngs)), roll_error=state[:, 0].copy(),
                                roll_error_rate=state[:, 2].copy(), thrust=thrust))
    return out


def _rows(m: BalanceInput, k: int) -> BalanceInput:
    return BalanceInput(*(np.array(getattr(m, f.name)[k:k + 1])
                          for f in dataclasses.fields(BalanceInput)))


# -- the batch ------------------------------------------------------------------------------------

def test_shapes_and_the_protocol_call_equal_state_then_thrust() -> None:
    a, b = _controller(3), _controller(3)
    assert a.n == 3 and a.nx == 8
    for m in _measurements(3, 5):
        z = b.state(m.roll_error, m.pitch, m.roll_error_rate, m.pitch_rate, m.thrust)
        assert z.shape == (3, 8)
        np.testing.assert_array_equal(z[:, 4:], m.thrust)  # the lag states: produced thrust
        expected = b.thrust(z, m.roll)
        forces = a(m)
        assert forces.shape == (3, 4) and np.array_equal(forces, expected)
        assert np.all((forces >= 0.0) & (forces <= a.max_thrust))
    assert a.last_input.shape == (3, 4) and a.last_wrench.shape == (3, 3)
    assert a.phi_reference.shape == (3,) and a.fallbacks.shape == (3,)
    d = a.diagnostics
    assert d.inputs.shape == (3, 10, 4) and d.states.shape == (3, 11, 8)
    assert np.all(d.status == "solved") and d.cost.shape == (3,)
    np.testing.assert_allclose(a.last_wrench, a.last_input @ a.b_com.T, atol=1e-12)


CASES = [(solver, n, {}) for solver in SOLVERS for n in (1, 3, 64)] + [
    ("daqp", 3, {"inputs": "wrench"}), ("daqp", 3, {"relinearize": True}),
    ("daqp", 3, {"model_lag": False})]


@pytest.mark.parametrize(("solver", "n", "kwargs"), CASES)
def test_robot_k_of_a_batch_equals_a_batch_of_one_to_the_bit(solver: str, n: int,
                                                             kwargs: dict) -> None:
    steps = 10 if solver == "osqp" and n == 64 else 30
    seq = _measurements(n, steps)
    batch = _controller(n, solver, **kwargs)
    out = np.stack([batch(m) for m in seq])
    for k in sorted({0, n // 2, n - 1}):
        alone = _controller(1, solver, **kwargs)
        mine = np.stack([alone(_rows(m, k)) for m in seq])
        assert np.array_equal(out[:, k], mine[:, 0]), (solver, n, k)
        assert np.array_equal(batch.phi_reference[k:k + 1], alone.phi_reference)


@pytest.mark.parametrize("solver", SOLVERS)
def test_masked_reset_clears_only_the_masked_robots(solver: str) -> None:
    seq = _measurements(3, 24)
    mask = np.array([True, False, True])
    plain, reset, fresh = _controller(3, solver), _controller(3, solver), _controller(3, solver)
    for step, m in enumerate(seq):
        if step == 12:
            reset.reset(mask)
            fresh.reset()
        a, b, c = plain(m), reset(m), fresh(m)
        assert np.array_equal(b[~mask], a[~mask])
        assert np.array_equal(b[mask], c[mask])
    assert np.array_equal(reset.phi_reference[~mask], plain.phi_reference[~mask])
    assert np.array_equal(reset.phi_reference[mask], fresh.phi_reference[mask])
    with pytest.raises(ValueError, match="mask"):
        reset.reset(np.ones(2, dtype=bool))


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_pickled_controller_repeats_the_original(solver: str) -> None:
    seq = _measurements(2, 30)
    c = _controller(2, solver)
    for m in seq[:15]:
        c(m)
    clone = pickle.loads(pickle.dumps(c))
    for m in seq[15:]:
        assert np.array_equal(c(m), clone(m))
    assert np.array_equal(c.phi_reference, clone.phi_reference)


# -- the answer -----------------------------------------------------------------------------------

def test_the_default_solver_gives_the_exact_plan() -> None:
    """DAQP's plans equal a tight OSQP solve (eps 1e-10, polished, cold) of the same QP on
    random states, saturated ones included, to far below a micro-newton."""
    n = 100
    c = _controller(n)
    rng = np.random.default_rng(7)
    z = np.column_stack([rng.uniform(-0.06, 0.06, n), rng.uniform(-0.03, 0.03, n),
                         rng.uniform(-0.8, 0.8, n), rng.uniform(-0.4, 0.4, n),
                         rng.uniform(0.0, 20.0, (n, 4))])
    c.thrust(z, rng.uniform(-0.2, 0.2, n))  # moves the phi references apart
    c.thrust(z, rng.uniform(-0.2, 0.2, n))
    assert np.ptp(c.phi_reference) > 0 and not c.diagnostics.fallback_used.any()
    tight = dataclasses.replace(c.params, solver="osqp", eps_abs=1e-10, eps_rel=1e-10,
                                polish=True, max_iter=200000)
    reference = LinearMPC(tight, c.a, c.b, c.c, fallback_input=c._u_ref, n=n)
    _, ref = reference.solve(z, c._x_ref, c._u_ref)
    assert np.all(ref.status == "solved")
    plans = c.diagnostics.inputs
    assert np.any(plans < 1e-9) and np.any(plans > 20.0 - 1e-9)  # bounds were active
    np.testing.assert_allclose(plans, ref.inputs, rtol=0.0, atol=1e-7)


def test_osqp_stays_within_its_accuracy_of_the_default() -> None:
    """Over a closed-loop-like sequence the OSQP option (the earlier solver, eps 1e-3) differs
    from the exact answer by its accuracy only: about 1e-4 N at the median, up to about 1 N
    on saturated plans (0.84 N here)."""
    seq = _measurements(4, 40, seed=2)
    exact, osqp = _controller(4), _controller(4, "osqp")
    diffs = np.concatenate([np.abs(exact(m) - osqp(m)).ravel() for m in seq])
    assert np.median(diffs) < 1e-2 and diffs.max() < 2.0


# -- the trunk-levelling loop ---------------------------------------------------------------------

def test_levelling_integrates_the_trunk_roll_into_the_phi_reference() -> None:
    c = _controller(level_gain_per_s=0.05, level_limit_rad=0.01)
    z = _level(c)
    for n in range(1, 11):
        c.thrust(z, 0.02)
        assert c.phi_reference[0] == pytest.approx(-0.05 * n * 0.01 * 0.02)
    # Without a roll measurement the reference stays put.
    before = c.phi_reference
    c.thrust(z)
    assert np.array_equal(c.phi_reference, before)
    c.reset()
    assert c.phi_reference[0] == 0.0


def test_levelling_runs_per_robot() -> None:
    c = _controller(3, level_gain_per_s=0.05, level_limit_rad=0.01)
    z = _level(c)
    roll = np.array([0.02, -0.01, math.nan])
    for _ in range(4):
        c.thrust(z, roll)
    np.testing.assert_allclose(c.phi_reference, [-0.05 * 4 * 0.01 * 0.02,
                                                 0.05 * 4 * 0.01 * 0.01, 0.0])
    assert c.phi_reference[2] == 0.0 and math.copysign(1.0, c.phi_reference[2]) == 1.0


def test_levelling_saturates_at_its_limit_and_recovers_at_once() -> None:
    """The integral is clamped at limit / gain: no wind-up beyond the limit."""
    c = _controller(level_gain_per_s=0.5, level_limit_rad=0.004)
    z = _level(c)
    for _ in range(200):
        c.thrust(z, 0.05)
    assert c.phi_reference[0] == pytest.approx(-0.004)
    c.thrust(z, -0.05)  # one step the other way leaves the clamp
    assert c.phi_reference[0] == pytest.approx(-0.004 + 0.5 * 0.01 * 0.05)


def test_a_held_trunk_roll_shifts_the_thrust_towards_levelling_it() -> None:
    """A trunk rolled positive (left side up) for a while: the MPC then aims at a negative
    lean, so at phi = 0 it pushes the lean negative with more thrust on the right side."""
    c = _controller(level_gain_per_s=0.5, level_limit_rad=0.01)
    z = _level(c)
    off = _controller(level_gain_per_s=0.0)
    np.testing.assert_allclose(off.thrust(z, 0.05), c.thrust(_level(c)), atol=1e-3)
    for _ in range(300):
        forces = c.thrust(z, 0.05)[0]
    assert c.phi_reference[0] == pytest.approx(-0.01)
    assert forces[RIGHT].sum() > forces[LEFT].sum() + 1.0
    assert off.phi_reference[0] == 0.0


def test_non_finite_roll_is_ignored() -> None:
    c = _controller()
    c.thrust(_level(c), math.nan)
    assert c.phi_reference[0] == 0.0


# -- bad input ------------------------------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "parameter"), [
    ({"level_gain_per_s": -0.1}, "level_gain_per_s"),
    ({"level_limit_rad": math.nan}, "level_limit_rad"),
    ({"control_period_s": 0.0}, "control_period_s"),
    ({"n": 0}, "n"),
])
def test_bad_parameters_raise_naming_them(kwargs: dict, parameter: str) -> None:
    with pytest.raises(ValueError, match=parameter):
        ThrustMPC(ROBOT, 5.0, 0.06, **kwargs)


def test_bad_shapes_raise_naming_the_argument() -> None:
    c = _controller(2)
    with pytest.raises(ValueError, match="pitch"):
        c.state(np.zeros(2), np.zeros(3), np.zeros(2), np.zeros(2), c.bias_forces)
    with pytest.raises(ValueError, match="produced_thrust_n"):
        c.state(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="z must"):
        c.thrust(np.zeros((1, 8)))
    with pytest.raises(ValueError, match="roll"):
        c.thrust(_level(c), np.zeros(3))
    # Non-finite measurements become 0 in the state.
    z = c.state(np.array([math.nan, 0.1]), 0.0, 0.0, 0.0, c.bias_forces)
    assert z[0, 0] == 0.0 and z[1, 0] == 0.1


def test_the_batch_benchmark_runs_at_minimal_sizes(capsys, load_benchmark) -> None:
    bench = load_benchmark("mpc_batch")
    report = bench.main(["--robots", "1", "3", "--steps", "2", "--repeats", "1",
                         "--options", "daqp", "osqp"])
    for n in ("1", "3"):
        r = report["results"][n]
        assert set(r) == {"daqp", "osqp"} and r["daqp"]["max_deviation_n"] == 0.0
        assert r["daqp"]["update_s"] >= r["daqp"]["qp_s"] > 0
    assert "per robot" in capsys.readouterr().out
