"""Linearised model predictive control on the thrusters (thesis ch. 4.3), for a batch of robots.

Model (discrete, affine, possibly time-varying over the horizon), the same for the N robots of
one ``LinearMPC``; each robot has its own initial state and references::

    x_{k+1} = A_k x_k + B_k u_k + c_k,   k = 0 .. H-1,   x_0 = measured state

Cost (no factor 1/2), subject to box bounds u_min <= u_k <= u_max::

    J = sum_{k<H} (x_k - r_k)' Q (x_k - r_k) + (u_k - s_k)' R (u_k - s_k)
        + (x_H - r_H)' Q_H (x_H - r_H)

Solvers (``MPCParams.solver``): ``"daqp"`` (default) solves the condensed QP, whose Hessian
depends only on the model and the weights (factorised once, shared by the batch), exactly, each
robot warm-started from its own previous active set; ``"osqp"`` solves the sparse QP, one
workspace per robot, to ``eps_abs``/``eps_rel``. Either way a solve depends only on its data
and its warm start, so robot k of a batch equals a batch of one fed robot k's inputs. A solve
that does not end "solved" returns the robot's fallback input and says so in the diagnostics.
How each formulation is built is in the docs' Controllers page; ``benchmarks/mpc_batch.py``
times both solvers against N.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

Weights = Sequence[float] | Sequence[Sequence[float]] | np.ndarray
SOLVERS = ("daqp", "osqp")
_OSQP_NO_LIMIT_S = 1e10  # OSQP's own default time limit, i.e. none
# OSQP's step size and its adaptation: OSQP's default rho, adapted every 25 iterations (OSQP's
# default interval 0 adapts on a share of the measured setup time, which makes results depend
# on the machine's load). Each solve starts from this rho, so a solve depends only on its data
# and warm start.
_RHO = 0.1
_RHO_INTERVAL = 25
_PSD_TOL = 1e-10
_DAQP_INF = 1e30  # DAQP's infinity: bounds beyond it are none
_DAQP_UPPER, _DAQP_LOWER = 1, 3  # sense flags of an active upper / lower bound (ACTIVE, +LOWER)
_DAQP_STATUS = {1: "solved", 2: "solved with soft constraints violated", -1: "infeasible",
                -2: "cycling", -3: "unbounded", -4: "maximum iterations reached",
                -5: "non-convex", -6: "overdetermined initial active set",
                -7: "run time limit reached", -8: "unsupported problem"}


def _fail(parameter: str, allowed: str, value: object) -> None:
    raise ValueError(f"{parameter} must be {allowed}, got {value!r}")


def _weights(parameter: str, value: object, size: int | None = None) -> tuple:
    """Validated weight vector (n,) >= 0 or symmetric PSD matrix (n, n), as nested tuples."""
    try:
        w = np.array(value, dtype=float)
    except (TypeError, ValueError):
        _fail(parameter, "numbers: a vector (n,) or a square matrix (n, n)", value)
    if w.ndim not in (1, 2) or w.size == 0 or (w.ndim == 2 and w.shape[0] != w.shape[1]):
        _fail(parameter, "a non-empty vector (n,) or a square matrix (n, n)",
              f"shape {w.shape}")
    if size is not None and w.shape[0] != size:
        _fail(parameter, f"of size {size} (like the state/input it weighs)", f"shape {w.shape}")
    if not np.all(np.isfinite(w)):
        _fail(parameter, "finite", w.tolist())
    if w.ndim == 1:
        if np.any(w < 0):
            _fail(parameter, "non-negative weights", w.tolist())
        return tuple(float(v) for v in w)
    if not np.allclose(w, w.T, rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(w).max()))):
        _fail(parameter, "symmetric", w.tolist())
    scale = max(1.0, float(np.abs(w).max()))
    if float(np.linalg.eigvalsh(w).min()) < -_PSD_TOL * scale:
        _fail(parameter, "positive semi-definite", w.tolist())
    return tuple(tuple(float(v) for v in row) for row in w)


def _matrix(w: tuple) -> np.ndarray:
    a = np.array(w, dtype=float)
    return np.diag(a) if a.ndim == 1 else a


@dataclass(frozen=True)
class MPCParams:
    """Horizon, weights, bounds and solver settings of ``LinearMPC``.

    Defaults fit the attitude MPC of the Husky Carbon: state (roll, pitch, w_x, w_y), inputs
    (Fz [N], Mx [N m], My [N m]); the bounds are the default layout's reach (allocation module
    doc: 0..80 N, |Mx| <= 6 N m, |My| <= 4.8 N m), the horizon 10 steps of 20 ms.

    Attributes:
        horizon: H, prediction steps, int >= 1.
        dt_s: step of the discrete model, s (> 0); the MPC uses it only to document the model
            it is given, and callers discretise with it.
        q: state weights, (nx,) >= 0 or (nx, nx) symmetric PSD.
        r: input weights, (nu,) >= 0 or (nu, nu) symmetric PSD.
        terminal: terminal state weight Q_H, same forms as q; None means q.
        u_min, u_max: (nu,) input bounds (-inf / inf allowed), u_min <= u_max.
        solver: ``"daqp"`` (condensed QP, exact active-set solve) or ``"osqp"`` (sparse QP,
            ADMM to the tolerances below); module doc.
        time_limit_s: wall-time limit per solve, s (> 0), or None for none (DAQP checks it
            every 32 iterations).
        max_iter: iteration limit per solve, int >= 1.
        eps_abs, eps_rel: OSQP's tolerances (> 0); DAQP solves to machine precision.
        polish: let OSQP polish the solution (more accurate, slower).
        accept_inaccurate: treat OSQP's "solved inaccurate" as a success instead of a fallback.
    """

    horizon: int = 10
    dt_s: float = 0.02
    q: Weights = (200.0, 200.0, 2.0, 2.0)
    r: Weights = (1e-3, 1.0, 1.0)
    terminal: Weights | None = None
    u_min: Sequence[float] = (0.0, -6.0, -4.8)
    u_max: Sequence[float] = (80.0, 6.0, 4.8)
    solver: str = "daqp"
    time_limit_s: float | None = 5e-3
    max_iter: int = 4000
    eps_abs: float = 1e-5
    eps_rel: float = 1e-5
    polish: bool = False
    accept_inaccurate: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, (int, np.integer)) \
                or self.horizon < 1:
            _fail("horizon", "an int >= 1", self.horizon)
        object.__setattr__(self, "horizon", int(self.horizon))
        if not (isinstance(self.dt_s, (int, float)) and math.isfinite(self.dt_s)
                and self.dt_s > 0):
            _fail("dt_s", "a finite number > 0 (s)", self.dt_s)
        q = _weights("q", self.q)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "r", _weights("r", self.r))
        if self.terminal is not None:
            object.__setattr__(self, "terminal", _weights("terminal", self.terminal, len(q)))
        nu = len(self.r)
        bounds = []
        for name in ("u_min", "u_max"):
            try:
                b = np.array(getattr(self, name), dtype=float)
            except (TypeError, ValueError):
                _fail(name, f"numbers of shape ({nu},)", getattr(self, name))
            if b.shape != (nu,):
                _fail(name, f"of shape ({nu},) like r", f"shape {b.shape}")
            if np.any(np.isnan(b)):
                _fail(name, "numbers (not NaN)", b.tolist())
            bounds.append(b)
            object.__setattr__(self, name, tuple(float(v) for v in b))
        if np.any(bounds[0] > bounds[1]) or np.any(bounds[0] == np.inf) \
                or np.any(bounds[1] == -np.inf):
            _fail("u_min", f"<= u_max {list(self.u_max)} and not +inf", list(self.u_min))
        if self.solver not in SOLVERS:
            _fail("solver", f"one of {SOLVERS}", self.solver)
        if self.time_limit_s is not None and not (
                isinstance(self.time_limit_s, (int, float)) and math.isfinite(self.time_limit_s)
                and self.time_limit_s > 0):
            _fail("time_limit_s", "a finite number > 0 (s) or None", self.time_limit_s)
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, (int, np.integer)) \
                or self.max_iter < 1:
            _fail("max_iter", "an int >= 1", self.max_iter)
        for name in ("eps_abs", "eps_rel"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                _fail(name, "a finite number > 0", value)

    @property
    def nx(self) -> int:
        """State size, from q."""
        return len(self.q)

    @property
    def nu(self) -> int:
        """Input size, from r."""
        return len(self.r)

    def q_matrix(self) -> np.ndarray:
        return _matrix(self.q)

    def r_matrix(self) -> np.ndarray:
        return _matrix(self.r)

    def terminal_matrix(self) -> np.ndarray:
        return _matrix(self.q if self.terminal is None else self.terminal)


# -- the plan under the model (diagnostics) ------------------------------------------------------

def _rollout(a: np.ndarray, b: np.ndarray, c: np.ndarray, x0: np.ndarray,
             inputs: np.ndarray) -> np.ndarray:
    """(H + 1, nx) states of one robot's plan: a (H, nx, nx), b (H, nx, nu), c (H, nx)."""
    states = np.empty((inputs.shape[0] + 1, x0.shape[0]))
    states[0] = x0
    for k in range(inputs.shape[0]):
        states[k + 1] = a[k] @ states[k] + b[k] @ inputs[k] + c[k]
    return states


