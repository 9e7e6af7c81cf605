"""Thruster allocation: forward map, exact bounded least squares, reachable set."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.optimize import linprog, lsq_linear

from husky_gym.dynamics.allocation import DEFAULT_PRIORITY, ThrusterAllocation
from husky_gym.robot.params import RobotParams, ThrusterParams

FMAX = 20.0
TWIST = np.array([1.0, -1.0, -1.0, 1.0])  # FR + BL - FL - BR: the null space of B by default


@pytest.fixture(scope="module")
def default() -> ThrusterAllocation:
    return ThrusterAllocation.from_params(RobotParams().thruster)


@pytest.fixture(scope="module")
def tilted() -> ThrusterAllocation:
    return ThrusterAllocation.from_params(ThrusterParams(tilt_deg=20.0))


def layouts() -> list[ThrusterAllocation]:
    com = RobotParams().trunk.com_offset_m
    return [
        ThrusterAllocation.from_params(ThrusterParams()),
        ThrusterAllocation.from_params(ThrusterParams(tilt_deg=20.0)),
        ThrusterAllocation.from_params(ThrusterParams(tilt_deg=-30.0), reference_m=com),
        ThrusterAllocation.from_params(ThrusterParams(x_m=0.0)),  # no pitch authority at all
        ThrusterAllocation(  # an irregular layout with skewed axes
            [(0.2, -0.1, 0.3), (0.1, 0.2, 0.25), (-0.15, -0.2, 0.3), (-0.1, 0.1, 0.2)],
            [(0.1, -0.2, 1.0), (0.0, 0.3, 1.0), (-0.2, 0.0, 1.0), (0.0, 0.0, 1.0)],
            15.0, reference_m=(0.02, 0.0, -0.04)),
    ]


def weighted_error(alloc: ThrusterAllocation, f: np.ndarray, w: np.ndarray,
                   priority=DEFAULT_PRIORITY) -> float:
    return float(np.linalg.norm(np.asarray(priority) * (alloc.wrench(f) - w)))


# -- forward map ---------------------------------------------------------------------------------

def test_forward_map_matches_hand_numbers(default: ThrusterAllocation) -> None:
    # Left side only: left side up is +roll.
    np.testing.assert_allclose(default.wrench([0, 10, 0, 10]), [20.0, 3.0, 0.0], atol=1e-12)
    # Front only: nose up is -My (rotation about +y pitches the nose down).
    np.testing.assert_allclose(default.wrench([10, 10, 0, 0]), [20.0, 0.0, -2.4], atol=1e-12)
    np.testing.assert_allclose(default.wrench([0, 0, 0, 20]), [20.0, 3.0, 2.4], atol=1e-12)
    # Vertical axes: no lateral force, no yaw torque; Mx, My as above about the trunk origin.
    np.testing.assert_allclose(default.full_wrench([0, 10, 0, 10]), [0, 0, 20, 3.0, 0, 0],
                               atol=1e-12)


def test_forward_map_about_the_com() -> None:
    com = RobotParams().trunk.com_offset_m
    alloc = ThrusterAllocation.from_params(ThrusterParams(), reference_m=com)
    # Equal thrust acts at x = 0, which is 0.0211 m behind the CoM: nose-down (+My) torque.
    np.testing.assert_allclose(alloc.wrench([5, 5, 5, 5]), [20.0, 0.0, 0.0211 * 20], atol=1e-12)


def test_tilted_axes_wrench(tilted: ThrusterAllocation) -> None:
    t = np.radians(20.0)
    full = tilted.full_wrench([0, 10, 0, 10])
    # Left EDFs lean to +y: lateral force, and the roll lever shrinks to y cos t - z sin t.
    lever = 0.15 * np.cos(t) - 0.30 * np.sin(t)
    np.testing.assert_allclose(full[:5], [0, 20 * np.sin(t), 20 * np.cos(t), 20 * lever, 0],
                               atol=1e-12)
    np.testing.assert_allclose(tilted.wrench([0, 10, 0, 10]), full[2:5], atol=1e-12)


def test_forward_map_is_batched(default: ThrusterAllocation) -> None:
    f = np.random.default_rng(0).uniform(0, FMAX, size=(5, 2, 4))
    assert default.wrench(f).shape == (5, 2, 3)
    assert default.full_wrench(f).shape == (5, 2, 6)
    np.testing.assert_allclose(default.wrench(f)[3, 1], default.wrench(f[3, 1]))


def _bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("n", [1, 3, 64])
def test_forward_map_rows_are_the_single_robot_map_to_the_bit(default, tilted, n: int) -> None:
    forces = np.random.default_rng(n).uniform(0, FMAX, size=(n, 4))
    for alloc in (default, tilted):
        w, full = alloc.wrench(forces), alloc.full_wrench(forces)
        for k in range(n):
            assert _bits(alloc.wrench(forces[k]), w[k])
            assert _bits(alloc.wrench(forces[k:k + 1]), w[k:k + 1])
            assert _bits(alloc.full_wrench(forces[k]), full[k])


def test_matrices_are_read_only(default: ThrusterAllocation) -> None:
    with pytest.raises(ValueError):
        default.matrix[0, 0] = 2.0
    np.testing.assert_allclose(default.full_matrix[[2, 3, 4]], default.matrix)


# -- allocation ----------------------------------------------------------------------------------

def test_symmetric_request_shares_equally(default: ThrusterAllocation, tilted) -> None:
    np.testing.assert_allclose(default.allocate([20.0, 0.0, 0.0]), [5, 5, 5, 5], atol=1e-12)
    fz = 20.0 * np.cos(np.radians(20.0))
    np.testing.assert_allclose(tilted.allocate([fz, 0.0, 0.0]), [5, 5, 5, 5], atol=1e-12)


@pytest.mark.parametrize("index", range(5))
def test_reachable_wrench_is_met_exactly(index: int) -> None:
    alloc = layouts()[index]
    rng = np.random.default_rng(index)
    fmax = alloc.max_thrust_n
    forces = rng.uniform(0, fmax, size=(300, 4))
    # Saturated EDFs too: faces, edges and vertices of the box.
    forces[100:200] = np.where(rng.random((100, 4)) < 0.5, rng.choice([0.0, fmax], (100, 4)),
                               forces[100:200])
    forces[200:216] = np.array(np.meshgrid(*[[0.0, fmax]] * 4)).reshape(4, -1).T
    for f in forces:
        w = alloc.wrench(f)
        out = alloc.allocate(w)
        assert np.all(out >= 0) and np.all(out <= fmax)
        np.testing.assert_allclose(alloc.wrench(out), w, atol=1e-9)


def test_ties_go_to_the_most_equal_sharing(default: ThrusterAllocation) -> None:
    rng = np.random.default_rng(1)
    for _ in range(300):
        w = default.wrench(rng.uniform(0, FMAX, 4))
        f = default.allocate(w)
        c = w[0] / 4.0  # equal sharing for the default layout
        # Exact solutions are f + t TWIST inside the box; brute-force the closest to c (1,1,1,1).
        t = np.linspace(-FMAX, FMAX, 40001)
        line = f + t[:, None] * TWIST
        ok = np.all((line >= 0) & (line <= FMAX), axis=1)
        distances = np.linalg.norm(line[ok] - c, axis=1)
        assert np.linalg.norm(f - c) <= distances.min() + 1e-9


@pytest.mark.parametrize("index", range(5))
def test_bounds_hold_for_any_request(index: int) -> None:
    alloc = layouts()[index]
    rng = np.random.default_rng(10 + index)
    requests = np.vstack([
        rng.normal(0, [100, 10, 10], size=(300, 3)),
        rng.normal(0, 1e6, size=(50, 3)),
        [[1e6, 0, 0], [-1e6, 0, 0], [-50, 0, 0], [0, 1e6, -1e6], [1e300, -1e300, 1e300]],
    ])
    for w in requests:
        f = alloc.allocate(w)
        assert f.shape == (4,)
        assert np.all(np.isfinite(f))
        assert np.all(f >= 0) and np.all(f <= alloc.max_thrust_n)


def test_extreme_requests_and_priorities_stay_finite_without_warnings(
        default: ThrusterAllocation) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for w, p in [([1e300, -1e300, 1e300], DEFAULT_PRIORITY), ([1e308, 0, 0], (1e300, 1, 1)),
                     ([20.0, 1e-300, 0.0], (1e-300, 1e300, 1.0))]:
            f = default.allocate(w, priority=p)
            assert np.all(np.isfinite(f)) and np.all((f >= 0) & (f <= FMAX))
    # Far beyond reach, only the direction of the request matters.
    np.testing.assert_array_equal(default.allocate([1e300, 1e299, 0.0]), [0, 20, 0, 20])


def test_negative_vertical_force_gives_zero_thrust(default: ThrusterAllocation) -> None:
    np.testing.assert_array_equal(default.allocate([-50.0, 0.0, 0.0]), np.zeros(4))


@pytest.mark.parametrize("index", range(5))
@pytest.mark.parametrize("priority", [DEFAULT_PRIORITY, (1.0, 1.0, 1.0), (2.0, 0.5, 0.0)])
def test_unreachable_wrench_matches_bounded_least_squares(index: int, priority) -> None:
    alloc = layouts()[index]
    rng = np.random.default_rng(20 + index)
    p = np.asarray(priority)
    a = p[:, None] * alloc.matrix
    for _ in range(60):
        w = rng.normal(0, [80, 8, 8]) + [40, 0, 0]
        f = alloc.allocate(w, priority=priority)
        ref = lsq_linear(a, p * w, bounds=(0, alloc.max_thrust_n), method="bvls", tol=1e-14)
        # The optimal weighted wrench is unique even where the forces are not.
        assert weighted_error(alloc, f, w, priority) <= np.linalg.norm(ref.fun) + 1e-6
        np.testing.assert_allclose(a @ f, a @ ref.x, atol=1e-6)


def test_unreachable_wrench_satisfies_optimality_conditions(default: ThrusterAllocation) -> None:
    rng = np.random.default_rng(3)
    p = np.asarray(DEFAULT_PRIORITY)
    a = p[:, None] * default.matrix
    for _ in range(300):
        w = rng.normal(0, [80, 10, 10]) + [40, 0, 0]
        f = default.allocate(w)
        grad = a.T @ (a @ f - p * w)
        scale = 1e-8 * (1 + np.abs(grad).max())
        free = (f > 1e-9) & (f < FMAX - 1e-9)
        assert np.all(np.abs(grad[free]) <= scale)
        assert np.all(grad[f <= 1e-9] >= -scale)  # pushing up from 0 would not help
        assert np.all(grad[f >= FMAX - 1e-9] <= scale)  # nor pulling down from the max


def test_priority_decides_what_gives(default: ThrusterAllocation) -> None:
    # 70 N with 6 N m of roll is beyond reach: roll first keeps Mx, force first keeps Fz.
    w = [70.0, 6.0, 0.0]
    roll_first = default.wrench(default.allocate(w, priority=(1.0, 100.0, 1.0)))
    force_first = default.wrench(default.allocate(w, priority=(100.0, 1.0, 1.0)))
    assert abs(roll_first[1] - 6.0) < abs(force_first[1] - 6.0)
    assert abs(force_first[0] - 70.0) < abs(roll_first[0] - 70.0)


def test_zero_max_thrust_allocates_nothing() -> None:
    alloc = ThrusterAllocation.from_params(ThrusterParams(max_thrust_n=0.0))
    np.testing.assert_array_equal(alloc.allocate([20.0, 1.0, 1.0]), np.zeros(4))
    assert alloc.max_roll_torque(0.0) == 0.0


def test_from_params_matches_the_constructor() -> None:
    p = ThrusterParams(tilt_deg=10.0)
    a = ThrusterAllocation.from_params(p)
    b = ThrusterAllocation(p.positions_m(), p.axes(), p.max_thrust_n)
    np.testing.assert_array_equal(a.full_matrix, b.full_matrix)
    assert a.max_thrust_n == p.max_thrust_n
    np.testing.assert_array_equal(a.reference_m, np.zeros(3))


def _requests(alloc: ThrusterAllocation, rng: np.random.Generator) -> np.ndarray:
    """Wrenches inside and outside the reachable set, huge ones, zero and exact vertices."""
    fmax = max(alloc.max_thrust_n, 1.0)
    vertices = np.array(np.meshgrid(*[[0.0, alloc.max_thrust_n]] * 4)).reshape(4, -1).T
    return np.vstack([
        alloc.wrench(rng.uniform(0, fmax, (60, 4))),  # reachable
        alloc.wrench(vertices),
        rng.uniform(-1, 1, (120, 3)) * [60.0, 8.0, 6.0] + [30.0, 0.0, 0.0],
        rng.normal(0, [100, 10, 10], (60, 3)),
        rng.normal(0, 1e6, (10, 3)),
        [[0.0, 0.0, 0.0], [-0.0, -0.0, -0.0], [-50.0, 0.0, 0.0], [1e13, 1.0, -1.0],
         [1e300, -1e300, 1e300], [1e308, 0.0, 0.0], [1e300, 1e299, 0.0], [-1e300, 0.0, 0.0]],
    ])


@pytest.mark.parametrize("index", range(5))
@pytest.mark.parametrize("priority", [DEFAULT_PRIORITY, (1.0, 1.0, 1.0), (2.0, 0.5, 0.0)])
def test_batched_allocation_is_batch_consistent_to_the_bit(index: int, priority) -> None:
    alloc = layouts()[index]
    rng = np.random.default_rng(30 + index)
    requests = _requests(alloc, rng)
    forces = alloc.allocate(requests, priority)
    assert forces.shape == (len(requests), 4)
    assert np.all((forces >= 0) & (forces <= alloc.max_thrust_n))
    for k in range(len(requests)):
        assert _bits(alloc.allocate(requests[k], priority), forces[k]), k
    for n in (1, 3, 64):
        rows = rng.permutation(len(requests))[:n]
        assert _bits(alloc.allocate(requests[rows], priority), forces[rows])


def test_allocation_shapes(default: ThrusterAllocation) -> None:
    assert default.allocate([20.0, 0.0, 0.0]).shape == (4,)
    assert default.allocate([[20.0, 0.0, 0.0]]).shape == (1, 4)
    assert default.allocate(np.zeros((5, 3))).shape == (5, 4)
    assert default.allocate(np.zeros((0, 3))).shape == (0, 4)
    np.testing.assert_allclose(default.allocate([[20.0, 0.0, 0.0]] * 2), np.full((2, 4), 5.0),
                               atol=1e-12)


def test_priority_as_list_or_array_gives_the_same_result(default: ThrusterAllocation) -> None:
    w = [60.0, 5.0, -2.0]
    f = default.allocate(w)
    np.testing.assert_array_equal(default.allocate(w, [1, 10, 3]), f)
    np.testing.assert_array_equal(default.allocate(np.array(w), np.array([1.0, 10.0, 3.0])), f)


# -- reachable set -------------------------------------------------------------------------------

def documented_reachable(w: np.ndarray) -> bool:
    """The docstring's reachable set of the default layout, with 1e-6 margin inside."""
    fz, mx, my = w
    h = min(fz, 80.0 - fz)
    return (abs(mx) / 0.15 <= h - 1e-6 and abs(my) / 0.12 <= h - 1e-6
            and abs(mx) / 0.15 + abs(my) / 0.12 <= 40.0 - 1e-6)


