"""ThrustMPC without MuJoCo: the trunk-levelling loop and its bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_gym.control.thrust_mpc import ThrustMPC
from husky_gym.robot.params import RobotParams

ROBOT = RobotParams()
RIGHT, LEFT = [0, 2], [1, 3]  # FR, BR and FL, BL


def _controller(**kwargs) -> ThrustMPC:
    return ThrustMPC(ROBOT, 5.0, 0.06, control_period_s=0.01, **kwargs)


def _level(c: ThrustMPC) -> np.ndarray:
    """The state at the level attitude with the EDFs producing the bias."""
    return c.state(0.0, 0.0, 0.0, 0.0, c.bias_forces)


def test_levelling_integrates_the_trunk_roll_into_the_phi_reference() -> None:
    c = _controller(level_gain_per_s=0.05, level_limit_rad=0.01)
    z = _level(c)
    for n in range(1, 11):
        c.thrust(z, 0.02)
        assert c.phi_reference == pytest.approx(-0.05 * n * 0.01 * 0.02)
    # Without a roll measurement the reference stays put.
    before = c.phi_reference
    c.thrust(z)
    assert c.phi_reference == before
    c.reset()
    assert c.phi_reference == 0.0


def test_levelling_saturates_at_its_limit_and_recovers_at_once() -> None:
    """The integral is clamped at limit / gain: no wind-up beyond the limit."""
    c = _controller(level_gain_per_s=0.5, level_limit_rad=0.004)
    z = _level(c)
    for _ in range(200):
        c.thrust(z, 0.05)
    assert c.phi_reference == pytest.approx(-0.004)
    c.thrust(z, -0.05)  # one step the other way leaves the clamp
    assert c.phi_reference == pytest.approx(-0.004 + 0.5 * 0.01 * 0.05)


def test_a_held_trunk_roll_shifts_the_thrust_towards_levelling_it() -> None:
    """A trunk rolled positive (left side up) for a while: the MPC then aims at a negative
    lean, so at phi = 0 it pushes the lean negative with more thrust on the right side."""
    c = _controller(level_gain_per_s=0.5, level_limit_rad=0.01)
    z = _level(c)
    off = _controller(level_gain_per_s=0.0)
    np.testing.assert_allclose(off.thrust(z, 0.05), c.thrust(_level(c)), atol=1e-3)
    for _ in range(300):
        forces = c.thrust(z, 0.05)
    assert c.phi_reference == pytest.approx(-0.01)
    assert forces[RIGHT].sum() > forces[LEFT].sum() + 1.0
    assert off.phi_reference == 0.0


def test_non_finite_roll_is_ignored() -> None:
    c = _controller()
    c.thrust(_level(c), math.nan)
    assert c.phi_reference == 0.0


@pytest.mark.parametrize(("kwargs", "parameter"), [
    ({"level_gain_per_s": -0.1}, "level_gain_per_s"),
    ({"level_limit_rad": math.nan}, "level_limit_rad"),
    ({"control_period_s": 0.0}, "control_period_s"),
])
def test_bad_levelling_parameters_raise_naming_them(kwargs: dict, parameter: str) -> None:
    with pytest.raises(ValueError, match=parameter):
        ThrustMPC(ROBOT, 5.0, 0.06, **kwargs)
