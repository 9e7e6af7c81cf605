"""Tests for husky_gym.locomotion.kinematics: FK/IK round trip, Jacobian, projection, validation."""

from __future__ import annotations

import numpy as np
import pytest

from husky_gym.locomotion.kinematics import (
    DEFAULT_JOINT_LOWER,
    DEFAULT_JOINT_UPPER,
    LegKinematics,
)

LEG = LegKinematics()

# A non-default leg whose ranges are off-centre (hf centre != 0, hs beyond +-90 deg, knee up to
# pi) exercises the general code paths that the symmetric defaults skip.
ODD_LEG = LegKinematics(
    thigh_length=0.3,
    shank_length=0.2,
    joint_lower=np.array([-0.3, -2.5, 0.05]),
    joint_upper=np.array([0.9, 1.2, np.pi]),
)


def random_joints(leg: LegKinematics, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(leg.joint_lower, leg.joint_upper, size=(n, 3))


def workspace_samples(leg: LegKinematics, seed: int, n: int = 15_000) -> np.ndarray:
    """Dense reachable points: interior joints plus every face of the joint box (boundary)."""
    rng = np.random.default_rng(seed)
    blocks = [rng.uniform(leg.joint_lower, leg.joint_upper, size=(n, 3))]
    for j in range(3):
        for limit in (leg.joint_lower[j], leg.joint_upper[j]):
            face = rng.uniform(leg.joint_lower, leg.joint_upper, size=(n, 3))
            face[:, j] = limit
            blocks.append(face)
    return leg.forward(np.concatenate(blocks))


def nearest_sample_distance(samples: np.ndarray, targets: np.ndarray) -> np.ndarray:
    return np.array([np.sqrt(((samples - t) ** 2).sum(axis=1)).min() for t in targets])


# ---------------------------------------------------------------- forward kinematics


def test_forward_matches_rotation_chain() -> None:
    def rx(a: float) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a: float) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    l1, l2 = LEG.thigh_length, LEG.shank_length
    q = random_joints(LEG, 50, seed=1)
    expected = np.array(
        [
            rx(hf) @ ry(hs) @ (np.array([0, 0, -l1]) + ry(k) @ np.array([0, 0, -l2]))
            for hf, hs, k in q
        ]
    )
    np.testing.assert_allclose(LEG.forward(q), expected, atol=1e-15)


def test_forward_sign_conventions() -> None:
    straight = LEG.forward([0.0, 0.0, 0.0])
    np.testing.assert_allclose(straight, [0.0, 0.0, -0.53], atol=1e-15)
    assert LEG.forward([0.0, 0.3, 0.0])[0] < 0.0  # +hs swings the foot backward
    assert LEG.forward([0.0, 0.0, 0.3])[0] < 0.0  # +knee folds the shank backward
    assert LEG.forward([0.3, 0.0, 0.0])[1] > 0.0  # +hf moves the foot toward +y


def test_batch_shapes_and_vectorisation() -> None:
    q = random_joints(LEG, 8, seed=2).reshape(2, 4, 3)
    p = LEG.forward(q)
    assert p.shape == (2, 4, 3)
    np.testing.assert_array_equal(p[1, 2], LEG.forward(q[1, 2]))
    q_back, ok = LEG.inverse(p)
    assert q_back.shape == (2, 4, 3) and ok.shape == (2, 4) and ok.dtype == np.bool_
    single, ok_single = LEG.inverse(p[0, 0])
    assert single.shape == (3,) and ok_single.shape == ()
    assert LEG.jacobian(q).shape == (2, 4, 3, 3)
    empty_q, empty_ok = LEG.inverse(np.zeros((0, 3)))
    assert empty_q.shape == (0, 3) and empty_ok.shape == (0,)


# ---------------------------------------------------------------- inverse kinematics


