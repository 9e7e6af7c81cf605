"""``HuskyEnv``: the Husky Carbon walking a Bezier trot, with thrust and foot corrections to learn.

The environment composes the layers below it: the robot model (``robot``), the one MjData
adapter (``sim``), the leg pipeline (``locomotion``), the roll PID (``control``), and thruster
allocation and friction-cone metrics (``dynamics``). It never indexes MjData itself.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from husky_gym.control.roll_pid import (
    RollPID,
    RollPIDGains,
    inverted_pendulum_roll,
    inverted_pendulum_roll_rate,
)
from husky_gym.dynamics.allocation import ThrusterAllocation
from husky_gym.dynamics.friction import ConeMetricParams, cone_metrics_unchecked
from husky_gym.envs.config import EnvConfig
from husky_gym.envs.observation import ObservationLayout, observation_groups
from husky_gym.locomotion.gaits import gait
from husky_gym.locomotion.pipeline import LegPipeline
from husky_gym.robot.model import build_model
from husky_gym.robot.params import GRAVITY_MPS2, RobotParams, SceneParams, ThrusterParams
from husky_gym.sim import HuskySim
from husky_gym.sim.render import display_available

_GAIT_SCHEDULE_S = 3600.0  # the gait runs far past any episode; TimeLimit truncates
_BEAM_DROP_M = 0.05  # a foot this far below the beam top has left the beam
FAILURES = ("physics_diverged", "trunk_low", "trunk_high", "trunk_contact", "roll_limit",
            "left_beam")
REWARD_TERMS = ("forward", "alive", "roll", "cone", "thrust", "action_rate")
_REWARD_KEYS = tuple(f"reward_{name}" for name in REWARD_TERMS)


class HuskyEnv(gym.Env):
    """Husky Carbon on flat ground or a narrow beam; see the README for the full tables.

    ## Action space
    ``Box(-1, 1, (k,))``, scaled inside. ``action_mode="wrench"`` (k = 3): the thruster wrench
    (vertical force Fz, roll torque Mx, pitch torque My in the trunk frame), added to the base
    wrench and scaled by ``wrench_scale``, then mapped to the four EDFs by bounded allocation
    (each EDF in [0, 20] N). ``"residual"`` (k = 12): foot offsets in the hip frames (x, y, z
    per leg, FR FL BR BL) scaled by ``residual_scale`` metres and added to the Bezier gait
    targets before IK. ``"wrench+residual"`` (default, k = 15): both, wrench first. With
    ``speed_action=True`` one more entry comes last: the gait's clock runs at
    ``gait_rate x (1 + a)`` (-1 stops the gait, 0 keeps its speed, 1 doubles it), the channel a
    reference governor (``mpc+erg``) or an agent uses to change the forward-speed reference.

    A zero action is the open-loop gait with the base thrust: with ``base_thrust="none"`` every
    EDF idles at ``bias_thrust`` (5 N by default), with ``"pid"`` the roll PID's thrust, with
    ``"mpc"`` the thrust MPC's (``husky_gym.control.thrust_mpc``, defaults): the wrench action
    is then a residual on top of a model-based controller.

    ## Observation space
    ``Box`` with finite bounds per group (readings beyond them are clipped), float64, groups
    in ``observation_structure`` (units in ``observation_units``): gravity in the trunk frame,
    roll and pitch, angular and linear velocity (trunk frame), 12 joint positions and
    velocities, sin/cos of the gait phase, foot contact flags, produced thrust, the previous
    action, and on the beam the lateral offset and heading relative to the path.

    ## Rewards
    reward = forward + alive + roll + cone + thrust + action_rate, each term in
    ``info["reward_<term>"]``: ``forward_reward_weight`` x forward velocity (m/s),
    ``healthy_reward`` per step, ``-roll_cost_weight`` x roll^2 (rad^2), ``-cone_cost_weight`` x
    sum over feet of the friction-cone cost (utilisation above 0.8 of mu, and slip),
    ``-thrust_cost_weight`` x sum (thrust / max)^2, ``-action_rate_cost_weight`` x
    ||a - a_prev||^2. ``info["cost"]`` is the number of feet violating the cone this step.

    ## Episode end
    Terminated with ``info["failure"]`` (None before) in ``FAILURES``: the state diverged, the trunk fell
    below ``min_trunk_clearance``, rose more than ``max_trunk_rise`` above its standing height
    (the four EDFs can lift 80 N against the robot's 43 N: a walking env is not a flying one),
    trunk or propulsion unit touched the scene, |roll| passed ``max_roll``, or a foot dropped
    off the beam. Truncation at 10 s is the registered TimeLimit.

    ## Version history
    - HuskyWalk-v1, HuskyNarrowPath-v1, HuskyNarrowPathPush-v2: the observation's
      ``previous_action`` is the action passed to the step that produced it (the ids as
      released showed the action of the step before, ``previous_action_delay=1``; they stay
      registered as they were). Every ``info`` has every key, ``failure`` included (None
      while the episode runs); a ``physics_diverged`` step reports the last finite state.
    - v1 (HuskyNarrowPathPush only): pushes of 8-12 N for 0.1 s, which the roll PID survives
      part of the time (v0's 20-30 N for 0.1-0.2 s carry every controller measured off the
      beam). All ids: a push lasts exactly ``push_duration`` (before, one 10 ms step more),
      and the episode ends when the thrust lifts the trunk ``max_trunk_rise`` above its
      standing height (``trunk_high``; before, a policy could fly along the path). Since:
      ``info["roll_error_rate"]``; with ``base_thrust="mpc"`` the MPC uses the lean rate and
      levels the trunk (agents trained on the earlier MPC base need retraining).
    - v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 100}

    def __init__(self, **kwargs: Any) -> None:
        self.config = cfg = EnvConfig.from_kwargs(**kwargs)
        self.robot = RobotParams()
        self.scene = SceneParams(name=cfg.scene, beam_width_m=cfg.beam_width)
        self.sim = HuskySim(build_model(self.robot, self.scene))
        self._check_rendering(cfg)
        self.sim.set_thrust_time_constant(cfg.thrust_lag)
        self.dt = self.sim.timestep * cfg.frame_skip
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self.table = gait(cfg.gait_name)
        self.pipeline = LegPipeline(self.table, self.robot, self.dt, _GAIT_SCHEDULE_S)
        thruster: ThrusterParams = self.robot.thruster
        self.allocation = ThrusterAllocation.from_params(thruster)
        self.max_thrust = thruster.max_thrust_n
        self.pid = RollPID(RollPIDGains(), self.max_thrust, self.dt)
        self.mpc = None
        if cfg.base_thrust == "mpc":  # the QP solver loads only for the envs that use it
            from husky_gym.control.thrust_mpc import ThrustMPC

            self.mpc = ThrustMPC(self.robot, cfg.bias_thrust, cfg.thrust_lag,
                                 control_period_s=self.dt)
        self.cone_params = ConeMetricParams()
        self._bias_wrench = self.allocation.wrench(np.full(4, cfg.bias_thrust))
        self._allocation_matrix_t = self.allocation.matrix.T  # wrench(f) = f @ this
        self._wrench_scale = np.asarray(cfg.wrench_scale, dtype=float)
        self._residual_scale = np.tile(np.asarray(cfg.residual_scale, dtype=float), 4)
        self.on_path = cfg.scene == "beam"
        self._max_trunk_z = (self.scene.support_height_m + self.robot.stance_height_m
                             + cfg.max_trunk_rise)
        self.layout = ObservationLayout(observation_groups(cfg.action_size, self.on_path))
        self.observation_structure = dict(self.layout.structure)
        self.observation_units = dict(self.layout.units)
        self.action_space = spaces.Box(-1.0, 1.0, (cfg.action_size,), dtype=np.float32)
        self.observation_space = spaces.Box(self.layout.low, self.layout.high,
                                            dtype=np.float64)
        self.render_mode = cfg.render_mode
        self._renderer = None
        self._mu = self.sim.friction_coefficient()
        self._reset_state()

    # -- episode bookkeeping ----------------------------------------------------------------
    def _reset_state(self) -> None:
        n = self.config.action_size
        self._previous_action = np.zeros(n)
        self._pending = deque([np.zeros(n)] * self.config.action_latency)
        self._gait_rate = self.config.gait_rate
        self._push_force = 0.0
        self._push_ends = 0.0
        self._next_push = math.inf
        self._last_obs: np.ndarray | None = None

    def _randomise(self) -> None:
        cfg, rng = self.config, self.np_random
        self.sim.set_friction_scale(rng.uniform(*cfg.friction_range))
        if cfg.beam_width_range != (1.0, 1.0):  # drawn only when randomised (beam scene)
            self.sim.set_beam_width(cfg.beam_width * rng.uniform(*cfg.beam_width_range))
        self.sim.set_trunk_mass_scale(rng.uniform(*cfg.trunk_mass_range))
        self.sim.set_thrust_gain(rng.uniform(*cfg.thrust_gain_range))
        self.sim.set_servo_gain_scale(rng.uniform(*cfg.servo_gain_range))
        self._mu = self.sim.friction_coefficient()

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._randomise()
        self.sim.reset()
        noise = self.config.reset_noise_scale
        q = self.sim.joint_positions() + self.np_random.uniform(-noise, noise, 12)
        qd = self.np_random.uniform(-noise, noise, 12)
        self.sim.set_joint_state(q, qd)
        self.sim.set_joint_targets(self.pipeline.reset())
        self.pid.reset()
        if self.mpc is not None:
            self.mpc.reset()
        self._reset_state()
        if self.config.push_magnitude[1] > 0:
            self._next_push = self.np_random.uniform(*self.config.push_interval)
        # The EDFs start spooled up at the bias, the PID's output at zero error too.
        idle = np.full(4, self.config.bias_thrust)
        self.sim.set_thrust(idle)
        self.sim.set_thrust_state(idle)
        self.sim.forward()
        obs, measured = self._observe(self._previous_action)
        self._x_before = measured["position"][0]
        info = self._info(measured, idle)
        if self.render_mode == "human":
            self.render()
        return obs, info

    # -- actions ------------------------------------------------------------------------------
    def _check_action(self, action: Any) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError("action must be finite; got NaN or inf at index "
                             f"{np.flatnonzero(~np.isfinite(a)).tolist()} (the env is unchanged)")
        # np.clip's result for finite values at a third of its call overhead.
        return np.minimum(np.maximum(a, -1.0), 1.0)

    def _roll_error(self, feet: list[list[float]],
                    foot_velocities: np.ndarray) -> tuple[float, float]:
        """Inverted-pendulum roll about the scheduled support feet (all four in flight), and
        its rate (the lean rate: CoM velocity relative to the support's).

        ``feet`` is the (4, 3) foot positions as lists; the mean sums rows in order and then
        divides, as ndarray.mean(axis=0) does.
        """
        stance = self.pipeline.stance.tolist()
        if not any(stance):
            stance = [True] * 4
        support = [f for f, on_ground in zip(feet, stance) if on_ground]
        n = len(support)
        x, y, z = support[0]
        for fx, fy, fz in support[1:]:
            x += fx
            y += fy
            z += fz
        point = (x / n, y / n, z / n)
        com = self.sim.com_position()
        support_velocity = foot_velocities[np.asarray(stance)].mean(axis=0)
        return (inverted_pendulum_roll(com, point),
                inverted_pendulum_roll_rate(com, self.sim.com_velocity(), point,
                                            support_velocity))

    def _base_thrust(self) -> np.ndarray:
        """Base EDF thrust for the state last observed (the state the step starts from)."""
        mode, m = self.config.base_thrust, self._measured
        if mode == "pid":
            return self.pid(m["roll_error"], m["angular_velocity"][0])
        if mode == "mpc":
            w = m["angular_velocity"]
            z = self.mpc.state(m["roll_error"], m["rpy"][1], m["roll_error_rate"], w[1],
                               m["thrust"])
            return self.mpc.thrust(z, m["rpy"][0])
        return np.full(4, self.config.bias_thrust)

    def _thrust_command(self, wrench_action: np.ndarray | None) -> np.ndarray:
        base = self._base_thrust()
        if wrench_action is None:
            return base
        # The bias wrench is a constant; allocation.wrench would recompute it, validated.
        base_wrench = (self._bias_wrench if self.config.base_thrust == "none"
                       else base @ self._allocation_matrix_t)
        # The wrench is finite by construction (clipped action): skip the validation.
        return self.allocation.allocate_unchecked(base_wrench + wrench_action * self._wrench_scale)

    @staticmethod
    def _path_pose(position: list[float], yaw: float) -> tuple[float, float]:
        """Lateral offset from the beam's centre line (world y = 0) and heading along it."""
        return position[1], yaw

    def _apply_disturbances(self) -> None:
        cfg, t = self.config, self.sim.time
        if t >= self._next_push:
            magnitude = self.np_random.uniform(*cfg.push_magnitude)
            self._push_force = magnitude * self.np_random.choice([-1.0, 1.0])
            self._push_ends = t + self.np_random.uniform(*cfg.push_duration)
            self._next_push = self._push_ends + self.np_random.uniform(*cfg.push_interval)
        # Half a control step of slack: accumulated float time would otherwise add a step.
        lateral = self._push_force if t < self._push_ends - 0.5 * self.dt else 0.0
        rope = 0.0
        if cfg.rope_fraction > 0:
            z0 = self.scene.support_height_m + self.robot.stance_height_m
            weight = self.sim.total_mass_kg * GRAVITY_MPS2
            rope = max(0.0, cfg.rope_fraction * weight
                       + cfg.rope_stiffness * (z0 - self.sim.trunk_position()[2]))
        self.sim.apply_trunk_force(np.array([0.0, lateral, rope]))

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = self._check_action(action)
        self._pending.append(a)
        applied = self._pending.popleft()
        cfg = self.config
        wrench_action = applied[:3] if cfg.uses_wrench else None
        residual = None
        if cfg.uses_residual:
            residual = (applied[cfg.residual_slice] * self._residual_scale).reshape(4, 3)
        self._gait_rate = cfg.gait_rate * (1.0 + applied[-1]) if cfg.speed_action \
            else cfg.gait_rate
        thrust = self._thrust_command(wrench_action)
        self.sim.set_thrust(thrust)
        offset, heading = self._measured["path"]
        # Residual and path are finite by construction: the pipeline's unchecked path.
        self.sim.set_joint_targets(self.pipeline.step_unchecked(residual, offset, heading,
                                                                self._gait_rate))
        self._apply_disturbances()
        self.sim.step(cfg.frame_skip)

        if self.sim.diverged():
            return self._diverged(a, thrust)
        obs, measured = self._observe(self._previous_action if cfg.previous_action_delay
                                      else a)
        x_after = measured["position"][0]
        x_velocity = (x_after - self._x_before) / self.dt
        self._x_before = x_after
        metrics = measured["cone"]
        thrust_fraction = measured["thrust_fraction"]
        # forward stays a numpy scalar, as when positions were read as arrays: info keeps its types.
        terms = {
            "forward": cfg.forward_reward_weight * np.float64(x_velocity),
            "alive": cfg.healthy_reward,
            "roll": -cfg.roll_cost_weight * measured["rpy"][0] ** 2,
            "cone": -cfg.cone_cost_weight * float(metrics.cost.sum()),
            "thrust": -cfg.thrust_cost_weight * float(np.sum(thrust_fraction ** 2)),
            "action_rate": -cfg.action_rate_cost_weight * float(
                np.sum((a - self._previous_action) ** 2)),
        }
        reward = 0.0
        for name in REWARD_TERMS:
            reward += terms[name]
        self._previous_action = a
        failure = self._failure(measured)
        info = self._info(measured, thrust, terms, x_velocity, failure)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), failure is not None, False, info

    def _diverged(self, action: np.ndarray,
                  thrust_command: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """End the episode cleanly: the last finite observation and measurements, zero reward,
        the reason in info (which has every key, as on any other step)."""
        self._previous_action = action
        info = self._info(self._measured, thrust_command, failure="physics_diverged")
        info["cost"] = 0.0
        return self._last_obs.copy(), 0.0, True, False, info

    # -- measurement ---------------------------------------------------------------------------
    def _observe(self, previous_action: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        """Observation and the step's measurements, each read from the sim once."""
        sim = self.sim
        normal, tangential, trunk_contact = sim.scan_contacts()
        # Forces and velocities come from the sim, finite (diverged states end before this).
        foot_velocities = sim.foot_velocities_world()
        metrics = cone_metrics_unchecked(normal, tangential, foot_velocities, self._mu,
                                         self.cone_params)
        rpy = sim.trunk_rpy()
        roll, pitch, yaw = rpy.tolist()
        position = sim.trunk_position().tolist()
        angular_velocity = sim.trunk_angvel_body()
        path = self._path_pose(position, yaw) if self.on_path else (0.0, 0.0)
        phase = 2.0 * math.pi * self.pipeline.phase
        thrust = sim.thrust()
        thrust_fraction = thrust / self.max_thrust
        parts = (
            sim.gravity_body(),
            (roll, pitch),
            angular_velocity,
            sim.trunk_linvel_body(),
            sim.joint_positions(),
            sim.joint_velocities(),
            (math.sin(phase), math.cos(phase)),
            metrics.in_contact,
            thrust_fraction,
            previous_action,
        )
        if self.on_path:
            parts += (path,)
        obs = self.layout.pack(parts)
        if self.config.observation_noise_scale > 0:
            obs = obs + self.np_random.normal(0.0, 1.0, obs.shape) * (
                self.layout.noise_std * self.config.observation_noise_scale)
        obs = self.layout.clip(obs)
        self._last_obs = obs
        feet = sim.foot_positions_world().tolist()
        roll_error, roll_error_rate = self._roll_error(feet, foot_velocities)
        self._measured = {"rpy": rpy, "cone": metrics, "normal": normal, "path": path,
                          "angular_velocity": angular_velocity, "roll_error": roll_error,
                          "roll_error_rate": roll_error_rate, "position": position,
                          "feet": feet, "trunk_contact": trunk_contact, "thrust": thrust,
                          "thrust_fraction": thrust_fraction}
        return obs.copy(), self._measured

    def _failure(self, measured: dict[str, Any]) -> str | None:
        support = self.scene.support_height_m
        z = measured["position"][2]
        if z < support + self.config.min_trunk_clearance:
            return "trunk_low"
        if z > self._max_trunk_z:
            return "trunk_high"
        if measured["trunk_contact"]:
            return "trunk_contact"
        if abs(measured["rpy"][0]) > self.config.max_roll:
            return "roll_limit"
        if self.on_path and min(f[2] for f in measured["feet"]) < support - _BEAM_DROP_M:
            return "left_beam"
        return None

    def _info(self, measured: dict[str, Any], thrust_command: np.ndarray,
              terms: dict[str, float] | None = None, x_velocity: float = 0.0,
              failure: str | None = None) -> dict[str, Any]:
        metrics = measured["cone"]
        position = measured["position"]
        if terms is None:
            info: dict[str, Any] = dict.fromkeys(_REWARD_KEYS, 0.0)
        else:
            info = {key: terms[name] for key, name in zip(_REWARD_KEYS, REWARD_TERMS)}
        info.update(
            cost=float(metrics.violation.sum()),
            x_position=position[0],
            y_position=position[1],
            x_velocity=float(x_velocity),
            roll=float(measured["rpy"][0]),
            roll_error=measured["roll_error"],
            roll_error_rate=measured["roll_error_rate"],
            cone_utilisation=metrics.utilisation.copy(),
            foot_slip=metrics.slip_speed.copy(),
            foot_normal_force=measured["normal"].copy(),
            thrust=measured["thrust"].copy(),
            thrust_command=np.asarray(thrust_command, dtype=np.float64).copy(),
            gait_phase=self.pipeline.phase,
            gait_rate=float(self._gait_rate),
            stance=self.pipeline.stance.copy(),
            failure=failure,
        )
        return info

    # -- rendering -------------------------------------------------------------------------------
    def _check_rendering(self, cfg: EnvConfig) -> None:
        """Declare the render modes that work on this machine and check the camera and size,
        so that a bad option fails at ``make`` and not in OpenGL at the first frame."""
        modes = list(self.metadata["render_modes"])
        if not display_available():
            modes.remove("human")  # a window needs a display; offscreen modes do not
            if cfg.render_mode == "human":
                raise ValueError("render_mode='human' opens a window and needs a display "
                                 "(DISPLAY or WAYLAND_DISPLAY); none is set. Use "
                                 "render_mode='rgb_array' for frames or videos.")
        self.metadata = {**self.metadata, "render_modes": modes}
        cameras = self.sim.camera_names()
        if cfg.camera_name is not None and cfg.camera_name not in cameras:
            raise ValueError(f"camera_name must be one of {cameras} or None (MuJoCo's free "
                             f"camera), got {cfg.camera_name!r}")
        self.sim.ensure_offscreen_size(cfg.width, cfg.height)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make()")
            return None
        if self._renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            self._renderer = MujocoRenderer(self.sim.model, self.sim.data,
                                            width=self.config.width, height=self.config.height,
                                            camera_name=self.config.camera_name)
        return self._renderer.render(self.render_mode)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- pickling: the renderer holds an OpenGL context and is rebuilt on demand ------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state
