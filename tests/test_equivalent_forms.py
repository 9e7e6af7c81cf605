"""The locomotion kernels, the sim adapter's readings and the reward and failure kernels give,
to the bit, what their numpy forms give; the divergence check of the sim adapter.

The other kernels' reference forms live in the packages and are checked by tests/test_kernels.py.
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import husky_gym  # noqa: F401  (registers the envs)
from husky_gym.envs import task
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


# -- reward and failure kernels --------------------------------------------------------------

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
