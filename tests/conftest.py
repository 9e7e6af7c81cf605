"""Test-wide set-up: a headless OpenGL backend before anything imports mujoco."""

import os

if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")
