"""Linearised model predictive control on the thrusters (thesis ch. 4.3), solved with OSQP.

Model (discrete, affine, possibly time-varying over the horizon)::

    x_{k+1} = A_k x_k + B_k u_k + c_k,   k = 0 .. N-1,   x_0 = measured state

Typically A_k = I + dt A, B_k = dt B, c_k = dt c from the continuous attitude linearisation
(``husky_gym.control.linearize``), with the MPC state (roll, pitch, w_x, w_y) [rad, rad/s] and
the inputs (Fz [N], Mx [N m], My [N m]), the thruster wrench about the CoM in the trunk frame.
Nothing here is specific to that choice: any (nx, nu) works.

Cost (no factor 1/2)::

    J = sum_{k<N} (x_k - r_k)' Q (x_k - r_k) + (u_k - s_k)' R (u_k - s_k)
        + (x_N - r_N)' Q_N (x_N - r_N)

with state reference r and input reference s (e.g. the bias thrust), subject to box bounds
u_min <= u_k <= u_max.

QP: the sparse formulation, variables (x_0 .. x_N, u_0 .. u_{N-1}), dynamics as equality rows.
Its sparsity pattern depends only on (N, nx, nu, the patterns of Q and R): every entry of every
A_k and B_k block is stored, zero or not, so new matrices are an OSQP value update of the
constraint matrix, never a new setup. Each solve is warm-started with the previous solution
shifted by one step. A solve that does not end "solved" (iteration or time limit, infeasible,
non-finite) returns the fallback input given at construction and says so in the diagnostics.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

Weights = Sequence[float] | Sequence[Sequence[float]] | np.ndarray
_OSQP_NO_LIMIT_S = 1e10  # OSQP's own default time limit, i.e. none
# Step size and its adaptation: OSQP's default rho, adapted every 25 iterations (OSQP's default
# interval 0 adapts on a share of the measured setup time, which makes results depend on the
# machine's load). Each solve starts from this rho, so a solve depends only on its data and
# warm start: a reset or unpickled controller repeats its trajectory exactly.
_RHO = 0.1
_RHO_INTERVAL = 25
_PSD_TOL = 1e-10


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
    """Horizon, weights, bounds and solver limits of ``LinearMPC``.

    Defaults fit the attitude MPC of the Husky Carbon: state (roll, pitch, w_x, w_y), inputs
    (Fz [N], Mx [N m], My [N m]); the bounds are the default layout's reach (allocation module
    doc: 0..80 N, |Mx| <= 6 N m, |My| <= 4.8 N m), the horizon 10 steps of 20 ms.

    Attributes:
        horizon: N, prediction steps, int >= 1.
        dt_s: step of the discrete model, s (> 0); the MPC uses it only to document the model
            it is given, and callers discretise with it.
        q: state weights, (nx,) >= 0 or (nx, nx) symmetric PSD.
        r: input weights, (nu,) >= 0 or (nu, nu) symmetric PSD.
        terminal: terminal state weight Q_N, same forms as q; None means q.
        u_min, u_max: (nu,) input bounds (-inf / inf allowed), u_min <= u_max.
        time_limit_s: OSQP wall-time limit per solve, s (> 0), or None for none.
        max_iter: OSQP iteration limit, int >= 1.
        eps_abs, eps_rel: OSQP tolerances (> 0).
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


@dataclass(frozen=True)
class MPCDiagnostics:
    """What one ``LinearMPC.solve`` did.

    status: OSQP's status string ("solved", "maximum iterations reached", ...).
    iterations: ADMM iterations used.
    solve_time_s: OSQP's own solve time, s; wall_time_s: the whole ``solve`` call, s.
    cost: J of the returned plan (NaN when the fallback was used).
    fallback_used: True when ``inputs`` is the fallback, not the QP's answer.
    inputs: (N, nu) planned inputs (the fallback repeated on fallback).
    states: (N + 1, nx) predicted states of the plan under the model.
    """

    status: str
    iterations: int
    solve_time_s: float
    wall_time_s: float
    cost: float
    fallback_used: bool
    inputs: np.ndarray
    states: np.ndarray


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


