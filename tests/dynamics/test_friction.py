"""Friction-cone metrics: utilisation, slip, cost and violation with known answers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from husky_gym.dynamics.friction import (
    ConeMetricParams,
    cone_metrics,
    cone_utilisation,
    foot_slip_speed,
)
from husky_gym.robot.params import RobotParams

MU = RobotParams().contact.friction  # 0.6
STILL = np.zeros((4, 3))


def test_foot_on_the_cone_is_fully_used_and_a_violation() -> None:
    normal = np.array([10.0, 20.0, 30.0, 40.0])
    tangential = np.array([MU * 10.0, 0.0, 0.5 * MU * 30.0, 0.0])
    m = cone_metrics(normal, tangential, STILL, MU)
    np.testing.assert_allclose(m.utilisation, [1.0, 0.0, 0.5, 0.0], atol=1e-12)
    np.testing.assert_array_equal(m.in_contact, [True] * 4)
    np.testing.assert_array_equal(m.violation, [True, False, False, False])
    np.testing.assert_allclose(m.cost, [1.0, 0.0, 0.0, 0.0], atol=1e-12)


def test_tangential_components_are_combined() -> None:
    normal = np.full(4, 10.0)
    tangential = np.array([[3.0, 4.0], [0.0, 0.0], [-3.0, 0.0], [0.0, -6.0]])
    np.testing.assert_allclose(cone_utilisation(normal, tangential, 1.0),
                               [0.5, 0.0, 0.3, 0.6], atol=1e-12)
    # Per-foot friction coefficients.
    np.testing.assert_allclose(cone_utilisation(normal, tangential, [1.0, 1.0, 0.5, 0.6]),
                               [0.5, 0.0, 0.6, 1.0], atol=1e-12)


def test_foot_below_the_minimum_normal_force_is_not_in_contact() -> None:
    normal = np.array([0.5, 0.0, -3.0, 10.0])
    tangential = np.array([5.0, 5.0, 5.0, 0.0])
    sliding = np.tile([0.3, 0.4, 0.0], (4, 1))
    m = cone_metrics(normal, tangential, sliding, MU)
    np.testing.assert_array_equal(m.in_contact, [False, False, False, True])
    np.testing.assert_array_equal(m.utilisation[:3], 0.0)
    np.testing.assert_array_equal(m.slip_speed[:3], 0.0)
    np.testing.assert_array_equal(m.cost[:3], 0.0)
    np.testing.assert_array_equal(m.violation, [False, False, False, True])  # foot 4 slides
    # The threshold is a parameter.
    np.testing.assert_array_equal(cone_utilisation(normal, tangential, 1.0, min_normal_n=0.4),
                                  [10.0, 0.0, 0.0, 0.0])


def test_slip_counts_only_in_contact_and_only_horizontally() -> None:
    v = np.array([[0.3, 0.4, 0.0], [0.0, 0.0, -2.0], [0.1, 0.0, 5.0], [1.0, 1.0, 1.0]])
    contact = np.array([True, True, True, False])
    np.testing.assert_allclose(foot_slip_speed(v, contact), [0.5, 0.0, 0.1, 0.0], atol=1e-12)


def test_cost_known_values() -> None:
    p = ConeMetricParams()
    normal = np.full(4, 10.0)
    tangential = np.array([0.9, 0.8, 0.2, 2.0]) * MU * 10.0
    v = np.zeros((4, 3))
    v[1, 0] = 0.025  # half the slip reference
    v[3, 1] = 1.0  # far beyond it
    m = cone_metrics(normal, tangential, v, MU, p)
    # u = 0.9 is halfway from the 0.8 margin to the cone; u = 2 (impossible in MuJoCo) clips.
    np.testing.assert_allclose(m.cost, [0.5, 0.5, 0.0, 2.0], atol=1e-9)
    np.testing.assert_array_equal(m.violation, [False, True, False, True])


def test_cost_is_monotone_and_bounded() -> None:
    u = np.linspace(0.0, 1.5, 301)
    costs_u = [cone_metrics(np.full(4, 10.0), np.full(4, x * MU * 10.0), STILL, MU).cost[0]
               for x in u]
    assert np.all(np.diff(costs_u) >= 0)
    slip = np.linspace(0.0, 0.2, 201)
    costs_s = []
    for s in slip:
        v = np.zeros((4, 3))
        v[:, 0] = s
        costs_s.append(cone_metrics(np.full(4, 10.0), np.full(4, 0.5), v, MU).cost[0])
    assert np.all(np.diff(costs_s) >= 0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        m = cone_metrics(rng.uniform(-5, 50, 4), rng.uniform(0, 60, (4, 2)),
                         rng.normal(0, 0.1, (4, 3)), MU)
        assert np.all((m.cost >= 0) & (m.cost <= 2))
        assert np.all(m.violation <= m.in_contact)


def test_violation_thresholds_are_parameters() -> None:
    p = ConeMetricParams(violation_utilisation=0.5, violation_slip_mps=0.5)
    v = np.zeros((4, 3))
    v[2, 0] = 0.4
    m = cone_metrics(np.full(4, 10.0), np.array([0.6, 0.4, 0.0, 0.0]) * MU * 10.0, v, MU, p)
    np.testing.assert_array_equal(m.violation, [True, False, False, False])


@pytest.mark.parametrize(("field", "value"), [
    ("utilisation_margin", 1.0),
    ("utilisation_margin", -0.1),
    ("utilisation_margin", float("nan")),
    ("slip_speed_ref_mps", 0.0),
    ("min_normal_n", 0.0),
    ("violation_utilisation", -1.0),
    ("violation_slip_mps", float("inf")),
    ("violation_slip_mps", "fast"),
])
def test_bad_params_raise_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        ConeMetricParams(**{field: value})


def test_params_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        ConeMetricParams().min_normal_n = 2.0  # type: ignore[misc]


def _bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _robots(rng: np.random.Generator, n: int):
    normal = rng.uniform(-1, 20, (n, 4)) * (rng.random((n, 4)) < 0.8)
    normal[::3, 0] = 1.0  # on the contact threshold
    tangential = rng.uniform(0, 12, (n, 4, 2))
    v = rng.normal(0, 0.05, (n, 4, 3))
    v[::4] = 0.0
    return normal, tangential, v


@pytest.mark.parametrize("n", [1, 3, 64])
@pytest.mark.parametrize("mu_kind", ["scalar", "robot", "foot"])
@pytest.mark.parametrize("components", [False, True])
def test_batched_metrics_are_batch_consistent_to_the_bit(n: int, mu_kind: str,
                                                         components: bool) -> None:
    rng = np.random.default_rng(n)
    normal, tangential, v = _robots(rng, n)
    if not components:
        tangential = tangential[..., 0]  # signed: the magnitude is its absolute value
    mu = {"scalar": MU, "robot": rng.uniform(0.3, 1.0, n),
          "foot": rng.uniform(0.3, 1.0, (n, 4))}[mu_kind]
    batch = cone_metrics(normal, tangential, v, mu)
    for field in batch:
        assert field.shape == (n, 4)
    for k in range(n):
        mu_k = mu if mu_kind == "scalar" else mu[k]
        # Robot k alone, as a batch of one and in the single-robot shapes.
        one = cone_metrics(normal[k:k + 1], tangential[k:k + 1], v[k:k + 1],
                           mu if mu_kind == "scalar" else mu[k:k + 1])
        single = cone_metrics(normal[k], tangential[k], v[k],
                              mu_k if mu_kind != "robot" else float(mu_k))
        for b, o, s in zip(batch, one, single, strict=True):
            assert _bits(b[k:k + 1], o) and _bits(b[k], s)
    u = cone_utilisation(normal, tangential, mu)
    assert _bits(u, batch.utilisation)
    assert _bits(foot_slip_speed(v, batch.in_contact), batch.slip_speed)


def test_per_robot_friction_applies_to_all_its_feet() -> None:
    normal = np.full((2, 4), 10.0)
    tangential = np.full((2, 4), 3.0)
    m = cone_metrics(normal, tangential, np.zeros((2, 4, 3)), [0.5, 1.0])
    np.testing.assert_allclose(m.utilisation, [[0.6] * 4, [0.3] * 4], atol=1e-12)


N2 = (np.full((2, 4), 10.0), np.zeros((2, 4)), np.zeros((2, 4, 3)), MU)


@pytest.mark.parametrize(("args", "name"), [
    ((N2[0], np.zeros((2, 3)), *N2[2:]), "tangential_n"),
    ((N2[0], np.zeros((2, 4, 3)), *N2[2:]), "tangential_n"),
    ((np.full((2, 4, 1), 10.0), *N2[1:]), "normal_n"),
    ((*N2[:2], np.zeros((2, 4, 2)), MU), "foot_velocity_world"),
    ((*N2[:2], np.zeros((4, 3)), MU), "foot_velocity_world"),
    ((*N2[:3], [0.6, 0.6, 0.6]), "mu"),
    ((*N2[:3], [0.6, -0.6]), "mu"),
    ((*N2[:3], np.full((2, 3), 0.6)), "mu"),
    ((*N2[:3], np.nan), "mu"),
])
def test_bad_batched_inputs_raise_naming_the_parameter(args: tuple, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        cone_metrics(*args)


@pytest.mark.parametrize(("args", "name"), [
    ((np.full(3, 10.0), np.zeros(4), STILL, MU), "tangential_n"),
    ((np.full((4, 1, 1), 10.0), np.zeros(4), STILL, MU), "normal_n"),
    ((np.array([10.0, np.nan, 1.0, 1.0]), np.zeros(4), STILL, MU), "normal_n"),
    ((np.full(4, 10.0), np.zeros((4, 3)), STILL, MU), "tangential_n"),
    ((np.full(4, 10.0), np.zeros(4), np.zeros((4, 2)), MU), "foot_velocity_world"),
    ((np.full(4, 10.0), np.zeros(4), np.full((4, 3), np.inf), MU), "foot_velocity_world"),
    ((np.full(4, 10.0), np.zeros(4), STILL, 0.0), "mu"),
    ((np.full(4, 10.0), np.zeros(4), STILL, [0.6, 0.6]), "mu"),
])
def test_bad_inputs_raise_naming_the_parameter(args: tuple, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        cone_metrics(*args)


def test_bad_standalone_inputs_raise() -> None:
    with pytest.raises(ValueError, match="min_normal_n"):
        cone_utilisation(np.ones(4), np.zeros(4), MU, min_normal_n=0.0)
    with pytest.raises(ValueError, match="in_contact"):
        foot_slip_speed(STILL, [True, False])
