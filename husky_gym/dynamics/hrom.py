"""The thesis' reduced-order model (HROM, level 2): a rigid trunk on massless legs and thrusters.

Model
-----
The whole robot is one rigid body (the trunk, with the propulsion unit and the legs lumped into
it, see ``MassProperties``). Legs are massless: each leg is a vector from its hip to its foot,
given in the trunk frame by the gait together with its rate, and acts on the body only through
the ground force at its foot. The ground is compliant (spring-damper on the vertical penetration
below ``ground_height_m``) with Stribeck friction on the foot's tangential velocity. The four EDF
forces enter through the thruster geometry of ``ThrusterAllocation``, taken about the CoM.

Frames and units
----------------
World: z up, gravity along -z. Trunk (body) frame: x forward, y left, z up, origin at the body
centre (the frame of ``RobotParams``). All SI: m, kg, s, N, N m, rad.

State vector (flat, 18 entries, batched over any leading dimensions)::

    x = (p [3], vec(R) [9], v [3], w [3])

p: CoM position in the world, m. R: rotation body -> world, flattened row-major (C order), so
``R = x[..., 3:12].reshape(..., 3, 3)``. v: CoM velocity in the world, m/s. w: angular velocity
in the body frame, rad/s. The CoM is the model's reference point (``MassProperties.com_m``, in
the trunk frame), not the body centre: ``from_observation`` and ``trunk_origin`` convert.

Equations (m: total mass, I: composite inertia about the CoM in the body frame)::

    p_dot = v
    R_dot = R hat(w)
    m v_dot = R F_thr + sum_i F_i - m g e_z
    I w_dot = M_thr + R^T sum_i (R r_i) x F_i - w x I w

with (F_thr, M_thr) the thruster force and moment in the body frame about the CoM, F_i the
ground force on foot i (world) and r_i the CoM-to-foot vector in the body frame. Foot i sits at
p + R r_i and moves with v + R (w x r_i + r_dot_i), r_dot_i being the gait's leg rate.

Integration is RK4 (thesis eq. 4.7) on the flat vector with the feet held over the step; the
rotation block is then projected back onto SO(3) (nearest rotation, by SVD), which removes the
O(dt^5) drift off the manifold without changing the step's order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np

from husky_gym.dynamics.allocation import N_THRUSTERS, ThrusterAllocation
from husky_gym.dynamics.integrators import rk4_step
from husky_gym.robot.params import GRAVITY_MPS2, RobotParams, is_finite_number, require

N_FEET = 4
STATE_SIZE = 18
INPUT_SIZE = N_THRUSTERS

# Slices of the flat state.
POS = slice(0, 3)
ROT = slice(3, 12)
VEL = slice(12, 15)
OMEGA = slice(15, 18)

MassModel = Literal["composite", "trunk"]
MASS_MODELS: tuple[str, ...] = ("composite", "trunk")


def _last_dims(parameter: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float array of shape (..., *shape), or ValueError naming it."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{parameter} must be numbers of shape (..., {shape})") from exc
    if a.ndim < len(shape) or a.shape[a.ndim - len(shape):] != shape:
        raise ValueError(f"{parameter} must have shape (..., {', '.join(map(str, shape))}), "
                         f"got shape {a.shape}")
    return a


# -- rotations ----------------------------------------------------------------------------------


def hat(w: np.ndarray) -> np.ndarray:
    """(..., 3, 3) skew matrix of (..., 3) vectors: hat(w) a = w x a."""
    w = np.asarray(w, dtype=float)
    z = np.zeros(w.shape[:-1])
    wx, wy, wz = w[..., 0], w[..., 1], w[..., 2]
    return np.stack([np.stack([z, -wz, wy], -1),
                     np.stack([wz, z, -wx], -1),
                     np.stack([-wy, wx, z], -1)], -2)


def nearest_rotation(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation closest (Frobenius) to each (..., 3, 3) matrix: U diag(1,1,det) V^T."""
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    # A reflection would flip the smallest singular direction; the sign keeps det = +1.
    u = u * np.concatenate([np.ones(d.shape + (2,)), d[..., None]], -1)[..., None, :]
    return u @ vt


