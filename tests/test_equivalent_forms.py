"""The per-step code gives, to the bit, what plainer forms of the same computation give.

The batched allocation, forward map, cone metrics, gait blend weight and path placement against
the formulas as first written, row by row (the allocation's products in the orders it states,
and against numpy's on the BLAS kernels that add in those orders); the observation clip against
np.clip; the sim adapter's contact scan and readings against their numpy and MuJoCo forms. Also
the divergence check of the sim adapter.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
from fractions import Fraction

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import husky_gym  # noqa: F401  (registers the envs)
from husky_gym.control.roll_pid import support_lean
from husky_gym.dynamics.allocation import (
    DEFAULT_PRIORITY,
    DEFAULT_PRIORITY_YAW,
    ThrusterAllocation,
    _dot,
    _gemm_entry,
    _gemv_entry,
)
from husky_gym.dynamics.energy import servo_power
from husky_gym.dynamics.friction import ConeMetricParams, cone_metrics
from husky_gym.envs import signals
from husky_gym.envs.observation import ObservationLayout, observation_groups
from husky_gym.locomotion.gaits import gait
from husky_gym.locomotion.kinematics import LegKinematics
from husky_gym.locomotion.pipeline import LegPipeline, leg_kinematics
from husky_gym.robot.model import build_model
from husky_gym.robot.params import FootParams, RobotParams, SceneParams, ThrusterParams
from husky_gym.sim import HuskySim
from husky_gym.sim.adapter import rpy_rows

ROBOT = RobotParams()
DT = 0.01


def _same(a, b) -> bool:
    return np.asarray(a).dtype == np.asarray(b).dtype and np.array_equal(a, b)


def _bits(a, b) -> bool:
    """Same dtype, shape and bytes (so -0.0 is not 0.0)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


# -- allocation --------------------------------------------------------------------------------

def _enumerated(alloc: ThrusterAllocation, w: np.ndarray) -> np.ndarray:
    """The enumeration as first written: every pattern, residual inf outside the box."""
    p, weighted_b, equal_dir, equal_norm2, box_scale, gain, base0, base1, *_ = \
        alloc._tables(DEFAULT_PRIORITY_YAW if alloc.yaw else DEFAULT_PRIORITY)
    fmax = alloc.max_thrust_n
    big = float(np.abs(w).max())
    if big > 1e12:
        w = w * (1e12 / big)
    pw = p * w
    c = min(max(float(equal_dir @ pw) / equal_norm2, 0.0), fmax)
    lo, hi = -alloc._box_tol, fmax + alloc._box_tol
    cand = base0 + c * base1 + (gain @ pw).reshape(-1, 4)
    inside = (cand.min(axis=1) >= lo) & (cand.max(axis=1) <= hi)
    np.clip(cand, 0.0, fmax, out=cand)
    r = cand @ weighted_b.T - pw
    resid = np.sqrt(np.einsum("ij,ij->i", r, r))
    resid[~inside] = np.inf
    scale = float(np.sqrt(pw @ pw)) + box_scale
    ties = resid <= resid.min() + 1e-12 * max(scale, 1.0)
    d = cand - c
    spread = np.einsum("ij,ij->i", d, d)
    return cand[np.argmin(np.where(ties, spread, np.inf))]


def _fma(a: float, b: float, c: float) -> float:
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def _products(m: int, rng: np.random.Generator, rows: int = 300):
    """Random operands of the allocation's three products, a third of the values signed zeros:
    (a (rows, m), x (m,)) for the matrix-vector entries and the dot products, (c (rows, 4),
    b (m, 4)) for the matrix-matrix ones."""
    def with_zeros(v: np.ndarray) -> np.ndarray:
        zero = rng.random(v.shape) < 0.3
        v[zero] = np.where(rng.random(zero.sum()) < 0.5, 0.0, -0.0)
        return v

    a = rng.normal(size=(rows, m)) * 10.0 ** rng.integers(-3, 3, (rows, m))
    return (with_zeros(a), with_zeros(rng.normal(size=m) * 30.0),
            with_zeros(rng.uniform(0, 20, (rows, 4))), with_zeros(rng.normal(size=(m, 4))))


