"""Tests of husky_gym.locomotion.scheduler: continuity, stance speed, apex, centre line, ends."""

from __future__ import annotations

import numpy as np
import pytest

from husky_gym.locomotion.gaits import GAITS, HIP_OFFSETS_M, GaitTable, gait, gait_sequence
from husky_gym.locomotion.scheduler import GaitScheduler, GaitTiming, centre_line_neutral

NEUTRAL = np.array(
    [[0.01, -0.02, -0.45], [0.01, 0.02, -0.45], [-0.01, -0.02, -0.45], [-0.01, 0.02, -0.45]]
)
EPS = 1e-9
# "spanning": each swing covers two blocks; "flight": trot with all feet in the air at times.
GROUNDED = {**GAITS, "spanning": gait("walk", duty=0.7), "walk_fast": gait("walk", period_s=0.6)}
TABLES = {**GROUNDED, "flight": gait("trot", duty=0.4)}


def _sched(name: str, cycles: int = 3) -> GaitScheduler:
    return GaitScheduler(TABLES[name], NEUTRAL, cycles)


def _pos(sch: GaitScheduler, t: float) -> np.ndarray:
    return sch.targets_at(t)[0]


def _cycle_times(sch: GaitScheduler, cycle: int, n: int) -> np.ndarray:
    t0 = sch.half_step_s + cycle * sch.period_s
    return t0 + (np.arange(n) + 0.5) / n * sch.period_s


@pytest.mark.parametrize("name", sorted(TABLES))
def test_position_and_velocity_continuous_at_every_join(name: str) -> None:
    sch = _sched(name)
    bounds = sch.boundaries_s()
    # Start join, every block boundary within and between repeats, end join.
    assert len(bounds) == 3 + 3 * sch.sequence.n_blocks
    for tb in bounds[1:-1]:
        p_l, p_r = _pos(sch, tb - EPS), _pos(sch, tb + EPS)
        v_l, v_r = sch.velocities_at(tb - EPS), sch.velocities_at(tb + EPS)
        assert np.max(np.abs(p_r - p_l)) < 1e-8, tb  # = |v| * 2 eps, no jump
        assert np.max(np.abs(v_r - v_l)) < 1e-6, tb  # = |a| * 2 eps, no jump
        assert np.allclose(p_r - p_l, v_l * 2 * EPS, atol=1e-12)


@pytest.mark.parametrize("name", sorted(TABLES))
def test_velocity_matches_finite_difference_of_targets(name: str) -> None:
    sch = _sched(name, cycles=1)
    h = 1e-6
    for t in np.linspace(h, sch.duration_s - h, 97):
        fd = (_pos(sch, t + h) - _pos(sch, t - h)) / (2 * h)
        assert np.allclose(sch.velocities_at(t), fd, atol=1e-6), t


@pytest.mark.parametrize("name", sorted(TABLES))
def test_starts_and_ends_at_rest_in_neutral(name: str) -> None:
    sch = _sched(name)
    neutral = sch.neutral_m
    targets, timing = sch.reset()
    assert np.allclose(targets, neutral, atol=1e-15) and not timing.done
    assert np.allclose(sch.velocities_at(0.0), 0.0, atol=1e-15)
    assert np.allclose(_pos(sch, sch.duration_s - EPS), neutral, atol=1e-12)
    assert np.allclose(sch.velocities_at(sch.duration_s - EPS), 0.0, atol=1e-6)
    end, timing = sch.targets_at(sch.duration_s)
    assert timing.done and np.array_equal(end, neutral) and timing.stance.all()
    assert np.array_equal(sch.velocities_at(sch.duration_s + 5.0), np.zeros((4, 3)))


def test_step_runs_to_done_and_stays_at_neutral() -> None:
    sch = _sched("trot", cycles=2)
    dt = 0.002
    sch.reset()
    n = round(sch.duration_s / dt)
    segments = []
    for _ in range(n - 1):
        _, timing = sch.step(dt)
        assert not timing.done
        segments.append(timing.segment)
    assert segments == sorted(segments)  # segments are visited in order
    assert segments[0] == 0 and segments[-1] == 1 + 2 * sch.sequence.n_blocks
    for _ in range(5):
        targets, timing = sch.step(dt)
        assert timing.done and np.array_equal(targets, sch.neutral_m)
    assert sch.t == pytest.approx(sch.duration_s + 4 * dt)
    assert sch.duration_s == pytest.approx(2 * 0.25 + 2 * 0.5)


