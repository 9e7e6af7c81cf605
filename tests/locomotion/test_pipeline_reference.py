"""The leg pipeline of one robot reproduces the recorded single-robot pipeline over 1000 ticks.

``data/pipeline_reference.npz`` holds the outputs of the single-robot ``LegPipeline`` of commit
8c5813c (scalar scheduler clock, float path placement) for the inputs of :func:`inputs`: per
gait the reset command, then per tick the joint command, reachability, stance, phase and done
(foot targets every 10th tick), with a reset at tick 500. Residuals are large now and then, so
the IK projection runs on about half of the ticks; rates include 0 and run the schedule to done.

The comparison is bitwise where this machine's floating-point primitives round as the
recording machine's did (same :func:`fingerprint`: BLAS matrix-vector products, numpy's
vectorised transcendental functions, libm's tan); elsewhere within 1e-12 rad.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from husky_gym.locomotion.gaits import gait
from husky_gym.locomotion.pipeline import LegPipeline
from husky_gym.robot.params import RobotParams

ROBOT = RobotParams()
DT = 0.01
SECONDS = 4.0  # the schedule ends (done) before tick 500 and again before tick 1000
TICKS = 1000
RESET_TICK = 500
GAITS = ("trot", "walk", "narrow_trot")
DATA = Path(__file__).parent / "data" / "pipeline_reference.npz"


def inputs(seed: int) -> tuple[np.ndarray, ...]:
    """Residuals (TICKS, 4, 3) [m], whether to pass them, path offsets [m], headings [rad],
    rates."""
    rng = np.random.default_rng(seed)
    residual = rng.uniform(-0.06, 0.06, (TICKS, 4, 3))
    residual[::37] *= 8.0  # far out of reach now and then
    use_residual = np.arange(TICKS) % 5 != 0
    offset = rng.normal(0.0, 0.02, TICKS)
    heading = rng.normal(0.0, 0.05, TICKS)
    rate = np.where(rng.random(TICKS) < 0.7, 1.0, rng.uniform(0.0, 2.0, TICKS))
    rate[rng.random(TICKS) < 0.05] = 0.0
    return residual, use_residual, offset, heading, rate


def fingerprint() -> str:
    """Digest of the rounding of the primitives the pipeline's bits depend on."""
    rng = np.random.default_rng(123)
    x = rng.uniform(-1.0, 1.0, 4096)
    y = x[::-1].copy()
    parts = [
        np.arccos(x), np.arctan2(x, y), np.hypot(x, y), np.cos(7.0 * x), np.sin(7.0 * x),
        np.abs(x) ** 3, np.array([math.tan(v) for v in (1.5 * x).tolist()]),
        np.matmul(rng.normal(size=(64, 12, 8)), rng.normal(size=(64, 8, 1))),
    ]
    return hashlib.sha256(b"".join(p.tobytes() for p in parts)).hexdigest()


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(DATA) as data:
        return dict(data)


def _run(name: str, seed: int) -> dict[str, np.ndarray]:
    residual, use, offset, heading, rate = inputs(seed)
    pipeline = LegPipeline(gait(name), ROBOT, DT, SECONDS)
    out = {"reset": pipeline.reset()[0]}
    rows: dict[str, list[np.ndarray]] = {k: [] for k in ("q", "reachable", "stance", "phase",
                                                          "done", "foot_targets")}
    for k in range(TICKS):
        if k == RESET_TICK:
            np.testing.assert_array_equal(pipeline.reset()[0], out["reset"])
        res = residual[k][None] if use[k] else None
        rows["q"].append(pipeline.step(res, offset[k : k + 1], heading[k : k + 1],
                                       rate[k : k + 1])[0])
        for key in ("reachable", "stance", "phase", "done", "foot_targets"):
            rows[key].append(getattr(pipeline, key)[0])
    out.update({k: np.array(v) for k, v in rows.items()})
    out["foot_targets_every_10"] = out.pop("foot_targets")[::10]
    return out


@pytest.mark.parametrize("seed,name", list(enumerate(GAITS)))
def test_one_robot_reproduces_the_recorded_pipeline(reference, seed: int, name: str) -> None:
    got = _run(name, seed)
    bitwise = str(reference["fingerprint"]) == fingerprint()
    for key, value in got.items():
        expected = reference[f"{name}/{key}"]
        assert value.shape == expected.shape and value.dtype == expected.dtype, key
        if bitwise or value.dtype == bool:
            np.testing.assert_array_equal(value, expected, err_msg=key)
        else:
            np.testing.assert_allclose(value, expected, rtol=0.0, atol=1e-12, err_msg=key)
