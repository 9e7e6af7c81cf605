"""Tests of husky_gym.locomotion.gaits: tables, registry, validation and block generation."""

from __future__ import annotations

import numpy as np
import pytest

from husky_gym.locomotion import bezier
from husky_gym.locomotion.gaits import (
    GAITS,
    LEG_NAMES,
    GaitSequence,
    GaitTable,
    gait,
    gait_sequence,
    stack_blocks,
    swing_curves,
    validate_block,
)

FR, FL, BR, BL = range(4)


def _absolute(seq: GaitSequence) -> np.ndarray:
    """(k, 4, 3, n) block curves relative to neutral, chained from the sequence start."""
    curves = seq.leg_curves()
    ends = curves[:, :, :, -1]
    starts = seq.start_offset_m + np.cumsum(ends, axis=0) - ends
    return starts[..., None] + curves


def test_leg_order() -> None:
    assert LEG_NAMES == ("FR", "FL", "BR", "BL")


def test_named_gaits() -> None:
    trot = GAITS["trot"]
    assert (trot.period_s, trot.duty, trot.step_length_m, trot.step_height_m) == (
        0.5,
        0.5,
        0.1,
        0.1,
    )
    assert trot.body_speed_mps == pytest.approx(0.2)
    assert trot.phase[FR] == trot.phase[BL] and trot.phase[FL] == trot.phase[BR]
    assert (trot.phase[FL] - trot.phase[FR]) % 1.0 == pytest.approx(0.5)
    pace = GAITS["pace"]
    assert pace.duty == 0.5 and pace.phase[FR] == pace.phase[BR]
    assert pace.phase[FL] == pace.phase[BL] and pace.phase[FR] != pace.phase[FL]
    narrow = GAITS["narrow_trot"]
    assert narrow.on_centre_line and narrow.swing_out_m == 0.07
    assert (narrow.step_length_m, narrow.step_height_m, narrow.period_s) == (0.08, 0.1, 0.5)
    assert not trot.on_centre_line and trot.swing_out_m == 0.0


def test_walk_swings_one_foot_at_a_time() -> None:
    walk = GAITS["walk"]
    assert walk.duty == 0.75
    for p in np.linspace(0.0, 1.0, 400, endpoint=False):
        assert int((~walk.in_stance(p)).sum()) == 1
    assert walk.phase == (0.0, 0.5, 0.75, 0.25)  # FR, BL, FL, BR in turn


def test_gait_overrides_return_a_validated_copy() -> None:
    fast = gait("trot", period_s=0.4, step_length_m=0.12)
    assert fast.period_s == 0.4 and fast.step_length_m == 0.12
    assert GAITS["trot"].period_s == 0.5
    with pytest.raises(ValueError, match="name"):
        gait("gallop")
    with pytest.raises(ValueError, match="speed"):
        gait("trot", speed=1.0)
    with pytest.raises(ValueError, match="period_s"):
        gait("trot", period_s=-1.0)


