"""Energy model: known values."""

import math

import numpy as np
import pytest

from husky_gym.dynamics.energy import cost_of_transport, edf_ideal_power_w
from husky_gym.robot.params import ThrusterParams


def test_ideal_power_follows_momentum_theory() -> None:
    th = ThrusterParams()
    area = math.pi * 0.045**2
    expected = 10.0**1.5 / math.sqrt(2 * 1.225 * area)
    assert edf_ideal_power_w(np.array([10.0, 0, 0, 0]), th) == pytest.approx(expected)
    # Splitting thrust over four fans costs half the power of one fan doing it all.
    one = edf_ideal_power_w(np.array([20.0, 0, 0, 0]), th)
    four = edf_ideal_power_w(np.full(4, 5.0), th)
    assert four == pytest.approx(one / 2.0)
    assert edf_ideal_power_w(np.array([-3.0, 0, 0, 0]), th) == 0.0


def test_cost_of_transport() -> None:
    assert cost_of_transport(98.1, 10.0, 1.0) == pytest.approx(1.0)
    assert cost_of_transport(1.0, 10.0, 0.0) == math.inf
