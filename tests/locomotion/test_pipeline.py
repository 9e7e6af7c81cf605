"""The leg pipeline and path placement, without MuJoCo: one robot and batches of N."""

from __future__ import annotations

import numpy as np
import pytest

from husky_gym.locomotion.gaits import gait
from husky_gym.locomotion.pipeline import (
    LegPipeline,
    PathPlacement,
    capture_offset,
    cycles_for,
    leg_kinematics,
    neutral_stance,
)
from husky_gym.locomotion.scheduler import GaitScheduler
from husky_gym.robot.params import RobotParams

ROBOT = RobotParams()
DT = 0.01
GAITS = ("trot", "walk", "narrow_trot")


def _bits(a, b) -> bool:
    """Same dtype, shape and values (np.array_equal, so -0.0 equals 0.0)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and bool(np.array_equal(a, b))


def test_zero_residual_is_the_open_loop_gait_through_ik() -> None:
    table = gait("trot")
    pipeline = LegPipeline(table, ROBOT, DT, 3.0)
    scheduler = GaitScheduler(table, neutral_stance(ROBOT), cycles_for(table, 3.0))
    kin = leg_kinematics(ROBOT)
    pipeline.reset()
    scheduler.reset()
    for _ in range(300):
        q = pipeline.step(np.zeros((1, 4, 3)))
        targets, _ = scheduler.step(DT)
        expected, reachable = kin.inverse(targets)
        assert reachable.all()
        np.testing.assert_array_equal(q, expected.reshape(1, 12))  # the rate limit never binds


def test_residual_moves_the_feet_by_the_offset() -> None:
    pipeline = LegPipeline(gait("trot"), ROBOT, DT, 3.0)
    pipeline.reset()
    base = LegPipeline(gait("trot"), ROBOT, DT, 3.0)
    base.reset()
    kin = leg_kinematics(ROBOT)
    offset = np.array([[[0.01, -0.005, 0.0]] * 4])
    for _ in range(20):
        base.step()
        q = pipeline.step(offset)
    np.testing.assert_allclose(kin.forward(q.reshape(1, 4, 3)), base.foot_targets + offset,
                               atol=1e-9)


def test_rate_limit_bounds_every_command() -> None:
    pipeline = LegPipeline(gait("trot"), ROBOT, DT, 3.0, n=5)
    previous = pipeline.reset()
    rng = np.random.default_rng(1)
    for _ in range(100):
        q = pipeline.step(rng.uniform(-0.1, 0.1, size=(5, 4, 3)))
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
    pipeline = LegPipeline(table, ROBOT, DT, 4.0, n=2)
    pipeline.reset()
    placement = pipeline.placement
    assert isinstance(placement, PathPlacement)
    trunk_offset = np.array([0.02, -0.01])  # trunks 2 cm left of / 1 cm right of the line
    previous = None
    for _ in range(int(2.0 / DT)):
        pipeline.step(path_offset_m=trunk_offset)
        offsets = placement.offset.copy()
        if previous is not None:
            held = pipeline.stance & previous[1]
            np.testing.assert_array_equal(offsets[held], previous[0][held])
        previous = (offsets, pipeline.stance.copy())
    # After a few steps every foot has landed with the fraction `gain` of the correction.
    np.testing.assert_allclose(placement.offset, -placement.gain * trunk_offset[:, None] *
                               np.ones(4), atol=1e-12)


def _landings(pipeline: LegPipeline, seconds: float, **inputs) -> list[np.ndarray]:
    """Each touch-down's (robot, leg, lateral offset) over ``seconds`` of constant inputs."""
    landed = []
    for _ in range(int(seconds / DT)):
        swinging = ~pipeline.stance.copy()
        pipeline.step(**inputs)
        for robot, leg in zip(*np.nonzero(swinging & pipeline.stance)):
            landed.append((robot, leg, pipeline.placement.offset[robot, leg]))
    return landed


def test_landings_stay_inside_the_reach_predicted_from_offset_heading_and_roll() -> None:
    """A trunk 4 cm off the line, yawed and rolled: the capture offset would carry the feet off
    the beam; every landing's predicted world position y + x sin(psi) + d sin(phi) + o stays
    inside the reach (to the swing's last tick, 0.1 mm), and the feet land as far out as the
    reach lets them."""
    table = gait("narrow_trot")
    pipeline = LegPipeline(table, ROBOT, DT, 4.0, n=3)
    pipeline.reset()
    placement = pipeline.placement
    y = np.array([0.04, -0.03, 0.0])
    heading = np.array([0.2, -0.1, 0.0])
    roll = np.array([0.05, -0.08, 0.0])
    reach = np.array([0.035, 0.035, 0.01])
    capture = np.array([0.05, -0.05, 0.0])
    landed = _landings(pipeline, 2.0, path_offset_m=y, path_heading_rad=heading,
                       roll_rad=roll, reach_m=reach, capture_m=capture)
    assert len(landed) >= 12
    depth = ROBOT.leg.stance_depth_m
    for robot, leg, offset in landed:
        world = (y[robot] + placement.landing_x[leg] * np.sin(heading[robot])
                 + depth * np.sin(roll[robot]) + offset)
        assert abs(world) <= reach[robot] + 1e-4  # the last swing tick ends just short of 1
    # Robots 0 and 1 are pushed outward by their capture offset: they land at the edge.
    outer = [(r, lg, o) for r, lg, o in landed if r < 2]
    for robot, leg, offset in outer:
        world = (y[robot] + placement.landing_x[leg] * np.sin(heading[robot])
                 + depth * np.sin(roll[robot]) + offset)
        assert abs(abs(world) - reach[robot]) < 1e-4


