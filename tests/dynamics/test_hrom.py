"""HROM: free fall, conservation, standing, closed-form rotation, batching and conversions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_gym.dynamics.hrom import (
    GRAVITY_MPS2,
    HROM,
    STATE_SIZE,
    Feet,
    GroundParams,
    HROMOptions,
    MassProperties,
    euler_from_rotation,
    euler_rates,
    hat,
    nearest_rotation,
    pack,
    rotation_from_euler,
    rotation_from_quaternion,
    unpack,
)
from husky_gym.robot.params import RobotParams

FREE = HROMOptions(ground=False)
SPACE = HROMOptions(ground=False, gravity_mps2=0.0)


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _run(model: HROM, x: np.ndarray, dt: float, steps: int, u: np.ndarray | None = None,
         feet: Feet | None = None) -> np.ndarray:
    u = np.zeros(4) if u is None else u
    feet = model.standing_feet() if feet is None else feet
    for _ in range(steps):
        x = model.step(x, u, feet, dt)
    return x


def test_free_fall_matches_g() -> None:
    model = HROM(options=FREE)
    r0 = rotation_from_euler(np.array([0.1, -0.2, 0.3]))
    p0 = np.array([0.2, -0.1, 1.5])
    x = pack(p0, r0, np.zeros(3), np.array([0.5, -1.0, 2.0]))  # tumbling does not matter
    dt, steps = 1e-3, 500
    x = _run(model, x, dt, steps)
    t = dt * steps
    s = unpack(x)
    assert abs(s.p[2] - (p0[2] - 0.5 * GRAVITY_MPS2 * t * t)) < 1e-9
    np.testing.assert_allclose(s.p[:2], p0[:2], atol=1e-12)
    np.testing.assert_allclose(s.v, [0.0, 0.0, -GRAVITY_MPS2 * t], atol=1e-9)


def test_tumbling_body_conserves_energy_and_angular_momentum() -> None:
    model = HROM(options=SPACE)
    inertia = model.inertia
    x = pack(np.zeros(3), rotation_from_euler(np.array([0.3, 0.2, -0.5])), np.zeros(3),
             np.array([2.0, -1.5, 3.0]))

    def invariants(state: np.ndarray) -> tuple[float, np.ndarray]:
        s = unpack(state)
        iw = inertia @ s.w
        return 0.5 * float(s.w @ iw), s.r @ iw

    e0, l0 = invariants(x)
    x = _run(model, x, 1e-3, 1000)
    e1, l1 = invariants(x)
    assert abs(e1 - e0) / e0 < 1e-6
    assert np.linalg.norm(l1 - l0) / np.linalg.norm(l0) < 1e-6
    # It really tumbles: the body rates have changed a lot.
    assert np.linalg.norm(unpack(x).w - np.array([2.0, -1.5, 3.0])) > 0.5


def test_torque_free_rotation_about_a_principal_axis() -> None:
    model = HROM(options=SPACE)
    # The composite inertia couples x and z only (left/right symmetry), so y is principal.
    assert model.inertia[0, 1] == 0.0 and model.inertia[1, 2] == 0.0
    r0 = rotation_from_euler(np.array([0.2, 0.1, 0.4]))
    rate = 2.5
    x = pack(np.array([0.0, 0.0, 1.0]), r0, np.zeros(3), np.array([0.0, rate, 0.0]))
    t = 1.0
    x = _run(model, x, 1e-3, 1000)
    s = unpack(x)
    np.testing.assert_allclose(s.r, r0 @ _rot_y(rate * t), atol=1e-9)
    np.testing.assert_allclose(s.w, [0.0, rate, 0.0], atol=1e-12)


def test_standing_at_equilibrium_height_carries_the_weight() -> None:
    model = HROM()
    feet = model.standing_feet()
    x = model.equilibrium_state(feet)
    weight = model.mass_kg * GRAVITY_MPS2
    total = model.ground_forces(x, feet).sum(axis=0)
    assert total[2] == pytest.approx(weight, rel=1e-2)
    np.testing.assert_allclose(total[:2], 0.0, atol=1e-12)
    np.testing.assert_allclose(model.f(x, np.zeros(4), feet)[12:15], 0.0, atol=1e-9)


def test_dropped_robot_settles_and_the_ground_carries_the_weight() -> None:
    model = HROM()
    feet = model.standing_feet()
    x = model.equilibrium_state(feet)
    x[2] += 0.005  # dropped from 5 mm above the equilibrium height
    x = _run(model, x, 1e-4, 3000)  # 0.3 s at the lab's step [HROM]
    s = unpack(x)
    assert np.linalg.norm(s.v) < 1e-3 and np.linalg.norm(s.w) < 1e-2
    total = model.ground_forces(x, feet).sum(axis=0)
    assert total[2] == pytest.approx(model.mass_kg * GRAVITY_MPS2, rel=1e-2)
    assert abs(euler_from_rotation(s.r)[1]) < 0.02  # the CoM offset only tips it slightly


def _random_states(rng: np.random.Generator, n: int, model: HROM) -> tuple[np.ndarray, Feet]:
    base = model.equilibrium_state()
    angles = rng.normal(0.0, 0.1, (n, 3))
    p = base[:3] + rng.normal(0.0, 0.01, (n, 3))
    x = pack(p, rotation_from_euler(angles), rng.normal(0.0, 0.2, (n, 3)),
             rng.normal(0.0, 1.0, (n, 3)))
    feet = Feet(model.standing_feet().leg_vectors_m + rng.normal(0.0, 0.02, (n, 4, 3)),
                rng.normal(0.0, 0.1, (n, 4, 3)))
    return x, feet


def test_batched_f_equals_looped_f() -> None:
    model = HROM()
    rng = np.random.default_rng(1)
    x, feet = _random_states(rng, 64, model)
    u = rng.uniform(0.0, 20.0, (64, 4))
    batched = model.f(x, u, feet)
    in_contact = model.ground_forces(x, feet)[..., 2] > 0
    assert in_contact.any() and not in_contact.all()  # a mix of stance and flight
    for i in range(64):
        one = model.f(x[i], u[i], Feet(feet.leg_vectors_m[i], feet.leg_rates_mps[i]))
        np.testing.assert_allclose(batched[i], one, rtol=1e-12, atol=1e-12)
    # Shared feet broadcast over the batch.
    shared = model.standing_feet()
    np.testing.assert_allclose(model.f(x, u, shared)[5], model.f(x[5], u[5], shared),
                               rtol=1e-12, atol=1e-12)
    step = model.step(x, u, feet, 1e-3)
    np.testing.assert_allclose(
        step[7], model.step(x[7], u[7], Feet(feet.leg_vectors_m[7], feet.leg_rates_mps[7]), 1e-3),
        rtol=1e-12, atol=1e-12)


def test_thrust_enters_through_the_allocation_geometry() -> None:
    model = HROM(options=SPACE)
    x = pack(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3))
    u = np.array([3.0, 7.0, 1.0, 5.0])
    xd = model.f(x, u, model.standing_feet())
    wrench = model.allocation.full_wrench(u)
    np.testing.assert_allclose(xd[12:15], wrench[:3] / model.mass_kg, atol=1e-12)
    np.testing.assert_allclose(model.inertia @ xd[15:18], wrench[3:], atol=1e-12)
    np.testing.assert_allclose(model.allocation.reference_m, model.com_m)
    # Hover: the weight split to balance the moment about the CoM keeps the robot still.
    hover = HROM(options=FREE)
    forces = hover.allocation.allocate([hover.mass_kg * GRAVITY_MPS2, 0.0, 0.0])
    np.testing.assert_allclose(hover.f(x, forces, hover.standing_feet())[12:], 0.0, atol=1e-9)


def test_friction_opposes_sliding_with_stribeck_coefficients() -> None:
    ground = GroundParams()
    model = HROM(ground=ground)
    feet = model.standing_feet()
    x = model.equilibrium_state(feet)
    x[12] = 0.2  # sliding forward at 0.2 m/s, far above the Stribeck velocity
    forces = model.ground_forces(x, feet)
    mu = ground.coulomb_friction + ground.viscous_friction_s_per_m * 0.2
    np.testing.assert_allclose(forces[:, 0], -mu * forces[:, 2], rtol=1e-4)
    np.testing.assert_allclose(forces[:, 1], 0.0, atol=1e-12)
    # Close to the Stribeck velocity the static coefficient shows.
    x[12] = 1e-3 * 0.3
    slow = model.ground_forces(x, feet)
    assert np.all(-slow[:, 0] > 0) and np.all(-slow[:, 0] < ground.static_friction * slow[:, 2])


def test_ground_switches() -> None:
    feet = HROM().standing_feet()
    x = HROM().equilibrium_state(feet)
    x[14] = -0.3  # pressing into the ground
    damped = HROM().ground_forces(x, feet)[:, 2]
    spring = HROM(options=HROMOptions(ground_damping=False)).ground_forces(x, feet)[:, 2]
    np.testing.assert_allclose(damped - spring, 0.3 * GroundParams().damping_ns_per_m)
    off = HROM(options=FREE)
    np.testing.assert_allclose(off.f(x, np.zeros(4), feet)[12:15], [0.0, 0.0, -GRAVITY_MPS2])
    # Lifted clear of the ground: no force, however fast the feet move.
    x[2] += 0.1
    np.testing.assert_allclose(HROM().ground_forces(x, feet), 0.0)


def test_from_observation_round_trip() -> None:
    model = HROM()
    rng = np.random.default_rng(2)
    angles = np.array([0.1, -0.05, 0.7])
    r = rotation_from_euler(angles)
    # The quaternion of R = Rz Ry Rx, MuJoCo order (w, x, y, z).
    cr, sr = math.cos(0.05), math.sin(0.05)
    cp, sp = math.cos(-0.025), math.sin(-0.025)
    cy, sy = math.cos(0.35), math.sin(0.35)
    quat = np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])
    np.testing.assert_allclose(rotation_from_quaternion(quat), r, atol=1e-12)
    origin = np.array([0.3, -0.2, 0.52])
    v_origin, w = rng.normal(size=3), rng.normal(size=3)
    feet_pos = origin + rng.normal(0.0, 0.3, (4, 3))
    feet_vel = rng.normal(0.0, 0.1, (4, 3))
    x, feet = model.from_observation(origin, quat, v_origin, w, feet_pos, feet_vel)
    x_r, _ = model.from_observation(origin, r, v_origin, w)
    np.testing.assert_allclose(x, x_r, atol=1e-12)
    assert x.shape == (STATE_SIZE,)
    np.testing.assert_allclose(model.trunk_origin(x), origin, atol=1e-12)
    s = unpack(x)
    np.testing.assert_allclose(s.p, origin + r @ model.com_m, atol=1e-12)
    np.testing.assert_allclose(s.v, v_origin + r @ np.cross(w, model.com_m), atol=1e-12)
    pos, vel, _ = model.foot_kinematics(x, feet)
    np.testing.assert_allclose(pos, feet_pos, atol=1e-12)
    np.testing.assert_allclose(vel, feet_vel, atol=1e-12)
    with pytest.raises(ValueError, match="orientation"):
        model.from_observation(origin, np.ones(5), v_origin, w)


def test_rotation_helpers() -> None:
    rng = np.random.default_rng(3)
    angles = rng.uniform(-1.0, 1.0, (10, 3))
    r = rotation_from_euler(angles)
    np.testing.assert_allclose(euler_from_rotation(r), angles, atol=1e-12)
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-12)
    noisy = r + rng.normal(0.0, 1e-3, r.shape)
    fixed = nearest_rotation(noisy)
    np.testing.assert_allclose(np.linalg.det(fixed), 1.0, atol=1e-12)
    assert np.abs(fixed - r).max() < 1e-2
    a, b = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(hat(a) @ b, np.cross(a, b), atol=1e-12)
    # Euler rates: differentiate angles along a small rotation step.
    w = rng.normal(size=3)
    dt = 1e-6
    r1 = r[0] @ rotation_from_euler(np.zeros(3))
    r2 = r1 @ (np.eye(3) + hat(w) * dt)
    numeric = (euler_from_rotation(nearest_rotation(r2)) - angles[0]) / dt
    np.testing.assert_allclose(euler_rates(angles[0], w), numeric, atol=1e-4)


def test_mass_properties_come_from_robot_params() -> None:
    robot = RobotParams()
    composite = MassProperties.from_robot(robot)
    assert composite.mass_kg == pytest.approx(robot.total_mass_kg)
    inertia = composite.inertia
    np.testing.assert_allclose(inertia, inertia.T)
    assert np.all(np.linalg.eigvalsh(inertia) > 0)
    assert np.all(np.diag(inertia) > np.array(robot.trunk.inertia_kgm2))
    trunk = MassProperties.from_robot(robot, "trunk")
    assert trunk.com_m == robot.trunk.com_offset_m
    np.testing.assert_allclose(trunk.inertia, np.diag(robot.trunk.inertia_kgm2))


def test_parameter_validation_names_the_parameter() -> None:
    with pytest.raises(ValueError, match="ground.stiffness_n_per_m"):
        GroundParams(stiffness_n_per_m=0.0)
    with pytest.raises(ValueError, match="ground.static_friction"):
        GroundParams(static_friction=-0.1)
    with pytest.raises(ValueError, match="options.mass_model"):
        HROMOptions(mass_model="legs")
    with pytest.raises(ValueError, match="options.gravity_mps2"):
        HROMOptions(gravity_mps2=-1.0)
    model = HROM()
    with pytest.raises(ValueError, match="x must have shape"):
        model.f(np.zeros(17), np.zeros(4), model.standing_feet())
    with pytest.raises(ValueError, match="u must have shape"):
        model.f(np.zeros(18), np.zeros(3), model.standing_feet())
    with pytest.raises(ValueError, match="dt"):
        model.step(model.equilibrium_state(), np.zeros(4), model.standing_feet(), 0.0)


def test_ground_defaults_are_the_hrom_file() -> None:
    g = GroundParams()
    assert (g.stiffness_n_per_m, g.static_friction, g.coulomb_friction,
            g.viscous_friction_s_per_m, g.stribeck_velocity_mps) == (8000.0, 0.6, 0.54, 0.85,
                                                                     1e-3)
    assert g.damping_ns_per_m == pytest.approx(2 * 1.5 * math.sqrt(8000))
