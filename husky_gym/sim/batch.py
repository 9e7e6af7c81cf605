"""``HuskySimBatch``: N Husky robots of one model in one process, stepped and read together.

The robots run in one ``mujoco.batch.Batch`` (persistent: one MjData per robot, stepped on C
threads): every state field is one (N, ...) array of the batch's state rows and every derived
field one (N, ...) array it fills after each call, so reads and writes are numpy operations on
whole arrays, with no Python per robot. Each robot has its own MjModel copy (domain
randomisation changes model fields per robot), held by a ``HuskySim`` that stays the per-robot
named accessor: ``robot(k)`` copies robot k's MjData into it first. While every robot's model
parameters agree (no randomisation, or the same values set on all), the batch steps every robot
on robot 0's model, equal to the others' to the bit, which keeps one model in cache instead of N
(``benchmarks/model_sharing.py``); the first setter that makes them differ puts each robot back
on its own. Robot k of a batch computes exactly what a lone ``HuskySim`` on a copy of the model
computes from the same inputs, to the bit, whatever N and the thread count.

Shapes follow the project's conventions: leading axis N (robots), feet (N, 4, ...) in the order
FR, FL, BR, BL, joints (N, 12) leg-major (HF, HS, knee per leg), thrust (N, 4). Frames as in
``husky_gym.sim.adapter``: "world" is MuJoCo's world frame, "body" the trunk frame.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import mujoco.batch
import numpy as np

from husky_gym.compiled import clip, kernel
from husky_gym.robot import names
from husky_gym.robot.model import CONTACT_SLOT_SIZE
from husky_gym.sim.adapter import HuskySim, rpy_rows


@dataclass(frozen=True)
class SimReading:
    """What the sim shows of N robots at one instant, each field an (N, ...) float64 array
    (``trunk_contact`` bool) made for this reading (some are views of one buffer made for it):
    later steps and reads do not change it."""

    time: np.ndarray  # (N,) simulation time, s
    trunk_position: np.ndarray  # (N, 3) trunk frame origin, world, m
    trunk_rpy: np.ndarray  # (N, 3) roll, pitch, yaw of the trunk, rad (ZYX)
    gravity_body: np.ndarray  # (N, 3) unit gravity direction, body frame
    angvel_body: np.ndarray  # (N, 3) trunk angular velocity, body frame, rad/s
    linvel_body: np.ndarray  # (N, 3) trunk origin velocity, body frame, m/s
    joint_positions: np.ndarray  # (N, 12) rad
    joint_velocities: np.ndarray  # (N, 12) rad/s
    joint_torques: np.ndarray  # (N, 12) torque each servo applies now, N m
    thrust: np.ndarray  # (N, 4) thrust each EDF produces now (after the lag), N
    foot_positions: np.ndarray  # (N, 4, 3) foot centre points, world, m
    foot_velocities: np.ndarray  # (N, 4, 3) foot centre velocities, world, m/s
    foot_normal: np.ndarray  # (N, 4) total normal force of foot-scene contacts, N
    foot_tangential: np.ndarray  # (N, 4) magnitude of their total tangential force, N
    trunk_contact: np.ndarray  # (N,) bool: trunk or propulsion unit touches the scene
    com_position: np.ndarray  # (N, 3) whole robot's centre of mass, world, m
    com_velocity: np.ndarray  # (N, 3) its velocity, world, m/s
    diverged: np.ndarray  # (N,) bool: state not finite, or MuJoCo flagged an unstable step


def _index(idx: np.ndarray) -> slice | np.ndarray:
    """A slice where the ids are consecutive (views, cheaper to index), else the ids."""
    idx = np.asarray(idx)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


def _sensor_span(model: mujoco.MjModel, sensor_names: list[str]) -> tuple[int, int]:
    """(start, end) of the named sensors' data, which must lie back to back in this order."""
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, n) for n in sensor_names]
    if min(ids) < 0:
        missing = [n for n, i in zip(sensor_names, ids) if i < 0]
        raise ValueError(f"the model lacks the sensors {missing}")
    adr, dim = model.sensor_adr[ids], model.sensor_dim[ids]
    if not np.array_equal(adr[1:], adr[:-1] + dim[:-1]):
        raise ValueError(f"the model's sensors {sensor_names} are not one block in this order")
    return int(adr[0]), int(adr[-1] + dim[-1])