@pytest.mark.parametrize("name", sorted(GROUNDED))
def test_stance_feet_move_back_at_stride_speed(name: str) -> None:
    table = TABLES[name]
    sch = _sched(name)
    speed = table.step_length_m / table.period_s
    checked = 0
    for cycle in range(3):
        for t in _cycle_times(sch, cycle, 160):
            _, timing = sch.targets_at(t)
            v = sch.velocities_at(t)
            st = timing.stance
            assert timing.block >= 0 and st.any()
            assert np.allclose(v[st, 0], -speed, atol=1e-9)
            assert np.allclose(v[st, 1:], 0.0, atol=1e-9)
            checked += int(st.sum())
    assert checked > 0


@pytest.mark.parametrize("name", sorted(GROUNDED))
def test_body_advance_over_one_cycle_is_step_length(name: str) -> None:
    table = TABLES[name]
    sch = _sched(name)
    bounds = sch.boundaries_s()
    k = sch.sequence.n_blocks
    advance = 0.0
    second_cycle = zip(bounds[1 + k : 1 + 2 * k], bounds[2 + k : 2 + 2 * k], strict=True)
    for t0, t1 in second_cycle:
        _, timing = sch.targets_at(0.5 * (t0 + t1))
        leg = int(np.flatnonzero(timing.stance)[0])
        # A stance foot is fixed on the ground, so the body moves by minus its hip-frame motion.
        advance -= _pos(sch, t1 - 1e-12)[leg, 0] - _pos(sch, t0)[leg, 0]
    assert advance == pytest.approx(table.step_length_m, abs=1e-9)
    # Each foot is back in the same hip-frame place after a cycle: it moved step_length too.
    t = sch.half_step_s + sch.period_s + 0.123 * sch.period_s
    assert np.allclose(_pos(sch, t), _pos(sch, t + sch.period_s), atol=1e-12)


@pytest.mark.parametrize("name", sorted(TABLES))
def test_swing_apex_is_step_height(name: str) -> None:
    table = TABLES[name]
    sch = _sched(name)
    neutral = sch.neutral_m
    t_cycle = sch.half_step_s + sch.period_s
    for leg, p in enumerate(table.phase):
        t_mid = t_cycle + (p + 0.5 * (1.0 - table.duty)) * table.period_s
        assert _pos(sch, t_mid)[leg, 2] - neutral[leg, 2] == pytest.approx(
            table.step_height_m, abs=1e-9
        )
    rise = np.array([_pos(sch, t)[:, 2] for t in _cycle_times(sch, 1, 997)]) - neutral[:, 2]
    assert rise.max() <= table.step_height_m + 1e-9
    assert rise.min() >= -1e-12  # never below the stance height


def test_narrow_trot_swings_out_and_lands_on_the_centre_line() -> None:
    table = GAITS["narrow_trot"]
    sch = GaitScheduler(table, NEUTRAL, 3)
    centre_y = -HIP_OFFSETS_M[:, 1]
    # Rest is the caller's stance; the gait runs on the line.
    assert np.allclose(sch.neutral_m, NEUTRAL)
    assert np.allclose(_pos(sch, 0.0), NEUTRAL) and np.allclose(_pos(sch, sch.duration_s), NEUTRAL)
    outward = np.sign(HIP_OFFSETS_M[:, 1])
    t_cycle = sch.half_step_s + sch.period_s
    for leg, p in enumerate(table.phase):
        lift = t_cycle + p * table.period_s
        land = lift + table.swing_s
        y_mid = _pos(sch, 0.5 * (lift + land))[leg, 1]
        assert (y_mid - centre_y[leg]) * outward[leg] == pytest.approx(0.07, abs=1e-9)
        assert _pos(sch, land)[leg, 1] == pytest.approx(centre_y[leg], abs=1e-12)
        assert _pos(sch, lift)[leg, 1] == pytest.approx(centre_y[leg], abs=1e-12)
    ys = np.array([_pos(sch, t)[:, 1] for t in _cycle_times(sch, 1, 500)]) - centre_y
    assert np.all(ys * outward >= -1e-12) and np.all(ys * outward <= 0.07 + 1e-9)
    assert np.allclose(centre_line_neutral(NEUTRAL)[:, 1], centre_y)


