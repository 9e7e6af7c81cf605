"""The largest lateral push the robot absorbs on the beam: the physics' bounds and the sim's.

    python benchmarks/push_limits.py [--episodes 20] [--policies mpc]

Bounds (printed first), for the default robot (mass m, CoM height h over the soles, roll
inertia I_s about the support line, friction mu = 0.6, EDFs at the bias thrust):
- pendulum: a push J at the trunk gives the lean angular momentum J h about the support line;
  the EDFs' largest roll torque M against gravity's m g h phi stops it only if
  J <= M sqrt(I_s / (m g h)) / h, with M the roll torque at the vertical force held.
- friction: the feet hold the push force F only while F <= mu (m g - Fz).
- stepping: a step captures the sideways speed J / m only within the path, if the capture
  point offset (J / m) / sqrt(g / h) is under the half-width.

Sim: one push of 0.1 s at t = 3 s (random sign), the episode scored at 5 s, on the 0.1 m beam
(``HuskyNarrowPath-v1``) and the 0.05 m line (``HuskyLine-v0``), EDFs vertical and tilted
(``edf_tilt_deg``, outward positive), seeds 0 .. N-1, each impulse's success rate.
"""

from __future__ import annotations

import argparse
import math
import warnings

import husky_gym  # noqa: F401
from husky_gym.control.thrust_mpc import support_pendulum
from husky_gym.dynamics.hrom import HROM, HROMOptions
from husky_gym.robot.params import GRAVITY_MPS2, RobotParams, ThrusterParams
from husky_gym.training.evaluation import EnvSpec, evaluate, summarise

IMPULSES_NS = (0.6, 0.9, 1.2, 1.5, 1.8, 2.1, 2.4)
PATHS = (("beam 0.1 m", "HuskyNarrowPath-v1", 0.1), ("line 0.05 m", "HuskyLine-v0", 0.05))
TILTS_DEG = (0.0, -15.0, 15.0)
MU = 0.6
BIAS_FZ_N = 20.0  # 4 x the 5 N bias


def bounds(tilt_deg: float, fz_n: float, half_width_m: float) -> dict[str, float]:
    """The three bounds of the module doc, N s (the friction one as a force, N)."""
    robot = RobotParams(thruster=ThrusterParams(tilt_deg=tilt_deg))
    # The thrust MPC's pendulum: the free-flight HROM, its allocation about the CoM.
    hrom = HROM(robot, options=HROMOptions(ground=False))
    m = hrom.mass_kg
    h, inertia = support_pendulum(hrom)
    roll = float(hrom.allocation.max_roll_torque(fz_n))
    g = GRAVITY_MPS2
    return {"roll_torque_nm": roll,
            "pendulum_ns": roll * math.sqrt(inertia / (m * g * h)) / h,
            "friction_n": MU * (m * g - fz_n),
            "stepping_ns": m * half_width_m * math.sqrt(g / h)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--policies", nargs="+", default=["mpc"])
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
