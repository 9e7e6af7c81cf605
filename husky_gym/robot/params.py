"""The Husky Carbon's numbers: the one parameter source for the MuJoCo model and every controller.

Each field carries its unit in its name and its source in the comment beside it. Values marked
"assumed" were not published; they are parameters that users and domain randomisation may move.
Sources:
  [HROM]   the lab's reduced-order simulation parameter file (Sihite, Lessieur 2020)
  [thesis] the master's thesis the gait and controllers are taken from (chapters given)
  [lab]    the lab's public reports on the same drive (Harpy) and on the EDFs
All values are SI (m, kg, s, N, rad) unless the field name says otherwise (``_deg``).
This module is pure Python: controllers import it without pulling in MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

GRAVITY_MPS2 = 9.81  # standard gravity, also MuJoCo's default; the one value the project uses

FootKind = Literal["point", "cross"]
FOOT_KINDS: tuple[str, ...] = ("point", "cross")
# Assumed rotor drag torque per N of thrust of a 90 mm EDF: its ideal induced power at 20 N
# (T^1.5 / sqrt(2 rho A) = 716 W) over a 30,000 rpm rotor gives 0.23 N m, 0.011 m per N.
EDF_DRAG_TORQUE_PER_THRUST_M = 0.011


def require(condition: bool, parameter: str, allowed: str, value: object) -> None:
    """ValueError naming the parameter and what is allowed, unless ``condition`` holds."""
    if not condition:
        raise ValueError(f"{parameter} must be {allowed}, got {value!r}")


def is_finite_number(value: object) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)




def _positive(parameter: str, value: float) -> None:
    require(is_finite_number(value) and value > 0, parameter, "a finite number > 0", value)


def _non_negative(parameter: str, value: float) -> None:
    require(is_finite_number(value) and value >= 0, parameter, "a finite number >= 0", value)


def _range_deg(parameter: str, value: tuple[float, float], lo: float, hi: float) -> None:
    ok = (
        len(value) == 2
        and all(is_finite_number(v) for v in value)
        and lo <= value[0] < value[1] <= hi
    )
    require(ok, parameter, f"a pair (lower, upper) with {lo} <= lower < upper <= {hi}", value)


@dataclass(frozen=True)
class TrunkParams:
    """The trunk (body) without legs and propulsion unit."""

    mass_kg: float = 2.23  # [HROM] estimated bare trunk
    inertia_kgm2: tuple[float, float, float] = (0.0030709, 0.0046624, 0.0035462)  # [HROM] diag
    com_offset_m: tuple[float, float, float] = (0.0211, 0.0, -0.0415)  # [HROM] from body centre
    hip_x_m: float = 0.19745  # [HROM] hip (HF joint) x from body centre, +front / -back
    hip_y_m: float = 0.045  # [HROM] hip y from body centre, +left / -right
    half_size_m: tuple[float, float, float] = (0.23, 0.07, 0.03)  # assumed collision box
    box_centre_z_m: float = 0.045  # assumed: box sits above the hip axes, clear of the thighs

    def __post_init__(self) -> None:
        _positive("trunk.mass_kg", self.mass_kg)
        for i, v in enumerate(self.inertia_kgm2):
            _positive(f"trunk.inertia_kgm2[{i}]", v)
        for i, v in enumerate(self.half_size_m):
            _positive(f"trunk.half_size_m[{i}]", v)
        _positive("trunk.hip_x_m", self.hip_x_m)
        _positive("trunk.hip_y_m", self.hip_y_m)


@dataclass(frozen=True)
class LegParams:
    """One leg: hip frontal (about x), hip sagittal (about y), knee (about y)."""

    thigh_length_m: float = 0.25  # assumed; thigh + shank give the 0.5 m nominal leg [HROM]
    shank_length_m: float = 0.28  # assumed; knee to foot centre
    thigh_mass_kg: float = 0.2  # assumed; carbon tube, motors sit on the trunk
    shank_mass_kg: float = 0.08  # assumed
    foot_mass_kg: float = 0.02  # assumed
    link_radius_m: float = 0.012  # assumed collision capsule radius
    hf_range_deg: tuple[float, float] = (-35.0, 35.0)  # assumed; legs cross for line walking
    hs_range_deg: tuple[float, float] = (-90.0, 90.0)  # assumed
    knee_range_deg: tuple[float, float] = (10.0, 160.0)  # assumed; knee always bent
    stance_depth_m: float = 0.5  # [HROM] nominal leg length, hip to foot centre when standing

    def __post_init__(self) -> None:
        for name in ("thigh_length_m", "shank_length_m", "thigh_mass_kg", "shank_mass_kg",
                     "foot_mass_kg", "link_radius_m"):
            _positive(f"leg.{name}", getattr(self, name))
        _range_deg("leg.hf_range_deg", self.hf_range_deg, -90.0, 90.0)
        _range_deg("leg.hs_range_deg", self.hs_range_deg, -180.0, 180.0)
        _range_deg("leg.knee_range_deg", self.knee_range_deg, 0.0, 180.0)
        lo, hi = self.reach_m
        require(
            is_finite_number(self.stance_depth_m) and lo < self.stance_depth_m < hi,
            "leg.stance_depth_m", f"inside the leg's reach ({lo:.3f}, {hi:.3f}) m",
            self.stance_depth_m,
        )

    @property
    def mass_kg(self) -> float:
        return self.thigh_mass_kg + self.shank_mass_kg + self.foot_mass_kg

    @property
    def joint_range_rad(self) -> tuple[tuple[float, float], ...]:
        """(lower, upper) per joint in chain order HF, HS, knee."""
        return tuple(
            (math.radians(lo), math.radians(hi))
            for lo, hi in (self.hf_range_deg, self.hs_range_deg, self.knee_range_deg)
        )

    def _hip_to_foot(self, knee_rad: float) -> float:
        a, b = self.thigh_length_m, self.shank_length_m
        return math.sqrt(a * a + b * b + 2.0 * a * b * math.cos(knee_rad))

    @property
    def reach_m(self) -> tuple[float, float]:
        """Shortest and longest hip-to-foot distance the knee range allows."""
        k_lo, k_hi = (math.radians(v) for v in self.knee_range_deg)
        return self._hip_to_foot(k_hi), self._hip_to_foot(k_lo)

    @property
    def stance_joint_angles_rad(self) -> tuple[float, float, float]:
        """HF, HS, knee with the foot straight under the hip at ``stance_depth_m``."""
        a, b, d = self.thigh_length_m, self.shank_length_m, self.stance_depth_m
        knee = math.acos((d * d - a * a - b * b) / (2.0 * a * b))
        hs = -math.atan2(b * math.sin(knee), a + b * math.cos(knee))
        return 0.0, hs, knee


@dataclass(frozen=True)
class ServoParams:
    """Joint position servos (the real robot is position controlled)."""

    kp_nm_per_rad: float = 80.0  # assumed stiffness; ~1 deg sag per 1.4 N m of load
    kv_nms_per_rad: float = 1.2  # assumed damping (about 0.5 of critical with the armature)
    torque_limit_nm: float = 8.5  # [lab] peak of the Antigravity 4006 + CSF-11-30 drive
    max_speed_rad_s: float = 25.0  # [lab] joint speed, enforced by the firmware rate limiter
    armature_kgm2: float = 0.01  # assumed reflected rotor inertia (30:1 harmonic drive)
    joint_damping_nms_per_rad: float = 0.05  # assumed gearbox friction
    # Electrical model of a servo for its power draw (``dynamics.energy.servo_power``):
    # Antigravity 4006 KV380, k_t = 8.27 / KV = 0.022 N m/A at the rotor, x 30 (CSF-11-30) x
    # 0.8 assumed drive efficiency at the output; phase resistance assumed.
    torque_constant_nm_per_a: float = 0.52  # assumed, output side
    winding_resistance_ohm: float = 0.28  # assumed
    supply_voltage_v: float = 30.0  # [lab] the bench supply of the thesis' current figures
    # Per drive at the supply with the motors enabled and no load: the thesis' 1.7 A at 30 V
    # for the 12 servos held on the rope (which then carries the weight) / 12 [thesis 6.1].
    idle_current_a: float = 1.7 / 12

    def __post_init__(self) -> None:
        _positive("servo.kp_nm_per_rad", self.kp_nm_per_rad)
        _non_negative("servo.kv_nms_per_rad", self.kv_nms_per_rad)
        _positive("servo.torque_limit_nm", self.torque_limit_nm)
        _positive("servo.max_speed_rad_s", self.max_speed_rad_s)
        _non_negative("servo.armature_kgm2", self.armature_kgm2)
        _non_negative("servo.joint_damping_nms_per_rad", self.joint_damping_nms_per_rad)
        _positive("servo.torque_constant_nm_per_a", self.torque_constant_nm_per_a)
        _non_negative("servo.winding_resistance_ohm", self.winding_resistance_ohm)
        _positive("servo.supply_voltage_v", self.supply_voltage_v)
        _non_negative("servo.idle_current_a", self.idle_current_a)


@dataclass(frozen=True)
class FootParams:
    """Point feet (a sphere) or the experiment's cross-shaped 3D-printed feet [thesis 6.2]."""

    kind: str = "point"  # one of FOOT_KINDS
    radius_m: float = 0.015  # assumed; small enough for two feet 4 cm apart on one line
    cross_half_length_m: float = 0.04  # assumed half length of each bar of the cross
    cross_half_thickness_m: float = 0.008  # assumed half width/height of each bar

    def __post_init__(self) -> None:
        require(self.kind in FOOT_KINDS, "foot.kind", f"one of {FOOT_KINDS}", self.kind)
        _positive("foot.radius_m", self.radius_m)
        _positive("foot.cross_half_length_m", self.cross_half_length_m)
        _positive("foot.cross_half_thickness_m", self.cross_half_thickness_m)

    @property
    def sole_depth_m(self) -> float:
        """Distance from the foot centre point down to the sole."""
        return self.radius_m if self.kind == "point" else self.cross_half_thickness_m


