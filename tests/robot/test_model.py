"""The compiled MuJoCo model against its one parameter source, and its physical behaviour."""

from __future__ import annotations

import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from husky_gym.control.roll_pid import RollPID, RollPIDGains
from husky_gym.dynamics.support import inverted_pendulum_roll
from husky_gym.robot import names
from husky_gym.robot.model import build_model, build_spec, to_xml
from husky_gym.robot.params import (
    FootParams,
    RobotParams,
    SceneParams,
    ThrusterParams,
)
from husky_gym.sim import HuskySim

PARAMS = RobotParams()


@pytest.fixture(scope="module", params=["flat", "beam"])
def scene_model(request: pytest.FixtureRequest) -> mujoco.MjModel:
    return build_model(PARAMS, request.param)


def test_mass_matches_parameter_source(scene_model: mujoco.MjModel) -> None:
    assert scene_model.body_mass.sum() == pytest.approx(PARAMS.total_mass_kg, abs=1e-9)
    trunk = scene_model.body(names.TRUNK_BODY)
    assert trunk.mass[0] == pytest.approx(PARAMS.trunk.mass_kg)
    np.testing.assert_allclose(trunk.inertia, PARAMS.trunk.inertia_kgm2)
    np.testing.assert_allclose(trunk.ipos, PARAMS.trunk.com_offset_m)


def test_model_copies_stay_small(scene_model: mujoco.MjModel) -> None:
    """Every robot of a batch holds its own model copy: the procedural textures (the largest
    arrays of the model) stay a few tens of kB, not the 1.97 MB the 512 / 256 px ones took."""
    assert scene_model.ntex == 2
    assert scene_model.tex_data.nbytes <= 64 * 1024


def test_geometry_and_ranges_match_parameter_source(scene_model: mujoco.MjModel) -> None:
    m = scene_model
    ranges = np.array(PARAMS.leg.joint_range_rad)
    for leg, hip in zip(names.LEGS, PARAMS.hip_positions_m()):
        np.testing.assert_allclose(m.body(names.thigh_body(leg)).pos, hip)
        np.testing.assert_allclose(m.body(names.shank_body(leg)).pos,
                                   [0, 0, -PARAMS.leg.thigh_length_m])
        np.testing.assert_allclose(m.site(names.foot_site(leg)).pos,
                                   [0, 0, -PARAMS.leg.shank_length_m])
        for i, kind in enumerate(names.JOINT_KINDS):
            np.testing.assert_allclose(m.joint(names.joint(leg, kind)).range, ranges[i])
            servo = m.actuator(names.servo(leg, kind))
            np.testing.assert_allclose(servo.forcerange, [-8.5, 8.5])
            assert servo.gainprm[0] == PARAMS.servo.kp_nm_per_rad
    for name in names.THRUSTERS:
        act = m.actuator(name)
        np.testing.assert_allclose(act.ctrlrange, [0.0, PARAMS.thruster.max_thrust_n])
        assert act.dynprm[0] == PARAMS.thruster.time_constant_s


def test_parameters_flow_into_the_model() -> None:
    robot = RobotParams(thruster=ThrusterParams(max_thrust_n=12.0, tilt_deg=20.0))
    m = build_model(robot, "flat")
    sim = HuskySim(m)
    sim.reset()
    np.testing.assert_allclose(sim.max_thrust_n, 12.0)
    axes = sim.thruster_axes_world()
    # FR (right) leans to -y, FL (left) to +y: outward by 20 deg.
    np.testing.assert_allclose(axes[0], [0, -math.sin(math.radians(20)),
                                         math.cos(math.radians(20))], atol=1e-9)
    np.testing.assert_allclose(axes[1], [0, math.sin(math.radians(20)),
                                         math.cos(math.radians(20))], atol=1e-9)