def test_narrow_trot_moves_feet_onto_the_line_only_while_they_swing() -> None:
    sch = GaitScheduler(GAITS["narrow_trot"], NEUTRAL, 3)
    lateral_in_stance = 0.0
    for t in np.linspace(0.0, sch.duration_s, 2001):
        _, timing = sch.targets_at(t)
        vy = sch.velocities_at(t)[:, 1]
        lateral_in_stance = max(lateral_in_stance, float(np.abs(vy[timing.stance]).max(initial=0)))
    assert lateral_in_stance < 1e-12
    # Front feet never share a spot: at rest they are a hip width apart.
    gaps = [np.linalg.norm(_pos(sch, t)[0] + HIP_OFFSETS_M[0] - _pos(sch, t)[1] - HIP_OFFSETS_M[1])
            for t in np.linspace(0.0, sch.duration_s, 2001)]
    assert min(gaps) > 0.035


def test_timing_fields() -> None:
    sch = _sched("walk")
    k = sch.sequence.n_blocks
    _, timing = sch.targets_at(sch.half_step_s + sch.period_s + 0.3)
    assert isinstance(timing, GaitTiming)
    assert timing.block == 1 and timing.segment == 1 + k + 1
    assert timing.s == pytest.approx(0.2)
    assert timing.phase == pytest.approx(0.3)
    assert timing.stance.tolist() == TABLES["walk"].in_stance(0.3).tolist()
    with pytest.raises(ValueError, match="read-only"):
        timing.stance[0] = True  # read-only
    phases = [sch.targets_at(t)[1].phase for t in np.linspace(0, sch.duration_s, 300)]
    assert all(0.0 <= p < 1.0 for p in phases)
    _, timing = sch.targets_at(0.1)
    assert timing.segment == 0 and timing.block == -1


def test_from_sequence_matches_table() -> None:
    table = GAITS["narrow_trot"]
    a = GaitScheduler(table, NEUTRAL, 2)
    b = GaitScheduler.from_sequence(
        gait_sequence(table, repeats=2), NEUTRAL, swing_out_m=0.07, on_centre_line=True
    )
    seq = a.sequence
    c = GaitScheduler.from_blocks(
        seq.blocks_m,
        seq.durations_s,
        2,
        a.neutral_m,
        step_height_m=table.step_height_m,
        swing_out_m=0.07,
        on_centre_line=True,
    )
    assert b.duration_s == a.duration_s == c.duration_s
    for t in np.linspace(0, a.duration_s, 123):
        assert np.allclose(_pos(a, t), _pos(b, t), atol=1e-12)
        assert np.allclose(_pos(a, t), _pos(c, t), atol=1e-12)
        assert np.allclose(a.velocities_at(t), b.velocities_at(t), atol=1e-10)


def test_validation_errors_name_the_parameter() -> None:
    table: GaitTable = GAITS["trot"]
    with pytest.raises(ValueError, match="neutral_m"):
        GaitScheduler(table, np.zeros((3, 3)), 2)
    with pytest.raises(ValueError, match="neutral_m"):
        GaitScheduler(table, np.full((4, 3), np.nan), 2)
    with pytest.raises(ValueError, match="cycles"):
        GaitScheduler(table, NEUTRAL, 0)
    with pytest.raises(ValueError, match="half_step_s"):
        GaitScheduler(table, NEUTRAL, 1, half_step_s=0.0)
    with pytest.raises(ValueError, match="table"):
        GaitScheduler("trot", NEUTRAL, 1)  # type: ignore[arg-type]
    sch = GaitScheduler(table, NEUTRAL, 1)
    with pytest.raises(ValueError, match="dt"):
        sch.step(-0.01)
    with pytest.raises(ValueError, match="dt"):
        sch.step(float("nan"))
    with pytest.raises(ValueError, match="t must"):
        sch.targets_at(-1.0)
    blocks = np.zeros((12, 8))
    blocks[0] = np.linspace(0.0, 0.01, 8)  # FR drifts forward: not a closed cycle
    with pytest.raises(ValueError, match="closed"):
        GaitScheduler.from_blocks(blocks, [0.5], 1, NEUTRAL)
    with pytest.raises(ValueError, match="blocks_m"):
        GaitScheduler.from_blocks(np.zeros((13, 8)), [0.5], 1, NEUTRAL)


