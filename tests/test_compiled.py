"""The kernels' decorator: numpy's division and min / max rules, no cache needed."""

from __future__ import annotations

import math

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
