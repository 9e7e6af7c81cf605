"""``HuskyBatch``: N Husky robots stepped together; the one implementation behind both envs.

``HuskyEnv`` is a batch of one and ``HuskyVectorEnv`` a batch of N, on the same code: one step
validates the actions once, runs the base thrust controller and the leg pipeline for all robots,
steps MuJoCo (``sim.batch``, C threads), builds one ``Measurement`` and derives observation,
reward, termination and info from it (``envs/task.py``). Each robot draws its randomness from
its own generator, so robot k of a batch equals a single env seeded like it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from husky_gym.compiled import clip, kernel
from husky_gym.control.protocol import ThrustController
from husky_gym.control.roll_pid import RollPID, RollPIDGains
from husky_gym.control.stabilize import Stabilize
from husky_gym.dynamics.allocation import ThrusterAllocation
from husky_gym.dynamics.energy import servo_power_constants
from husky_gym.dynamics.friction import ConeMetricParams, cone_thresholds
from husky_gym.envs import task
from husky_gym.envs.config import EnvConfig
from husky_gym.envs.measurement import Measurement, measure
from husky_gym.envs.observation import ObservationLayout, observation_groups
from husky_gym.locomotion.gaits import gait
from husky_gym.locomotion.pipeline import LegPipeline, capture_offset
from husky_gym.robot import names
from husky_gym.robot.model import build_model
from husky_gym.robot.params import (
    GRAVITY_MPS2,
    FootParams,
    RobotParams,
    SceneParams,
    ThrusterParams,
)
from husky_gym.sim.batch import HuskySimBatch

_GAIT_SCHEDULE_S = 3600.0  # the gait runs far past any episode; truncation ends episodes
# foot_placement="capture": the share of the capture-point offset each landing takes (a whole
# one overshoots: the screen in docs/controllers.md#stepping-mpcstep) and how far inside the edges
# the landings' centres stay (a point foot's radius).
CAPTURE_FRACTION = 0.5
CAPTURE_EDGE_MARGIN_M = 0.015
# The sim's setter of each randomised scale (the beam's width is set as a width).
_SCALE_SETTERS = {"friction": "set_friction_scale", "trunk_mass": "set_trunk_mass_scale",
                  "thrust_gain": "set_thrust_gain", "servo_gain": "set_servo_gain_scale"}


@kernel
def clipped_actions(a):  # pragma: no cover - compiled
    """(N, k) float actions clipped to [-1, 1] and whether every value was finite (the
    step's one check of the actions)."""
    out = np.empty(a.shape)
    finite = True
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            finite = finite and math.isfinite(a[i, j])
            out[i, j] = clip(a[i, j], -1.0, 1.0)
    return out, finite


@kernel
def push_forces(t, push_ends, push_force, dt):  # pragma: no cover - compiled
    """(N, 3) trunk forces of the pushes at sim time t (N,), trusted float arrays: a robot's
    lateral push until it ends, with half a control step of slack (accumulated float time would
    add a step)."""
    force = np.zeros((t.shape[0], 3))
    for i in range(t.shape[0]):
        if t[i] < push_ends[i] - 0.5 * dt:
            force[i, 1] = push_force[i]
    return force


def base_thrust_controller(cfg: EnvConfig, robot: RobotParams, dt: float,
                           n: int) -> ThrustController | None:
    """The controller under the wrench action (None: every EDF idles at ``bias_thrust``)."""
    if cfg.base_thrust == "pid":
        return RollPID(RollPIDGains(), robot.thruster.max_thrust_n, dt, n=n,
                       bias_thrust_n=cfg.bias_thrust)
    if cfg.base_thrust == "stabilize":
        return Stabilize.for_thrusters(robot.thruster, dt, n, cfg.bias_thrust)
    if cfg.base_thrust == "mpc":  # the QP solver loads only for the envs that use it
        from husky_gym.control.thrust_mpc import ThrustMPC

        return ThrustMPC(robot, cfg.bias_thrust, cfg.thrust_lag, control_period_s=dt, n=n)
    return None


@dataclass
class StepState:
    """What lives between steps, per robot (leading axis N)."""

    previous_action: np.ndarray  # (N, k) the last action passed to step
    pending: np.ndarray  # (latency, N, k) actions not yet applied, oldest first
    gait_rate: np.ndarray  # (N,) clock rate of the gait in the last step
    push_force: np.ndarray  # (N,) lateral push, N (signed)
    push_ends: np.ndarray  # (N,) sim time the push stops, s
    next_push: np.ndarray  # (N,) sim time of the next push, s (inf: none)
    speed_command: np.ndarray  # (N,) commanded forward speed, m/s (0: none)
    next_command: np.ndarray  # (N,) sim time the next command is drawn, s (inf: none)
    steps: np.ndarray  # (N,) steps of the episode so far
    failed: np.ndarray  # (N,) bool: the last step ended the episode with a failure
    tracking_sum: np.ndarray  # (N,) sum over the episode's steps of the speed tracking, 0-1

    @classmethod
    def zeros(cls, n: int, action_size: int, latency: int, gait_rate: float) -> StepState:
        return cls(previous_action=np.zeros((n, action_size)),
                   pending=np.zeros((latency, n, action_size)),
                   gait_rate=np.full(n, gait_rate), push_force=np.zeros(n),
                   push_ends=np.zeros(n), next_push=np.full(n, np.inf),
                   speed_command=np.zeros(n), next_command=np.full(n, np.inf),
                   steps=np.zeros(n, dtype=int), failed=np.zeros(n, dtype=bool),
                   tracking_sum=np.zeros(n))

    def clear(self, mask: np.ndarray, gait_rate: float) -> None:
        self.previous_action[mask] = 0.0
        self.pending[:, mask] = 0.0
        self.gait_rate[mask] = gait_rate
        self.push_force[mask] = 0.0
        self.push_ends[mask] = 0.0
        self.next_push[mask] = np.inf
        self.speed_command[mask] = 0.0
        self.next_command[mask] = np.inf
        self.steps[mask] = 0
        self.failed[mask] = False
        self.tracking_sum[mask] = 0.0


class HuskyBatch:
    """N robots of one ``EnvConfig``; see the module doc. ``threads`` steps MuJoCo in C threads.

    ``rngs`` is the list of the N robots' generators; the envs own it and may replace an entry
    when a robot is reseeded.
    """

    def __init__(self, config: EnvConfig, n: int, rngs: list[np.random.Generator],
                 threads: int = 1) -> None:
        self.config = cfg = config
        self.n = n
        self.rngs = rngs
        self.robot = RobotParams(
            foot=FootParams(kind=cfg.feet),
            thruster=ThrusterParams(drag_torque_per_thrust_m=cfg.edf_drag_torque,
                                    tilt_deg=cfg.edf_tilt_deg))
        self.scene = SceneParams(name=cfg.scene, beam_width_m=cfg.beam_width)
        self.sim = HuskySimBatch(build_model(self.robot, self.scene), n, threads=threads)
        self.sim.set_thrust_time_constant(cfg.thrust_lag)
        self.dt = self.sim.timestep * cfg.frame_skip
        self.pipeline = LegPipeline(gait(cfg.gait_name, curve=cfg.gait_curve), self.robot,
                                    self.dt, _GAIT_SCHEDULE_S, n=n,
                                    stance_width_m=cfg.stance_width)
        self.allocation = ThrusterAllocation.from_params(self.robot.thruster,
                                                         yaw=cfg.yaw_wrench)
        self.max_thrust = self.robot.thruster.max_thrust_n
        self.controller = base_thrust_controller(cfg, self.robot, self.dt, n)
        self.cone_params = ConeMetricParams()
        # the measurement's constants, built once (a bundle per step costs a dispatch's worth)
        self._cone_thresholds = cone_thresholds(self.cone_params)
        self._servo_constants = servo_power_constants(self.robot.servo, len(names.JOINTS))
        self._idle = np.full((n, 4), cfg.bias_thrust)
        self._bias_wrench = self.allocation.wrench(self._idle)
        # (Fz, Mx, My[, Mz]) of wrench action 1.
        self.wrench_scale = np.array(cfg.wrench_scale + ((cfg.yaw_torque_scale,)
                                                         if cfg.yaw_wrench else ()), dtype=float)
        self._residual_scale = np.tile(np.asarray(cfg.residual_scale, dtype=float), 4)
        self.on_path = cfg.scene == "beam"
        self.captures = cfg.foot_placement == "capture"
        self._reach = np.zeros(n)  # with captures: how far from the centre line feet may land
        self._support_z = self.scene.support_height_m
        self._stand_z = self.scene.support_height_m + self.robot.stance_height_m
        self.failure_limits = task.FailureLimits.of(
            cfg, self._support_z, self._stand_z + cfg.max_trunk_rise, self.on_path).record()
        """Where a robot's state fails (``task.failure_codes``): a ``FailureLimits`` record."""
        self.reward_weights = task.RewardWeights.of(cfg).record()
        """The reward's scales (``task.reward_terms``): a ``RewardWeights`` record."""
        self.layout = ObservationLayout(observation_groups(cfg.action_size, self.on_path,
                                                           cfg.has_speed_command))
        self.state = StepState.zeros(n, cfg.action_size, cfg.action_latency, cfg.gait_rate)
        self.measured: Measurement | None = None
        self.last_obs = np.zeros((n, self.layout.size))
        self._mu = self.sim.friction_coefficient()
        # The curriculum: each robot's level and what it sets (the env's values without one).
        self.curriculum_level = np.zeros(n, dtype=int)
        self.curriculum_streak = np.zeros(n, dtype=int)  # episodes in a row without a failure
        self.push_scale = np.full(n, cfg.push_scale)
        self.beam_width = np.full(n, cfg.beam_width)
        self.speed_ceiling = np.full(n, cfg.speed_command[1] if cfg.has_speed_command else 0.0)
        # What a reset draws per robot, in this order: the scales of the model parameters.
        ranges = {"friction": cfg.friction_range, "beam_width": cfg.beam_width_range,
                  "trunk_mass": cfg.trunk_mass_range, "thrust_gain": cfg.thrust_gain_range,
                  "servo_gain": cfg.servo_gain_range}
        if cfg.beam_width_range == (1.0, 1.0):  # drawn only when randomised (beam scene)
            del ranges["beam_width"]
        if cfg.curriculum_beam_width is not None:  # the level's width, scaled if randomised
            ranges.setdefault("beam_width", (1.0, 1.0))
        self._draws = tuple((name, float(lo), float(hi)) for name, (lo, hi) in ranges.items())

    # -- reset --------------------------------------------------------------------------------
    def _randomise(self, mask: np.ndarray) -> None:
        """Draw the masked robots' model parameters, each from its own generator in a fixed
        order, and write them to their models."""
        drawn = {name: np.ones(self.n) for name, _, _ in self._draws}
        for i in np.flatnonzero(mask).tolist():
            rng = self.rngs[i]
            for name, low, high in self._draws:
                drawn[name][i] = rng.uniform(low, high)
        sim = self.sim
        for name, low, high in self._draws:
            if name == "beam_width":  # the robot's (curriculum) width, scaled
                sim.set_beam_width(self.beam_width * drawn[name], mask)
            elif (low, high) != (1.0, 1.0):  # a scale fixed at 1 leaves the compiled model
                getattr(sim, _SCALE_SETTERS[name])(drawn[name], mask)
        if self.captures:
            robots = np.flatnonzero(mask)
            self._reach[robots] = np.maximum(
                0.5 * sim.beam_width()[robots] - CAPTURE_EDGE_MARGIN_M, 0.0)

    def reset(self, mask: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        """Start new episodes for the robots in ``mask``; (N, ...) observation and info of every
        robot (the others' rows are their last ones)."""
        cfg = self.config
        robots = np.flatnonzero(mask)
        if cfg.curriculum_levels:
            self._advance_curriculum(robots)
        self._randomise(mask)
        self._mu[robots] = self.sim.friction_coefficient(robots)
        noise = cfg.reset_noise_scale
        rest = self.pipeline.reset(mask)
        # The keyframe stands under the hips; another stance width stands at the gait's rest.
        q, qd = np.zeros((self.n, 12)), np.zeros((self.n, 12))
        standing = self.sim.standing_joint_positions if cfg.stance_width is None else None
        for i in robots.tolist():
            rng = self.rngs[i]
            q[i] = (rest[i] if standing is None else standing) + rng.uniform(-noise, noise, 12)
            qd[i] = rng.uniform(-noise, noise, 12)
        if self.controller is not None:
            self.controller.reset(mask)
        self.state.clear(mask, cfg.gait_rate)
        if cfg.push_magnitude[1] > 0:
            for i in robots:
                self.state.next_push[i] = self.rngs[i].uniform(*cfg.push_interval)
        if cfg.has_speed_command:
            self._draw_commands(robots, np.zeros(len(robots)))
        # The robots start at the keyframe with that joint state; the EDFs spooled up at the
        # bias, the PID's output at zero error too.
        self.sim.start(q, qd, rest, self._idle, mask)
        # Every robot measured at once: the others' rows come out as the bits of their last
        # measurement (the same state, gait and friction), unless a robot not restarted
        # diverged, which keeps its last finite one.
        fresh = self._measure()
        self.measured = (fresh if self.measured is None
                         else fresh.where(mask | ~fresh.sim.diverged, self.measured))
        noise = self._noise(robots)
        if noise is not None:
            drawn, noise = noise, np.zeros((self.n, self.layout.size))
            noise[robots] = drawn
        obs = task.observation(self.measured, self.state.previous_action, self.layout, noise,
                                  self.state.speed_command)
        self.last_obs[robots] = obs[robots]
        info = task.info(self.measured, None, np.zeros(self.n), self._idle.copy(),
                            self.state.gait_rate.copy(), np.zeros(self.n, dtype=int),
                            self.state.speed_command.copy(),
                            self.curriculum_level.astype(np.float64))
        return self.last_obs.copy(), info

    def _advance_curriculum(self, robots: np.ndarray) -> None:
        """Each robot of the index array one level up after ``curriculum_advance_after``
        passed episodes in a row (``curriculum_advance_on``), one down after a failure (nothing
        before its first episode); then the level's parameters."""
        cfg, st = self.config, self.state
        played = st.steps[robots] > 0
        failed = played & st.failed[robots]
        passed = played & ~failed
        if cfg.curriculum_advance_on == "tracking":
            tracking = st.tracking_sum[robots] / np.maximum(st.steps[robots], 1)
            passed &= tracking >= cfg.curriculum_tracking_threshold
        streak = self.curriculum_streak[robots]
        streak = np.where(passed, streak + 1, np.where(played, 0, streak))
        up = streak >= cfg.curriculum_advance_after
        level = np.clip(self.curriculum_level[robots] + up - failed, 0, cfg.curriculum_levels - 1)
        self.curriculum_level[robots] = level
        self.curriculum_streak[robots] = np.where(up, 0, streak)
        f = level / (cfg.curriculum_levels - 1)
        for name, pair in (("beam_width", cfg.curriculum_beam_width),
                           ("push_scale", cfg.curriculum_push_scale),
                           ("speed_ceiling", cfg.curriculum_speed)):
            if pair is not None:
                getattr(self, name)[robots] = pair[0] + (pair[1] - pair[0]) * f

    # -- step ---------------------------------------------------------------------------------
    def check_actions(self, actions: Any) -> np.ndarray:
        """(N, k) float64 actions clipped to [-1, 1]; a ValueError for a wrong shape or NaN."""
        a = np.asarray(actions, dtype=np.float64)
        shape = (self.n, self.config.action_size)
        if a.shape != shape:
            raise ValueError(f"actions must have shape {shape}, got {a.shape}")
        clipped, finite = clipped_actions(a)
        if not finite:
            rows, cols = np.nonzero(~np.isfinite(a))
            raise ValueError("actions must be finite; got NaN or inf at (robot, index) "
                             f"{list(zip(rows.tolist(), cols.tolist()))[:8]} (nothing was "
                             "stepped)")
        return clipped

    def step(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One control step of every robot with checked actions ``a`` (``check_actions``).

        Returns (N, ...) observation, reward, terminated and info.
        """
        cfg, st = self.config, self.state
        if cfg.speed_command_interval is not None:
            t = self.measured.sim.time
            due = np.flatnonzero(t >= st.next_command)
            if due.size:
                self._draw_commands(due, t[due])
        if cfg.action_latency:
            applied = st.pending[0].copy()
            st.pending[:-1] = st.pending[1:]
            st.pending[-1] = a
        else:
            applied = a
        st.gait_rate = (cfg.gait_rate * (1.0 + applied[:, -1]) if cfg.speed_action
                        else np.full(self.n, cfg.gait_rate))
        thrust = self._thrust_command(applied[:, :cfg.wrench_size] if cfg.uses_wrench else None)
        residual = None
        if cfg.uses_residual:
            residual = (applied[:, cfg.residual_slice] * self._residual_scale).reshape(-1, 4, 3)
        # The pipeline's inputs need no checks: clipped actions, the last finite measurement.
        path = self.measured.path
        if self.captures:
            s = self.measured.sim
            capture = CAPTURE_FRACTION * capture_offset(s.com_velocity[:, 1],
                                                        s.com_position[:, 2] - self._support_z)
            targets = self.pipeline.step_trusted(residual, path[:, 0], path[:, 1], st.gait_rate,
                                          s.trunk_rpy[:, 0], self._reach, capture)
        else:
            targets = self.pipeline.step_trusted(residual, path[:, 0], path[:, 1], st.gait_rate)
        self.sim.set_controls(targets, thrust, self._disturbances())
        self.sim.step(cfg.frame_skip)

        fresh = self._measure()
        diverged = fresh.sim.diverged
        any_diverged = bool(diverged.any())
        m = fresh.where(~diverged, self.measured)
        shown = st.previous_action if cfg.previous_action_delay else a
        obs = task.observation(m, shown, self.layout, self._step_noise(diverged),
                                  st.speed_command)
        x_velocity = (m.sim.trunk_position[:, 0]
                      - self.measured.sim.trunk_position[:, 0]) / self.dt
        terms = task.reward_terms(m, x_velocity, a, st.previous_action, self.reward_weights,
                                  st.speed_command)
        failure = task.failure_codes(m, self.failure_limits)
        if any_diverged:  # a diverged robot shows its last state, earns nothing, fails
            obs[diverged] = self.last_obs[diverged]
            x_velocity[diverged] = 0.0
            for value in terms.values():
                value[diverged] = 0.0
            failure[diverged] = task.DIVERGED
        reward = task.total_reward(terms)
        st.steps += 1
        st.failed = failure > 0
        if cfg.curriculum_advance_on == "tracking":  # what the curriculum's advance averages
            error = (x_velocity - st.speed_command) / cfg.tracking_sigma
            st.tracking_sum += np.exp(-error * error)
        info = task.info(m, terms, x_velocity, thrust, st.gait_rate.copy(), failure,
                            st.speed_command.copy(), self.curriculum_level.astype(np.float64))
        if any_diverged:
            info["cost"][diverged] = 0.0
        st.previous_action = a.copy()
        self.measured = m
        self.last_obs = obs
        return obs.copy(), reward, failure > 0, info

    def _thrust_command(self, wrench_action: np.ndarray | None) -> np.ndarray:
        """(N, 4) EDF commands: the base controller's, plus the wrench action through the
        allocation. A zero wrench action leaves the base thrust as it is."""
        if self.controller is None:
            base, base_wrench = self._idle, self._bias_wrench
        else:
            base = self.controller(self.measured.balance())
            base_wrench = None
        if wrench_action is None:
            return base.copy()
        if base_wrench is None:
            base_wrench = self.allocation.wrench(base)
        return self.allocation.allocate(base_wrench + wrench_action * self.wrench_scale)

    def _draw_commands(self, robots: np.ndarray, now: np.ndarray) -> None:
        """New speed commands for the robots of the index array, each from its own generator;
        the next draw after ``speed_command_interval`` from ``now`` (s), or never."""
        cfg, st = self.config, self.state
        for i, t in zip(robots.tolist(), now.tolist()):
            rng = self.rngs[i]
            st.speed_command[i] = rng.uniform(cfg.speed_command[0], self.speed_ceiling[i])
            if cfg.speed_command_interval is not None:
                st.next_command[i] = t + rng.uniform(*cfg.speed_command_interval)

    def _disturbances(self) -> np.ndarray:
        """(N, 3) external force on each trunk this step (pushes, the rope), N, world."""
        cfg, st = self.config, self.state
        t = self.measured.sim.time
        for i in np.flatnonzero(t >= st.next_push):
            rng = self.rngs[i]
            magnitude = rng.uniform(*cfg.push_magnitude) * self.push_scale[i]
            st.push_force[i] = magnitude * rng.choice([-1.0, 1.0])
            st.push_ends[i] = t[i] + rng.uniform(*cfg.push_duration)
            st.next_push[i] = st.push_ends[i] + rng.uniform(*cfg.push_interval)
        force = push_forces(t, st.push_ends, st.push_force, self.dt)
        if cfg.rope_fraction > 0 or cfg.rope_lowering_s > 0:
            force[:, 2] = self._rope_force(t)
        return force

    def _rope_force(self, t: np.ndarray) -> np.ndarray:
        """(N,) upward pull of the support rope at sim time t: its share of the weight (held
        whole at first, lowered to ``rope_fraction`` over ``rope_lowering_s``) and a spring
        about the standing height; a rope only pulls."""
        cfg = self.config
        share = np.full(self.n, cfg.rope_fraction)
        if cfg.rope_lowering_s > 0:
            left = np.maximum(0.0, 1.0 - t / cfg.rope_lowering_s)
            share = share + (1.0 - share) * left
        weight = self.sim.total_mass_kg * GRAVITY_MPS2
        z = self.measured.sim.trunk_position[:, 2]
        return np.maximum(0.0, share * weight + cfg.rope_stiffness * (self._stand_z - z))

    # -- measurement --------------------------------------------------------------------------
    def _measure(self) -> Measurement:
        """The measurement of every robot."""
        return measure(self.sim.read(), self.pipeline.phase, self.pipeline.stance, self._mu,
                       self.max_thrust, self.on_path, self._cone_thresholds,
                       self._servo_constants)

    def _step_noise(self, diverged: np.ndarray) -> np.ndarray | None:
        """(N, obs size) observation noise of a step, drawn for the robots that did not diverge
        (zero rows for those that did); None without noise."""
        if self.config.observation_noise_scale <= 0:
            return None
        kept = np.flatnonzero(~diverged)
        noise = self._noise(kept)
        if len(kept) < self.n:
            drawn, noise = noise, np.zeros((self.n, self.layout.size))
            noise[kept] = drawn
        return noise

    def _noise(self, robots: np.ndarray) -> np.ndarray | None:
        """(len(robots), obs size) observation noise of the robots of the index array, each
        drawn from the robot's own generator; None without noise."""
        scale = self.config.observation_noise_scale
        if scale <= 0:
            return None
        std = self.layout.noise_std * scale
        noise = np.zeros((len(robots), self.layout.size))
        for row, i in enumerate(robots):
            noise[row] = self.rngs[i].normal(0.0, 1.0, self.layout.size) * std
        return noise


__all__ = ["HuskyBatch", "StepState", "base_thrust_controller"]
