"""``HuskySimBatch``: N Husky robots of one model in one process, stepped and read together.

Each robot has its own MjModel copy (domain randomisation changes model fields per robot) and
its own MjData, wrapped in a ``HuskySim``, which stays the per-robot named accessor; the batch
gathers their values into (N, ...) arrays and scatters (N, ...) writes to them. Robot k of a
batch computes exactly what a lone ``HuskySim`` on a copy of the model computes from the same
inputs, to the bit, whatever N and the thread count.

Shapes follow the project's conventions: leading axis N (robots), feet (N, 4, ...) in the order
FR, FL, BR, BL, joints (N, 12) leg-major (HF, HS, knee per leg), thrust (N, 4). Frames as in
``husky_gym.sim.adapter``: "world" is MuJoCo's world frame, "body" the trunk frame.
"""

from __future__ import annotations

import copy
import queue
import threading
import weakref
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from husky_gym.robot import names
from husky_gym.sim.adapter import HuskySim, rpy_of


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


# Robots from which read() sums contacts all at once in numpy (a fixed cost of a few numpy
# calls) rather than robot by robot in Python.
_VECTOR_CONTACTS_MIN = 12


def _step_chunk(chunk: list[tuple[mujoco.MjModel, mujoco.MjData]], nstep: int) -> None:
    step = mujoco.mj_step
    for m, d in chunk:
        step(m, d, nstep=nstep)


def _worker(chunk: list[tuple[mujoco.MjModel, mujoco.MjData]], jobs: queue.SimpleQueue,
            done: queue.SimpleQueue) -> None:
    while True:
        nstep = jobs.get()
        if nstep is None:
            return
        try:
            _step_chunk(chunk, nstep)
        except BaseException as error:  # handed to the caller's thread, which raises it
            done.put(error)
        else:
            done.put(None)


class _StepPool:
    """Persistent threads, each stepping a fixed contiguous chunk of the robots; the calling
    thread steps the first chunk. mj_step releases the GIL, so the chunks run in parallel."""

    def __init__(self, chunks: list[list[tuple[mujoco.MjModel, mujoco.MjData]]]) -> None:
        self._own = chunks[0]
        self._jobs = [queue.SimpleQueue() for _ in chunks[1:]]
        self._done: queue.SimpleQueue = queue.SimpleQueue()
        self._threads = [threading.Thread(target=_worker, args=(chunk, jobs, self._done),
                                          name="husky-sim-step", daemon=True)
                         for chunk, jobs in zip(chunks[1:], self._jobs)]
        for t in self._threads:
            t.start()

    def run(self, nstep: int) -> None:
        for jobs in self._jobs:
            jobs.put(nstep)
        error: BaseException | None = None
        try:
            _step_chunk(self._own, nstep)
        except BaseException as e:
            error = e
        for _ in self._jobs:  # wait for every chunk, also after an error, before returning
            result = self._done.get()
            if error is None:
                error = result
        if error is not None:
            raise error

    def close(self) -> None:
        for jobs in self._jobs:
            jobs.put(None)
        for t in self._threads:
            t.join()


def _index(idx: np.ndarray) -> slice | np.ndarray:
    """A slice where the ids are consecutive (views, cheaper to index), else the ids."""
    idx = np.asarray(idx)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