def rotation_from_quaternion(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation of (..., 4) quaternions in MuJoCo's order (w, x, y, z); normalised."""
    q = _last_dims("quaternion", q, (4,))
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm < 1e-12) or not np.all(np.isfinite(q)):
        raise ValueError("quaternion must be finite and non-zero")
    w, x, y, z = np.moveaxis(q / norm, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def euler_from_rotation(r: np.ndarray) -> np.ndarray:
    """(..., 3) roll, pitch, yaw (rad) of (..., 3, 3) rotations, R = Rz(yaw) Ry(pitch) Rx(roll).

    Intrinsic z-y'-x'' (aerospace) angles; pitch is in [-pi/2, pi/2] and the map is singular at
    pitch = +-pi/2, far from anything a walking robot survives.
    """
    r = np.asarray(r, dtype=float)
    roll = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    pitch = np.arcsin(np.clip(-r[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    return np.stack([roll, pitch, yaw], -1)


def rotation_from_euler(angles: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation Rz(yaw) Ry(pitch) Rx(roll) of (..., 3) roll, pitch, yaw (rad)."""
    a = np.asarray(angles, dtype=float)
    cr, cp, cy = np.cos(a[..., 0]), np.cos(a[..., 1]), np.cos(a[..., 2])
    sr, sp, sy = np.sin(a[..., 0]), np.sin(a[..., 1]), np.sin(a[..., 2])
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
        np.stack([-sp, cp * sr, cp * cr], -1),
    ], -2)


def euler_rates(angles: np.ndarray, w_body: np.ndarray) -> np.ndarray:
    """(..., 3) roll, pitch, yaw rates (rad/s) from (..., 3) Euler angles and body rates w."""
    a = np.asarray(angles, dtype=float)
    w = np.asarray(w_body, dtype=float)
    sr, cr = np.sin(a[..., 0]), np.cos(a[..., 0])
    tp, cp = np.tan(a[..., 1]), np.cos(a[..., 1])
    wx, wy, wz = w[..., 0], w[..., 1], w[..., 2]
    return np.stack([wx + sr * tp * wy + cr * tp * wz,
                     cr * wy - sr * wz,
                     (sr * wy + cr * wz) / cp], -1)


# -- state vector -------------------------------------------------------------------------------


def pack(p: np.ndarray, r: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(..., 18) state from CoM position p (..., 3) [m, world], rotation R (..., 3, 3) [body to
    world], CoM velocity v (..., 3) [m/s, world] and body angular velocity w (..., 3) [rad/s]."""
    p, v, w = (np.asarray(a, dtype=float) for a in (p, v, w))
    r = np.asarray(r, dtype=float)
    batch = np.broadcast_shapes(p.shape[:-1], r.shape[:-2], v.shape[:-1], w.shape[:-1])
    return np.concatenate([np.broadcast_to(p, batch + (3,)),
                           np.broadcast_to(r, batch + (3, 3)).reshape(batch + (9,)),
                           np.broadcast_to(v, batch + (3,)),
                           np.broadcast_to(w, batch + (3,))], -1)


class State(NamedTuple):
    """The parts of a flat state; see the module docstring for frames and units."""

    p: np.ndarray  # (..., 3) CoM position, world, m
    r: np.ndarray  # (..., 3, 3) rotation body -> world
    v: np.ndarray  # (..., 3) CoM velocity, world, m/s
    w: np.ndarray  # (..., 3) angular velocity, body frame, rad/s


def unpack(x: np.ndarray) -> State:
    """Views of p, R, v, w in a (..., 18) state (no copies)."""
    x = _last_dims("x", x, (STATE_SIZE,))
    return State(x[..., POS], x[..., ROT].reshape(x.shape[:-1] + (3, 3)), x[..., VEL],
                 x[..., OMEGA])


# -- parameters ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class GroundParams:
    """Compliant ground and Stribeck friction of the reduced model [HROM parameter file].

    The friction force on a foot in contact is, with v_t its tangential (world x-y) velocity and
    F_n its normal force::

        F_t = -F_n [ mu(|v_t|) v_t / sqrt(|v_t|^2 + eps^2) + mu_v v_t ]
        mu(s) = mu_c + (mu_s - mu_c) exp(-(s / v_s)^2)

    The unit direction is regularised over ``regularisation_mps`` (eps) so the force is smooth
    at v_t = 0, which the Jacobians and RK4 need; the viscous coefficient is taken per unit of
    normal load (s/m), like the other two coefficients (assumed: the file gives only numbers).
    """

    stiffness_n_per_m: float = 8000.0  # [HROM] vertical spring per foot
    damping_ns_per_m: float = 2.0 * 1.5 * math.sqrt(8000.0)  # [HROM] vertical damper per foot
    static_friction: float = 0.6  # [HROM] mu_s
    coulomb_friction: float = 0.54  # [HROM] mu_c
    viscous_friction_s_per_m: float = 0.85  # [HROM] mu_v, per unit normal force (assumed unit)
    stribeck_velocity_mps: float = 1e-3  # [HROM] v_s
    regularisation_mps: float = 1e-3  # assumed eps; stable RK4 needs dt < ~eps m / (mu_s F_n)
    ground_height_m: float = 0.0  # height of the (flat) ground surface in the world

    def __post_init__(self) -> None:
        for name in ("stiffness_n_per_m", "stribeck_velocity_mps", "regularisation_mps"):
            value = getattr(self, name)
            require(is_finite_number(value) and value > 0, f"ground.{name}", "a finite number > 0",
                   value)
        for name in ("damping_ns_per_m", "static_friction", "coulomb_friction",
                     "viscous_friction_s_per_m"):
            value = getattr(self, name)
            require(is_finite_number(value) and value >= 0, f"ground.{name}",
                   "a finite number >= 0", value)
        require(is_finite_number(self.ground_height_m), "ground.ground_height_m", "finite",
               self.ground_height_m)


@dataclass(frozen=True)
class HROMOptions:
    """Switches of the model, for tests and for simplified controller models."""

    gravity_mps2: float = GRAVITY_MPS2  # 0 switches gravity off
    ground: bool = True  # False: no ground forces at all (free flight)
    ground_damping: bool = True  # False: pure spring normal force (energy-conserving contact)
    mass_model: str = "composite"  # one of MASS_MODELS, see MassProperties.from_robot

    def __post_init__(self) -> None:
        require(is_finite_number(self.gravity_mps2) and self.gravity_mps2 >= 0,
               "options.gravity_mps2", "a finite number >= 0", self.gravity_mps2)
        require(self.mass_model in MASS_MODELS, "options.mass_model", f"one of {MASS_MODELS}",
               self.mass_model)


@dataclass(frozen=True)
class MassProperties:
    """Mass, CoM (trunk frame, from the body centre, m) and inertia about the CoM (kg m^2)."""

    mass_kg: float
    com_m: tuple[float, float, float]
    inertia_kgm2: tuple[tuple[float, float, float], ...] = field(repr=False)

    @classmethod
    def from_robot(cls, robot: RobotParams, model: str = "composite") -> MassProperties:
        """The lumped rigid body of the HROM.

        ``"composite"`` (default): the trunk (its mass, CoM offset and inertia), the propulsion
        unit as a solid box (its mass, half sizes and height) and each leg as a point mass at
        the middle of its nominal stance line (hip to foot straight down, ``stance_depth_m``),
        combined with the parallel-axis theorem. The legs' mass really moves with the gait;
        freezing it at stance is the reduced model's approximation (massless legs).

        ``"trunk"``: the lab's reduced-order file's choice, the whole robot's mass at the trunk
        CoM with the bare trunk's inertia. That inertia is ~50 times smaller than the composite
        one, so the feet's friction levers make the model far stiffer: RK4 then needs steps of
        a few microseconds while standing, against 1e-4 s for the composite model.
        """
        require(model in MASS_MODELS, "mass_model", f"one of {MASS_MODELS}", model)
        trunk, thr, leg = robot.trunk, robot.thruster, robot.leg
        if model == "trunk":
            return cls(robot.total_mass_kg, tuple(trunk.com_offset_m),
                       tuple(map(tuple, np.diag(trunk.inertia_kgm2))))
        hx, hy, hz = thr.unit_half_size_m
        unit_inertia = thr.unit_mass_kg / 3.0 * np.diag([hy**2 + hz**2, hx**2 + hz**2,
                                                         hx**2 + hy**2])
        parts = [(trunk.mass_kg, np.array(trunk.com_offset_m), np.diag(trunk.inertia_kgm2)),
                 (thr.unit_mass_kg, np.array([0.0, 0.0, thr.unit_z_m]), unit_inertia)]
        for hip in robot.hip_positions_m():
            middle = np.array(hip) - np.array([0.0, 0.0, 0.5 * leg.stance_depth_m])
            parts.append((leg.mass_kg, middle, np.zeros((3, 3))))
        mass = sum(m for m, _, _ in parts)
        com = sum(m * c for m, c, _ in parts) / mass
        inertia = np.zeros((3, 3))
        for m, c, i in parts:
            d = c - com
            inertia += i + m * (d @ d * np.eye(3) - np.outer(d, d))
        return cls(float(mass), tuple(float(c) for c in com), tuple(map(tuple, inertia)))

    @property
    def inertia(self) -> np.ndarray:
        """(3, 3) inertia about the CoM in the body frame, kg m^2."""
        return np.array(self.inertia_kgm2)


class Feet(NamedTuple):
    """Leg states from the gait, in the trunk frame.

    leg_vectors_m: (..., 4, 3) hip-to-foot-centre vectors, m, leg order FR, FL, BR, BL.
    leg_rates_mps: (..., 4, 3) their time derivatives in the trunk frame, m/s.
    """

    leg_vectors_m: np.ndarray
    leg_rates_mps: np.ndarray


# -- the model ----------------------------------------------------------------------------------


class HROM:
    """Level-2 reduced-order model of the Husky Carbon; every method is batched.

    Args:
        robot: the one parameter source (masses, inertia, hips, feet, thrusters).
        ground: ground and friction parameters.
        options: gravity, ground and damping switches, mass model.
    """

    def __init__(self, robot: RobotParams | None = None, ground: GroundParams | None = None,
                 options: HROMOptions | None = None) -> None:
        self.robot = robot if robot is not None else RobotParams()
        self.ground = ground if ground is not None else GroundParams()
        self.options = options if options is not None else HROMOptions()
        self.mass = MassProperties.from_robot(self.robot, self.options.mass_model)
        com = np.array(self.mass.com_m)
        self.com_m = com
        self.mass_kg = self.mass.mass_kg
        self.inertia = self.mass.inertia
        self.inertia_inv = np.linalg.inv(self.inertia)
        # Thruster moments about the CoM, the point the Euler equation is written about.
        self.allocation = ThrusterAllocation.from_params(self.robot.thruster, reference_m=com)
        self._thrust_map = np.array(self.allocation.full_matrix)  # (6, 4)
        self.hips_from_com_m = np.array(self.robot.hip_positions_m()) - com  # (4, 3) body
        self.sole_depth_m = self.robot.foot.sole_depth_m

    # -- feet ---------------------------------------------------------------------------------

    def standing_feet(self, depth_m: float | None = None) -> Feet:
        """Feet straight under the hips at ``depth_m`` (default the stance depth), at rest."""
        depth = self.robot.leg.stance_depth_m if depth_m is None else depth_m
        vectors = np.tile([0.0, 0.0, -float(depth)], (N_FEET, 1))
        return Feet(vectors, np.zeros((N_FEET, 3)))

    def feet_from_world(self, x: np.ndarray, foot_positions_world_m: np.ndarray,
                        foot_velocities_world_mps: np.ndarray | None = None) -> Feet:
        """Leg vectors (and rates) that put the feet at given world positions (and velocities).

        Without velocities the leg rates are zero: the feet move rigidly with the trunk.
        """
        s = unpack(x)
        pos = _last_dims("foot_positions_world_m", foot_positions_world_m, (N_FEET, 3))
        rt = np.swapaxes(s.r, -1, -2)
        r_com = _rotate_many(rt, pos - s.p[..., None, :])  # CoM to foot, body frame
        vectors = r_com - self.hips_from_com_m
        if foot_velocities_world_mps is None:
            rates = np.zeros_like(vectors)
        else:
            vel = _last_dims("foot_velocities_world_mps", foot_velocities_world_mps, (N_FEET, 3))
            rates = _rotate_many(rt, vel - s.v[..., None, :]) - np.cross(s.w[..., None, :], r_com)
        return Feet(vectors, rates)

    def foot_kinematics(self, x: np.ndarray, feet: Feet) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray]:
        """World foot-centre positions and velocities, and CoM-to-foot vectors in the world.

        Returns (..., 4, 3) each: positions m, velocities m/s, levers m.
        """
        s = unpack(x)
        return self._foot_kinematics(s, feet)

    def _foot_kinematics(self, s: State, feet: Feet) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray]:
        r_body = self.hips_from_com_m + np.asarray(feet.leg_vectors_m, dtype=float)
        lever = _rotate_many(s.r, r_body)
        pos = s.p[..., None, :] + lever
        rel = np.cross(s.w[..., None, :], r_body) + np.asarray(feet.leg_rates_mps, dtype=float)
        vel = s.v[..., None, :] + _rotate_many(s.r, rel)
        return pos, vel, lever

    # -- forces -------------------------------------------------------------------------------

    def ground_forces(self, x: np.ndarray, feet: Feet) -> np.ndarray:
        """(..., 4, 3) ground force on each foot in the world frame, N (zero in the air)."""
        s = unpack(x)
        pos, vel, _ = self._foot_kinematics(s, feet)
        return self._contact(pos, vel)

    def _contact(self, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        g = self.ground
        depth = g.ground_height_m - (pos[..., 2] - self.sole_depth_m)
        normal = g.stiffness_n_per_m * depth
        if self.options.ground_damping:
            normal = normal - g.damping_ns_per_m * vel[..., 2]
        # The ground pushes, never pulls: a foot lifting off faster than the spring relaxes
        # feels nothing rather than a sticky damper.
        normal = np.where(depth > 0.0, np.maximum(normal, 0.0), 0.0)
        vt = vel[..., :2]
        speed2 = np.einsum("...i,...i->...", vt, vt)
        mu = g.coulomb_friction + (g.static_friction - g.coulomb_friction) * np.exp(
            -speed2 / g.stribeck_velocity_mps**2)
        coeff = mu / np.sqrt(speed2 + g.regularisation_mps**2) + g.viscous_friction_s_per_m
        tangential = -(normal * coeff)[..., None] * vt
        return np.concatenate([tangential, normal[..., None]], -1)

    # -- dynamics -----------------------------------------------------------------------------

    def f(self, x: np.ndarray, u: np.ndarray, feet: Feet) -> np.ndarray:
        """(..., 18) time derivative of the state under EDF forces u.

        Args:
            x: (..., 18) state.
            u: (..., 4) EDF forces, N, order FR, FL, BR, BL (not clipped: the model is also
                evaluated at perturbed, possibly infeasible inputs).
            feet: leg vectors and rates (trunk frame), broadcastable to (..., 4, 3).
        """
        u = _last_dims("u", u, (INPUT_SIZE,))
        return self.f_wrench(x, u @ self._thrust_map.T, feet)

    def f_wrench(self, x: np.ndarray, wrench_body: np.ndarray, feet: Feet) -> np.ndarray:
        """(..., 18) time derivative under a body-frame wrench (Fx, Fy, Fz [N], Mx, My, Mz
        [N m]) about the CoM, (..., 6); ``f`` with the thruster geometry applied first."""
        s = unpack(x)
        wrench = _last_dims("wrench_body", wrench_body, (6,))
        force = _rotate(s.r, wrench[..., :3])
        moment = wrench[..., 3:]
        if self.options.ground:
            pos, vel, lever = self._foot_kinematics(s, feet)
            forces = self._contact(pos, vel)
            force = force + forces.sum(-2)
            moment_world = np.cross(lever, forces).sum(-2)
            moment = moment + _rotate(np.swapaxes(s.r, -1, -2), moment_world)
        acc = force / self.mass_kg
        acc = acc - np.array([0.0, 0.0, self.options.gravity_mps2])
        iw = s.w @ self.inertia.T
        w_dot = (moment - np.cross(s.w, iw)) @ self.inertia_inv.T
        r_dot = s.r @ hat(s.w)
        batch = acc.shape[:-1]
        return np.concatenate([np.broadcast_to(s.v, batch + (3,)),
                               np.broadcast_to(r_dot, batch + (3, 3)).reshape(batch + (9,)),
                               acc, np.broadcast_to(w_dot, batch + (3,))], -1)

    def step(self, x: np.ndarray, u: np.ndarray, feet: Feet, dt: float) -> np.ndarray:
        """(..., 18) state after one RK4 step of ``dt`` s with u and the feet held; R is
        projected back onto SO(3) afterwards."""
        require(is_finite_number(dt) and dt > 0, "dt", "a finite number > 0 (s)", dt)
        x_next = rk4_step(lambda y: self.f(y, u, feet), np.asarray(x, dtype=float), dt)
        return reorthonormalise(x_next)

    def step_wrench(self, x: np.ndarray, wrench_body: np.ndarray, feet: Feet,
                    dt: float) -> np.ndarray:
        """As ``step`` with a body-frame wrench about the CoM instead of EDF forces."""
        require(is_finite_number(dt) and dt > 0, "dt", "a finite number > 0 (s)", dt)
        x_next = rk4_step(lambda y: self.f_wrench(y, wrench_body, feet),
                          np.asarray(x, dtype=float), dt)
        return reorthonormalise(x_next)

    # -- conversions --------------------------------------------------------------------------

    def from_observation(
        self,
        trunk_position_m: np.ndarray,
        orientation: np.ndarray,
        linear_velocity_world_mps: np.ndarray,
        angular_velocity_body_radps: np.ndarray,
        foot_positions_world_m: np.ndarray | None = None,
        foot_velocities_world_mps: np.ndarray | None = None,
    ) -> tuple[np.ndarray, Feet | None]:
        """HROM state (and feet) from what the environment measures.

        Args:
            trunk_position_m: (..., 3) body-centre (trunk frame origin) position, world, m.
            orientation: (..., 4) quaternion (w, x, y, z) or (..., 3, 3) rotation body -> world.
            linear_velocity_world_mps: (..., 3) velocity of the body centre, world, m/s (what a
                MuJoCo free joint's qvel[:3] holds).
            angular_velocity_body_radps: (..., 3) angular velocity, body frame, rad/s.
            foot_positions_world_m: optional (..., 4, 3) foot-centre positions, world, m.
            foot_velocities_world_mps: optional (..., 4, 3) foot velocities, world, m/s.

        Returns:
            (x, feet): the (..., 18) state about the CoM, and the feet (None without positions).
        """
        o = np.asarray(orientation, dtype=float)
        if o.shape[-2:] == (3, 3):
            r = nearest_rotation(o)
        elif o.shape[-1:] == (4,):
            r = rotation_from_quaternion(o)
        else:
            raise ValueError(f"orientation must have shape (..., 4) (w, x, y, z) or "
                             f"(..., 3, 3), got shape {o.shape}")
        origin = _last_dims("trunk_position_m", trunk_position_m, (3,))
        v_origin = _last_dims("linear_velocity_world_mps", linear_velocity_world_mps, (3,))
        w = _last_dims("angular_velocity_body_radps", angular_velocity_body_radps, (3,))
        p = origin + _rotate(r, self.com_m)
        v = v_origin + _rotate(r, np.cross(w, self.com_m))
        x = pack(p, r, v, w)
        if foot_positions_world_m is None:
            return x, None
        return x, self.feet_from_world(x, foot_positions_world_m, foot_velocities_world_mps)

    def trunk_origin(self, x: np.ndarray) -> np.ndarray:
        """(..., 3) world position of the body centre (trunk frame origin), m."""
        s = unpack(x)
        return s.p - _rotate(s.r, self.com_m)

    def equilibrium_state(self, feet: Feet | None = None, yaw_rad: float = 0.0) -> np.ndarray:
        """(18,) level state at rest whose vertical spring forces carry the weight.

        Exact for the vertical force with feet straight below the hips and no thrust; the
        feet's lever about the CoM is not balanced, so it is a height, not a full equilibrium.
        """
        feet = self.standing_feet() if feet is None else feet
        r = rotation_from_euler(np.array([0.0, 0.0, yaw_rad]))
        x0 = pack(np.zeros(3), r, np.zeros(3), np.zeros(3))
        pos, _, _ = self.foot_kinematics(x0, feet)
        sole = pos[..., 2] - self.sole_depth_m  # relative to the CoM
        weight = self.mass_kg * self.options.gravity_mps2
        k = self.ground.stiffness_n_per_m
        # Each foot: k (h - (z + sole_i)) = F_i with all in contact: z = h - mean(sole) - W / 4k.
        z = self.ground.ground_height_m - float(np.mean(sole)) - weight / (N_FEET * k)
        return pack(np.array([0.0, 0.0, z]), r, np.zeros(3), np.zeros(3))


def reorthonormalise(x: np.ndarray) -> np.ndarray:
    """Copy of a (..., 18) state with its rotation block replaced by the nearest rotation."""
    x = np.array(x, dtype=float)
    r = x[..., ROT].reshape(x.shape[:-1] + (3, 3))
    x[..., ROT] = nearest_rotation(r).reshape(x.shape[:-1] + (9,))
    return x


def _rotate(r: np.ndarray, a: np.ndarray) -> np.ndarray:
    """R a for (..., 3, 3) R and (..., 3) vectors a, broadcasting the batch dimensions."""
    return (r * np.asarray(a, dtype=float)[..., None, :]).sum(-1)


def _rotate_many(r: np.ndarray, a: np.ndarray) -> np.ndarray:
    """R a_k for (..., 3, 3) R and (..., k, 3) vectors a (k per rotation, e.g. the feet)."""
    return (r[..., None, :, :] * np.asarray(a, dtype=float)[..., None, :]).sum(-1)