def _cost(weights: tuple[np.ndarray, np.ndarray, np.ndarray], states: np.ndarray,
          inputs: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray) -> float:
    """J of one robot's plan (module doc); x_ref (H + 1, nx), u_ref (H, nu)."""
    q, r, qf = weights
    dx = states - x_ref
    du = inputs - u_ref
    stage = np.einsum("ki,ij,kj->", dx[:-1], q, dx[:-1])
    return float(stage + np.einsum("ki,ij,kj->", du, r, du) + dx[-1] @ qf @ dx[-1])


@dataclass(frozen=True)
class MPCDiagnostics:
    """What one solve for N robots did (leading axis N).

    status: (N,) str, "solved" or why not ("maximum iterations reached", ...).
    iterations: (N,) int, the solver's iterations (ADMM steps or active-set changes).
    solve_time_s: (N,) the solver's own solve time, s; wall_time_s: the whole call, s.
    fallback_used: (N,) bool, True where ``inputs`` is the fallback, not the QP's answer.
    inputs: (N, H, nu) planned inputs (the fallback repeated on fallback).
    states: (N, H + 1, nx) predicted states of the plan under the model (computed on first
        access, robot by robot).
    cost: (N,) J of the returned plan (NaN where the fallback was used; computed on first
        access).
    """

    status: np.ndarray
    iterations: np.ndarray
    solve_time_s: np.ndarray
    wall_time_s: float
    fallback_used: np.ndarray
    inputs: np.ndarray
    x0: np.ndarray = field(repr=False)  # (N, nx)
    x_ref: np.ndarray = field(repr=False)  # as given to the solve: (nx,), (N, nx), (N, H+1, nx)
    u_ref: np.ndarray = field(repr=False)  # likewise (nu,), (N, nu), (N, H, nu)
    model: tuple[np.ndarray, ...] = field(repr=False)  # a, b, c: (H, ...) or (N, H, ...)
    weights: tuple[np.ndarray, ...] = field(repr=False)  # q, r, qf

    def _robot_model(self, k: int) -> tuple[np.ndarray, ...]:
        a, b, c = self.model
        return (a[k], b[k], c[k]) if a.ndim == 4 else (a, b, c)

    @functools.cached_property
    def states(self) -> np.ndarray:
        return np.stack([_rollout(*self._robot_model(k), self.x0[k], self.inputs[k])
                         for k in range(self.inputs.shape[0])])

    @functools.cached_property
    def cost(self) -> np.ndarray:
        states = self.states
        n, h = self.inputs.shape[:2]
        xr, ur = _stages(self.x_ref, n, h + 1), _stages(self.u_ref, n, h)
        return np.array([math.nan if self.fallback_used[k] else
                         _cost(self.weights, states[k], self.inputs[k], xr[k], ur[k])
                         for k in range(n)])

    @classmethod
    def stack(cls, parts: Sequence[MPCDiagnostics], wall_time_s: float) -> MPCDiagnostics:
        """One batch from single-robot diagnostics (each robot may have its own model)."""
        cat = np.concatenate
        models = tuple(np.stack([p._robot_model(0)[i] for p in parts]) for i in range(3))
        h = parts[0].inputs.shape[1]
        return cls(status=cat([p.status for p in parts]),
                   iterations=cat([p.iterations for p in parts]),
                   solve_time_s=cat([p.solve_time_s for p in parts]), wall_time_s=wall_time_s,
                   fallback_used=cat([p.fallback_used for p in parts]),
                   inputs=cat([p.inputs for p in parts]), x0=cat([p.x0 for p in parts]),
                   x_ref=cat([_stages(p.x_ref, 1, h + 1) for p in parts]),
                   u_ref=cat([_stages(p.u_ref, 1, h) for p in parts]),
                   model=models, weights=parts[0].weights)


