"""Forward speed on the 0.1 m beam against the gait's clock: what a speed command asks for.
Feeds docs/environments/HuskyNarrowPathSpeed-v0.md (the clock against speed table).

    python experiments/speed_clock.py [--robots 8] [--seconds 10] [--rates 0.5 1 1.25 1.5 1.75 2]

For each clock rate (``gait_rate``, the nominal gait x rate), ``--robots`` seeded robots of
``HuskyNarrowPath-v1`` under a base thrust controller walk the open-loop gait (zero action) for
``--seconds``: the share that stays on the beam and their mean forward speed (distance / time).
``HuskyNarrowPathSpeed-v0`` commands 0.1-0.4 m/s; its last action entry a sets the clock to
1 + a times the nominal one.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import husky_gym  # noqa: F401


def run(rate: float, robots: int, seconds: float, base: str) -> tuple[float, float]:
    """(success share, mean speed of the robots that stayed on the beam, m/s)."""
    steps = int(round(seconds * 100))
    env = gym.make_vec("HuskyNarrowPath-v1", num_envs=robots, base_thrust=base,
                       gait_rate=rate, max_episode_steps=steps + 1,
                       vectorization_mode="vector_entry_point")
    dt = env.batch.dt
    env.reset(seed=0)
    action = np.zeros((robots, *env.single_action_space.shape), dtype=np.float32)
    alive, distance = np.ones(robots, dtype=bool), np.zeros(robots)
    for _ in range(steps):
        _, _, terminated, _, info = env.step(action)
        distance += np.where(alive, info["x_velocity"] * dt, 0.0)
        alive &= ~terminated
    env.close()
    speed = float(distance[alive].mean() / seconds) if alive.any() else float("nan")
    return float(alive.mean()), speed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rates", type=float, nargs="+", default=[0.5, 1, 1.25, 1.5, 1.75, 2])
    parser.add_argument("--base", default="mpc", choices=("pid", "mpc"))
    args = parser.parse_args()
    print(f"HuskyNarrowPath-v1, base {args.base}, zero action, {args.robots} seeded robots, "
          f"{args.seconds:g} s")
    print(f"{'clock':>6} {'on the beam':>12} {'speed m/s':>10}")
    for rate in args.rates:
        success, speed = run(rate, args.robots, args.seconds, args.base)
        print(f"{rate:>6.2f} {success:>12.0%} {speed:>10.3f}", flush=True)


if __name__ == "__main__":
    main()