@pytest.mark.parametrize(
    ("overrides", "name"),
    [
        ({"phase": (1.0, 0.5, 0.5, 0.0)}, "phase"),
        ({"phase": (0.0, -0.1, 0.5, 0.0)}, "phase"),
        ({"phase": (0.0, 0.5, 0.5)}, "phase"),
        ({"phase": (0.0, 0.5, np.nan, 0.0)}, "phase"),
        ({"period_s": 0.0}, "period_s"),
        ({"duty": 0.0}, "duty"),
        ({"duty": 1.0}, "duty"),
        ({"step_height_m": -0.01}, "step_height_m"),
        ({"step_length_m": -0.01}, "step_length_m"),
        ({"swing_out_m": -0.01}, "swing_out_m"),
        ({"on_centre_line": "yes"}, "on_centre_line"),
    ],
)
def test_table_validation_names_the_parameter(overrides: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        gait("trot", **overrides)


def test_table_validation_gives_allowed_range() -> None:
    with pytest.raises(ValueError, match=r"\[0, 1\)"):
        GaitTable(0.5, 0.5, (1.0, 0.5, 0.5, 0.0), 0.1, 0.1)
    with pytest.raises(ValueError, match="> 0"):
        GaitTable(0.0, 0.5, (0.0, 0.5, 0.5, 0.0), 0.1, 0.1)


def test_block_shape_validation() -> None:
    seq = gait_sequence(GAITS["trot"])
    with pytest.raises(ValueError, match="blocks_m"):
        GaitSequence(seq.blocks_m[:11], seq.durations_s[:1])
    with pytest.raises(ValueError, match="blocks_m"):
        GaitSequence(seq.blocks_m[0], seq.durations_s[:1])
    with pytest.raises(ValueError, match="durations_s"):
        GaitSequence(seq.blocks_m, [0.25, 0.25, 0.25])
    with pytest.raises(ValueError, match="durations_s"):
        GaitSequence(seq.blocks_m, [0.25, 0.0])
    with pytest.raises(ValueError, match="repeats"):
        GaitSequence(seq.blocks_m, seq.durations_s, repeats=0)
    with pytest.raises(ValueError, match="contact"):
        GaitSequence(seq.blocks_m, seq.durations_s, contact=np.ones((2, 3), bool))
    with pytest.raises(ValueError, match="block"):
        validate_block(np.zeros((11, 8)))
    with pytest.raises(ValueError, match="same n"):
        stack_blocks([np.zeros((12, 8)), np.zeros((12, 6))])
    assert stack_blocks([seq.block(0), seq.block(1)]).shape == (24, 8)


@pytest.mark.parametrize("name", sorted(GAITS))
def test_blocks_shape_and_relative_displacements(name: str) -> None:
    table = GAITS[name]
    seq = gait_sequence(table, repeats=3)
    k = len(table.events())
    assert seq.blocks_m.shape == (12 * k, 8) and seq.repeats == 3
    assert seq.block(0).shape == (12, 8)
    assert np.all(seq.blocks_m[:, 0] == 0.0)
    assert seq.period_s == pytest.approx(table.period_s)
    # Closed: every foot is back where it started after one pass.
    assert np.allclose(seq.leg_curves()[:, :, :, -1].sum(axis=0), 0.0, atol=1e-15)


# Extra tables whose swings span several blocks: a trot with flight (swing 0.6 of the period,
# three blocks per swing) and a slow walk (two blocks per swing).
EXTRA = {"flight": gait("trot", duty=0.4), "spanning": gait("walk", duty=0.7)}
ALL = {**GAITS, **EXTRA}


@pytest.mark.parametrize("table", ALL.values(), ids=ALL.keys())
def test_blocks_are_c2_across_boundaries_and_repeats(table: GaitTable) -> None:
    seq = gait_sequence(table)
    curves = _absolute(seq)
    d = seq.durations_s
    k = seq.n_blocks
    for b in range(k):
        nxt = (b + 1) % k  # wraps to the next repeat
        for order in range(3):
            left = bezier.evaluate(curves[b], 1.0, order) / d[b] ** order
            right = bezier.evaluate(curves[nxt], 0.0, order) / d[nxt] ** order
            assert np.allclose(left, right, atol=1e-12), (b, order)


@pytest.mark.parametrize("table", ALL.values(), ids=ALL.keys())
def test_stance_is_straight_back_at_constant_speed(table: GaitTable) -> None:
    seq = gait_sequence(table)
    curves = _absolute(seq)
    s = np.linspace(0, 1, 9)
    for b in range(seq.n_blocks):
        for leg in np.flatnonzero(seq.contact[b]):
            pts = curves[b, leg]
            assert np.allclose(np.diff(pts[0], 2), 0.0, atol=1e-15)  # evenly spaced
            assert np.all(pts[1:] == 0.0)
            v = bezier.evaluate(pts, s, 1) / seq.durations_s[b]
            assert np.allclose(v[0], -table.step_length_m / table.period_s, atol=1e-12)
        assert np.all(curves[b, ~seq.contact[b], 2].max(axis=-1) > 0.0)


@pytest.mark.parametrize("table", ALL.values(), ids=ALL.keys())
def test_swing_apex_and_end_conditions(table: GaitTable) -> None:
    swing = swing_curves(table)
    s = np.linspace(0, 1, 2001)
    z = bezier.evaluate(swing[:, 2], s)
    assert np.allclose(bezier.evaluate(swing[:, 2], 0.5), table.step_height_m, atol=1e-12)
    assert np.all(z <= table.step_height_m + 1e-12)
    half = 0.5 * table.step_length_m * table.duty
    assert np.allclose(swing[:, 0, 0], -half) and np.allclose(swing[:, 0, -1], half)
    stance_v = -table.step_length_m / table.period_s
    for end in (0.0, 1.0):
        v = bezier.evaluate(swing, end, 1) / table.swing_s
        assert np.allclose(v[:, 0], stance_v) and np.allclose(v[:, 1:], 0.0)
        assert np.allclose(bezier.evaluate(swing, end, 2), 0.0, atol=1e-12)


def test_narrow_swing_goes_outward_by_swing_out() -> None:
    table = GAITS["narrow_trot"]
    swing = swing_curves(table)
    y_mid = bezier.evaluate(swing[:, 1], 0.5)
    assert np.allclose(y_mid, [-0.07, 0.07, -0.07, 0.07], atol=1e-12)  # right legs go to -y
    assert np.allclose(swing[:, 1, [0, -1]], 0.0)


def test_swing_degree_validation() -> None:
    with pytest.raises(ValueError, match="degree"):
        swing_curves(GAITS["trot"], degree=5)