def documented_unreachable(w: np.ndarray) -> bool:
    fz, mx, my = w
    h = min(fz, 80.0 - fz)
    return (abs(mx) / 0.15 >= h + 1e-6 or abs(my) / 0.12 >= h + 1e-6
            or abs(mx) / 0.15 + abs(my) / 0.12 >= 40.0 + 1e-6)


def test_documented_reachable_set_is_exact(default: ThrusterAllocation) -> None:
    rng = np.random.default_rng(4)
    requests = rng.uniform([-5, -7, -6], [85, 7, 6], size=(3000, 3))
    seen = {True: 0, False: 0}
    for w in requests:
        met = weighted_error(default, default.allocate(w), w) < 1e-9
        if documented_reachable(w):
            assert met, w
            seen[True] += 1
        elif documented_unreachable(w):
            assert not met, w
            seen[False] += 1
    assert min(seen.values()) > 300  # both sides of the boundary were exercised


def test_max_roll_torque_default_closed_form(default: ThrusterAllocation) -> None:
    fz = np.linspace(0.0, 80.0, 161)
    np.testing.assert_allclose(default.max_roll_torque(fz), 0.15 * np.minimum(fz, 80 - fz),
                               atol=1e-12)
    assert isinstance(default.max_roll_torque(40.0), float)
    assert default.max_roll_torque(40.0) == pytest.approx(6.0)
    # Forces the box cannot produce with My = 0 reach no roll torque at all.
    assert default.max_roll_torque(-1.0) == 0.0
    assert default.max_roll_torque(81.0) == 0.0


