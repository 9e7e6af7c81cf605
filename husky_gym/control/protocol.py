"""What every thrust controller reads and how it is called: one protocol for a batch of robots.

The roll PID and the thrust MPC (and any controller added later) take a ``BalanceInput`` of N
robots and return the four EDF thrust commands of each, (N, 4) in N, order FR FL BR BL. The
environments' ``base_thrust`` and the baseline policies hold the same controller objects, so a
baseline and an env base behave identically.
"""

from __future__ import annotations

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


class ThrustController(Protocol):
    """A batched balance controller at a fixed control period.

    ``n`` robots; ``reset(mask)`` clears the memory (integrals, warm starts) of the robots where
    ``mask`` is True (all when None); a call advances every robot by one control period and
    returns the (N, 4) EDF thrust commands, N, inside [0, max thrust].
    """

    n: int

    def reset(self, mask: np.ndarray | None = None) -> None: ...

    def __call__(self, measured: BalanceInput) -> np.ndarray: ...


__all__ = ["BalanceInput", "ThrustController"]
