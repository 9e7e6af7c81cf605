"""Algorithm x backend on the pushed narrow path, in one series of runs: a table.
Feeds docs/results/index.md#algorithms-and-backends.

    python experiments/offpolicy_table.py [--cells ppo/sb3 sac/sb3 sac/sbx tqc/sbx crossq/sbx]
        [--seeds 0] [--episodes 100] [--out results/offpolicy_table] [--table-only]

Each cell is one ``experiments/sac_ablation.py`` run per seed with the algorithm's default
recipe for ``HuskyNarrowPathPush-v2`` (``hyperparams/<algo>.yml`` for stable-baselines3,
``hyperparams/sbx/<algo>.yml`` for SBX; each entry's own n_timesteps), one after the other, so
the speeds compare within the series. A run's row: training wall time (train.py's whole run:
start-up, JAX compilation, training-time evaluations), env steps per second of that wall time,
the first training-time evaluation (16 episodes of the randomised env) at >= 80 % and >= 95 %
success, and success, RMS roll and cone-violation rate of its best model on ``--episodes``
seeded episodes of the nominal env. Prints a Markdown table (mean over seeds, with the range
when there are several); ``--table-only`` prints it from the rows already in
``<out>/runs.jsonl``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CELLS = ("ppo/sb3", "sac/sb3", "sac/sbx", "tqc/sbx", "crossq/sbx")
BACKEND_NAMES = {"sb3": "stable-baselines3 (torch)", "sbx": "SBX (JAX)"}


def run_name(cell: str, seed: int) -> str:
    algo, backend = cell.split("/")
    return f"{algo}-{backend}-s{seed}"


def _cell(values: list[float | None], fmt: str) -> str:
    if any(v is None for v in values):
        reached = [v for v in values if v is not None]
        if not reached:
            return "not reached"
        return f"{format(statistics.fmean(reached), fmt)} ({len(reached)} of {len(values)} runs)"
    mean = statistics.fmean(values)
    if len(values) == 1:
        return format(mean, fmt)
    return f"{format(mean, fmt)} ({format(min(values), fmt)}-{format(max(values), fmt)})"


def table(rows: list[dict], cells: list[str], seeds: list[int]) -> str:
    head = ("| algorithm | backend | seeds | training env steps/s | steps to 80 % | "
            "steps to 95 % | success | RMS roll (deg) | cone violations | wall time (min) |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for cell in cells:
        algo, backend = cell.split("/")
        picked = [r for seed in seeds for r in rows if r["name"] == run_name(cell, seed)]
        if not picked:
            continue
        lines.append("| " + " | ".join([
            algo.upper() if algo != "crossq" else "CrossQ", BACKEND_NAMES[backend],
            str(len(picked)),
            _cell([r["steps_per_s"] for r in picked], ",.0f"),
            _cell([r["steps_to_80"] for r in picked], ",.0f"),
            _cell([r["steps_to_95"] for r in picked], ",.0f"),
            _cell([100 * r["success"] for r in picked], ".0f") + " %",
            _cell([r["rms_roll_deg"] for r in picked], ".2f"),
            _cell([r["cone_violation_rate"] for r in picked], ".3f"),
            _cell([r["wall_s"] / 60 for r in picked], ".1f")]) + " |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cells", nargs="+", default=list(CELLS), metavar="ALGO/BACKEND")
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--out", type=Path, default=ROOT / "results" / "offpolicy_table")
    p.add_argument("--table-only", action="store_true")
    args = p.parse_args()
    for cell in args.cells:
        if cell not in CELLS:
            p.error(f"--cells: {cell!r} is not one of {CELLS}")
    if not args.table_only:
        for seed in args.seeds:
            for cell in args.cells:
                algo, backend = cell.split("/")
                cmd = [sys.executable, str(ROOT / "experiments" / "sac_ablation.py"),
                       run_name(cell, seed), "--algo", algo, "--backend", backend,
                       "--seed", str(seed), "--episodes", str(args.episodes),
                       "--out", str(args.out)]
                print(f"running {cell} seed {seed}", flush=True)
                done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
                if done.returncode != 0:
                    sys.exit(f"{cell} seed {seed} failed:\n{done.stderr[-3000:]}")
                print(done.stdout.strip().splitlines()[-1], flush=True)
    path = args.out / "runs.jsonl"
    # A rerun of a cell appends its row again: the newest row of each name counts.
    newest = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            row = json.loads(line)
            newest[row["name"]] = row
    rows = list(newest.values())
    print(table(rows, args.cells, args.seeds))


if __name__ == "__main__":
    main()
