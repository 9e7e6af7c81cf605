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
order FR, FL, BR, BL, after an optional leading axis of N robots: (n_feet,) for one robot,
(N, n_feet) for a batch. Everything is elementwise per foot, so robot k of a batch gets, to the
bit, what it gets alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from husky_gym.compiled import clip, kernel, minimum, record


def _finite_array(parameter: str, value: object) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{parameter} must be numbers, got {value!r}") from exc
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))
        raise ValueError(f"{parameter} must be finite; {len(bad)} entries are not, the first "
                         f"at index {tuple(bad[0].tolist())}")
    return a


def _normal(normal_n: object) -> np.ndarray:
    normal = _finite_array("normal_n", normal_n)
    if normal.ndim not in (1, 2):
        raise ValueError("normal_n must have shape (n_feet,) or (N, n_feet), "
                         f"got shape {normal.shape}")
    return normal


def _tangential_magnitude(tangential_n: object, shape: tuple[int, ...]) -> np.ndarray:
    """|F_t| per foot from magnitudes (shape) or tangential components (shape + (2,))."""
    t = _finite_array("tangential_n", tangential_n)
    if t.shape == shape:
        return np.abs(t)
    if t.shape == (*shape, 2):
        return np.hypot(t[..., 0], t[..., 1])
    raise ValueError(f"tangential_n must have shape {shape} or {(*shape, 2)}, "
                     f"got shape {t.shape}")


def _friction(mu: object, shape: tuple[int, ...]) -> float | np.ndarray:
    """mu as a float, or an array that broadcasts against the per-foot arrays of ``shape``."""
    if isinstance(mu, (int, float)) and math.isfinite(mu) and mu > 0:
        return float(mu)  # the usual case, without the array round trip
    m = _finite_array("mu", mu)
    per_robot = len(shape) == 2 and m.shape == shape[:1]
    if (m.shape not in ((), shape) and not per_robot) or np.any(m <= 0):
        allowed = f"{shape[:1]} (per robot) or {shape}" if len(shape) == 2 else f"{shape}"
        raise ValueError(f"mu must be a number > 0 or {allowed} of them, got {m.tolist()!r}")
    return m[:, None] if per_robot else m


@kernel
def _utilisation(normal: float, t_mag: float, mu: float,
                 min_normal_n: float) -> tuple[bool, float]:  # pragma: no cover - compiled
    """(in contact, utilisation) of one foot; out of contact the utilisation is 0."""
    touching = normal >= min_normal_n
    return touching, (t_mag / (mu * normal) if touching else 0.0)


@kernel
def _slip(vx: float, vy: float, touching: bool) -> float:  # pragma: no cover - compiled
    """Horizontal speed of one foot in contact, 0 in the air."""
    return np.hypot(vx, vy) if touching else 0.0


@kernel
def _utilisation_rows(normal, t_mag, mu, min_normal_n):  # pragma: no cover - compiled
    rows, feet = normal.shape
    u = np.empty((rows, feet))
    for i in range(rows):
        for k in range(feet):
            u[i, k] = _utilisation(normal[i, k], t_mag[i, k], _mu_of(mu, i, k), min_normal_n)[1]
    return u


@kernel
def _slip_rows(v, in_contact):  # pragma: no cover - compiled
    rows, feet = in_contact.shape
    slip = np.empty((rows, feet))
    for i in range(rows):
        for k in range(feet):
            slip[i, k] = _slip(v[i, k, 0], v[i, k, 1], in_contact[i, k])
    return slip


def _mu_rows(mu: float | np.ndarray) -> np.ndarray:
    """mu (a number, or an array that broadcasts against the per-foot arrays) as a 2-d array
    whose axes of length 1 broadcast against (rows, feet) in the kernels (``_mu_of``)."""
    m = np.asarray(mu, dtype=np.float64)
    return m.reshape(1, 1) if m.ndim == 0 else m.reshape(-1, m.shape[-1])