def brute_force_max_roll(alloc: ThrusterAllocation, fz: float, n: int = 401) -> tuple[float, float]:
    """Largest |Mx| on an n x n grid over the 2-D slice {Fz = fz, My = 0} of the force box.

    Returns it with the grid's step in |Mx| (how far below the true maximum it may stay).
    """
    c = alloc.matrix[[0, 2]]
    f0 = np.linalg.lstsq(c, [fz, 0.0], rcond=None)[0]
    null = np.linalg.svd(c)[2][np.linalg.matrix_rank(c):]
    if not np.allclose(c @ f0, [fz, 0.0], atol=1e-9):
        return 0.0, 0.0
    # Fit the grid to the slice: its extent along each null-space direction, by LP.
    extent = []
    for d in null:
        ends = []
        for sign in (1.0, -1.0):
            res = linprog(sign * d, A_eq=c, b_eq=[fz, 0.0],
                          bounds=[(0, alloc.max_thrust_n)] * 4, method="highs")
            if res.status != 0:
                return 0.0, 0.0
            ends.append(d @ (res.x - f0))
        extent.append(np.linspace(min(ends), max(ends), n))
    coords = np.stack(np.meshgrid(*extent), axis=-1).reshape(-1, len(null))
    f = f0 + coords @ null
    f = f[np.all((f >= -1e-12) & (f <= alloc.max_thrust_n + 1e-12), axis=1)]
    step = float(np.linalg.norm([e[1] - e[0] for e in extent]))
    return float(np.abs(f @ alloc.matrix[1]).max()), step * float(np.linalg.norm(alloc.matrix[1]))


