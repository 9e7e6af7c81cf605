"""What every thrust controller reads and how it is called: one protocol for a batch of robots.

The roll PID and the thrust MPC (and any controller added later) take a ``BalanceInput`` of N
robots and return the four EDF thrust commands of each, (N, 4) in N, order FR FL BR BL. The
environments' ``base_thrust`` and the baseline policies hold the same controller objects, so a
baseline and an env base behave identically.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class BalanceInput:
    """What a balance controller measures, per robot (leading axis N).

    Attributes:
        roll: (N,) trunk roll, rad (positive: left side up).
        pitch: (N,) trunk pitch, rad.
        roll_rate: (N,) gyro x (trunk frame), rad/s.
        pitch_rate: (N,) gyro y (trunk frame), rad/s.
        yaw: (N,) trunk yaw (heading), rad.
        yaw_rate: (N,) gyro z (trunk frame), rad/s.
        roll_error: (N,) inverted-pendulum lean of the support feet -> CoM line, rad.
        roll_error_rate: (N,) its time derivative (the lean rate), rad/s.
        thrust: (N, 4) thrust each EDF produces now (after its lag), N.
    """

    roll: np.ndarray
    pitch: np.ndarray
    roll_rate: np.ndarray
    pitch_rate: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray
    roll_error: np.ndarray
    roll_error_rate: np.ndarray
    thrust: np.ndarray

    @property
    def n(self) -> int:
        return int(self.roll.shape[0])


def check_controller(limit_name: str, limit: float, dt: float, n: int) -> None:
    """A ValueError naming the argument, unless ``limit`` (the thrust limit, N) is finite and
    >= 0, the control period ``dt`` finite and > 0 (s) and ``n`` (robots) an integer >= 1."""
    if not (math.isfinite(limit) and limit >= 0):
        raise ValueError(f"{limit_name} must be a finite number >= 0, got {limit!r}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a finite number > 0 (s), got {dt!r}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")


class ThrustController(Protocol):
    """A batched balance controller at a fixed control period.

    ``n`` robots; ``reset(mask)`` clears the memory (integrals, warm starts) of the robots where
    ``mask`` is True (all when None); a call advances every robot by one control period and
    returns the (N, 4) EDF thrust commands, N, inside [0, max thrust].
    """

    n: int

    def reset(self, mask: np.ndarray | None = None) -> None: ...

    def __call__(self, measured: BalanceInput) -> np.ndarray: ...


__all__ = ["BalanceInput", "ThrustController", "check_controller"]
