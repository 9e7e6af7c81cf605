"""Offscreen frames of a Husky scene from the trunk-tracking camera (headless-safe)."""

from __future__ import annotations

import os
import sys

import mujoco
import numpy as np

from husky_gym.robot import names


def display_available() -> bool:
    """Whether a window can open: on Linux a display server must be named; elsewhere the
    desktop is assumed."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class FrameRenderer:
    """RGB or depth frames of an MjData, by default from the tracking camera."""

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480,
                 camera: str = names.TRACKING_CAMERA) -> None:
        max_w, max_h = model.vis.global_.offwidth, model.vis.global_.offheight
        if not (0 < width <= max_w and 0 < height <= max_h):
            raise ValueError(f"width and height must be within (0, {max_w}] x (0, {max_h}], "
                             f"got {width} x {height}")
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            raise ValueError(f"camera must name a camera of the model, got {camera!r}")
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        self.camera = camera

    def rgb(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.disable_depth_rendering()
        self._renderer.update_scene(data, camera=self.camera)
        return self._renderer.render().copy()

    def depth(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.enable_depth_rendering()
        self._renderer.update_scene(data, camera=self.camera)
        out = self._renderer.render().copy()
        self._renderer.disable_depth_rendering()
        return out

    def close(self) -> None:
        self._renderer.close()
