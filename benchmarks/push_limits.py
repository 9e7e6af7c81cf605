"""The largest lateral push the robot absorbs on the beam: the physics' bounds and the sim's.

    python benchmarks/push_limits.py [--episodes 20] [--policies mpc] [--bounds-only]

Bounds (printed first), for the default robot (mass m, CoM height h over the soles, roll
inertia I_s about the support line, friction mu = 0.6, EDFs at the bias thrust):
- pendulum: a push J at the trunk gives the lean angular momentum J h about the support line;
  the EDFs' largest roll torque M against gravity's m g h phi stops it only if
  J <= M sqrt(I_s / (m g h)) / h, with M the roll torque at the vertical force held.
- friction: the feet hold the push force F only while F <= mu (m g - Fz).
- stepping: a step captures the push only within the path, if the capture point offset
  v / omega of the CoM's speed over the support v = J h^2 / I_s (omega below) is under the
  half-width.
- stepping and roll torque together: the pendulum about the support line with the EDFs' roll
  torque M as a centroidal-moment offset c = M / (m g) (the CMP of a flywheel pendulum): a push
  J gives the CoM the speed v = J h^2 / I_s over the support and the capture point
  xi = v / omega, omega = sqrt(m g h / I_s). A foot landing at the path's edge w / 2 a delay
  T after the push captures it only if (xi - c) e^(omega T) <= w / 2, so
  J <= (I_s omega / h^2) (c + (w / 2) e^(-omega T)); with no step, J <= (I_s omega / h^2) c
  (the pendulum bound), with M = 0 and T = 0 the stepping bound. Friction caps it too: the
  robot's lateral momentum J must be stopped by mu (m g - Fz) within the half-width,
  J <= sqrt(2 m mu (m g - Fz) w / 2). Either at the bias thrust, or at the best constant
  total thrust Fz (more thrust buys roll torque up to Fz = 40 N and unloads the feet). The
  trot lands a foot every half period, so for a push at a random time T is uniform on
  [0, period / 2].
- per episode: the rung's pushes as the env draws them (magnitude x push_scale, 0.1 s, every
  2-4 s of the 10 s episode, the first after 2-4 s); an episode succeeds at most when the bound
  holds for each of its pushes (Monte Carlo over 100,000 episodes). Generous everywhere: the
  push counts as an impulse at its end, the EDFs give M at once (they lag 60 ms), any landing
  can reach the edge, the robot starts each push centred and upright.

Sim: one push of 0.1 s at t = 3 s (random sign), the episode scored at 5 s, on the 0.1 m beam
(``HuskyNarrowPath-v1``) and the 0.05 m line (``HuskyLine-v0``), EDFs vertical and tilted
(``edf_tilt_deg``, outward positive), seeds 0 .. N-1, each impulse's success rate.
"""

from __future__ import annotations

import argparse
import functools
import math
import warnings

import gymnasium as gym
import numpy as np

import husky_gym  # noqa: F401
from husky_gym.control.thrust_mpc import support_pendulum
from husky_gym.dynamics.hrom import HROM, HROMOptions
from husky_gym.envs import EPISODE_S, PUSHES
from husky_gym.robot.params import GRAVITY_MPS2, RobotParams, ThrusterParams
from husky_gym.training.evaluation import EnvSpec, evaluate, summarise

IMPULSES_NS = (0.6, 0.9, 1.2, 1.5, 1.8, 2.1, 2.4)
RUNGS = (1.0, 1.5, 2.0)  # push_scale of the v1 pushes (HuskyNarrowPathPush-v2's ladder)
PATHS = (("beam 0.1 m", "HuskyNarrowPath-v1", 0.1), ("line 0.05 m", "HuskyLine-v0", 0.05))
TILTS_DEG = (0.0, -15.0, 15.0)
MU = 0.6
BIAS_FZ_N = 20.0  # 4 x the 5 N bias


@functools.cache
def _pendulum(tilt_deg: float = 0.0) -> tuple[HROM, float, float, float, float]:
    """The thrust MPC's pendulum (the free-flight HROM, its allocation about the CoM): the
    HROM, m, h, I_s and omega = sqrt(m g h / I_s)."""
    robot = RobotParams(thruster=ThrusterParams(tilt_deg=tilt_deg))
    hrom = HROM(robot, options=HROMOptions(ground=False))
    m = hrom.mass_kg
    h, inertia = support_pendulum(hrom)
    return hrom, m, h, inertia, math.sqrt(m * GRAVITY_MPS2 * h / inertia)


def bounds(tilt_deg: float, fz_n: float, half_width_m: float) -> dict[str, float]:
    """The three bounds of the module doc, N s (the friction one as a force, N)."""
    hrom, m, h, inertia, omega = _pendulum(tilt_deg)
    roll = float(hrom.allocation.max_roll_torque(fz_n))
    g = GRAVITY_MPS2
    return {"roll_torque_nm": roll,
            "pendulum_ns": roll * math.sqrt(inertia / (m * g * h)) / h,
            "friction_n": MU * (m * g - fz_n),
            "stepping_ns": inertia * omega / h**2 * half_width_m}


@functools.cache
def _thrusts(best_thrust: bool) -> tuple[np.ndarray, np.ndarray]:
    """The total thrusts held, N (the bias alone, or a grid up to the weight; the feet bear the
    rest), and each one's centroidal-moment offset M / (m g), m."""
    hrom, m, _, _, _ = _pendulum()
    weight = m * GRAVITY_MPS2
    fz = np.linspace(0.0, weight, 88) if best_thrust else np.array([BIAS_FZ_N])
    return fz, np.array([float(hrom.allocation.max_roll_torque(f)) for f in fz]) / weight