@pytest.mark.parametrize("m", [3, 4])
def test_allocation_products_round_in_their_stated_order(m: int) -> None:
    a, x, c, b = _products(m, np.random.default_rng(12))
    for i, row in enumerate(a.tolist()):
        t = [r * v for r, v in zip(row, x.tolist())]
        gemv = (_fma(row[2], x[2], _fma(row[0], x[0], _fma(row[1], x[1], 0.0))) if m == 3
                else 0.0 + ((t[0] + t[2]) + (t[1] + t[3])))
        assert _bits(_gemv_entry(a, i, x), gemv)
        dot = 0.0
        for v in t:
            dot += v
        assert _bits(_dot(a[i], x), dot)
        for j in range(m):
            gemm = 0.0
            for k in range(4):
                gemm = _fma(c[i, k], b[j, k], gemm)
            assert _bits(_gemm_entry(c, i, b, j), gemm)


def _openblas_core() -> str | None:
    """The kernel family numpy's bundled OpenBLAS picked for this CPU (None: not found)."""
    for path in glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs",
                                       "libscipy_openblas*")):
        try:
            corename = ctypes.CDLL(path).scipy_openblas_get_corename64_
        except (OSError, AttributeError):
            continue
        corename.restype = ctypes.c_char_p
        return corename().decode()
    return None


@pytest.mark.parametrize(("tilt", "yaw"), [(0.0, False), (20.0, False), (0.0, True)])
def test_batched_allocation_is_the_full_enumeration_row_by_row(tilt: float, yaw: bool) -> None:
    alloc = ThrusterAllocation.from_params(ThrusterParams(tilt_deg=tilt), yaw=yaw)
    if _openblas_core() != "Haswell":  # other kernels add the products in other orders
        pytest.skip("the enumeration written with numpy's products is the kernel's to the bit "
                    "on OpenBLAS's Haswell kernels")
    rng = np.random.default_rng(10)
    scale = [60.0, 8.0, 6.0, 2.0][:alloc.matrix.shape[0]]
    wrenches = rng.uniform(-1, 1, (600, len(scale))) * scale
    wrenches[:, 0] += 30.0
    wrenches[:200] *= 0.1  # mostly inside the box
    wrenches[200:260] = alloc.wrench(rng.uniform(0, alloc.max_thrust_n, (60, 4)))
    edges = np.array([[0.0, 0.0, 0.0, 0.0], [1e300, 1e299, 0.0, 0.0], [1e13, -5.0, 1.0, 0.0],
                      [-50, 0, 0, 0], [-0.0, -0.0, -0.0, -0.0]])
    wrenches[260:265] = edges[:, :len(scale)]
    batch = alloc.allocate(wrenches)
    for w, row in zip(wrenches, batch, strict=True):
        assert _bits(_enumerated(alloc, w), row)
    for w, row in zip(wrenches[::50], batch[::50], strict=True):
        assert _bits(alloc.allocate(w), row)  # a (3,) request is its row


def test_batched_forward_map_is_the_single_robot_product() -> None:
    alloc = ThrusterAllocation.from_params(ThrusterParams(tilt_deg=20.0))
    forces = np.random.default_rng(11).uniform(0, alloc.max_thrust_n, (300, 4))
    w, full = alloc.wrench(forces), alloc.full_wrench(forces)
    for k, f in enumerate(forces):
        # The former map of one robot: a vector-matrix product.
        assert _bits(w[k], f @ alloc.matrix.T) and _bits(full[k], f @ alloc.full_matrix.T)


# -- friction ----------------------------------------------------------------------------------

def _former_cone_metrics(normal, tangential, v, mu, params: ConeMetricParams):
    """The vectorised formulas as first written."""
    contact = normal >= params.min_normal_n
    u = np.where(contact, tangential / (mu * np.where(contact, normal, 1.0)), 0.0)
    slip = np.where(contact, np.hypot(v[..., 0], v[..., 1]), 0.0)
    ramp = (u - params.utilisation_margin) / (1.0 - params.utilisation_margin)
    cost = np.minimum(np.maximum(ramp, 0.0), 1.0) + np.minimum(
        slip / params.slip_speed_ref_mps, 1.0)
    violation = contact & ((u >= params.violation_utilisation)
                           | (slip >= params.violation_slip_mps))
    return contact, u, slip, cost, violation