def _stage_array(parameter: str, value: object, stages: int, shape: tuple[int, ...]
                 ) -> np.ndarray:
    """(stages, *shape) from one value of ``shape`` or one per stage, finite."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{parameter} must be numbers of shape {shape} or "
                         f"{(stages,) + shape}") from exc
    if a.shape == shape:
        a = np.broadcast_to(a, (stages,) + shape)
    elif a.shape != (stages,) + shape:
        raise ValueError(f"{parameter} must have shape {shape} or {(stages,) + shape}, "
                         f"got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{parameter} must be finite")
    return a


def finite_states(parameter: str, value: object, n: int, size: int) -> np.ndarray:
    """``value`` as a finite (n, size) float array, else a ValueError naming ``parameter`` and
    the rows that are not finite."""
    x = np.asarray(value, dtype=float)
    if x.shape != (n, size):
        raise ValueError(f"{parameter} must have shape ({n}, {size}), got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ValueError(f"{parameter} must be finite; rows "
                         f"{np.flatnonzero(~np.isfinite(x).all(axis=1)).tolist()} are not")
    return x


def _reference(parameter: str, value: object, n: int, stages: int, size: int) -> np.ndarray:
    """A reference as (size,) for all robots, (N, size) per robot or (N, stages, size) per
    robot and stage; finite. Returned as given (not broadcast)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{parameter} must be numbers") from exc
    if a.shape not in ((size,), (n, size), (n, stages, size)):
        raise ValueError(f"{parameter} must have shape ({size},), ({n}, {size}) or "
                         f"({n}, {stages}, {size}), got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{parameter} must be finite")
    return a


