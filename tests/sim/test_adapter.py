"""HuskySim: named reads and writes of MjData."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from husky_gym.robot import names
from husky_gym.robot.model import build_model
from husky_gym.robot.params import FootParams, RobotParams, SceneParams
from husky_gym.sim import HuskySim, quat_to_rpy
from husky_gym.sim.adapter import rpy_rows


@pytest.fixture()
def sim() -> HuskySim:
    s = HuskySim(build_model(RobotParams(), "flat"))
    s.reset()
    return s


@pytest.mark.parametrize("rpy", [(0.3, -0.2, 1.0), (-1.2, 0.4, -2.5), (0.0, 0.0, 0.0)])
def test_quat_to_rpy_inverts_zyx_euler_angles(rpy) -> None:
    roll, pitch, yaw = rpy
    x, y, z, w = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()
    np.testing.assert_allclose(quat_to_rpy(np.array([w, x, y, z])), rpy, atol=1e-12)


def _scalar_rpy(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """The angles as Python floats and libm compute them, one quaternion at a time."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def test_rpy_rows_are_the_scalar_formula_to_the_bit() -> None:
    rng = np.random.default_rng(3)
    quat = rng.normal(size=(5000, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    half = math.sqrt(0.5)
    special = [[1.0, 0.0, 0.0, 0.0], [half, 0.0, half, 0.0], [half, 0.0, -half, 0.0],
               [-0.0, 0.0, -0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [math.nan, 0.0, 0.0, 0.0],
               [half, 0.0, half, 1e-17]]  # gimbal lock, signed zeros, a clamped asin
    quat = np.vstack([quat, special, quat * (1.0 + 1e-7)])
    expected = np.array([_scalar_rpy(*q) for q in quat.tolist()])
    assert rpy_rows(quat).tobytes() == expected.tobytes()
    assert quat_to_rpy(quat[7]).tobytes() == expected[7].tobytes()


def test_joint_arrays_follow_the_name_order(sim: HuskySim) -> None:
    q = np.arange(12) * 0.01
    sim.set_joint_state(q)
    for i, joint in enumerate(names.JOINTS):
        assert sim.data.joint(joint).qpos[0] == pytest.approx(q[i])
    np.testing.assert_allclose(sim.joint_positions(), q)
    sim.set_joint_targets(q)
    for i, servo in enumerate(names.SERVOS):
        assert sim.data.actuator(servo).ctrl[0] == pytest.approx(q[i])


def test_thrust_commands_are_clipped_to_one_direction(sim: HuskySim) -> None:
    sim.set_thrust(np.array([-5.0, 5.0, 50.0, 0.0]))
    np.testing.assert_allclose(sim.thrust_command(), [0.0, 5.0, 20.0, 0.0])
    for i, name in enumerate(names.THRUSTERS):
        assert sim.data.actuator(name).ctrl[0] == sim.thrust_command()[i]


def test_roll_of_a_tilted_trunk(sim: HuskySim) -> None:
    angle = 0.1
    sim.data.qpos[3:7] = [math.cos(angle / 2), math.sin(angle / 2), 0, 0]
    sim.forward()
    assert sim.trunk_rpy()[0] == pytest.approx(angle)
    np.testing.assert_allclose(sim.gravity_body(), [0, -math.sin(angle), -math.cos(angle)],
                               atol=1e-12)
    np.testing.assert_allclose(sim.sensor(names.SENSOR_ORIENTATION), sim.trunk_quat())


def test_foot_forces_and_slip_while_standing(sim: HuskySim) -> None:
    sim.step(500)
    normal, tangential = sim.foot_contact_forces()
    assert np.all(normal > 5.0)
    assert np.all(tangential < RobotParams().contact.friction * normal)
    assert np.linalg.norm(sim.foot_velocities_world(), axis=1).max() < 0.01
    sim.data.qpos[2] += 0.2  # lifted: no contact, no force
    sim.forward()
    normal, tangential = sim.foot_contact_forces()
    assert normal.sum() == 0.0 and tangential.sum() == 0.0


def test_non_finite_state_is_detected(sim: HuskySim) -> None:
    assert sim.state_is_finite()
    sim.data.qvel[0] = np.nan
    assert not sim.state_is_finite()
    sim.reset()
    assert sim.state_is_finite()


def test_unknown_names_fail_clearly() -> None:
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><option cone='elliptic'/><worldbody><body><freejoint/>"
        "<geom size='0.1'/></body></worldbody></mujoco>")
    with pytest.raises(KeyError, match="trunk"):
        HuskySim(model)


@pytest.mark.parametrize("width", [0.06, 0.14])
def test_set_beam_width_equals_a_model_built_with_that_width(width: float) -> None:
    sim = HuskySim(build_model(RobotParams(), SceneParams(name="beam")))
    sim.set_beam_width(width)
    built = HuskySim(build_model(RobotParams(), SceneParams(name="beam", beam_width_m=width)))
    g = sim._beam_id
    assert sim.beam_width() == pytest.approx(width)
    for field in ("geom_size", "geom_rbound", "geom_aabb"):
        np.testing.assert_allclose(getattr(sim.model, field)[g], getattr(built.model, field)[g],
                                   rtol=1e-12, atol=1e-12)
    flat = HuskySim(build_model(RobotParams(), SceneParams(name="flat")))
    with pytest.raises(ValueError, match="beam"):
        flat.set_beam_width(0.1)


@pytest.mark.parametrize("feet,scene", [("point", "flat"), ("cross", "beam")])
def test_frame_readings_are_the_rotation_and_mujocos_velocities(feet: str, scene: str) -> None:
    """Gravity and linear velocity in the body frame are the trunk rotation's transpose applied
    to the world vectors, and the foot velocities are MuJoCo's site velocities, to the bit,
    while random targets and pushes throw the robot about."""
    sim = HuskySim(build_model(RobotParams(foot=FootParams(kind=feet)), SceneParams(name=scene)))
    sim.reset()
    rng = np.random.default_rng(6)
    vel = np.empty(6)
    for k in range(300):
        sim.set_joint_targets(sim.joint_positions() + rng.normal(0, 0.3, 12))
        sim.set_thrust(rng.uniform(0, 12, 4))
        if k % 150 == 100:
            sim.data.qvel[:6] += rng.normal(0, 2.0, 6)
        sim.step(5)
        rotation = sim.trunk_rotation()
        assert np.array_equal(sim.gravity_body(), rotation.T @ np.array([0.0, 0.0, -1.0]))
        assert np.array_equal(sim.trunk_linvel_body(), rotation.T @ sim.trunk_linvel_world())
        feet_v = sim.foot_velocities_world()
        for i, site in enumerate(sim.ids.foot_sites):
            mujoco.mj_objectVelocity(sim.model, sim.data, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
            assert np.array_equal(feet_v[i], vel[3:])


def test_divergence_check_reads_warnings_and_non_finite_state() -> None:
    sim = HuskySim(build_model(RobotParams(), "flat"))
    sim.reset()
    assert sim.state_is_finite() and not sim.diverged()
    sim.data.qvel[:] = 1e12  # MuJoCo flags it (and resets) in the next step
    sim.step(1)
    assert sim.diverged()
    for field, value in (("qpos", np.inf), ("qvel", -np.inf), ("act", np.nan)):
        sim.reset()
        getattr(sim.data, field)[0] = value
        assert not sim.state_is_finite() and sim.diverged()
