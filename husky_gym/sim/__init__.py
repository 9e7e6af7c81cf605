"""The one adapter between husky_gym and MuJoCo's MjData, for one robot and for a batch."""

from husky_gym.sim.adapter import HuskySim, quat_to_rpy
from husky_gym.sim.batch import HuskySimBatch, SimReading

__all__ = ["HuskySim", "HuskySimBatch", "SimReading", "quat_to_rpy"]