@dataclass(frozen=True)
class ThrusterParams:
    """Four EDFs on the propulsion unit above the trunk, in leg order FR, FL, BR, BL."""

    max_thrust_n: float = 20.0  # assumed per EDF; four give ~8 kgf total [thesis 2.1]
    time_constant_s: float = 0.06  # assumed first-order spool-up lag
    x_m: float = 0.12  # assumed +-x of the EDFs from the body centre
    y_m: float = 0.15  # assumed +-y (lever arm for roll)
    z_m: float = 0.30  # assumed height above the body centre
    tilt_deg: float = 0.0  # lateral tilt of each axis, outward positive; 0 = vertical thrust
    unit_mass_kg: float = 1.0  # assumed propulsion unit (frame + 4 EDFs + wiring)
    unit_half_size_m: tuple[float, float, float] = (0.16, 0.21, 0.04)  # assumed box
    unit_z_m: float = 0.27  # assumed height of the unit's centre above the body centre
    duct_diameter_m: float = 0.09  # assumed EDF duct (fan) diameter, for the power model
    air_density_kg_m3: float = 1.225  # sea-level standard air
    # Rotor drag: each EDF's reaction torque on the unit about its own axis, per N of thrust
    # (0: not modelled, as published; EDF_DRAG_TORQUE_PER_THRUST_M is the assumed size), with
    # the signs alternating as on an X quadrotor (FR and BL one way, FL and BR the other).
    drag_torque_per_thrust_m: float = 0.0
    drag_torque_sign: tuple[float, float, float, float] = (1.0, -1.0, -1.0, 1.0)

    def __post_init__(self) -> None:
        require(is_finite_number(self.max_thrust_n) and self.max_thrust_n >= 0,
                 "thruster.max_thrust_n", "a finite number >= 0 (N per EDF)", self.max_thrust_n)
        _positive("thruster.time_constant_s", self.time_constant_s)
        _non_negative("thruster.x_m", self.x_m)
        _positive("thruster.y_m", self.y_m)
        require(is_finite_number(self.tilt_deg) and -45.0 <= self.tilt_deg <= 45.0,
                 "thruster.tilt_deg", "within [-45, 45] deg", self.tilt_deg)
        _positive("thruster.unit_mass_kg", self.unit_mass_kg)
        _positive("thruster.duct_diameter_m", self.duct_diameter_m)
        _positive("thruster.air_density_kg_m3", self.air_density_kg_m3)
        require(is_finite_number(self.drag_torque_per_thrust_m)
                and 0 <= self.drag_torque_per_thrust_m <= 0.1,
                "thruster.drag_torque_per_thrust_m", "in [0, 0.1] N m per N",
                self.drag_torque_per_thrust_m)
        require(len(self.drag_torque_sign) == 4
                and all(v in (-1.0, 1.0) for v in self.drag_torque_sign),
                "thruster.drag_torque_sign", "four signs (+1 or -1), FR FL BR BL",
                self.drag_torque_sign)

    def positions_m(self) -> tuple[tuple[float, float, float], ...]:
        """EDF positions in the trunk frame, order FR, FL, BR, BL."""
        return tuple(
            (sx * self.x_m, sy * self.y_m, self.z_m) for sx, sy in SIGNS_FR_FL_BR_BL
        )

    def drag_torques_m(self) -> tuple[float, ...]:
        """Signed rotor drag torque of each EDF about its axis per N of thrust, N m / N."""
        return tuple(s * self.drag_torque_per_thrust_m for s in self.drag_torque_sign)

    def axes(self) -> tuple[tuple[float, float, float], ...]:
        """Unit thrust directions in the trunk frame; tilt leans each axis away from the centre."""
        t = math.radians(self.tilt_deg)
        return tuple((0.0, sy * math.sin(t), math.cos(t)) for _, sy in SIGNS_FR_FL_BR_BL)


