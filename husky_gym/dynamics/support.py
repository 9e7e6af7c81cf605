"""The support's geometry: the inverted-pendulum lean of the CoM about the support feet.

The robot is treated as an inverted pendulum pivoting on its support feet; its lean is the
angle of the support->CoM line from vertical in the world y-z plane (the roll PID's error, the
thesis ch. 5.1). Batched over a leading axis of N robots and elementwise per robot, so robot k
of a batch gets, to the bit, what it gets alone. The lean uses ``math.atan2`` robot by robot:
numpy's SIMD arctan2 rounds differently from it (and from machine to machine). The readable
numpy form is ``husky_gym.dynamics.reference.support_lean``.
"""

from __future__ import annotations

import math

import numpy as np

from husky_gym.compiled import kernel

N_FEET = 4


def _finite(parameter: str, value: object, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``value`` as a finite float array of exactly ``shape``, or of (3,) or (N, 3) points."""
    expected = "(3,) or (N, 3)" if shape is None else f"{shape}"
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{parameter} must be numbers of shape {expected}") from exc
    if (a.shape != shape) if shape is not None else (a.ndim not in (1, 2) or a.shape[-1] != 3):
        raise ValueError(f"{parameter} must have shape {expected}, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{parameter} must be finite")
    return a


@kernel
def _lean_of(dy: float, dz: float) -> float:  # pragma: no cover - compiled
    """The lean of the lever (dy, dz), support to CoM in the world y-z plane."""
    return math.atan2(-dy, dz)


@kernel
def _lean_rate_of(dy: float, dz: float, vy: float, vz: float) -> float:  # pragma: no cover
    """Its rate with the lever's rate (vy, vz); 0 for a zero lever."""
    norm2 = dy * dy + dz * dz
    return (dy * vz - vy * dz) / norm2 if norm2 > 0.0 else 0.0


@kernel
def _lean_rows(dy, dz):  # pragma: no cover - compiled
    lean = np.empty(dy.shape[0])
    for i in range(dy.shape[0]):
        lean[i] = _lean_of(dy[i], dz[i])
    return lean


@kernel
def _lean_rate_rows(dy, dz, vy, vz):  # pragma: no cover - compiled
    rate = np.empty(dy.shape[0])
    for i in range(dy.shape[0]):
        rate[i] = _lean_rate_of(dy[i], dz[i], vy[i], vz[i])
    return rate


def _lean_rate(dy: np.ndarray, dz: np.ndarray, vy: np.ndarray, vz: np.ndarray) -> np.ndarray:
    return _lean_rate_rows(dy.reshape(-1), dz.reshape(-1), vy.reshape(-1),
                           vz.reshape(-1)).reshape(dy.shape)


def inverted_pendulum_roll(com_world: object, support_world: object) -> float | np.ndarray:
    """Lean of the support->CoM line from vertical in the world y-z plane, rad.

    Args:
        com_world: (N, 3) CoM position, world frame, m; (3,) for one robot.
        support_world: (N, 3) support point, world frame, m, the shape of ``com_world``.

    Returns (N,), or a float for (3,) inputs. Positive when the CoM lies on the -y side of the
    support point, the same sign as a positive trunk roll (left side up).
    """
    com = _finite("com_world", com_world)
    support = _finite("support_world", support_world, com.shape)
    d = com - support
    lean = _lean_rows(d[..., 1].reshape(-1), d[..., 2].reshape(-1))
    return float(lean[0]) if com.ndim == 1 else lean


def inverted_pendulum_roll_rate(com_world: object, com_velocity: object, support_world: object,
                                support_velocity: object) -> float | np.ndarray:
    """Time derivative of ``inverted_pendulum_roll``, rad/s (0 when CoM and support coincide).

    Args:
        com_world, support_world: (N, 3) positions, world frame, m; (3,) for one robot.
        com_velocity, support_velocity: (N, 3) their velocities, world frame, m/s.

    Returns (N,), or a float for (3,) inputs. With d = CoM - support in the y-z plane and its
    rate d': (-d'_y d_z + d_y d'_z) / |d|^2. This is the rate of the lean, which on compliant
    legs is not the trunk's roll rate: a push moves the CoM sideways over the feet while the
    trunk rotates much less.
    """
    com = _finite("com_world", com_world)
    shape = com.shape
    d = com - _finite("support_world", support_world, shape)
    v = _finite("com_velocity", com_velocity, shape) \
        - _finite("support_velocity", support_velocity, shape)
    rate = _lean_rate(d[..., 1], d[..., 2], v[..., 1], v[..., 2])
    return float(rate) if com.ndim == 1 else rate


def support_lean(com_world: object, com_velocity: object, feet_world: object,
                 feet_velocity: object, stance: object) -> tuple[np.ndarray, np.ndarray]:
    """Inverted-pendulum roll about the scheduled support feet and its rate, per robot.

    Args:
        com_world: (N, 3) CoM position, world frame, m.
        com_velocity: (N, 3) CoM velocity, world frame, m/s.
        feet_world: (N, 4, 3) foot positions, world frame, m, order FR, FL, BR, BL.
        feet_velocity: (N, 4, 3) foot velocities, world frame, m/s.
        stance: (N, 4) bool, the feet the gait schedules in stance; a robot with none in
            stance (a flight phase) pivots on all four.

    Returns (roll_error (N,) rad, roll_error_rate (N,) rad/s): the lean of the line from the
    mean of the support feet to the CoM (``inverted_pendulum_roll``), and its rate from the CoM
    velocity relative to the support feet's mean velocity (``inverted_pendulum_roll_rate``).
    """
    com = _finite("com_world", com_world)
    if com.ndim != 2:
        raise ValueError(f"com_world must have shape (N, 3), got shape {com.shape}")
    n = com.shape[0]
    com_v = _finite("com_velocity", com_velocity, (n, 3))
    feet = _finite("feet_world", feet_world, (n, N_FEET, 3))
    feet_v = _finite("feet_velocity", feet_velocity, (n, N_FEET, 3))
    on = np.asarray(stance)
    if on.shape != (n, N_FEET) or on.dtype != bool:
        raise ValueError(f"stance must be booleans of shape {(n, N_FEET)}, "
                         f"got {on.dtype} of shape {on.shape}")
    return support_lean_of_motion(com, com_v, feet, feet_v, on)


def support_lean_of_motion(com_world: np.ndarray, com_velocity: np.ndarray,
                           feet_world: np.ndarray, feet_velocity: np.ndarray,
                           stance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``support_lean`` of finite float arrays of its shapes and a bool stance (N, 4).

    The support point and its velocity are the means of the stance feet's rows, added in leg
    order and divided by the count: the rounding of the single-robot lean, signed zeros
    included.
    """
    return support_lean_rows(com_world, com_velocity, feet_world, feet_velocity, stance)


@kernel
def support_lean_rows(com, com_v, feet, feet_v, stance):  # pragma: no cover - compiled
    """``support_lean`` of trusted inputs (finite float arrays of its shapes, a bool stance
    (N, 4)), unchecked: the compiled loop the step's measurement calls."""
    n, legs = stance.shape
    lean, rate = np.empty(n), np.empty(n)
    for i in range(n):
        flight = True
        for k in range(legs):
            flight = flight and not stance[i, k]
        count = 0.0
        # The position sums start as a float loop sums (-0.0), the velocity's as
        # ndarray.mean(axis=0) does (+0.0); a foot off the support adds -0.0, no change.
        sy, sz, vy, vz = -0.0, -0.0, 0.0, 0.0
        for k in range(legs):
            on = stance[i, k] or flight
            count += 1.0 if on else 0.0
            sy += feet[i, k, 1] if on else -0.0
            sz += feet[i, k, 2] if on else -0.0
            vy += feet_v[i, k, 1] if on else -0.0
            vz += feet_v[i, k, 2] if on else -0.0
        dy, dz = com[i, 1] - sy / count, com[i, 2] - sz / count
        lean[i] = _lean_of(dy, dz)
        rate[i] = _lean_rate_of(dy, dz, com_v[i, 1] - vy / count, com_v[i, 2] - vz / count)
    return lean, rate


__all__ = ["inverted_pendulum_roll", "inverted_pendulum_roll_rate", "support_lean",
           "support_lean_of_motion", "support_lean_rows"]
