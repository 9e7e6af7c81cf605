"""Policies on HuskyNarrowPathPush-v2 off the conditions they were tuned or trained on.

    python benchmarks/robustness_grid.py --policies pid mpc ppo-narrowpath-push \
        [--episodes 50] [--workers 2] [--out results/robustness_grid] [--points ...]

Every grid point changes one condition from the nominal env (beam 0.1 m, friction 0.6, nominal
trunk mass and thrust, 8-12 N pushes) and switches every domain randomisation off, so agents
trained with randomisation meet the same env as the baselines; all policies run the same
seeded episodes. Prints one Markdown table (success with its 95 % interval, distance, RMS roll,
cone-violation rate, EDF energy, failures) and writes it with the per-episode JSON to --out.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path

from husky_gym.robot.params import ContactParams
from husky_gym.training.evaluation import EnvSpec, evaluate, summarise

ENV_ID = "HuskyNarrowPathPush-v2"
MU = ContactParams().friction  # the nominal foot friction, 0.6
NOMINAL = {"friction_range": (1.0, 1.0), "trunk_mass_range": (1.0, 1.0),
           "thrust_gain_range": (1.0, 1.0), "beam_width_range": (1.0, 1.0)}
GRID = {
    "nominal": {},
    "beam 0.08 m": {"beam_width": 0.08},
    "beam 0.12 m": {"beam_width": 0.12},
    "friction 0.35": {"friction_range": (0.35 / MU, 0.35 / MU)},
    "friction 0.8": {"friction_range": (0.8 / MU, 0.8 / MU)},
    "trunk mass -15 %": {"trunk_mass_range": (0.85, 0.85)},
    "trunk mass +15 %": {"trunk_mass_range": (1.15, 1.15)},
    "pushes 1.5 x": {"push_magnitude": (12.0, 18.0)},
}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policies", nargs="+", default=["pid", "mpc"])
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--points", nargs="+", default=list(GRID), choices=list(GRID))
    p.add_argument("--out", type=Path, default=Path("results/robustness_grid"))
    args = p.parse_args(argv)

    specs = {name: EnvSpec(ENV_ID, {**NOMINAL, **GRID[name]}) for name in args.points}
    label_to_point = {spec.label: name for name, spec in specs.items()}
    seeds = list(range(args.seed, args.seed + args.episodes))
    episodes = evaluate(args.policies, list(specs.values()), seeds, args.workers,
                        progress=False)
    rows = summarise(episodes)
    lines = [f"{ENV_ID}, seeds {seeds[0]}-{seeds[-1]} for every policy and grid point; "
             "domain randomisation off",
             "",
             "| condition | policy | success (95 % CI) | distance m | RMS roll deg | "
             "cone viol. | EDF energy J | failures |",
             "|---|---|---|---|---|---|---|---|"]
    for point in args.points:
        for r in (r for r in rows if label_to_point[r["env"]] == point):
            lines.append(
                f"| {point} | {r['policy']} | {r['success_rate']:.0%} "
                f"({r['success_low']:.0%}-{r['success_high']:.0%}) | {r['distance_m']:.2f} | "
                f"{r['rms_roll_deg']:.2f} | {r['cone_violation_rate']:.3f} | "
                f"{r['thrust_energy_j']:.0f} | {r['failures'] or '-'} |")
    table = "\n".join(lines)
    print(table)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.md").write_text(table + "\n")
    (args.out / "results.json").write_text(json.dumps(
        {"rows": rows, "episodes": [asdict(e) for e in episodes]}, indent=1, default=float))
    print(f"wrote {args.out / 'results.md'} and results.json")


if __name__ == "__main__":
    main()
