"""HuskySimBatch: N robots equal N lone HuskySims to the bit; masks, reads, pickling."""

from __future__ import annotations

import copy
import pickle

import mujoco
import numpy as np
import pytest

from husky_gym.robot.model import build_model
from husky_gym.robot.params import FootParams, RobotParams, SceneParams
from husky_gym.sim import HuskySim, HuskySimBatch, SimReading

_INTEGRATION = int(mujoco.mjtState.mjSTATE_INTEGRATION)
_FIELDS = tuple(SimReading.__dataclass_fields__)


@pytest.fixture(scope="module")
def beam_model() -> mujoco.MjModel:
    return build_model(RobotParams(foot=FootParams(kind="cross")), SceneParams(name="beam"))


def _drive_alike(batch: HuskySimBatch, sims: list[HuskySim], drive: _Drive, steps: int,
                 label: str = "", read_each_step: bool = False) -> None:
    """``steps`` steps of the same drive on the batch and on the lone sims; robot k's state
    equals sim k's to the bit after each (and the batch's reading the sims' getters, with
    ``read_each_step``)."""
    for _ in range(steps):
        q, thrust, push = drive(batch.read().joint_positions)
        batch.set_joint_targets(q)
        batch.set_thrust(thrust)
        batch.apply_trunk_force(push)
        batch.step(5)
        for k, sim in enumerate(sims):
            sim.set_joint_targets(q[k])
            sim.set_thrust(thrust[k])
            sim.apply_trunk_force(push[k])
            sim.step(5)
            assert np.array_equal(_state(batch.robot(k)), _state(sim)), (label, k)
        if read_each_step:
            _assert_reading_is_the_getters(batch.read(), sims)


def _bits(a, b) -> bool:
    """Same dtype, shape and bytes."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _state(sim: HuskySim) -> np.ndarray:
    """Everything mj_step integrates from (time, qpos, qvel, act, warm start, inputs, ...)."""
    out = np.empty(mujoco.mj_stateSize(sim.model, _INTEGRATION))
    mujoco.mj_getState(sim.model, sim.data, out, _INTEGRATION)
    return out


def _getters(sim: HuskySim) -> dict[str, np.ndarray]:
    """What read() returns for one robot, from HuskySim's individual getters."""
    normal, tangential, touches = sim.scan_contacts()
    return {
        "time": np.float64(sim.time), "trunk_position": sim.trunk_position(),
        "trunk_rpy": sim.trunk_rpy(), "gravity_body": sim.gravity_body(),
        "angvel_body": sim.trunk_angvel_body(), "linvel_body": sim.trunk_linvel_body(),
        "joint_positions": sim.joint_positions(), "joint_velocities": sim.joint_velocities(),
        "joint_torques": sim.servo_torques(),
        "thrust": sim.thrust(), "foot_positions": sim.foot_positions_world(),
        "foot_velocities": sim.foot_velocities_world(), "foot_normal": normal,
        "foot_tangential": tangential, "trunk_contact": np.bool_(touches),
        "com_position": sim.com_position(), "com_velocity": sim.com_velocity(),
        "diverged": np.bool_(sim.diverged()),
    }


def _assert_reading_is_the_getters(reading: SimReading, sims: list[HuskySim]) -> None:
    n = len(sims)
    for k, sim in enumerate(sims):
        expected = _getters(sim)
        for name in _FIELDS:
            got = getattr(reading, name)
            assert got.shape[0] == n, name
            want = expected[name]
            assert got.dtype == want.dtype and np.array_equal(got[k], want), (name, k)


def _randomisation(n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"friction": rng.uniform(0.6, 1.4, n), "mass": rng.uniform(0.8, 1.2, n),
            "gain": rng.uniform(0.8, 1.2, n), "servo": rng.uniform(0.8, 1.2, n),
            "width": rng.uniform(0.06, 0.12, n)}


def _randomise_batch(batch: HuskySimBatch, r: dict[str, np.ndarray], mask=None) -> None:
    batch.set_friction_scale(r["friction"], mask)
    batch.set_beam_width(r["width"], mask)
    batch.set_trunk_mass_scale(r["mass"], mask)
    batch.set_thrust_gain(r["gain"], mask)
    batch.set_servo_gain_scale(r["servo"], mask)


def _randomise_single(sim: HuskySim, r: dict[str, np.ndarray], k: int) -> None:
    sim.set_friction_scale(float(r["friction"][k]))
    sim.set_beam_width(float(r["width"][k]))
    sim.set_trunk_mass_scale(float(r["mass"][k]))
    sim.set_thrust_gain(float(r["gain"][k]))
    sim.set_servo_gain_scale(float(r["servo"][k]))


