"""The one adapter between husky_gym and MuJoCo's MjData."""

from husky_gym.sim.adapter import HuskySim, quat_to_rpy

__all__ = ["HuskySim", "quat_to_rpy"]