def test_batched_cone_metrics_are_the_former_formulas() -> None:
    rng = np.random.default_rng(12)
    n = 200
    normal = rng.uniform(-1, 20, (n, 4)) * (rng.random((n, 4)) < 0.8)
    normal[:10] = 1.0  # on the contact threshold
    tangential = rng.uniform(0, 12, (n, 4))
    tangential[::7] = 0.0
    v = rng.normal(0, 0.05, (n, 4, 3))
    v[::5] = 0.0
    mu_robot, mu_foot = rng.uniform(0.3, 1.0, n), rng.uniform(0.3, 1.0, (n, 4))
    for params in (ConeMetricParams(), ConeMetricParams(utilisation_margin=0.0,
                                                        violation_utilisation=0.5)):
        for mu, former_mu in ((0.6, 0.6), (mu_robot, mu_robot[:, None]), (mu_foot, mu_foot)):
            got = cone_metrics(normal, tangential, v, mu, params)
            former = _former_cone_metrics(normal, tangential, v, former_mu, params)
            for a, b in zip(got, former, strict=True):
                assert _bits(a, b)


# -- leg pipeline ------------------------------------------------------------------------------

def _smoothstep(x: np.ndarray) -> np.ndarray:
    return x**3 * (10.0 - 15.0 * x + 6.0 * x * x)


def test_line_shift_is_the_blend_weight() -> None:
    """The targets' shift onto the centre line is the shift times the blend weight, added to
    the robots off the line, as first written in numpy."""
    scheduler = LegPipeline(gait("narrow_trot"), ROBOT, DT, 3.0).scheduler
    times = np.linspace(0.0, scheduler.duration_s + 0.1, 2001)
    targets, timing = scheduler.targets_at(times)
    piece = scheduler._locate(times)[0]
    plain = scheduler._polynomial(scheduler._pos, piece, scheduler._locate(times)[-1])
    off = scheduler._off_line(times, timing.done)
    assert off is not None and off.any() and not off.all()
    plain[off, :, 1] += scheduler._line_shift * scheduler._line_blend(times[off])[0]
    assert _bits(targets, plain)
    for k in (0, 700, 2000):  # a robot alone gets its row's bits
        assert _bits(scheduler.targets_at(float(times[k]))[0], targets[k])


def test_path_placement_matches_the_vectorised_update() -> None:
    """The batched update (one robot) against the update as first written in numpy."""
    pipeline = LegPipeline(gait("narrow_trot"), ROBOT, DT, 3.0)
    placement, table = pipeline.placement, gait("narrow_trot")
    pipeline.reset()
    ref_heading, offset, lift, was = None, np.zeros(4), np.zeros(4), np.ones(4, dtype=bool)
    rng = np.random.default_rng(4)
    for _ in range(350):
        lateral, heading = rng.normal(0, 0.02), rng.normal(0, 0.05)
        pipeline.step(None, lateral, heading)
        timing = pipeline.timing._replace(**{f: v[0] for f, v in pipeline.timing._asdict().items()})
        ref_heading = heading if ref_heading is None else ref_heading
        ref_heading += (heading - ref_heading) * placement._smoothing
        stance = np.asarray(timing.stance)
        lifted = was & ~stance
        lift[lifted] = offset[lifted]
        was = stance.copy()
        if not (timing.done or stance.all()):
            if timing.block < 0:
                progress = np.full(4, timing.s)
            else:
                since = (timing.phase - np.asarray(table.phase)) % 1.0
                progress = np.clip(since / (1.0 - table.duty), 0.0, 1.0)
            target = (-placement.gain * lateral
                      + placement.heading_gain * placement.landing_x * math.tan(ref_heading))
            swing = ~stance
            offset[swing] = lift[swing] + (target[swing] - lift[swing]) * _smoothstep(
                progress[swing])
        assert _same(placement.offset[0], offset)


# -- observation -------------------------------------------------------------------------------

@pytest.mark.parametrize("on_path", [False, True])
def test_observation_clip_is_np_clip(on_path: bool) -> None:
    layout = ObservationLayout(observation_groups(15, on_path))
    wide = np.random.default_rng(5).normal(0.0, 100.0, (3, layout.size))
    wide[1, ::7] = np.nan
    assert _bits(layout.clip(wide), np.clip(wide, layout.low, layout.high))