def capture_ceiling(half_width_m: float, delay_s: np.ndarray, step: bool = True,
                    best_thrust: bool = False) -> np.ndarray:
    """The largest push (N s) captured by roll torque, a foot landing at the path's edge
    delay_s after the push (step=False: none) and friction (module doc), vertical EDFs at the
    bias thrust or (best_thrust) at the best constant total thrust. delay_s: any shape; the
    result has its shape."""
    _, m, h, inertia, omega = _pendulum()
    fz, offset = _thrusts(best_thrust)
    stop = np.sqrt(2.0 * m * MU * (m * GRAVITY_MPS2 - fz) * half_width_m)
    delay = np.asarray(delay_s, dtype=float)[..., None]
    room = half_width_m * np.exp(-omega * delay) if step else 0.0
    lean = inertia * omega / h**2 * (offset + room)
    return np.minimum(lean, stop).max(axis=-1)


def episode_ceiling(half_width_m: float, push_scale: float, period_s: float,
                    step: bool = True, best_thrust: bool = False, episodes: int = 100_000,
                    seed: int = 0) -> float:
    """The most episodes of a push rung any controller finishes by ``capture_ceiling``:
    Monte Carlo over the env's push schedule and each push's delay to the next landing."""
    rng = np.random.default_rng(seed)
    low, high = PUSHES["push_magnitude"]
    gap = PUSHES["push_interval"]
    duration = PUSHES["push_duration"][0]
    survive = np.ones(episodes, dtype=bool)
    start = rng.uniform(*gap, episodes)
    while (start < EPISODE_S).any():
        impulse = rng.uniform(low, high, episodes) * push_scale * duration
        delay = rng.uniform(0.0, period_s / 2.0, episodes)
        held = impulse <= capture_ceiling(half_width_m, delay, step, best_thrust)
        survive &= held | (start >= EPISODE_S)
        start = start + duration + rng.uniform(*gap, episodes)
    return float(survive.mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--policies", nargs="+", default=["mpc"])
    parser.add_argument("--bounds-only", action="store_true", help="print the bounds, no sim")
    args = parser.parse_args()
    print("bounds at the bias thrust (Fz 20 N) and at Fz 40 N:")
    for tilt in TILTS_DEG:
        for fz in (BIAS_FZ_N, 40.0):
            b = bounds(tilt, fz, 0.05)
            print(f"  tilt {tilt:+5.1f} deg, Fz {fz:4.0f} N: roll torque "
                  f"{b['roll_torque_nm']:.2f} N m, pendulum J <= {b['pendulum_ns']:.2f} N s, "
                  f"friction F <= {b['friction_n']:.1f} N")
    for label, _, width in PATHS:
        step = bounds(0.0, BIAS_FZ_N, width / 2)["stepping_ns"]
        print(f"  stepping on the {label}: J <= {step:.2f} N s")
    period = gym.make("HuskyNarrowPathPush-v2").unwrapped.batch.pipeline.placement.table.period_s
    widths = (("beam 0.1 m", 0.1), ("beam 0.08 m", 0.08), ("line 0.05 m", 0.05))
    delays = np.array([0.0, period / 4, period / 2])
    for best, thrust in ((False, f"at the bias thrust ({BIAS_FZ_N:.0f} N)"),
                         (True, "at the best constant thrust")):
        print(f"\nroll torque, an ideal step and friction together, vertical EDFs {thrust}; "
              f"a landing every {period / 2:.2f} s: J <= ... N s")
        for label, width in widths:
            caps = capture_ceiling(width / 2, delays, best_thrust=best)
            alone = float(capture_ceiling(width / 2, np.array(0.0), False, best))
            print(f"  {label}: no step {alone:.2f}; a landing after "
                  + ", ".join(f"{t:.3f} s {c:.2f}" for t, c in zip(delays, caps)))
        print("  most episodes any controller finishes per rung of the v1 pushes "
              "(push_scale), no step / ideal steps:")
        for label, width in widths:
            cells = ", ".join(
                f"x{k:g} {100 * episode_ceiling(width / 2, k, period, False, best):.0f}"
                f" / {100 * episode_ceiling(width / 2, k, period, True, best):.0f} %"
                for k in RUNGS)
            print(f"    {label}: {cells}")
    if args.bounds_only:
        return
    seeds = list(range(args.episodes))
    print(f"\nsim: one 0.1 s push at 3 s, success at 5 s, {args.episodes} seeds per cell")
    print(f"{'path':<12} {'tilt':>6} {'policy':<8} "
          + " ".join(f"{j:>5.1f}" for j in IMPULSES_NS) + "  (N s)")
    for label, env_id, _ in PATHS:
        for tilt in TILTS_DEG:
            for name in args.policies:
                rates = []
                for j in IMPULSES_NS:
                    f = j / 0.1
                    spec = EnvSpec(env_id, {"push_magnitude": (f, f),
                                            "push_duration": (0.1, 0.1),
                                            "push_interval": (3.0, 3.0), "edf_tilt_deg": tilt,
                                            "max_episode_steps": 500})
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        row = summarise(evaluate([name], [spec], seeds, progress=False))[0]
                    rates.append(row["success_rate"])
                print(f"{label:<12} {tilt:>+6.1f} {name:<8} "
                      + " ".join(f"{100 * r:>4.0f}%" for r in rates), flush=True)


if __name__ == "__main__":
    main()
