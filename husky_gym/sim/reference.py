"""The sim kernels' readable reference forms, in numpy and ``math``.

tests/test_kernels.py holds each kernel to its form here; they are not on the step's path.
"""

from __future__ import annotations

import math

import numpy as np


def rpy_rows(quat: np.ndarray) -> np.ndarray:
    """``adapter.rpy_rows``: (N, 3) roll, pitch, yaw (ZYX) of (N, 4) unit quaternions (w, x, y,
    z), the pitch's sine clamped to [-1, 1] (a NaN sine to 1, as the kernel's comparisons do)."""
    w, x, y, z = np.asarray(quat, dtype=float).T
    s = 2.0 * (w * y - z * x)
    s = np.where(s < 1.0, s, 1.0)
    s = np.where(s > -1.0, s, -1.0)
    roll = [math.atan2(a, b) for a, b in zip(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))]
    yaw = [math.atan2(a, b) for a, b in zip(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))]
    pitch = [math.asin(v) for v in s]
    return np.stack([np.array(roll), np.array(pitch), np.array(yaw)], axis=1)


__all__ = ["rpy_rows"]