class LinearMPC:
    """Receding-horizon QP over an affine discrete model, OSQP with fixed sparsity.

    Args:
        params: horizon, weights, bounds, solver limits (nx from q, nu from r).
        a: (nx, nx) or (N, nx, nx) discrete state matrices.
        b: (nx, nu) or (N, nx, nu) discrete input matrices.
        c: (nx,) or (N, nx) affine terms; None means zero.
        fallback_input: (nu,) input returned when a solve fails, inside [u_min, u_max]; e.g.
            the bias thrust that holds the robot up without correcting its attitude.
    """

    def __init__(self, params: MPCParams, a: np.ndarray, b: np.ndarray,
                 c: np.ndarray | None = None, *, fallback_input: Sequence[float] | np.ndarray
                 ) -> None:
        self.params = params
        n, nx, nu = params.horizon, params.nx, params.nu
        self._n, self._nx, self._nu = n, nx, nu
        self._u_min = np.array(params.u_min)
        self._u_max = np.array(params.u_max)
        fb = np.asarray(fallback_input, dtype=float)
        if fb.shape != (nu,) or not np.all(np.isfinite(fb)):
            raise ValueError(f"fallback_input must be finite of shape ({nu},), "
                             f"got {fb.tolist()!r}")
        if np.any(fb < self._u_min) or np.any(fb > self._u_max):
            raise ValueError(f"fallback_input must lie inside [u_min, u_max], "
                             f"got {fb.tolist()!r}")
        self.fallback_input = fb
        self._q, self._r, self._qf = params.q_matrix(), params.r_matrix(), \
            params.terminal_matrix()
        self._a = self._b = self._c = np.empty(0)
        self._set_model(a, b, c)

        # Variable layout: x_0 .. x_N, then u_0 .. u_{N-1}.
        self._nxv = (n + 1) * nx
        self._nz = self._nxv + n * nu
        self._build_constraint_pattern()
        self._setup_solver()
        self._previous: tuple[np.ndarray, np.ndarray] | None = None

    def _setup_solver(self) -> None:
        params = self.params
        settings = dict(verbose=False, eps_abs=params.eps_abs, eps_rel=params.eps_rel,
                        max_iter=params.max_iter, polishing=params.polish,
                        warm_starting=True, rho=_RHO, adaptive_rho_interval=_RHO_INTERVAL,
                        time_limit=params.time_limit_s or _OSQP_NO_LIMIT_S)
        self._solver = osqp.OSQP()
        lower, upper = self._bounds(np.zeros(self._nx))
        self._solver.setup(P=self._cost_matrix(), q=np.zeros(self._nz),
                           A=self._constraints_csc(), l=lower, u=upper, **settings)
        self._model_dirty = False
        self._rho_changed = False

    # -- pickling: the OSQP workspace is rebuilt from the stored model ---------------------------

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_solver"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._setup_solver()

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
        """Replace any of A, B, c (shapes as in the constructor); the QP pattern is kept."""
        self._set_model(self._a if a is None else a, self._b if b is None else b,
                        self._c if c is None else c)
        self._model_dirty = True

    # -- QP structure --------------------------------------------------------------------------

    def _build_constraint_pattern(self) -> None:
        """Rows: x_0 = x0 (nx), dynamics (N nx), input bounds (N nu); CSC order kept once."""
        n, nx, nu, nxv = self._n, self._nx, self._nu, self._nxv
        k = np.arange(n)
        ii, jj = np.meshgrid(np.arange(nx), np.arange(nx), indexing="ij")
        bi, bj = np.meshgrid(np.arange(nx), np.arange(nu), indexing="ij")
        # +I on x_0 .. x_N: row block k holds x_k (block 0 is the initial condition).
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

    def _constraint_values(self) -> np.ndarray:
        values = np.concatenate([np.ones(self._n_eye), -self._a.ravel(), -self._b.ravel(),
                                 np.ones(self._n_box)])
        return values[self._a_order]

    def _constraints_csc(self) -> sp.csc_matrix:
        # Built directly from data/indices/indptr: scipy would drop explicit zeros otherwise,
        # and a later non-zero there would no longer fit the pattern.
        return sp.csc_matrix((self._constraint_values(), self._a_indices, self._a_indptr),
                             shape=(self._m, self._nz))

    def _cost_matrix(self) -> sp.csc_matrix:
        n = self._n
        blocks = [self._q] * n + [self._qf] + [self._r] * n
        p = sp.block_diag([2.0 * b for b in blocks], format="csc")
        return sp.triu(p, format="csc")

    def _bounds(self, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        eq = np.concatenate([x0, self._c.ravel()])
        lo = np.concatenate([eq, np.tile(self._u_min, self._n)])
        hi = np.concatenate([eq, np.tile(self._u_max, self._n)])
        return lo, hi

    # -- solving -------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the warm start (e.g. at an episode start)."""
        self._previous = None

    def _rollout(self, x0: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        states = np.empty((self._n + 1, self._nx))
        states[0] = x0
        for k in range(self._n):
            states[k + 1] = self._a[k] @ states[k] + self._b[k] @ inputs[k] + self._c[k]
        return states

    def _cost(self, states: np.ndarray, inputs: np.ndarray, x_ref: np.ndarray,
              u_ref: np.ndarray) -> float:
        dx = states - x_ref
        du = inputs - u_ref
        stage = np.einsum("ki,ij,kj->", dx[:-1], self._q, dx[:-1])
        return float(stage + np.einsum("ki,ij,kj->", du, self._r, du)
                     + dx[-1] @ self._qf @ dx[-1])

    def _warm_start(self, x0: np.ndarray, u_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n, nx, nu, nxv = self._n, self._nx, self._nu, self._nxv
        if self._previous is None:
            inputs = np.clip(u_ref, self._u_min, self._u_max)
            states = self._rollout(x0, inputs)
            return np.concatenate([states.ravel(), inputs.ravel()]), np.zeros(self._m)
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

    def solve(self, x0: Sequence[float] | np.ndarray,
              x_ref: Sequence[float] | np.ndarray | None = None,
              u_ref: Sequence[float] | np.ndarray | None = None) -> tuple[np.ndarray,
                                                                          MPCDiagnostics]:
        """First input of the optimal plan from x0, and the diagnostics.

        Args:
            x0: (nx,) measured state.
            x_ref: (nx,) or (N + 1, nx) state reference r_0 .. r_N; None means zero.
            u_ref: (nu,) or (N, nu) input reference s_0 .. s_{N-1}; None means zero.

        Returns:
            (u, diagnostics): u (nu,) inside [u_min, u_max]; the fallback input when the solve
            failed (``diagnostics.fallback_used``).
        """
        start = time.perf_counter()
        n, nx, nu, nxv = self._n, self._nx, self._nu, self._nxv
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (nx,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0 must be finite of shape ({nx},), got {x0.tolist()!r}")
        xr = _stage_array("x_ref", np.zeros(nx) if x_ref is None else x_ref, n + 1, (nx,))
        ur = _stage_array("u_ref", np.zeros(nu) if u_ref is None else u_ref, n, (nu,))

        q_vec = np.concatenate([
            (-2.0 * xr[:-1] @ self._q).ravel(), -2.0 * self._qf @ xr[-1],
            (-2.0 * ur @ self._r).ravel()])
        lo, hi = self._bounds(x0)
        if self._model_dirty:
            self._solver.update(q=q_vec, l=lo, u=hi, Ax=self._constraint_values())
            self._model_dirty = False
        else:
            self._solver.update(q=q_vec, l=lo, u=hi)
        if self._rho_changed:
            self._solver.update_settings(rho=_RHO)
        z_ws, y_ws = self._warm_start(x0, ur)
        self._solver.warm_start(x=z_ws, y=y_ws)
        result = self._solver.solve(raise_error=False)
        info = result.info
        self._rho_changed = int(info.rho_updates) > 0

        ok_status = {int(osqp.SolverStatus.OSQP_SOLVED)}
        if self.params.accept_inaccurate:
            ok_status.add(int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE))
        z = None if result.x is None else np.asarray(result.x, dtype=float)
        ok = int(info.status_val) in ok_status and z is not None and z.shape == (self._nz,) \
            and bool(np.all(np.isfinite(z)))
        if ok:
            inputs = np.clip(z[nxv:].reshape(n, nu), self._u_min, self._u_max)
            states = self._rollout(x0, inputs)
            cost = self._cost(states, inputs, xr, ur)
            self._previous = (z.copy(), np.asarray(result.y, dtype=float).copy())
            u0 = inputs[0].copy()
        else:
            inputs = np.broadcast_to(self.fallback_input, (n, nu)).copy()
            states = self._rollout(x0, inputs)
            cost = math.nan
            # A failed iterate is no guess for the next solve: start that one from scratch.
            self._previous = None
            u0 = self.fallback_input.copy()
        diagnostics = MPCDiagnostics(
            status=str(info.status), iterations=int(info.iter),
            solve_time_s=float(info.solve_time), wall_time_s=time.perf_counter() - start,
            cost=cost, fallback_used=not ok, inputs=inputs, states=states)
        return u0, diagnostics

    __call__ = solve