@pytest.mark.parametrize("foot", ["point", "cross"])
@pytest.mark.parametrize("scene", ["flat", "beam"])
def test_standing_keyframe_holds(scene: str, foot: str) -> None:
    sim = HuskySim(build_model(RobotParams(foot=FootParams(kind=foot)), scene))
    sim.reset()
    z0 = sim.trunk_position()[2]
    self_contacts = 0
    for _ in range(int(5.0 / sim.timestep)):
        sim.step()
        self_contacts = max(self_contacts, sim.self_contact_count())
    assert abs(sim.trunk_position()[2] - z0) < 0.01
    assert abs(sim.trunk_rpy()[0]) < math.radians(1)
    assert self_contacts == 0
    normal, _ = sim.foot_contact_forces()
    assert normal.sum() == pytest.approx(sim.total_mass_kg * 9.81, rel=0.02)


def test_leg_leg_and_leg_trunk_contacts_are_detected() -> None:
    sim = HuskySim(build_model(PARAMS, "flat"))
    sim.reset()
    sim.data.qpos[2] += 0.3  # in the air, so only self-contacts can happen
    q = sim.joint_positions().reshape(4, 3)
    q[0, 0], q[1, 0] = math.radians(30), math.radians(-30)  # front legs swing into each other
    sim.set_joint_state(q.ravel())
    sim.forward()
    assert sim.self_contact_count() > 0
    # A rear leg swung back with the knee folded fully reaches the trunk with its shank.
    sim.reset()
    sim.data.qpos[2] += 0.3
    q = sim.joint_positions().reshape(4, 3)
    q[2, 1], q[2, 2] = math.radians(80), math.radians(160)
    sim.set_joint_state(q.ravel())
    sim.forward()
    m, contacts = sim.model, sim.data.contact[:sim.data.ncon]
    pairs = {frozenset((m.body(m.geom_bodyid[c.geom1]).name, m.body(m.geom_bodyid[c.geom2]).name))
             for c in contacts}
    assert frozenset((names.TRUNK_BODY, names.shank_body("BR"))) in pairs
    assert sim.self_contact_count() > 0


def _floating_sim_without_gravity() -> HuskySim:
    m = build_model(PARAMS, "flat")
    m.opt.gravity[:] = 0.0
    sim = HuskySim(m)
    sim.reset()
    sim.data.qpos[2] = 2.0
    sim.forward()
    return sim


def test_one_thruster_accelerates_the_centre_of_mass_by_f_over_m() -> None:
    sim = _floating_sim_without_gravity()
    force = 10.0
    sim.set_thrust(np.array([force, 0, 0, 0]))
    tau = PARAMS.thruster.time_constant_s
    times, thrust = [], []
    while sim.time < 10 * tau:
        sim.step()
        times.append(sim.time)
        thrust.append(sim.thrust()[0])
    # Time constant: first crossing of 1 - 1/e of the step, linearly interpolated.
    thrust_a = np.array(thrust) / force
    k = int(np.argmax(thrust_a >= 1 - math.exp(-1)))
    t63 = np.interp(1 - math.exp(-1), thrust_a[k - 1:k + 1], times[k - 1:k + 1])
    assert t63 == pytest.approx(tau, rel=0.05)
    # Lag settled: CoM acceleration along the (rotating) thrust axis is F / m_total.
    v0 = sim.com_velocity()
    axis = sim.thruster_axes_world()[0]
    f_now = sim.thrust()[0]
    sim.step()
    accel = (sim.com_velocity() - v0) / sim.timestep
    assert f_now == pytest.approx(force, rel=1e-3)
    assert accel @ axis == pytest.approx(force / PARAMS.total_mass_kg, rel=0.01)
    assert np.linalg.norm(accel - (accel @ axis) * axis) < 0.01 * force / PARAMS.total_mass_kg


