"""Every compiled kernel against its readable reference form, on random and edge-case inputs.

The reference forms live beside the kernels (``dynamics.reference``, ``envs.reference``,
``locomotion.reference``, ``sim.reference``) and read the same public constant bundles as the
kernels. Floats agree to RTOL relative (ATOL absolute near zero: sums in another order round
differently); flags, choices and shapes agree exactly. Where a reference does the kernel's
operations in the kernel's order (the leg pipeline, the contact scan, the reward terms and
failure codes) the two agree to the bit (``_bits``: dtype, shape and bytes, so -0.0 is not
0.0).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401  (registers the envs)
from husky_gym.dynamics import reference as dynamics_ref
from husky_gym.dynamics.allocation import ThrusterAllocation
from husky_gym.dynamics.energy import servo_power
from husky_gym.dynamics.friction import ConeMetricParams, cone_metrics
from husky_gym.dynamics.support import support_lean
from husky_gym.envs import reference as envs_ref
from husky_gym.envs import task
from husky_gym.envs.batch_step import clipped_actions, push_forces
from husky_gym.envs.observation import ObservationLayout, observation_groups
from husky_gym.locomotion import reference as loco_ref
from husky_gym.locomotion.gaits import gait
from husky_gym.locomotion.kinematics import LegKinematics
from husky_gym.locomotion.pipeline import LegPipeline, leg_kinematics
from husky_gym.robot.model import build_model
from husky_gym.robot.params import FootParams, RobotParams, SceneParams, ThrusterParams
from husky_gym.sim import HuskySim
from husky_gym.sim import reference as sim_ref
from husky_gym.sim.adapter import rpy_rows

RTOL, ATOL = 1e-12, 1e-12
ROBOT = RobotParams()
DT = 0.01


def _close(got, want) -> None:
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape
    if want.dtype == bool:
        assert got.dtype == bool and np.array_equal(got, want)
    else:
        np.testing.assert_allclose(got, want, rtol=RTOL, atol=ATOL, equal_nan=True)


def _bits(got, want) -> None:
    got, want = np.asarray(got), np.asarray(want)
    assert got.dtype == want.dtype and got.shape == want.shape
    assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize(("tilt", "yaw"), [(0.0, False), (20.0, False), (0.0, True)])
def test_allocation(tilt: float, yaw: bool) -> None:
    alloc = ThrusterAllocation.from_params(ThrusterParams(tilt_deg=tilt), yaw=yaw)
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
        want = dynamics_ref.allocate(alloc, w)
        # A tie between patterns may be broken either way by the last bit; then both give the
        # same wrench error, which is what the allocation promises.
        if not np.allclose(row, want, rtol=RTOL, atol=1e-9):
            ref_err = alloc.wrench(want) - w
            got_err = alloc.wrench(row) - w
            np.testing.assert_allclose(np.linalg.norm(got_err), np.linalg.norm(ref_err),
                                       rtol=1e-9, atol=1e-9)


def test_forward_map() -> None:
    alloc = ThrusterAllocation.from_params(ThrusterParams(tilt_deg=20.0))
    forces = np.random.default_rng(11).uniform(0, alloc.max_thrust_n, (300, 4))
    _close(alloc.wrench(forces), forces @ alloc.matrix.T)
    _close(alloc.full_wrench(forces), forces @ alloc.full_matrix.T)


def test_cone_metrics() -> None:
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
        for mu, ref_mu in ((0.6, 0.6), (mu_robot, mu_robot[:, None]), (mu_foot, mu_foot)):
            got = cone_metrics(normal, tangential, v, mu, params)
            for a, b in zip(got, dynamics_ref.cone_metrics(normal, tangential, v, ref_mu,
                                                           params), strict=True):
                _close(a, b)


def test_servo_power() -> None:
    rng = np.random.default_rng(22)
    torque, velocity = rng.normal(0, 2, (300, 12)), rng.normal(0, 5, (300, 12))
    torque[::9] = -0.0
    velocity[::11] = 0.0
    servo = RobotParams().servo
    for a, b in zip(servo_power(torque, velocity, servo),
                    dynamics_ref.servo_power(torque, velocity, servo), strict=True):
        _close(a, b)


def test_support_lean() -> None:
    rng = np.random.default_rng(21)
    n = 400
    com, com_v = rng.normal(0, 0.05, (n, 3)) + [0.0, 0.0, 0.3], rng.normal(0, 0.3, (n, 3))
    feet, feet_v = rng.normal(0, 0.1, (n, 4, 3)), rng.normal(0, 0.3, (n, 4, 3))
    stance = rng.random((n, 4)) < 0.5
    stance[:20] = False  # flight: all four feet
    feet[20:30], com[20:30], feet_v[20:30] = 0.0, 0.0, -0.0  # a zero lever: rate 0
    for a, b in zip(support_lean(com, com_v, feet, feet_v, stance),
                    dynamics_ref.support_lean(com, com_v, feet, feet_v, stance), strict=True):
        _close(a, b)


def test_quaternion_angles() -> None:
    rng = np.random.default_rng(23)
    quat = rng.normal(0, 1, (500, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    quat[:5] = [0.5, 0.5, 0.5, -0.5]  # pitch at the asin clamp
    quat[5] = np.nan
    _close(rpy_rows(quat), sim_ref.rpy_rows(quat))


@pytest.mark.parametrize("feet,scene", [("point", "flat"), ("cross", "beam")])
def test_contact_scan(feet: str, scene: str) -> None:
    """The adapter's loop over the contacts against the whole-array sums, while random targets,
    thrust and pushes now and then knock the robot over (so the trunk touches the scene)."""
    sim = HuskySim(build_model(RobotParams(foot=FootParams(kind=feet)), SceneParams(name=scene)))
    sim.reset()
    rng = np.random.default_rng(6)
    touched = False
    for k in range(600):
        sim.set_joint_targets(sim.joint_positions() + rng.normal(0, 0.3, 12))
        sim.set_thrust(rng.uniform(0, 12, 4))
        if k % 150 == 100:
            sim.data.qvel[:6] += rng.normal(0, 2.0, 6)
        sim.step(5)
        normal, tangential, touches = sim.scan_contacts()
        ref = sim_ref.contact_sums(sim.data, sim.geoms, sim.model.ngeom)
        _bits(normal, ref[0])
        _bits(tangential, ref[1])
        assert touches == ref[2] == sim.trunk_touches_scene()
        touched |= touches
    assert touched


def test_action_clip_and_push_forces() -> None:
    rng = np.random.default_rng(21)
    a = rng.uniform(-3, 3, (50, 7))
    a[0, :4] = [-0.0, 0.0, 1.0, -1.0]
    for got, want in zip(clipped_actions(a), envs_ref.clipped_actions(a), strict=True):
        _close(got, want)
    a[3, 2] = np.nan
    assert clipped_actions(a)[1] is envs_ref.clipped_actions(a)[1] is False
    t = rng.uniform(0, 10, 60)
    ends = t + rng.uniform(-0.02, 0.02, 60)
    push = rng.uniform(-12, 12, 60) * (rng.random(60) < 0.7)
    push[:3] = [-0.0, 0.0, 5.0]
    _close(push_forces(t, ends, push, 0.01), envs_ref.push_forces(t, ends, push, 0.01))


@pytest.mark.parametrize("on_path", [False, True])
def test_observation_clip(on_path: bool) -> None:
    layout = ObservationLayout(observation_groups(15, on_path))
    wide = np.random.default_rng(5).normal(0.0, 100.0, (3, layout.size))
    wide[1, ::7] = np.nan
    _close(layout.clip(wide), np.clip(wide, layout.low, layout.high))


@pytest.mark.parametrize("env_id", ["HuskyNarrowPathSpeed-v0", "HuskyWalk-v1",
                                    "HuskyNarrowPath-v1"])
def test_observation(env_id: str) -> None:
    env = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point")
    env.reset(seed=2)
    rng = np.random.default_rng(6)
    batch = env.unwrapped.batch
    for _ in range(30):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
        m, previous = batch.measured, batch.state.previous_action
        noise = rng.normal(0.0, 30.0, (4, batch.layout.size))  # wide: the clip acts
        noise[2, ::5] = np.nan
        speed = batch.state.speed_command
        for n in (None, noise):
            _close(task.observation(m, previous, batch.layout, n, speed),
                   envs_ref.observation(m, previous, batch.layout, n, speed))
    env.close()


# -- locomotion --------------------------------------------------------------------------------

@pytest.mark.parametrize("leg", ["default", "off-centre"])
def test_inverse_kinematics(leg: str) -> None:
    kin = leg_kinematics(ROBOT) if leg == "default" else LegKinematics(
        thigh_length=0.3, shank_length=0.2, joint_lower=(-0.2, -2.0, 0.3),
        joint_upper=(0.6, 1.0, math.pi))
    rng = np.random.default_rng(24)
    p = rng.normal(0, 0.12, (3000, 3)) + [0.0, 0.0, -0.15]  # many reachable, many not
    p[:50] *= 10.0  # far outside
    p[50:55] = [[0.0, 0.0, 0.0], [0.0, 0.0, -1e-9], [0.0, 0.0, 0.2], [0.3, 0.0, 0.0],
                [-0.0, -0.0, -0.0]]  # at the hip, straight above and ahead of it
    got_q, got_ok = kin.inverse(p)
    q, ok = loco_ref.inverse(kin.constants, p)
    assert 0 < ok.sum() < len(ok)
    _bits(got_ok, ok)
    _bits(got_q, q)
    # The planar solutions, candidates broadcast against one target each.
    c, b = rng.normal(0.15, 0.1, (300, 2)), rng.normal(0, 0.1, (300, 1))
    for got, want in zip(kin.planar_ik(c, b, c * c + b * b),
                         loco_ref.planar_ik(kin.constants, c, b, c * c + b * b), strict=True):
        _bits(got, want)


@pytest.mark.parametrize("name", ["trot", "narrow_trot"])
def test_schedule_lookup_and_targets(name: str) -> None:
    """The lookup over the whole timeline (both half steps, the gait, done, a time at 0 and
    one just after it) and the targets, with the centre-line shift of a narrow gait."""
    scheduler = LegPipeline(gait(name), ROBOT, DT, 3.0).scheduler
    t = np.concatenate([np.linspace(0.0, scheduler.duration_s + 0.2, 3001), [0.0, 1e-12]])
    t = np.concatenate([t, scheduler.clock.part_starts, np.nextafter(scheduler.clock.part_starts,
                                                                     -np.inf)])
    want = loco_ref.locate(scheduler.clock, t)
    assert len(set(want[0].tolist()) & {0, scheduler.clock.blocks + 1,
                                        scheduler.clock.blocks + 2}) == 3
    for got, ref in zip(scheduler.locate(t), want, strict=True):
        _bits(got, ref)
    targets, timing = scheduler.targets_at(t)
    line = scheduler.centre_line
    assert (line is None) == (name == "trot")
    _bits(targets, loco_ref.targets(scheduler.clock, scheduler.tables, line, t))
    if line is not None:
        weight = loco_ref.line_weight(line, t)
        assert ((weight > 0) & (weight < 1)).any() and (weight == 0).any()
    for k in (0, 700, 2000):  # a robot alone gets its row's bits
        _bits(scheduler.targets_at(float(t[k]))[0], targets[k])


def test_path_placement() -> None:
    """A batch of robots on a narrow gait, some with reach and capture, against the reference
    update of the state the placement held before each tick."""
    n = 6
    pipeline = LegPipeline(gait("narrow_trot"), ROBOT, DT, 3.0, n=n)
    placement = pipeline.placement
    rng = np.random.default_rng(4)
    pipeline.step(None, np.zeros(n), np.zeros(n))  # the filter's first heading
    phases = set()
    for tick in range(350):
        lateral, heading = rng.normal(0, 0.02, n), rng.normal(0, 0.05, n)
        roll = rng.normal(0, 0.1, n)
        extra = tick % 2 == 1
        reach = rng.uniform(0.0, 0.03, n) if extra else None
        capture = rng.normal(0, 0.01, n) if extra else None
        state = (placement.heading.copy(), placement.was_stance.copy(),
                 placement.offset.copy(), placement.lift_offset.copy())
        pipeline.step(None, lateral, heading, roll_rad=roll if extra else None, reach_m=reach,
                      capture_m=capture)
        timing = pipeline.timing
        h, lift, offset = loco_ref.placement(
            placement.constants, state[0], heading, timing.stance, state[1], state[2],
            state[3], timing.phase, timing.block, timing.s, lateral, capture, reach,
            roll if extra else None)
        _bits(placement.heading, h)
        _bits(placement.lift_offset, lift)
        _bits(placement.offset, offset)
        phases.add(bool((timing.block < 0).any()))
    assert phases == {False, True}  # ticks in the start half step and in the gait


def test_rate_limit() -> None:
    pipeline = LegPipeline(gait("trot"), ROBOT, DT, 3.0, n=50)
    limiter = pipeline.limiter
    rng = np.random.default_rng(25)
    for _ in range(20):
        target = rng.normal(0, 1.0, (50, 4, 3))
        target[0] = limiter.last_command[0]  # no change
        target[1, :, 0] = 1e3  # beyond every bound
        previous = limiter.last_command
        _bits(limiter.limit_trusted(target), loco_ref.rate_limit(limiter.bounds, target,
                                                                 previous))


# -- envs: reward terms and failure codes ------------------------------------------------------

@pytest.mark.parametrize("env_id", ["HuskyNarrowPathPush-v2", "HuskyNarrowPathSpeed-v0"])
def test_reward_terms_and_failures(env_id: str) -> None:
    env = gym.make_vec(env_id, num_envs=16, vectorization_mode="vector_entry_point")
    batch = env.unwrapped.batch
    weights, limits = batch.reward_weights, batch.failure_limits
    rng = np.random.default_rng(26)
    env.reset(seed=1)
    failed = 0
    for _ in range(150):  # the batch alone: no resets, robots that fail go on
        m, previous = batch.measured, batch.state.previous_action.copy()
        action = rng.uniform(-1, 1, env.action_space.shape)
        x_velocity = rng.normal(0, 0.3, 16)
        command = rng.uniform(0.1, 0.4, 16)
        got = task.reward_terms(m, x_velocity, action, previous, weights, command)
        want = envs_ref.reward_terms(m, x_velocity, action, previous, weights, command)
        assert list(got) == list(want)
        for name in want:
            _bits(got[name], want[name])
        _bits(task.total_reward(got), envs_ref.total_reward(want))
        codes = envs_ref.failure_codes(m, limits)
        _bits(task.failure_codes(m, limits), codes)
        failed += int((codes > 0).sum())
        batch.step(batch.check_actions(action))
    env.close()
    assert failed > 0  # the random actions ended some episodes
