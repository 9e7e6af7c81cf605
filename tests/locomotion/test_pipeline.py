"""The leg pipeline and path placement, without MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

from husky_gym.locomotion.gaits import gait
from husky_gym.locomotion.pipeline import (
    LegPipeline,
    PathPlacement,
    cycles_for,
    leg_kinematics,
    neutral_stance,
)
from husky_gym.locomotion.scheduler import GaitScheduler
from husky_gym.robot.params import RobotParams

ROBOT = RobotParams()
DT = 0.01


def test_zero_residual_is_the_open_loop_gait_through_ik() -> None:
    table = gait("trot")
    pipeline = LegPipeline(table, ROBOT, DT, 3.0)
    scheduler = GaitScheduler(table, neutral_stance(ROBOT), cycles_for(table, 3.0))
    kin = leg_kinematics(ROBOT)
    pipeline.reset()
    scheduler.reset()
    for _ in range(300):
        q = pipeline.step(np.zeros((4, 3)))
        targets, _ = scheduler.step(DT)
        expected, reachable = kin.inverse(targets)
        assert reachable.all()
        np.testing.assert_array_equal(q, expected.ravel())  # the rate limit never binds here


def test_residual_moves_the_feet_by_the_offset() -> None:
    pipeline = LegPipeline(gait("trot"), ROBOT, DT, 3.0)
    pipeline.reset()
    base = LegPipeline(gait("trot"), ROBOT, DT, 3.0)
    base.reset()
    kin = leg_kinematics(ROBOT)
    offset = np.array([[0.01, -0.005, 0.0]] * 4)
    for _ in range(20):
        base.step()
        q = pipeline.step(offset)
    np.testing.assert_allclose(kin.forward(q.reshape(4, 3)), base.foot_targets + offset,
                               atol=1e-9)


def test_rate_limit_bounds_every_command() -> None:
    pipeline = LegPipeline(gait("trot"), ROBOT, DT, 3.0)
    previous = pipeline.reset()
    rng = np.random.default_rng(1)
    for _ in range(100):
        q = pipeline.step(rng.uniform(-0.1, 0.1, size=(4, 3)))
        assert np.abs(q - previous).max() <= ROBOT.servo.max_speed_rad_s * DT + 1e-12
        previous = q


def test_cycles_cover_the_requested_time() -> None:
    table = gait("trot")
    for seconds in (0.3, 1.0, 10.0, 10.1):
        n = cycles_for(table, seconds)
        assert (n + 1) * table.period_s >= seconds - 1e-12
        assert n == 1 or n * table.period_s < seconds


def test_path_placement_lands_swing_feet_on_the_line_and_holds_stance_feet() -> None:
    table = gait("narrow_trot")
    pipeline = LegPipeline(table, ROBOT, DT, 4.0)
    pipeline.reset()
    hips = np.array(ROBOT.hip_positions_m())
    placement = pipeline.placement
    assert isinstance(placement, PathPlacement)
    trunk_offset = 0.02  # the trunk sits 2 cm left of the path's centre line
    previous = None
    for _ in range(int(2.0 / DT)):
        pipeline.step(path_offset_m=trunk_offset)
        offsets = placement.offset.copy()
        if previous is not None:
            held = pipeline.stance & previous[1]
            np.testing.assert_array_equal(offsets[held], previous[0][held])
        previous = (offsets, pipeline.stance.copy())
    # After a few steps every foot has landed with the fraction `gain` of the correction.
    np.testing.assert_allclose(placement.offset, -placement.gain * trunk_offset, atol=1e-12)
    assert hips.shape == (4, 3)


def test_walking_gaits_have_no_placement_and_placement_gain_is_used() -> None:
    assert LegPipeline(gait("trot"), ROBOT, DT, 1.0).placement is None
    with pytest.raises(ValueError, match="gain"):
        PathPlacement(gait("narrow_trot"), np.array(ROBOT.hip_positions_m()), DT, gain=-1.0)