@pytest.mark.parametrize("leg", [LEG, ODD_LEG], ids=["default", "odd"])
def test_ik_round_trip_over_workspace(leg: LegKinematics) -> None:
    q = random_joints(leg, 20_000, seed=3)
    p = leg.forward(q)
    q_ik, ok = leg.inverse(p)
    assert ok.all()
    assert np.abs(leg.forward(q_ik) - p).max() < 1e-9
    assert leg.in_range(q_ik).all()
    # hf is undefined when the foot is on the HF axis; skip the measure-zero neighbourhood.
    l1, l2 = leg.thigh_length, leg.shank_length
    depth = l1 * np.cos(q[:, 1]) + l2 * np.cos(q[:, 1] + q[:, 2])
    well_posed = np.abs(depth) > 1e-6
    assert np.abs(q_ik - q)[well_posed].max() < 1e-8
    # Both plane orientations must be covered: feet below and above the hip in the leg plane.
    assert (depth > 0).any() and (depth < 0).any()


@pytest.mark.parametrize("leg", [LEG, ODD_LEG], ids=["default", "odd"])
def test_ik_on_the_joint_limits(leg: LegKinematics) -> None:
    # Feet on the workspace boundary (one joint at a limit) are reachable up to rounding.
    p = workspace_samples(leg, seed=9, n=500)[500:]
    q_ik, ok = leg.inverse(p)
    assert ok.mean() > 0.99
    assert np.abs(leg.forward(q_ik) - p).max() < 1e-9


def test_mixed_batch_matches_one_by_one() -> None:
    rng = np.random.default_rng(10)
    p = np.concatenate([LEG.forward(random_joints(LEG, 6, seed=11)), EXTREME_TARGETS])
    p = p[rng.permutation(len(p))]
    q, ok = LEG.inverse(p)
    for i in range(len(p)):
        q_i, ok_i = LEG.inverse(p[i])
        np.testing.assert_allclose(q[i], q_i, atol=1e-15)
        assert ok[i] == ok_i


def test_ik_four_legs_at_once() -> None:
    q = np.deg2rad([[5.0, -20.0, 40.0], [-5.0, -20.0, 40.0], [10.0, 10.0, 60.0], [0, 30, 100]])
    q_ik, ok = LEG.inverse(LEG.forward(q))
    assert ok.all()
    np.testing.assert_allclose(q_ik, q, atol=1e-12)


def test_neutral_stance() -> None:
    q = LEG.neutral(0.5)
    assert np.rad2deg(q[2]) == pytest.approx(38.8, abs=0.05)
    assert q[0] == 0.0 and q[1] < 0.0  # thigh forward, knee pointing forward
    np.testing.assert_allclose(LEG.forward(q), [0.0, 0.0, -0.5], atol=1e-12)
    heights = np.array([[0.35, 0.4], [0.45, 0.5]])
    qs = LEG.neutral(heights)
    assert qs.shape == (2, 2, 3)
    np.testing.assert_allclose(LEG.forward(qs)[..., 2], -heights, atol=1e-12)


@pytest.mark.parametrize("height", [0.0, -0.1, np.nan, 0.6, 0.05])
def test_neutral_rejects_bad_height(height: float) -> None:
    with pytest.raises(ValueError, match="height"):
        LEG.neutral(height)


# ---------------------------------------------------------------- projection


EXTREME_TARGETS = np.array(
    [
        [0.0, 0.0, 0.0],  # at the hip
        [0.0, 0.0, 0.3],  # above the hip
        [0.0, 0.0, 0.05],  # just above the hip
        [0.0, 0.0, -0.02],  # too close, under the hip
        [2.0, 0.0, 0.0],  # far forward
        [-2.0, 0.0, -0.1],  # far behind
        [0.0, 0.0, -3.0],  # far below
        [0.0, 1.0, 0.0],  # laterally extreme, level with the hip
        [0.0, -0.5, -0.01],  # laterally extreme, just below
        [0.1, 0.4, -0.3],  # beyond the hf range
        [0.3, 0.3, 0.3],
        [1e6, -2e6, 3e6],  # very far
    ]
)