def _stages(ref: np.ndarray, n: int, stages: int) -> np.ndarray:
    """(N, stages, size) view of a reference in one of ``_reference``'s shapes."""
    return np.broadcast_to(ref if ref.ndim == 3 else ref[..., None, :],
                           (n, stages, ref.shape[-1]))


def _robot_mask(mask: object, n: int) -> np.ndarray:
    m = np.asarray(mask)
    if m.shape != (n,) or m.dtype != bool:
        raise ValueError(f"mask must be a bool array of shape ({n},), got "
                         f"{m.dtype} of shape {m.shape}")
    return m


def _condense(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, ...]:
    """x = S_x x_0 + S_u U + s_c over the horizon: S_x ((H+1) nx, nx), S_u ((H+1) nx, H nu),
    s_c ((H+1) nx,), from a (H, nx, nx), b (H, nx, nu), c (H, nx)."""
    n, nx, nu = b.shape
    s_x = np.zeros((n + 1, nx, nx))
    s_u = np.zeros((n + 1, nx, n * nu))
    s_c = np.zeros((n + 1, nx))
    s_x[0] = np.eye(nx)
    for k in range(n):
        s_x[k + 1] = a[k] @ s_x[k]
        s_u[k + 1] = a[k] @ s_u[k]
        s_u[k + 1, :, k * nu:(k + 1) * nu] += b[k]
        s_c[k + 1] = a[k] @ s_c[k] + c[k]
    return (s_x.reshape((n + 1) * nx, nx), s_u.reshape((n + 1) * nx, n * nu),
            s_c.reshape(-1))


class StageModel(NamedTuple):
    """The affine model per stage, x_{k+1} = a_k x_k + b_k u_k + c_k: a (H, nx, nx), b (H, nx,
    nu), c (H, nx)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray


class QPWeights(NamedTuple):
    """The cost's weights: q (nx, nx) per stage, r (nu, nu) per input, qf (nx, nx) terminal."""

    q: np.ndarray
    r: np.ndarray
    qf: np.ndarray


class SparseLayout(NamedTuple):
    """The sparse QP's sizes: ``horizon`` stages H of ``nx`` states and ``nu`` inputs; the
    variables are x_0 .. x_H (``n_states`` = (H + 1) nx) then u_0 .. u_{H-1}
    (``n_variables`` in all); the constraint rows are x_0 = x0, the dynamics and the input
    bounds (``n_constraints``)."""

    horizon: int
    nx: int
    nu: int
    n_states: int
    n_variables: int
    n_constraints: int