@kernel
def _mu_of(mu, i, k):  # pragma: no cover - compiled
    """Entry (i, k) of a (rows, feet) array broadcast from ``_mu_rows``."""
    return mu[i if mu.shape[0] > 1 else 0, k if mu.shape[1] > 1 else 0]


def cone_utilisation(
    normal_n: object, tangential_n: object, mu: object, min_normal_n: float = 1.0
) -> np.ndarray:
    """Friction-cone utilisation |F_t| / (mu F_n) per foot, >= 0 (1 = on the cone).

    Args:
        normal_n: (n,) or (N, n) normal contact force per foot, N (pushing the foot away from
            the ground is positive).
        tangential_n: tangential force magnitude per foot, N, the shape of ``normal_n``, or its
            components, that shape + (2,).
        mu: friction coefficient: scalar, (N,) per robot or per foot (the shape of ``normal_n``).
        min_normal_n: feet with less normal force than this, N, are not in contact and get 0.

    Returns the shape of ``normal_n``.
    """
    normal = _normal(normal_n)
    if not (math.isfinite(min_normal_n) and min_normal_n > 0):
        raise ValueError(f"min_normal_n must be a finite number > 0 N, got {min_normal_n!r}")
    shape = normal.shape
    t_mag = _tangential_magnitude(tangential_n, shape)
    return _utilisation_rows(normal.reshape(-1, shape[-1]), t_mag.reshape(-1, shape[-1]),
                             _mu_rows(_friction(mu, shape)),
                             float(min_normal_n)).reshape(shape)


def foot_slip_speed(foot_velocity_world: object, in_contact: object) -> np.ndarray:
    """Horizontal (world x-y) speed of each foot in contact, m/s; 0 for feet in the air.

    Args:
        foot_velocity_world: (n, 3) or (N, n, 3) linear velocity of each foot's contact point,
            world frame, m/s.
        in_contact: (n,) or (N, n) booleans.
    """
    v = _finite_array("foot_velocity_world", foot_velocity_world)
    if v.ndim not in (2, 3) or v.shape[-1] != 3:
        raise ValueError("foot_velocity_world must have shape (n_feet, 3) or (N, n_feet, 3), "
                         f"got shape {v.shape}")
    contact = np.asarray(in_contact)
    if contact.shape != v.shape[:-1]:
        raise ValueError(f"in_contact must have shape {v.shape[:-1]}, got shape {contact.shape}")
    feet = v.shape[-2]
    return _slip_rows(v.reshape(-1, feet, 3),
                      contact.astype(bool).reshape(-1, feet)).reshape(contact.shape)


def _velocities(foot_velocity_world: object, shape: tuple[int, ...]) -> np.ndarray:
    v = _finite_array("foot_velocity_world", foot_velocity_world)
    if v.shape != (*shape, 3):
        raise ValueError(f"foot_velocity_world must have shape {(*shape, 3)}, "
                         f"got shape {v.shape}")
    return v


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
    """Per-foot results of ``cone_metrics``, each of the shape of its ``normal_n``."""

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
    """Cone utilisation, slip, cost and violation per foot, for one robot or a batch of N.

    Args:
        normal_n: (N, n) normal contact force per foot, N; (n,) for one robot.
        tangential_n: tangential force per foot, N: magnitudes, the shape of ``normal_n``
            (their absolute value is used), or components, that shape + (2,).
        foot_velocity_world: foot contact-point velocity, world frame, m/s, the shape of
            ``normal_n`` + (3,).
        mu: friction coefficient > 0: a scalar, (N,) per robot (with (N, n) forces) or one per
            foot (the shape of ``normal_n``).
        params: thresholds (defaults: ``ConeMetricParams()``).

    The cost per foot is

        clip((u - margin) / (1 - margin), 0, 1) + min(slip / slip_ref, 1)

    so it is 0 while the foot sticks well inside the cone (u <= margin, no slip), rises to 1 as
    the force reaches the cone, and adds up to 1 more for sliding; 2 at most. A foot is a
    violation when it is in contact and u >= violation_utilisation or slip >= violation_slip.
    Feet out of contact have zero utilisation, slip, cost and no violation. Every operation is
    elementwise per foot, so a batch's robot k is, to the bit, robot k alone.
    """
    p = ConeMetricParams() if params is None else params
    normal = _normal(normal_n)
    shape = normal.shape
    return cone_metrics_of_magnitudes(normal, _tangential_magnitude(tangential_n, shape),
                                      _velocities(foot_velocity_world, shape),
                                      _friction(mu, shape), p)


