"""Linear MPC on the thrusters as a policy over the env's own (wrench) action space.

Each control step ``MPCPolicy`` reads the observation and ``info`` (never MjData), forms the MPC
state, solves the QP of ``husky_gym.control.mpc.LinearMPC`` (warm-started, set up once) and
turns the first planned input into the env's normalised wrench action
``(w - bias_wrench) / wrench_scale``, clipped to [-1, 1] (the foot residuals, if any, stay 0).

State (the first four are ``linearize``'s attitude error-state)::

    z = (phi [rad], pitch [rad], w_x [rad/s], w_y [rad/s] [, produced thrust])

phi is the inverted-pendulum roll error ``info["roll_error"]`` (lean of the support-feet -> CoM
line, the balance quantity on a beam) in place of the trunk roll; pitch comes from the
observation's ``roll_pitch`` group, the body rates from ``angular_velocity``. With
``model_lag=True`` the state also holds the thrust the EDFs produce now (observation group
``thrust``), because the EDFs follow their command with a first-order lag (``thrust_lag``,
60 ms: six control steps), which the controller must plan through.

Model
-----
The HROM linearised in free flight (``HROMOptions(ground=False)``) at the level attitude and the
bias thrust: with the ground on, the regularised friction makes the model far too stiff for a
ms-step discretisation, and on the beam the legs carry the robot anyway. Free flight alone,
however, misses the one effect that makes the beam hard: the robot stands on a line of feet
and gravity topples it. With ``pendulum=True`` the roll row is replaced by the inverted
pendulum rotating about the support line (the x-parallel line through the feet's soles, at
height h below the CoM)::

    I_s phi_ddot = m g h sin(phi) + Mx ~= m g h phi + Mx,     I_s = I_xx + m h^2

Derivation: Euler's equation about the fixed pivot line. The ground's reaction acts on the line
and has no moment about it; gravity m g at the CoM, at lever h sin(phi) from the line, gives
m g h sin(phi); the thrusters act along the trunk z axis, so moving the reference point from
the CoM down the trunk z axis to the line leaves their roll moment Mx unchanged (the lever
change is parallel to the force). I_s is the roll inertia about the line by the parallel-axis
theorem from the HROM's composite inertia about the CoM and its mass; h = CoM height above the
soles at the nominal stance (stance depth + sole depth + CoM z in the trunk frame). For the
default robot m = 4.43 kg, h = 0.487 m, I_s = 1.22 kg m^2: an unstable pole at
sqrt(m g h / I_s) = 4.2 rad/s (time constant 0.24 s). Pitch keeps the free-flight row (the legs
span 0.39 m in x; pitch is not the balance problem). Exact zero-order-hold discretisation
(``discretize_zoh``); the model's affine term is set so the bias thrust is the equilibrium (the
legs hold the bias's small pitch moment about the CoM).

Linearised once, at construction: the free-flight model at the level attitude barely changes
with the state, and relinearising plus ZOH costs about 1.9 ms per step, three times the QP.

Inputs and bounds
-----------------
``inputs="edf"`` (default): the QP's variables are the four EDF forces f, which the CoM wrench
w = B f (Fz, Mx, My about the CoM) is linear in; their box [0, 20] N maps exactly onto the
allocation's reachable wrench set (``allocation`` module doc), which box bounds on w cannot
express (|Mx| <= 0.15 min(Fz, 80 - Fz) couples roll authority to the vertical force). The cost
is written on the wrench: (w - w_bias)' R (w - w_bias) plus a tiny weight on the twist pattern
that does not enter w. So the MPC may raise Fz above the bias when it needs more than the
+-3 N m of roll torque the bias level allows, paying R_Fz (Fz - 20 N)^2 for it.

``inputs="wrench"``: the QP's variables are w itself with box bounds: Fz held at the bias and
(Mx, My) in the params' u_min/u_max intersected with a box inscribed in the reachable set at
that Fz (80 % of the reachable diamond to roll, every corner checked by the allocation):
+-2.4 N m of roll torque at the default 20 N, so every plan is producible, but Fz never buys
roll authority.

The planned input is converted to the env's wrench about the trunk origin (the env's
allocation reference) through the thruster geometry.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np

from husky_gym.control.linearize import discretize_euler, discretize_zoh, linearize_attitude
from husky_gym.control.mpc import LinearMPC, MPCDiagnostics, MPCParams
from husky_gym.dynamics.hrom import HROM, HROMOptions
from husky_gym.policies.baselines import husky_thrust_env
from husky_gym.robot.params import GRAVITY_MPS2

INPUT_SPACES = ("edf", "wrench")
DISCRETIZATIONS = ("zoh", "euler")
_N_ATT = 4  # (phi, pitch, w_x, w_y)
_TWIST_WEIGHT = 1e-4  # 1/N^2 on the EDF pattern that leaves (Fz, Mx, My) unchanged
_ROLL_SHARE = 0.8  # wrench mode: share of the reachable (Mx, My) diamond given to roll


def default_params() -> MPCParams:
    """The tuned defaults (on HuskyNarrowPathPush-v0; ``benchmarks/mpc_vs_pid.py``).

    Horizon 10 steps of 10 ms (one env step) with the Riccati cost-to-go as terminal weight
    (horizons 15 and 20 gave the same roll, dt 20 ms slightly worse); state weights on
    (phi, pitch, w_x, w_y), input weights on the (Fz, Mx, My) deviation from the bias wrench.
    R_Fz = 2e-3 lets the MPC raise Fz (to 40 N under a push) for roll authority: 2e-4 and 2e-2
    gave more roll, 1.0 (Fz pinned at the bias) lost the robot in roll. No OSQP time limit, so
    results do not depend on the machine's load; the iteration limit bounds a solve instead.
    The wrench bounds matter only for ``inputs="wrench"``.
    """
    return MPCParams(horizon=10, dt_s=0.01, q=(2000.0, 50.0, 20.0, 1.0), r=(2e-3, 0.1, 1.0),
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


class MPCPolicy:
    """Linear MPC of the attitude on the thruster wrench; see the module doc for the model.

    Args:
        env: a Husky env with ``action_mode`` "wrench" or "wrench+residual" and
            ``base_thrust="none"`` (the MPC is the whole thrust controller).
        params: horizon, dt, Q (4 attitude states), R (3 wrench inputs), terminal weight and
            solver limits; ``default_params()`` when None. Q and the terminal weight are padded
            with zeros for the thrust-lag states; R is mapped onto the EDF forces for
            ``inputs="edf"``.
        inputs: ``"edf"`` (exact reachable set) or ``"wrench"`` (inscribed box), see above.
        pendulum: add the gravity toppling about the support line to the roll row (True) or
            keep the plain free-flight attitude model (False).
        model_lag: include the EDFs' first-order lag (the env's ``thrust_lag``) as states.
        discretization: ``"zoh"`` (exact) or ``"euler"`` (the thesis' explicit Euler).

    Attributes:
        diagnostics: ``MPCDiagnostics`` of the last solve (None before the first).
        fallbacks: solves since construction that returned the fallback (bias) input;
            ``episode_fallbacks`` counts them since the last ``reset``.
        last_wrench: (Fz, Mx, My) about the CoM of the last first input, N and N m.
        a, b, c: the discrete model the QP uses.
    """

    name = "mpc"

    def __init__(self, env: gym.Env, params: MPCParams | None = None, *, inputs: str = "edf",
                 pendulum: bool = True, model_lag: bool = True,
                 discretization: str = "zoh") -> None:
        husky = husky_thrust_env(env, self.name)
        cfg = husky.config
        if inputs not in INPUT_SPACES:
            raise ValueError(f"inputs must be one of {INPUT_SPACES}, got {inputs!r}")
        if discretization not in DISCRETIZATIONS:
            raise ValueError(f"discretization must be one of {DISCRETIZATIONS}, "
                             f"got {discretization!r}")
        params = default_params() if params is None else params
        if params.nx != _N_ATT or params.nu != 3:
            raise ValueError(f"params must weigh the 4 attitude states (phi, pitch, w_x, w_y) "
                             f"and the 3 wrench inputs (Fz, Mx, My), got nx={params.nx}, "
                             f"nu={params.nu}")
        self.inputs, self.pendulum = inputs, bool(pendulum)
        self.discretization = discretization
        self.user_params = params

        # -- the env's side: slices, scales, bias ------------------------------------------
        layout = husky.layout.slices
        self._rp, self._gyro, self._thrust = (layout["roll_pitch"], layout["angular_velocity"],
                                              layout["thrust"])
        self.max_thrust = float(husky.max_thrust)
        self.allocation = husky.allocation  # the env's: torques about the trunk origin
        bias_f = np.full(4, float(cfg.bias_thrust))
        self.bias_wrench = self.allocation.wrench(bias_f)  # env frame, what action 0 gives
        self.scale = np.asarray(cfg.wrench_scale, dtype=float)
        self.size = cfg.action_size
        self.dtype = env.action_space.dtype
        self.tau = float(cfg.thrust_lag)
        self.model_lag = bool(model_lag) and self.tau > 0  # no lag in the env: nothing to model

        # -- the reduced model -------------------------------------------------------------
        self.hrom = HROM(husky.robot, options=HROMOptions(ground=False))
        b_com = np.array(self.hrom.allocation.matrix)  # (3, 4): EDF -> wrench about the CoM
        self._b_com = b_com
        # env-frame wrench = T @ CoM wrench (same null space for the vertical layout; least
        # squares otherwise).
        self._to_env = np.array(self.allocation.matrix) @ np.linalg.pinv(b_com)
        m, g = self.hrom.mass_kg, GRAVITY_MPS2
        robot = self.hrom.robot
        self.support_height_m = float(self.hrom.com_m[2] + robot.leg.stance_depth_m
                                      + self.hrom.sole_depth_m)
        self.support_inertia_kgm2 = float(self.hrom.inertia[0, 0]
                                          + m * self.support_height_m**2)
        self.bias_wrench_com = b_com @ bias_f
        u_ref = bias_f if inputs == "edf" else self.bias_wrench_com
        self._u_ref = u_ref
        nu = u_ref.size

        # Free-flight attitude linearisation at the level attitude, bias thrust.
        x_op = self.hrom.equilibrium_state()
        lin = linearize_attitude(self.hrom, x_op, u_ref, self.hrom.standing_feet(),
                                 inputs=inputs)
        a_c, b_c = lin.a.copy(), lin.b.copy()
        if self.pendulum:
            # Roll about the support line: I_s phi_ddot = m g h phi + Mx.
            mx_row = b_com[1] if inputs == "edf" else np.array([0.0, 1.0, 0.0])
            a_c[2] = 0.0
            a_c[2, 0] = m * g * self.support_height_m / self.support_inertia_kgm2
            b_c[2] = mx_row / self.support_inertia_kgm2
        self.continuous_a, self.continuous_b = a_c, b_c

        nx = _N_ATT + (nu if self.model_lag else 0)
        a_full = np.zeros((nx, nx))
        b_full = np.zeros((nx, nu))
        a_full[:_N_ATT, :_N_ATT] = a_c
        if self.model_lag:
            a_full[:_N_ATT, _N_ATT:] = b_c
            a_full[_N_ATT:, _N_ATT:] = -np.eye(nu) / self.tau
            b_full[_N_ATT:] = np.eye(nu) / self.tau
        else:
            b_full[:_N_ATT] = b_c
        # The bias is the equilibrium: the legs hold its small pitch moment about the CoM.
        c_full = -(a_full[:, _N_ATT:] @ u_ref if self.model_lag else b_full @ u_ref)
        if self.model_lag:
            c_full[_N_ATT:] = 0.0
        disc = discretize_zoh if discretization == "zoh" else discretize_euler
        ad, bd, cd = disc(a_full, b_full, c_full, params.dt_s)
        self.a, self.b, self.c = ad, bd, cd
        self.nx, self.nu = nx, nu

        # -- the QP ------------------------------------------------------------------------
        q = _embed(_square("q", params.q, _N_ATT), nx)
        r_w = _square("r", params.r, 3)
        if inputs == "edf":
            r = b_com.T @ r_w @ b_com + _TWIST_WEIGHT * np.eye(4)
            r = 0.5 * (r + r.T)
            u_min, u_max = np.zeros(4), np.full(4, self.max_thrust)
        else:
            r = r_w
            u_min, u_max = self._wrench_box(np.array(params.u_min), np.array(params.u_max))
        if params.terminal is not None:
            terminal = _embed(_square("terminal", params.terminal, _N_ATT), nx)
        else:
            terminal = riccati(ad, bd, q, r)
        self.params = dataclasses.replace(params, q=q, r=r, terminal=terminal,
                                          u_min=tuple(u_min), u_max=tuple(u_max))
        self.mpc = LinearMPC(self.params, ad, bd, cd, fallback_input=u_ref)
        self._x_ref = np.concatenate([np.zeros(_N_ATT), u_ref if self.model_lag else []])
        self.diagnostics: MPCDiagnostics | None = None
        self.fallbacks = 0
        self.episode_fallbacks = 0
        self.last_wrench = self.bias_wrench_com.copy()

    # -- bounds of the wrench mode ------------------------------------------------------------

    def _wrench_box(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """params' wrench box cut to one inside the reachable set (corners verified).

        Fz is held at the bias: in the linear model it buys no roll authority, and a box that
        let it fall would shrink the roll bound (|Mx| <= 0.15 Fz) for every Fz it allows.
        """
        alloc = self.hrom.allocation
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

    # -- the policy interface -----------------------------------------------------------------

    def reset(self, seed: int | None = None) -> None:
        self.mpc.reset()
        self.diagnostics = None
        self.episode_fallbacks = 0
        self.last_wrench = self.bias_wrench_com.copy()

    def state(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The MPC state from the observation and info (see the module doc)."""
        obs = np.asarray(observation, dtype=float)
        z = [float(info["roll_error"]), obs[self._rp][1], obs[self._gyro][0],
             obs[self._gyro][1]]
        if self.model_lag:
            produced = obs[self._thrust] * self.max_thrust
            extra = produced if self.inputs == "edf" else self._b_com @ produced
            return np.concatenate([z, extra])
        return np.array(z)

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        x0 = self.state(observation, info)
        if not np.all(np.isfinite(x0)):
            x0 = np.nan_to_num(x0, nan=0.0, posinf=0.0, neginf=0.0)
        u, diag = self.mpc.solve(x0, self._x_ref, self._u_ref)
        self.diagnostics = diag
        if diag.fallback_used:
            self.fallbacks += 1
            self.episode_fallbacks += 1
        w_com = self._b_com @ u if self.inputs == "edf" else u
        self.last_wrench = w_com
        w_env = self.allocation.wrench(u) if self.inputs == "edf" else self._to_env @ u
        action = np.zeros(self.size)
        with np.errstate(divide="ignore", invalid="ignore"):
            action[:3] = np.where(self.scale > 0, (w_env - self.bias_wrench) / self.scale, 0.0)
        return np.clip(action, -1.0, 1.0).astype(self.dtype)

    def pendulum_pole(self) -> float:
        """Unstable pole of the roll model, sqrt(m g h / I_s), 1/s (0 without the pendulum)."""
        if not self.pendulum:
            return 0.0
        return math.sqrt(self.hrom.mass_kg * GRAVITY_MPS2 * self.support_height_m
                         / self.support_inertia_kgm2)


__all__ = ["DISCRETIZATIONS", "INPUT_SPACES", "MPCPolicy", "default_params"]
