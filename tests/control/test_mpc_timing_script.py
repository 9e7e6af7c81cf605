"""``benchmarks/mpc_timing.py`` runs end to end at minimal sizes and reports every field."""

from __future__ import annotations

import json
import math
from pathlib import Path


def test_mpc_timing_runs_with_minimal_sizes(tmp_path: Path, capsys, load_benchmark) -> None:
    bench = load_benchmark("mpc_timing")
    out = tmp_path / "timing.json"
    report = bench.main(["--episodes", "1", "--steps", "5", "--repeats", "1", "--inner", "1",
                         "--json", str(out)])
    assert json.loads(out.read_text()) == json.loads(json.dumps(report))
    assert set(report["configs"]) == {"fixed", "relin euler", "relin zoh"}
    for name, r in report["configs"].items():
        assert r["updates"] == 5 and r["seeds"] == 1
        for field in bench.FIELDS:
            assert math.isfinite(r[field]["median_us"]) and r[field]["p99_us"] >= 0
        # The fixed model never relinearises; the relinearising ones always do.
        assert (r["linearize"]["median_us"] == 0.0) == (name == "fixed")
        assert r["update"]["median_us"] >= r["qp"]["median_us"] * 0.999
    steps = report["model_steps_s"]
    assert steps["batch_rows"] == 16
    assert all(steps[k] > 0 for k in ("hrom_ground", "hrom_free", "mujoco",
                                      "mujoco_in_episodes"))
    assert "aims" in capsys.readouterr().out