def cone_metrics_of_magnitudes(normal_n: np.ndarray, tangential_n: np.ndarray,
                               foot_velocity_world: np.ndarray, mu: float | np.ndarray,
                               params: ConeMetricParams) -> ConeMetrics:
    """``cone_metrics`` of finite arrays: normal forces and tangential force magnitudes of one
    shape, velocities of that shape + (3,), and mu a number or an array that broadcasts against
    the forces ((N, 1) per robot)."""
    shape = normal_n.shape
    p = params
    if len(shape) == 1:  # one robot
        normal_n, tangential_n = normal_n[None], tangential_n[None]
        foot_velocity_world = foot_velocity_world[None]
    metrics = cone_rows(normal_n, tangential_n, foot_velocity_world, _mu_rows(mu),
                        cone_thresholds(p))
    return ConeMetrics(*(metrics if len(shape) == 2 else (a[0] for a in metrics)))


class ConeThresholds(NamedTuple):
    """``ConeMetricParams`` as plain floats for the kernel (``cone_thresholds``)."""

    min_normal: float
    margin: float
    slip_ref: float
    violation_u: float
    violation_slip: float


def cone_thresholds(params: ConeMetricParams) -> np.ndarray:
    """The ``ConeThresholds`` of ``params``, as the record ``cone_rows`` takes
    (``compiled.record``)."""
    return record(ConeThresholds(float(params.min_normal_n), float(params.utilisation_margin),
                                 float(params.slip_speed_ref_mps),
                                 float(params.violation_utilisation),
                                 float(params.violation_slip_mps)))


@kernel
def cone_rows(normal, tangential, velocity, mu, thresholds):  # pragma: no cover - compiled
    """The metrics of trusted (rows, feet) arrays, unchecked, foot by foot (the formulas of
    ``cone_metrics``); ``mu`` as ``_mu_rows`` makes it, ``thresholds`` the ``ConeThresholds``
    record (``cone_thresholds``)."""
    t = thresholds[0]
    min_normal, margin, slip_ref = t.min_normal, t.margin, t.slip_ref
    violation_u, violation_slip = t.violation_u, t.violation_slip
    rows, feet = normal.shape
    in_contact = np.empty((rows, feet), np.bool_)
    utilisation, slip, cost = np.empty((rows, feet)), np.empty((rows, feet)), np.empty((rows, feet))
    violation = np.empty((rows, feet), np.bool_)
    for i in range(rows):
        for k in range(feet):
            touching, u = _utilisation(normal[i, k], tangential[i, k], _mu_of(mu, i, k),
                                       min_normal)
            s = _slip(velocity[i, k, 0], velocity[i, k, 1], touching)
            # Where the ramp is -0.0 the cost is still +0.0: the slip part added is never -0.0.
            ramp = clip((u - margin) / (1.0 - margin), 0.0, 1.0)
            in_contact[i, k] = touching
            utilisation[i, k] = u
            slip[i, k] = s
            cost[i, k] = ramp + minimum(s / slip_ref, 1.0)
            violation[i, k] = touching and (u >= violation_u or s >= violation_slip)
    return in_contact, utilisation, slip, cost, violation