def _physics_columns(state: np.ndarray, time: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
                     act: np.ndarray) -> np.ndarray:
    """[start, stop) of the columns of the state rows that hold time, qpos, qvel and act, which
    MuJoCo's batch stores back to back in this order (one copy reads all four)."""
    fields = (time, qpos, qvel, act)
    start = [(a.ctypes.data - state.ctypes.data) // state.itemsize for a in fields]
    sizes = [1, qpos.shape[1], qvel.shape[1], act.shape[1]]
    if start != [start[0] + sum(sizes[:i]) for i in range(4)]:
        raise ValueError("the batch's state rows do not hold time, qpos, qvel, act in a row")
    return np.array([start[0], start[0] + sum(sizes)])


class _Parameter:
    """What one model setter last wrote on each of N robots: the value's bits, or nothing yet
    (the model as compiled). Robots with the same entry have the same model fields to the bit,
    as the setters compute them from the compiled values and this value alone. ``uniform``:
    every robot has the same entry."""

    def __init__(self, n: int) -> None:
        self.bits = np.zeros(n, dtype=np.uint64)
        self.written = np.zeros(n, dtype=bool)
        self.all_written = False  # stays True once every robot has a value
        self.uniform = True

    def changed(self, robots: np.ndarray, values: np.ndarray) -> np.ndarray:
        """(len(robots),) bool: whether writing ``values`` (float64, one per robot of the
        index array) would change the robot's entry (a robot with the same bits written has
        those model fields already)."""
        return ~self.written[robots] | (self.bits[robots] != values.view(np.uint64))

    def record(self, robots: slice | np.ndarray, values: np.ndarray) -> None:
        """The setter wrote ``values`` (float64, one per robot) on ``robots``."""
        self.bits[robots] = values.view(np.uint64)
        self.written[robots] = True
        if not self.all_written:
            self.all_written = bool(self.written.all())
        self.uniform = (bool((self.bits == self.bits[0]).all()) if self.all_written
                        else not self.written.any())


# The per-robot setters, each a model parameter of its own (set_thrust_time_constant writes all
# robots alike and needs none).
_PARAMETERS = ("set_friction_scale", "set_trunk_mass_scale", "set_thrust_gain",
               "set_servo_gain_scale", "set_beam_width")


@kernel
def _contact_sums(sensors, start, slots, legs, geoms_per_leg, trunk_start,
                  trunk_stop):  # pragma: no cover - compiled
    """Per leg normal force and tangential force magnitude sums, trunk contact and the most
    contacts any foot geom found, from the rows of sensor data: each foot geom's sensor holds
    ``slots`` slots of CONTACT_SLOT_SIZE values (found, force in the contact frame, normal,
    first tangent) from ``start``, geoms in leg order; the trunk's counts in
    [trunk_start, trunk_stop)."""
    n = sensors.shape[0]
    normal, tangential = np.empty((n, legs)), np.empty((n, legs))
    touches = np.empty(n, np.bool_)
    most = 0.0
    for i in range(n):
        for leg in range(legs):
            fn = fx = fy = fz = 0.0
            for g in range(geoms_per_leg):
                base = start + (leg * geoms_per_leg + g) * slots * CONTACT_SLOT_SIZE
                found = sensors[i, base]
                most = max(most, found)
                gn = gx = gy = gz = 0.0
                for j in range(slots):
                    if j < found:
                        c = base + j * CONTACT_SLOT_SIZE
                        f1, f2 = sensors[i, c + 2], sensors[i, c + 3]
                        n0, n1, n2 = sensors[i, c + 4], sensors[i, c + 5], sensors[i, c + 6]
                        a0, a1, a2 = sensors[i, c + 7], sensors[i, c + 8], sensors[i, c + 9]
                        # The second tangent is normal x first tangent, as MuJoCo builds it.
                        gn += sensors[i, c + 1]
                        gx += f1 * a0 + f2 * (n1 * a2 - n2 * a1)
                        gy += f1 * a1 + f2 * (n2 * a0 - n0 * a2)
                        gz += f1 * a2 + f2 * (n0 * a1 - n1 * a0)
                if g == 0:
                    fn, fx, fy, fz = gn, gx, gy, gz
                else:
                    fn, fx, fy, fz = fn + gn, fx + gx, fy + gy, fz + gz
            normal[i, leg] = fn
            tangential[i, leg] = math.sqrt(fx * fx + fy * fy + fz * fz)
        count = 0.0
        for k in range(trunk_start, trunk_stop):
            count += sensors[i, k]
        touches[i] = count > 0
    return normal, tangential, touches, most


@kernel
def _diverged(state, warning, bad):  # pragma: no cover - compiled
    """(n,) bool: a state row (time, qpos, qvel, act) holds a value that is not finite after
    its time, or the robot's count of a warning of ``bad`` (ids into ``warning``'s rows of
    (level, number) pairs) is positive."""
    n = state.shape[0]
    out = np.empty(n, np.bool_)
    for i in range(n):
        flagged = False
        for w in bad:
            flagged = flagged or warning[i, w, 1] > 0
        for j in range(1, state.shape[1]):
            flagged = flagged or not math.isfinite(state[i, j])
        out[i] = flagged
    return out


@kernel
def _reading_rows(state, physics, xmat, trunk, force, sensors, kinematic, quat, warning, bad,
                  contact_start, slots, legs, geoms_per_leg, trunk_start,
                  trunk_stop):  # pragma: no cover - compiled
    """What ``read`` copies and computes from the batch's rows, in one pass: the columns
    [physics[0], physics[1]) of the state rows (time, qpos, qvel, act), the trunk's rotation
    matrix, the actuator forces and the sensors' kinematic block [kinematic[0], kinematic[1])
    as new arrays; roll, pitch, yaw from the quaternion at column ``quat`` of that copy;
    gravity in the body frame; the contact sums (``_contact_sums``) and the divergence flags."""
    n = state.shape[0]
    rows = state[:, physics[0]:physics[1]].copy()
    mat = np.empty((n, 9))
    gravity = np.empty((n, 3))
    for i in range(n):
        for j in range(9):
            mat[i, j] = xmat[i, trunk, j]
        for j in range(3):
            gravity[i, j] = 0.0 - mat[i, 6 + j]
    normal, tangential, touches, most = _contact_sums(sensors, contact_start, slots, legs,
                                                      geoms_per_leg, trunk_start, trunk_stop)
    return (rows, mat, gravity, rpy_rows(rows[:, quat:quat + 4]), force.copy(),
            sensors[:, kinematic[0]:kinematic[1]].copy(), normal, tangential, touches, most,
            _diverged(rows, warning, bad))


def _keyframe_state(model: mujoco.MjModel, key: int) -> np.ndarray:
    """The integration state (``mjSTATE_INTEGRATION``) MuJoCo's reset to keyframe ``key``
    leaves: time, qpos, qvel, act, warm start, controls, applied forces, mocap, ..."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, key)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return state


@kernel
def _start_rows(qpos, qvel, ctrl, act, ids, q_cols, v_cols, servo_cols, thruster_cols,
                act_cols, q, qd, q_target, thrust, max_thrust):  # pragma: no cover - compiled
    """The episode's start of the robots ``ids`` into the batch's rows: joint angles and
    velocities, servo targets, EDF commands clipped to [0, max] and lagged thrust, each
    value (N, ...) row i of its array to the columns named."""
    for i in ids:
        for j in range(q_cols.shape[0]):
            qpos[i, q_cols[j]] = q[i, j]
        for j in range(v_cols.shape[0]):
            qvel[i, v_cols[j]] = qd[i, j]
        for j in range(servo_cols.shape[0]):
            ctrl[i, servo_cols[j]] = q_target[i, j]
        for j in range(thruster_cols.shape[0]):
            ctrl[i, thruster_cols[j]] = clip(thrust[i, j], 0.0, max_thrust[i, j])
            act[i, act_cols[j]] = thrust[i, j]


class HuskySimBatch:
    """N Husky robots of one model: per-robot models, stepped together on ``threads`` threads.

    ``model`` is the template: each robot has its own copy, the template is not changed; while
    the robots' copies are equal (``shares_model``) the batch steps them all on robot 0's.
    ``robot(k)`` is robot k's ``HuskySim`` (named reads, rendering) with its data copied from
    the batch at the call; writes to that data do not reach the batch. ``threads=1`` steps the
    robots on the calling thread; more threads run robots in parallel in C (MuJoCo's batch
    pool, ``close()`` stops it). Threads pay off only with idle cores;
    ``benchmarks/physics_threads.py`` measures them. Writes take (N, ...) arrays; operations
    with a ``mask`` ((N,) bool, None for all) touch only the robots where it is True and leave
    the others bit-for-bit unchanged. ``read()`` changes no state.
    """

    def __init__(self, model: mujoco.MjModel, n: int, threads: int = 1) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n (the number of robots) must be an integer >= 1, got {n!r}")
        if (isinstance(threads, bool) or not isinstance(threads, (int, np.integer))
                or threads < 1):
            raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
        self.n = int(n)
        self.threads = int(threads)
        self._sims: tuple[HuskySim, ...] = tuple(HuskySim(copy.copy(model))
                                                 for _ in range(self.n))
        self._parameters = {name: _Parameter(self.n) for name in _PARAMETERS}
        self._setup(None)

    # -- set-up, also after unpickling: the MuJoCo batch, its bound fields, ids
    def _setup(self, state: np.ndarray | None) -> None:
        first = self._sims[0]
        model = first.model
        actuators = np.concatenate([first.servo_actuators, first.thruster_actuators])
        if sorted(actuators.tolist()) != list(range(model.nu)):
            raise ValueError("the model's actuators are not the 12 servos and 4 EDFs")
        batch = mujoco.batch.Batch(model, self.n, nthread=min(self.threads, self.n),
                                   persistent=True)
        self._batch = batch
        self._shared: bool | None = None
        self._choose_models()
        # Live (N, ...) arrays: state fields are views of the batch's state rows (writes are the
        # robots' inputs and state at the next call), derived fields are refilled by each call.
        self._time, self._qpos, self._qvel, self._act = (
            batch.bind(f) for f in ("time", "qpos", "qvel", "act"))
        self._ctrl, self._xfrc = batch.bind("ctrl"), batch.bind("xfrc_applied")
        self._xmat, self._force = batch.bind("xmat"), batch.bind("actuator_force")
        self._sensordata = batch.bind("sensordata")
        self._physics = _physics_columns(batch.state, self._time, self._qpos, self._qvel,
                                         self._act)
        nq, nv = model.nq, model.nv
        self._qpos_in_state, self._qvel_in_state = slice(1, 1 + nq), slice(1 + nq, 1 + nq + nv)
        self._trunk = first.trunk_id
        self._root_qpos, self._root_dof = first.ids.root_qpos, first.ids.root_dof
        self._root_quat_in_state = 1 + self._root_qpos + 3  # in the rows read() copies
        self._joint_q_cols = _index(first.ids.joint_qpos)
        self._joint_v_cols = _index(first.ids.joint_dof)
        self._servo_index = _index(first.ids.servos)
        self._thruster_index = _index(first.ids.thrusters)
        self._thrust_act_index = _index(model.actuator_actadr[first.ids.thrusters])
        self._bad_warnings = np.array(first.ids.bad_warnings)
        # The same columns as index arrays, for writes to some rows.
        self._joint_q_ids, self._joint_v_ids = first.ids.joint_qpos, first.ids.joint_dof
        self._servo_ids, self._thruster_ids = first.ids.servos, first.ids.thrusters
        self._thrust_act_ids = np.asarray(model.actuator_actadr[first.ids.thrusters])
        self._max_thrust = np.stack([s.max_thrust_n for s in self._sims])
        self._keyframe = first.keyframe_id
        self._standing_q = model.key_qpos[self._keyframe, first.ids.joint_qpos].copy()
        self._standing_state = _keyframe_state(model, self._keyframe)
        if self._standing_state.shape != batch.state.shape[1:]:
            raise ValueError("the batch's state rows are not MuJoCo's integration state")
        self._friction = np.array([s.friction_coefficient() for s in self._sims])
        # The sensor blocks read() copies (see husky_gym.robot.model): foot positions (12),
        # foot velocities (12), CoM position (3) and velocity (3), world frame; then the foot
        # geoms' contact slots and the trunk's and propulsion unit's contact counts.
        kinematic = [names.foot_position_sensor(leg) for leg in names.LEGS]
        kinematic += [names.foot_velocity_sensor(leg) for leg in names.LEGS]
        kinematic += [names.SENSOR_COM_POSITION, names.SENSOR_COM_VELOCITY]
        self._kinematic = np.array(_sensor_span(model, kinematic))
        foot_geoms = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
                      for geoms in first.leg_foot_geoms for g in geoms]
        self._geoms_per_leg = len(foot_geoms) // len(names.LEGS)
        contacts = [names.foot_contact_sensor(g) for g in foot_geoms]
        self._contacts = slice(*_sensor_span(model, contacts))
        self._slots = (self._contacts.stop - self._contacts.start) // (
            len(foot_geoms) * CONTACT_SLOT_SIZE)
        trunk = slice(*_sensor_span(model, [names.SENSOR_TRUNK_CONTACT,
                                            names.SENSOR_PROPULSION_CONTACT]))
        if trunk.stop - trunk.start != 2:
            raise ValueError("the trunk contact sensors must give one count each")
        self._trunk_contacts = trunk
        if state is None:
            batch.reset()
        else:
            batch.state[:] = state
            batch.forward()

    def _choose_models(self) -> None:
        """Step every robot on robot 0's model while all robots' parameters agree, else each on
        its own; MuJoCo's batch reads the models at every call, so edits need no new set-up."""
        shared = all(p.uniform for p in self._parameters.values())
        if shared != self._shared:
            self._batch.set_models(self._sims[0].model if shared
                                   else [s.model for s in self._sims])
            self._shared = shared
            # The options of the models stepped (their flags are the same on every robot).
            self._options = [s.model.opt for s in (self._sims[:1] if shared else self._sims)]

    @property
    def shares_model(self) -> bool:
        """Whether the batch steps every robot on robot 0's model (all models equal)."""
        return bool(self._shared)

    # -- pickling: the models, the state rows; MuJoCo's batch is rebuilt
    def __getstate__(self) -> dict[str, Any]:
        return {"n": self.n, "threads": self.threads, "_sims": self._sims,
                "_parameters": self._parameters, "state": self._batch.state.copy()}

    def __setstate__(self, state: dict[str, Any]) -> None:
        rows = state.pop("state")
        self.__dict__.update(state)
        self._setup(rows)

    def close(self) -> None:
        """Nothing to release early: MuJoCo's batch pool threads sleep between calls (no CPU)
        and end with the batch."""

    # -- checks at the public edge: one cheap vectorised test per call
    def _rows(self, name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
        a = np.asarray(value, dtype=np.float64)
        if a.shape != (self.n, *shape):
            raise ValueError(f"{name} must have shape {(self.n, *shape)}, got {a.shape}")
        return a

    def _selected(self, mask: Any) -> np.ndarray | None:
        """The robot ids of a mask, None for all."""
        if mask is None:
            return None
        m = np.asarray(mask)
        if m.dtype != np.bool_ or m.shape != (self.n,):
            raise ValueError(f"mask must be a bool array of shape ({self.n},) or None, got "
                             f"{m.dtype} {m.shape}")
        return np.flatnonzero(m)

    # -- per-robot access
    def robot(self, k: int) -> HuskySim:
        """Robot k's ``HuskySim``, its MjData a copy of the batch's at this call."""
        sim = self._sims[k]
        self._batch.get_data(k, sim.data)
        sim.sensors_current = True
        return sim

    @property
    def models(self) -> tuple[mujoco.MjModel, ...]:
        """Each robot's MjModel (the batch runs on these, or on the first alone while they are
        equal: edit them through the setters)."""
        return tuple(s.model for s in self._sims)

    # -- time and stepping
    @property
    def timestep(self) -> float:
        """Physics step, s (the same for every robot)."""
        return self._sims[0].timestep

    def step(self, nstep: int = 1) -> None:
        """Advance every robot ``nstep`` physics steps.

        The sensors are read after the last substep alone, so with more than one robot the
        substeps before it skip them (``mjDSBL_SENSOR``): they feed nothing back into the
        dynamics, so the state and the readings are the same to the bit, and the step costs less
        (measured in docs/performance.md). At one robot the second call costs more than the
        sensors it skips."""
        if nstep < 1:
            raise ValueError(f"nstep must be >= 1, got {nstep!r}")
        if nstep == 1 or self.n == 1:
            self._batch.step(nstep=nstep)
            return
        options = self._options
        flags = options[0].disableflags
        for option in options:
            option.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_SENSOR
        try:
            self._batch.step(nstep=nstep - 1)
        finally:
            for option in options:
                option.disableflags = flags
        self._batch.step(nstep=1)

    def reset(self, mask: Any = None, forward: bool = True) -> None:
        """The masked robots back to the standing keyframe (pose, servo targets, zero thrust,
        no external force), forward dynamics computed unless ``forward`` is False (for a reset
        followed by state writes and ``forward``)."""
        ids = self._selected(mask)
        if ids is None or ids.size:
            self._restart(ids)
            if forward:
                self._batch.forward(None if ids is None else ids.astype(np.int32))

    def _restart(self, ids: np.ndarray | None) -> None:
        """The robots ``ids`` (None: all) in the state MuJoCo's reset to the standing keyframe
        leaves: its integration state (time, pose, velocities, controls, applied forces, warm
        start) and no warnings. Written here, since the batch's reset call costs several times
        more after a step has evicted the caches; derived fields follow at the next forward."""
        rows = slice(None) if ids is None else ids
        self._batch.state[rows] = self._standing_state
        self._batch.warning[rows] = 0

    def forward(self, mask: Any = None) -> None:
        """mj_forward for the masked robots (after writing their state directly)."""
        ids = self._selected(mask)
        if ids is None or ids.size:
            self._batch.forward(ids)

    def diverged(self) -> np.ndarray:
        """(N,) bool: the state is not finite or MuJoCo flagged an unstable step, as
        ``HuskySim.diverged`` (``read().diverged``)."""
        return self.read().diverged

    # -- reading
    def _check_contact_slots(self, most: float) -> None:
        """Fail where a foot geom found more contacts than its sensor's slots hold (the sums
        would miss some)."""
        if most > self._slots:
            raise RuntimeError(f"a foot geom has more than the {self._slots} scene contacts its "
                               "contact sensor holds (husky_gym.robot.model."
                               "FOOT_CONTACT_SLOTS)")

    def joint_positions(self) -> np.ndarray:
        """(N, 12) joint angles now, rad."""
        return self._qpos[:, self._joint_q_cols].copy()

    def read(self) -> SimReading:
        """Everything the env reads per step, for every robot, as fresh arrays equal, to the
        bit, to ``HuskySim``'s getters. Foot and CoM positions and velocities and the contact
        forces come from the model's sensors, which MuJoCo computes in the forward pass whose
        kinematics the getters read."""
        (state, trunk_mat, gravity, rpy, force, kinematic, normal, tangential, touches, most,
         diverged) = _reading_rows(
            self._batch.state, self._physics, self._xmat, self._trunk, self._force,
            self._sensordata, self._kinematic, self._root_quat_in_state, self._batch.warning,
            self._bad_warnings, self._contacts.start, self._slots, len(names.LEGS),
            self._geoms_per_leg, self._trunk_contacts.start, self._trunk_contacts.stop)
        self._check_contact_slots(most)
        n = self.n
        qpos, qvel = state[:, self._qpos_in_state], state[:, self._qvel_in_state]
        a, dof = self._root_qpos, self._root_dof
        # The same BLAS product as HuskySim.trunk_linvel_body, one robot per slice.
        rotation_t = trunk_mat.reshape(n, 3, 3).transpose(0, 2, 1)
        feet = kinematic[:, :24].reshape(n, 2, 4, 3)
        return SimReading(
            time=state[:, 0],
            trunk_position=qpos[:, a:a + 3],
            trunk_rpy=rpy,
            gravity_body=gravity,
            angvel_body=qvel[:, dof + 3:dof + 6],
            linvel_body=np.matmul(rotation_t, qvel[:, dof:dof + 3, None])[..., 0],
            joint_positions=qpos[:, self._joint_q_cols],
            joint_velocities=qvel[:, self._joint_v_cols],
            joint_torques=force[:, self._servo_index],
            thrust=force[:, self._thruster_index],
            foot_positions=feet[:, 0],
            foot_velocities=feet[:, 1],
            foot_normal=normal,
            foot_tangential=tangential,
            trunk_contact=touches,
            com_position=kinematic[:, 24:27],
            com_velocity=kinematic[:, 27:30],
            diverged=diverged,
        )

    # -- writes, every robot
    def set_joint_targets(self, q: Any, mask: Any = None) -> None:
        """(N, 12) servo position targets, rad, of the masked robots (None: all); MuJoCo
        clamps them to the joint ranges."""
        self._write(self._ctrl, self._servo_index, self._rows("q", q, (12,)), mask)

    def set_controls(self, q: Any, thrust_n: Any, force_world: Any) -> None:
        """Every robot's inputs for the next step at once: (N, 12) servo targets (rad), (N, 4)
        EDF commands (N) and (N, 3) trunk forces (N, world), as ``set_joint_targets``,
        ``set_thrust`` and ``apply_trunk_force`` would write them."""
        q = self._rows("q", q, (12,))
        thrust = self._thrust_rows(thrust_n)
        f = self._rows("force_world", force_world, (3,))
        self._ctrl[:, self._servo_index] = q
        self._ctrl[:, self._thruster_index] = thrust
        self._xfrc[:, self._trunk, :3] = f

    def _thrust_rows(self, thrust_n: Any) -> np.ndarray:
        t = self._rows("thrust_n", thrust_n, (4,))
        return np.minimum(np.maximum(t, 0.0), self._max_thrust)

    def _write(self, field: np.ndarray, cols: slice | np.ndarray, value: np.ndarray,
               mask: Any) -> None:
        """field[robots, cols] = value[robots] for the masked robots (None: all)."""
        ids = self._selected(mask)
        if ids is None:
            field[:, cols] = value
        else:
            field[ids[:, None], np.arange(field.shape[1])[cols]] = value[ids]

    def set_thrust(self, thrust_n: Any, mask: Any = None) -> None:
        """(N, 4) commanded thrust per EDF, N, clipped to [0, max], of the masked robots
        (None: all); the lag acts on it."""
        self._write(self._ctrl, self._thruster_index, self._thrust_rows(thrust_n), mask)

    def set_thrust_state(self, thrust_n: Any, mask: Any = None) -> None:
        """(N, 4) lagged thrust itself (as if spooled up), N, of the masked robots."""
        self._write(self._act, self._thrust_act_index, self._rows("thrust_n", thrust_n, (4,)),
                    mask)

    def apply_trunk_force(self, force_world: Any) -> None:
        """(N, 3) external force at each trunk's centre of mass, N, world frame, until
        changed."""
        self._xfrc[:, self._trunk, :3] = self._rows("force_world", force_world, (3,))

    # -- writes, masked robots
    def set_joint_state(self, q: Any, qd: Any = None, mask: Any = None) -> None:
        """(N, 12) joint angles, rad, and velocities, rad/s (None: zero) of the masked robots;
        call ``forward(mask)`` afterwards for the derived quantities."""
        q = self._rows("q", q, (12,))
        qd = np.zeros((self.n, 12)) if qd is None else self._rows("qd", qd, (12,))
        self._write(self._qpos, self._joint_q_cols, q, mask)
        self._write(self._qvel, self._joint_v_cols, qd, mask)

    def start(self, q: Any, qd: Any, q_target: Any, thrust_n: Any, mask: Any = None) -> None:
        """Start the masked robots' episodes: each back to the standing keyframe (as
        ``reset``), then (N, 12) joint angles (rad) and velocities (rad/s), (N, 12) servo
        targets (rad) and (N, 4) EDF thrust, commanded and lagged alike (as if spooled up), N,
        written as ``set_joint_state``, ``set_joint_targets``, ``set_thrust`` and
        ``set_thrust_state`` write them, and the forward dynamics computed."""
        q, qd = self._rows("q", q, (12,)), self._rows("qd", qd, (12,))
        q_target = self._rows("q_target", q_target, (12,))
        thrust = self._rows("thrust_n", thrust_n, (4,))
        ids = self._selected(mask)
        if ids is not None and not ids.size:
            return
        self._restart(ids)
        _start_rows(self._qpos, self._qvel, self._ctrl, self._act,
                    np.arange(self.n) if ids is None else ids, self._joint_q_ids,
                    self._joint_v_ids, self._servo_ids, self._thruster_ids, self._thrust_act_ids,
                    q, qd, q_target, thrust, self._max_thrust)
        self._batch.forward(None if ids is None else ids.astype(np.int32))

    @property
    def standing_joint_positions(self) -> np.ndarray:
        """(12,) joint angles of the standing keyframe, rad (what ``reset`` sets; a copy)."""
        return self._standing_q.copy()

    def set_velocity(self, qvel: Any, mask: Any = None) -> None:
        """(N, nv) whole generalised velocity of the masked robots (free joint first)."""
        qvel = self._rows("qvel", qvel, (self._qvel.shape[1],))
        self._write(self._qvel, slice(None), qvel, mask)

    # -- model parameters (domain randomisation), masked robots
    def _each(self, setter: str, name: str, value: Any, mask: Any) -> None:
        """``HuskySim.<setter>(value[k])`` on each masked robot's model whose last value of
        this parameter has other bits (the same value again would write the same fields);
        value (N,). The batch then steps the robots on one model or on their own, as their
        parameters now agree."""
        values = self._rows(name, value, ())
        ids = self._selected(mask)
        if ids is None:
            ids = np.arange(self.n)
        parameter = self._parameters[setter]
        picked = values[ids]
        changed = parameter.changed(ids, picked)
        if not changed.any():  # every robot has these values already
            return
        ids, picked = ids[changed], picked[changed]
        sims = self._sims
        for k, v in zip(ids.tolist(), picked.tolist()):
            getattr(sims[k], setter)(v)
        if setter == "set_friction_scale":
            self._friction[ids] = [sims[k].friction_coefficient() for k in ids.tolist()]
        parameter.record(ids, picked)
        self._choose_models()

    def set_friction_scale(self, scale: Any, mask: Any = None) -> None:
        """(N,) sliding friction of every geom = nominal x scale."""
        self._each("set_friction_scale", "scale", scale, mask)

    def set_trunk_mass_scale(self, scale: Any, mask: Any = None) -> None:
        """(N,) trunk mass and inertia = nominal x scale (derived quantities in the next
        reading follow after ``forward`` or a step)."""
        self._each("set_trunk_mass_scale", "scale", scale, mask)

    def set_thrust_gain(self, gain: Any, mask: Any = None) -> None:
        """(N,) produced thrust = gain x commanded thrust."""
        self._each("set_thrust_gain", "gain", gain, mask)

    def set_servo_gain_scale(self, scale: Any, mask: Any = None) -> None:
        """(N,) servo stiffness and damping = nominal x scale."""
        self._each("set_servo_gain_scale", "scale", scale, mask)

    def set_beam_width(self, width_m: Any, mask: Any = None) -> None:
        """(N,) beam width, m (beam scene only)."""
        self._each("set_beam_width", "width_m", width_m, mask)

    def set_thrust_time_constant(self, tau_s: float) -> None:
        """First-order lag of every EDF of every robot, s; 0 removes the lag."""
        for s in self._sims:
            s.set_thrust_time_constant(tau_s)

    def friction_coefficient(self, robots: np.ndarray | None = None) -> np.ndarray:
        """(N,) sliding friction of the feet against the scene (or of the robots of the index
        array ``robots``), as the models have it since the last ``set_friction_scale``."""
        return self._friction.copy() if robots is None else self._friction[robots]

    def beam_width(self) -> np.ndarray:
        """(N,) beam width, m (beam scene only)."""
        return np.array([s.beam_width() for s in self._sims])

    @property
    def total_mass_kg(self) -> np.ndarray:
        """(N,) whole robot's mass, kg."""
        return np.array([s.total_mass_kg for s in self._sims])
