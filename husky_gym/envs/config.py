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

from husky_gym.locomotion.gaits import CURVES, GAITS
from husky_gym.robot.params import FOOT_KINDS, SCENES, ThrusterParams

_MAX_DRAG_TORQUE_M = 0.1  # N m per N: ten times the assumed size
_MAX_SPEED_COMMAND_MPS = 1.0  # far above the fastest trot that stays on the beam
CURRICULUM_ADVANCE_ON = ("survival", "tracking")  # what passes an episode of the curriculum
_CURRICULUM_TRACKING = 0.8  # legged_gym's share of the peak tracking reward that widens commands

ACTION_MODES = ("wrench", "residual", "wrench+residual")
WRENCH_AXES = ("Fz Mx My", "Fz Mx My Mz")
BASE_THRUST_MODES = ("none", "pid", "mpc", "stabilize")
FOOT_PLACEMENTS = ("centre", "capture")
RENDER_MODES = ("human", "rgb_array", "depth_array")
DEFAULT_GAIT = {"flat": "trot", "beam": "narrow_trot"}
MAX_RENDER_SIZE = 8192  # pixels per side; the model's offscreen buffer is sized to the request
_MAX_THRUST_N = ThrusterParams().max_thrust_n

Range = tuple[float, float]


@dataclass(frozen=True)
class EnvConfig:
    """Keyword arguments of ``HuskyEnv`` and ``HuskyVectorEnv``, with defaults and ranges.

    Each field's docstring (meaning, unit, allowed values) is the one source of the docs'
    argument tables; a registered id overrides some defaults (``husky_gym.envs.ENV_IDS``).
    """

    # world and gait
    scene: str = "flat"
    """Scene: ``flat`` ground, or ``beam``: a 0.1 m wide, 0.3 m high beam (a foot that misses
    it drops)."""
    gait: str | None = None
    """Gait of the open-loop pipeline: ``trot``, ``pace``, ``walk`` or ``narrow_trot``; None:
    ``trot`` on flat ground, ``narrow_trot`` (feet on the centre line) on the beam."""
    gait_curve: str = "smooth"
    """Swing curves of the gait: ``smooth`` (8 control points, velocity and acceleration
    continuous, the apex at the step height) or ``thesis`` (the thesis' firmware: 5 control
    points, only the middle one raised, so the apex is 3/8 of the step height)."""
    beam_width: float = 0.1
    """Beam width, m, in (0, 2]."""
    foot_placement: str = "centre"
    """Where the centre-line gait lands its swing feet on the beam: ``centre`` (as published:
    steered back towards the centre line and by the heading, with no regard for the edges) or
    ``capture`` (the same plus half the capture-point offset of the CoM's lateral velocity,
    then kept within the beam: each landing's centre a point foot's radius, 15 mm, inside the
    edges, predicted from the trunk's offset, heading and roll); ``capture`` is the stepping of
    the ``mpc+step`` baseline."""
    stance_width: float | None = None
    """Distance between the left and right feet standing, m, in [0.02, 0.3]; None: under the
    hips (0.09 m apart). The robot starts there (the narrow trot then moves the feet onto the
    centre line in their first swing), so a path narrower than the hips needs it."""
    feet: str = "point"
    """Feet: ``point`` (a 15 mm sphere per leg) or ``cross`` (the lab's 3D-printed cross feet,
    two 8 cm bars per leg); contacts, cone metrics and ``left_beam`` cover both."""
    frame_skip: int = 5
    """2 ms physics steps per env step, >= 1 (5: 100 Hz control)."""
    gait_rate: float = 1.0
    """Speed of the gait's clock, in (0, 3]: cadence and forward speed scale with it."""
    # actions
    action_mode: str = "wrench+residual"
    """Action: ``wrench`` (3: thruster Fz, Mx, My), ``residual`` (12 foot offsets) or
    ``wrench+residual`` (15, wrench first)."""
    wrench_axes: str = "Fz Mx My"
    """The wrench in the action: ``"Fz Mx My"`` (vertical force, roll and pitch torque) or
    ``"Fz Mx My Mz"`` (and the yaw torque, which the EDFs produce through their rotor drag,
    ``edf_drag_torque``)."""
    speed_action: bool = False
    """One more action entry a, last: the gait's clock runs at ``gait_rate`` x (1 + a); -1
    stops the gait, 1 doubles its speed (the channel of the ``mpc+erg`` governor)."""
    base_thrust: str = "none"
    """Controller under the wrench action: ``none`` (every EDF at ``bias_thrust``), ``pid``
    (the roll PID), ``mpc`` (the thrust MPC) or ``stabilize`` (a flight controller's attitude
    hold, as the lab's Pixhawk); an agent learns a correction on top."""
    bias_thrust: float = 5.0
    """Thrust per EDF of a zero wrench action with ``base_thrust="none"`` (and the PID's and
    MPC's idle thrust), N, in [0, 20]."""
    wrench_scale: tuple[float, float, float] = (20.0, 6.0, 3.0)
    """Wrench of action 1: (Fz N, Mx N m, My N m), each >= 0."""
    yaw_torque_scale: float = 0.4
    """Yaw torque Mz of action 1 with ``wrench_axes="Fz Mx My Mz"``, N m, >= 0."""
    edf_tilt_deg: float = 0.0
    """Lateral tilt of each EDF's axis, outward positive, deg, in [-45, 45]; 0: vertical, as
    published (a tilt trades roll authority for a lateral force)."""
    edf_drag_torque: float = 0.0
    """Each EDF's rotor drag torque about its axis per N of thrust, m (N m / N), in [0, 0.1],
    the signs alternating as on an X quadrotor, so thrust differences yaw the robot; 0: none
    (as published); 0.011 is the assumed size for these 90 mm EDFs."""
    residual_scale: tuple[float, float, float] = (0.03, 0.03, 0.03)
    """Foot offset of action 1: (x, y, z) m in the hip frames, each in [0, 0.2]."""
    curriculum_levels: int = 0
    """Levels of a per-robot curriculum, 0 (none) or >= 2. Each robot starts at level 0; an
    episode that ends without a failure moves it one level up, a failure one level down. The
    ``curriculum_*`` pairs give a parameter at the first and the last level (linear between);
    ``info["curriculum_level"]`` reports the level."""
    curriculum_advance_after: int = 1
    """Episodes in a row without a failure at a level that move a robot one level up, >= 1
    (a failure moves it down at once). With k, a robot settles where it finishes about
    0.5 ** (1 / k) of its episodes: 50 % with 1, 79 % with 3, 87 % with 5."""
    curriculum_advance_on: str = "survival"
    """What counts as a passed episode: ``survival``, one without a failure; ``tracking``, one
    without a failure whose mean of exp(-((v - v_cmd) / ``tracking_sigma``)^2) over its steps
    is at least ``curriculum_tracking_threshold`` (needs a ``speed_command``; an episode that
    survives but tracks worse keeps the level and starts the streak again)."""
    curriculum_tracking_threshold: float = _CURRICULUM_TRACKING
    """Mean speed tracking, in (0, 1], of an episode that passes with
    ``curriculum_advance_on="tracking"`` (a trained walker tracks 0.88-0.96)."""
    curriculum_beam_width: Range | None = None
    """Beam width at the first and the last curriculum level, m, each in (0, 2] (beam scene;
    ``beam_width_range`` then scales it); None: ``beam_width`` at every level."""
    curriculum_push_scale: Range | None = None
    """``push_scale`` at the first and the last curriculum level, each >= 0; None:
    ``push_scale`` at every level."""
    curriculum_speed: Range | None = None
    """Highest speed command at the first and the last curriculum level, m/s, each in
    [``speed_command[0]``, 1]: commands are drawn from ``speed_command[0]`` up to it; None:
    ``speed_command`` at every level."""
    speed_command: Range | None = None
    """Commanded forward speed, m/s, drawn per episode from this pair in (0, 1]; None: no
    command. With one, the observation ends with it (``speed_command``) and the ``tracking``
    reward term pays for following it (with ``speed_action`` the agent moves the gait's
    clock to do so)."""
    speed_command_interval: Range | None = None
    """Time until the next command is drawn, drawn each time, s, pair > 0; None: one command
    per episode."""
    # reward weights (reward = sum of weight x term; costs enter with a minus sign)
    forward_reward_weight: float = 1.0
    """Reward per m/s of forward velocity, >= 0."""
    tracking_reward_weight: float = 0.0
    """Reward of a step whose forward velocity is the commanded one, >= 0 (needs
    ``speed_command``); ``exp(-((v - v_cmd) / tracking_sigma)^2)`` of it otherwise."""
    tracking_sigma: float = 0.1
    """Speed error at which the tracking reward falls to 1/e of its peak, m/s, > 0."""
    healthy_reward: float = 1.0
    """Reward per step alive, >= 0."""
    roll_cost_weight: float = 10.0
    """Cost per rad^2 of trunk roll, >= 0."""
    cone_cost_weight: float = 0.1
    """Cost per unit of the feet's summed friction-cone cost, >= 0."""
    thrust_cost_weight: float = 0.05
    """Cost per unit of sum over EDFs of (thrust / 20 N)^2, >= 0."""
    action_rate_cost_weight: float = 0.01
    """Cost per unit of the squared change of the action, >= 0."""
    # termination
    max_roll: float = 0.6
    """Largest |trunk roll| before the episode ends (``roll_limit``), rad, in (0, pi]."""
    min_trunk_clearance: float = 0.3
    """Lowest trunk height above the surface the robot started on (``trunk_low`` below it),
    m, >= 0."""
    max_trunk_rise: float = 0.15
    """Largest rise of the trunk above its standing height (``trunk_high``: the thrust lifted
    the robot off), m, > 0."""
    # reset and realism, all seeded from reset(seed=...)
    reset_noise_scale: float = 0.01
    """Uniform noise on the joint angles (rad) and rates (rad/s) at reset, >= 0."""
    push_magnitude: Range = (0.0, 0.0)
    """Lateral push force at the trunk, drawn per push, random sign, N; pair >= 0."""
    push_scale: float = 1.0
    """Factor on every drawn push magnitude, >= 0: the rungs of a push ladder (1, 1.5, 2 on
    ``HuskyNarrowPathPush-v2``)."""
    push_duration: Range = (0.1, 0.2)
    """Duration of a push, drawn per push, s; pair >= 0."""
    push_interval: Range = (2.0, 4.0)
    """Time from the end of one push to the start of the next, drawn per push, s; pair > 0."""
    friction_range: Range = (1.0, 1.0)
    """Scale of the nominal friction 0.6, drawn per episode; pair > 0."""
    beam_width_range: Range = (1.0, 1.0)
    """Scale of ``beam_width``, drawn per episode (beam scene only); pair > 0."""
    trunk_mass_range: Range = (1.0, 1.0)
    """Scale of the trunk's mass and inertia, drawn per episode; pair > 0."""
    thrust_gain_range: Range = (1.0, 1.0)
    """Produced / commanded thrust, drawn per episode; pair > 0."""
    servo_gain_range: Range = (1.0, 1.0)
    """Scale of the servos' stiffness and damping, drawn per episode; pair > 0."""
    thrust_lag: float = 0.06
    """Time constant of the EDFs' first-order lag, s, >= 0 (0: none)."""
    action_latency: int = 0
    """Control steps between an action and its effect, >= 0."""
    observation_noise_scale: float = 0.0
    """Multiplies the per-group Gaussian noise of the observation, >= 0 (0: none)."""
    rope_fraction: float = 0.0
    """Share of the body weight carried by the experiment's support rope, in [0, 1]."""
    rope_stiffness: float = 200.0
    """Stiffness of the rope's spring around the standing height, N/m, >= 0."""
    rope_lowering_s: float = 0.0
    """Time over which the rope's share falls linearly from the whole weight (1) to
    ``rope_fraction`` after a reset, s, >= 0 (0: ``rope_fraction`` from the start)."""
    previous_action_delay: int = 0
    """0: the observation's ``previous_action`` is the action just applied; 1: the one before
    it (the released ids' behaviour)."""
    # rendering
    render_mode: str | None = None
    """``human`` (a window; needs a display), ``rgb_array``, ``depth_array`` or None."""
    width: int = 640
    """Frame width, px, in [1, 8192]."""
    height: int = 480
    """Frame height, px, in [1, 8192]."""
    camera_name: str | None = "track"
    """Camera of the model (``track`` follows the trunk); None: MuJoCo's free camera."""

    def __post_init__(self) -> None:
        _to_python_types(self)
        _one_of("scene", self.scene, SCENES)
        _one_of("feet", self.feet, FOOT_KINDS)
        _one_of("gait_curve", self.gait_curve, CURVES)
        if self.gait is not None:
            _one_of("gait", self.gait, tuple(GAITS))
        _one_of("action_mode", self.action_mode, ACTION_MODES)
        _one_of("wrench_axes", self.wrench_axes, WRENCH_AXES)
        _one_of("base_thrust", self.base_thrust, BASE_THRUST_MODES)
        _one_of("foot_placement", self.foot_placement, FOOT_PLACEMENTS)
        if self.foot_placement != "centre" and not GAITS[self.gait_name].on_centre_line:
            raise ValueError(f"foot_placement={self.foot_placement!r} steers a gait on the "
                             "centre line (scene='beam' with gait 'narrow_trot'); got scene="
                             f"{self.scene!r}, gait {self.gait_name!r}")
        if self.render_mode is not None:
            _one_of("render_mode", self.render_mode, RENDER_MODES)
        _number("beam_width", self.beam_width, low=0.0, high=2.0, low_open=True)
        if self.stance_width is not None:
            _number("stance_width", self.stance_width, low=0.02, high=0.3)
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
                     "rope_stiffness", "rope_lowering_s", "yaw_torque_scale", "push_scale"):
            _number(name, getattr(self, name), low=0.0)
        _number("max_roll", self.max_roll, low=0.0, high=math.pi, low_open=True)
        _number("min_trunk_clearance", self.min_trunk_clearance, low=0.0)
        _number("max_trunk_rise", self.max_trunk_rise, low=0.0, low_open=True)
        _number("rope_fraction", self.rope_fraction, low=0.0, high=1.0)
        _number("edf_drag_torque", self.edf_drag_torque, low=0.0, high=_MAX_DRAG_TORQUE_M)
        _number("edf_tilt_deg", self.edf_tilt_deg, low=-45.0, high=45.0)
        _range("push_magnitude", self.push_magnitude, low=0.0)
        _range("push_duration", self.push_duration, low=0.0)
        _range("push_interval", self.push_interval, low=0.0, low_open=True)
        for name in ("friction_range", "beam_width_range", "trunk_mass_range",
                     "thrust_gain_range", "servo_gain_range"):
            _range(name, getattr(self, name), low=0.0, low_open=True)
        _number("tracking_reward_weight", self.tracking_reward_weight, low=0.0)
        _number("tracking_sigma", self.tracking_sigma, low=0.0, low_open=True)
        if self.speed_command is not None:
            _range("speed_command", self.speed_command, low=0.0, low_open=True)
            _number("speed_command[1]", self.speed_command[1], high=_MAX_SPEED_COMMAND_MPS)
        elif self.speed_command_interval is not None or self.tracking_reward_weight > 0:
            raise ValueError("speed_command_interval and tracking_reward_weight need a "
                             "speed_command (a pair of speeds, m/s); got speed_command=None")
        if self.speed_command_interval is not None:
            _range("speed_command_interval", self.speed_command_interval, low=0.0,
                   low_open=True)
        self._check_curriculum()
        if self.scene != "beam" and self.beam_width_range != (1.0, 1.0):
            raise ValueError(f"beam_width_range needs scene='beam', got scene={self.scene!r}")

    @property
    def gait_name(self) -> str:
        return DEFAULT_GAIT[self.scene] if self.gait is None else self.gait

    def _check_curriculum(self) -> None:
        ranges = ("curriculum_beam_width", "curriculum_push_scale", "curriculum_speed")
        if isinstance(self.curriculum_levels, bool) or not isinstance(
                self.curriculum_levels, int) or self.curriculum_levels == 1 or \
                self.curriculum_levels < 0:
            raise ValueError("curriculum_levels must be 0 (no curriculum) or an integer >= 2, "
                             f"got {self.curriculum_levels!r}")
        given = [name for name in ranges if getattr(self, name) is not None]
        if self.curriculum_levels and not given:
            raise ValueError(f"curriculum_levels={self.curriculum_levels} needs at least one of "
                             f"{list(ranges)}")
        if given and not self.curriculum_levels:
            raise ValueError(f"{given} need curriculum_levels >= 2, got 0")
        k = self.curriculum_advance_after
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ValueError(f"curriculum_advance_after must be an integer >= 1, got {k!r}")
        if k != 1 and not self.curriculum_levels:
            raise ValueError(f"curriculum_advance_after={k} needs curriculum_levels >= 2, got 0")
        on = self.curriculum_advance_on
        if on not in CURRICULUM_ADVANCE_ON:
            raise ValueError(f"curriculum_advance_on must be one of {list(CURRICULUM_ADVANCE_ON)}, "
                             f"got {on!r}")
        if on == "tracking" and (not self.curriculum_levels or self.speed_command is None):
            raise ValueError("curriculum_advance_on='tracking' needs curriculum_levels >= 2 and a "
                             f"speed_command, got {self.curriculum_levels} and "
                             f"{self.speed_command}")
        _number("curriculum_tracking_threshold", self.curriculum_tracking_threshold, low=0.0,
                high=1.0, low_open=True)
        if self.curriculum_tracking_threshold != _CURRICULUM_TRACKING and on != "tracking":
            raise ValueError("curriculum_tracking_threshold needs curriculum_advance_on="
                             f"'tracking', got {on!r}")
        if self.curriculum_beam_width is not None:
            if self.scene != "beam":
                raise ValueError("curriculum_beam_width needs scene='beam', got "
                                 f"scene={self.scene!r}")
            _pair("curriculum_beam_width", self.curriculum_beam_width)
            for i, w in enumerate(self.curriculum_beam_width):
                _number(f"curriculum_beam_width[{i}]", w, low=0.0, high=2.0, low_open=True)
        if self.curriculum_push_scale is not None:
            _pair("curriculum_push_scale", self.curriculum_push_scale)
            for i, v in enumerate(self.curriculum_push_scale):
                _number(f"curriculum_push_scale[{i}]", v, low=0.0)
        if self.curriculum_speed is not None:
            if self.speed_command is None:
                raise ValueError("curriculum_speed needs a speed_command, got None")
            _pair("curriculum_speed", self.curriculum_speed)
            for i, v in enumerate(self.curriculum_speed):
                _number(f"curriculum_speed[{i}]", v, low=self.speed_command[0],
                        high=_MAX_SPEED_COMMAND_MPS)

    @property
    def has_speed_command(self) -> bool:
        return self.speed_command is not None

    @property
    def uses_wrench(self) -> bool:
        return "wrench" in self.action_mode

    @property
    def uses_residual(self) -> bool:
        return "residual" in self.action_mode

    @property
    def yaw_wrench(self) -> bool:
        return self.wrench_axes.endswith("Mz")

    @property
    def wrench_size(self) -> int:
        """Entries of the wrench in the action (0 without one)."""
        return (4 if self.yaw_wrench else 3) * self.uses_wrench

    @property
    def action_size(self) -> int:
        return self.wrench_size + 12 * self.uses_residual + int(self.speed_action)

    @property
    def residual_slice(self) -> slice:
        """Where the 12 foot residuals sit in the action (after the wrench)."""
        return slice(self.wrench_size, self.wrench_size + 12)

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        """Like ``EnvConfig(**kwargs)``, with an unknown name reported as a ValueError."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(kwargs) - known)
        if unknown:
            raise ValueError(f"unknown keyword argument(s) {unknown}; allowed: {sorted(known)}")
        return cls(**kwargs)


def without_curriculum(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The env kwargs less the ``curriculum_*`` ones: evaluations (in training and after) run
    every robot at the conditions the kwargs set, not at a level that moves with its episodes,
    so their figures compare from one evaluation to the next."""
    return {k: v for k, v in env_kwargs.items() if not k.startswith("curriculum_")}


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
        new = _python_value(value, as_float=f.type in ("float", "Range", "Range | None") or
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


def _pair(name: str, value: object) -> None:
    if not (isinstance(value, tuple) and len(value) == 2):
        raise ValueError(f"{name} must be a pair (first level, last level), got {value!r}")


def _range(name: str, value: object, low: float, low_open: bool = False) -> None:
    if not (isinstance(value, tuple) and len(value) == 2):
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}")
    _number(f"{name}[0]", value[0], low=low, low_open=low_open)
    _number(f"{name}[1]", value[1], low=low, low_open=low_open)
    if value[0] > value[1]:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
