"""Tests of husky_gym.locomotion.bezier: evaluation, hull property, derivatives, conversions."""

from __future__ import annotations

import numpy as np
import pytest

from husky_gym.locomotion import bezier

RNG = np.random.default_rng(1234)


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _hull_ccw(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2-D points (N, 2), counter-clockwise (Andrew's monotone chain)."""
    pts = sorted(map(tuple, points))
    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and _cross(np.array(lower[-2]), np.array(lower[-1]), p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(np.array(upper[-2]), np.array(upper[-1]), p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


@pytest.mark.parametrize("degree", [0, 1, 3, 7, 10])
def test_end_points_are_first_and_last_control_points(degree: int) -> None:
    pts = RNG.normal(size=(3, degree + 1))
    assert np.allclose(bezier.evaluate(pts, 0.0), pts[:, 0], atol=1e-14)
    assert np.allclose(bezier.evaluate(pts, 1.0), pts[:, -1], atol=1e-14)


def test_output_shape_is_leading_shape_plus_s_shape() -> None:
    pts = RNG.normal(size=(12, 6))
    assert bezier.evaluate(pts, np.linspace(0, 1, 7)).shape == (12, 7)
    assert bezier.evaluate(pts, 0.3).shape == (12,)
    assert bezier.evaluate(pts, np.full((2, 3), 0.5)).shape == (12, 2, 3)
    assert bezier.evaluate(pts, np.linspace(0, 1, 7), derivative=2).shape == (12, 7)
    assert bezier.evaluate(pts, 0.5, derivative=9).shape == (12,)


def test_curve_stays_within_coordinate_bounds_of_control_points() -> None:
    s = np.linspace(0.0, 1.0, 501)
    for _ in range(20):
        pts = RNG.normal(size=(3, int(RNG.integers(2, 10))))
        curve = bezier.evaluate(pts, s)
        assert np.all(curve >= pts.min(axis=1, keepdims=True) - 1e-12)
        assert np.all(curve <= pts.max(axis=1, keepdims=True) + 1e-12)


def test_2d_curve_stays_inside_convex_hull_of_control_points() -> None:
    s = np.linspace(0.0, 1.0, 301)
    for _ in range(20):
        pts = RNG.normal(size=(2, int(RNG.integers(3, 9))))
        hull = _hull_ccw(pts.T)
        curve = bezier.evaluate(pts, s).T
        for i in range(len(hull)):
            a, b = hull[i], hull[(i + 1) % len(hull)]
            edge = b - a
            # Counter-clockwise hull: inside points are on the left of (or on) every edge.
            side = edge[0] * (curve[:, 1] - a[1]) - edge[1] * (curve[:, 0] - a[0])
            assert np.all(side >= -1e-12 * max(1.0, np.linalg.norm(edge)))


def test_2d_hull_with_scipy_delaunay() -> None:
    spatial = pytest.importorskip("scipy.spatial")
    s = np.linspace(0.0, 1.0, 301)
    pts = np.array([[0.0, 1.0, 2.5, 3.0, 1.5], [0.0, 2.0, 2.2, 0.5, -1.0]])
    tri = spatial.Delaunay(pts.T)
    inside = tri.find_simplex(bezier.evaluate(pts, s[1:-1]).T, tol=1e-12)
    assert np.all(inside >= 0)


@pytest.mark.parametrize("degree", [2, 5, 7])
def test_derivatives_match_central_finite_differences(degree: int) -> None:
    pts = RNG.normal(size=(4, degree + 1))
    s = np.linspace(0.05, 0.95, 19)
    h1, h2 = 1e-6, 1e-4
    fd1 = (bezier.evaluate(pts, s + h1) - bezier.evaluate(pts, s - h1)) / (2 * h1)
    fd2 = (
        bezier.evaluate(pts, s + h2) - 2 * bezier.evaluate(pts, s) + bezier.evaluate(pts, s - h2)
    ) / h2**2
    assert np.allclose(bezier.evaluate(pts, s, derivative=1), fd1, rtol=1e-6, atol=1e-7)
    assert np.allclose(bezier.evaluate(pts, s, derivative=2), fd2, rtol=1e-5, atol=1e-5)


def test_derivative_above_degree_is_zero() -> None:
    pts = RNG.normal(size=(2, 4))
    assert np.array_equal(bezier.evaluate(pts, [0.2, 0.7], derivative=4), np.zeros((2, 2)))


def test_bernstein_basis_partition_of_unity_and_derivative() -> None:
    s = np.linspace(0, 1, 11)
    basis = bezier.bernstein_basis(6, s)
    assert basis.shape == (11, 7)
    assert np.allclose(basis.sum(axis=-1), 1.0)
    assert np.allclose(bezier.bernstein_basis(6, s, derivative=1).sum(axis=-1), 0.0)
    pts = RNG.normal(size=7)
    for k in range(4):
        assert np.allclose(
            bezier.bernstein_basis(6, s, derivative=k) @ pts, bezier.evaluate(pts, s, k)
        )


def test_segment_reparametrises_a_piece_of_the_curve() -> None:
    pts = RNG.normal(size=(3, 8))
    u = np.linspace(0, 1, 21)
    for a, b in [(0.0, 1.0), (0.2, 0.7), (0.5, 0.5), (0.9, 0.1)]:
        piece = bezier.segment(pts, a, b)
        assert np.allclose(bezier.evaluate(piece, u), bezier.evaluate(pts, a + u * (b - a)))


def test_power_coefficients_reproduce_the_curve() -> None:
    pts = RNG.normal(size=(12, 8))
    s = np.linspace(0, 1, 13)
    coef = bezier.power_coefficients(pts)
    powers = s[None, :] ** np.arange(8)[:, None]
    assert np.allclose(coef @ powers, bezier.evaluate(pts, s), atol=1e-12)


def test_from_end_derivatives_matches_requested_derivatives() -> None:
    start = RNG.normal(size=(3, 2))
    end = RNG.normal(size=(3, 2))
    pts = bezier.from_end_derivatives(start, end, 7)
    assert pts.shape == (2, 8)
    for k in range(3):
        assert np.allclose(bezier.evaluate(pts, 0.0, k), start[k])
        assert np.allclose(bezier.evaluate(pts, 1.0, k), end[k])
    with pytest.raises(ValueError, match="degree"):
        bezier.from_end_derivatives(start, end, 4)


@pytest.mark.parametrize("bad", [1.0 + 1e-9, -0.1, np.nan, np.inf])
def test_parameter_outside_unit_interval_or_not_finite_raises(bad: float) -> None:
    with pytest.raises(ValueError, match="s must"):
        bezier.evaluate(np.zeros((3, 4)), [0.5, bad])


def test_invalid_points_and_orders_raise() -> None:
    with pytest.raises(ValueError, match="points must be finite"):
        bezier.evaluate([[0.0, np.nan]], 0.5)
    with pytest.raises(ValueError, match="at least one control point"):
        bezier.evaluate(np.zeros((3, 0)), 0.5)
    with pytest.raises(ValueError, match="derivative"):
        bezier.evaluate(np.zeros(4), 0.5, derivative=-1)
    with pytest.raises(ValueError, match="derivative"):
        bezier.evaluate(np.zeros(4), 0.5, derivative=1.5)  # type: ignore[arg-type]
