"""The lab's Stabilize against the pendulum PID and the thrust MPC, and the servos' current.
Feeds docs/lab-setup.md#stabilize-against-the-pendulum-pid-and-the-mpc and
docs/lab-setup.md#the-servos-power-draw.

    python experiments/lab_setup.py [--episodes 20]

Table 1: success (no termination in 10 s) and RMS trunk roll of each thrust baseline
(``stabilize``, ``pid``, ``mpc``; every one on ``base_thrust="none"``) on flat ground and on the
beam, without and with the v1 lateral pushes, over seeded episodes (robot i of a batch seeded
0 + i), point feet. Table 2: the servos' supply current on ``HuskyLabTrot-v0`` (cross feet, the
rope, the Stabilize base) held on the rope standing, and walking after the rope has lowered the
robot to its share, beside the thesis' 1.7 A and 2.0 A at 30 V.
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import husky_gym  # noqa: F401
from husky_gym.envs import PUSHES
from husky_gym.evaluation import EnvSpec, evaluate, summarise

CELLS = (("flat", "HuskyWalk-v1", {}), ("flat, pushes", "HuskyWalk-v1", PUSHES),
         ("beam", "HuskyNarrowPath-v1", {}), ("beam, pushes", "HuskyNarrowPathPush-v2", {}))
POLICIES = ("stabilize", "pid", "mpc")


def episodes(env_id: str, kwargs: dict, policy: str, n: int) -> tuple[float, float, float]:
    """Success rate, mean of the episodes' RMS roll (deg) and mean distance walked (m) of n
    seeded episodes (evaluate.py's runner, as one batch)."""
    row = summarise(evaluate([policy], [EnvSpec(env_id, kwargs)], list(range(n)),
                             progress=False))[0]
    return row["success_rate"], row["rms_roll_deg"], row["distance_m"]


def supply_current(stand: bool, seconds: float, from_s: float) -> float:
    """Mean supply current of the 12 servos on HuskyLabTrot-v0 between from_s and seconds."""
    kwargs = {"rope_fraction": 1.0, "rope_lowering_s": 0.0, "gait_rate": 1e-6} if stand else {}
    env = gym.make("HuskyLabTrot-v0", **kwargs)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    currents = []
    for k in range(int(seconds * 100)):
        _, _, terminated, _, info = env.step(zero)
        if terminated:
            raise RuntimeError(f"the lab trot ended early: {info['failure']}")
        if k >= from_s * 100:
            currents.append(info["servo_current_a"])
    return float(np.mean(currents))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    print(f"thrust baselines, {args.episodes} seeded episodes of 10 s per cell, point feet")
    print(f"{'cell':<14} {'policy':<10} {'success':>8} {'RMS roll':>9} {'walked':>7}")
    for label, env_id, kwargs in CELLS:
        for name in POLICIES:
            ok, rms, x = episodes(env_id, kwargs, name, args.episodes)
            print(f"{label:<14} {name:<10} {100 * ok:>7.0f}% {rms:>7.3f}deg {x:>6.2f}m",
                  flush=True)
    stand = supply_current(stand=True, seconds=3.0, from_s=1.0)
    walk = supply_current(stand=False, seconds=10.0, from_s=4.0)
    print("\nservo supply current at 30 V, HuskyLabTrot-v0 (sim) vs the thesis")
    print(f"held on the rope, standing:  {stand:.2f} A  (thesis 1.7 A; the idle draw is "
          "calibrated to it)")
    print(f"walking, rope at its share:  {walk:.2f} A  (thesis 2.0 A)")
    assert math.isfinite(stand) and math.isfinite(walk)


if __name__ == "__main__":
    main()