def _former_observation(m, previous_action, layout, noise, speed_command):
    """The observation as first written: the groups concatenated, noise added, clipped."""
    s = m.sim
    phase = 2.0 * np.pi * m.gait_phase
    parts = [s.gravity_body, s.trunk_rpy[:, :2], s.angvel_body, s.linvel_body,
             s.joint_positions, s.joint_velocities, np.sin(phase)[:, None],
             np.cos(phase)[:, None], m.cone.in_contact, m.thrust_fraction, previous_action]
    if "path" in layout.structure:
        parts.append(m.path)
    if "speed_command" in layout.structure:
        parts.append(speed_command[:, None])
    obs = np.concatenate(parts, axis=1, dtype=np.float64)
    if noise is not None:
        obs = obs + noise
    return np.minimum(np.maximum(obs, layout.low), layout.high)


@pytest.mark.parametrize("env_id", ["HuskyNarrowPathSpeed-v0", "HuskyWalk-v1",
                                    "HuskyNarrowPath-v1"])
def test_observation_is_the_groups_concatenated_and_clipped(env_id: str) -> None:
    env = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point")
    env.reset(seed=2)
    rng = np.random.default_rng(6)
    batch = env.unwrapped.batch
    for _ in range(30):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
        m, previous = batch.measured, batch.state.previous_action
        previous[1, 0] = -0.0  # a signed zero passes through
        noise = rng.normal(0.0, 30.0, (4, batch.layout.size))  # wide: the clip acts
        noise[2, ::5] = np.nan
        speed = batch.state.speed_command
        for n in (None, noise):
            assert _bits(signals.observation(m, previous, batch.layout, n, speed),
                         _former_observation(m, previous, batch.layout, n, speed))
    env.close()


# -- sim adapter -------------------------------------------------------------------------------

def _contacts_vectorised(sim: HuskySim):
    """foot_contact_forces and trunk_touches_scene with numpy: each contact's tangential force
    as the foot receives it (negated where the foot is the contact's second geom), summed per
    foot geom, then over a leg's geoms."""
    normal_g, tangential_g = np.zeros(sim.model.ngeom), np.zeros((sim.model.ngeom, 3))
    d = sim.data
    ncon = d.ncon
    touches = False
    if ncon:
        geoms = d.contact.geom[:ncon]
        second = sim._foot_of_geom[geoms[:, 0]] < 0
        foot_geom = np.where(second, geoms[:, 1], geoms[:, 0])
        scene = ~sim._robot_geom[geoms].all(axis=1)
        touches = bool((sim._trunk_geom[geoms].any(axis=1) & scene).any())
        keep = np.flatnonzero((sim._foot_of_geom[foot_geom] >= 0) & scene
                              & (d.contact.efc_address[:ncon] >= 0))
        if keep.size:
            adr = d.contact.efc_address[keep]
            f = d.efc_force[adr[:, None] + np.arange(3)]
            frame = d.contact.frame[keep].reshape(-1, 3, 3)
            t_world = f[:, 1:2] * frame[:, 1] + f[:, 2:3] * frame[:, 2]
            t_world[second[keep]] *= -1.0
            np.add.at(normal_g, foot_geom[keep], f[:, 0])
            np.add.at(tangential_g, foot_geom[keep], t_world)
    normal, tangential = np.zeros(4), np.zeros((4, 3))
    for leg, leg_geoms in enumerate(sim._leg_foot_geoms):
        normal[leg] = normal_g[leg_geoms[0]]
        tangential[leg] = tangential_g[leg_geoms[0]]
        for g in leg_geoms[1:]:
            normal[leg] += normal_g[g]
            tangential[leg] += tangential_g[g]
    return normal, np.linalg.norm(tangential, axis=1), touches


