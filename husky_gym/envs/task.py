"""What a step gives back, for N robots: observation, reward terms, termination and info.

Pure functions of the step's ``Measurement`` and the env's named state; no hidden state. Every
array has the leading axis N; a single env reads row 0.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from husky_gym import compiled
from husky_gym.compiled import kernel, maximum, minimum
from husky_gym.dynamics.friction import ConeMetricParams
from husky_gym.envs.config import EnvConfig
from husky_gym.envs.measurement import Measurement
from husky_gym.envs.observation import ObservationLayout

FAILURES = ("physics_diverged", "trunk_low", "trunk_high", "trunk_contact", "roll_limit",
            "left_beam")
REWARD_TERMS = ("forward", "alive", "roll", "cone", "thrust", "action_rate", "tracking")
REWARD_KEYS = tuple(f"reward_{name}" for name in REWARD_TERMS)
# failure codes: 0 = none, i + 1 = FAILURES[i]; as an object array of names (None = none)
FAILURE_NAMES = np.array((None, *FAILURES), dtype=object)
DIVERGED = 1 + FAILURES.index("physics_diverged")
BEAM_DROP_M = 0.05  # a foot this far below the beam top has left the beam


class ObservationParts(NamedTuple):
    """The (N, ...) arrays an observation is assembled from, in ``observation_groups`` order:
    gravity in the body frame, roll-pitch-yaw (roll and pitch are used), angular and linear
    velocity in the body frame, joint angles and velocities, sin and cos of the gait phase
    (N,), feet in contact (bool), thrust fractions, the previous action, then ``path`` and
    ``speed`` ((N, 1) speed command, m/s), each (0, 0) where the layout has no such group."""

    gravity: np.ndarray
    rpy: np.ndarray
    angvel: np.ndarray
    linvel: np.ndarray
    joint_q: np.ndarray
    joint_v: np.ndarray
    sin_phase: np.ndarray
    cos_phase: np.ndarray
    contact: np.ndarray
    thrust: np.ndarray
    previous: np.ndarray
    path: np.ndarray
    speed: np.ndarray


def observation_parts(m: Measurement, previous_action: np.ndarray, layout: ObservationLayout,
                      speed_command: np.ndarray | None = None) -> ObservationParts:
    """What ``observation`` assembles, taken from the measurement."""
    s = m.sim
    phase = 2.0 * np.pi * m.gait_phase
    none = np.empty((0, 0))
    return ObservationParts(
        s.gravity_body, s.trunk_rpy, s.angvel_body, s.linvel_body, s.joint_positions,
        s.joint_velocities, np.sin(phase), np.cos(phase), m.cone.in_contact, m.thrust_fraction,
        previous_action, m.path if "path" in layout.structure else none,
        speed_command[:, None] if "speed_command" in layout.structure else none)


def observation(m: Measurement, previous_action: np.ndarray, layout: ObservationLayout,
                noise: np.ndarray | None = None,
                speed_command: np.ndarray | None = None) -> np.ndarray:
    """(N, layout.size) observations in layout order, noise added, clipped to the bounds;
    ``speed_command`` (N,) m/s where the layout has it."""
    return _observation_rows(observation_parts(m, previous_action, layout, speed_command),
                             np.empty((0, 0)) if noise is None else noise, layout.low,
                             layout.high)


@kernel
def _copy_row(out, i, col, values):  # pragma: no cover - compiled
    """Row i of values (N, k) into out[i, col:col + k]; the next column."""
    for j in range(values.shape[1]):
        out[i, col + j] = values[i, j]
    return col + values.shape[1]


@kernel
def _observation_rows(parts, noise, low, high):  # pragma: no cover - compiled
    """The observation rows in the order of ``observation_groups``: each group's values (roll
    and pitch of ``rpy``; contacts as 0 / 1), ``path`` and ``speed`` only where not empty,
    plus ``noise`` where not empty, clipped to [low, high] as ``ObservationLayout.clip``
    does."""
    gravity, rpy, angvel, linvel, joint_q, joint_v, sin_phase, cos_phase, contact, thrust, \
        previous, path, speed = parts
    n = gravity.shape[0]
    size = (13 + joint_q.shape[1] + joint_v.shape[1] + contact.shape[1] + thrust.shape[1]
            + previous.shape[1] + path.shape[1] + speed.shape[1])
    if size != low.shape[0]:
        raise ValueError("the observation's groups do not fill its layout")
    out = np.empty((n, size))
    for i in range(n):
        col = _copy_row(out, i, 0, gravity)
        out[i, col], out[i, col + 1] = rpy[i, 0], rpy[i, 1]
        col = _copy_row(out, i, col + 2, angvel)
        col = _copy_row(out, i, col, linvel)
        col = _copy_row(out, i, col, joint_q)
        col = _copy_row(out, i, col, joint_v)
        out[i, col], out[i, col + 1] = sin_phase[i], cos_phase[i]
        col += 2
        for j in range(contact.shape[1]):
            out[i, col + j] = 1.0 if contact[i, j] else 0.0
        col = _copy_row(out, i, col + contact.shape[1], thrust)
        col = _copy_row(out, i, col, previous)
        col = _copy_row(out, i, col, path)
        _copy_row(out, i, col, speed)
        for j in range(size):
            v = out[i, j] + noise[i, j] if noise.shape[0] else out[i, j]
            out[i, j] = minimum(maximum(v, low[j]), high[j])
    return out


class RewardWeights(NamedTuple):
    """The reward's scales (``EnvConfig``'s ``*_weight``, ``healthy_reward``,
    ``tracking_sigma``): what the reward kernel (as its ``record``) and its reference form
    read."""

    has_command: bool
    forward: float
    healthy: float
    roll: float
    cone: float
    thrust: float
    action_rate: float
    tracking: float
    tracking_sigma: float

    @classmethod
    def of(cls, cfg: EnvConfig) -> RewardWeights:
        return cls(cfg.has_speed_command, cfg.forward_reward_weight, cfg.healthy_reward,
                   cfg.roll_cost_weight, cfg.cone_cost_weight, cfg.thrust_cost_weight,
                   cfg.action_rate_cost_weight, cfg.tracking_reward_weight, cfg.tracking_sigma)

    def record(self) -> np.ndarray:
        """These weights as the record ``reward_terms`` takes (``compiled.record``)."""
        return compiled.record(self)


def reward_terms(m: Measurement, x_velocity: np.ndarray, action: np.ndarray,
                 previous_action: np.ndarray, weights: np.ndarray,
                 speed_command: np.ndarray) -> dict[str, np.ndarray]:
    """Each reward term, already scaled (costs negative), (N,) arrays keyed by REWARD_TERMS;
    ``weights`` a ``RewardWeights.record()``, ``speed_command`` (N,) m/s (unused without a
    command)."""
    rows = _reward_rows(x_velocity, m.sim.trunk_rpy[:, 0], m.cone.cost, m.thrust_fraction,
                        action, previous_action, speed_command, weights)
    return dict(zip(REWARD_TERMS, rows))


_TERMS = len(REWARD_TERMS)


@kernel
def _row_sum(x, i):  # pragma: no cover - compiled
    """Row i of x summed from its first column on, in column order."""
    total = x[i, 0]
    for j in range(1, x.shape[1]):
        total += x[i, j]
    return total


@kernel
def _reward_rows(x_velocity, roll, cone_cost, thrust_fraction, action, previous_action,
                 speed_command, weights):  # pragma: no cover - compiled
    """(len(REWARD_TERMS), N): each term of each robot, in REWARD_TERMS order, with the
    weights of the record ``weights`` (a ``RewardWeights.record()``)."""
    w = weights[0]
    has_command, forward_weight, healthy, roll_weight = w.has_command, w.forward, w.healthy, w.roll
    cone_weight, thrust_weight, action_rate_weight = w.cone, w.thrust, w.action_rate
    tracking_weight, tracking_sigma = w.tracking, w.tracking_sigma
    n = x_velocity.shape[0]
    out = np.empty((_TERMS, n))
    for i in range(n):
        # Sums from the first column on, in column order.
        thrust = thrust_fraction[i, 0] * thrust_fraction[i, 0]
        for j in range(1, thrust_fraction.shape[1]):
            thrust += thrust_fraction[i, j] * thrust_fraction[i, j]
        d = action[i, 0] - previous_action[i, 0]
        rate = d * d
        for j in range(1, action.shape[1]):
            d = action[i, j] - previous_action[i, j]
            rate += d * d
        out[0, i] = forward_weight * x_velocity[i]
        out[1, i] = healthy
        out[2, i] = -roll_weight * (roll[i] * roll[i])
        out[3, i] = -cone_weight * _row_sum(cone_cost, i)
        out[4, i] = -thrust_weight * thrust
        out[5, i] = -action_rate_weight * rate
        if has_command:
            error = (x_velocity[i] - speed_command[i]) / tracking_sigma
            out[6, i] = tracking_weight * math.exp(-error * error)
        else:
            out[6, i] = 0.0
    return out


def total_reward(terms: dict[str, np.ndarray]) -> np.ndarray:
    """The sum of the terms in REWARD_TERMS order (the order info reports them in)."""
    return _total(tuple(np.ascontiguousarray(terms[name], dtype=np.float64)
                        for name in REWARD_TERMS))


@kernel
def _total(terms):  # pragma: no cover - compiled
    reward = terms[0].copy()
    for k in range(1, len(terms)):
        for i in range(reward.shape[0]):
            reward[i] += terms[k][i]
    return reward


class FailureLimits(NamedTuple):
    """Where a state fails (``FAILURES``): the trunk's height limits ``min_z`` and ``max_z`` [m,
    world], the largest |roll| ``max_roll`` [rad] and, on a path (``on_path``), the lowest a foot
    may be, ``min_foot_z`` [m, world]."""

    min_z: float
    max_z: float
    max_roll: float
    on_path: bool
    min_foot_z: float

    @classmethod
    def of(cls, cfg: EnvConfig, support_height_m: float, max_trunk_z_m: float,
           on_path: bool) -> FailureLimits:
        """The limits of a scene whose support surface is at ``support_height_m`` [m]: the
        trunk ``min_trunk_clearance`` above it, a foot ``BEAM_DROP_M`` below it."""
        return cls(support_height_m + cfg.min_trunk_clearance, max_trunk_z_m, cfg.max_roll,
                   on_path, support_height_m - BEAM_DROP_M)

    def record(self) -> np.ndarray:
        """These limits as the record ``failure_codes`` takes (``compiled.record``)."""
        return compiled.record(self)


def failure_codes(m: Measurement, limits: np.ndarray) -> np.ndarray:
    """(N,) failure code of each robot's state (0: none), first match in FAILURES order;
    ``limits`` a ``FailureLimits.record()``."""
    return _failure_rows(m.sim.trunk_position[:, 2], m.sim.trunk_contact, m.sim.trunk_rpy[:, 0],
                         m.sim.foot_positions[:, :, 2], limits)


_LOW, _HIGH, _CONTACT, _ROLL, _LEFT = (1 + FAILURES.index(name) for name in
                                       ("trunk_low", "trunk_high", "trunk_contact",
                                        "roll_limit", "left_beam"))


@kernel
def _failure_rows(z, trunk_contact, roll, foot_z, limits):  # pragma: no cover - compiled
    c = limits[0]
    min_z, max_z, max_roll, on_path, min_foot_z = c.min_z, c.max_z, c.max_roll, c.on_path, \
        c.min_foot_z
    n = z.shape[0]
    codes = np.zeros(n, np.int64)
    for i in range(n):
        lowest = foot_z[i, 0]
        for k in range(1, foot_z.shape[1]):
            lowest = min(lowest, foot_z[i, k])
        if z[i] < min_z:
            codes[i] = _LOW
        elif z[i] > max_z:
            codes[i] = _HIGH
        elif trunk_contact[i]:
            codes[i] = _CONTACT
        elif abs(roll[i]) > max_roll:
            codes[i] = _ROLL
        elif on_path and lowest < min_foot_z:
            codes[i] = _LEFT
    return codes


def info(m: Measurement, terms: dict[str, np.ndarray] | None, x_velocity: np.ndarray,
         thrust_command: np.ndarray, gait_rate: np.ndarray, failure: np.ndarray,
         speed_command: np.ndarray, curriculum_level: np.ndarray) -> dict[str, Any]:
    """The info of N robots as a dict of (N, ...) arrays; every key on every step."""
    n = m.n
    out: dict[str, Any] = {key: (np.zeros(n) if terms is None else terms[name])
                           for key, name in zip(REWARD_KEYS, REWARD_TERMS)}
    s = m.sim
    out.update(
        cost=m.cone.violation.sum(axis=1, dtype=np.float64),
        x_position=s.trunk_position[:, 0].copy(),
        y_position=s.trunk_position[:, 1].copy(),
        x_velocity=x_velocity,
        roll=s.trunk_rpy[:, 0].copy(),
        yaw=s.trunk_rpy[:, 2].copy(),
        roll_error=m.roll_error,
        roll_error_rate=m.roll_error_rate,
        cone_utilisation=m.cone.utilisation,
        foot_slip=m.cone.slip_speed,
        foot_normal_force=s.foot_normal,
        thrust=s.thrust,
        thrust_command=thrust_command,
        gait_phase=m.gait_phase,
        gait_rate=gait_rate,
        speed_command=speed_command,
        curriculum_level=curriculum_level,
        stance=m.stance,
        servo_power_w=m.servo_power_w,
        servo_current_a=m.servo_current_a,
        failure=FAILURE_NAMES[failure],
    )
    return out


INFO_KEYS = (*REWARD_KEYS, "cost", "x_position", "y_position", "x_velocity", "roll", "yaw",
             "roll_error", "roll_error_rate", "cone_utilisation", "foot_slip",
             "foot_normal_force", "thrust", "thrust_command", "gait_phase", "gait_rate",
             "speed_command", "curriculum_level", "stance", "servo_power_w", "servo_current_a",
             "failure")

# What a step computes from its outcome alone. Every other key is a function of the measurement
# and of the robots' state, which a reset changes only for the robots it restarts: a reset's info
# holds the step's values of those keys in the rows of the robots it leaves running.
STEP_INFO_KEYS = (*REWARD_KEYS, "x_velocity", "thrust_command", "failure")

_CONE = ConeMetricParams()
# What each term, failure and info key means: the one source of the docs' tables (a test holds
# that every entry of REWARD_TERMS, FAILURES and INFO_KEYS has one).
REWARD_DOCS = {
    "forward": "``forward_reward_weight`` x forward (world x) velocity of the trunk, m/s",
    "alive": "``healthy_reward`` every step",
    "roll": "-``roll_cost_weight`` x trunk roll^2, rad^2",
    "cone": "-``cone_cost_weight`` x the feet's summed friction-cone cost: per foot "
            f"clip((u - {_CONE.utilisation_margin:g}) / {1 - _CONE.utilisation_margin:.1f}, "
            f"0, 1) + min(slip / {_CONE.slip_speed_ref_mps:g} m/s, 1), with the cone "
            "utilisation u = |F_t| / (mu F_n)",
    "thrust": "-``thrust_cost_weight`` x sum over EDFs of (thrust / 20 N)^2",
    "action_rate": "-``action_rate_cost_weight`` x squared change of the action",
    "tracking": "``tracking_reward_weight`` x exp(-((v - v_cmd) / ``tracking_sigma``)^2), v the "
                "forward velocity and v_cmd the speed command, m/s (0 without a command)",
}
FAILURE_DOCS = {
    "physics_diverged": "non-finite or unstable state; the step reports the last finite "
                        "state and the next reset works",
    "trunk_low": "trunk below ``min_trunk_clearance`` above the surface it started on",
    "trunk_high": "trunk more than ``max_trunk_rise`` above its standing height: the four "
                  "EDFs lift 80 N against the robot's 43 N, and a walking env is not a "
                  "flying one",
    "trunk_contact": "trunk or propulsion unit touches the scene",
    "roll_limit": "|trunk roll| above ``max_roll``",
    "left_beam": f"a foot {BEAM_DROP_M:g} m below the beam's top (beam scene)",
}
# key: (shape in a single env, unit, meaning); a vector env adds a leading axis N.
INFO_DOCS: dict[str, tuple[str, str, str]] = {
    **{f"reward_{name}": ("()", "-", f"reward term {name!r}: {REWARD_DOCS[name]}")
       for name in REWARD_TERMS},
    "cost": ("()", "feet", "number of feet violating the friction cone this step (in "
             f"contact with utilisation >= {_CONE.violation_utilisation:g} or slip >= "
             f"{_CONE.violation_slip_mps:g} m/s): the safe-RL cost"),
    "x_position": ("()", "m", "trunk position along the world x axis (forward)"),
    "y_position": ("()", "m", "trunk position along the world y axis (beam: lateral offset)"),
    "x_velocity": ("()", "m/s", "trunk's forward (world x) velocity, from its position "
                   "change over the env step"),
    "roll": ("()", "rad", "trunk roll (positive: left side up)"),
    "yaw": ("()", "rad", "trunk yaw (heading; 0 along the world x axis, the beam's axis)"),
    "roll_error": ("()", "rad", "inverted-pendulum roll: lean of the support feet -> CoM "
                   "line from vertical, what the roll PID and the MPC balance"),
    "roll_error_rate": ("()", "rad/s", "rate of ``roll_error`` (CoM velocity relative to "
                        "the support feet), the MPC's rate state"),
    "cone_utilisation": ("(4,)", "-", "|F_t| / (mu F_n) per foot, FR FL BR BL; 0 out of "
                         "contact"),
    "foot_slip": ("(4,)", "m/s", "horizontal speed of each foot in contact"),
    "foot_normal_force": ("(4,)", "N", "normal contact force per foot"),
    "thrust": ("(4,)", "N", "thrust each EDF produces (after the lag)"),
    "thrust_command": ("(4,)", "N", "thrust commanded to each EDF this step"),
    "gait_phase": ("()", "-", "phase of the gait's clock, in [0, 1)"),
    "gait_rate": ("()", "-", "speed of the gait's clock this step (``gait_rate`` x (1 + a) "
                  "with ``speed_action``)"),
    "speed_command": ("()", "m/s", "commanded forward speed (``speed_command``); 0 without "
                      "a command"),
    "curriculum_level": ("()", "-", "the robot's curriculum level (``curriculum_levels``); 0 "
                         "without a curriculum"),
    "stance": ("(4,)", "bool", "feet the gait schedules in stance"),
    "servo_power_w": ("()", "W", "electrical power the 12 servos draw (copper loss, "
                      "mechanical power delivered, idle draw; ``dynamics.energy``)"),
    "servo_current_a": ("()", "A", "the servos' current at their supply voltage"),
    "failure": ("str or None", "-", "why the episode terminated (a name of FAILURES); None "
                "while it runs"),
}

__all__ = ["FAILURES", "FAILURE_DOCS", "INFO_DOCS", "INFO_KEYS", "REWARD_DOCS", "REWARD_KEYS",
           "REWARD_TERMS", "STEP_INFO_KEYS", "FailureLimits", "ObservationParts",
           "RewardWeights", "failure_codes", "info", "observation", "observation_parts",
           "reward_terms", "total_reward"]
