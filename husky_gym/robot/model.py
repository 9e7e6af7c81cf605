"""Builds the Husky Carbon MuJoCo model and its scenes from ``RobotParams`` with MjSpec.

There is no hand-written MJCF: every number comes from ``husky_gym.robot.params`` and every name
from ``husky_gym.robot.names``. ``to_xml`` writes the same model as a self-contained MJCF.

Frames: world x is the walking direction (along the beam), z up. The trunk frame has x forward,
y left, z up; each hip frame sits at its hip joint with the trunk frame's axes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from husky_gym.robot import names
from husky_gym.robot.params import (
    GRAVITY_MPS2,
    FootParams,
    LegParams,
    RobotParams,
    SceneParams,
)

_LINK_RGBA = (0.15, 0.15, 0.17, 1.0)
_TRUNK_RGBA = (0.55, 0.56, 0.6, 1.0)
_EDF_RGBA = (0.8, 0.35, 0.1, 1.0)
_BEAM_RGBA = (0.62, 0.45, 0.28, 1.0)
_OFFSCREEN_SIZE = (1920, 1080)  # largest render width x height the model allows
# The thigh capsule starts this far below the hip, clear of the trunk box (MuJoCo ignores
# thigh-trunk contacts anyway: parent and child); shank-trunk contacts are real.
_THIGH_TOP_CLEARANCE_M = 0.03
_TRACK_CAMERA_OFFSET_M = (0.7, -1.9, 0.55)  # from the robot's centre of mass


def _scene_params(scene: SceneParams | str | None) -> SceneParams:
    if scene is None:
        return SceneParams()
    if isinstance(scene, str):
        return SceneParams(name=scene)
    if isinstance(scene, SceneParams):
        return scene
    raise TypeError(f"scene must be a SceneParams or a scene name, got {type(scene).__name__}")


def _quat_about_x(angle_rad: float) -> list[float]:
    return [math.cos(angle_rad / 2), math.sin(angle_rad / 2), 0.0, 0.0]


def _look_at_quat(offset: Sequence[float]) -> list[float]:
    """Orientation of a camera at ``offset`` from a target, looking at it with world z up."""
    forward = -np.asarray(offset, dtype=float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    # A MuJoCo camera looks along its -z axis with +y up.
    rot = np.column_stack([right, up, -forward])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.flatten())
    return quat.tolist()


def _add_world(spec: mujoco.MjSpec, robot: RobotParams, scene: SceneParams) -> None:
    # Small procedural textures: every robot of a batch holds its own model copy, and the
    # 512 / 256 px ones cost 1.97 MB per copy for a 480 x 480 image that differs by at most one
    # grey level (mean 0.05) from this 64 / 32 px pair (30 kB).
    spec.add_texture(
        name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.28, 0.32, 0.36], rgb2=[0.2, 0.23, 0.26], width=64, height=64,
    )
    spec.add_texture(
        name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.45, 0.6, 0.75], rgb2=[0.05, 0.05, 0.08], width=32, height=32,
    )
    grid = spec.add_material(name="grid", texrepeat=[8, 8], reflectance=0.1)
    grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    world = spec.worldbody
    world.add_light(name="sun", pos=[0, 0, 4], dir=[0.2, 0.3, -1], diffuse=[0.8, 0.8, 0.8],
                    type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, castshadow=True)
    friction = [robot.contact.friction, robot.contact.torsional_friction,
                robot.contact.rolling_friction]
    world.add_geom(name=names.GROUND_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE,
                   size=[0, 0, 0.05], material="grid", friction=friction)
    if scene.name == "beam":
        half = [scene.beam_length_m / 2, scene.beam_width_m / 2, scene.beam_height_m / 2]
        centre = [scene.beam_start_x_m + half[0], 0.0, half[2]]
        world.add_geom(name=names.BEAM_GEOM, type=mujoco.mjtGeom.mjGEOM_BOX, size=half,
                       pos=centre, rgba=list(_BEAM_RGBA), friction=friction)


def _add_foot(shank: mujoco.MjsBody, leg_name: str, leg: LegParams, foot: FootParams,
              friction: list[float]) -> None:
    at = [0.0, 0.0, -leg.shank_length_m]
    common = dict(pos=at, friction=friction, rgba=list(_LINK_RGBA), condim=3)
    if foot.kind == "point":
        shank.add_geom(name=names.foot_geom(leg_name), type=mujoco.mjtGeom.mjGEOM_SPHERE,
                       size=[foot.radius_m, 0, 0], mass=leg.foot_mass_kg, **common)
    else:
        length, thick = foot.cross_half_length_m, foot.cross_half_thickness_m
        # The shank is not vertical when standing; turn the cross so its sole is level then.
        _, hs, knee = leg.stance_joint_angles_rad
        level = [math.cos(-(hs + knee) / 2), 0.0, math.sin(-(hs + knee) / 2), 0.0]
        for suffix, size in zip(names.FOOT_GEOM_SUFFIXES,
                                ([length, thick, thick], [thick, length, thick])):
            shank.add_geom(name=names.foot_geom(leg_name) + suffix,
                           type=mujoco.mjtGeom.mjGEOM_BOX, size=size, quat=level,
                           mass=leg.foot_mass_kg / 2, **common)
    shank.add_site(name=names.foot_site(leg_name), pos=at, size=[0.005, 0, 0])


def _add_leg(spec: mujoco.MjSpec, trunk: mujoco.MjsBody, leg_name: str,
             hip: Sequence[float], robot: RobotParams) -> None:
    leg, servo = robot.leg, robot.servo
    friction = [robot.contact.friction, robot.contact.torsional_friction,
                robot.contact.rolling_friction]
    ranges = leg.joint_range_rad
    thigh = trunk.add_body(name=names.thigh_body(leg_name), pos=list(hip))
    # Two hinges in one body compose as Rx(hf) @ Ry(hs): HF first, then HS about the rotated y.
    axes = {"hf": [1, 0, 0], "hs": [0, 1, 0], "knee": [0, 1, 0]}
    for kind in ("hf", "hs"):
        thigh.add_joint(name=names.joint(leg_name, kind), axis=axes[kind], range=ranges[
            names.JOINT_KINDS.index(kind)], limited=True)
    thigh.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[leg.link_radius_m, 0, 0],
                   fromto=[0, 0, -_THIGH_TOP_CLEARANCE_M, 0, 0, -leg.thigh_length_m],
                   mass=leg.thigh_mass_kg, rgba=list(_LINK_RGBA), friction=friction)
    shank = thigh.add_body(name=names.shank_body(leg_name), pos=[0, 0, -leg.thigh_length_m])
    shank.add_joint(name=names.joint(leg_name, "knee"), axis=axes["knee"], range=ranges[2],
                    limited=True)
    shank.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[leg.link_radius_m, 0, 0],
                   fromto=[0, 0, 0, 0, 0, -leg.shank_length_m + leg.link_radius_m],
                   mass=leg.shank_mass_kg, rgba=list(_LINK_RGBA), friction=friction)
    _add_foot(shank, leg_name, leg, robot.foot, friction)
    for kind in names.JOINT_KINDS:
        j = spec.joint(names.joint(leg_name, kind))
        j.armature = servo.armature_kgm2
        j.damping = [servo.joint_damping_nms_per_rad, 0.0, 0.0]  # linear term only
        act = spec.add_actuator(name=names.servo(leg_name, kind),
                                target=names.joint(leg_name, kind),
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=servo.kp_nm_per_rad, kv=servo.kv_nms_per_rad)
        act.ctrllimited = True
        act.ctrlrange = list(ranges[names.JOINT_KINDS.index(kind)])
        act.forcelimited = True
        act.forcerange = [-servo.torque_limit_nm, servo.torque_limit_nm]


def _add_propulsion_unit(spec: mujoco.MjSpec, trunk: mujoco.MjsBody,
                         robot: RobotParams) -> None:
    th = robot.thruster
    unit = trunk.add_body(name=names.PROPULSION_BODY, pos=[0, 0, th.unit_z_m])
    unit.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(th.unit_half_size_m),
                  mass=th.unit_mass_kg, rgba=list(_TRUNK_RGBA))
    # Drawn mast between trunk and unit; massless, no collisions.
    unit.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.015, 0, 0],
                  fromto=[0, 0, 0, 0, 0, -th.unit_z_m], rgba=list(_LINK_RGBA), contype=0,
                  conaffinity=0, group=1, density=0)
    for leg_name, pos, axis, drag in zip(names.LEGS, th.positions_m(), th.axes(),
                                         th.drag_torques_m()):
        local = [pos[0], pos[1], pos[2] - th.unit_z_m]
        tilt = math.atan2(axis[1], axis[2])
        quat = _quat_about_x(-tilt)
        unit.add_site(name=names.thruster_site(leg_name), pos=local, quat=quat,
                      size=[0.01, 0, 0])
        # The duct is drawn only; its mass is part of unit_mass_kg.
        unit.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.045, 0.035, 0],
                      pos=local, quat=quat, rgba=list(_EDF_RGBA), contype=0,
                      conaffinity=0, group=1, density=0)
        act = spec.add_actuator(name=names.thruster(leg_name),
                                target=names.thruster_site(leg_name),
                                trntype=mujoco.mjtTrn.mjTRN_SITE)
        # Force along the site's z axis (the thrust axis) and the rotor's drag torque about it.
        act.gear = [0, 0, 1, 0, 0, drag]
        act.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT  # first-order spool-up lag
        act.dynprm = [th.time_constant_s] + [0.0] * 9
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm = [1.0] + [0.0] * 9
        act.biastype = mujoco.mjtBias.mjBIAS_NONE
        act.ctrllimited = True
        act.ctrlrange = [0.0, th.max_thrust_n]  # one direction only


def _add_robot(spec: mujoco.MjSpec, robot: RobotParams, scene: SceneParams) -> None:
    trunk_p = robot.trunk
    trunk = spec.worldbody.add_body(name=names.TRUNK_BODY,
                                    pos=[0, 0, scene.support_height_m + robot.stance_height_m])
    trunk.add_freejoint(name=names.ROOT_JOINT)
    trunk.explicitinertial = True
    trunk.mass = trunk_p.mass_kg
    trunk.ipos = list(trunk_p.com_offset_m)
    trunk.inertia = list(trunk_p.inertia_kgm2)
    trunk.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(trunk_p.half_size_m),
                   pos=[0, 0, trunk_p.box_centre_z_m], rgba=list(_TRUNK_RGBA),
                   friction=[robot.contact.friction, robot.contact.torsional_friction,
                             robot.contact.rolling_friction])
    trunk.add_site(name=names.IMU_SITE, pos=[0, 0, 0], size=[0.01, 0, 0])
    trunk.add_camera(name=names.TRACKING_CAMERA, mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
                     pos=list(_TRACK_CAMERA_OFFSET_M),
                     quat=_look_at_quat(_TRACK_CAMERA_OFFSET_M), fovy=45)
    # Actuator order follows insertion: 12 servos (leg order, HF HS knee) then 4 thrusters.
    for leg_name, hip in zip(names.LEGS, robot.hip_positions_m()):
        _add_leg(spec, trunk, leg_name, hip, robot)
    _add_propulsion_unit(spec, trunk, robot)
    site = mujoco.mjtObj.mjOBJ_SITE
    for sensor_name, sensor_type in (
        (names.SENSOR_ORIENTATION, mujoco.mjtSensor.mjSENS_FRAMEQUAT),
        (names.SENSOR_GYRO, mujoco.mjtSensor.mjSENS_GYRO),
        (names.SENSOR_ACCELEROMETER, mujoco.mjtSensor.mjSENS_ACCELEROMETER),
        (names.SENSOR_VELOCIMETER, mujoco.mjtSensor.mjSENS_VELOCIMETER),
    ):
        spec.add_sensor(name=sensor_name, type=sensor_type, objtype=site, objname=names.IMU_SITE)
    # What HuskySimBatch.read() gathers per step, computed by MuJoCo in the forward pass of each
    # step (the values the adapter's getters compute from that pass's kinematics afterwards),
    # laid out as one block: foot positions, foot velocities (world frame), CoM position and
    # velocity. Sensors read the state; they do not change the physics.
    sensor = mujoco.mjtSensor
    for leg in names.LEGS:
        spec.add_sensor(name=names.foot_position_sensor(leg), type=sensor.mjSENS_FRAMEPOS,
                        objtype=site, objname=names.foot_site(leg))
    for leg in names.LEGS:
        spec.add_sensor(name=names.foot_velocity_sensor(leg), type=sensor.mjSENS_FRAMELINVEL,
                        objtype=site, objname=names.foot_site(leg))
    body = mujoco.mjtObj.mjOBJ_BODY
    spec.add_sensor(name=names.SENSOR_COM_POSITION, type=sensor.mjSENS_SUBTREECOM,
                    objtype=body, objname=names.TRUNK_BODY)
    spec.add_sensor(name=names.SENSOR_COM_VELOCITY, type=sensor.mjSENS_SUBTREELINVEL,
                    objtype=body, objname=names.TRUNK_BODY)
    _add_contact_sensors(spec, robot)


# Contact sensor data fields (mjtConDataField bits), as HuskySimBatch.read() unpacks each slot:
# found (the number of matching contacts, also beyond the slots), force in the contact frame
# (normal, tangent 1, tangent 2), the frame's normal and first tangent, world frame. The
# sensor turns each contact's frame and force to point from the named geom or body outwards.
CONTACT_DATA = ("found", "force", "normal", "tangent")
CONTACT_SLOT_SIZE = 10
_CONTACT_DATA_BITS = 1 | 2 | 32 | 64
# Slots per foot geom: the most contacts MuJoCo makes between it and the scene's two geoms
# (sphere: one per geom; box: four against the plane, eight against the beam's box).
FOOT_CONTACT_SLOTS = {"point": 4, "cross": 12}


def _add_contact_sensors(spec: mujoco.MjSpec, robot: RobotParams) -> None:
    """One contact sensor per foot geom against the scene (every world-body geom), in leg
    order, and one each for the trunk and the propulsion unit (found only)."""
    geom, body = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_BODY
    slots = FOOT_CONTACT_SLOTS[robot.foot.kind]
    for leg in names.LEGS:
        for suffix in names.FOOT_GEOM_SUFFIXES[:1 if robot.foot.kind == "point" else 2]:
            foot = names.foot_geom(leg) + suffix
            s = spec.add_sensor(name=names.foot_contact_sensor(foot),
                                type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=geom,
                                objname=foot, reftype=body, refname="world")
            s.intprm[:3] = [_CONTACT_DATA_BITS, 0, slots]  # data, reduce: none, slots
    for name, part in ((names.SENSOR_TRUNK_CONTACT, names.TRUNK_BODY),
                       (names.SENSOR_PROPULSION_CONTACT, names.PROPULSION_BODY)):
        s = spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=body,
                            objname=part, reftype=body, refname="world")
        s.intprm[:3] = [1, 0, 1]  # found only


def standing_qpos(robot: RobotParams, scene: SceneParams) -> np.ndarray:
    """Free-joint pose and joint angles of the standing keyframe: feet under the hips."""
    z = scene.support_height_m + robot.stance_height_m
    joints = np.tile(robot.leg.stance_joint_angles_rad, len(names.LEGS))
    return np.concatenate([[0.0, 0.0, z, 1.0, 0.0, 0.0, 0.0], joints])


def build_spec(robot: RobotParams | None = None,
               scene: SceneParams | str | None = None) -> mujoco.MjSpec:
    """The robot in a scene ("flat" or "beam", or a SceneParams), as an uncompiled MjSpec."""
    robot = RobotParams() if robot is None else robot
    scene = _scene_params(scene)
    spec = mujoco.MjSpec()
    spec.modelname = f"husky_carbon_{scene.name}"
    spec.compiler.degree = False
    spec.option.timestep = robot.sim.timestep_s
    spec.option.gravity = [0.0, 0.0, -GRAVITY_MPS2]
    spec.option.integrator = getattr(mujoco.mjtIntegrator,
                                     f"mjINT_{robot.sim.integrator.upper()}")
    # Elliptic cones make |F_t| <= mu F_n exact, which the friction-cone metrics rely on.
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.visual.global_.offwidth, spec.visual.global_.offheight = _OFFSCREEN_SIZE
    _add_world(spec, robot, scene)
    _add_robot(spec, robot, scene)
    qpos = standing_qpos(robot, scene)
    ctrl = np.concatenate([qpos[7:], np.zeros(len(names.THRUSTERS))])
    spec.add_key(name=names.STAND_KEYFRAME, qpos=qpos.tolist(), ctrl=ctrl.tolist())
    return spec


def build_model(robot: RobotParams | None = None,
                scene: SceneParams | str | None = None) -> mujoco.MjModel:
    """Compiled model of the robot in a scene."""
    return build_spec(robot, scene).compile()


def to_xml(robot: RobotParams | None = None, scene: SceneParams | str | None = None) -> str:
    """The model as a self-contained MJCF string that plain MuJoCo loads."""
    spec = build_spec(robot, scene)
    spec.compile()
    return spec.to_xml()
