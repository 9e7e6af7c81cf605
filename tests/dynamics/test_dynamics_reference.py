"""The batched allocation and cone metrics reproduce the recorded single-robot outputs.

``data/dynamics_reference.npz`` holds, for the inputs of :func:`wrench_inputs` and
:func:`feet_inputs`, the outputs of the single-robot code of commit a8a1be0, one robot per call:

* ``allocate_unchecked`` (the per-step allocation of one (3,) wrench, default priority) for the
  vertical and the 20 deg tilted EDF layout: wrenches the all-free solution meets, wrenches
  beyond the reachable set (the pattern enumeration), and edge rows (zero, negative, the
  largest Fz, requests scaled down from 1e13 and 1e300);
* ``cone_metrics_unchecked`` (the float loop over one robot's four feet) for feet out of
  contact, on the contact threshold, sticking, sliding and at or beyond the cone edge, with mu a
  number, one per robot and one per foot, under the default and a stricter ``ConeMetricParams``.

Here each set goes through one batched call, (N, 3) wrenches or (N, 4) feet, and every row must
give the recorded row. The comparison is to the bit (-0.0 is not 0.0) where this machine's
floating-point primitives round as the recording machine's did (same :func:`fingerprint`:
LAPACK's pseudo-inverse, BLAS and stacked matrix products, einsum, numpy's hypot, libm's sin
and cos); elsewhere within 1e-12 (N, or the metric's unit).
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from husky_gym.dynamics.allocation import ThrusterAllocation
from husky_gym.dynamics.friction import ConeMetricParams, ConeMetrics, cone_metrics
from husky_gym.robot.params import ThrusterParams

DATA = Path(__file__).parent / "data" / "dynamics_reference.npz"
TILTS = (0.0, 20.0)
ROBOTS = 16  # robots of the cone-metric inputs, four feet each
PARAMS = {
    "default": ConeMetricParams(),
    "strict": ConeMetricParams(utilisation_margin=0.0, violation_utilisation=0.5,
                               violation_slip_mps=0.01),
}
# (params, mu): mu 0.6 for every foot, one per robot (N,), one per foot (N, 4).
CONE_CASES = (("default", "scalar"), ("default", "robot"), ("strict", "foot"))


def wrench_inputs(seed: int) -> np.ndarray:
    """(40, 3) requested wrenches (Fz [N], Mx, My [N m])."""
    rng = np.random.default_rng(seed)
    inside = rng.uniform([10.0, -1.0, -1.0], [60.0, 1.0, 1.0], (16, 3))
    beyond = rng.uniform([-20.0, -8.0, -6.0], [120.0, 8.0, 6.0], (16, 3))
    edges = np.array([[0.0, 0.0, 0.0], [80.0, 0.0, 0.0], [-50.0, 0.0, 0.0],
                      [40.0, 3.0, 0.0], [40.0, 0.0, -3.0], [40.0, -20.0, 0.0],
                      [1e13, -5.0, 1.0], [1e300, 1e299, 0.0]])
    return np.concatenate([inside, beyond, edges])


def feet_inputs(seed: int) -> tuple[np.ndarray, ...]:
    """(N, 4) normal forces [N] and tangential magnitudes [N], (N, 4, 3) foot velocities
    [m/s], (N,) and (N, 4) friction coefficients."""
    rng = np.random.default_rng(seed)
    normal = rng.uniform(-1.0, 20.0, (ROBOTS, 4)) * (rng.random((ROBOTS, 4)) < 0.75)
    normal[0] = [1.0, np.nextafter(1.0, 0.0), 0.0, -0.0]  # on and just off the threshold
    # Utilisation spread over [0, 1.3] for mu 0.6: inside, at and beyond the cone edge.
    tangential = (rng.uniform(0.0, 0.8, (ROBOTS, 4)) * np.abs(normal)
                  + rng.uniform(0.0, 0.5, (ROBOTS, 4)))
    tangential[::5] = 0.0
    tangential[1] = 0.6 * normal[1]  # on the cone for mu 0.6
    v = rng.normal(0.0, 0.01, (ROBOTS, 4, 3))
    v[::4] = 0.0  # sticking
    v[1::3] *= 8.0  # sliding
    mu_robot = rng.uniform(0.3, 1.0, ROBOTS)
    mu_foot = rng.uniform(0.3, 1.0, (ROBOTS, 4))
    return normal, tangential, v, mu_robot, mu_foot


def fingerprint() -> str:
    """Digest of the rounding of the primitives the recorded bits depend on."""
    rng = np.random.default_rng(321)
    x = rng.uniform(-1.0, 1.0, 4096)
    y = x[::-1].copy()
    small = rng.normal(size=(16, 3, 4))
    parts = [
        np.hypot(x, y), np.sqrt(np.abs(x)),
        np.array([math.sin(v) for v in x.tolist()] + [math.cos(v) for v in x.tolist()]),
        np.linalg.norm(small, axis=2), np.cross(small[:, :, :3], small[:, ::-1, :3]),
        np.concatenate([np.linalg.pinv(m[:, :k], rcond=1e-12).ravel()
                        for m in small for k in range(1, 5)]),
        np.matmul(rng.normal(size=(324, 3)), rng.normal(size=(64, 3, 1))),
        np.matmul(rng.normal(size=(64, 81, 4)), rng.normal(size=(4, 3))),
        np.matmul(rng.normal(size=(64, 1, 4)), rng.normal(size=(4, 6))),
        np.einsum("rij,rij->ri", *rng.normal(size=(2, 64, 81, 3))),
        rng.normal(size=(324, 3)) @ rng.normal(size=3),
    ]
    return hashlib.sha256(b"".join(np.asarray(p, dtype=float).tobytes()
                                   for p in parts)).hexdigest()


def cone_case(name: str, mu_kind: str, seed: int = 0) -> tuple[ConeMetricParams, tuple]:
    """The params and the arguments of ``cone_metrics`` for one batched call."""
    normal, tangential, v, mu_robot, mu_foot = feet_inputs(seed)
    mu = {"scalar": 0.6, "robot": mu_robot, "foot": mu_foot}[mu_kind]
    return PARAMS[name], (normal, tangential, v, mu)


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(DATA) as data:
        return dict(data)


def _check(got: np.ndarray, expected: np.ndarray, bitwise: bool, key: str) -> None:
    assert got.shape == expected.shape and got.dtype == expected.dtype, key
    if expected.dtype == bool:
        np.testing.assert_array_equal(got, expected, err_msg=key)
    elif bitwise:
        assert got.tobytes() == expected.tobytes(), key
    else:
        np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-12, err_msg=key)


@pytest.mark.parametrize("tilt", TILTS)
def test_batched_allocation_reproduces_the_recorded_single_robot_one(reference,
                                                                    tilt: float) -> None:
    alloc = ThrusterAllocation.from_params(ThrusterParams(tilt_deg=tilt))
    forces = alloc.allocate(wrench_inputs(int(tilt)))
    bitwise = str(reference["fingerprint"]) == fingerprint()
    _check(forces, reference[f"allocation/tilt{int(tilt)}"], bitwise, f"tilt {tilt}")


@pytest.mark.parametrize("name,mu_kind", CONE_CASES)
def test_batched_cone_metrics_reproduce_the_recorded_single_robot_ones(
        reference, name: str, mu_kind: str) -> None:
    params, args = cone_case(name, mu_kind)
    got = cone_metrics(*args, params)
    bitwise = str(reference["fingerprint"]) == fingerprint()
    for field, value in zip(ConeMetrics._fields, got, strict=True):
        key = f"cone/{name}/{mu_kind}/{field}"
        _check(value, reference[key], bitwise, key)
