"""The Stabilize attitude hold: its mixer, signs, saturation, heading hold and batching."""

from __future__ import annotations

import numpy as np
import pytest

from husky_gym.control.protocol import BalanceInput, ThrustController
from husky_gym.control.stabilize import AxisGains, Stabilize, StabilizeGains
from husky_gym.dynamics.allocation import ThrusterAllocation
from husky_gym.robot.params import ThrusterParams

POSITIONS = np.array(ThrusterParams().positions_m())


def _input(n: int, **values: float | np.ndarray) -> BalanceInput:
    fields = {name: np.zeros(n) for name in ("roll", "pitch", "roll_rate", "pitch_rate", "yaw",
                                             "yaw_rate", "roll_error", "roll_error_rate")}
    fields.update({k: np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
                   for k, v in values.items()})
    return BalanceInput(thrust=np.full((n, 4), 5.0), **fields)


def _stabilize(n: int = 1, **kwargs) -> Stabilize:
    return Stabilize(StabilizeGains(), POSITIONS, 20.0, 0.01, n=n, **kwargs)


def test_level_and_still_gives_the_throttle() -> None:
    controller: ThrustController = _stabilize(2, throttle_n=6.0)
    np.testing.assert_array_equal(controller(_input(2)), np.full((2, 4), 6.0))


def test_the_mix_produces_the_demanded_roll_and_pitch_torques() -> None:
    allocation = ThrusterAllocation.from_params(ThrusterParams())
    s = _stabilize()
    demand = np.array([[0.8, -0.3, 0.0]])
    thrust = s.mixed(demand)
    fz, mx, my = allocation.wrench(thrust[0])
    # Vertical EDFs: the mixer is exact about the EDFs' own axes; the allocation's reference
    # point lies on those axes' centre line, so the torques match and Fz is 4 x throttle.
    np.testing.assert_allclose([fz, mx, my], [20.0, 0.8, -0.3], atol=1e-9)


def test_signs_counter_roll_and_pitch() -> None:
    s = _stabilize()
    right, left = [0, 2], [1, 3]  # FR, BR on -y; FL, BL on +y
    t = s(_input(1, roll=0.05))[0]  # left side up
    assert t[right].min() > t[left].max()
    s.reset()
    front, back = [0, 1], [2, 3]
    t = s(_input(1, pitch=0.05))[0]  # nose down
    assert t[front].min() > t[back].max()


def test_saturation_moves_the_throttle_first_and_stays_in_range() -> None:
    s = Stabilize(StabilizeGains(roll=AxisGains(400.0)), POSITIONS, 20.0, 0.01,
                  throttle_n=2.0)
    t = s(_input(1, roll=0.05))[0]  # a 20 N m demand: 2 +- 33 N would leave [0, 20]
    assert t.min() >= 0.0 and t.max() <= 20.0
    assert np.isclose(t.min(), 0.0) or np.isclose(t.max(), 20.0)
    small = Stabilize(StabilizeGains(roll=AxisGains(40.0)), POSITIONS, 20.0, 0.01,
                      throttle_n=1.0)
    t = small(_input(1, roll=0.05))[0]  # 2 N m: differences of +-3.3 N kept whole
    np.testing.assert_allclose(t[[0, 2]] - t[[1, 3]], [2 / 0.3, 2 / 0.3], rtol=1e-12)


def test_heading_is_held_from_the_first_call_and_reset_per_robot() -> None:
    s = Stabilize(StabilizeGains(roll=AxisGains(0.0), pitch=AxisGains(0.0),
                                 yaw=AxisGains(1.0)), POSITIONS, 20.0, 0.01, n=2,
                  drag_torque_per_thrust_m=0.02)
    s(_input(2, yaw=np.array([0.3, -3.1])))
    np.testing.assert_array_equal(s.heading, [0.3, -3.1])
    torque = s.torques(_input(2, yaw=np.array([0.4, 3.1])))  # robot 1 wraps across pi
    np.testing.assert_allclose(torque[:, 2], [-0.1, -(6.2 - 2 * np.pi)], atol=1e-12)
    s.reset(np.array([True, False]))
    s(_input(2, yaw=np.array([1.0, 3.1])))
    np.testing.assert_array_equal(s.heading, [1.0, -3.1])


def test_without_rotor_drag_the_yaw_demand_changes_nothing() -> None:
    s = _stabilize()
    np.testing.assert_array_equal(s.mixed(np.array([[0.0, 0.0, 5.0]])), np.full((1, 4), 5.0))


def test_robot_k_of_a_batch_is_the_robot_alone() -> None:
    rng = np.random.default_rng(1)
    batch, alone = _stabilize(3), [_stabilize() for _ in range(3)]
    for _ in range(20):
        values = {k: rng.normal(0.0, 0.05, 3) for k in ("roll", "pitch", "roll_rate",
                                                        "pitch_rate", "yaw", "yaw_rate")}
        out = batch(_input(3, **values))
        for k, single in enumerate(alone):
            row = single(_input(1, **{name: v[k] for name, v in values.items()}))
            assert np.array_equal(out[k], row[0])


@pytest.mark.parametrize("kwargs, match", [
    ({"throttle_n": 25.0}, "throttle_n"), ({"dt": 0.0}, "dt"), ({"n": 0}, "n must"),
    ({"spin": (1, 1, 1)}, "spin"), ({"drag_torque_per_thrust_m": -1.0}, "drag_torque"),
])
def test_bad_parameters_name_themselves(kwargs: dict, match: str) -> None:
    args = {"gains": StabilizeGains(), "positions_m": POSITIONS, "max_thrust_n": 20.0,
            "dt": 0.01} | kwargs
    with pytest.raises(ValueError, match=match):
        Stabilize(**args)
    with pytest.raises(ValueError, match="kp_nm_per_rad"):
        AxisGains(float("nan"))
