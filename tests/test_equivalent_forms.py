"""The per-step code gives, to the bit, what plainer forms of the same computation give.

The batched allocation, forward map, cone metrics, gait blend weight and path placement against
the formulas as first written, row by row; the observation clip against np.clip; the sim
adapter's contact scan and readings against their numpy and MuJoCo forms. Also the divergence
check of the sim adapter.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from husky_gym.dynamics.allocation import DEFAULT_PRIORITY, ThrusterAllocation
from husky_gym.dynamics.friction import ConeMetricParams, cone_metrics
from husky_gym.envs.observation import ObservationLayout, observation_groups
from husky_gym.locomotion.gaits import gait
from husky_gym.locomotion.pipeline import LegPipeline, _smoothstep
from husky_gym.robot.model import build_model
from husky_gym.robot.params import FootParams, RobotParams, SceneParams, ThrusterParams
from husky_gym.sim import HuskySim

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
        alloc._tables(DEFAULT_PRIORITY)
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


@pytest.mark.parametrize("tilt", [0.0, 20.0])
def test_batched_allocation_is_the_full_enumeration_row_by_row(tilt: float) -> None:
    alloc = ThrusterAllocation.from_params(ThrusterParams(tilt_deg=tilt))
    rng = np.random.default_rng(10)
    wrenches = rng.uniform(-1, 1, (600, 3)) * [60.0, 8.0, 6.0] + [30.0, 0.0, 0.0]
    wrenches[:200] *= 0.1  # mostly inside the box
    wrenches[200:260] = alloc.wrench(rng.uniform(0, alloc.max_thrust_n, (60, 4)))
    wrenches[260:264] = [[0.0, 0.0, 0.0], [1e300, 1e299, 0.0], [1e13, -5.0, 1.0], [-50, 0, 0]]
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

def test_line_weight_is_the_blend_weight() -> None:
    scheduler = LegPipeline(gait("narrow_trot"), ROBOT, DT, 3.0).scheduler
    times = np.linspace(0.0, scheduler.duration_s + 0.1, 2001)
    for t in times:
        assert _same(scheduler._line_weight(float(t)), scheduler._line_blend(float(t))[0])
    weights = scheduler._line_weight(times)  # (N, 4) for N times, row by row the same
    assert _same(weights, scheduler._line_blend(times)[0])
    assert _same(weights, np.array([scheduler._line_weight(float(t)) for t in times]))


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
