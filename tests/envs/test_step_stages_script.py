"""``benchmarks/step_stages.py``: each stage's time is counted once, by the outermost stage, and
the script runs end to end at minimal sizes."""

from __future__ import annotations

import math
import time

from husky_gym.envs import task as signals


def test_a_stage_called_inside_another_counts_for_the_outer_one(load_benchmark) -> None:
    bench = load_benchmark("step_stages")
    clock = bench._Clock()
    inner = clock.wrap("measure", lambda: time.sleep(0.02))
    outer = clock.wrap("reset", lambda: inner() or "done")
    assert outer() == "done"
    inner()
    assert clock.seconds["reset"] >= 0.02
    assert 0.02 <= clock.seconds["measure"] < clock.seconds["reset"] + 0.02
    clock.clear()
    assert set(clock.seconds.values()) == {0.0}


def test_runs_at_minimal_sizes_and_restores_the_signals(load_benchmark, capsys) -> None:
    bench = load_benchmark("step_stages")
    before = {name: getattr(signals, name) for name in bench._SIGNAL_STAGES}
    results = bench.main(["--robots", "1", "2", "--steps", "400", "--repeats", "1"])
    assert {name: getattr(signals, name) for name in bench._SIGNAL_STAGES} == before
    assert set(results) == {(1, "zero"), (1, "random"), (2, "zero"), (2, "random")}
    for column in results.values():
        assert all(math.isfinite(column[s]) for s in (*bench.STAGES, "step", "ratio"))
        for stage in ("physics", "leg pipeline", "measure", "observation", "info"):
            assert column[stage] > 0.0, stage
        assert sum(column[s] for s in bench.STAGES) <= column["step"] * (1 + 1e-9)
        assert column["rest"] >= -1e-9
    # Random actions end episodes within these 200 steps of two robots; the resets are timed.
    assert results[2, "random"]["reset"] > 0.0
    out = capsys.readouterr().out
    assert "beside physics" in out and "N=2 random" in out
