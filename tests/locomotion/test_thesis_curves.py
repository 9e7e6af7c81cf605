"""The thesis' 5-point Bezier convention beside the smooth 8-point curves."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401
from husky_gym.locomotion.gaits import THESIS_APEX, gait, gait_sequence
from husky_gym.locomotion.pipeline import neutral_stance
from husky_gym.locomotion.scheduler import GaitScheduler
from husky_gym.robot.params import RobotParams


def _foot_paths(curve: str) -> np.ndarray:
    table = gait("trot", curve=curve)
    scheduler = GaitScheduler(table, neutral_stance(RobotParams()), 3)
    ts = np.linspace(0.0, scheduler.duration_s, 3001)
    return np.array([scheduler.targets_at(t)[0] for t in ts])


def test_a_trot_is_two_blocks_of_12_by_5() -> None:
    seq = gait_sequence(gait("trot", curve="thesis"))
    assert seq.blocks_m.shape == (24, 5)
    swing_z = seq.blocks_m[2]  # FR z in the first block: FR swings first in the trot
    np.testing.assert_array_equal(swing_z, [0.0, 0.0, 0.1, 0.0, 0.0])


def test_the_apex_is_three_eighths_of_the_step_height() -> None:
    for curve, apex in (("smooth", 0.1), ("thesis", THESIS_APEX * 0.1)):
        z = _foot_paths(curve)[:, :, 2]
        np.testing.assert_allclose((z - z[0]).max(axis=0), apex, rtol=1e-4)  # 1 ms samples


def test_feet_move_continuously_and_the_stance_is_the_same() -> None:
    smooth, thesis = _foot_paths("smooth"), _foot_paths("thesis")
    for paths in (smooth, thesis):
        assert np.abs(np.diff(paths, axis=0)).max() < 1e-3  # no jumps between 1 ms samples
    # The same footholds: at every lift-off and touch-down the feet are where the smooth
    # curves put them.
    neutral = neutral_stance(RobotParams())
    a, b = (GaitScheduler(gait("trot", curve=c), neutral, 3) for c in ("smooth", "thesis"))
    np.testing.assert_array_equal(a.boundaries_s(), b.boundaries_s())
    for t in a.boundaries_s():
        np.testing.assert_allclose(a.targets_at(t)[0], b.targets_at(t)[0], atol=1e-12)


def test_gait_curve_kwarg_is_validated_and_reaches_the_pipeline() -> None:
    env = gym.make("HuskyWalk-v1", gait_curve="thesis")
    assert env.unwrapped.batch.pipeline.scheduler.table.curve == "thesis"
    assert gym.make("HuskyLabTrot-v0").unwrapped.config.gait_curve == "thesis"
    assert gym.make("HuskyWalk-v1").unwrapped.config.gait_curve == "smooth"
    with pytest.raises(ValueError, match="gait_curve must be one of"):
        gym.make("HuskyWalk-v1", gait_curve="linear")
    with pytest.raises(ValueError, match="curve must be one of"):
        gait("trot", curve="spline")
