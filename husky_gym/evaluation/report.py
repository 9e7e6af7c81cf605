"""Reports of an evaluation: the markdown table, one CSV row per episode, and JSON."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

from husky_gym.evaluation.runner import Episode
from husky_gym.evaluation.stats import summarise

_COLUMNS = (("policy", "policy", "{}"), ("success_rate", "success", "{:.0%}"),
            ("distance_m", "distance m", "{:.2f}"), ("mean_speed_mps", "speed m/s", "{:.3f}"),
            ("rms_roll_deg", "RMS roll deg", "{:.2f}"),
            ("max_roll_deg", "max roll deg", "{:.2f}"),
            ("cone_violation_rate", "cone viol.", "{:.3f}"),
            ("mean_slip_mps", "slip m/s", "{:.4f}"),
            ("thrust_impulse_ns", "impulse N s", "{:.1f}"),
            ("thrust_energy_j", "EDF energy J", "{:.0f}"),
            ("cost_of_transport", "CoT", "{:.1f}"),
            ("servo_power_w", "servo W", "{:.1f}"),
            ("servo_current_a", "servo A", "{:.2f}"),
            ("control_time_us", "control us", "{:.0f}"))


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """One table per env of ``summarise``'s rows, with the success interval and failures."""
    out = []
    for env in dict.fromkeys(r["env"] for r in rows):
        out.append(f"### {env}\n")
        out.append("| " + " | ".join(h for _, h, _ in _COLUMNS) + " | 95 % CI | failures |")
        out.append("|" + "---|" * (len(_COLUMNS) + 2))
        for r in (r for r in rows if r["env"] == env):
            cells = [fmt.format(r[key]) for key, _, fmt in _COLUMNS]
            ci = f"{r['success_low']:.0%}-{r['success_high']:.0%}"
            out.append("| " + " | ".join(cells) + f" | {ci} | {r['failures'] or '-'} |")
        out.append("")
    return "\n".join(out)


def write_report(episodes: list[Episode], out_dir: Path) -> dict[str, Path]:
    """results.md, results.csv (one row per episode), results.json (summary and episodes)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = summarise(episodes)
    paths = {"markdown": out_dir / "results.md", "csv": out_dir / "results.csv",
             "json": out_dir / "results.json"}
    paths["markdown"].write_text(markdown_table(rows))
    with open(paths["csv"], "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(asdict(episodes[0])))
        writer.writeheader()
        for e in episodes:
            writer.writerow(asdict(e))
    paths["json"].write_text(json.dumps({"summary": rows,
                                         "episodes": [asdict(e) for e in episodes]},
                                        indent=1, default=_json_default))
    return paths


def _json_default(value: Any) -> Any:
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return str(value)