def test_capture_moves_landings_and_an_open_reach_changes_nothing() -> None:
    table = gait("narrow_trot")
    plain, wide, shifted = (LegPipeline(table, ROBOT, DT, 4.0, n=2) for _ in range(3))
    y = np.array([0.02, -0.01])
    for p in (plain, wide, shifted):
        p.reset()
    for _ in range(150):
        plain.step(path_offset_m=y)
        wide.step(path_offset_m=y, roll_rad=0.1, reach_m=10.0)
        shifted.step(path_offset_m=y, capture_m=np.array([0.01, -0.02]))
    assert _bits(wide.command, plain.command)  # a reach nothing meets is no limit
    np.testing.assert_allclose(shifted.placement.offset - plain.placement.offset,
                               np.array([[0.01] * 4, [-0.02] * 4]), atol=1e-12)


def test_capture_offset_is_the_linear_inverted_pendulum_capture_point() -> None:
    v = np.array([0.4, -0.2, 0.0, 0.3])
    h = np.array([0.5, 0.5, 0.5, 0.01])
    expected = v * np.sqrt(np.array([0.5, 0.5, 0.5, 0.05]) / 9.81)
    np.testing.assert_allclose(capture_offset(v, h), expected, rtol=1e-15)
    assert capture_offset(v, h)[0] == pytest.approx(0.0903, abs=1e-4)  # 0.4 m/s, 0.5 m


def test_walking_gaits_have_no_placement_and_placement_gain_is_used() -> None:
    assert LegPipeline(gait("trot"), ROBOT, DT, 1.0).placement is None
    with pytest.raises(ValueError, match="gain"):
        PathPlacement(gait("narrow_trot"), np.array(ROBOT.hip_positions_m()), DT, gain=-1.0)


# -- batches ---------------------------------------------------------------------------------

def _inputs(n: int, seed: int, ticks: int):
    """Random inputs for n robots, tick by tick: ("reset", mask) now and then, else ("step",
    (residual or None, path offsets, headings, rates)) with some rates 0 and some large, and
    some residuals far out of reach."""
    rng = np.random.default_rng(seed)
    for tick in range(ticks):
        if tick % 29 == 17:
            yield "reset", rng.random(n) < 0.15
            continue
        rate = np.where(rng.random(n) < 0.6, 1.0, rng.uniform(0.0, 3.0, n))
        rate[rng.random(n) < 0.1] = 0.0
        rate[rng.random(n) < 0.03] = 20.0  # a leap of 0.2 s: clocks spread over the schedule
        residual = rng.uniform(-0.06, 0.06, (n, 4, 3))
        residual[rng.random(n) < 0.1] *= 10.0
        yield "step", (residual if tick % 7 != 3 else None, rng.normal(0, 0.02, n),
                       rng.normal(0, 0.05, n), rate)


def _state(p: LegPipeline, k: int | None) -> dict[str, np.ndarray]:
    rows = slice(None) if k is None else slice(k, k + 1)
    out = {"t": p.t[rows], "command": p.command[rows], "foot_targets": p.foot_targets[rows],
           "reachable": p.reachable[rows]}
    for field in p.timing._fields:
        out[f"timing.{field}"] = getattr(p.timing, field)[rows]
    if p.placement is not None:
        for field in ("heading", "heading_set", "offset", "lift_offset", "was_stance"):
            out[f"placement.{field}"] = getattr(p.placement, field)[rows]
    return out


@pytest.mark.parametrize("name", GAITS)
@pytest.mark.parametrize("n", [3, 64])
def test_a_batch_of_n_is_n_batches_of_one_to_the_bit(name: str, n: int) -> None:
    # A short schedule, so that fast clocks reach the end half step and done.
    batch = LegPipeline(gait(name), ROBOT, DT, 1.0, n=n)
    singles = [LegPipeline(gait(name), ROBOT, DT, 1.0) for _ in range(n)]
    assert _bits(batch.reset(), np.concatenate([s.reset() for s in singles]))
    seen_parts = set()
    for tick, (kind, args) in enumerate(_inputs(n, seed=10 * GAITS.index(name) + n, ticks=120)):
        if kind == "reset":
            out = batch.reset(args)
            expected = np.concatenate([s.reset() if m else s.command for s, m in
                                       zip(singles, args, strict=True)])
        else:
            residual, offset, heading, rate = args
            out = batch.step(residual, offset, heading, rate)
            expected = np.concatenate([
                s.step(None if residual is None else residual[k : k + 1], offset[k : k + 1],
                       heading[k : k + 1], rate[k : k + 1])
                for k, s in enumerate(singles)])
        assert _bits(out, expected)
        if tick % 8 == 0 or n < 8:  # the whole state, now and then for the big batch
            state = _state(batch, None)
            for k, single in enumerate(singles):
                for key, value in _state(single, None).items():
                    assert _bits(state[key][k : k + 1], value), (kind, k, key)
        seen_parts.update(np.unique(batch.timing.segment).tolist())
        seen_parts.update(["projected"] if not batch.reachable.all() else [])
        seen_parts.update(["done"] if batch.done.any() else [])
    # The run covered both half steps, the gait, done and the IK projection.
    last = 1 + batch.scheduler.sequence.repeats * batch.scheduler.sequence.n_blocks
    assert {0, 1, last, "done", "projected"} <= seen_parts