class _DAQPBatch:
    """The condensed QP of N robots: one DAQP workspace (the Hessian is shared), N warm starts.

    Gradient of 1/2 U' H U + g' U for robot k: g = G p_k with p_k = (x_0, r, s, 1), one
    stacked matrix-vector product per robot (each row the same BLAS call as for a batch of
    one); r and s are (nx,) and (nu,) when the same at every stage, else every stage's.
    """

    def __init__(self, params: MPCParams, n: int) -> None:
        self.params = params
        self.nv = params.horizon * params.nu
        lo = np.tile(np.array(params.u_min), params.horizon)
        hi = np.tile(np.array(params.u_max), params.horizon)
        self._lower = np.maximum(lo, -_DAQP_INF)
        self._upper = np.minimum(hi, _DAQP_INF)
        self._sense = np.zeros((n, self.nv), dtype=np.intc)  # each robot's warm start
        self._hessian = np.empty(0)
        self._gt: tuple[np.ndarray, np.ndarray] = (np.empty(0), np.empty(0))
        self._solver = None

    def set_model(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, q: np.ndarray,
                  r: np.ndarray, qf: np.ndarray) -> None:
        """Condense the model (a, b, c per stage) with the weights and factorise the Hessian;
        a singular Hessian raises ValueError and changes nothing."""
        h, nx, nu = b.shape
        s_x, s_u, s_c = _condense(a, b, c)
        # Q_bar is block diagonal (Q per stage, Q_H last): S_u' Q_bar block by block.
        weights = np.concatenate([np.broadcast_to(q, (h, nx, nx)), qf[None]])
        su_q = np.matmul(s_u.reshape(h + 1, nx, -1).transpose(0, 2, 1), weights)
        su_q = su_q.transpose(1, 0, 2).reshape(-1, (h + 1) * nx)  # (H nu, (H+1) nx)
        r_bar = np.kron(np.eye(h), r)
        hessian = 2.0 * (su_q @ s_u + r_bar)
        hessian = np.ascontiguousarray(0.5 * (hessian + hessian.T))
        g_x, g_c = 2.0 * su_q @ s_x, 2.0 * su_q @ s_c
        g_r, g_u = -2.0 * su_q, -2.0 * r_bar  # per stage: ((H+1) nx) and (H nu) columns
        constant = np.concatenate([g_x, g_r.reshape(-1, h + 1, nx).sum(axis=1),
                                   g_u.reshape(-1, h, nu).sum(axis=1), g_c[:, None]], axis=1)
        per_stage = np.concatenate([g_x, g_r, g_u, g_c[:, None]], axis=1)
        solver = self._new_solver(hessian)
        self._hessian = hessian
        self._gt = (np.ascontiguousarray(constant.T), np.ascontiguousarray(per_stage.T))
        self._solver = solver

    def _new_solver(self, hessian: np.ndarray):
        import daqp  # the solver loads only for the controllers that use it

        d = daqp.Model()
        # eps_prox 0: no proximal iterations (the Hessian must be positive definite), whose
        # centre would be the previous robot's solution in this shared workspace.
        d.settings = {"iter_limit": int(self.params.max_iter), "eps_prox": 0.0,
                      "time_limit": float(self.params.time_limit_s or 0.0)}
        # Every solve refreshes f and the warm start first: the f given here is a placeholder.
        flag, _ = d.setup(hessian, np.zeros(self.nv), np.zeros((0, self.nv)),
                          self._upper.copy(), self._lower.copy(),
                          np.zeros(self.nv, dtype=np.intc))
        if flag < 0:
            raise ValueError(f"the condensed QP's Hessian is singular (DAQP's setup: exit flag "
                             f"{flag}; some input direction costs nothing): give r positive "
                             f"weights, or use solver='osqp'")
        return d

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_solver"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._solver = self._new_solver(self._hessian)

    def reset(self, mask: np.ndarray | slice) -> None:
        self._sense[mask] = 0

    def solve(self, p: np.ndarray, per_stage: bool
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Plans (N, H nu), success (N,), status, iterations (N,), solve times (N,) from the
        gradient data p (N, ...) = (x_0, r, s, 1) (class doc)."""
        n = p.shape[0]
        g = np.matmul(p[:, None, :], self._gt[1 if per_stage else 0])[:, 0, :]
        update, solve, sense = self._solver.update, self._solver.solve, self._sense
        none = np.zeros(self.nv)
        plans, lams, flags, iterations, times = [], [], [], [], []
        for g_k, sense_k in zip(g, sense):
            flag = update(f=g_k, sense=sense_k)
            if flag >= 0:
                x, _, flag, info = solve()
                plans.append(x)
                lams.append(info["lam"])
                iterations.append(info["iterations"])
                times.append(info["solve_time"])
            else:  # the data was refused (DAQP's exit flag says why)
                plans.append(none)
                lams.append(none)
                iterations.append(0)
                times.append(0.0)
            flags.append(flag)
        plans, lam, flags = np.array(plans), np.array(lams), np.array(flags)
        iterations, times = np.array(iterations, dtype=np.int64), np.array(times)
        ok = (flags == 1) & np.isfinite(plans).all(axis=1)
        # Next warm start: this active set, shifted by one step (the last step repeated).
        nu = self.params.nu
        active = np.where(lam > 0.0, _DAQP_UPPER, np.where(lam < 0.0, _DAQP_LOWER, 0))
        sense[:, :-nu] = active[:, nu:]
        sense[:, -nu:] = active[:, -nu:]
        if ok.all():
            status = np.full(n, _DAQP_STATUS[1])
        else:
            sense[~ok] = 0
            status = np.array([_DAQP_STATUS[1] if good else "non-finite solution" if f == 1
                               else _DAQP_STATUS.get(int(f), f"exit flag {f}")
                               for f, good in zip(flags, ok)])
        return plans, ok, status, iterations, times


class _OSQPRobot:
    """One robot's sparse QP: its OSQP workspace and warm start (the previous solution).

    The owning ``LinearMPC`` holds the QP's data and passes itself in; this reads it through
    its public layout, model, weights and ``qp_*`` methods.
    """

    def __init__(self, o: LinearMPC) -> None:
        self._previous: tuple[np.ndarray, np.ndarray] | None = None
        self.setup(o)

    def setup(self, o: LinearMPC) -> None:
        import osqp  # the solver loads only for the controllers that use it

        params = o.params
        settings = dict(verbose=False, eps_abs=params.eps_abs, eps_rel=params.eps_rel,
                        max_iter=params.max_iter, polishing=params.polish,
                        warm_starting=True, rho=_RHO, adaptive_rho_interval=_RHO_INTERVAL,
                        time_limit=params.time_limit_s or _OSQP_NO_LIMIT_S)
        self._solver = osqp.OSQP()
        lower, upper = o.qp_bounds(np.zeros(o.layout.nx))
        self._solver.setup(P=o.qp_cost_matrix(), q=np.zeros(o.layout.n_variables),
                           A=o.qp_constraints(),
                           l=lower, u=upper, **settings)
        self.model_dirty = False
        self._rho_changed = False

    def forget(self) -> None:
        """Drop the warm start: the next solve starts from a rollout of the reference."""
        self._previous = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_solver"]  # rebuilt by the owner's __setstate__
        return state

    def _warm_start(self, o: LinearMPC, x0: np.ndarray, u_ref: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        n, nx, nu, nxv = o.layout.horizon, o.layout.nx, o.layout.nu, o.layout.n_states
        if self._previous is None:
            inputs = np.clip(u_ref, o.u_min, o.u_max)
            states = _rollout(*o.model, x0, inputs)
            return np.concatenate([states.ravel(), inputs.ravel()]), np.zeros(
                o.layout.n_constraints)
        z, y = self._previous
        states = z[:nxv].reshape(n + 1, nx)
        inputs = z[nxv:].reshape(n, nu)
        states = np.concatenate([states[1:], states[-1:]])
        states[0] = x0
        inputs = np.concatenate([inputs[1:], inputs[-1:]])
        y_dyn = y[nx:nxv].reshape(n, nx)
        y_box = y[nxv:].reshape(n, nu)
        y_new = np.concatenate([y_dyn[0], y_dyn[1:].ravel(), y_dyn[-1],
                                y_box[1:].ravel(), y_box[-1]])
        return np.concatenate([states.ravel(), inputs.ravel()]), y_new

    def solve(self, o: LinearMPC, x0: np.ndarray, xr: np.ndarray, ur: np.ndarray
              ) -> tuple[np.ndarray | None, str, int, float]:
        """Plan (H nu,) or None on failure, status, iterations, OSQP's solve time; x0 (nx,),
        xr (H + 1, nx), ur (H, nu)."""
        import osqp

        w = o.weights
        q_vec = np.concatenate([
            (-2.0 * xr[:-1] @ w.q).ravel(), -2.0 * w.qf @ xr[-1], (-2.0 * ur @ w.r).ravel()])
        lo, hi = o.qp_bounds(x0)
        if self.model_dirty:
            self._solver.update(q=q_vec, l=lo, u=hi, Ax=o.qp_constraint_values())
            self.model_dirty = False
        else:
            self._solver.update(q=q_vec, l=lo, u=hi)
        if self._rho_changed:
            self._solver.update_settings(rho=_RHO)
        z_ws, y_ws = self._warm_start(o, x0, ur)
        self._solver.warm_start(x=z_ws, y=y_ws)
        result = self._solver.solve(raise_error=False)
        info = result.info
        self._rho_changed = int(info.rho_updates) > 0
        ok_status = {int(osqp.SolverStatus.OSQP_SOLVED)}
        if o.params.accept_inaccurate:
            ok_status.add(int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE))
        z = None if result.x is None else np.asarray(result.x, dtype=float)
        ok = int(info.status_val) in ok_status and z is not None \
            and z.shape == (o.layout.n_variables,) and bool(np.all(np.isfinite(z)))
        if ok:
            self._previous = (z.copy(), np.asarray(result.y, dtype=float).copy())
            plan = z[o.layout.n_states:]
        else:
            # A failed iterate is no guess for the next solve: start that one from scratch.
            self._previous = None
            plan = None
        return plan, str(info.status), int(info.iter), float(info.solve_time)


class LinearMPC:
    """Receding-horizon QP over an affine discrete model for N robots (module doc).

    Args:
        params: horizon, weights, bounds, solver and its limits (nx from q, nu from r).
        a: (nx, nx) or (H, nx, nx) discrete state matrices.
        b: (nx, nu) or (H, nx, nu) discrete input matrices.
        c: (nx,) or (H, nx) affine terms; None means zero.
        fallback_input: (nu,) input returned when a solve fails, inside [u_min, u_max]; e.g.
            the bias thrust that holds the robot up without correcting its attitude.
        n: robots, int >= 1; they share the model and each has its own warm start.

    What the solvers read of it is public: ``layout`` (the sparse QP's sizes), ``model`` and
    ``weights``, the input bounds ``u_min`` and ``u_max`` ((nu,) arrays) and the sparse QP's
    data (``qp_bounds``, ``qp_cost_matrix``, ``qp_constraints``, ``qp_constraint_values``).
    """

    def __init__(self, params: MPCParams, a: np.ndarray, b: np.ndarray,
                 c: np.ndarray | None = None, *, fallback_input: Sequence[float] | np.ndarray,
                 n: int = 1) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            _fail("n", "an int >= 1 (robots)", n)
        self.params = params
        self.n = int(n)
        h, nx, nu = params.horizon, params.nx, params.nu
        self._n, self._nx, self._nu = h, nx, nu
        self.u_min = np.array(params.u_min)
        self.u_max = np.array(params.u_max)
        fb = np.asarray(fallback_input, dtype=float)
        if fb.shape != (nu,) or not np.all(np.isfinite(fb)):
            raise ValueError(f"fallback_input must be finite of shape ({nu},), "
                             f"got {fb.tolist()!r}")
        if np.any(fb < self.u_min) or np.any(fb > self.u_max):
            raise ValueError(f"fallback_input must lie inside [u_min, u_max], "
                             f"got {fb.tolist()!r}")
        self.fallback_input = fb
        self._q, self._r, self._qf = params.q_matrix(), params.r_matrix(), \
            params.terminal_matrix()
        self._a = self._b = self._c = np.empty(0)
        self._set_model(a, b, c)

        # Sparse layout (OSQP): x_0 .. x_H, then u_0 .. u_{H-1}.
        self._nxv = (h + 1) * nx
        self._nz = self._nxv + h * nu
        self.layout = SparseLayout(h, nx, nu, self._nxv, self._nz, self._nxv + h * nu)
        """The sparse QP's sizes (:class:`SparseLayout`)."""
        if params.solver == "osqp":
            self._build_constraint_pattern()
            self._robots = [_OSQPRobot(self) for _ in range(self.n)]
        else:
            self._daqp = _DAQPBatch(params, self.n)
            self._daqp.set_model(self._a, self._b, self._c, self._q, self._r, self._qf)

    @property
    def model(self) -> StageModel:
        """The stages' model (a, b, c), as ``update_model`` last set it."""
        return StageModel(self._a, self._b, self._c)

    @property
    def weights(self) -> QPWeights:
        """The cost's weights (q, r, qf), from the params."""
        return QPWeights(self._q, self._r, self._qf)

    # -- pickling: the OSQP workspaces are rebuilt from the stored model (DAQP's rebuilds itself)

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if self.params.solver == "osqp":
            for robot in self._robots:
                robot.setup(self)

    # -- model ---------------------------------------------------------------------------------

    def _set_model(self, a: object, b: object, c: object) -> None:
        n, nx, nu = self._n, self._nx, self._nu
        # All three are checked before any is stored, so a bad update changes nothing.
        a_k = _stage_array("a", a, n, (nx, nx))
        b_k = _stage_array("b", b, n, (nx, nu))
        c_k = _stage_array("c", np.zeros(nx) if c is None else c, n, (nx,))
        self._a, self._b, self._c = a_k, b_k, c_k

    def update_model(self, a: np.ndarray | None = None, b: np.ndarray | None = None,
                     c: np.ndarray | None = None) -> None:
        """Replace any of A, B, c (shapes as in the constructor) for every robot; the OSQP
        pattern is kept, the DAQP Hessian refactorised."""
        old = self._a, self._b, self._c
        self._set_model(self._a if a is None else a, self._b if b is None else b,
                        self._c if c is None else c)
        if self.params.solver == "osqp":
            for robot in self._robots:
                robot.model_dirty = True
            return
        try:
            self._daqp.set_model(self._a, self._b, self._c, self._q, self._r, self._qf)
        except ValueError:
            self._a, self._b, self._c = old  # a refused model changes nothing
            raise

    # -- sparse QP structure (OSQP) ------------------------------------------------------------

    def _build_constraint_pattern(self) -> None:
        """Rows: x_0 = x0 (nx), dynamics (H nx), input bounds (H nu); CSC order kept once."""
        n, nx, nu, nxv = self._n, self._nx, self._nu, self._nxv
        k = np.arange(n)
        ii, jj = np.meshgrid(np.arange(nx), np.arange(nx), indexing="ij")
        bi, bj = np.meshgrid(np.arange(nx), np.arange(nu), indexing="ij")
        # +I on x_0 .. x_H: row block k holds x_k (block 0 is the initial condition).
        eye_rows = np.arange(nxv)
        eye_cols = np.arange(nxv)
        # -A_k on x_k in the dynamics rows of step k (row block k + 1).
        a_rows = (nx * (k[:, None, None] + 1) + ii).ravel()
        a_cols = (nx * k[:, None, None] + jj).ravel()
        # -B_k on u_k.
        b_rows = (nx * (k[:, None, None] + 1) + bi).ravel()
        b_cols = (nxv + nu * k[:, None, None] + bj).ravel()
        box = np.arange(n * nu)
        rows = np.concatenate([eye_rows, a_rows, b_rows, nxv + box])
        cols = np.concatenate([eye_cols, a_cols, b_cols, nxv + box])
        order = np.lexsort((rows, cols))
        self._a_order = order
        self._a_indices = rows[order].astype(np.int64)
        self._a_indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=self._nz))])
        self._n_eye = nxv
        self._n_box = n * nu
        self._m = nxv + n * nu

    def qp_constraint_values(self) -> np.ndarray:
        """The constraint matrix's values in its CSC order: +I on the states, -a_k and -b_k in the
        dynamics rows, +I on the inputs."""
        values = np.concatenate([np.ones(self._n_eye), -self._a.ravel(), -self._b.ravel(),
                                 np.ones(self._n_box)])
        return values[self._a_order]

    def qp_constraints(self):
        """The (n_constraints, n_variables) constraint matrix, CSC, of a fixed pattern."""
        import scipy.sparse as sp

        # Built directly from data/indices/indptr: scipy would drop explicit zeros otherwise,
        # and a later non-zero there would no longer fit the pattern.
        return sp.csc_matrix((self.qp_constraint_values(), self._a_indices, self._a_indptr),
                             shape=(self._m, self._nz))

    def qp_cost_matrix(self):
        """The upper triangle of the sparse cost's Hessian: 2 q per stage, 2 qf, 2 r per input."""
        import scipy.sparse as sp

        n = self._n
        blocks = [self._q] * n + [self._qf] + [self._r] * n
        p = sp.block_diag([2.0 * b for b in blocks], format="csc")
        return sp.triu(p, format="csc")

    def qp_bounds(self, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of the constraint rows for the measured state x0 (nx,): x_0 = x0 and
        the dynamics' affine terms as equalities, then the input bounds."""
        eq = np.concatenate([x0, self._c.ravel()])
        lo = np.concatenate([eq, np.tile(self.u_min, self._n)])
        hi = np.concatenate([eq, np.tile(self.u_max, self._n)])
        return lo, hi

    # -- solving -------------------------------------------------------------------------------

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget the warm start of the robots where the (N,) bool ``mask`` is True (all when
        None), e.g. at an episode start; the others are untouched."""
        m = slice(None) if mask is None else _robot_mask(mask, self.n)
        if self.params.solver == "osqp":
            for k in np.arange(self.n)[m]:
                self._robots[k].forget()
        else:
            self._daqp.reset(m)

    def solve(self, x0: Sequence[Sequence[float]] | np.ndarray,
              x_ref: Sequence[float] | np.ndarray | None = None,
              u_ref: Sequence[float] | np.ndarray | None = None
              ) -> tuple[np.ndarray, MPCDiagnostics]:
        """First input of each robot's optimal plan, and the diagnostics.

        Args:
            x0: (N, nx) measured states.
            x_ref: state reference r_0 .. r_H: (nx,) for every robot and stage, (N, nx) per
                robot, or (N, H + 1, nx) per robot and stage; None means zero.
            u_ref: input reference s_0 .. s_{H-1}: (nu,), (N, nu) or (N, H, nu) likewise;
                None means zero.

        Returns:
            (u, diagnostics): u (N, nu) inside [u_min, u_max]; the fallback input in the rows
            whose solve failed (``diagnostics.fallback_used``).
        """
        n, h, nx, nu = self.n, self._n, self._nx, self._nu
        x0 = finite_states("x0", x0, n, nx)
        xr = _reference("x_ref", np.zeros(nx) if x_ref is None else x_ref, n, h + 1, nx)
        ur = _reference("u_ref", np.zeros(nu) if u_ref is None else u_ref, n, h, nu)
        return self.solve_trusted(x0, xr, ur)

    __call__ = solve

    def solve_trusted(self, x0: np.ndarray, xr: np.ndarray, ur: np.ndarray
               ) -> tuple[np.ndarray, MPCDiagnostics]:
        """``solve`` of trusted arguments, unchecked: x0 (N, nx) finite, the references in one
        of the shapes ``solve`` makes of them."""
        start = time.perf_counter()
        n, h, nx, nu = self.n, self._n, self._nx, self._nu
        if self.params.solver == "osqp":
            # Per robot and stage, as views (a shared reference is a stride-0 view).
            xr_k = _stages(xr, n, h + 1)
            ur_k = _stages(ur, n, h)
            plans = np.zeros((n, h * nu))
            ok = np.zeros(n, dtype=bool)
            iterations = np.zeros(n, dtype=np.int64)
            times = np.zeros(n)
            status = []
            for k, robot in enumerate(self._robots):
                plan, s, iterations[k], times[k] = robot.solve(self, x0[k], xr_k[k], ur_k[k])
                status.append(s)
                ok[k] = plan is not None
                if plan is not None:
                    plans[k] = plan
            status = np.array(status)
        else:
            per_stage = xr.ndim == 3 or ur.ndim == 3
            if per_stage:
                refs = [_stages(xr, n, h + 1).reshape(n, -1), _stages(ur, n, h).reshape(n, -1)]
                p = np.concatenate([x0, *refs, np.ones((n, 1))], axis=1)
            else:
                p = np.empty((n, 2 * nx + nu + 1))
                p[:, :nx] = x0
                p[:, nx:2 * nx] = xr
                p[:, 2 * nx:-1] = ur
                p[:, -1] = 1.0
            plans, ok, status, iterations, times = self._daqp.solve(p, per_stage)
        inputs = np.minimum(np.maximum(plans.reshape(n, h, nu), self.u_min), self.u_max)
        failed = ~ok
        if failed.any():
            inputs[failed] = self.fallback_input
        diagnostics = MPCDiagnostics(
            status=status, iterations=iterations, solve_time_s=times,
            wall_time_s=time.perf_counter() - start, fallback_used=failed, inputs=inputs,
            x0=x0, x_ref=xr, u_ref=ur, model=(self._a, self._b, self._c),
            weights=(self._q, self._r, self._qf))
        return inputs[:, 0].copy(), diagnostics


__all__ = ["SOLVERS", "LinearMPC", "MPCDiagnostics", "MPCParams"]