def lp_max_roll(alloc: ThrusterAllocation, fz: float) -> float:
    c = alloc.matrix[[0, 2]]
    best = 0.0
    for sign in (1.0, -1.0):
        res = linprog(-sign * alloc.matrix[1], A_eq=c, b_eq=[fz, 0.0],
                      bounds=[(0, alloc.max_thrust_n)] * 4, method="highs")
        if res.status == 0:
            best = max(best, -res.fun)
    return best


@pytest.mark.parametrize("index", [0, 1, 2, 4])
def test_max_roll_torque_against_linprog_and_sampling(index: int) -> None:
    alloc = layouts()[index]
    top = 4 * alloc.max_thrust_n * float(alloc.axes[:, 2].max())
    for fz in np.linspace(-1.0, top + 1.0, 23):
        exact = alloc.max_roll_torque(fz)
        assert exact == pytest.approx(lp_max_roll(alloc, fz), abs=1e-7)
        sampled, step = brute_force_max_roll(alloc, fz)
        # Sampling only finds points inside the slice: never above, and close below.
        assert sampled <= exact + 1e-9
        assert sampled >= exact - 2 * step - 1e-9


def test_max_roll_torque_without_pitch_authority() -> None:
    alloc = ThrusterAllocation.from_params(ThrusterParams(x_m=0.0))  # My is always 0
    fz = np.array([0.0, 10.0, 40.0, 70.0, 80.0])
    np.testing.assert_allclose(alloc.max_roll_torque(fz), 0.15 * np.minimum(fz, 80 - fz),
                               atol=1e-12)
    for value in fz:
        assert alloc.max_roll_torque(value) == pytest.approx(lp_max_roll(alloc, value), abs=1e-7)


