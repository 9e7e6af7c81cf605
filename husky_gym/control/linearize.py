"""Numerical linearisation (thesis ch. 4.3) and the MPC's attitude error-state.

Jacobians are central differences with step h (~1e-5) of a batched dynamics function
``fn(x, u) -> y`` with x (b, n), u (b, m), y (b, k): all 2 (n + m) perturbed points go to ``fn``
as one batch, so a vectorised model (the HROM) costs one call per linearisation.

The MPC state
-------------
The HROM's state holds a rotation matrix (9 numbers for 3 degrees of freedom); the MPC works in
a minimal error-state instead, the attitude that keeps the robot on a narrow path::

    z = (roll [rad], pitch [rad], w_x [rad/s], w_y [rad/s])

roll and pitch are the intrinsic z-y'-x'' Euler angles (R = Rz(yaw) Ry(pitch) Rx(roll)); the
rates are the trunk's body-frame angular velocity about x and y (what the IMU / the environment
measures), not Euler-angle rates. Everything else (CoM position and velocity, yaw, yaw rate, the
feet) is frozen at the operating point. Inputs are either the thruster wrench about the CoM
``(Fz [N], Mx [N m], My [N m])`` in the trunk frame (the thesis' choice; exact for vertical
thruster axes, where the other wrench components are zero) or the four EDF forces [N].

Note on stiffness: with the ground switched on, the HROM's friction is regularised over
1e-3 m/s, which makes the contact damping of the roll and pitch rates very large (time constants
well below a millisecond). Explicit Euler (the thesis' discretisation) at an MPC step of
milliseconds is then unstable; use ``discretize_zoh`` for such models, or linearise a
free-flight model (``HROMOptions(ground=False)``) and leave the contact to the legs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from husky_gym.dynamics.hrom import (
    HROM,
    OMEGA,
    Feet,
    euler_from_rotation,
    euler_rates,
    pack,
    rotation_from_euler,
    unpack,
)

BatchFn = Callable[[np.ndarray, np.ndarray], np.ndarray]

ATTITUDE_STATES: tuple[str, ...] = ("roll_rad", "pitch_rad", "roll_rate_radps",
                                    "pitch_rate_radps")
WRENCH_INPUTS: tuple[str, ...] = ("fz_n", "mx_nm", "my_nm")
EDF_INPUTS: tuple[str, ...] = ("fr_n", "fl_n", "br_n", "bl_n")
InputKind = Literal["wrench", "edf"]
INPUT_KINDS: tuple[str, ...] = ("wrench", "edf")
DEFAULT_STEP = 1e-5


def _vector(parameter: str, value: object) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim != 1 or not np.all(np.isfinite(a)):
        raise ValueError(f"{parameter} must be a finite 1-D vector, got shape {a.shape}")
    return a


def _step(h: float) -> float:
    if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0):
        raise ValueError(f"h must be a finite number > 0, got {h!r}")
    return float(h)


def _output(fn: BatchFn, xb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    y = np.asarray(fn(xb, ub), dtype=float)
    if y.ndim != 2 or y.shape[0] != xb.shape[0]:
        raise ValueError(f"fn must return shape (batch, k) = ({xb.shape[0]}, k), "
                         f"got shape {y.shape}")
    return y


def jacobians(fn: BatchFn, x: np.ndarray, u: np.ndarray,
              h: float = DEFAULT_STEP) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference Jacobians A = dfn/dx (k, n) and B = dfn/du (k, m) at (x, u).

    One batched call of ``fn`` with 2 (n + m) rows: x + h e_i, x - h e_i (i < n), then
    u + h e_j, u - h e_j (j < m), the other argument held at the operating point. The error is
    O(h^2) times the third derivative, plus rounding of order eps |fn| / h.
    """
    x, u, h = _vector("x", x), _vector("u", u), _step(h)
    n, m = x.size, u.size
    dx = h * np.eye(n)
    du = h * np.eye(m)
    xb = np.concatenate([x + dx, x - dx, np.broadcast_to(x, (2 * m, n))])
    ub = np.concatenate([np.broadcast_to(u, (2 * n, m)), u + du, u - du])
    y = _output(fn, xb, ub)
    a = (y[:n] - y[n:2 * n]).T / (2.0 * h)
    b = (y[2 * n:2 * n + m] - y[2 * n + m:]).T / (2.0 * h)
    return a, b


