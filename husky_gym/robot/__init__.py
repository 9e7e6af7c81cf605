"""The Husky Carbon: its parameter source, names, and the MuJoCo model and scenes built from them.

Importing this package is cheap and MuJoCo-free; the model builder lives in
``husky_gym.robot.model``.
"""

from husky_gym.robot.params import RobotParams, SceneParams

__all__ = ["RobotParams", "SceneParams"]
