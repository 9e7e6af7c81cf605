"""The robustness grid: policies on HuskyNarrowPathPush-v2 off the conditions they were tuned
or trained on (``evaluate.py --grid``).

    python evaluate.py --grid [POINT ...] --policies pid mpc ppo-narrowpath-push \
        [--episodes 50] [--workers 2] [--out results/robustness_grid] \
        [--with-rows EARLIER/results.json]

Every grid point changes one condition from the nominal env (beam 0.1 m, friction 0.6, nominal
trunk mass and thrust, 8-12 N pushes) and switches every domain randomisation off, so agents
trained with randomisation meet the same env as the baselines; all policies run the same
seeded episodes. Prints one Markdown table (success with its 95 % interval, distance, RMS roll,
cone-violation rate, EDF energy, failures) and writes it with the per-episode JSON and a figure
(success per condition and policy, with the 95 % intervals: grid.png) to --out.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from husky_gym.evaluation.plots import _pyplot, policy_colours, policy_label
from husky_gym.evaluation.runner import EnvSpec, evaluate
from husky_gym.evaluation.stats import summarise
from husky_gym.robot.params import ContactParams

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
    "pushes 1.5 x": {"push_scale": 1.5},
    "pushes 2 x": {"push_scale": 2.0},
}


def grid_figure(rows: list[dict], points: list[str], point_of: dict[str, str],
                policies: list[str], path: Path, episodes: int) -> None:
    """Success of each policy at each grid point as grouped bars with 95 % intervals."""
    import numpy as np

    plt = _pyplot()

    colours = policy_colours(policies)
    width = 0.8 / len(policies)
    fig, ax = plt.subplots(figsize=(max(7.0, 1.1 * len(points) + 2), 3.6), dpi=110)
    x = np.arange(len(points))
    for k, policy in enumerate(policies):
        found = {point_of[r["env"]]: r for r in rows if r["policy"] == policy}
        rate = np.array([100 * found[p]["success_rate"] for p in points])
        low = np.array([100 * found[p]["success_low"] for p in points])
        high = np.array([100 * found[p]["success_high"] for p in points])
        ax.bar(x + (k - (len(policies) - 1) / 2) * width, rate, width,
               yerr=np.maximum([rate - low, high - rate], 0.0), capsize=2, color=colours[policy],
               label=policy_label(policy), error_kw={"elinewidth": 0.8})
    ax.set_xticks(x, points, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 105)
    ax.axhline(95, color="0.5", lw=0.6, ls="--")
    ax.set_title(f"{ENV_ID} off its nominal conditions ({episodes} seeded episodes each, "
                 "randomisation off)", fontsize=9)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _earlier_rows(path: Path, specs: dict[str, EnvSpec], seeds: list[int],
                  running: list[str]) -> tuple[list[dict], list[dict]]:
    """The rows and episodes of an earlier run's results.json for the policies not run now; it
    must cover every grid point of this run with the same seeds."""
    try:
        earlier = json.loads(path.read_text())
        rows, episodes = earlier["rows"], earlier["episodes"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        why = f"no {err} entry" if isinstance(err, KeyError) else str(err)
        raise ValueError(f"--with-rows {path}: not a robustness grid's results.json "
                         f"({why})") from None
    labels = {spec.label for spec in specs.values()}
    kept = [r for r in rows if r["policy"] not in running and r["env"] in labels]
    for policy in dict.fromkeys(r["policy"] for r in kept):
        for label in labels:
            ran = sorted(e["seed"] for e in episodes
                         if e["policy"] == policy and e["env"] == label)
            if ran != sorted(seeds):
                raise ValueError(f"--with-rows {path}: {policy} at {label} ran seeds "
                                 f"{ran[:3]}... ({len(ran)}), this run {seeds[0]}-{seeds[-1]}")
    if not kept:
        raise ValueError(f"--with-rows {path}: no rows of other policies at these points")
    policies = {r["policy"] for r in kept}
    return kept, [e for e in episodes if e["policy"] in policies and e["env"] in labels]


def run_grid(policies: list[str], points: list[str], episodes: int, out: Path, seed: int = 0,
             workers: int = 1, with_rows: Path | None = None, progress: bool = False,
             figure: bool = True) -> str:
    """Every policy at every grid point on the same seeded episodes; writes ``results.md``
    (the table, also returned), ``results.json`` (rows and episodes) and, with ``figure``,
    ``grid.png`` to ``out``. ``with_rows``: an earlier run's results.json over the same
    points and seeds, whose other policies join the table and the figure without being run
    again. ValueError
    for an unknown point or unusable ``with_rows``, before anything runs."""
    unknown = [p for p in points if p not in GRID]
    if unknown:
        raise ValueError(f"--grid: unknown points {unknown}; the grid has {list(GRID)}")
    specs = {name: EnvSpec(ENV_ID, {**NOMINAL, **GRID[name]}) for name in points}
    label_to_point = {spec.label: name for name, spec in specs.items()}
    seeds = list(range(seed, seed + episodes))
    earlier, earlier_episodes = (([], []) if with_rows is None
                                 else _earlier_rows(with_rows, specs, seeds, policies))
    shown = list(dict.fromkeys(r["policy"] for r in earlier)) + list(policies)
    ran = evaluate(policies, list(specs.values()), seeds, workers, progress=progress)
    rows = earlier + summarise(ran)
    lines = [f"{ENV_ID}, seeds {seeds[0]}-{seeds[-1]} for every policy and grid point; "
             "domain randomisation off"
             + (f"; the rows of {', '.join(p for p in shown if p not in policies)} "
                f"from {with_rows}" if with_rows is not None else ""),
             "",
             "| condition | policy | success (95 % CI) | distance m | RMS roll deg | "
             "cone viol. | EDF energy J | failures |",
             "|---|---|---|---|---|---|---|---|"]
    for point in points:
        for r in (r for r in rows if label_to_point[r["env"]] == point):
            lines.append(
                f"| {point} | {r['policy']} | {r['success_rate']:.0%} "
                f"({r['success_low']:.0%}-{r['success_high']:.0%}) | {r['distance_m']:.2f} | "
                f"{r['rms_roll_deg']:.2f} | {r['cone_violation_rate']:.3f} | "
                f"{r['thrust_energy_j']:.0f} | {r['failures'] or '-'} |")
    table = "\n".join(lines)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.md").write_text(table + "\n")
    (out / "results.json").write_text(json.dumps(
        {"rows": rows, "episodes": earlier_episodes + [asdict(e) for e in ran]}, indent=1,
        default=float))
    if figure:
        grid_figure(rows, points, label_to_point, shown, out / "grid.png", episodes)
    return table


__all__ = ["ENV_ID", "GRID", "NOMINAL", "grid_figure", "run_grid"]
