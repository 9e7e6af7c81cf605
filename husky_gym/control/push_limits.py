"""Upper bounds on the lateral push the robot can absorb on a narrow path: pure functions of the
robot's parameters, numpy only.

The robot is the thrust MPC's pendulum (``support_pendulum`` of the free-flight HROM, its
allocation about the CoM): mass m, CoM height h over the soles, roll inertia I_s about the
support line, omega = sqrt(m g h / I_s). Pushes are impulses J, N s; widths and offsets m.

- pendulum: the EDFs' largest roll torque M at the vertical force Fz held stops the lean
  angular momentum J h only if J <= M sqrt(I_s / (m g h)) / h.
- friction: the feet hold a push force F only while F <= mu (m g - Fz).
- stepping: a step captures the push only if the capture point offset v / omega of the CoM's
  speed v = J h^2 / I_s is under the path's half-width: J <= I_s omega / h^2 (w / 2).
- all three together (``capture_ceiling``): the roll torque as a centroidal-moment offset
  c = M / (m g); a foot landing at the edge a delay T after the push captures it only if
  (xi - c) e^(omega T) <= w / 2, so J <= (I_s omega / h^2) (c + (w / 2) e^(-omega T)), capped
  by friction stopping the momentum within the half-width, J <= sqrt(2 m mu (m g - Fz) w / 2).
- per episode (``episode_ceiling``): Monte Carlo over an env's push schedule, each push's delay
  to the next landing uniform on [0, period / 2] (the trot lands a foot every half period).

Every bound is generous: the push counts as an impulse at its end, the EDFs give M at once,
any landing reaches the edge, each push finds the robot centred and upright. The derivation and
the figures are in the docs' Physics limits page.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping

import numpy as np

from husky_gym.control.thrust_mpc import support_pendulum
from husky_gym.dynamics.hrom import HROM, HROMOptions
from husky_gym.robot.params import GRAVITY_MPS2, RobotParams, ThrusterParams

MU = 0.6  # ContactParams.friction, the envs' nominal friction
BIAS_FZ_N = 20.0  # 4 x the envs' 5 N bias thrust


@functools.cache
def pendulum(tilt_deg: float = 0.0) -> tuple[HROM, float, float, float, float]:
    """The default robot with its EDFs tilted ``tilt_deg`` (outward positive) as the thrust
    MPC's pendulum: the free-flight HROM, m (kg), h (m), I_s (kg m^2) and omega (1/s)."""
    robot = RobotParams(thruster=ThrusterParams(tilt_deg=tilt_deg))
    hrom = HROM(robot, options=HROMOptions(ground=False))
    m = hrom.mass_kg
    h, inertia = support_pendulum(hrom)
    return hrom, m, h, inertia, math.sqrt(m * GRAVITY_MPS2 * h / inertia)


def bounds(tilt_deg: float, fz_n: float, half_width_m: float, mu: float = MU
           ) -> dict[str, float]:
    """The one-mechanism bounds at the vertical force ``fz_n``: the roll torque (N m), the
    pendulum and stepping bounds (N s) and the friction bound (a force, N)."""
    hrom, m, h, inertia, omega = pendulum(tilt_deg)
    roll = float(hrom.allocation.max_roll_torque(fz_n))
    g = GRAVITY_MPS2
    return {"roll_torque_nm": roll,
            "pendulum_ns": roll * math.sqrt(inertia / (m * g * h)) / h,
            "friction_n": mu * (m * g - fz_n),
            "stepping_ns": inertia * omega / h**2 * half_width_m}


@functools.cache
def _thrusts(best_thrust: bool) -> tuple[np.ndarray, np.ndarray]:
    """The total thrusts held, N (the bias alone, or a grid up to the weight; the feet bear the
    rest), and each one's centroidal-moment offset M / (m g), m."""
    hrom, m, _, _, _ = pendulum()
    weight = m * GRAVITY_MPS2
    fz = np.linspace(0.0, weight, 88) if best_thrust else np.array([BIAS_FZ_N])
    return fz, np.array([float(hrom.allocation.max_roll_torque(f)) for f in fz]) / weight


def capture_ceiling(half_width_m: float, delay_s: np.ndarray, step: bool = True,
                    best_thrust: bool = False, mu: float = MU) -> np.ndarray:
    """The largest push (N s) captured by roll torque, a foot landing at the path's edge
    ``delay_s`` after the push (``step=False``: none) and friction, vertical EDFs at the bias
    thrust or (``best_thrust``) at the best constant total thrust. ``delay_s``: any shape; the
    result has its shape."""
    _, m, h, inertia, omega = pendulum()
    fz, offset = _thrusts(best_thrust)
    stop = np.sqrt(2.0 * m * mu * (m * GRAVITY_MPS2 - fz) * half_width_m)
    delay = np.asarray(delay_s, dtype=float)[..., None]
    room = half_width_m * np.exp(-omega * delay) if step else 0.0
    lean = inertia * omega / h**2 * (offset + room)
    return np.minimum(lean, stop).max(axis=-1)


def episode_ceiling(half_width_m: float, push_scale: float, period_s: float,
                    pushes: Mapping[str, tuple[float, float]], episode_s: float,
                    step: bool = True, best_thrust: bool = False, episodes: int = 100_000,
                    seed: int = 0) -> float:
    """The largest share of episodes any controller finishes by ``capture_ceiling``.

    ``pushes`` is an env's push schedule (``push_magnitude`` N, ``push_interval`` s and
    ``push_duration`` s ranges, as ``husky_gym.envs.PUSHES``), its magnitudes times
    ``push_scale``; ``episode_s`` the episode's length, s; ``period_s`` the gait's period.
    An episode succeeds when every push it meets is within the bound at its delay."""
    rng = np.random.default_rng(seed)
    low, high = pushes["push_magnitude"]
    gap = pushes["push_interval"]
    duration = pushes["push_duration"][0]
    survive = np.ones(episodes, dtype=bool)
    start = rng.uniform(*gap, episodes)
    while (start < episode_s).any():
        impulse = rng.uniform(low, high, episodes) * push_scale * duration
        delay = rng.uniform(0.0, period_s / 2.0, episodes)
        held = impulse <= capture_ceiling(half_width_m, delay, step, best_thrust)
        survive &= held | (start >= episode_s)
        start = start + duration + rng.uniform(*gap, episodes)
    return float(survive.mean())
