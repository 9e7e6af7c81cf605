"""Explicit reference governor (ERG) on the gait's speed: keep the feet inside their friction cones.

The governor owns the *applied* speed reference v, a multiple of the gait's nominal speed in
[v_min, 1] (the env's ``speed_action`` channel: the gait's clock runs at v x ``gait_rate``), and
moves it towards the requested reference r = 1 only as fast as the friction constraint allows,
as an explicit reference governor does (Nicotra and Garone's ERG; the thesis' fig. 4.3):

    v_dot = kappa * Delta(v) * rho(r, v)   when Delta >= 0 (safe: approach r),
    v_dot = kappa * Delta(v)               when Delta <  0 (predicted violation: back off),

with the dynamic safety margin Delta(v) = margin - u_pred(v), the predicted peak friction-cone
utilisation of the feet in contact (|F_t| / (mu F_n), ``husky_gym.dynamics.friction``), and the
attraction field rho(r, v) = (r - v) / max(|r - v|, eta).

Prediction. The gait is periodic, so the utilisation over the next gait cycle at the reference
v is predicted from the last cycle's, observed at the mean applied reference v_obs over it, by
the quasi-static part u_static plus a dynamic part that scales with the square of the speed
(a time-scaled gait has accelerations, hence inertial foot forces, ~ v^2):

    u_pred(v) = u_static + max(U - u_static, 0) * (v / v_obs)^2,

where U is the ``quantile`` of the per-step peak utilisation over the last cycle (a high
quantile rather than the maximum: one impact spike should not stop the robot). The window is
one gait cycle at the applied speed, so it shortens as the gait speeds up.

Numpy only; the policy that drives an env with it is ``husky_gym.policies.erg``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from husky_gym.robot.params import is_finite_number, require


@dataclass(frozen=True)
class ERGParams:
    """Tuning of the governor; docs/controllers.md ("The explicit reference governor") gives
    the law these enter.

    Attributes:
        margin: utilisation the prediction must stay below, in (0, 1].
        u_static: utilisation of the stance feet at zero speed, in [0, margin).
        kappa: gain of the reference's rate, 1/s per unit of safety margin (> 0).
        eta: smoothing of the attraction field near r, (> 0).
        v_min: slowest applied reference (multiple of the nominal speed), in [0, 1].
        quantile: quantile of the per-step peak utilisation taken as the cycle's, in (0, 1].
        min_window: fewest steps in the prediction window (>= 1).
    """

    margin: float = 0.85
    u_static: float = 0.3
    kappa: float = 2.0
    eta: float = 0.05
    v_min: float = 0.2
    quantile: float = 0.9
    min_window: int = 10

    def __post_init__(self) -> None:
        def number(name: str, low: float, high: float, low_open: bool = False,
                   high_open: bool = False) -> None:
            v = getattr(self, name)
            ok = is_finite_number(v) and (v > low if low_open else v >= low) and (
                v < high if high_open else v <= high)
            bracket = ("(" if low_open else "[") + f"{low}, {high}" + (")" if high_open else "]")
            require(ok, f"ERGParams.{name}", f"a number in {bracket}", v)

        number("margin", 0.0, 1.0, low_open=True)
        number("u_static", 0.0, self.margin if is_finite_number(self.margin) else 1.0,
               high_open=True)
        number("kappa", 0.0, math.inf, low_open=True, high_open=True)
        number("eta", 0.0, math.inf, low_open=True, high_open=True)
        number("v_min", 0.0, 1.0)
        number("quantile", 0.0, 1.0, low_open=True)
        require(isinstance(self.min_window, int) and not isinstance(self.min_window, bool)
                and self.min_window >= 1, "ERGParams.min_window", "an int >= 1",
                self.min_window)


class SpeedGovernor:
    """The ERG of the module doc, updated once per control step.

    Args:
        params: the tuning; ``ERGParams()`` when None.
        period_s: the gait cycle at the nominal speed, s (the window's length at v = 1).
        dt_s: the control step, s.
    """

    def __init__(self, period_s: float, dt_s: float, params: ERGParams | None = None) -> None:
        require(is_finite_number(period_s) and period_s > 0, "period_s", "a number > 0 s",
                period_s)
        require(is_finite_number(dt_s) and dt_s > 0, "dt_s", "a number > 0 s", dt_s)
        self.params = ERGParams() if params is None else params
        self.period_s, self.dt_s = float(period_s), float(dt_s)
        self.reset()

    def reset(self) -> None:
        """Start at the requested speed with no history (nothing predicts a violation yet)."""
        self.v = 1.0
        self._peaks: deque[float] = deque()
        self._speeds: deque[float] = deque()
        self.last_margin = self.params.margin - self.params.u_static
        self.last_prediction = self.params.u_static

    def window_steps(self) -> int:
        """Steps in one gait cycle at the applied speed (at least ``min_window``)."""
        if self.v <= 0:
            return self.params.min_window
        steps = int(math.ceil(self.period_s / (self.v * self.dt_s)))
        return max(self.params.min_window, steps)

    def predict(self, v: float) -> float:
        """u_pred(v): the next cycle's utilisation at reference v from the last cycle's."""
        p = self.params
        if not self._peaks:
            return p.u_static
        observed = float(np.quantile(np.fromiter(self._peaks, float), p.quantile))
        v_obs = float(np.mean(np.fromiter(self._speeds, float)))
        if v_obs <= 1e-9:
            return observed
        return p.u_static + max(observed - p.u_static, 0.0) * (v / v_obs) ** 2

    def update(self, utilisation: np.ndarray, in_contact: np.ndarray,
               requested: float = 1.0) -> float:
        """Record this step's feet and return the applied speed reference for the next step.

        Args:
            utilisation: (4,) friction-cone utilisation per foot this step.
            in_contact: (4,) which feet touch the ground (others are ignored).
            requested: r, the speed the user asks for (multiple of the nominal), in [0, 1].
        """
        u = np.asarray(utilisation, dtype=float)
        touching = np.asarray(in_contact, dtype=bool)
        if u.shape != touching.shape:
            raise ValueError(f"utilisation and in_contact must have one shape, got {u.shape} "
                             f"and {touching.shape}")
        require(is_finite_number(requested) and 0.0 <= requested <= 1.0, "requested",
                "a number in [0, 1]", requested)
        peak = float(np.max(u[touching])) if touching.any() else 0.0
        if not math.isfinite(peak):
            peak = 1.0  # an unreadable contact counts as one on the cone's edge
        self._peaks.append(peak)
        self._speeds.append(self.v)
        n = self.window_steps()
        while len(self._peaks) > n:
            self._peaks.popleft()
            self._speeds.popleft()

        p = self.params
        self.last_prediction = self.predict(self.v)
        delta = p.margin - self.last_prediction
        self.last_margin = delta
        if delta >= 0:
            gap = requested - self.v
            v_dot = p.kappa * delta * gap / max(abs(gap), p.eta)
        else:
            v_dot = p.kappa * delta
        self.v = min(max(self.v + v_dot * self.dt_s, p.v_min), max(requested, p.v_min))
        return self.v


__all__ = ["ERGParams", "SpeedGovernor"]
