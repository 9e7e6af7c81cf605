"""
``ThrustMPC``: the balance MPC of the Husky Carbon on its four EDF forces (numpy + DAQP).

One control update, for N robots at once: the MPC states from the measured attitudes (and the
thrust the EDFs produce), optionally a fresh linearisation about each, the QPs of
``husky_gym.control.mpc.LinearMPC`` (warm-started per robot, set up once), and the four EDF
forces of each robot's first planned input. It is a ``ThrustController``
(``husky_gym.control.protocol``); the environments use it as ``base_thrust="mpc"`` and
``husky_gym.policies.mpc.MPCPolicy`` wraps it as a policy. Nothing here touches MuJoCo.

State: ``z = (phi, pitch, phi_dot, w_y [, produced thrust])``, where phi is the
inverted-pendulum roll error (the lean of the support feet -> CoM line, ``info["roll_error"]``)
and phi_dot its rate (``info["roll_error_rate"]``): on the compliant legs a push moves the CoM
over the feet while the trunk barely rotates, so the gyro would hide a fall. Model: the HROM
linearised in free flight, with the roll row replaced by the inverted pendulum about the
support line (``pendulum=True``); optionally relinearised every update (the thesis' scheme).
Inputs: the four EDF forces in their [0, 20] N box (``inputs="edf"``, which couples roll
authority to the vertical force exactly) or the wrench in a box (``inputs="wrench"``). A slow
outer loop moves the phi reference so the trunk is level on average.

With the fixed model every robot's QP has the same matrices, so ``LinearMPC`` condenses it once
and DAQP solves each robot's QP exactly from its own warm start: robot k of a batch gets, to
the bit, what a single controller gets. The derivations (the pendulum row, the bounds, the
levelling loop) are in the docs' Controllers page; the tuning sweeps behind each default in
its Results / tuning page; ``benchmarks/mpc_batch.py`` and ``benchmarks/mpc_timing.py`` time
the solvers and schemes.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from husky_gym.control.linearize import discretize_euler, discretize_zoh, linearize_attitude
from husky_gym.control.mpc import LinearMPC, MPCDiagnostics, MPCParams, finite_states
from husky_gym.control.protocol import BalanceInput
from husky_gym.dynamics.hrom import HROM, HROMOptions, pack, rotation_from_euler, unpack
from husky_gym.robot.params import GRAVITY_MPS2, RobotParams, is_finite_number

INPUT_SPACES = ("edf", "wrench")
DISCRETIZATIONS = ("zoh", "euler")
N_ATTITUDE = 4  # (phi, pitch, phi_dot, w_y)
_TWIST_WEIGHT = 1e-4  # 1/N^2 on the EDF pattern that leaves (Fz, Mx, My) unchanged
_ROLL_SHARE = 0.8  # wrench mode: share of the reachable (Mx, My) diamond given to roll
LEVEL_GAIN_PER_S = 0.05  # trunk-levelling loop (module doc)
LEVEL_LIMIT_RAD = 0.01


def support_pendulum(hrom: HROM) -> tuple[float, float]:
    """The robot as an inverted pendulum on its support line: the CoM's height over the soles
    at the nominal stance, m, and the roll inertia about that line, kg m^2 (parallel axes)."""
    h = float(hrom.com_m[2] + hrom.robot.leg.stance_depth_m + hrom.sole_depth_m)
    return h, float(hrom.inertia[0, 0] + hrom.mass_kg * h * h)


def default_params() -> MPCParams:
    """The tuned defaults (``experiments/mpc_vs_pid.py``; the sweeps: docs, Results / tuning).

    Horizon 10 steps of 10 ms (one env step) with the Riccati cost-to-go as terminal weight;
    state weights on (phi, pitch, phi_dot, w_y), input weights on the (Fz, Mx, My) deviation
    from the bias wrench. R_Fz = 0.2 keeps the total thrust near the bias under a push: thrust
    unloads the feet, whose friction is what stops the sideways drift. No time limit (the
    iteration limit bounds a solve), so results do not depend on the machine's load; the
    wrench bounds matter only for ``inputs="wrench"``, ``eps_abs`` and ``eps_rel`` only for
    ``solver="osqp"``.
    """
    return MPCParams(horizon=10, dt_s=0.01, q=(2000.0, 50.0, 20.0, 1.0), r=(0.2, 0.1, 1.0),
                     u_min=(0.0, -6.0, -4.8), u_max=(80.0, 6.0, 4.8), time_limit_s=None,
                     max_iter=2000, eps_abs=1e-3, eps_rel=1e-3)


def riccati(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray,
            tol: float = 1e-10, max_iter: int = 20000) -> np.ndarray:
    """P of the discrete algebraic Riccati equation (the unconstrained infinite-horizon cost).

    P = Q + A'P A - A'P B (R + B'P B)^-1 B'P A, by fixed-point iteration from P = Q (numpy only;
    converges for a stabilisable (A, B) and detectable (A, Q^1/2)). Used as the MPC's terminal
    weight, so a short horizon still sees the cost-to-go of the unstable roll pendulum.
    """
    p = q.copy()
    for _ in range(max_iter):
        bp = b.T @ p
        k = np.linalg.solve(r + bp @ b, bp @ a)
        nxt = q + a.T @ p @ (a - b @ k)
        nxt = 0.5 * (nxt + nxt.T)
        if np.max(np.abs(nxt - p)) <= tol * max(1.0, float(np.max(np.abs(nxt)))):
            return nxt
        p = nxt
    raise ValueError("the Riccati iteration did not converge: is the model stabilisable "
                     "with these inputs and weights?")


def _square(parameter: str, w: tuple, size: int) -> np.ndarray:
    m = np.array(w, dtype=float)
    m = np.diag(m) if m.ndim == 1 else m
    if m.shape != (size, size):
        raise ValueError(f"params.{parameter} must weigh {size} entries, got shape {m.shape}")
    return m


def _embed(m: np.ndarray, size: int) -> np.ndarray:
    out = np.zeros((size, size))
    out[:m.shape[0], :m.shape[1]] = m
    return out


@dataclasses.dataclass(frozen=True)
class UpdateTiming:
    """Wall time of one control update of the whole batch, split as the benchmark reports it
    (s)."""

    linearize_s: float  # linearisation + discretisation (0 without ``relinearize``)
    qp_s: float  # the ``LinearMPC`` solve calls (the solver and its bookkeeping)
    total_s: float  # the whole update


def _per_robot(parameter: str, value: object, n: int, shape: tuple[int, ...] = ()
               ) -> np.ndarray:
    """value as (n, *shape) floats: given per robot, or one for every robot."""
    a = np.asarray(value, dtype=float)
    if a.shape == (n,) + shape:
        return a
    if a.shape == shape:
        return np.broadcast_to(a, (n,) + shape)
    raise ValueError(f"{parameter} must have shape {(n,) + shape} (or {shape} for every "
                     f"robot), got shape {a.shape}")


class ThrustMPC:
    """Linear MPC of the attitude on the four EDF forces for N robots; see the module doc.

    Args:
        robot: the parameter source (mass, inertia, leg and thruster geometry).
        bias_thrust_n: the thrust per EDF the input cost is measured from, N; the
            equilibrium the model is built around.
        thrust_lag_s: the EDFs' first-order time constant, s; 0 = no lag.
        params: horizon, dt, Q (4 attitude states), R (3 wrench inputs), terminal weight,
            solver and its limits; ``default_params()`` when None. Q and the terminal weight are
            padded with zeros for the thrust-lag states; R is mapped onto the EDF forces for
            ``inputs="edf"``.
        inputs: ``"edf"`` (exact reachable set) or ``"wrench"`` (inscribed box).
        pendulum: add the gravity toppling about the support line to the roll row (True) or
            keep the plain free-flight attitude model (False).
        model_lag: include the EDFs' first-order lag as states.
        discretization: ``"zoh"`` (exact) or ``"euler"`` (the thesis' explicit Euler).
        relinearize: linearise about each robot's measured state at every update (the thesis'
            scheme; one QP per robot with its own model) instead of once at construction (one
            model and Hessian shared by the batch).
        level_gain_per_s: k_level of the trunk-levelling loop (module doc), 1/s, >= 0; 0 keeps
            the phi reference at 0.
        level_limit_rad: the largest |phi reference| the levelling loop may set, rad, >= 0.
        control_period_s: time between two ``thrust`` calls, s, for the levelling integral;
            None = the model's step ``params.dt_s``.
        n: robots, int >= 1. Robot k of a batch gets, to the bit, what a batch of one fed
            robot k's measurements gets.

    Attributes (per robot, leading axis N):
        phi_reference: (N,) the levelling loop's phi reference of the last update, rad.
        last_input: (N, nu) the first planned input of the last update (EDF forces, N, or the
            CoM wrench); last_wrench: (N, 3) its (Fz, Mx, My) about the CoM, N and N m.
        fallbacks: (N,) int, solves since construction that returned the fallback (bias)
            input; ``episode_fallbacks`` counts them since the robot's last ``reset``.
        diagnostics: ``MPCDiagnostics`` of the last solve, (N, ...) fields (None before the
            first and after a reset of every robot).
        timing: ``UpdateTiming`` of the last update (None likewise).
        a, b, c: the discrete model: the construction's, shared (nx, nx), (nx, nu), (nx,); with
            ``relinearize`` each robot's of its last update, (N, nx, nx), (N, nx, nu), (N, nx).
    """

    def __init__(self, robot: RobotParams, bias_thrust_n: float, thrust_lag_s: float,
                 params: MPCParams | None = None, *, inputs: str = "edf",
                 pendulum: bool = True, model_lag: bool = True, discretization: str = "zoh",
                 relinearize: bool = False, level_gain_per_s: float = LEVEL_GAIN_PER_S,
                 level_limit_rad: float = LEVEL_LIMIT_RAD,
                 control_period_s: float | None = None, n: int = 1) -> None:
        if inputs not in INPUT_SPACES:
            raise ValueError(f"inputs must be one of {INPUT_SPACES}, got {inputs!r}")
        if discretization not in DISCRETIZATIONS:
            raise ValueError(f"discretization must be one of {DISCRETIZATIONS}, "
                             f"got {discretization!r}")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be an int >= 1 (robots), got {n!r}")
        self.n = int(n)
        params = default_params() if params is None else params
        if params.nx != N_ATTITUDE or params.nu != 3:
            raise ValueError(f"params must weigh the 4 attitude states (phi, pitch, phi_dot, w_y) "
                             f"and the 3 wrench inputs (Fz, Mx, My), got nx={params.nx}, "
                             f"nu={params.nu}")
        self.max_thrust = float(robot.thruster.max_thrust_n)
        if not (is_finite_number(bias_thrust_n) and 0.0 <= bias_thrust_n <= self.max_thrust):
            raise ValueError(f"bias_thrust_n must be within [0, {self.max_thrust}] N, "
                             f"got {bias_thrust_n!r}")
        if not (is_finite_number(thrust_lag_s) and thrust_lag_s >= 0.0):
            raise ValueError(f"thrust_lag_s must be a finite number >= 0 s, got {thrust_lag_s!r}")
        for name, value in (("level_gain_per_s", level_gain_per_s),
                            ("level_limit_rad", level_limit_rad)):
            if not (is_finite_number(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        period = params.dt_s if control_period_s is None else control_period_s
        if not (is_finite_number(period) and period > 0.0):
            raise ValueError(f"control_period_s must be a finite number > 0 s, got {period!r}")
        self.control_period = float(period)
        self.level_gain = float(level_gain_per_s)
        self.level_limit = float(level_limit_rad)
        self.inputs, self.pendulum = inputs, bool(pendulum)
        self.discretization = discretization
        self.relinearize = bool(relinearize)
        self.user_params = params
        self.tau = float(thrust_lag_s)
        self.model_lag = bool(model_lag) and self.tau > 0  # no lag: nothing to model

        # -- the reduced model -------------------------------------------------------------
        self.hrom = HROM(robot, options=HROMOptions(ground=False))
        self.allocation = self.hrom.allocation  # about the CoM
        b_com = np.array(self.allocation.matrix)  # (3, 4): EDF -> wrench about the CoM
        self.b_com = b_com
        m = self.hrom.mass_kg
        self.support_height_m, self.support_inertia_kgm2 = support_pendulum(self.hrom)
        self._mgh = m * GRAVITY_MPS2 * self.support_height_m
        bias_f = np.full(4, float(bias_thrust_n))
        self.bias_forces = bias_f
        self.bias_wrench_com = b_com @ bias_f
        u_ref = bias_f if inputs == "edf" else self.bias_wrench_com
        self._u_ref = u_ref
        nu = u_ref.size
        self._feet = self.hrom.standing_feet()
        self._x_level = self.hrom.equilibrium_state()
        self.nx, self.nu = N_ATTITUDE + (nu if self.model_lag else 0), nu

        # The construction-time model: level attitude, bias thrust.
        lin = linearize_attitude(self.hrom, self._x_level, u_ref, self._feet, inputs=inputs)
        self._drift0 = lin.z_dot0  # the legs hold the bias's small pitch moment about the CoM
        a_c, b_c, c_att = self._attitude_rows(lin, phi=0.0)
        self.continuous_a, self.continuous_b = a_c, b_c
        ad, bd, cd = self._discrete(a_c, b_c, c_att)
        self._model0 = (ad, bd, cd)

        # -- the QP ------------------------------------------------------------------------
        nx = self.nx
        q = _embed(_square("q", params.q, N_ATTITUDE), nx)
        r_w = _square("r", params.r, 3)
        if inputs == "edf":
            r = b_com.T @ r_w @ b_com + _TWIST_WEIGHT * np.eye(4)
            r = 0.5 * (r + r.T)
            u_min, u_max = np.zeros(4), np.full(4, self.max_thrust)
        else:
            r = r_w
            u_min, u_max = self._wrench_box(np.array(params.u_min), np.array(params.u_max))
        if params.terminal is not None:
            terminal = _embed(_square("terminal", params.terminal, N_ATTITUDE), nx)
        else:
            terminal = riccati(ad, bd, q, r)
        self.params = dataclasses.replace(params, q=q, r=r, terminal=terminal,
                                          u_min=tuple(u_min), u_max=tuple(u_max))
        # One QP for the batch (the fixed model), or one per robot (its own model each).
        if self.relinearize:
            self._robot_mpcs = [LinearMPC(self.params, ad, bd, cd, fallback_input=u_ref)
                                for _ in range(self.n)]
            self.a = np.broadcast_to(ad, (self.n,) + ad.shape).copy()
            self.b = np.broadcast_to(bd, (self.n,) + bd.shape).copy()
            self.c = np.broadcast_to(cd, (self.n,) + cd.shape).copy()
        else:
            self.mpc = LinearMPC(self.params, ad, bd, cd, fallback_input=u_ref, n=self.n)
            self.a, self.b, self.c = ad, bd, cd

        # -- per-robot memory --------------------------------------------------------------
        x_ref = np.concatenate([np.zeros(N_ATTITUDE), u_ref if self.model_lag else []])
        self._x_ref: np.ndarray = np.tile(x_ref, (self.n, 1))  # (N, nx), column 0: phi_ref
        self._roll_integral: np.ndarray = np.zeros(self.n)  # (N,) rad s
        self.last_input: np.ndarray = np.tile(u_ref, (self.n, 1))  # (N, nu)
        self.fallbacks: np.ndarray = np.zeros(self.n, dtype=np.int64)
        self.episode_fallbacks: np.ndarray = np.zeros(self.n, dtype=np.int64)
        self.diagnostics: MPCDiagnostics | None = None
        self.timing: UpdateTiming | None = None

    # -- the model -------------------------------------------------------------------------------

    def _attitude_rows(self, lin, phi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Continuous z_dot = a z + b u + c of (phi, pitch, phi_dot, w_y) from a linearisation.

        The legs are taken to hold the free-flight drift at the level attitude and bias thrust
        (``_drift0``, the bias's small pitch moment about the CoM), so the bias is the
        equilibrium; with the pendulum the roll row is the support-line pendulum linearised at
        the measured phi.
        """
        a_c, b_c = lin.a.copy(), lin.b.copy()
        c_att = lin.c - self._drift0
        if self.pendulum:
            # Roll about the support line: I_s phi_ddot = m g h sin(phi) + Mx.
            mx_row = self.b_com[1] if self.inputs == "edf" else np.array([0.0, 1.0, 0.0])
            i_s = self.support_inertia_kgm2
            a_c[2] = 0.0
            a_c[2, 0] = self._mgh * math.cos(phi) / i_s
            b_c[2] = mx_row / i_s
            c_att[2] = (self._mgh * (math.sin(phi) - phi * math.cos(phi))
                        - float(mx_row @ self._u_ref)) / i_s
        return a_c, b_c, c_att

    def _discrete(self, a_c: np.ndarray, b_c: np.ndarray, c_att: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Augment with the lag states and discretise."""
        nx, nu = self.nx, self.nu
        a_full = np.zeros((nx, nx))
        b_full = np.zeros((nx, nu))
        c_full = np.zeros(nx)
        a_full[:N_ATTITUDE, :N_ATTITUDE] = a_c
        if self.model_lag:
            a_full[:N_ATTITUDE, N_ATTITUDE:] = b_c
            a_full[N_ATTITUDE:, N_ATTITUDE:] = -np.eye(nu) / self.tau
            b_full[N_ATTITUDE:] = np.eye(nu) / self.tau
        else:
            b_full[:N_ATTITUDE] = b_c
        c_full[:N_ATTITUDE] = c_att
        disc = discretize_zoh if self.discretization == "zoh" else discretize_euler
        return disc(a_full, b_full, c_full, float(self.user_params.dt_s))

    def _relinearized(self, z: np.ndarray, robot: int = 0
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The discrete model about one robot's measured attitude z (nx,) and the thrust it
        produces now (its last input without the lag states).

        The lean rate stands in for the trunk's roll rate in the HROM's operating point.
        """
        phi, pitch, w_x, w_y = (float(v) for v in z[:N_ATTITUDE])
        s = unpack(self._x_level)
        x_op = pack(s.p, rotation_from_euler(np.array([phi, pitch, 0.0])), s.v,
                    np.array([w_x, w_y, 0.0]))
        u_op = z[N_ATTITUDE:] if self.model_lag else self.last_input[robot]
        lin = linearize_attitude(self.hrom, x_op, u_op, self._feet, inputs=self.inputs)
        return self._discrete(*self._attitude_rows(lin, phi))

    # -- bounds of the wrench mode ----------------------------------------------------------------

    def _wrench_box(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """params' wrench box cut to one inside the reachable set (corners verified).

        Fz is held at the bias: in the linear model it buys no roll authority, and a box that
        let it fall would shrink the roll bound (|Mx| <= 0.15 Fz) for every Fz it allows.
        """
        alloc = self.allocation
        fz = float(self.bias_wrench_com[0])
        if not lo[0] <= fz <= hi[0]:
            raise ValueError(f"params' Fz bounds [{lo[0]}, {hi[0]}] must contain the bias "
                             f"Fz {fz} N")
        roll = float(alloc.max_roll_torque(fz))
        mx = min(_ROLL_SHARE * roll, float(-lo[1]), float(hi[1]))
        my = min((1.0 - _ROLL_SHARE) * roll * 0.12 / 0.15, float(-lo[2]), float(hi[2]))
        my_c = float(self.bias_wrench_com[2])  # the bias's pitch moment about the CoM
        for _ in range(60):
            corners = [np.array([fz, sx * mx, my_c + sy * my]) for sx in (-1, 1)
                       for sy in (-1, 1)]
            if all(np.allclose(alloc.wrench(alloc.allocate(w)), w, atol=1e-6)
                   for w in corners):
                break
            mx, my = 0.9 * mx, 0.9 * my
        return np.array([fz, -mx, my_c - my]), np.array([fz, mx, my_c + my])

    # -- control updates --------------------------------------------------------------------------

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear the memory (levelling integral, warm start, last input, episode fallback count)
        of the robots where the (N,) bool ``mask`` is True (all when None); the others keep
        theirs, bit for bit."""
        if mask is None:
            m: np.ndarray | slice = slice(None)
            everyone = True
        else:
            m = np.asarray(mask)
            if m.shape != (self.n,) or m.dtype != bool:
                raise ValueError(f"mask must be a bool array of shape ({self.n},), got "
                                 f"{m.dtype} of shape {m.shape}")
            everyone = bool(m.all())
        if self.relinearize:
            for k in np.arange(self.n)[m]:
                self._robot_mpcs[k].reset()
        else:
            self.mpc.reset(None if mask is None else m)
        self._roll_integral[m] = 0.0
        self._x_ref[m, 0] = 0.0
        self.last_input[m] = self._u_ref
        self.episode_fallbacks[m] = 0
        if everyone:
            self.diagnostics = None
            self.timing = None

    @property
    def phi_reference(self) -> np.ndarray:
        """(N,) the levelling loop's phi reference, rad."""
        return self._x_ref[:, 0].copy()

    @property
    def last_wrench(self) -> np.ndarray:
        """(N, 3) (Fz, Mx, My) about the CoM of the last first input, N and N m."""
        if self.inputs == "edf":
            return self.allocation.wrench(self.last_input)
        return self.last_input.copy()

    def state(self, roll_error: np.ndarray, pitch: np.ndarray, roll_error_rate: np.ndarray,
              pitch_rate: np.ndarray, produced_thrust_n: np.ndarray) -> np.ndarray:
        """(N, nx) MPC states (module doc) from the measured attitude, (N,) rad and rad/s, and
        the four EDF forces produced now, (N, 4) N (used only with the lag states).

        A value the same for every robot may be given once (a scalar, or (4,) forces).
        Non-finite entries become 0.
        """
        n = self.n
        z = np.empty((n, self.nx))
        for j, (name, value) in enumerate((("roll_error", roll_error), ("pitch", pitch),
                                            ("roll_error_rate", roll_error_rate),
                                            ("pitch_rate", pitch_rate))):
            z[:, j] = _per_robot(name, value, n)
        if self.model_lag:
            produced = _per_robot("produced_thrust_n", produced_thrust_n, n, (4,))
            z[:, N_ATTITUDE:] = produced if self.inputs == "edf" \
                else self.allocation.wrench(produced)
        bad = ~np.isfinite(z)
        if bad.any():
            z[bad] = 0.0
        return z

    def thrust(self, z: np.ndarray, roll: np.ndarray | float | None = None) -> np.ndarray:
        """One control update from the MPC states z (N, nx): the (N, 4) EDF force commands, N,
        inside [0, max thrust].

        ``roll`` is the trunk roll measured now, (N,) rad (or one value for every robot), for
        the levelling loop (module doc); robots whose roll is not finite, or every robot when
        it is None, keep their phi reference.
        """
        start = time.perf_counter()
        n, nx = self.n, self.nx
        z = finite_states("z", z, n, nx)
        if roll is not None and self.level_gain > 0:
            r = _per_robot("roll", roll, n)
            ok = np.isfinite(r)
            bound = self.level_limit / self.level_gain
            integral = np.minimum(np.maximum(self._roll_integral + self.control_period * r,
                                             -bound), bound)
            np.copyto(self._roll_integral, integral, where=ok)
            np.copyto(self._x_ref[:, 0], -self.level_gain * integral, where=ok)
        linearize_s = 0.0
        if self.relinearize:
            parts = []
            qp_s = 0.0
            for k, mpc in enumerate(self._robot_mpcs):
                t0 = time.perf_counter()
                a, b, c = self._relinearized(z[k], k)
                mpc.update_model(a, b, c)
                self.a[k], self.b[k], self.c[k] = a, b, c
                t1 = time.perf_counter()
                parts.append(mpc.solve_trusted(z[k:k + 1], self._x_ref[k:k + 1], self._u_ref)[1])
                linearize_s += t1 - t0
                qp_s += time.perf_counter() - t1
            diag = MPCDiagnostics.stack(parts, qp_s)
            u = diag.inputs[:, 0].copy()
        else:
            u, diag = self.mpc.solve_trusted(z, self._x_ref, self._u_ref)
            qp_s = diag.wall_time_s
        self.diagnostics = diag
        self.fallbacks += diag.fallback_used
        self.episode_fallbacks += diag.fallback_used
        self.last_input = u
        forces = u if self.inputs == "edf" else self.allocation.allocate(u)
        self.timing = UpdateTiming(linearize_s, qp_s, time.perf_counter() - start)
        return np.minimum(np.maximum(forces, 0.0), self.max_thrust)

    def __call__(self, measured: BalanceInput) -> np.ndarray:
        """The ``ThrustController`` call: ``state`` from the measurement's lean (roll error),
        pitch, lean rate, gyro y and produced thrust, then ``thrust`` with its trunk roll;
        (N, 4) EDF commands, N."""
        z = self.state(measured.roll_error, measured.pitch, measured.roll_error_rate,
                       measured.pitch_rate, measured.thrust)
        return self.thrust(z, measured.roll)

    def pendulum_pole(self) -> float:
        """Unstable pole of the roll model, sqrt(m g h / I_s), 1/s (0 without the pendulum)."""
        if not self.pendulum:
            return 0.0
        return math.sqrt(self._mgh / self.support_inertia_kgm2)


__all__ = ["DISCRETIZATIONS", "INPUT_SPACES", "LEVEL_GAIN_PER_S", "LEVEL_LIMIT_RAD", "ThrustMPC",
           "UpdateTiming", "default_params", "riccati"]
