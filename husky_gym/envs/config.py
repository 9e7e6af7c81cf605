"""``EnvConfig``: every keyword argument of the Husky environments, its default and its range.

``gymnasium.make(id, **kwargs)`` passes kwargs straight into ``EnvConfig``; an unknown name or a
value outside its range fails at construction with a ValueError naming the parameter and what
is allowed. Ranges are given as (low, high) pairs; a pair with low == high is a fixed value.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from husky_gym.locomotion.gaits import GAITS
from husky_gym.robot.params import SCENES, ThrusterParams

ACTION_MODES = ("wrench", "residual", "wrench+residual")
BASE_THRUST_MODES = ("none", "pid", "mpc")
RENDER_MODES = ("human", "rgb_array", "depth_array")
DEFAULT_GAIT = {"flat": "trot", "beam": "narrow_trot"}
MAX_RENDER_SIZE = 8192  # pixels per side; the model's offscreen buffer is sized to the request
_MAX_THRUST_N = ThrusterParams().max_thrust_n

Range = tuple[float, float]


@dataclass(frozen=True)
class EnvConfig:
    """Keyword arguments of ``HuskyEnv`` (units in the README's Arguments table)."""

    # world and gait
    scene: str = "flat"
    gait: str | None = None  # None: trot on flat ground, narrow_trot on the beam
    beam_width: float = 0.1  # m
    frame_skip: int = 5  # physics steps (2 ms) per env step: 100 Hz control
    gait_rate: float = 1.0  # speed of the gait's clock: cadence and forward speed scale with it
    # actions
    action_mode: str = "wrench+residual"
    speed_action: bool = False  # one more action entry a: the gait clock runs at gait_rate (1 + a)
    base_thrust: str = "none"
    bias_thrust: float = 5.0  # N per EDF: the thrust of a zero wrench action in "none" mode
    wrench_scale: tuple[float, float, float] = (20.0, 6.0, 3.0)  # action 1 = (Fz N, Mx N m, My N m)
    residual_scale: tuple[float, float, float] = (0.03, 0.03, 0.03)  # action 1 = (x, y, z) m
    # reward weights (reward = sum of weight x term; costs enter with a minus sign)
    forward_reward_weight: float = 1.0
    healthy_reward: float = 1.0
    roll_cost_weight: float = 10.0
    cone_cost_weight: float = 0.1
    thrust_cost_weight: float = 0.05
    action_rate_cost_weight: float = 0.01
    # termination
    max_roll: float = 0.6  # rad
    min_trunk_clearance: float = 0.3  # m above the surface the robot started on
    max_trunk_rise: float = 0.15  # m above the standing height: higher, the thrust lifted it off
    # reset and realism, all seeded from reset(seed=...)
    reset_noise_scale: float = 0.01  # rad on joints, rad/s on joint velocities
    push_magnitude: Range = (0.0, 0.0)  # N, lateral, random sign
    push_duration: Range = (0.1, 0.2)  # s
    push_interval: Range = (2.0, 4.0)  # s between the end of a push and the next
    friction_range: Range = (1.0, 1.0)  # scale of the nominal friction 0.6
    beam_width_range: Range = (1.0, 1.0)  # scale of beam_width (beam scene only)
    trunk_mass_range: Range = (1.0, 1.0)  # scale of the nominal trunk mass
    thrust_gain_range: Range = (1.0, 1.0)  # produced / commanded thrust
    servo_gain_range: Range = (1.0, 1.0)  # scale of servo stiffness and damping
    thrust_lag: float = 0.06  # s, first-order EDF lag; 0 = none
    action_latency: int = 0  # control steps between an action and its effect
    observation_noise_scale: float = 0.0  # multiplies the per-group noise std
    rope_fraction: float = 0.0  # share of body weight carried by the support rope
    rope_stiffness: float = 200.0  # N/m around the standing height
    # observation of the previous action: 0 shows the action just applied; 1 the one before it
    # (the v0 ids and HuskyNarrowPathPush-v1 as released)
    previous_action_delay: int = 0
    # rendering
    render_mode: str | None = None
    width: int = 640
    height: int = 480
    camera_name: str | None = "track"  # a camera of the model; None: MuJoCo's free camera

    def __post_init__(self) -> None:
        _to_python_types(self)
        _one_of("scene", self.scene, SCENES)
        if self.gait is not None:
            _one_of("gait", self.gait, tuple(GAITS))
        _one_of("action_mode", self.action_mode, ACTION_MODES)
        _one_of("base_thrust", self.base_thrust, BASE_THRUST_MODES)
        if self.render_mode is not None:
            _one_of("render_mode", self.render_mode, RENDER_MODES)
        _number("beam_width", self.beam_width, low=0.0, high=2.0, low_open=True)
        _integer("frame_skip", self.frame_skip, low=1)
        _number("gait_rate", self.gait_rate, low=0.0, high=3.0, low_open=True)
        if not isinstance(self.speed_action, bool):
            raise ValueError(f"speed_action must be True or False, got {self.speed_action!r}")
        _integer("action_latency", self.action_latency, low=0)
        _integer("previous_action_delay", self.previous_action_delay, low=0, high=1)
        _integer("width", self.width, low=1, high=MAX_RENDER_SIZE)
        _integer("height", self.height, low=1, high=MAX_RENDER_SIZE)
        if self.camera_name is not None and not isinstance(self.camera_name, str):
            raise ValueError(f"camera_name must be a camera's name or None, got "
                             f"{self.camera_name!r}")
        _number("bias_thrust", self.bias_thrust, low=0.0, high=_MAX_THRUST_N)
        _vector("wrench_scale", self.wrench_scale, "(Fz N, Mx N m, My N m)")
        for i, v in enumerate(self.wrench_scale):
            _number(f"wrench_scale[{i}]", v, low=0.0)
        _vector("residual_scale", self.residual_scale, "(x, y, z) m")
        for i, v in enumerate(self.residual_scale):
            _number(f"residual_scale[{i}]", v, low=0.0, high=0.2)
        for name in ("forward_reward_weight", "healthy_reward", "roll_cost_weight",
                     "cone_cost_weight", "thrust_cost_weight", "action_rate_cost_weight",
                     "reset_noise_scale", "thrust_lag", "observation_noise_scale",
                     "rope_stiffness"):
            _number(name, getattr(self, name), low=0.0)
        _number("max_roll", self.max_roll, low=0.0, high=math.pi, low_open=True)
        _number("min_trunk_clearance", self.min_trunk_clearance, low=0.0)
        _number("max_trunk_rise", self.max_trunk_rise, low=0.0, low_open=True)
        _number("rope_fraction", self.rope_fraction, low=0.0, high=1.0)
        _range("push_magnitude", self.push_magnitude, low=0.0)
        _range("push_duration", self.push_duration, low=0.0)
        _range("push_interval", self.push_interval, low=0.0, low_open=True)
        for name in ("friction_range", "beam_width_range", "trunk_mass_range",
                     "thrust_gain_range", "servo_gain_range"):
            _range(name, getattr(self, name), low=0.0, low_open=True)
        if self.scene != "beam" and self.beam_width_range != (1.0, 1.0):
            raise ValueError(f"beam_width_range needs scene='beam', got scene={self.scene!r}")

    @property
    def gait_name(self) -> str:
        return DEFAULT_GAIT[self.scene] if self.gait is None else self.gait

    @property
    def uses_wrench(self) -> bool:
        return "wrench" in self.action_mode

    @property
    def uses_residual(self) -> bool:
        return "residual" in self.action_mode

    @property
    def action_size(self) -> int:
        return 3 * self.uses_wrench + 12 * self.uses_residual + int(self.speed_action)

    @property
    def residual_slice(self) -> slice:
        """Where the 12 foot residuals sit in the action (after the wrench)."""
        start = 3 * self.uses_wrench
        return slice(start, start + 12)

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        """Like ``EnvConfig(**kwargs)``, with an unknown name reported as a ValueError."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(kwargs) - known)
        if unknown:
            raise ValueError(f"unknown keyword argument(s) {unknown}; allowed: {sorted(known)}")
        return cls(**kwargs)


def _python_value(value: Any, as_float: bool) -> Any:
    """numpy scalars as Python ones, sequences and arrays as tuples, ints as floats where the
    field holds floats. Anything else is left for validation to name."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return tuple(_python_value(v, as_float) for v in value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        value = int(value)
    elif isinstance(value, np.floating):
        value = float(value)
    if as_float and type(value) is int:
        return float(value)
    return value


def _to_python_types(config: EnvConfig) -> None:
    """Normalise the frozen config's values in place (numpy scalars from a sweep are fine)."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        new = _python_value(value, as_float=f.type in ("float", "Range") or
                            f.type.startswith("tuple[float"))
        if new is not value:
            object.__setattr__(config, f.name, new)


def _one_of(name: str, value: object, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value)


def _number(name: str, value: object, low: float | None = None, high: float | None = None,
            low_open: bool = False) -> None:
    ok = _is_number(value)
    if ok and low is not None:
        ok = value > low if low_open else value >= low  # type: ignore[operator]
    if ok and high is not None:
        ok = value <= high  # type: ignore[operator]
    if not ok:
        lo = "-inf" if low is None else f"{low}"
        hi = "inf" if high is None else f"{high}"
        bracket = "(" if low_open else "["
        raise ValueError(f"{name} must be a finite number in {bracket}{lo}, {hi}], got {value!r}")


def _integer(name: str, value: object, low: int, high: int | None = None) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low \
            or (high is not None and value > high):
        allowed = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{name} must be an integer {allowed}, got {value!r}")


def _vector(name: str, value: object, meaning: str) -> None:
    if not (isinstance(value, tuple) and len(value) == 3):
        raise ValueError(f"{name} must be 3 numbers {meaning}, got {value!r}")


def _range(name: str, value: object, low: float, low_open: bool = False) -> None:
    if not (isinstance(value, tuple) and len(value) == 2):
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}")
    _number(f"{name}[0]", value[0], low=low, low_open=low_open)
    _number(f"{name}[1]", value[1], low=low, low_open=low_open)
    if value[0] > value[1]:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
