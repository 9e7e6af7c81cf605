"""The observation layout, declared once: names, sizes, units and noise of every group.

``ObservationLayout`` gives the env its ``observation_structure`` (name -> size, as Gymnasium's
MuJoCo v5 envs have it), the units of each group, the slices to read groups back, the
per-element noise standard deviation used when observation noise is on, and finite bounds: a
reading outside them (a robot tumbling at 60 rad/s) is clipped, so every observation lies in
the observation space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ObservationGroup:
    name: str
    size: int
    unit: str
    noise_std: float  # at observation_noise_scale = 1
    bound: tuple[float, float]  # each element is clipped into [low, high]
    description: str


# name, size, unit, noise std at scale 1, bounds, description
_GROUPS = (
    ("gravity", 3, "unit vector", 0.01, (-1.0, 1.0), "gravity direction in the trunk frame"),
    ("roll_pitch", 2, "rad", 0.01, (-np.pi, np.pi), "trunk roll and pitch"),
    ("angular_velocity", 3, "rad/s", 0.05, (-50.0, 50.0), "gyro, trunk frame"),
    ("linear_velocity", 3, "m/s", 0.05, (-20.0, 20.0), "trunk velocity, trunk frame"),
    ("joint_positions", 12, "rad", 0.005, (-np.pi, np.pi), "FR FL BR BL x (HF, HS, knee)"),
    ("joint_velocities", 12, "rad/s", 0.1, (-100.0, 100.0), "same order"),
    ("gait_phase", 2, "-", 0.0, (-1.0, 1.0), "sin and cos of the gait phase"),
    ("foot_contacts", 4, "0/1", 0.0, (0.0, 1.0), "normal force above 1 N, FR FL BR BL"),
    ("thrust", 4, "fraction of max", 0.01, (-0.1, 2.0), "produced EDF thrust / 20 N"),
)
_PATH = ("path", 2, "m, rad", 0.005, (-np.pi, np.pi),
         "lateral offset from and heading along the beam")
_SPEED_COMMAND = ("speed_command", 1, "m/s", 0.0, (0.0, 1.0), "commanded forward speed")


def observation_groups(action_size: int, on_path: bool,
                       speed_command: bool = False) -> tuple[ObservationGroup, ...]:
    """The groups in observation order. The path group exists only on the beam, the speed
    command only in envs with one."""
    groups = [ObservationGroup(*row) for row in _GROUPS]
    groups.append(ObservationGroup("previous_action", action_size, "-", 0.0, (-1.0, 1.0),
                                   "last action taken"))
    if on_path:
        groups.append(ObservationGroup(*_PATH))
    if speed_command:
        groups.append(ObservationGroup(*_SPEED_COMMAND))
    return tuple(groups)


class ObservationLayout:
    """Sizes, slices, units and noise of the observation vector."""

    def __init__(self, groups: tuple[ObservationGroup, ...]) -> None:
        self.groups = groups
        self.size = sum(g.size for g in groups)
        self.structure = {g.name: g.size for g in groups}
        self.units = {g.name: g.unit for g in groups}
        starts = np.cumsum([0] + [g.size for g in groups])
        self.slices = {g.name: slice(int(a), int(b)) for g, a, b in zip(groups, starts, starts[1:])}
        self.noise_std = np.concatenate([np.full(g.size, g.noise_std) for g in groups])
        self.low = np.concatenate([np.full(g.size, g.bound[0]) for g in groups])
        self.high = np.concatenate([np.full(g.size, g.bound[1]) for g in groups])

    def clip(self, observation: np.ndarray) -> np.ndarray:
        # np.minimum/np.maximum: np.clip's result (NaN included) at a third of the call cost.
        return np.minimum(np.maximum(observation, self.low), self.high)

    def group(self, observation: np.ndarray, name: str) -> np.ndarray:
        return observation[..., self.slices[name]]