@pytest.mark.parametrize("feet,scene", [("point", "flat"), ("cross", "beam")])
def test_sim_readings_match_their_vectorised_forms(feet: str, scene: str) -> None:
    sim = HuskySim(build_model(RobotParams(foot=FootParams(kind=feet)), SceneParams(name=scene)))
    sim.reset()
    rng = np.random.default_rng(6)
    touched = False
    for k in range(600):
        sim.set_joint_targets(sim.joint_positions() + rng.normal(0, 0.3, 12))
        sim.set_thrust(rng.uniform(0, 12, 4))
        if k % 150 == 100:
            sim.data.qvel[:6] += rng.normal(0, 2.0, 6)  # knock it over now and then
        sim.step(5)
        normal, tangential, touches = sim.scan_contacts()
        ref = _contacts_vectorised(sim)
        assert _same(normal, ref[0]) and _same(tangential, ref[1]) and touches == ref[2]
        assert touches == sim.trunk_touches_scene()
        touched |= touches
        rotation = sim.trunk_rotation()
        assert np.array_equal(sim.gravity_body(), rotation.T @ np.array([0.0, 0.0, -1.0]))
        assert _same(sim.trunk_linvel_body(), rotation.T @ sim.trunk_linvel_world())
        vel = np.empty(6)
        for i, site in enumerate(sim._foot_sites):
            mujoco.mj_objectVelocity(sim.model, sim.data, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
            assert _same(sim.foot_velocities_world()[i], vel[3:])
    assert touched  # the scan saw trunk contacts too


def test_divergence_check_reads_warnings_and_non_finite_state() -> None:
    sim = HuskySim(build_model(ROBOT, "flat"))
    sim.reset()
    assert sim.state_is_finite() and not sim.diverged()
    sim.data.qvel[:] = 1e12  # MuJoCo flags it (and resets) in the next step
    sim.step(1)
    assert sim.diverged()
    for field, value in (("qpos", np.inf), ("qvel", -np.inf), ("act", np.nan)):
        sim.reset()
        getattr(sim.data, field)[0] = value
        assert not sim.state_is_finite() and sim.diverged()


# -- compiled kernels against the numpy forms they replaced ------------------------------------

def _former_support_lean(com, com_v, feet, feet_v, stance):
    on = stance | ~stance.any(axis=1, keepdims=True)
    count = on.sum(axis=1, dtype=float)[:, None, None]
    a = np.where(on[:, None, :, None], np.stack([feet, feet_v], axis=1), -0.0)
    start = np.array([-0.0, 0.0])[:, None]
    support = (start + a[:, :, 0] + a[:, :, 1] + a[:, :, 2] + a[:, :, 3]) / count
    d = np.stack([com, com_v], axis=1) - support
    dy, dz, vy, vz = d[:, 0, 1], d[:, 0, 2], d[:, 1, 1], d[:, 1, 2]
    lean = np.array([math.atan2(-y, z) for y, z in zip(dy.tolist(), dz.tolist())])
    norm2 = dy * dy + dz * dz
    moving = norm2 > 0.0
    return lean, np.where(moving, (dy * vz - vy * dz) / np.where(moving, norm2, 1.0), 0.0)


def test_support_lean_is_the_former_numpy_form() -> None:
    rng = np.random.default_rng(21)
    n = 400
    com, com_v = rng.normal(0, 0.05, (n, 3)) + [0.0, 0.0, 0.3], rng.normal(0, 0.3, (n, 3))
    feet, feet_v = rng.normal(0, 0.1, (n, 4, 3)), rng.normal(0, 0.3, (n, 4, 3))
    stance = rng.random((n, 4)) < 0.5
    stance[:20] = False  # flight: all four feet
    feet[20:30], com[20:30], feet_v[20:30] = 0.0, 0.0, -0.0  # a zero lever: rate 0
    got = support_lean(com, com_v, feet, feet_v, stance)
    for a, b in zip(got, _former_support_lean(com, com_v, feet, feet_v, stance), strict=True):
        assert _bits(a, b)


def test_servo_power_is_the_former_numpy_form() -> None:
    rng = np.random.default_rng(22)
    torque, velocity = rng.normal(0, 2, (300, 12)), rng.normal(0, 5, (300, 12))
    torque[::9] = -0.0
    servo = ROBOT.servo
    current = np.abs(torque) / servo.torque_constant_nm_per_a
    per_servo = (current * current * servo.winding_resistance_ohm
                 + np.maximum(torque * velocity, 0.0))
    terms = np.concatenate([np.full((300, 1), servo.supply_voltage_v * servo.idle_current_a
                                    * 12), per_servo], axis=1)
    power = np.add.accumulate(terms, axis=-1)[:, -1]
    got_power, got_current = servo_power(torque, velocity, servo)
    assert _bits(got_power, power)
    assert _bits(got_current, power / servo.supply_voltage_v)


def test_quaternion_angles_are_the_former_numpy_form() -> None:
    rng = np.random.default_rng(23)
    quat = rng.normal(0, 1, (500, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    quat[:5] = [0.5, 0.5, 0.5, -0.5]  # pitch at the asin clamp
    quat[5] = np.nan
    w, x, y, z = quat.T
    s = 2.0 * (w * y - z * x)
    s = np.where(s < 1.0, s, 1.0)
    s = np.where(s > -1.0, s, -1.0)
    ref = np.stack([np.array(list(map(math.atan2, 2.0 * (w * x + y * z),
                                      1.0 - 2.0 * (x * x + y * y)))),
                    np.array(list(map(math.asin, s))),
                    np.array(list(map(math.atan2, 2.0 * (w * z + x * y),
                                      1.0 - 2.0 * (y * y + z * z))))], axis=1)
    assert _bits(rpy_rows(quat), ref)


def _former_planar_ik(kin, a, b, d2):
    cos_k = (d2 - kin._sum_sq) * kin._inv_2l1l2
    c = np.minimum(np.maximum(cos_k, -1.0), 1.0)
    knee = np.arccos(c)
    knee += c - cos_k
    big_a = kin._l1 + kin._l2 * c
    big_b = kin._l2 * np.sqrt(1.0 - c * c)
    return np.arctan2(b * big_a - a * big_b, a * big_a + b * big_b), knee


def _wrap(angle):
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def _former_project(kin, p):
    """The workspace projection as written in numpy (LegKinematics._project before it was
    compiled)."""
    half, lo, hi, n = kin._hf_half, kin.joint_lower, kin.joint_upper, p.shape[0]
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    cm, sm = kin._cos_hf_mid, kin._sin_hf_mid
    theta = np.arctan2(y * cm + z * sm, y * sm - z * cm)[:, None]
    d_cand = _wrap(theta + np.array([0.0, np.pi]))
    d_clip = np.minimum(np.maximum(d_cand, -half), half)
    c = np.hypot(y, z)[:, None] * np.cos(d_clip - theta)
    b = -x[:, None]
    d2 = c * c + b * b
    hs_in, k_in = _former_planar_ik(kin, c, b, d2)
    tol = 1e-10
    ok_in = ((hs_in >= lo[1] - tol) & (hs_in <= hi[1] + tol) & (k_in >= lo[2] - tol)
             & (k_in <= hi[2] + tol))
    exact = ok_in & (np.abs(d_cand) <= half + tol)
    ca, cb, radius = kin._arc_ca, kin._arc_cb, kin._arc_r
    c3, b3 = c[..., None], b[..., None]
    d_arc = _wrap(np.arctan2(b3 - cb, c3 - ca) - kin._arc_mid)
    d_arc = np.minimum(np.maximum(d_arc, -kin._arc_half), kin._arc_half)
    ang = kin._arc_mid + d_arc
    pa, pb = ca + radius * np.cos(ang), cb + radius * np.sin(ang)
    cost = np.empty((n, 2, 5))
    cost[..., 0] = np.where(exact, -np.inf, np.where(ok_in, -d2, np.inf))
    cost[..., 1:] = pa * pa + pb * pb - 2.0 * (pa * c3 + pb * b3)
    cand, opt = np.divmod(np.argmin(cost.reshape(n, 10), axis=-1), 5)
    rows, arc = np.arange(n), np.maximum(opt - 1, 0)
    d_best, interior = d_arc[rows, cand, arc], opt == 0
    q = np.empty((n, 3))
    q[:, 0] = d_clip[rows, cand] + kin._hf_mid
    q[:, 1] = np.where(interior, hs_in[rows, cand], kin._arc_hs0[arc] + d_best * kin._arc_dhs[arc])
    q[:, 2] = np.where(interior, k_in[rows, cand], kin._arc_k0[arc] + d_best * kin._arc_dk[arc])
    return np.minimum(np.maximum(q, lo), hi), exact.any(axis=-1)


def _former_inverse(kin, p):
    x, y, z = p.T
    if kin._hf_mid == 0.0:
        u, v = -z, y
    else:
        cm, sm = kin._cos_hf_mid, kin._sin_hf_mid
        u, v = y * sm - z * cm, y * cm + z * sm
    sgn = np.copysign(1.0, u)
    r = np.hypot(y, z)
    raw = np.empty_like(p)
    raw[:, 0] = np.arctan2(v * sgn, u * sgn)
    if kin._hf_mid != 0.0:
        raw[:, 0] += kin._hf_mid
    raw[:, 1], raw[:, 2] = _former_planar_ik(kin, r * sgn, -x, x * x + r * r)
    q = np.minimum(np.maximum(raw, kin.joint_lower), kin.joint_upper)
    dev = np.abs(raw - q)
    ok = dev[:, 0] + dev[:, 1] + dev[:, 2] <= 1e-10
    if not ok.all():
        q[~ok], ok[~ok] = _former_project(kin, p[~ok])
    return q, ok


@pytest.mark.parametrize("leg", ["default", "off-centre"])
def test_inverse_kinematics_is_the_former_numpy_form(leg: str) -> None:
    kin = leg_kinematics(ROBOT) if leg == "default" else LegKinematics(
        thigh_length=0.3, shank_length=0.2, joint_lower=(-0.2, -2.0, 0.3),
        joint_upper=(0.6, 1.0, math.pi))
    rng = np.random.default_rng(24)
    p = rng.normal(0, 0.12, (3000, 3)) + [0.0, 0.0, -0.15]  # many reachable, many not
    p[:50] *= 10.0  # far outside
    got_q, got_ok = kin.inverse(p)
    q, ok = _former_inverse(kin, p)
    assert 0 < ok.sum() < len(ok)
    assert _bits(got_ok, ok) and _bits(got_q, q)
    # The planar solutions, candidates broadcast against one target each.
    c, b = rng.normal(0.15, 0.1, (300, 2)), rng.normal(0, 0.1, (300, 1))
    for got, ref in zip(kin._planar_ik(c, b, c * c + b * b),
                        _former_planar_ik(kin, c, b, c * c + b * b), strict=True):
        assert _bits(got, ref)


def test_gait_schedule_lookup_is_the_former_numpy_form() -> None:
    scheduler = LegPipeline(gait("trot"), ROBOT, DT, 3.0).scheduler
    t = np.concatenate([np.linspace(0.0, scheduler.duration_s + 0.2, 3001), [0.0, 1e-12]])
    tau = t - scheduler._half
    part = scheduler._part_starts.searchsorted(t, "right")
    cycle = np.minimum(np.floor_divide(tau, scheduler._period), scheduler._repeats - 1)
    local = tau - cycle * scheduler._period
    block = scheduler._later_block_starts.searchsorted(local, "right")
    s = np.clip((local - scheduler._block_starts[block]) / scheduler._durations[block], 0, 1)
    piece, segment = block + 1, cycle.astype(np.intp) * scheduler._k + block + 1
    walking = part == 1
    s = np.where(walking, s, np.where(part == 0, t, tau - scheduler._walk_s) / scheduler._half)
    s[part == 3] = 1.0
    piece = np.where(walking, piece, scheduler._part_piece[part])
    segment = np.where(walking, segment, scheduler._part_segment[part])
    phase = tau / scheduler._period % 1.0
    phase[phase >= 1.0] = 0.0
    powers = np.multiply.accumulate(
        np.concatenate([np.ones((len(t), 1)), np.repeat(s[:, None], scheduler._width - 1, 1)],
                       axis=1), axis=1)
    ref = (piece, segment, np.where(walking, block, -1), s, phase, powers)
    assert len(set(part.tolist())) == 4  # both half steps, the gait and done
    for got, want in zip(scheduler._locate(t), ref, strict=True):
        assert _bits(got, want)


def test_rate_limit_is_the_former_numpy_form() -> None:
    pipeline = LegPipeline(gait("trot"), ROBOT, DT, 3.0, n=50)
    limiter = pipeline.limiter
    rng = np.random.default_rng(25)
    for _ in range(20):
        target = rng.normal(0, 1.0, (50, 4, 3))
        prev, step = limiter._prev.copy(), limiter._step
        cmd = np.minimum(np.maximum(target, prev - step), prev + step)
        cmd = np.minimum(np.maximum(cmd, limiter._lo_b), limiter._hi_b)
        assert _bits(limiter(target), cmd)


@pytest.mark.parametrize("env_id", ["HuskyNarrowPathPush-v2", "HuskyNarrowPathSpeed-v0"])
def test_reward_terms_and_failures_are_the_former_numpy_forms(env_id: str) -> None:
    env = gym.make_vec(env_id, num_envs=16, vectorization_mode="vector_entry_point")
    batch = env.unwrapped.batch
    cfg = batch.config
    rng = np.random.default_rng(26)
    env.reset(seed=1)
    failed = 0
    for _ in range(150):  # the batch alone: no resets, robots that fail go on
        m, previous = batch.measured, batch.state.previous_action.copy()
        action = rng.uniform(-1, 1, env.action_space.shape)
        x_velocity = rng.normal(0, 0.3, 16)
        command = rng.uniform(0.1, 0.4, 16)
        got = signals.reward_terms(m, x_velocity, action, previous, cfg, command)

        def row_sum(a):
            return np.add.accumulate(a, axis=-1)[..., -1]
        error = (x_velocity - command) / cfg.tracking_sigma
        ref = {"forward": cfg.forward_reward_weight * x_velocity,
               "alive": np.full(16, cfg.healthy_reward),
               "roll": -cfg.roll_cost_weight * m.sim.trunk_rpy[:, 0] ** 2,
               "cone": -cfg.cone_cost_weight * row_sum(m.cone.cost),
               "thrust": -cfg.thrust_cost_weight * row_sum(m.thrust_fraction ** 2),
               "action_rate": -cfg.action_rate_cost_weight * row_sum((action - previous) ** 2),
               "tracking": (cfg.tracking_reward_weight * np.exp(-error * error)
                            if cfg.has_speed_command else np.zeros(16))}
        assert list(got) == list(ref)
        for name in ref:
            assert _bits(got[name], ref[name]), name
        total = ref["forward"].copy()
        for name in list(ref)[1:]:
            total += ref[name]
        assert _bits(signals.total_reward(got), total)
        z = m.sim.trunk_position[:, 2]
        support = batch._support_z
        checks = [z < support + cfg.min_trunk_clearance, z > batch._max_trunk_z,
                  m.sim.trunk_contact, np.abs(m.sim.trunk_rpy[:, 0]) > cfg.max_roll,
                  m.sim.foot_positions[:, :, 2].min(axis=1) < support - signals.BEAM_DROP_M]
        codes = np.zeros(16, dtype=int)
        for code, check in list(enumerate(checks, start=2))[::-1]:
            codes[check] = code
        got_codes = signals.failure_codes(m, cfg, support, batch._max_trunk_z, True)
        assert _bits(got_codes, codes)
        failed += int((codes > 0).sum())
        batch.step(batch.check_actions(action))
    env.close()
    assert failed > 0  # the random actions ended some episodes


def test_action_clip_and_push_forces_are_the_former_numpy_forms() -> None:
    from husky_gym.envs.batch import _clipped_actions, _push_forces

    rng = np.random.default_rng(21)
    a = rng.uniform(-3, 3, (50, 7))
    a[0, :4] = [-0.0, 0.0, 1.0, -1.0]
    clipped, finite = _clipped_actions(a)
    assert finite and _bits(clipped, np.minimum(np.maximum(a, -1.0), 1.0))
    a[3, 2] = np.nan
    assert not _clipped_actions(a)[1]
    t = rng.uniform(0, 10, 60)
    ends = t + rng.uniform(-0.02, 0.02, 60)
    push = rng.uniform(-12, 12, 60) * (rng.random(60) < 0.7)
    push[:3] = [-0.0, 0.0, 5.0]
    former = np.zeros((60, 3))
    former[:, 1] = np.where(t < ends - 0.5 * 0.01, push, 0.0)
    assert _bits(_push_forces(t, ends, push, 0.01), former)


def test_box_clip_is_np_clip() -> None:
    from husky_gym.dynamics.allocation import _into_box

    values = np.array([-0.0, 0.0, -1e-300, 5.0, 20.0, 20.000001, 1e9, -3.0])
    former = np.clip(values, 0.0, 20.0)
    assert _bits(np.array([_into_box(v, 20.0) for v in values]), former)
