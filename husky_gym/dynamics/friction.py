"""Friction-cone metrics, defined once for rewards, costs, constraints and evaluation.

MuJoCo never lets a contact force leave its friction cone: when the cone would be exceeded the
foot slides instead. So a "cone violation" cannot be read off the force alone. It is measured
two ways, per foot:

* cone utilisation u = |F_t| / (mu F_n), in [0, 1] for an elliptic cone; u near 1 means the
  contact is at the edge of sticking (a pyramidal cone allows up to sqrt(2) along a diagonal);
* tangential slip: the horizontal speed of a foot that is in contact, m/s.

Forces are in N (normal force magnitude and tangential components or magnitude, in the contact
frame); foot velocities in m/s in the world frame (z up, so "horizontal" is the x-y plane, which
is the contact plane for flat ground and the beam's top). Arrays hold one entry per foot, leg
order FR, FL, BR, BL.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


def _finite_array(parameter: str, value: object) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{parameter} must be numbers, got {value!r}") from exc
    if not np.isfinite(a).all():
        raise ValueError(f"{parameter} must be finite, got {a.tolist()!r}")
    return a


def _tangential_magnitude(tangential_n: object, n_feet: int) -> np.ndarray:
    """|F_t| per foot from magnitudes (n,) or tangential components (n, 2)."""
    t = _finite_array("tangential_n", tangential_n)
    if t.shape == (n_feet,):
        return np.abs(t)
    if t.shape == (n_feet, 2):
        return np.hypot(t[:, 0], t[:, 1])
    raise ValueError(f"tangential_n must have shape ({n_feet},) or ({n_feet}, 2), "
                     f"got shape {t.shape}")


def _friction(mu: object, n_feet: int) -> float | np.ndarray:
    if isinstance(mu, (int, float)) and math.isfinite(mu) and mu > 0:
        return float(mu)  # the usual case, without the array round trip
    m = _finite_array("mu", mu)
    if m.shape not in ((), (n_feet,)) or np.any(m <= 0):
        raise ValueError(f"mu must be a number > 0 or ({n_feet},) of them, got {m.tolist()!r}")
    return m


def _utilisation(normal: np.ndarray, t_mag: np.ndarray, mu: float | np.ndarray,
                 min_normal_n: float) -> tuple[np.ndarray, np.ndarray]:
    in_contact = normal >= min_normal_n
    # Feet out of contact divide by 1 instead of ~0; their value is then zeroed.
    u = np.where(in_contact, t_mag / (mu * np.where(in_contact, normal, 1.0)), 0.0)
    return in_contact, u


def cone_utilisation(
    normal_n: object, tangential_n: object, mu: object, min_normal_n: float = 1.0
) -> np.ndarray:
    """(n,) friction-cone utilisation |F_t| / (mu F_n) per foot, >= 0 (1 = on the cone).

    Args:
        normal_n: (n,) normal contact force per foot, N (pushing the foot away from the ground
            is positive).
        tangential_n: (n,) tangential force magnitude or (n, 2) tangential components, N.
        mu: friction coefficient, scalar or (n,).
        min_normal_n: feet with less normal force than this, N, are not in contact and get 0.
    """
    normal = _finite_array("normal_n", normal_n)
    if normal.ndim != 1:
        raise ValueError(f"normal_n must have shape (n_feet,), got shape {normal.shape}")
    if not (math.isfinite(min_normal_n) and min_normal_n > 0):
        raise ValueError(f"min_normal_n must be a finite number > 0 N, got {min_normal_n!r}")
    n = normal.shape[0]
    return _utilisation(normal, _tangential_magnitude(tangential_n, n), _friction(mu, n),
                        min_normal_n)[1]


def foot_slip_speed(foot_velocity_world: object, in_contact: object) -> np.ndarray:
    """(n,) horizontal (world x-y) speed of each foot in contact, m/s; 0 for feet in the air.

    Args:
        foot_velocity_world: (n, 3) linear velocity of each foot's contact point, world frame, m/s.
        in_contact: (n,) booleans.
    """
    v = _velocities(foot_velocity_world)
    contact = np.asarray(in_contact)
    if contact.shape != (v.shape[0],):
        raise ValueError(f"in_contact must have shape ({v.shape[0]},), got shape {contact.shape}")
    return _slip(v, contact.astype(bool))


def _velocities(foot_velocity_world: object) -> np.ndarray:
    v = _finite_array("foot_velocity_world", foot_velocity_world)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"foot_velocity_world must have shape (n_feet, 3), got shape {v.shape}")
    return v


def _slip(v: np.ndarray, in_contact: np.ndarray) -> np.ndarray:
    return np.where(in_contact, np.hypot(v[:, 0], v[:, 1]), 0.0)


@dataclass(frozen=True)
class ConeMetricParams:
    """Thresholds of the per-foot cone cost and violation flag.

    Attributes:
        utilisation_margin: utilisation below which the cost is 0, in [0, 1).
        slip_speed_ref_mps: slip speed at which the slip cost saturates at 1, m/s.
        min_normal_n: normal force from which a foot counts as in contact, N.
        violation_utilisation: utilisation from which a foot in contact is a violation.
        violation_slip_mps: slip speed from which a foot in contact is a violation, m/s.
    """

    utilisation_margin: float = 0.8
    slip_speed_ref_mps: float = 0.05
    min_normal_n: float = 1.0
    violation_utilisation: float = 0.95
    violation_slip_mps: float = 0.02

    def __post_init__(self) -> None:
        def check(name: str, ok: bool, allowed: str) -> None:
            value = getattr(self, name)
            if not ok:
                raise ValueError(f"{name} must be {allowed}, got {value!r}")

        def positive(name: str) -> bool:
            value = getattr(self, name)
            return isinstance(value, (int, float)) and math.isfinite(value) and value > 0

        m = self.utilisation_margin
        check("utilisation_margin",
              isinstance(m, (int, float)) and math.isfinite(m) and 0 <= m < 1, "in [0, 1)")
        for name in ("slip_speed_ref_mps", "min_normal_n", "violation_utilisation",
                     "violation_slip_mps"):
            check(name, positive(name), "a finite number > 0")


class ConeMetrics(NamedTuple):
    """Per-foot (n,) results of ``cone_metrics``."""

    in_contact: np.ndarray  # bool: normal force >= min_normal_n
    utilisation: np.ndarray  # |F_t| / (mu F_n), 0 out of contact
    slip_speed: np.ndarray  # m/s, horizontal speed while in contact, 0 otherwise
    cost: np.ndarray  # in [0, 2]: utilisation part + slip part, 0 well inside and sticking
    violation: np.ndarray  # bool: in contact and at the cone edge or sliding


def cone_metrics(
    normal_n: object,
    tangential_n: object,
    foot_velocity_world: object,
    mu: object,
    params: ConeMetricParams | None = None,
) -> ConeMetrics:
    """Cone utilisation, slip, cost and violation per foot.

    Args:
        normal_n: (n,) normal contact force per foot, N.
        tangential_n: (n,) tangential force magnitude or (n, 2) components, N.
        foot_velocity_world: (n, 3) foot contact-point velocity, world frame, m/s.
        mu: friction coefficient, scalar or (n,).
        params: thresholds (defaults: ``ConeMetricParams()``).

    The cost per foot is

        clip((u - margin) / (1 - margin), 0, 1) + min(slip / slip_ref, 1)

    so it is 0 while the foot sticks well inside the cone (u <= margin, no slip), rises to 1 as
    the force reaches the cone, and adds up to 1 more for sliding; 2 at most. A foot is a
    violation when it is in contact and u >= violation_utilisation or slip >= violation_slip.
    Feet out of contact have zero utilisation, slip, cost and no violation.
    """
    p = ConeMetricParams() if params is None else params
    normal = _finite_array("normal_n", normal_n)
    if normal.ndim != 1:
        raise ValueError(f"normal_n must have shape (n_feet,), got shape {normal.shape}")
    n = normal.shape[0]
    t_mag = _tangential_magnitude(tangential_n, n)
    friction = _friction(mu, n)
    v = _velocities(foot_velocity_world)
    if v.shape[0] != n:
        raise ValueError(f"foot_velocity_world must have shape ({n}, 3), got shape {v.shape}")
    return cone_metrics_unchecked(normal, t_mag, v, friction, p)


def cone_metrics_unchecked(normal: np.ndarray, t_mag: np.ndarray, v: np.ndarray,
                           mu: float | np.ndarray, p: ConeMetricParams) -> ConeMetrics:
    """``cone_metrics`` without validation: finite (n,) normal forces and tangential
    magnitudes, (n, 3) velocities, mu > 0 (a float or (n,)); the same result.

    The env calls this every step with four feet, where numpy's per-call cost outweighs the
    arithmetic; so the per-foot formulas run on floats (the same IEEE operations as the
    vectorised form, hence the same bits). np.hypot stays vectorised: it rounds differently
    from math.hypot.
    """
    horizontal = np.hypot(v[:, 0], v[:, 1]).tolist()
    per_foot = isinstance(mu, np.ndarray) and mu.ndim
    mus = mu.tolist() if per_foot else [float(mu)] * len(horizontal)
    min_normal, margin = p.min_normal_n, p.utilisation_margin
    width, slip_ref = 1.0 - margin, p.slip_speed_ref_mps
    violation_u, violation_slip = p.violation_utilisation, p.violation_slip_mps
    contact, utilisation, slip, cost, violation = [], [], [], [], []
    for f_n, f_t, speed, m in zip(normal.tolist(), t_mag.tolist(), horizontal, mus):
        touching = f_n >= min_normal
        u = f_t / (m * f_n) if touching else 0.0
        s = speed if touching else 0.0
        contact.append(touching)
        utilisation.append(u)
        slip.append(s)
        cost.append(min(max((u - margin) / width, 0.0), 1.0) + min(s / slip_ref, 1.0))
        violation.append(touching and (u >= violation_u or s >= violation_slip))
    return ConeMetrics(np.array(contact, dtype=bool), np.array(utilisation), np.array(slip),
                       np.array(cost), np.array(violation, dtype=bool))