@pytest.mark.parametrize("leg", [LEG, ODD_LEG], ids=["default", "odd"])
def test_projection_is_nearest_reachable_point(leg: LegKinematics) -> None:
    rng = np.random.default_rng(4)
    targets = np.concatenate(
        [EXTREME_TARGETS[:-1], rng.uniform(-0.8, 0.8, size=(80, 3)), rng.normal(size=(20, 3))]
    )
    q, ok = leg.inverse(targets)
    assert np.isfinite(q).all() and leg.in_range(q).all()
    dist = np.linalg.norm(leg.forward(q) - targets, axis=1)
    assert (dist[ok] < 1e-9).all()
    assert (~ok).sum() > 60
    # reachable is decided correctly: unreachable targets really are off the workspace ...
    samples = workspace_samples(leg, seed=5)
    nearest = nearest_sample_distance(samples, targets)
    assert (dist[~ok] > 1e-9).all()
    # ... and the projected point is at least as near as every sampled reachable point,
    # including samples on the workspace boundary (the projection is exact, not heuristic).
    assert (dist <= nearest + 1e-12).all()


def test_projection_flags_and_shapes_extremes() -> None:
    q, ok = LEG.inverse(EXTREME_TARGETS)
    assert not ok.any()
    assert np.isfinite(q).all() and LEG.in_range(q).all()


def test_projection_of_points_pushed_off_the_boundary() -> None:
    # A point at distance e outside a boundary face along its outward normal projects back
    # to (within e of) the boundary point: check the knee-at-lower-limit sphere (full
    # extension), whose outward normal is radial.
    rng = np.random.default_rng(6)
    q = rng.uniform(LEG.joint_lower, LEG.joint_upper, size=(200, 3))
    q[:, 2] = LEG.joint_lower[2]
    q[:, :2] *= 0.5  # stay away from the sphere's edges
    p = LEG.forward(q)
    target = p * (1.0 + 0.05 / np.linalg.norm(p, axis=1, keepdims=True))
    q_ik, ok = LEG.inverse(target)
    assert not ok.any()
    np.testing.assert_allclose(LEG.forward(q_ik), p, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(LEG.forward(q_ik) - target, axis=1), 0.05)


def test_huge_and_tiny_targets_stay_finite() -> None:
    targets = np.array([[1e300, -1e300, 1e300], [-1e308, 0.0, 0.0], [1e-300, 0.0, -1e-300]])
    q, ok = LEG.inverse(targets)
    assert np.isfinite(q).all() and LEG.in_range(q).all() and not ok.any()
    # Far straight ahead, the nearest point is the most forward point of the workspace.
    q_fwd, _ = LEG.inverse([1e300, 0.0, 0.0])
    forward_reach = LEG.forward(q_fwd)[0]
    assert forward_reach == pytest.approx(workspace_samples(LEG, seed=7)[:, 0].max(), abs=1e-3)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_raises(bad: float) -> None:
    with pytest.raises(ValueError, match="p must be finite"):
        LEG.inverse([[0.0, 0.0, -0.4], [0.0, bad, -0.4]])
    with pytest.raises(ValueError, match="q must be finite"):
        LEG.forward([0.0, bad, 0.3])
    with pytest.raises(ValueError, match="q must be finite"):
        LEG.jacobian([0.0, bad, 0.3])


@pytest.mark.parametrize("shape", [(), (2,), (4, 2), (3, 4)])
def test_wrong_shape_raises(shape: tuple[int, ...]) -> None:
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        LEG.inverse(np.zeros(shape))
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        LEG.forward(np.zeros(shape))


# ---------------------------------------------------------------- Jacobian


@pytest.mark.parametrize("leg", [LEG, ODD_LEG], ids=["default", "odd"])
def test_jacobian_matches_central_differences(leg: LegKinematics) -> None:
    q = random_joints(leg, 200, seed=8)
    h = 1e-6
    numeric = np.empty((*q.shape, 3))
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = h
        numeric[..., j] = (leg.forward(q + dq) - leg.forward(q - dq)) / (2 * h)
    assert np.abs(leg.jacobian(q) - numeric).max() < 1e-7


