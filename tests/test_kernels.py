"""Every compiled kernel against its readable reference form, on random and edge-case inputs.

The reference forms live beside the kernels (``dynamics.reference``, ``envs.reference``,
``sim.reference``). Floats agree to RTOL relative (ATOL absolute near zero: sums in another
order round differently); flags, choices and shapes agree exactly.
"""

from __future__ import annotations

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
from husky_gym.robot.params import RobotParams, ThrusterParams
from husky_gym.sim import reference as sim_ref
from husky_gym.sim.adapter import rpy_rows

RTOL, ATOL = 1e-12, 1e-12


def _close(got, want) -> None:
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape
    if want.dtype == bool:
        assert got.dtype == bool and np.array_equal(got, want)
    else:
        np.testing.assert_allclose(got, want, rtol=RTOL, atol=ATOL, equal_nan=True)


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
