"""husky-gym: reinforcement-learning suite for the thruster-assisted Husky Carbon quadruped."""

import os
import sys

# MuJoCo picks its OpenGL backend when it is first imported. Without a display, default to EGL
# (headless) so rendering works on servers; a user's MUJOCO_GL always wins.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

from husky_gym.envs import register_envs  # noqa: E402  (after MUJOCO_GL is settled)

register_envs()
