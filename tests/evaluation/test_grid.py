"""``evaluate.py --grid``: the robustness grid; ``--with-rows`` joins an earlier run's
policies to the table."""

from __future__ import annotations

import json

import pytest

from husky_gym.evaluation.cli import main


def test_earlier_rows_join_the_table_and_chain(tmp_path, capsys) -> None:
    common = ["--episodes", "1", "--grid", "nominal", "--no-progress-bar"]
    main(["--policies", "open-loop", *common, "--out", str(tmp_path / "a")])
    main(["--policies", "pid", *common, "--out", str(tmp_path / "b"),
          "--with-rows", str(tmp_path / "a" / "results.json")])
    main(["--policies", "mpc", *common, "--out", str(tmp_path / "c"),
          "--with-rows", str(tmp_path / "b" / "results.json")])
    rows = json.loads((tmp_path / "c" / "results.json").read_text())["rows"]
    assert [r["policy"] for r in rows] == ["open-loop", "pid", "mpc"]
    first = json.loads((tmp_path / "a" / "results.json").read_text())["rows"][0]
    assert rows[0] == first  # carried over as measured
    assert "the rows of open-loop, pid from" in (tmp_path / "c" / "results.md").read_text()
    assert (tmp_path / "c" / "grid.png").is_file()
    capsys.readouterr()
    with pytest.raises(SystemExit, match="ran seeds"):  # other seeds than this run's
        main(["--policies", "pid", "--episodes", "2", "--grid", "nominal",
              "--out", str(tmp_path / "d"), "--with-rows",
              str(tmp_path / "a" / "results.json")])
    with pytest.raises(SystemExit, match="no rows of other policies"):
        main(["--policies", "open-loop", *common, "--out", str(tmp_path / "e"),
              "--with-rows", str(tmp_path / "a" / "results.json")])


@pytest.mark.parametrize("argv, message", [
    (["--grid", "beam 0.5 m"], "invalid choice"),
    (["--grid", "nominal", "--video"], "--video do not apply to --grid"),
    (["--with-rows", "x.json"], "--with-rows applies to --grid only"),
])
def test_grid_flags_are_checked(argv, message, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--policies", "pid", "--episodes", "1", *argv])
    # argparse prints its errors and exits 2; evaluate.py's own checks exit with the message
    assert message in capsys.readouterr().err + str(exit_.value.code)


def test_each_mode_has_its_defaults() -> None:
    from husky_gym.evaluation.cli import parse_args

    plain, grid = parse_args([]), parse_args(["--grid"])
    assert (plain.policies, plain.episodes, str(plain.out)) == (["open-loop", "pid"], 20,
                                                                "results/eval")
    assert (grid.policies, grid.episodes, str(grid.out)) == (["pid", "mpc"], 50,
                                                             "results/robustness_grid")
    assert parse_args(["--grid", "--episodes", "3"]).episodes == 3