@dataclass(frozen=True)
class ContactParams:
    """Foot-ground contact. MuJoCo has one sliding coefficient; the static one is used."""

    friction: float = 0.6  # [HROM] static coefficient; thesis sim used 0.5/0.3 (ch. 5.2)
    torsional_friction: float = 0.005  # MuJoCo default
    rolling_friction: float = 0.0001  # MuJoCo default

    def __post_init__(self) -> None:
        _positive("contact.friction", self.friction)
        _non_negative("contact.torsional_friction", self.torsional_friction)
        _non_negative("contact.rolling_friction", self.rolling_friction)


@dataclass(frozen=True)
class SimParams:
    """Physics options; the timestep was chosen for servo stability (docs: Robot model)."""

    timestep_s: float = 0.002
    integrator: str = "implicitfast"  # implicit damping keeps the stiff servos stable

    def __post_init__(self) -> None:
        require(is_finite_number(self.timestep_s) and 0 < self.timestep_s <= 0.01, "sim.timestep_s",
                 "in (0, 0.01] s", self.timestep_s)
        allowed = ("euler", "implicit", "implicitfast", "rk4")
        require(self.integrator in allowed, "sim.integrator", f"one of {allowed}", self.integrator)


@dataclass(frozen=True)
class RobotParams:
    """Everything about the robot; the MuJoCo model and controllers are built from this."""

    trunk: TrunkParams = field(default_factory=TrunkParams)
    leg: LegParams = field(default_factory=LegParams)
    servo: ServoParams = field(default_factory=ServoParams)
    foot: FootParams = field(default_factory=FootParams)
    thruster: ThrusterParams = field(default_factory=ThrusterParams)
    contact: ContactParams = field(default_factory=ContactParams)
    sim: SimParams = field(default_factory=SimParams)

    @property
    def total_mass_kg(self) -> float:
        return self.trunk.mass_kg + 4 * self.leg.mass_kg + self.thruster.unit_mass_kg

    def hip_positions_m(self) -> tuple[tuple[float, float, float], ...]:
        """Hip joint positions in the trunk frame, order FR, FL, BR, BL."""
        return tuple(
            (sx * self.trunk.hip_x_m, sy * self.trunk.hip_y_m, 0.0)
            for sx, sy in SIGNS_FR_FL_BR_BL
        )

    @property
    def stance_height_m(self) -> float:
        """Trunk centre above the ground when standing with feet under the hips."""
        return self.leg.stance_depth_m + self.foot.sole_depth_m


