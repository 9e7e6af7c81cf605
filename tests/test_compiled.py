"""The kernels' decorator: numpy's division and min / max rules, no cache needed; the fused
multiply-add."""

from __future__ import annotations

import math
from fractions import Fraction

import numba.core.caching
import numpy as np
import pytest

from husky_gym import compiled


def test_kernels_divide_as_numpy_does() -> None:
    @compiled.kernel
    def divide(a, b):
        return a / b

    assert divide(1.0, 0.0) == math.inf
    assert math.isnan(divide(0.0, 0.0))


@pytest.mark.parametrize("a,b", [(1.0, 2.0), (2.0, 1.0), (-0.0, 0.0), (0.0, -0.0),
                                 (math.nan, 1.0), (-math.inf, 0.0)])
def test_minimum_and_maximum_follow_numpy(a: float, b: float) -> None:
    for ours, theirs in ((compiled.minimum, np.minimum), (compiled.maximum, np.maximum)):
        got, want = ours(a, b), float(theirs(a, b))
        assert np.float64(got).tobytes() == np.float64(want).tobytes()


def test_a_kernel_compiles_where_no_cache_can_be_written(monkeypatch) -> None:
    # numba raises at decoration when none of its cache locators finds a writable folder.
    monkeypatch.setattr(numba.core.caching.CacheImpl, "_locator_classes", [])

    @compiled.kernel
    def twice(x):
        return 2.0 * x

    assert twice(1.5) == 3.0


def _exact_fma(a: float, b: float, c: float) -> float:
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def test_fma_rounds_once() -> None:
    rng = np.random.default_rng(3)
    values = rng.normal(size=(2000, 3)) * 10.0 ** rng.integers(-8, 8, (2000, 3))
    for a, b, c in values.tolist():
        assert compiled.fma(a, b, c) == _exact_fma(a, b, c)
    # 0.1 * 10 - 1 is 0 rounded twice, the rounding error of 0.1 times 10 rounded once.
    assert compiled.fma(0.1, 10.0, -1.0) == 5.551115123125783e-17
    assert math.isnan(compiled.fma(math.inf, 0.0, 1.0))
