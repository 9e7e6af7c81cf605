"""The open-loop gait on the MuJoCo model: the thesis' walks, with and without thrust."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from husky_gym.evaluation.walk import walk


def test_flat_trot_with_roll_pid_walks_as_in_the_thesis() -> None:
    summary, _ = walk("flat", "pid", 10.0)
    assert summary["gait"] == "trot"
    assert summary["distance_m"] >= 1.5  # the thesis reports 1.6 m in 10 s
    assert not summary["fell"] and summary["self_contacts"] == 0
    assert summary["min_foot_normal_force_n"] > 0.0


def test_narrow_trot_with_roll_pid_stays_on_the_beam() -> None:
    summary, _ = walk("beam", "pid", 10.0)
    assert summary["gait"] == "narrow_trot"
    assert summary["duration_s"] == pytest.approx(10.0)
    assert not summary["fell"] and summary["self_contacts"] == 0
    assert summary["distance_m"] > 1.2  # 0.16 m/s commanded


@pytest.mark.parametrize("scene", ["flat", "beam"])
def test_without_thrust_the_robot_falls(scene: str) -> None:
    summary, _ = walk(scene, "none", 10.0)
    assert summary["fell"] and summary["failure"] in ("trunk_low", "roll_limit", "left_beam")
    assert summary["duration_s"] < 5.0


def test_command_prints_one_json_line_and_writes_plots(tmp_path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "husky_gym.evaluation.walk", "--scene", "beam", "--thrust", "pid",
         "--seconds", "1", "--plots", str(tmp_path)],
        capture_output=True, text=True, check=True)
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 1
    summary = json.loads(lines[0])
    for key in ("distance_m", "duration_s", "fell", "max_abs_roll_deg", "rms_roll_deg",
                "self_contacts", "min_foot_normal_force_n"):
        assert key in summary
    for name in ("roll_error", "foot_forces", "thrust", "joint_angles", "com_position"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000


@pytest.mark.parametrize(("args", "message"), [
    (["--thrust", "rocket"], "thrust"),
    (["--seconds", "0"], "seconds"),
    (["--scene", "beam", "--beam-width", "0"], "beam_width"),
    (["--gait", "gallop"], "gait"),
])
def test_command_rejects_bad_input(args: list[str], message: str) -> None:
    result = subprocess.run([sys.executable, "-m", "husky_gym.evaluation.walk", *args],
                            capture_output=True, text=True)
    assert result.returncode == 2 and message in result.stderr
