"""``HuskySim``: the only code that reads or writes MjData, always through names.

Ids and index arrays are resolved once at construction; per-step getters are vectorised numpy
reads, except where a handful of values makes plain Python cheaper (the contact scan). Frames:
"world" is MuJoCo's world frame, "body" the trunk frame (x forward, y left, z up). Leg-ordered
arrays follow ``names.LEGS`` (FR, FL, BR, BL); joint arrays are leg-major with HF, HS, knee
per leg.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

from husky_gym.compiled import kernel
from husky_gym.robot import names


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        raise KeyError(f"the model has no {obj.name.removeprefix('mjOBJ_').lower()} {name!r}")
    return i


def quat_to_rpy(quat: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad; ZYX convention, extrinsic XYZ) of a unit quaternion (w, x, y, z)."""
    return rpy_rows(np.asarray(quat, dtype=np.float64).reshape(1, 4))[0]


@kernel
def rpy_rows(quat):  # pragma: no cover - compiled
    """(n, 3) ``quat_to_rpy`` of each (w, x, y, z) row of quat (n, 4).

    Compiled, row by row (``husky_gym.compiled``): libm's atan2 and asin per value, so a batch
    gives each robot the bits it gets alone. The asin argument is clamped to [-1, 1] as
    ``max(-1.0, min(1.0, s))`` clamps it (NaN becomes 1.0).
    """
    n = quat.shape[0]
    rpy = np.empty((n, 3))
    for i in range(n):
        w, x, y, z = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        s = 2.0 * (w * y - z * x)
        s = s if s < 1.0 else 1.0
        s = s if s > -1.0 else -1.0
        rpy[i, 0] = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        rpy[i, 1] = math.asin(s)
        rpy[i, 2] = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return rpy


class SimIndices(NamedTuple):
    """Where the robot's parts sit in its model, looked up by name once.

    Attributes:
        root_qpos, root_dof: first qpos and dof address of the free root joint.
        joint_qpos, joint_dof: (12,) qpos and dof addresses of the leg joints (``names.JOINTS``).
        servos, thrusters: (12,) and (4,) actuator ids (``names.SERVOS``, ``names.THRUSTERS``).
        thruster_sites, foot_sites: (4,) site ids, legs FR, FL, BR, BL.
        bad_warnings: ids of the MuJoCo warnings that mean the state diverged.
    """

    root_qpos: int
    root_dof: int
    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    servos: np.ndarray
    thrusters: np.ndarray
    thruster_sites: np.ndarray
    foot_sites: np.ndarray
    bad_warnings: tuple[int, ...]


class ContactGeoms(NamedTuple):
    """The geoms the contact scan sorts contacts by (``HuskySim.contact_sums``).

    Attributes:
        foot_of_geom: (ngeom,) the leg (0..3) each geom is a foot of, -1 for none.
        robot_geom: (ngeom,) bool, the geom belongs to the robot (not the world body's scene).
        trunk_geom: (ngeom,) bool, the geom is on the trunk or the propulsion unit.
        leg_foot_geoms: per leg, its foot geoms in ``names.FOOT_GEOM_SUFFIXES`` order.
    """

    foot_of_geom: np.ndarray
    robot_geom: np.ndarray
    trunk_geom: np.ndarray
    leg_foot_geoms: tuple[tuple[int, ...], ...]