class _Drive:
    """Random-ish inputs for n robots: servo targets about the stance, thrust, side pushes."""

    def __init__(self, n: int, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.n = n

    def __call__(self, joints: np.ndarray) -> tuple[np.ndarray, ...]:
        rng, n = self.rng, self.n
        return (joints + rng.normal(0.0, 0.2, (n, 12)), rng.uniform(-2.0, 25.0, (n, 4)),
                rng.normal(0.0, 3.0, (n, 3)))


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("n", [1, 3, 64])
def test_batch_equals_lone_sims_to_the_bit(beam_model, n: int, threads: int) -> None:
    batch = HuskySimBatch(beam_model, n, threads=threads)
    sims = [HuskySim(copy.copy(beam_model)) for _ in range(n)]
    r = _randomisation(n, seed=1)
    _randomise_batch(batch, r)
    batch.set_thrust_time_constant(0.03)
    for k, sim in enumerate(sims):
        _randomise_single(sim, r, k)
        sim.set_thrust_time_constant(0.03)
    batch.reset()
    for sim in sims:
        sim.reset()
    np.testing.assert_array_equal(batch.friction_coefficient(),
                                  [s.friction_coefficient() for s in sims])
    np.testing.assert_array_equal(batch.total_mass_kg, [s.total_mass_kg for s in sims])
    _drive_alike(batch, sims, _Drive(n, seed=2), 20, read_each_step=True)
    assert not batch.diverged().any()
    batch.close()


def test_threads_size_mujocos_batch_pool(beam_model) -> None:
    assert HuskySimBatch(beam_model, 4, threads=1)._batch.nthread == 1
    assert HuskySimBatch(beam_model, 4, threads=2)._batch.nthread == 2
    assert HuskySimBatch(beam_model, 1, threads=2)._batch.nthread == 1  # one robot, one thread


@pytest.mark.parametrize("n", [3, 16])
def test_read_is_the_getters_while_walking_falling_and_flying(beam_model, n: int) -> None:
    batch = HuskySimBatch(beam_model, n)
    batch.reset()
    rng = np.random.default_rng(6)
    touched = in_contact = False
    for k in range(300):
        batch.set_joint_targets(batch.read().joint_positions + rng.normal(0, 0.3, (n, 12)))
        batch.set_thrust(rng.uniform(0, 12, (n, 4)))
        if k % 100 == 60:  # knock them over now and then
            qvel = np.stack([batch.robot(i).data.qvel for i in range(n)])
            qvel[:, :6] += rng.normal(0, 2.0, (n, 6))
            batch.set_velocity(qvel)
        batch.step(5)
        reading = batch.read()
        _assert_reading_is_the_getters(reading, [batch.robot(i) for i in range(n)])
        touched |= bool(reading.trunk_contact.any())
        in_contact |= bool((reading.foot_normal > 0).any())
    assert touched and in_contact  # both contact branches ran


@pytest.mark.parametrize("n", [2, 16])
def test_read_after_a_mass_change_is_the_getters(beam_model, n: int) -> None:
    """The trunk mass scale runs mj_setConst on the robot's model; after forward (as the env's
    reset runs it) or a step the reading is the getters' again."""
    batch = HuskySimBatch(beam_model, n)
    batch.reset()
    batch.step(30)
    mask = np.zeros(n, dtype=bool)
    mask[1] = True
    before = batch.total_mass_kg
    batch.set_trunk_mass_scale(np.full(n, 1.1), mask)
    assert batch.total_mass_kg[1] > before[1] and batch.total_mass_kg[0] == before[0]
    batch.forward(mask)
    _assert_reading_is_the_getters(batch.read(), [batch.robot(i) for i in range(n)])
    batch.set_trunk_mass_scale(np.full(n, 0.9), mask)
    batch.step(3)
    _assert_reading_is_the_getters(batch.read(), [batch.robot(i) for i in range(n)])


def test_reading_is_a_snapshot(beam_model) -> None:
    batch = HuskySimBatch(beam_model, 2)
    batch.reset()
    first = batch.read()
    kept = {name: getattr(first, name).copy() for name in _FIELDS}
    batch.step(20)
    for name in _FIELDS:
        assert np.array_equal(getattr(first, name), kept[name]), name
    with pytest.raises(AttributeError):
        first.time = np.zeros(2)


def test_masked_reset_and_randomisation_touch_only_the_masked_robots(beam_model) -> None:
    n = 4
    template = pickle.dumps(beam_model)
    batch = HuskySimBatch(beam_model, n)
    batch.reset()
    drive = _Drive(n, seed=3)
    for _ in range(10):
        q, thrust, push = drive(batch.read().joint_positions)
        batch.set_joint_targets(q)
        batch.set_thrust(thrust)
        batch.apply_trunk_force(push)
        batch.step(5)
    mask = np.array([False, True, False, True])
    q = np.tile(batch.robot(1).joint_positions(), (n, 1)) + 0.01
    qd = np.full((n, 12), 0.5)
    before = [(pickle.dumps(batch.models[k]), _state(batch.robot(k))) for k in range(n)]
    r = _randomisation(n, seed=4)
    _randomise_batch(batch, r, mask)
    batch.reset(mask)
    batch.set_joint_state(q, qd, mask)
    batch.forward(mask)
    for k in range(n):
        sim = batch.robot(k)
        if not mask[k]:
            assert pickle.dumps(sim.model) == before[k][0], k
            assert np.array_equal(_state(sim), before[k][1]), k
            continue
        alone = HuskySim(copy.copy(beam_model))
        _randomise_single(alone, r, k)
        alone.reset()
        alone.set_joint_state(q[k], qd[k])
        alone.forward()
        assert pickle.dumps(sim.model) == pickle.dumps(alone.model), k
        assert np.array_equal(_state(sim), _state(alone)), k
        assert sim.beam_width() == pytest.approx(r["width"][k])
    friction = batch.friction_coefficient()
    assert friction[0] == friction[2] != friction[1]
    assert pickle.dumps(beam_model) == template  # the template is the robots' copy source only


def test_pickling_mid_run_continues_identically(beam_model) -> None:
    batch = HuskySimBatch(beam_model, 3, threads=2)
    batch.set_friction_scale(np.array([0.7, 1.0, 1.3]))
    batch.reset()
    drive = _Drive(3, seed=5)
    for _ in range(10):
        batch.set_joint_targets(drive(batch.read().joint_positions)[0])
        batch.step(5)
    copy_ = pickle.loads(pickle.dumps(batch))
    assert copy_.threads == 2 and copy_._batch.nthread == 2
    assert copy_._batch.models == copy_.models  # the batch runs on the robots' own models
    drive_a, drive_b = _Drive(3, seed=6), _Drive(3, seed=6)
    for _ in range(20):
        for b, drive in ((batch, drive_a), (copy_, drive_b)):
            q, thrust, push = drive(b.read().joint_positions)
            b.set_joint_targets(q)
            b.set_thrust(thrust)
            b.apply_trunk_force(push)
            b.step(5)
        for k in range(3):
            assert np.array_equal(_state(batch.robot(k)), _state(copy_.robot(k))), k
        a, b = batch.read(), copy_.read()
        for name in _FIELDS:
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
    batch.close()
    copy_.close()


# (setter, values, mask, whether the robots' models agree afterwards): each phase of
# test_robots_share_one_model_while_their_parameters_agree; None masks all robots.
_PHASES = (
    ("set_friction_scale", (1.0, 1.0, 1.0), None, True),
    ("set_trunk_mass_scale", (1.0, 1.0, 1.0), (False, True, False), False),  # 0, 2 as compiled
    ("set_trunk_mass_scale", (1.0, 1.0, 1.0), None, True),
    ("set_thrust_gain", (1.0, 0.9, 1.0), (False, True, False), False),
    ("set_thrust_gain", (0.9, 0.9, 0.9), (True, False, True), True),
    ("set_beam_width", (0.08, 0.08, 0.1), None, False),
    ("set_servo_gain_scale", (1.1, 1.1, 1.1), None, False),  # the widths still differ
    ("set_beam_width", (0.08, 0.08, 0.08), (False, False, True), True),
    ("set_trunk_mass_scale", (1.2, 0.8, 1.0), None, False),
)


def test_robots_share_one_model_while_their_parameters_agree(beam_model) -> None:
    n = 3
    batch = HuskySimBatch(beam_model, n, threads=2)
    sims = [HuskySim(copy.copy(beam_model)) for _ in range(n)]
    assert batch.shares_model  # nothing set: every robot's model is the template's copy
    batch.reset()
    for sim in sims:
        sim.reset()
    drive = _Drive(n, seed=7)
    for setter, values, mask, agree in _PHASES:
        m = None if mask is None else np.array(mask)
        getattr(batch, setter)(np.array(values), m)
        for k, sim in enumerate(sims):
            if m is None or m[k]:
                getattr(sim, setter)(values[k])
        assert batch.shares_model == agree, setter
        if setter == "set_trunk_mass_scale":  # mj_setConst leaves a lone sim at qpos0
            batch.reset()
            for sim in sims:
                sim.reset()
        assert pickle.loads(pickle.dumps(batch)).shares_model == agree
        for k, sim in enumerate(sims):
            assert pickle.dumps(batch.models[k]) == pickle.dumps(sim.model), k
        # mostly mid-run: the batch goes on from its state on other models
        _drive_alike(batch, sims, drive, 4, setter)
        _assert_reading_is_the_getters(batch.read(), sims)
    batch.close()


def test_diverged_flags_only_the_blown_up_robot(beam_model) -> None:
    batch = HuskySimBatch(beam_model, 3, threads=2)
    batch.set_thrust_gain(np.array([1.0, 1e6, 1.0]))
    batch.reset()
    assert not batch.diverged().any()
    full = np.full((3, 4), 20.0)
    batch.set_thrust(full)
    batch.set_thrust_state(full)
    batch.step(5)
    np.testing.assert_array_equal(batch.diverged(), [False, True, False])
    np.testing.assert_array_equal(batch.diverged(), [batch.robot(k).diverged() for k in range(3)])
    batch.reset(np.array([False, True, False]))
    qvel = np.zeros((3, batch.robot(0).model.nv))
    qvel[2, 0] = np.nan  # the state check, besides MuJoCo's warnings
    batch.set_velocity(qvel, np.array([False, False, True]))
    np.testing.assert_array_equal(batch.diverged(), [False, False, True])
    batch.close()


def test_writes_and_clipping(beam_model) -> None:
    batch = HuskySimBatch(beam_model, 2)
    batch.reset()
    batch.set_thrust(np.array([[-5.0, 5.0, 50.0, 0.0], [1.0, 2.0, 3.0, 4.0]]))
    np.testing.assert_array_equal(batch.robot(0).thrust_command(), [0.0, 5.0, 20.0, 0.0])
    np.testing.assert_array_equal(batch.robot(1).thrust_command(), [1.0, 2.0, 3.0, 4.0])
    batch.set_thrust_state(np.array([[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]]))
    np.testing.assert_array_equal(batch.robot(1).data.act[:4], [5.0, 6.0, 7.0, 8.0])
    batch.apply_trunk_force(np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]))
    trunk = batch.robot(1).trunk_id
    np.testing.assert_array_equal(batch.robot(1).data.xfrc_applied[trunk], [4, 5, 6, 0, 0, 0])
    q = np.arange(24.0).reshape(2, 12) * 0.01
    batch.set_joint_targets(q)
    np.testing.assert_array_equal(batch.robot(1).joint_targets(), q[1])
    masked = q + 1.0
    batch.set_joint_targets(masked, np.array([False, True]))
    np.testing.assert_array_equal(batch.robot(0).joint_targets(), q[0])
    np.testing.assert_array_equal(batch.robot(1).joint_targets(), masked[1])


