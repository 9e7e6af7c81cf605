"""Rotor drag in the thruster allocation: the twist pattern as yaw torque, Mz as a fourth
controlled component with roll first."""

from __future__ import annotations

import numpy as np
import pytest

from husky_gym.dynamics.allocation import ThrusterAllocation
from husky_gym.robot.params import EDF_DRAG_TORQUE_PER_THRUST_M, ThrusterParams

K = EDF_DRAG_TORQUE_PER_THRUST_M
DRAG = ThrusterParams(drag_torque_per_thrust_m=K)


def test_drag_makes_the_twist_a_yaw_torque_and_nothing_else() -> None:
    plain = ThrusterAllocation.from_params(ThrusterParams())
    drag = ThrusterAllocation.from_params(DRAG)
    twist = np.array([1.0, -1.0, -1.0, 1.0])  # FR + BL - (FL + BR)
    np.testing.assert_allclose(plain.full_wrench(twist), 0.0, atol=1e-15)
    np.testing.assert_allclose(drag.full_wrench(twist), [0, 0, 0, 0, 0, 4 * K], atol=1e-15)
    # The other three patterns are unchanged by the drag.
    for f in ([1, 1, 1, 1], [1, -1, 1, -1], [1, 1, -1, -1]):
        np.testing.assert_allclose(drag.wrench(np.array(f, float)),
                                   plain.wrench(np.array(f, float)), atol=1e-15)


def test_a_reachable_yaw_wrench_is_met_exactly() -> None:
    a = ThrusterAllocation.from_params(DRAG, yaw=True)
    assert a.matrix.shape == (4, 4)
    for w in ([40.0, 0.0, 0.0, 0.1], [30.0, 0.5, -0.3, -0.15], [20.0, 0.0, 0.0, 0.0]):
        f = a.allocate(np.array(w))
        assert f.min() >= 0.0 and f.max() <= 20.0
        np.testing.assert_allclose(a.wrench(f), w, atol=1e-9)


def test_roll_comes_before_yaw_when_both_cannot_be_met() -> None:
    a = ThrusterAllocation.from_params(DRAG, yaw=True)
    # Fz 20 N leaves little room: a large roll and a large yaw demand compete.
    w = np.array([20.0, 2.5, 0.0, 0.2])
    got = a.wrench(a.allocate(w))
    assert abs(got[1] - 2.5) < 0.05 and abs(got[3] - 0.2) > 0.1  # roll met, yaw given up
    with pytest.raises(ValueError, match=r"wrench must have shape \(4,\) or \(N, 4\)"):
        a.allocate(np.zeros(3))
    with pytest.raises(ValueError, match=r"priority must have shape \(4,\)"):
        a.allocate(w, priority=(1.0, 10.0, 3.0))


def test_rows_are_independent_with_yaw() -> None:
    a = ThrusterAllocation.from_params(DRAG, yaw=True)
    rng = np.random.default_rng(0)
    w = np.column_stack([rng.uniform(0, 80, 50), rng.normal(0, 3, 50), rng.normal(0, 2, 50),
                         rng.normal(0, 0.3, 50)])
    batch = a.allocate(w)
    for k in range(50):
        assert np.array_equal(batch[k], a.allocate(w[k]))


def test_drag_parameters_are_validated() -> None:
    with pytest.raises(ValueError, match="drag_torque_per_thrust_m"):
        ThrusterParams(drag_torque_per_thrust_m=-0.01)
    with pytest.raises(ValueError, match="drag_torque_sign"):
        ThrusterParams(drag_torque_sign=(1.0, 1.0, 0.0, 1.0))
