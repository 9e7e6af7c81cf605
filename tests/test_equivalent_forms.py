"""The locomotion kernels, the sim adapter's readings and the reward and failure kernels give,
to the bit, what their numpy forms give; the divergence check of the sim adapter.

The other kernels' reference forms live in the packages and are checked by tests/test_kernels.py.
"""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import husky_gym  # noqa: F401  (registers the envs)
from husky_gym.envs import task
from husky_gym.locomotion.gaits import gait
from husky_gym.locomotion.kinematics import LegKinematics
from husky_gym.locomotion.pipeline import LegPipeline, leg_kinematics
from husky_gym.robot.model import build_model
from husky_gym.robot.params import FootParams, RobotParams, SceneParams
from husky_gym.sim import HuskySim

ROBOT = RobotParams()
DT = 0.01


def _same(a, b) -> bool:
    return np.asarray(a).dtype == np.asarray(b).dtype and np.array_equal(a, b)


def _bits(a, b) -> bool:
    """Same dtype, shape and bytes (so -0.0 is not 0.0)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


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
        got = task.reward_terms(m, x_velocity, action, previous, cfg, command)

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
        assert _bits(task.total_reward(got), total)
        z = m.sim.trunk_position[:, 2]
        support = batch._support_z
        checks = [z < support + cfg.min_trunk_clearance, z > batch._max_trunk_z,
                  m.sim.trunk_contact, np.abs(m.sim.trunk_rpy[:, 0]) > cfg.max_roll,
                  m.sim.foot_positions[:, :, 2].min(axis=1) < support - task.BEAM_DROP_M]
        codes = np.zeros(16, dtype=int)
        for code, check in list(enumerate(checks, start=2))[::-1]:
            codes[check] = code
        got_codes = task.failure_codes(m, cfg, support, batch._max_trunk_z, True)
        assert _bits(got_codes, codes)
        failed += int((codes > 0).sum())
        batch.step(batch.check_actions(action))
    env.close()
    assert failed > 0  # the random actions ended some episodes