def test_max_roll_torque_is_batched(tilted: ThrusterAllocation) -> None:
    fz = np.array([[5.0, 30.0], [60.0, 75.0]])
    out = tilted.max_roll_torque(fz)
    assert out.shape == (2, 2)
    assert out[0, 1] == tilted.max_roll_torque(30.0)


# -- validation ----------------------------------------------------------------------------------

POS = ThrusterParams().positions_m()
AXES = ThrusterParams().axes()


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"positions_m": POS[:3]}, "positions_m"),
    ({"positions_m": [[0, 0, np.nan]] * 4}, "positions_m"),
    ({"axes": [[0, 0, 1]] * 3}, "axes"),
    ({"axes": [[0, 0, 0]] + [[0, 0, 1]] * 3}, "axes"),
    ({"max_thrust_n": -1.0}, "max_thrust_n"),
    ({"max_thrust_n": np.inf}, "max_thrust_n"),
    ({"max_thrust_n": "big"}, "max_thrust_n"),
    ({"reference_m": (0, 0)}, "reference_m"),
])
def test_bad_construction_raises(kwargs: dict, name: str) -> None:
    args = {"positions_m": POS, "axes": AXES, "max_thrust_n": FMAX} | kwargs
    with pytest.raises(ValueError, match=name):
        ThrusterAllocation(**args)