def test_set_controls_writes_what_the_three_setters_write(beam_model) -> None:
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.5, 0.5, (3, 12))
    thrust = rng.uniform(-5.0, 30.0, (3, 4))  # outside [0, max] too: clipped alike
    force = rng.normal(0.0, 5.0, (3, 3))
    one, three = HuskySimBatch(beam_model, 3), HuskySimBatch(beam_model, 3)
    one.reset()
    three.reset()
    one.set_controls(q, thrust, force)
    three.set_joint_targets(q)
    three.set_thrust(thrust)
    three.apply_trunk_force(force)
    for a, b in ((one.robot(k), three.robot(k)) for k in range(3)):
        np.testing.assert_array_equal(a.data.ctrl, b.data.ctrl)
        np.testing.assert_array_equal(a.data.xfrc_applied, b.data.xfrc_applied)
    with pytest.raises(ValueError, match=r"thrust_n must have shape \(3, 4\)"):
        one.set_controls(q, thrust[:2], force)


def _with_blown_up_robot(model: mujoco.MjModel, n: int, k: int) -> HuskySimBatch:
    """A batch of n robots stepped a little, robot k blown up (MuJoCo counted a warning)."""
    batch = HuskySimBatch(model, n)
    batch.reset()
    batch.set_thrust(np.full((n, 4), 7.0))
    batch.step(3)
    qvel = batch._qvel.copy()
    qvel[k] = 1e10
    batch.set_velocity(qvel)
    batch.step(2)
    return batch


