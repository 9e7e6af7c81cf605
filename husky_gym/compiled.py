"""Compiled loops over the robots of a batch: the decorator of the step's kernels.

A batch's per-step arithmetic is a few values per robot; as whole-array numpy calls it costs
about a microsecond per call whatever N, which at one robot is most of a step. The step's
kernels therefore loop over the robots (and their feet and joints) in code compiled by numba,
value by value in the order of operations they define: IEEE arithmetic without contraction or
reassociation (no ``fastmath``), libm's transcendentals, so robot k of a batch gets the bits it
gets alone. Their interfaces stay arrays with a leading axis of N robots.

``kernel`` compiles on first use and caches the machine code next to the module
(``__pycache__``; numba falls back to a user cache directory where that is not writable, and
``NUMBA_CACHE_DIR`` names another), so a new process loads it instead of compiling; with no
writable place at all each process compiles its own. Division follows numpy (inf and NaN, no
exception).
The helpers below give numpy's ``minimum`` / ``maximum`` for one pair of values as its x86
loops compute them: NaN from either argument propagates, and of two equal values (0.0 and
-0.0) the second is kept.

Each kernel's readable numpy form lives in its package's ``reference`` module; one harness
(tests/test_kernels.py) holds the two together to a stated tolerance.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
import numpy as np


def kernel(function: Callable) -> Callable:
    """``function`` compiled by numba in nopython mode, cached where a cache can be written."""
    try:
        return numba.njit(cache=True, nogil=True, error_model="numpy")(function)
    except RuntimeError:  # numba found no writable cache location
        return numba.njit(nogil=True, error_model="numpy")(function)


@kernel
def maximum(a: float, b: float) -> float:
    """``np.maximum(a, b)`` of two floats."""
    return a if (a > b or a != a) else b


@kernel
def minimum(a: float, b: float) -> float:
    """``np.minimum(a, b)`` of two floats."""
    return a if (a < b or a != a) else b


@kernel
def clip(x: float, low: float, high: float) -> float:
    """``np.clip(x, low, high)`` of one float: ``minimum(maximum(x, low), high)``."""
    return minimum(maximum(x, low), high)


# Constant bundles as records: the form the step's kernels take them in. A kernel's bundle of
# constants (a NamedTuple of floats, ints and fixed-shape arrays, built once and passed on every
# step) is the readable form; numba types a NamedTuple argument in Python on every call (~1.4 us
# for eight fields), a one-element structured array in C (~0.5 us). So the kernels take
# ``record(bundle)``, built once next to the bundle, and read ``c = bundle[0]``, then ``c.field``
# as before; a nested bundle becomes a nested record (``c.arcs.r``).

def _dtype(bundle: Any) -> np.dtype:
    fields: list[tuple[Any, ...]] = []
    for name, value in zip(bundle._fields, bundle, strict=True):
        if hasattr(value, "_fields"):
            fields.append((name, _dtype(value)))
            continue
        arr = np.asarray(value)
        fields.append((name, arr.dtype, arr.shape) if arr.shape else (name, arr.dtype))
    return np.dtype(fields, align=True)


def _fill(out: np.ndarray, bundle: Any) -> None:
    for name, value in zip(bundle._fields, bundle, strict=True):
        if hasattr(value, "_fields"):
            _fill(out[name], value)
        else:
            out[name] = value


def record(bundle: Any) -> np.ndarray:
    """``bundle`` (a NamedTuple of floats, ints, bools, fixed-shape arrays and such bundles) as
    a read-only aligned structured array of one element, a field per entry with its name, dtype
    and shape; the values are the bundle's, bit for bit."""
    out = np.zeros(1, _dtype(bundle))
    _fill(out, bundle)
    out.flags.writeable = False
    return out


__all__ = ["clip", "kernel", "maximum", "minimum", "record"]