@pytest.mark.parametrize(("wrench", "priority", "name"), [
    ([20.0, 0.0], DEFAULT_PRIORITY, "wrench"),
    ([20.0, np.nan, 0.0], DEFAULT_PRIORITY, "wrench"),
    ([20.0, np.inf, 0.0], DEFAULT_PRIORITY, "wrench"),
    ("20", DEFAULT_PRIORITY, "wrench"),
    ([20.0, 0.0, 0.0], (1.0, 2.0), "priority"),
    ([20.0, 0.0, 0.0], (1.0, -2.0, 1.0), "priority"),
    ([20.0, 0.0, 0.0], (0.0, 0.0, 0.0), "priority"),
    ([20.0, 0.0, 0.0], (1.0, np.nan, 1.0), "priority"),
    ([20.0, 0.0, 0.0], ([1.0], 1.0, 1.0), "priority"),
    (np.zeros((2, 3, 3)), DEFAULT_PRIORITY, "wrench"),
    (np.zeros((4, 2)), DEFAULT_PRIORITY, "wrench"),
    ([[20.0, 0.0, 0.0], [20.0, np.nan, 0.0]], DEFAULT_PRIORITY, r"wrench.*rows \[1\]"),
    ([["a", 0.0, 0.0]], DEFAULT_PRIORITY, "wrench"),
])
def test_bad_allocation_input_raises(default: ThrusterAllocation, wrench, priority,
                                     name: str) -> None:
    with pytest.raises(ValueError, match=name):
        default.allocate(wrench, priority=priority)


def test_bad_forward_input_raises(default: ThrusterAllocation) -> None:
    with pytest.raises(ValueError, match="forces_n"):
        default.wrench([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="forces_n"):
        default.full_wrench([1.0, 2.0, np.nan, 3.0])
    with pytest.raises(ValueError, match="fz_n"):
        default.max_roll_torque(np.nan)
