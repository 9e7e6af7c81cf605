"""Raw mj_step rate of the Husky model on each scene against Gymnasium's Ant-v5 model.

    python benchmarks/mj_step_rate.py [--steps 20000] [--repeats 7]

Prints the median steps/s over repeats and the ratio to Ant, measured in the same run.
"""

from __future__ import annotations

import argparse

from timing import ant_model, mj_steps_per_second

from husky_gym.robot.model import build_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    models = {"husky flat": build_model(scene="flat"), "husky beam": build_model(scene="beam"),
              "Ant-v5": ant_model()}
    rates = {name: mj_steps_per_second(m, args.steps, args.repeats) for name, m in models.items()}
    ant = rates["Ant-v5"]
    header = ("model", "timestep s", "steps/s", "vs Ant", "sim s per wall s")
    print(f"{header[0]:<12} {header[1]:>10} {header[2]:>10} {header[3]:>7} {header[4]:>17}")
    for name, rate in rates.items():
        dt = models[name].opt.timestep
        print(f"{name:<12} {dt:>10.4f} {rate:>10.0f} {rate / ant:>7.2f} {rate * dt:>17.1f}")


if __name__ == "__main__":
    main()