def test_masked_reset_leaves_the_other_robots_untouched() -> None:
    n = 6
    pipeline = LegPipeline(gait("narrow_trot"), ROBOT, DT, 3.0, n=n)
    twin = LegPipeline(gait("narrow_trot"), ROBOT, DT, 3.0, n=n)
    rng = np.random.default_rng(7)
    for p in (pipeline, twin):
        p.reset()
    inputs = [(rng.uniform(-0.03, 0.03, (n, 4, 3)), rng.normal(0, 0.02, n),
               rng.normal(0, 0.05, n), rng.uniform(0.5, 1.5, n)) for _ in range(80)]
    for args in inputs[:40]:
        pipeline.step(*args)
        twin.step(*args)
    mask = np.array([True, False, False, True, False, False])
    before = _state(pipeline, None)
    command = pipeline.reset(mask)
    after = _state(pipeline, None)
    for key, value in before.items():
        assert _bits(after[key][~mask], value[~mask]), key
    # The reset robots are back at the rest stance, as a fresh pipeline is.
    fresh = LegPipeline(gait("narrow_trot"), ROBOT, DT, 3.0, n=n)
    rest = fresh.reset()
    assert _bits(command[mask], rest[mask]) and _bits(command[~mask], twin.command[~mask])
    for key, value in _state(fresh, None).items():
        assert _bits(after[key][mask], value[mask]), key
    # And the others walk on as if nothing had happened.
    for args in inputs[40:]:
        assert _bits(pipeline.step(*args)[~mask], twin.step(*args)[~mask])


def test_rate_scales_each_robot_clock_and_zero_holds() -> None:
    pipeline = LegPipeline(gait("trot"), ROBOT, DT, 3.0, n=3)
    pipeline.reset()
    rate = np.array([1.0, 0.5, 0.0])
    for _ in range(10):
        q = pipeline.step(rate=rate)
    np.testing.assert_allclose(pipeline.t, [0.1, 0.05, 0.0], atol=1e-15)
    assert _bits(q[2], pipeline.reset()[2])  # held at the rest stance
    assert pipeline.stance.shape == (3, 4) and pipeline.phase.shape == (3,)
    assert pipeline.done.shape == (3,) and pipeline.reachable.shape == (3, 4)
    assert pipeline.foot_targets.shape == (3, 4, 3) and pipeline.command.shape == (3, 12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"residual_m": np.zeros((4, 3))}, "residual_m must have shape"),
        ({"residual_m": np.full((2, 4, 3), np.nan)}, "residual_m must be finite"),
        ({"path_offset_m": np.zeros(3)}, "path_offset_m"),
        ({"path_heading_rad": np.array([0.0, np.inf])}, "path_heading_rad"),
        ({"rate": np.array([1.0, -0.1])}, "rate must be >= 0"),
        ({"rate": float("nan")}, "rate must be finite"),
        ({"rate": "fast"}, "rate"),
        ({"reach_m": np.array([0.03, -0.01])}, "reach_m must be >= 0"),
        ({"reach_m": 0.03, "roll_rad": np.array([0.0, np.nan])}, "roll_rad"),
        ({"capture_m": np.zeros(3)}, "capture_m"),
    ],
)
def test_step_validates_once_and_leaves_the_pipeline_unchanged(kwargs, match: str) -> None:
    pipeline = LegPipeline(gait("narrow_trot"), ROBOT, DT, 3.0, n=2)
    pipeline.reset()
    pipeline.step()
    before = _state(pipeline, None)
    with pytest.raises(ValueError, match=match):
        pipeline.step(**kwargs)
    for key, value in _state(pipeline, None).items():
        assert _bits(value, before[key]), key


def test_constructor_and_reset_validate() -> None:
    with pytest.raises(ValueError, match="n"):
        LegPipeline(gait("trot"), ROBOT, DT, 1.0, n=0)
    with pytest.raises(ValueError, match="control_dt"):
        LegPipeline(gait("trot"), ROBOT, 0.0, 1.0)
    pipeline = LegPipeline(gait("trot"), ROBOT, DT, 1.0, n=2)
    for mask in (np.array([True]), np.array([1, 0]), [True, False, True]):
        with pytest.raises(ValueError, match="mask"):
            pipeline.reset(mask)
