"""Constant bundles as records: the form the step's kernels take them in.

A kernel's bundle of constants (a NamedTuple of floats, ints and fixed-shape arrays, built once
and passed on every step) is the readable form; numba types a NamedTuple argument in Python on
every call (~1.4 us for eight fields), a one-element structured array in C (~0.5 us). So the
kernels take ``record(bundle)``, built once next to the bundle, and read ``c = bundle[0]``, then
``c.field`` as before; a nested bundle becomes a nested record (``c.arcs.r``).
"""

from __future__ import annotations

from typing import Any

import numpy as np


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


__all__ = ["record"]
