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
-0.0) the second is kept; and ``fma``, the fused multiply-add (one rounding), for products
written in a fixed order of operations.
"""

from __future__ import annotations

from collections.abc import Callable

import numba
from llvmlite import ir
from numba import types
from numba.extending import intrinsic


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


@intrinsic
def _llvm_fma(typingctx, a, b, c):  # type: ignore[no-untyped-def]  # pragma: no cover
    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        double = ir.DoubleType()
        function = builder.module.declare_intrinsic(
            "llvm.fma", [double], ir.FunctionType(double, [double, double, double]))
        return builder.call(function, args)

    return types.float64(types.float64, types.float64, types.float64), codegen


@kernel
def fma(a: float, b: float, c: float) -> float:  # pragma: no cover - compiled
    """a * b + c with one rounding (IEEE 754 fusedMultiplyAdd): the FMA instruction where the
    CPU has one, else libm's ``fma``, which rounds the same."""
    return _llvm_fma(a, b, c)


__all__ = ["clip", "fma", "kernel", "maximum", "minimum"]