def jacobians_looped(fn: BatchFn, x: np.ndarray, u: np.ndarray,
                     h: float = DEFAULT_STEP) -> tuple[np.ndarray, np.ndarray]:
    """Reference for ``jacobians``: the same differences, one ``fn`` call per perturbed point."""
    x, u, h = _vector("x", x), _vector("u", u), _step(h)

    def at(xp: np.ndarray, up: np.ndarray) -> np.ndarray:
        return _output(fn, xp[None, :], up[None, :])[0]

    cols_a, cols_b = [], []
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = h
        cols_a.append((at(x + e, u) - at(x - e, u)) / (2.0 * h))
    for j in range(u.size):
        e = np.zeros(u.size)
        e[j] = h
        cols_b.append((at(x, u + e) - at(x, u - e)) / (2.0 * h))
    k = at(x, u).size
    a = np.stack(cols_a, 1) if cols_a else np.zeros((k, 0))
    b = np.stack(cols_b, 1) if cols_b else np.zeros((k, 0))
    return a, b


# -- discretisation -----------------------------------------------------------------------------


def _dt(dt_s: float) -> float:
    if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be a finite number > 0 (s), got {dt_s!r}")
    return float(dt_s)


def discretize_euler(a: np.ndarray, b: np.ndarray, c: np.ndarray,
                     dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Explicit Euler of x_dot = A x + B u + c: (I + dt A, dt B, dt c) (thesis ch. 4.3)."""
    dt = _dt(dt_s)
    a = np.asarray(a, dtype=float)
    return np.eye(a.shape[0]) + dt * a, dt * np.asarray(b, dtype=float), \
        dt * np.asarray(c, dtype=float)


def _expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a degree-18 Taylor polynomial.

    After scaling to norm <= 1/2 the truncated series is accurate to ~1e-19 relative, below
    double rounding; numpy only (the control layer does not depend on scipy.linalg).
    """
    norm = float(np.abs(m).sum(axis=1).max()) if m.size else 0.0
    squarings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    scaled = m / 2.0**squarings
    result = np.eye(m.shape[0])
    term = np.eye(m.shape[0])
    for k in range(1, 19):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def discretize_zoh(a: np.ndarray, b: np.ndarray, c: np.ndarray,
                   dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of x_dot = A x + B u + c over dt_s.

    Stable for stiff A at any step, unlike explicit Euler. Uses the exponential of the block
    matrix [[A, B, c], [0, 0, 0]] dt.
    """
    dt = _dt(dt_s)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c = np.asarray(c, dtype=float)
    n, m = b.shape
    big = np.zeros((n + m + 1, n + m + 1))
    big[:n, :n] = a
    big[:n, n:n + m] = b
    big[:n, -1] = c
    e = _expm(big * dt)
    return e[:n, :n], e[:n, n:n + m], e[:n, -1]


# -- the attitude error-state -------------------------------------------------------------------


def attitude_state(x: np.ndarray) -> np.ndarray:
    """(..., 4) MPC state (roll, pitch, w_x, w_y) of (..., 18) HROM states."""
    s = unpack(x)
    return np.concatenate([euler_from_rotation(s.r)[..., :2], s.w[..., :2]], -1)


@dataclass(frozen=True)
class AttitudeLinearization:
    """z_dot ~= a z + b u + c around (z0, u0), continuous time; z and u as in the module doc.

    c is the affine term c = z_dot(z0, u0) - a z0 - b u0, so the model is right in absolute
    coordinates (an operating point off equilibrium carries its drift in c).
    """

    a: np.ndarray  # (4, 4) 1/s
    b: np.ndarray  # (4, m) per N or N m
    c: np.ndarray  # (4,)
    z0: np.ndarray  # (4,)
    u0: np.ndarray  # (m,)
    z_dot0: np.ndarray  # (4,) z_dot at the operating point

    def discretize(self, dt_s: float, method: str = "euler") -> tuple[np.ndarray, np.ndarray,
                                                                      np.ndarray]:
        """(A_d, B_d, c_d) with z+ = A_d z + B_d u + c_d; method ``"euler"`` or ``"zoh"``."""
        if method == "euler":
            return discretize_euler(self.a, self.b, self.c, dt_s)
        if method == "zoh":
            return discretize_zoh(self.a, self.b, self.c, dt_s)
        raise ValueError(f"method must be one of ('euler', 'zoh'), got {method!r}")


def attitude_dynamics(model: HROM, x_op: np.ndarray, feet: Feet,
                      inputs: str = "wrench") -> BatchFn:
    """Batched z_dot(z, u) of the HROM with everything but roll, pitch, w_x, w_y frozen.

    Args:
        model: the reduced-order model (its options decide ground, gravity, mass model).
        x_op: (18,) operating-point state: supplies CoM position and velocity, yaw, yaw rate.
        feet: leg vectors and rates (trunk frame) held fixed, so the feet move with the trunk.
        inputs: ``"wrench"`` for (Fz, Mx, My) about the CoM, trunk frame, or ``"edf"`` for the
            four EDF forces (N, order FR, FL, BR, BL).
    """
    if inputs not in INPUT_KINDS:
        raise ValueError(f"inputs must be one of {INPUT_KINDS}, got {inputs!r}")
    s = unpack(np.asarray(x_op, dtype=float))
    if s.p.ndim != 1:
        raise ValueError("x_op must be a single (18,) state")
    yaw = float(euler_from_rotation(s.r)[2])
    yaw_rate = float(s.w[2])

    def fn(z: np.ndarray, u: np.ndarray) -> np.ndarray:
        batch = z.shape[:-1]
        angles = np.concatenate([z[..., :2], np.full(batch + (1,), yaw)], -1)
        w = np.concatenate([z[..., 2:4], np.full(batch + (1,), yaw_rate)], -1)
        x = pack(s.p, rotation_from_euler(angles), s.v, w)
        if inputs == "wrench":
            wrench = np.zeros(batch + (6,))
            wrench[..., 2:5] = u
            x_dot = model.f_wrench(x, wrench, feet)
        else:
            x_dot = model.f(x, u, feet)
        return np.concatenate([euler_rates(angles, w)[..., :2], x_dot[..., OMEGA][..., :2]],
                              -1)

    return fn


def linearize_attitude(model: HROM, x_op: np.ndarray, u_op: np.ndarray, feet: Feet,
                       inputs: str = "wrench", h: float = DEFAULT_STEP) -> AttitudeLinearization:
    """Continuous attitude linearisation of the HROM at (x_op, u_op) by batched differences.

    ``u_op`` is (3,) (Fz, Mx, My) for ``inputs="wrench"`` or (4,) EDF forces for ``"edf"``.
    """
    fn = attitude_dynamics(model, x_op, feet, inputs)
    z0 = attitude_state(np.asarray(x_op, dtype=float))
    u0 = _vector("u_op", u_op)
    expected = len(WRENCH_INPUTS) if inputs == "wrench" else len(EDF_INPUTS)
    if u0.size != expected:
        raise ValueError(f"u_op must have {expected} entries for inputs={inputs!r}, "
                         f"got {u0.size}")
    a, b = jacobians(fn, z0, u0, h)
    z_dot0 = fn(z0[None, :], u0[None, :])[0]
    return AttitudeLinearization(a, b, z_dot0 - a @ z0 - b @ u0, z0, u0, z_dot0)