def _roll_inertia_and_thrust_torque(sim: HuskySim, thrust: np.ndarray) -> np.ndarray:
    """Angular acceleration the lever arms and the rigid robot's inertia about its CoM predict."""
    m, d = sim.model, sim.data
    com = sim.com_position()
    inertia = np.zeros((3, 3))
    for b in range(1, m.nbody):
        rot = d.ximat[b].reshape(3, 3)
        r = d.xipos[b] - com
        inertia += rot @ np.diag(m.body_inertia[b]) @ rot.T
        inertia += m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    torque = sum(np.cross(p - com, f * a) for p, a, f in
                 zip(sim.thruster_positions_world(), sim.thruster_axes_world(), thrust))
    return np.linalg.solve(inertia, torque)


def test_left_right_thrust_difference_gives_the_predicted_roll_acceleration() -> None:
    sim = _floating_sim_without_gravity()
    thrust = np.array([0.0, 10.0, 0.0, 10.0])  # left side only
    predicted = _roll_inertia_and_thrust_torque(sim, thrust)
    assert predicted[0] > 0  # left side up is positive roll
    sim.set_thrust(thrust)
    sim.set_thrust_state(thrust)  # spooled up from the start
    duration = 0.1  # the servos hold the legs rigid after a few ms
    sim.step(int(round(duration / sim.timestep)))
    measured = sim.trunk_angvel_body()[0] / duration
    assert measured == pytest.approx(predicted[0], rel=0.05)


def _push_on_beam(with_thrust: bool) -> tuple[bool, float]:
    """A 10 N lateral push for 0.1 s while standing on the beam; (fell off, max |roll|)."""
    sim = HuskySim(build_model(PARAMS, "beam"))
    sim.reset()
    control_dt = 0.01
    pid = RollPID(RollPIDGains(), PARAMS.thruster.max_thrust_n, control_dt)
    max_roll = 0.0
    for k in range(300):
        t = k * control_dt
        sim.apply_trunk_force(np.array([0.0, 10.0 if 0.5 <= t < 0.6 else 0.0, 0.0]))
        if with_thrust:
            e = inverted_pendulum_roll(sim.com_position(), sim.foot_positions_world().mean(0))
            sim.set_thrust(pid.command(e, sim.trunk_angvel_body()[0])[0])
        sim.step(int(round(control_dt / sim.timestep)))
        max_roll = max(max_roll, abs(sim.trunk_rpy()[0]))
    fell = sim.trunk_position()[2] < SceneParams().beam_height_m + 0.3
    return fell, max_roll


def test_a_push_survived_with_thrust_tips_the_robot_off_the_beam_without() -> None:
    fell_with, roll_with = _push_on_beam(with_thrust=True)
    fell_without, roll_without = _push_on_beam(with_thrust=False)
    assert not fell_with and roll_with < math.radians(10)
    assert fell_without and roll_without > math.radians(45)


def test_rgb_frame_renders_headless() -> None:
    from husky_gym.sim.render import FrameRenderer

    sim = HuskySim(build_model(PARAMS, "beam"))
    sim.reset()
    renderer = FrameRenderer(sim.model, width=160, height=120)
    frame = renderer.rgb(sim.data)
    depth = renderer.depth(sim.data)
    renderer.close()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # an image, not a blank buffer
    assert depth.shape == (120, 160) and np.isfinite(depth).all()


@pytest.mark.parametrize("scene", ["flat", "beam"])
def test_export_writes_mjcf_that_plain_mujoco_loads(tmp_path, scene: str) -> None:
    out = tmp_path / f"husky_{scene}.xml"
    subprocess.run([sys.executable, "-m", "husky_gym.robot", "--scene", scene, "--out",
                    str(out)], check=True, capture_output=True)
    loaded = mujoco.MjModel.from_xml_path(str(out))
    built = build_model(PARAMS, scene)
    assert (loaded.nq, loaded.nu, loaded.nbody) == (built.nq, built.nu, built.nbody)
    assert loaded.body_mass.sum() == pytest.approx(built.body_mass.sum())
    assert to_xml(PARAMS, scene) == out.read_text()


