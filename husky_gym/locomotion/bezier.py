"""Bezier curves of any degree over the curve parameter s in [0, 1].

This module owns the curve maths used by the gait generator: Bernstein bases and their
derivatives, evaluation, sub-segments (de Casteljau / blossoming), conversion to the power
(monomial) basis for fast per-tick evaluation, and construction of control points from end
derivatives.

Convention: control points lie along the LAST axis. A ``(12, n)`` array is twelve scalar curves
of degree ``n - 1``; evaluating it at ``s`` of shape ``S`` gives ``(12,) + S``. Units are those of
the control points (metres in the gait code); derivatives are with respect to s, so the caller
divides the k-th derivative by ``duration ** k`` to get a time derivative.
"""

from __future__ import annotations

from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def _as_points(points: ArrayLike, name: str = "points") -> FloatArray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim < 1 or arr.shape[-1] < 1:
        raise ValueError(
            f"{name} must have at least one control point along the last axis, got shape "
            f"{arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def _as_parameter(s: ArrayLike) -> FloatArray:
    arr = np.asarray(s, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError("s must be finite (no NaN or inf)")
    if arr.size and (arr.min() < 0.0 or arr.max() > 1.0):
        raise ValueError(f"s must lie in [0, 1], got values in [{arr.min():.6g}, {arr.max():.6g}]")
    return arr


def _check_order(derivative: int) -> int:
    if isinstance(derivative, bool) or not isinstance(derivative, (int, np.integer)):
        raise ValueError(f"derivative must be a non-negative int, got {derivative!r}")
    if derivative < 0:
        raise ValueError(f"derivative must be a non-negative int, got {derivative}")
    return int(derivative)


def _check_degree(degree: int) -> int:
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) or degree < 0:
        raise ValueError(f"degree must be a non-negative int, got {degree!r}")
    return int(degree)


def bernstein_basis(degree: int, s: ArrayLike, derivative: int = 0) -> FloatArray:
    """Bernstein basis of ``degree`` (or its ``derivative``-th s-derivative) at ``s``.

    Returns shape ``s.shape + (degree + 1,)`` so that ``basis @ points[..., None]``-style
    contractions over the control-point axis give the curve.
    """
    n = _check_degree(degree)
    k = _check_order(derivative)
    s_arr = _as_parameter(s)
    out = np.zeros((*s_arr.shape, n + 1))
    if k > n:
        return out
    # d^k/ds^k B_{i,n} = n!/(n-k)! * sum_j (-1)^(k-j) C(k,j) B_{i-j, n-k}
    m = n - k
    low = np.stack(
        [comb(m, i) * s_arr**i * (1.0 - s_arr) ** (m - i) for i in range(m + 1)], axis=-1
    )
    scale = float(np.prod(np.arange(m + 1, n + 1))) if k else 1.0
    for j in range(k + 1):
        out[..., j : j + m + 1] += (-1) ** (k - j) * comb(k, j) * low
    return scale * out


def derivative_points(points: ArrayLike, order: int = 1) -> FloatArray:
    """Control points of the ``order``-th s-derivative curve (degree ``n - order``).

    For ``order`` above the degree the derivative is identically zero; a single zero control
    point is returned then.
    """
    pts = _as_points(points)
    k = _check_order(order)
    n = pts.shape[-1] - 1
    if k > n:
        return np.zeros((*pts.shape[:-1], 1))
    scale = float(np.prod(np.arange(n - k + 1, n + 1))) if k else 1.0
    return scale * np.diff(pts, n=k, axis=-1)


def evaluate(points: ArrayLike, s: ArrayLike, derivative: int = 0) -> FloatArray:
    """Curve (or its ``derivative``-th s-derivative) at parameter ``s``.

    Args:
        points: control points, shape ``(..., n + 1)`` for a degree-n curve.
        s: curve parameter(s) in [0, 1], any shape ``S``.
        derivative: order of the s-derivative (0 = position).

    Returns:
        Array of shape ``points.shape[:-1] + S``.
    """
    pts = _as_points(points)
    s_arr = _as_parameter(s)
    d_pts = derivative_points(pts, derivative)
    basis = bernstein_basis(d_pts.shape[-1] - 1, s_arr)
    return np.tensordot(d_pts, basis, axes=([-1], [-1]))


def segment(points: ArrayLike, s_start: float, s_end: float) -> FloatArray:
    """Control points of the piece of the curve between ``s_start`` and ``s_end``.

    The returned curve has the same degree and runs over its own s in [0, 1], linearly
    re-parametrised: piece(u) = curve(s_start + u * (s_end - s_start)). Computed by blossoming,
    so ``s_start == s_end`` (a constant piece) and ``s_start > s_end`` (reversed) both work.
    """
    pts = _as_points(points)
    a, b = (float(v) for v in _as_parameter([s_start, s_end]))
    n = pts.shape[-1] - 1
    out = np.empty_like(pts)
    for i in range(n + 1):
        # Blossom with (n - i) arguments equal to a and i equal to b; order does not matter.
        work = pts.copy()
        params = [a] * (n - i) + [b] * i
        for level, t in enumerate(params):
            width = n - level
            work[..., :width] = (1.0 - t) * work[..., :width] + t * work[..., 1 : width + 1]
        out[..., i] = work[..., 0]
    return out


def power_matrix(degree: int) -> FloatArray:
    """Matrix M with ``coeffs = points @ M.T``: Bernstein control points to monomial coefficients.

    ``coeffs[..., j]`` multiplies ``s**j``. The matrix is lower triangular, shape
    ``(degree + 1, degree + 1)``.
    """
    n = _check_degree(degree)
    mat = np.zeros((n + 1, n + 1))
    for j in range(n + 1):
        for i in range(j + 1):
            mat[j, i] = comb(n, j) * comb(j, i) * (-1) ** (j - i)
    return mat


def power_coefficients(points: ArrayLike) -> FloatArray:
    """Monomial coefficients of the curve: ``curve(s) = sum_j coeffs[..., j] * s**j``.

    Same shape as ``points``. Used to evaluate a curve per tick with one small dot product.
    """
    pts = _as_points(points)
    return pts @ power_matrix(pts.shape[-1] - 1).T


def from_end_derivatives(start: ArrayLike, end: ArrayLike, degree: int) -> FloatArray:
    """Control points matching given s-derivatives at both ends of the curve.

    Args:
        start: shape ``(r, ...)``: value, first, ..., (r-1)-th s-derivative at s = 0.
        end: shape ``(r, ...)``: the same at s = 1.
        degree: curve degree n; must satisfy ``n >= 2 r - 1`` so the ends do not overlap.

    Returns:
        Control points, shape ``start.shape[1:] + (degree + 1,)``. The first and last r points
        are fixed by the derivatives; any free points between them are spaced evenly on the
        straight line joining point r-1 and point n-r+1, which keeps the curve tame.
    """
    n = _check_degree(degree)
    d0 = _as_points(np.moveaxis(np.asarray(start, dtype=np.float64), 0, -1), "start")
    d1 = _as_points(np.moveaxis(np.asarray(end, dtype=np.float64), 0, -1), "end")
    if d0.shape != d1.shape:
        raise ValueError(f"start and end must have equal shapes, got {d0.shape} and {d1.shape}")
    r = d0.shape[-1]
    if n < 2 * r - 1:
        raise ValueError(
            f"degree must be >= {2 * r - 1} to match {r} derivatives at each end, got {n}"
        )

    def head(derivs: FloatArray) -> FloatArray:
        # d^k/ds^k at 0 = n!/(n-k)! * Delta^k P_0, and P_k = sum_j C(k, j) Delta^j P_0.
        deltas = [derivs[..., k] / float(np.prod(np.arange(n - k + 1, n + 1))) for k in range(r)]
        return np.stack(
            [sum(comb(k, j) * deltas[j] for j in range(k + 1)) for k in range(r)], axis=-1
        )

    signs = (-1.0) ** np.arange(r)  # reversing the curve flips odd derivatives
    first = head(d0)
    last = head(d1 * signs)[..., ::-1]
    pts = np.empty((*d0.shape[:-1], n + 1))
    pts[..., :r] = first
    pts[..., n - r + 1 :] = last
    free = n + 1 - 2 * r
    if free:
        frac = np.arange(1, free + 1) / (free + 1)
        pts[..., r : n - r + 1] = first[..., -1:] + frac * (last[..., :1] - first[..., -1:])
    return pts