# ---------------------------------------------------------------- construction


def test_defaults_and_immutability() -> None:
    np.testing.assert_allclose(np.rad2deg(LEG.joint_lower), [-35.0, -90.0, 10.0])
    np.testing.assert_allclose(np.rad2deg(LEG.joint_upper), [35.0, 90.0, 160.0])
    assert LEG.thigh_length == 0.25 and LEG.shank_length == 0.28
    fresh = LegKinematics()
    assert fresh == LEG
    assert hash(fresh) == hash(LEG)
    assert LEG != ODD_LEG
    with pytest.raises(AttributeError):
        LEG.thigh_length = 0.3  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        LEG.joint_lower[0] = 0.0
    lower = DEFAULT_JOINT_LOWER.copy()
    leg = LegKinematics(joint_lower=lower, joint_upper=DEFAULT_JOINT_UPPER)
    lower[2] = 1.0  # the instance keeps its own copy
    assert leg.joint_lower[2] == DEFAULT_JOINT_LOWER[2]
    assert LEG.max_reach == pytest.approx(np.linalg.norm(LEG.forward([0.0, 0.0, 0.1745329])), 1e-6)
    assert LEG.min_reach < LEG.max_reach


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"thigh_length": 0.0}, "thigh_length"),
        ({"thigh_length": -0.1}, "thigh_length"),
        ({"thigh_length": np.nan}, "thigh_length"),
        ({"thigh_length": "long"}, "thigh_length"),
        ({"shank_length": -0.28}, "shank_length"),
        ({"shank_length": np.inf}, "shank_length"),
        ({"joint_lower": [0.0, 0.0]}, "joint_lower"),
        ({"joint_upper": [[0.1, 0.2, 0.3]]}, "joint_upper"),
        ({"joint_lower": [0.0, np.nan, 0.2]}, "joint_lower"),
        ({"joint_lower": [0.7, -1.0, 0.2]}, "joint_lower"),  # hf lower > upper
        ({"joint_upper": [0.6, -1.6, 2.0]}, "joint_upper"),  # hs upper < lower
        ({"joint_lower": [-0.6, -1.5, -0.1]}, "joint_lower"),  # knee not always bent
        ({"joint_upper": [0.6, 4.0, 2.0]}, "joint_upper"),  # outside [-pi, pi]
        ({"joint_lower": [-1.6, -1.5, 0.2], "joint_upper": [1.6, 1.5, 2.0]}, "hf range"),
    ],
)
def test_invalid_construction_names_parameter(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        LegKinematics(**kwargs)


# ---------------------------------------------------------------- batches of robots


@pytest.mark.parametrize("leg", [LEG, ODD_LEG], ids=["default", "odd"])
@pytest.mark.parametrize("n", [1, 3, 64])
def test_ik_of_a_batch_is_the_ik_of_each_robot_to_the_bit(leg: LegKinematics, n: int) -> None:
    rng = np.random.default_rng(n)
    p = leg.forward(rng.uniform(leg.joint_lower, leg.joint_upper, (n, 4, 3)))
    # Nudge some targets off the workspace and throw some far: the projection branch.
    p += rng.normal(0.0, 0.02, p.shape) * (rng.random((n, 4, 1)) < 0.5)
    p[rng.random((n, 4)) < 0.2] *= 3.0
    q, ok = leg.inverse(p)
    assert q.shape == (n, 4, 3) and ok.shape == (n, 4)
    assert 0 < ok.sum() < ok.size or n == 1
    for k in range(n):
        q_one, ok_one = leg.inverse(p[k : k + 1])
        assert np.array_equal(q_one[0], q[k]) and np.array_equal(ok_one[0], ok[k])
        q_legs, ok_legs = leg.inverse(p[k])
        assert np.array_equal(q_legs, q[k]) and np.array_equal(ok_legs, ok[k])
        for i in range(4):
            q_foot, ok_foot = leg.inverse(p[k, i])
            assert np.array_equal(q_foot, q[k, i]) and bool(ok_foot) == ok[k, i]