def test_beam_is_raised_and_has_the_configured_width() -> None:
    m = build_model(PARAMS, SceneParams(name="beam", beam_width_m=0.08))
    beam = m.geom(names.BEAM_GEOM)
    assert beam.size[1] * 2 == pytest.approx(0.08)
    assert beam.size[0] * 2 >= 20 * 0.2  # 20 s of walking at 0.2 m/s


@pytest.mark.parametrize(
    ("make", "parameter"),
    [
        (lambda: SceneParams(name="moon"), "scene"),
        (lambda: SceneParams(name="beam", beam_width_m=-0.1), "beam_width_m"),
        (lambda: SceneParams(name="beam", beam_width_m=0.0), "beam_width_m"),
        (lambda: ThrusterParams(max_thrust_n=-1.0), "thruster.max_thrust_n"),
        (lambda: FootParams(kind="wheel"), "foot.kind"),
        (lambda: build_model(PARAMS, "moon"), "scene"),
    ],
)
def test_bad_input_names_the_parameter(make, parameter: str) -> None:
    with pytest.raises(ValueError, match=parameter.replace(".", r"\.")):
        make()


def test_export_cli_rejects_bad_input() -> None:
    result = subprocess.run([sys.executable, "-m", "husky_gym.robot", "--scene", "beam",
                             "--beam-width", "-1", "--out", "/tmp/never.xml"],
                            capture_output=True, text=True)
    assert result.returncode != 0 and "beam_width_m" in result.stderr


_READ_SENSORS = (*(names.foot_position_sensor(leg) for leg in names.LEGS),
                 *(names.foot_velocity_sensor(leg) for leg in names.LEGS),
                 names.SENSOR_COM_POSITION, names.SENSOR_COM_VELOCITY,
                 *(names.foot_contact_sensor(names.foot_geom(leg) + suffix)
                   for leg in names.LEGS for suffix in names.FOOT_GEOM_SUFFIXES),
                 names.SENSOR_TRUNK_CONTACT, names.SENSOR_PROPULSION_CONTACT)


@pytest.mark.parametrize("foot", ["point", "cross"])
def test_read_sensors_do_not_change_the_physics(foot: str) -> None:
    """The model with and without the sensors HuskySimBatch.read() copies steps the same
    trajectory, to the bit, through contacts, thrust and a fall."""
    robot = RobotParams(foot=FootParams(kind=foot))
    with_sensors = build_model(robot, "beam")
    spec = build_spec(robot, "beam")
    for sensor in list(spec.sensors):
        if sensor.name in _READ_SENSORS:
            spec.delete(sensor)
    without = spec.compile()
    geoms_per_foot = 1 if foot == "point" else 2
    assert with_sensors.nsensor == without.nsensor + 12 + 4 * geoms_per_foot
    pairs = [(m, mujoco.MjData(m)) for m in (with_sensors, without)]
    for m, d in pairs:
        mujoco.mj_resetDataKeyframe(m, d, 0)
        mujoco.mj_forward(m, d)
    rng = np.random.default_rng(1)
    stand = with_sensors.key_ctrl[0][:12]
    spec_all = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    feet_touched = 0
    for t in range(500):
        ctrl = np.concatenate([stand + rng.uniform(-0.4, 0.4, 12),
                               rng.uniform(0.0, 15.0, 4) if t > 250 else np.zeros(4)])
        states = []
        for m, d in pairs:
            d.ctrl[:] = ctrl
            mujoco.mj_step(m, d)
            state = np.empty(mujoco.mj_stateSize(m, spec_all))
            mujoco.mj_getState(m, d, state, spec_all)
            states.append((state.tobytes(), d.efc_force[:d.nefc].tobytes(), d.ncon))
        assert states[0] == states[1], t
        feet_touched += pairs[0][1].ncon > 0
    assert feet_touched > 250  # contacts through most of the run