class HuskySimBatch:
    """N Husky robots of one model: per-robot models and data, stepped on ``threads`` threads.

    ``model`` is the template: each robot runs on its own copy, the template is not changed.
    ``robots[k]`` is robot k's ``HuskySim`` (rendering, single-robot reads). ``threads=1``
    steps the robots in a loop on the calling thread and starts no thread; ``threads > 1``
    starts ``threads - 1`` persistent workers at the first step (``close()`` stops them).
    Threads pay off only with idle cores; ``benchmarks/physics_threads.py`` measures them
    against the loop and against ``mujoco.rollout``. Writes take (N, ...) arrays; operations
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
        self.robots: tuple[HuskySim, ...] = tuple(HuskySim(copy.copy(model))
                                                  for _ in range(self.n))
        self._setup()

    # -- set-up, also after unpickling: ids, cached views of each MjData, scratch rows
    def _setup(self) -> None:
        first = self.robots[0]
        model = first.model
        self._pool: _StepPool | None = None
        self._finalizer: weakref.finalize | None = None
        self._pairs = [(s.model, s.data) for s in self.robots]
        self._trunk = first.trunk_id
        self._root_qpos, self._root_dof = first._root_qpos, first._root_dof
        self._joint_q_cols = _index(first._joint_qpos)
        self._joint_v_cols = _index(first._joint_dof)
        self._thruster_cols, self._foot_cols = _index(first._thrusters), _index(first._foot_sites)
        self._servo_index = _index(first._servos)
        self._thruster_index = _index(first._thrusters)
        self._thrust_act_index = _index(model.actuator_actadr[first._thrusters])
        self._bad_warnings = _index(np.array(first._bad_warnings))
        self._max_thrust = np.stack([s.max_thrust_n for s in self.robots])
        self._sizes = (model.nq, model.nv, model.nu, model.nsite)
        # The sensor block read() copies per robot (see husky_gym.robot.model): foot positions
        # (12), foot velocities (12), CoM position (3) and velocity (3), world frame.
        block = [names.foot_position_sensor(leg) for leg in names.LEGS]
        block += [names.foot_velocity_sensor(leg) for leg in names.LEGS]
        block += [names.SENSOR_COM_POSITION, names.SENSOR_COM_VELOCITY]
        adr = [int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, b)])
               for b in block]
        lo = adr[0]
        if adr != list(range(lo, lo + 3 * len(block), 3)):
            raise ValueError("the model's read sensors are not one block of 3-vectors in order")
        self._sensor_width = 3 * len(block)
        self._read_spec = int(mujoco.mjtState.mjSTATE_TIME | mujoco.mjtState.mjSTATE_QPOS
                              | mujoco.mjtState.mjSTATE_QVEL | mujoco.mjtState.mjSTATE_ACT)
        self._read_size = 1 + model.nq + model.nv + model.na
        self._warning_count = first.data.warning.number.size
        self._foot_of_geom, self._robot_geom = first._foot_of_geom, first._robot_geom
        self._trunk_geom = first._trunk_geom
        # Views into each MjData's fixed-size fields (their memory never moves): the
        # per-robot loop does no attribute look-ups for them.
        self._views = [(s.model, s.data, s, s.data.xmat[self._trunk], s.data.actuator_force,
                        s.data.sensordata[lo:lo + self._sensor_width], s.data.warning.number)
                       for s in self.robots]
        actuators = np.concatenate([first._servos, first._thrusters])
        if sorted(actuators.tolist()) != list(range(model.nu)):
            raise ValueError("the model's actuators are not the 12 servos and 4 EDFs")
        self._control_views = [(s.data.ctrl, s.data.xfrc_applied[self._trunk, :3])
                               for s in self.robots]

    # -- pickling: threads do not pickle; the pool is rebuilt at the next step
    def __getstate__(self) -> dict[str, Any]:
        return {"n": self.n, "threads": self.threads, "robots": self.robots}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._setup()

    def close(self) -> None:
        """Stop the stepping threads (a later step starts them again)."""
        if self._finalizer is not None:
            self._finalizer()
        self._pool = self._finalizer = None

    # -- checks at the public edge: one cheap vectorised test per call
    def _rows(self, name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
        a = np.asarray(value, dtype=np.float64)
        if a.shape != (self.n, *shape):
            raise ValueError(f"{name} must have shape {(self.n, *shape)}, got {a.shape}")
        return a

    def _selected(self, mask: Any) -> list[int]:
        if mask is None:
            return list(range(self.n))
        m = np.asarray(mask)
        if m.dtype != np.bool_ or m.shape != (self.n,):
            raise ValueError(f"mask must be a bool array of shape ({self.n},) or None, got "
                             f"{m.dtype} {m.shape}")
        return np.flatnonzero(m).tolist()

    # -- time and stepping
    @property
    def timestep(self) -> float:
        """Physics step, s (the same for every robot)."""
        return self.robots[0].timestep

    def step(self, nstep: int = 1) -> None:
        """Advance every robot ``nstep`` physics steps."""
        if nstep < 1:
            raise ValueError(f"nstep must be >= 1, got {nstep!r}")
        for s in self.robots:
            s.sensors_current = True  # set before stepping: the step computes them
        if self.threads == 1 or self.n == 1:
            for m, d in self._pairs:
                mujoco.mj_step(m, d, nstep=nstep)
            return
        if self._pool is None:
            parts = min(self.threads, self.n)
            bounds = [self.n * i // parts for i in range(parts + 1)]
            self._pool = _StepPool([self._pairs[a:b] for a, b in zip(bounds, bounds[1:])])
            self._finalizer = weakref.finalize(self, self._pool.close)
        self._pool.run(nstep)

    def reset(self, mask: Any = None) -> None:
        """The masked robots back to the standing keyframe (pose, servo targets, zero thrust,
        no external force), forward dynamics computed."""
        for k in self._selected(mask):
            self.robots[k].reset()

    def forward(self, mask: Any = None) -> None:
        """mj_forward for the masked robots (after writing their state directly)."""
        for k in self._selected(mask):
            mujoco.mj_forward(*self._pairs[k])
            self.robots[k].sensors_current = True

    def diverged(self) -> np.ndarray:
        """(N,) bool: the state is not finite or MuJoCo flagged an unstable step, as
        ``HuskySim.diverged`` (``read().diverged``)."""
        return self.read().diverged

    # -- reading
    def _read_sensor_block(self, sim: HuskySim, row: np.ndarray) -> None:
        """The sensor block's values computed from the data's kinematics, as the getters do:
        for a robot whose sensors do not match them (after mj_setConst)."""
        row[0:12] = sim.foot_positions_world().ravel()
        row[12:24] = sim.foot_velocities_world().ravel()
        row[24:27] = sim.com_position()
        row[27:30] = sim.com_velocity()

    def _contact_sums(self, n: int, contacts: list[tuple[int, Any, Any, Any, Any]]
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``HuskySim.contact_sums`` of every robot at once, from (robot, geom, efc_address,
        frame, efc_force) of the robots with contacts. The same operations on the same values
        in the same order: products per contact, sums per foot in contact order from 0.0
        (bincount adds its weights in order), then the square root of the squared norm.
        ``n``: the robots read (rows of the result)."""
        normal, tangential = np.zeros((n, 4)), np.zeros((n, 4))
        touches = np.zeros(n, dtype=bool)
        if not contacts:
            return normal, tangential, touches
        robot_of, geoms, adrs, frames, forces = zip(*contacts)
        counts = [len(a) for a in adrs]
        owner = np.repeat(np.array(robot_of), counts)
        geom = np.concatenate(geoms)
        adr = np.concatenate(adrs)
        offsets = np.cumsum([0] + [len(f) for f in forces[:-1]])
        force = np.concatenate(forces)
        scene = ~self._robot_geom[geom].all(axis=1)  # not a self-contact
        touches[owner[scene & self._trunk_geom[geom].any(axis=1)]] = True
        foot = self._foot_of_geom[geom].max(axis=1)
        keep = scene & (foot >= 0) & (adr >= 0)
        if not keep.any():
            return normal, tangential, touches
        at = (adr + np.repeat(offsets, counts))[keep]
        frame = np.concatenate(frames)[keep]
        fn, f1, f2 = force[at], force[at + 1], force[at + 2]
        slot = owner[keep] * 4 + foot[keep]
        size = 4 * n
        normal = np.bincount(slot, fn, size).reshape(n, 4)
        tx = np.bincount(slot, f1 * frame[:, 3] + f2 * frame[:, 6], size)
        ty = np.bincount(slot, f1 * frame[:, 4] + f2 * frame[:, 7], size)
        tz = np.bincount(slot, f1 * frame[:, 5] + f2 * frame[:, 8], size)
        tangential = np.sqrt(tx * tx + ty * ty + tz * tz).reshape(n, 4)
        return normal, tangential, touches

    def read(self, robots: np.ndarray | None = None) -> SimReading:
        """Everything the env reads per step, for every robot (or the robots of the index array
        ``robots``, in its order: the reading's rows): one pass over the robots into fresh
        (n, ...) buffers, the fields views or vectorised functions of them (equal, to the bit,
        to ``HuskySim``'s getters). Foot and CoM positions and velocities come from the model's
        sensors, which MuJoCo computes in the forward pass whose kinematics the getters read;
        the contact sums run over the robots' contacts at once."""
        get_state, spec = mujoco.mj_getState, self._read_spec
        views = self._views if robots is None else [self._views[k] for k in robots]
        n, nq = len(views), self._sizes[0]
        state_all = np.empty((n, self._read_size))
        xmat_all, force_all = np.empty((n, 9)), np.empty((n, self._sizes[2]))
        sensor_all = np.empty((n, self._sensor_width))
        warnings_all = np.empty((n, self._warning_count), dtype=np.int64)
        contacts: list[Any] = []
        append = contacts.append
        vector = n >= _VECTOR_CONTACTS_MIN
        for k, (m, d, sim, xmat, force, sensors, warnings) in enumerate(views):
            get_state(m, d, state_all[k], spec)
            xmat_all[k] = xmat
            force_all[k] = force
            warnings_all[k] = warnings
            if sim.sensors_current:
                sensor_all[k] = sensors
            else:
                self._read_sensor_block(sim, sensor_all[k])
            if not vector:
                append(sim.contact_sums())
                continue
            ncon = d.ncon
            if ncon:
                con = d.contact
                append((k, con.geom[:ncon], con.efc_address[:ncon], con.frame[:ncon],
                        d.efc_force))
        if vector:
            normal, tangential, touches = self._contact_sums(n, contacts)
        else:
            normal_l, tangential_l, touches_l = zip(*contacts)
            normal, tangential = np.array(normal_l), np.array(tangential_l)
            touches = np.array(touches_l, dtype=bool)
        a, dof = 1 + self._root_qpos, 1 + nq + self._root_dof
        qpos_all = state_all[:, 1:1 + nq]
        qvel_all = state_all[:, 1 + nq:1 + nq + self._sizes[1]]
        # The same BLAS product as HuskySim.trunk_linvel_body, one robot per slice.
        rotation_t = xmat_all.reshape(n, 3, 3).transpose(0, 2, 1)
        feet = sensor_all[:, :24].reshape(n, 2, 4, 3)
        return SimReading(
            time=state_all[:, 0],
            trunk_position=state_all[:, a:a + 3],
            trunk_rpy=np.array([rpy_of(*q) for q in state_all[:, a + 3:a + 7].tolist()]),
            gravity_body=0.0 - xmat_all[:, 6:9],
            angvel_body=state_all[:, dof + 3:dof + 6],
            linvel_body=np.matmul(rotation_t, state_all[:, dof:dof + 3, None])[..., 0],
            joint_positions=qpos_all[:, self._joint_q_cols],
            joint_velocities=qvel_all[:, self._joint_v_cols],
            joint_torques=force_all[:, self._servo_index],
            thrust=force_all[:, self._thruster_cols],
            foot_positions=feet[:, 0],
            foot_velocities=feet[:, 1],
            foot_normal=normal,
            foot_tangential=tangential,
            trunk_contact=touches,
            com_position=sensor_all[:, 24:27],
            com_velocity=sensor_all[:, 27:30],
            diverged=(warnings_all[:, self._bad_warnings].any(axis=1)
                      | ~np.isfinite(state_all[:, 1:]).all(axis=1)),
        )

    # -- writes, every robot
    def set_joint_targets(self, q: Any, mask: Any = None) -> None:
        """(N, 12) servo position targets, rad, of the masked robots (None: all); MuJoCo
        clamps them to the joint ranges."""
        q, i = self._rows("q", q, (12,)), self._servo_index
        for k in self._selected(mask):
            self._pairs[k][1].ctrl[i] = q[k]

    def set_controls(self, q: Any, thrust_n: Any, force_world: Any) -> None:
        """Every robot's inputs for the next step at once: (N, 12) servo targets (rad), (N, 4)
        EDF commands (N) and (N, 3) trunk forces (N, world), as ``set_joint_targets``,
        ``set_thrust`` and ``apply_trunk_force`` would write them."""
        ctrl = np.empty((self.n, self._sizes[2]))
        ctrl[:, self._servo_index] = self._rows("q", q, (12,))
        ctrl[:, self._thruster_index] = self._thrust_rows(thrust_n)
        f = self._rows("force_world", force_world, (3,))
        for (ctrl_view, force_view), ctrl_row, f_row in zip(self._control_views, ctrl, f):
            ctrl_view[:] = ctrl_row
            force_view[:] = f_row

    def _thrust_rows(self, thrust_n: Any) -> np.ndarray:
        t = self._rows("thrust_n", thrust_n, (4,))
        return np.minimum(np.maximum(t, 0.0), self._max_thrust)

    def set_thrust(self, thrust_n: Any, mask: Any = None) -> None:
        """(N, 4) commanded thrust per EDF, N, clipped to [0, max], of the masked robots
        (None: all); the lag acts on it."""
        t = self._thrust_rows(thrust_n)
        i = self._thruster_index
        for k in self._selected(mask):
            self._pairs[k][1].ctrl[i] = t[k]

    def set_thrust_state(self, thrust_n: Any, mask: Any = None) -> None:
        """(N, 4) lagged thrust itself (as if spooled up), N, of the masked robots."""
        t, i = self._rows("thrust_n", thrust_n, (4,)), self._thrust_act_index
        for k in self._selected(mask):
            self._pairs[k][1].act[i] = t[k]

    def apply_trunk_force(self, force_world: Any) -> None:
        """(N, 3) external force at each trunk's centre of mass, N, world frame, until
        changed."""
        f, trunk = self._rows("force_world", force_world, (3,)), self._trunk
        for (_, d), row in zip(self._pairs, f):
            d.xfrc_applied[trunk, :3] = row

    # -- writes, masked robots
    def set_joint_state(self, q: Any, qd: Any = None, mask: Any = None) -> None:
        """(N, 12) joint angles, rad, and velocities, rad/s (None: zero) of the masked robots;
        call ``forward(mask)`` afterwards for the derived quantities."""
        q = self._rows("q", q, (12,))
        qd = None if qd is None else self._rows("qd", qd, (12,))
        for k in self._selected(mask):
            self.robots[k].set_joint_state(q[k], None if qd is None else qd[k])

    # -- model parameters (domain randomisation), masked robots
    def _each(self, setter: str, name: str, value: Any, mask: Any) -> None:
        """``HuskySim.<setter>(value[k])`` for each masked robot k; value (N,)."""
        values = self._rows(name, value, ())
        for k in self._selected(mask):
            getattr(self.robots[k], setter)(float(values[k]))

    def set_friction_scale(self, scale: Any, mask: Any = None) -> None:
        """(N,) sliding friction of every geom = nominal x scale."""
        self._each("set_friction_scale", "scale", scale, mask)

    def set_trunk_mass_scale(self, scale: Any, mask: Any = None) -> None:
        """(N,) trunk mass and inertia = nominal x scale."""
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
        for s in self.robots:
            s.set_thrust_time_constant(tau_s)

    def friction_coefficient(self) -> np.ndarray:
        """(N,) sliding friction of the feet against the scene."""
        return np.array([s.friction_coefficient() for s in self.robots])

    @property
    def total_mass_kg(self) -> np.ndarray:
        """(N,) whole robot's mass, kg."""
        return np.array([s.total_mass_kg for s in self.robots])
