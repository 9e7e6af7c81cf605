"""The explicit reference governor on the gait's speed (numpy only)."""

from __future__ import annotations

import numpy as np
import pytest

from husky_gym.control.erg import ERGParams, SpeedGovernor

ALL = np.ones(4, dtype=bool)


def _governor(**kw) -> SpeedGovernor:
    return SpeedGovernor(period_s=0.5, dt_s=0.01, params=ERGParams(**kw))


def test_low_utilisation_keeps_the_requested_speed() -> None:
    g = _governor()
    for _ in range(500):
        v = g.update(np.full(4, 0.4), ALL)
        assert v == pytest.approx(1.0)


def test_high_utilisation_slows_the_gait_down_to_v_min() -> None:
    g = _governor(v_min=0.3)
    speeds = [g.update(np.full(4, 1.0), ALL) for _ in range(1000)]
    assert np.all(np.diff(speeds) <= 1e-12)
    assert speeds[0] < 1.0 and speeds[-1] == pytest.approx(0.3)


def test_speed_recovers_towards_the_request_without_passing_it() -> None:
    g = _governor()
    for _ in range(300):
        g.update(np.full(4, 1.0), ALL)
    slow = g.v
    speeds = [g.update(np.full(4, 0.35), ALL) for _ in range(2000)]
    assert speeds[-1] > slow + 0.3
    assert max(speeds) <= 1.0 + 1e-12
    g.reset()
    assert g.v == 1.0
    assert all(g.update(np.full(4, 0.35), ALL, requested=0.5) <= 0.5 + 1e-12
               for _ in range(100))


def test_prediction_scales_the_dynamic_part_with_speed_squared() -> None:
    g = _governor(u_static=0.2, quantile=1.0)
    g.update(np.array([0.6, 0.1, 0.0, 0.0]), ALL)
    # Observed 0.6 at v = 1: 0.2 static + 0.4 dynamic.
    assert g.predict(1.0) == pytest.approx(0.6)
    assert g.predict(0.5) == pytest.approx(0.2 + 0.4 * 0.25)


def test_feet_in_the_air_are_ignored_and_the_window_follows_the_speed() -> None:
    g = _governor(quantile=1.0)
    g.update(np.array([1.0, 0.3, 0.3, 0.3]), np.array([False, True, True, True]))
    assert g.predict(1.0) == pytest.approx(0.3)
    assert g.window_steps() == 50  # one 0.5 s cycle of 10 ms steps at v = 1
    g.v = 0.5
    assert g.window_steps() == 100


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [({"margin": 0.0}, "margin"), ({"margin": 1.5}, "margin"), ({"kappa": -1.0}, "kappa"),
     ({"u_static": 0.9}, "u_static"), ({"v_min": 2.0}, "v_min"),
     ({"quantile": 0.0}, "quantile"), ({"min_window": 0}, "min_window"),
     ({"eta": float("nan")}, "eta")],
)
def test_bad_params_name_the_parameter(kwargs: dict, parameter: str) -> None:
    with pytest.raises(ValueError, match=parameter):
        ERGParams(**kwargs)


def test_bad_update_input() -> None:
    g = _governor()
    with pytest.raises(ValueError, match="one shape"):
        g.update(np.ones(4), np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match="requested"):
        g.update(np.ones(4), ALL, requested=1.5)
    with pytest.raises(ValueError, match="period_s"):
        SpeedGovernor(period_s=0.0, dt_s=0.01)