def _assert_same_runs(a: HuskySimBatch, b: HuskySimBatch, steps: int = 3) -> None:
    """The same state rows, warnings and derived fields now and after each of ``steps``
    steps."""
    for step in range(steps + 1):
        assert _bits(a._batch.state, b._batch.state), step
        assert _bits(a._batch.warning, b._batch.warning), step
        for k in range(a.n):
            for field in ("sensordata", "xpos", "actuator_force", "qacc"):
                assert _bits(getattr(a.robot(k).data, field),
                             getattr(b.robot(k).data, field)), (step, k, field)
        if step < steps:
            for batch in (a, b):
                batch.step(5)


def test_start_is_mujocos_reset_the_writes_and_forward(beam_model) -> None:
    rng = np.random.default_rng(5)
    n = 4
    mask = np.array([True, False, True, True])
    one, many = (_with_blown_up_robot(beam_model, n, 2) for _ in range(2))
    assert one.diverged()[2] and not one.diverged()[[0, 1, 3]].any()
    standing = one.standing_joint_positions
    alone = HuskySim(copy.copy(beam_model))
    alone.reset()
    np.testing.assert_array_equal(standing, alone.joint_positions())
    q = standing + rng.uniform(-0.01, 0.01, (n, 12))
    qd = rng.uniform(-0.01, 0.01, (n, 12))
    target = rng.uniform(-0.5, 0.5, (n, 12))
    thrust = rng.uniform(-5.0, 30.0, (n, 4))  # outside [0, max] too: the command is clipped
    one.start(q, qd, target, thrust, mask)
    # The reference: MuJoCo's own reset of the batch's robots, then the setters.
    many._batch.reset(np.flatnonzero(mask).astype(np.int32), keyframe=many._keyframe,
                      stage=mujoco.mjtStage.mjSTAGE_NONE)
    many.set_joint_state(q, qd, mask)
    many.set_joint_targets(target, mask)
    many.set_thrust(thrust, mask)
    many.set_thrust_state(thrust, mask)
    many.forward(mask)
    assert not one.diverged().any()
    _assert_same_runs(one, many)
    np.testing.assert_array_equal(one.read().joint_positions, many.read().joint_positions)


