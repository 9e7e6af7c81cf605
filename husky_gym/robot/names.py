"""Names of the model's bodies, joints, actuators, sites and sensors: the one place they are spelt.

Everything that looks something up in the compiled model (the MjData adapter, tests, exports)
uses these names; ids are resolved once after load.
"""

from __future__ import annotations

LEGS: tuple[str, ...] = ("FR", "FL", "BR", "BL")  # the one leg order of the project
JOINT_KINDS: tuple[str, ...] = ("hf", "hs", "knee")  # hip frontal, hip sagittal, knee

TRUNK_BODY = "trunk"
PROPULSION_BODY = "propulsion_unit"
ROOT_JOINT = "root"
IMU_SITE = "imu"
TRACKING_CAMERA = "track"
GROUND_GEOM = "ground"
BEAM_GEOM = "beam"
STAND_KEYFRAME = "stand"


def thigh_body(leg: str) -> str:
    return f"{leg}_thigh"


def shank_body(leg: str) -> str:
    return f"{leg}_shank"


def joint(leg: str, kind: str) -> str:
    return f"{leg}_{kind}"


def servo(leg: str, kind: str) -> str:
    return f"{leg}_{kind}_servo"


def foot_geom(leg: str) -> str:
    return f"{leg}_foot"


def foot_site(leg: str) -> str:
    return f"{leg}_foot_site"


def thruster_site(leg: str) -> str:
    return f"{leg}_edf_site"


def thruster(leg: str) -> str:
    return f"{leg}_edf"


def foot_position_sensor(leg: str) -> str:
    return f"{leg}_foot_pos"


def foot_velocity_sensor(leg: str) -> str:
    return f"{leg}_foot_linvel"


def foot_contact_sensor(geom: str) -> str:
    """The contact sensor of one foot geom (point feet have one per leg, cross feet two)."""
    return f"{geom}_contact"


JOINTS: tuple[str, ...] = tuple(joint(leg, k) for leg in LEGS for k in JOINT_KINDS)
SERVOS: tuple[str, ...] = tuple(servo(leg, k) for leg in LEGS for k in JOINT_KINDS)
THRUSTERS: tuple[str, ...] = tuple(thruster(leg) for leg in LEGS)
FOOT_GEOMS: tuple[str, ...] = tuple(foot_geom(leg) for leg in LEGS)

SENSOR_ORIENTATION = "imu_quat"
SENSOR_GYRO = "imu_gyro"
SENSOR_ACCELEROMETER = "imu_accel"
SENSOR_VELOCIMETER = "imu_vel"
SENSOR_COM_POSITION = "com_pos"  # subtree centre of mass of the trunk (the whole robot)
SENSOR_COM_VELOCITY = "com_linvel"
# Contacts of the trunk and of the propulsion unit with the scene (a fall).
SENSOR_TRUNK_CONTACT = "trunk_contact"
SENSOR_PROPULSION_CONTACT = "propulsion_unit_contact"
# Suffixes of a leg's foot geoms: a point foot has the first only, a cross foot both bars.
FOOT_GEOM_SUFFIXES = ("", "_y")
