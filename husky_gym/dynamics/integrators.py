"""Fixed-step integrators for batched state vectors (numpy only).

States are arrays of shape (..., n); the leading dimensions are a batch that every stage carries
through unchanged, so one call advances many states (e.g. the MPC's perturbed copies) at once.
Time is in seconds.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Derivative = Callable[[np.ndarray], np.ndarray]


def rk4_step(derivative: Derivative, x: np.ndarray, dt: float) -> np.ndarray:
    """One classical Runge-Kutta step (thesis eq. 4.7) of x_dot = derivative(x).

    Args:
        derivative: maps a (..., n) state to its (..., n) time derivative; inputs held over the
            step are closed over by the caller (zero-order hold).
        x: (..., n) state at the start of the step.
        dt: step length, s.

    Returns:
        (..., n) state after ``dt``. No projection is applied here: states living on a manifold
        (a rotation matrix) are re-projected by the caller.
    """
    k1 = derivative(x)
    k2 = derivative(x + (0.5 * dt) * k1)
    k3 = derivative(x + (0.5 * dt) * k2)
    k4 = derivative(x + dt * k3)
    return x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def euler_step(derivative: Derivative, x: np.ndarray, dt: float) -> np.ndarray:
    """One explicit Euler step of x_dot = derivative(x); the MPC's discretisation (thesis 4.3)."""
    return x + dt * derivative(x)
