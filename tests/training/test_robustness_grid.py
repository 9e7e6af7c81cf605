"""``benchmarks/robustness_grid.py --with-rows``: an earlier run's policies join the table."""

from __future__ import annotations

import json

import pytest


def test_earlier_rows_join_the_table_and_chain(tmp_path, load_benchmark, capsys) -> None:
    grid = load_benchmark("robustness_grid")
    common = ["--episodes", "1", "--points", "nominal"]
    grid.main(["--policies", "open-loop", *common, "--out", str(tmp_path / "a")])
    grid.main(["--policies", "pid", *common, "--out", str(tmp_path / "b"),
               "--with-rows", str(tmp_path / "a" / "results.json")])
    grid.main(["--policies", "mpc", *common, "--out", str(tmp_path / "c"),
               "--with-rows", str(tmp_path / "b" / "results.json")])
    rows = json.loads((tmp_path / "c" / "results.json").read_text())["rows"]
    assert [r["policy"] for r in rows] == ["open-loop", "pid", "mpc"]
    first = json.loads((tmp_path / "a" / "results.json").read_text())["rows"][0]
    assert rows[0] == first  # carried over as measured
    assert "the rows of open-loop, pid from" in (tmp_path / "c" / "results.md").read_text()
    assert (tmp_path / "c" / "grid.png").is_file()
    capsys.readouterr()
    with pytest.raises(SystemExit, match="ran seeds"):  # other seeds than this run's
        grid.main(["--policies", "pid", "--episodes", "2", "--points", "nominal",
                   "--out", str(tmp_path / "d"), "--with-rows",
                   str(tmp_path / "a" / "results.json")])
    with pytest.raises(SystemExit, match="no rows of other policies"):
        grid.main(["--policies", "open-loop", *common, "--out", str(tmp_path / "e"),
                   "--with-rows", str(tmp_path / "a" / "results.json")])