def test_bad_arguments_fail_clearly(beam_model) -> None:
    with pytest.raises(ValueError, match="n "):
        HuskySimBatch(beam_model, 0)
    with pytest.raises(ValueError, match="threads"):
        HuskySimBatch(beam_model, 2, threads=0)
    batch = HuskySimBatch(beam_model, 2)
    with pytest.raises(ValueError, match=r"q must have shape \(2, 12\)"):
        batch.set_joint_targets(np.zeros(12))
    with pytest.raises(ValueError, match="mask"):
        batch.reset(np.array([1, 0]))
    with pytest.raises(ValueError, match="scale"):
        batch.set_friction_scale(1.0)
    with pytest.raises(ValueError, match="nstep"):
        batch.step(0)


@pytest.mark.parametrize("randomised", [False, True])
def test_steps_skip_the_sensors_but_the_last_and_restore_the_flags(beam_model,
                                                                   randomised: bool) -> None:
    """The sensors are computed in the last substep alone; every model's flags are as before
    the step, and the readings are a lone sim's that computed them in every substep."""
    n = 3
    batch = HuskySimBatch(beam_model, n)
    sims = [HuskySim(copy.copy(beam_model)) for _ in range(n)]
    if randomised:
        batch.set_friction_scale(np.array([0.7, 1.0, 1.3]))
        for sim, scale in zip(sims, (0.7, 1.0, 1.3), strict=True):
            sim.set_friction_scale(scale)
    assert batch.shares_model is not randomised
    flags = [m.opt.disableflags for m in batch.models]
    batch.reset()
    for sim in sims:
        sim.reset()
    _drive_alike(batch, sims, _Drive(n, seed=9), 10, read_each_step=True)
    assert [m.opt.disableflags for m in batch.models] == flags
    assert not flags[0] & mujoco.mjtDisableBit.mjDSBL_SENSOR


@pytest.mark.parametrize("masked", [False, True])
def test_reset_is_mujocos_reset_to_the_keyframe(beam_model, masked: bool) -> None:
    """State rows, warnings, derived fields and the next steps as after MuJoCo's reset."""
    n = 3
    ours, theirs = (_with_blown_up_robot(beam_model, n, 1) for _ in range(2))
    mask = np.array([False, True, True]) if masked else None
    ours.reset(mask)
    theirs._batch.reset(None if mask is None else np.flatnonzero(mask).astype(np.int32),
                        keyframe=theirs._keyframe)
    _assert_same_runs(ours, theirs)
    assert not ours.diverged()[1:].any()