# (x sign, y sign) of each leg's hip and thruster, in the one leg order FR, FL, BR, BL.
SIGNS_FR_FL_BR_BL: tuple[tuple[int, int], ...] = ((1, -1), (1, 1), (-1, -1), (-1, 1))

SCENES: tuple[str, ...] = ("flat", "beam")


@dataclass(frozen=True)
class SceneParams:
    """The world around the robot: flat ground, or a raised narrow beam along +x."""

    name: str = "flat"  # one of SCENES
    beam_width_m: float = 0.1  # [thesis 5.2] narrow path width
    beam_height_m: float = 0.3  # assumed: high enough that a foot that misses it drops
    # 20 s at 0.2 m/s needs 4 m; a learned gait that runs at 0.5 m/s walked off a 5.5 m beam's
    # end within 10 s, so the beam outlasts any episode at up to 1 m/s.
    beam_length_m: float = 12.0
    beam_start_x_m: float = -0.75  # the beam starts behind the robot's start position

    def __post_init__(self) -> None:
        require(self.name in SCENES, "scene", f"one of {SCENES}", self.name)
        require(is_finite_number(self.beam_width_m) and 0 < self.beam_width_m <= 2.0,
                "beam_width_m", "in (0, 2] m", self.beam_width_m)
        _positive("beam_height_m", self.beam_height_m)
        _positive("beam_length_m", self.beam_length_m)
        require(is_finite_number(self.beam_start_x_m), "beam_start_x_m", "finite",
                self.beam_start_x_m)

    @property
    def support_height_m(self) -> float:
        """Height of the surface the robot stands on at the start."""
        return self.beam_height_m if self.name == "beam" else 0.0