class HuskySim:
    """Named access to one Husky model and its data."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData | None = None) -> None:
        if model.opt.cone != mujoco.mjtCone.mjCONE_ELLIPTIC:
            raise ValueError("HuskySim reads contact forces of elliptic cones; the model has "
                             "another friction cone type")
        self.model = model
        self.data = mujoco.MjData(model) if data is None else data
        obj = mujoco.mjtObj
        self.trunk_id = _id(model, obj.mjOBJ_BODY, names.TRUNK_BODY)
        root = _id(model, obj.mjOBJ_JOINT, names.ROOT_JOINT)
        root_qpos = int(model.jnt_qposadr[root])
        root_dof = int(model.jnt_dofadr[root])
        joints = [_id(model, obj.mjOBJ_JOINT, n) for n in names.JOINTS]
        joint_qpos = np.array([model.jnt_qposadr[j] for j in joints])
        joint_dof = np.array([model.jnt_dofadr[j] for j in joints])
        servos = np.array([_id(model, obj.mjOBJ_ACTUATOR, n) for n in names.SERVOS])
        thrusters = np.array([_id(model, obj.mjOBJ_ACTUATOR, n) for n in names.THRUSTERS])
        thruster_sites = np.array(
            [_id(model, obj.mjOBJ_SITE, names.thruster_site(leg)) for leg in names.LEGS])
        foot_sites = np.array(
            [_id(model, obj.mjOBJ_SITE, names.foot_site(leg)) for leg in names.LEGS])
        self.imu_site = _id(model, obj.mjOBJ_SITE, names.IMU_SITE)
        # Which leg each geom is a foot of (-1 for none); cross feet have two geoms per leg.
        foot_of_geom = np.full(model.ngeom, -1, dtype=int)
        leg_geoms: list[tuple[int, ...]] = []
        for leg_index, leg in enumerate(names.LEGS):
            found = [mujoco.mj_name2id(model, obj.mjOBJ_GEOM, names.foot_geom(leg) + suffix)
                     for suffix in names.FOOT_GEOM_SUFFIXES]
            leg_geoms.append(tuple(g for g in found if g >= 0))
            foot_of_geom[list(leg_geoms[-1])] = leg_index
        leg_foot_geoms = tuple(leg_geoms)  # each leg's foot geoms, in suffix order
        robot_geom = model.geom_bodyid != 0  # world-body geoms are the scene
        body_ids = {self.trunk_id, _id(model, obj.mjOBJ_BODY, names.PROPULSION_BODY)}
        trunk_geom = np.isin(model.geom_bodyid, list(body_ids))
        # The contact scan runs every step over a handful of contacts: plain lists index faster
        # than numpy there.
        self._geom_foot_list = foot_of_geom.tolist()
        self._geom_robot_list = robot_geom.tolist()
        self._geom_trunk_list = trunk_geom.tolist()
        self._foot_site_list = foot_sites.tolist()
        self._foot_vel = np.empty((len(names.LEGS), 6))
        w = mujoco.mjtWarning
        bad_warnings = (int(w.mjWARN_BADQPOS), int(w.mjWARN_BADQVEL), int(w.mjWARN_BADQACC))
        self.ids = SimIndices(root_qpos, root_dof, joint_qpos, joint_dof, servos, thrusters,
                              thruster_sites, foot_sites, bad_warnings)
        """The model's addresses and ids this adapter reads and writes by, looked up once."""
        self.geoms = ContactGeoms(foot_of_geom, robot_geom, trunk_geom, leg_foot_geoms)
        """Which geoms are feet, robot and trunk: what the contact scan sorts contacts by."""
        self.max_thrust_n = model.actuator_ctrlrange[thrusters, 1].copy()
        self.joint_lower = model.jnt_range[joints, 0].copy()
        self.joint_upper = model.jnt_range[joints, 1].copy()
        self.total_mass_kg = float(model.body_subtreemass[self.trunk_id])
        self.keyframe_id = _id(model, obj.mjOBJ_KEY, names.STAND_KEYFRAME)
        self._beam_id = mujoco.mj_name2id(model, obj.mjOBJ_GEOM, names.BEAM_GEOM)  # -1: flat
        # False from mj_setConst (which leaves the kinematics of qpos0 in the data, not
        # matched by the sensors) until the next step or forward computes both again.
        self.sensors_current = True
        self._trunk_mass_scale: float | None = None  # the last one set (None: as compiled)
        # Nominal values that domain randomisation scales from.
        self._nominal = {
            "geom_friction": model.geom_friction[:, 0].copy(),
            "trunk_mass": float(model.body_mass[self.trunk_id]),
            "trunk_inertia": model.body_inertia[self.trunk_id].copy(),
            "thrust_gain": model.actuator_gainprm[thrusters, 0].copy(),
            "servo_kp": model.actuator_gainprm[servos, 0].copy(),
            "servo_bias": model.actuator_biasprm[servos, :3].copy(),
        }

    # -- time and stepping
    @property
    def servo_actuators(self) -> np.ndarray:
        """(12,) actuator ids of the servos, joint order (names.SERVOS)."""
        return self.ids.servos

    @property
    def thruster_actuators(self) -> np.ndarray:
        """(4,) actuator ids of the EDFs, order FR, FL, BR, BL."""
        return self.ids.thrusters

    @property
    def leg_foot_geoms(self) -> tuple:
        """Each leg's foot geom ids (FR, FL, BR, BL), in suffix order."""
        return self.geoms.leg_foot_geoms

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    def camera_names(self) -> tuple[str, ...]:
        return tuple(mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_CAMERA, i)
                     for i in range(self.model.ncam))

    def ensure_offscreen_size(self, width: int, height: int) -> None:
        """Grow the model's offscreen buffer to hold frames of ``width`` x ``height`` pixels
        (read when a renderer is created)."""
        vis = self.model.vis.global_
        vis.offwidth, vis.offheight = max(vis.offwidth, width), max(vis.offheight, height)

    def reset(self) -> None:
        """Back to the standing keyframe (pose, servo targets, zero thrust)."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.keyframe_id)
        mujoco.mj_forward(self.model, self.data)
        self.sensors_current = True

    def step(self, n: int = 1) -> None:
        mujoco.mj_step(self.model, self.data, nstep=n)
        self.sensors_current = True

    def forward(self) -> None:
        mujoco.mj_forward(self.model, self.data)
        self.sensors_current = True

    def diverged(self) -> bool:
        """True when the state is not finite or MuJoCo flagged an unstable step (it then resets
        the data itself, which would otherwise hide the blow-up)."""
        number = self.data.warning.number
        if any(number[k] for k in self.ids.bad_warnings):
            return True
        return not self.state_is_finite()

    def state_is_finite(self) -> bool:
        d = self.data
        return bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
                    and np.isfinite(d.act).all())

    # -- trunk
    def trunk_position(self) -> np.ndarray:
        """Trunk frame origin in the world, m."""
        return self.data.qpos[self.ids.root_qpos:self.ids.root_qpos + 3].copy()

    def trunk_quat(self) -> np.ndarray:
        """Trunk orientation (w, x, y, z), body to world."""
        return self.data.qpos[self.ids.root_qpos + 3:self.ids.root_qpos + 7].copy()

    def trunk_rotation(self) -> np.ndarray:
        """3x3 rotation, body to world."""
        return self.data.xmat[self.trunk_id].reshape(3, 3).copy()

    def trunk_rpy(self) -> np.ndarray:
        """Roll, pitch, yaw of the trunk, rad."""
        a = self.ids.root_qpos
        return quat_to_rpy(self.data.qpos[a + 3:a + 7])

    def trunk_linvel_world(self) -> np.ndarray:
        """Velocity of the trunk frame origin in the world frame, m/s."""
        return self.data.qvel[self.ids.root_dof:self.ids.root_dof + 3].copy()

    def trunk_linvel_body(self) -> np.ndarray:
        """Velocity of the trunk frame origin expressed in the trunk frame, m/s."""
        d, dof = self.data, self.ids.root_dof
        return d.xmat[self.trunk_id].reshape(3, 3).T @ d.qvel[dof:dof + 3]

    def trunk_angvel_body(self) -> np.ndarray:
        """Angular velocity in the trunk frame (what a gyro reads), rad/s."""
        return self.data.qvel[self.ids.root_dof + 3:self.ids.root_dof + 6].copy()

    def gravity_body(self) -> np.ndarray:
        """Unit gravity direction in the trunk frame."""
        # R^T (0, 0, -1) is minus R's last row; 0 - r keeps the zeros' sign as the product had.
        return 0.0 - self.data.xmat[self.trunk_id, 6:9]

    def com_position(self) -> np.ndarray:
        """The whole robot's centre of mass in the world, m."""
        return self.data.subtree_com[self.trunk_id].copy()

    def com_velocity(self) -> np.ndarray:
        """The whole robot's centre-of-mass velocity in the world, m/s."""
        mujoco.mj_subtreeVel(self.model, self.data)
        return self.data.subtree_linvel[self.trunk_id].copy()

    def sensor(self, name: str) -> np.ndarray:
        return self.data.sensor(name).data.copy()

    # -- joints
    def joint_positions(self) -> np.ndarray:
        """12 joint angles, rad, leg-major (FR hf hs knee, FL ...)."""
        return self.data.qpos[self.ids.joint_qpos].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self.ids.joint_dof].copy()

    def joint_targets(self) -> np.ndarray:
        return self.data.ctrl[self.ids.servos].copy()

    def set_joint_targets(self, q: np.ndarray) -> None:
        """Servo position targets, rad; MuJoCo clamps them to the joint ranges."""
        self.data.ctrl[self.ids.servos] = q

    def set_joint_state(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        self.data.qpos[self.ids.joint_qpos] = q
        self.data.qvel[self.ids.joint_dof] = 0.0 if qd is None else qd

    def servo_torques(self) -> np.ndarray:
        return self.data.actuator_force[self.ids.servos].copy()

    # -- thrusters
    def set_thrust(self, thrust_n: np.ndarray) -> None:
        """Commanded thrust per EDF (N, leg order), clipped to [0, max]; the lag acts on it."""
        # np.minimum/np.maximum: np.clip's result at a third of the call overhead.
        self.data.ctrl[self.ids.thrusters] = np.minimum(np.maximum(thrust_n, 0.0),
                                                     self.max_thrust_n)

    def thrust_command(self) -> np.ndarray:
        return self.data.ctrl[self.ids.thrusters].copy()

    def thrust(self) -> np.ndarray:
        """Thrust each EDF produces now (after the lag), N."""
        return self.data.actuator_force[self.ids.thrusters].copy()

    def set_thrust_state(self, thrust_n: np.ndarray) -> None:
        """Set the lagged thrust itself (as if spooled up), N."""
        adr = self.model.actuator_actadr[self.ids.thrusters]
        self.data.act[adr] = thrust_n

    def thruster_positions_world(self) -> np.ndarray:
        return self.data.site_xpos[self.ids.thruster_sites].copy()

    def thruster_axes_world(self) -> np.ndarray:
        """(4, 3) unit thrust directions in the world frame."""
        return self.data.site_xmat[self.ids.thruster_sites].reshape(-1, 3, 3)[:, :, 2].copy()

    # -- feet and contacts
    def foot_positions_world(self) -> np.ndarray:
        """(4, 3) foot centre points, m."""
        return self.data.site_xpos[self.ids.foot_sites].copy()

    def foot_velocities_world(self) -> np.ndarray:
        """(4, 3) foot centre velocities in the world frame, m/s."""
        m, d, vel, site_type = self.model, self.data, self._foot_vel, mujoco.mjtObj.mjOBJ_SITE
        for i, site in enumerate(self._foot_site_list):
            mujoco.mj_objectVelocity(m, d, site_type, site, vel[i], 0)
        return vel[:, 3:].copy()

    def foot_contact_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """Per foot (4,): total normal force and magnitude of total tangential force, N.

        Only contacts between a foot and the scene (ground, beam) count.
        """
        normal, tangential, _ = self.scan_contacts()
        return normal, tangential

    def trunk_touches_scene(self) -> bool:
        """True when the trunk or propulsion unit touches the ground or the beam (a fall)."""
        ncon = self.data.ncon
        if not ncon:
            return False
        geoms = self.data.contact.geom[:ncon]
        trunk = self.geoms.trunk_geom[geoms].any(axis=1)
        scene = ~self.geoms.robot_geom[geoms].all(axis=1)
        return bool((trunk & scene).any())

    def scan_contacts(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """One pass over the contacts: ``foot_contact_forces()`` and ``trunk_touches_scene()``.

        A plain loop: there are a handful of contacts, and numpy's per-call cost on arrays
        that small is several times the arithmetic. Sums run in contact order, as before.
        """
        normal, tangential, touches = self.contact_sums()
        return np.array(normal), np.array(tangential), touches

    def contact_sums(self) -> tuple[list[float], list[float], bool]:
        """``scan_contacts()`` as plain lists, for callers that stack many robots' sums.

        Each contact's force is taken as the foot receives it (MuJoCo's frame points from
        geom 0 to geom 1: with the foot as geom 1 its tangential part changes sign, as the
        model's contact sensors give it). Sums run per foot geom in contact order from 0.0,
        then over a leg's geoms in name order (``names.FOOT_GEOM_SUFFIXES``): the order
        ``HuskySimBatch.read()`` adds the sensors' slots in.
        """
        d = self.data
        ncon = d.ncon
        sums: dict[int, list[float]] = {}  # foot geom -> [normal, tx, ty, tz]
        touches = False
        if ncon:
            con = d.contact
            foot_of, robot, trunk = self._geom_foot_list, self._geom_robot_list, \
                self._geom_trunk_list
            efc = frames = None
            for i, ((g0, g1), adr) in enumerate(zip(con.geom[:ncon].tolist(),
                                                    con.efc_address[:ncon].tolist())):
                if robot[g0] and robot[g1]:
                    continue  # self-contact
                if trunk[g0] or trunk[g1]:
                    touches = True
                foot_geom = g0 if foot_of[g0] >= 0 else g1
                if foot_of[foot_geom] >= 0 and adr >= 0:
                    if efc is None:  # one conversion each, and only with a foot in contact
                        efc, frames = d.efc_force.tolist(), con.frame[:ncon].tolist()
                    # Elliptic cones: the contact's first efc rows are its force in the contact
                    # frame (normal, tangent 1, tangent 2); frame rows 2 and 3 are the tangents.
                    fn, f1, f2 = efc[adr:adr + 3]
                    _, _, _, a0, a1, a2, b0, b1, b2 = frames[i]
                    tx, ty, tz = f1 * a0 + f2 * b0, f1 * a1 + f2 * b1, f1 * a2 + f2 * b2
                    if foot_geom == g1:
                        tx, ty, tz = -tx, -ty, -tz
                    acc = sums.setdefault(foot_geom, [0.0, 0.0, 0.0, 0.0])
                    acc[0] += fn
                    acc[1] += tx
                    acc[2] += ty
                    acc[3] += tz
        normal, tangential = [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]
        for leg, geoms in enumerate(self.geoms.leg_foot_geoms):
            total = None
            for g in geoms:
                acc = sums.get(g, [0.0, 0.0, 0.0, 0.0])
                total = acc if total is None else [a + b for a, b in zip(total, acc)]
            normal[leg] = total[0]
            tangential[leg] = math.sqrt(total[1] * total[1] + total[2] * total[2]
                                        + total[3] * total[3])
        return normal, tangential, touches

    def self_contact_count(self) -> int:
        """Contacts between two parts of the robot (leg-leg, leg-trunk)."""
        ncon = self.data.ncon
        if not ncon:
            return 0
        return int(self.geoms.robot_geom[self.data.contact.geom[:ncon]].all(axis=1).sum())

    # -- model parameters (domain randomisation)
    def set_friction_scale(self, scale: float) -> None:
        """Sliding friction of every geom = nominal x scale (MuJoCo takes the pair's maximum)."""
        self.model.geom_friction[:, 0] = self._nominal["geom_friction"] * scale

    def set_trunk_mass_scale(self, scale: float) -> None:
        """Trunk mass and inertia = nominal x scale (the same scale again changes nothing and
        costs nothing)."""
        if scale == self._trunk_mass_scale:
            return
        self._trunk_mass_scale = scale
        self.model.body_mass[self.trunk_id] = self._nominal["trunk_mass"] * scale
        self.model.body_inertia[self.trunk_id] = self._nominal["trunk_inertia"] * scale
        mujoco.mj_setConst(self.model, self.data)
        self.sensors_current = False
        self.total_mass_kg = float(self.model.body_subtreemass[self.trunk_id])

    def set_beam_width(self, width_m: float) -> None:
        """Width of the beam, m (the box's y extent; its bounding sphere and box follow)."""
        if self._beam_id < 0:
            raise ValueError("set_beam_width needs the beam scene; this model has no beam")
        g = self._beam_id
        size = self.model.geom_size[g]
        size[1] = 0.5 * width_m
        self.model.geom_rbound[g] = float(np.linalg.norm(size))
        self.model.geom_aabb[g, 3:] = size

    def beam_width(self) -> float:
        """Current width of the beam, m."""
        if self._beam_id < 0:
            raise ValueError("this model has no beam")
        return float(2.0 * self.model.geom_size[self._beam_id, 1])

    def set_thrust_gain(self, gain: float) -> None:
        """Produced thrust = gain x commanded thrust (an EDF weaker or stronger than rated)."""
        self.model.actuator_gainprm[self.ids.thrusters, 0] = self._nominal["thrust_gain"] * gain

    def set_servo_gain_scale(self, scale: float) -> None:
        """Servo stiffness and damping = nominal x scale."""
        self.model.actuator_gainprm[self.ids.servos, 0] = self._nominal["servo_kp"] * scale
        self.model.actuator_biasprm[self.ids.servos, :3] = self._nominal["servo_bias"] * scale

    def set_thrust_time_constant(self, tau_s: float) -> None:
        """First-order lag of every EDF, s; 0 removes the lag (thrust follows in one step)."""
        self.model.actuator_dynprm[self.ids.thrusters, 0] = max(tau_s, 1e-9)

    def friction_coefficient(self) -> float:
        """Sliding friction of the feet against the scene (MuJoCo uses the pair's maximum)."""
        feet = self.geoms.foot_of_geom >= 0
        scene = ~self.geoms.robot_geom
        return float(max(self.model.geom_friction[feet, 0].max(),
                         self.model.geom_friction[scene, 0].max()))

    # -- disturbances
    def apply_trunk_force(self, force_world: np.ndarray) -> None:
        """External force at the trunk's centre of mass (N, world frame) until changed."""
        self.data.xfrc_applied[self.trunk_id, :3] = force_world

    def clear_external_forces(self) -> None:
        self.data.xfrc_applied[:] = 0.0