# -- batches of robots ---------------------------------------------------------------------------

def _ulps_around(times: np.ndarray, k: int = 3) -> np.ndarray:
    """Each time and its k float neighbours either side (the part and block tests flip there)."""
    out = [np.asarray(times, dtype=float)]
    up = down = out[0]
    for _ in range(k):
        up, down = np.nextafter(up, np.inf), np.nextafter(down, -np.inf)
        out += [up, down]
    return np.clip(np.concatenate(out), 0.0, None)


def _critical_times(sch: GaitScheduler) -> np.ndarray:
    times = [sch.boundaries_s(), sch._part_starts, [sch.duration_s, sch.duration_s + 1.0]]
    if sch._line_shift is not None:
        times += [sch._line_windows.ravel(), sch._all_on_line]
    return _ulps_around(np.concatenate(times))


@pytest.mark.parametrize("name", sorted(TABLES))
def test_targets_of_a_batch_are_the_targets_of_each_time(name: str) -> None:
    sch = _sched(name)
    rng = np.random.default_rng(3)
    t = np.concatenate([rng.uniform(0.0, sch.duration_s + 0.5, 400), _critical_times(sch)])
    targets, timing = sch.targets_at(t)
    velocities = sch.velocities_at(t)
    assert targets.shape == velocities.shape == (t.size, 4, 3)
    assert timing.stance.shape == (t.size, 4) and not timing.stance.flags.writeable
    for field, dtype in zip(GaitTiming._fields, (float, np.intp, np.intp, float, float, bool,
                                                  bool), strict=True):
        assert getattr(timing, field).dtype == dtype, field
    for k, tk in enumerate(t.tolist()):
        one, one_timing = sch.targets_at(tk)
        assert np.array_equal(one, targets[k]) and np.array_equal(sch.velocities_at(tk),
                                                                  velocities[k])
        single = sch.targets_at(t[k : k + 1])[0]
        assert np.array_equal(single[0], targets[k])
        for field, value in zip(GaitTiming._fields, one_timing, strict=True):
            assert np.array_equal(value, getattr(timing, field)[k]), (tk, field)
        assert type(one_timing.segment) is int and type(one_timing.done) is bool
        assert type(one_timing.phase) is float and one_timing.stance.shape == (4,)


@pytest.mark.parametrize("name", sorted(TABLES))
def test_the_part_search_is_the_scalar_tests(name: str) -> None:
    sch = _sched(name)
    t = _critical_times(sch)
    half, walk = sch.half_step_s, sch.sequence.repeats * sch.period_s
    part = (t >= half).astype(int) + (t - half >= walk) + ((t - half) - walk >= half)
    np.testing.assert_array_equal(sch._part_starts.searchsorted(t, "right"), part)
    if sch._line_shift is not None:
        lo, hi = sch._all_on_line
        on = sch._on_line_starts.searchsorted(t, "right") == 1
        np.testing.assert_array_equal(on, (t >= lo) & (t <= hi))


def test_batched_times_are_validated() -> None:
    sch = _sched("trot")
    for bad in ([0.1, -0.1], [0.0, np.nan], [np.inf], [[0.1]]):
        with pytest.raises(ValueError, match="t must"):
            sch.targets_at(np.array(bad))
        with pytest.raises(ValueError, match="t must"):
            sch.velocities_at(np.array(bad))
    targets, timing = sch.targets_at(np.zeros(0))
    assert targets.shape == (0, 4, 3) and timing.stance.shape == (0, 4)
