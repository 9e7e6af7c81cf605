"""The locomotion kernels' readable reference forms, in whole-array numpy.

Each function computes what a compiled kernel of this package computes, from the constant
bundle the kernel reads (``LegConstants``, ``ScheduleClock`` and ``ScheduleTables``,
``CentreLine``, ``PlacementConstants``, ``JointBounds``; the kernels take most of them as their
``compiled.record`` record), written as the formula reads rather
than as a loop over robots; tests/test_kernels.py holds each kernel to its form here on random
and edge-case inputs. They are not on the step's path.
"""

from __future__ import annotations

import math

import numpy as np

from husky_gym.locomotion.gaits import N_LEGS
from husky_gym.locomotion.kinematics import LegConstants
from husky_gym.locomotion.limits import JointBounds
from husky_gym.locomotion.pipeline import PlacementConstants
from husky_gym.locomotion.scheduler import CentreLine, ScheduleClock, ScheduleTables

_ANGLE_TOL = 1e-10  # rad, the reachability tolerance of ``kinematics``


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def planar_ik(c: LegConstants, a: np.ndarray, b: np.ndarray,
              d2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``LegKinematics.planar_ik``: unclipped (hs, knee) of planar targets (a, b) = (depth, -x)
    [m], d2 = a^2 + b^2; a knee out of the cosine's domain is pushed past 0 or pi by the
    excess."""
    cos_k = (d2 - c.sum_sq) * c.inv_2l1l2
    ck = np.minimum(np.maximum(cos_k, -1.0), 1.0)
    knee = np.arccos(ck)
    knee += ck - cos_k
    big_a = c.l1 + c.l2 * ck
    big_b = c.l2 * np.sqrt(1.0 - ck * ck)
    return np.arctan2(b * big_a - a * big_b, a * big_a + b * big_b), knee


def project(c: LegConstants, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearest point of the joint-limited workspace to each target p (n, 3) [m]: in-range
    joints (n, 3) [rad] and whether the target was reachable (n,). Two hf candidates (the
    range point nearest the target's plane and its opposite), per candidate the in-plane
    solution and the nearest point of each of the four boundary arcs; the first cheapest of
    the ten wins."""
    half, lo, hi, n, arcs = c.hf_half, c.lower, c.upper, p.shape[0], c.arcs
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    cm, sm = c.cos_hf_mid, c.sin_hf_mid
    theta = np.arctan2(y * cm + z * sm, y * sm - z * cm)[:, None]
    d_cand = _wrap(theta + np.array([0.0, np.pi]))
    d_clip = np.minimum(np.maximum(d_cand, -half), half)
    w = np.hypot(y, z)[:, None] * np.cos(d_clip - theta)
    b = -x[:, None]
    d2 = w * w + b * b
    hs_in, k_in = planar_ik(c, w, b, d2)
    ok_in = ((hs_in >= lo[1] - _ANGLE_TOL) & (hs_in <= hi[1] + _ANGLE_TOL)
             & (k_in >= lo[2] - _ANGLE_TOL) & (k_in <= hi[2] + _ANGLE_TOL))
    exact = ok_in & (np.abs(d_cand) <= half + _ANGLE_TOL)
    w3, b3 = w[..., None], b[..., None]
    d_arc = _wrap(np.arctan2(b3 - arcs.cb, w3 - arcs.ca) - arcs.mid)
    d_arc = np.minimum(np.maximum(d_arc, -arcs.half), arcs.half)
    ang = arcs.mid + d_arc
    pa, pb = arcs.ca + arcs.r * np.cos(ang), arcs.cb + arcs.r * np.sin(ang)
    cost = np.empty((n, 2, 5))
    cost[..., 0] = np.where(exact, -np.inf, np.where(ok_in, -d2, np.inf))
    cost[..., 1:] = pa * pa + pb * pb - 2.0 * (pa * w3 + pb * b3)
    cand, opt = np.divmod(np.argmin(cost.reshape(n, 10), axis=-1), 5)
    rows, arc = np.arange(n), np.maximum(opt - 1, 0)
    d_best, interior = d_arc[rows, cand, arc], opt == 0
    q = np.empty((n, 3))
    q[:, 0] = d_clip[rows, cand] + c.hf_mid
    q[:, 1] = np.where(interior, hs_in[rows, cand], arcs.hs0[arc] + d_best * arcs.dhs[arc])
    q[:, 2] = np.where(interior, k_in[rows, cand], arcs.k0[arc] + d_best * arcs.dk[arc])
    return np.minimum(np.maximum(q, lo), hi), exact.any(axis=-1)


def inverse(c: LegConstants, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``LegKinematics.inverse_trusted`` of targets p (n, 3) [m]: the closed form (hf from the
    target's plane seen from the hf range centre, the planar solution in it), clipped; the
    targets it leaves out of range projected."""
    x, y, z = p.T
    if c.hf_mid == 0.0:
        u, v = -z, y
    else:
        u, v = y * c.sin_hf_mid - z * c.cos_hf_mid, y * c.cos_hf_mid + z * c.sin_hf_mid
    sgn = np.copysign(1.0, u)
    r = np.hypot(y, z)
    raw = np.empty_like(p)
    raw[:, 0] = np.arctan2(v * sgn, u * sgn)
    if c.hf_mid != 0.0:
        raw[:, 0] += c.hf_mid
    raw[:, 1], raw[:, 2] = planar_ik(c, r * sgn, -x, x * x + r * r)
    q = np.minimum(np.maximum(raw, c.lower), c.upper)
    dev = np.abs(raw - q)
    ok = dev[:, 0] + dev[:, 1] + dev[:, 2] <= _ANGLE_TOL
    if not ok.all():
        q[~ok], ok[~ok] = project(c, p[~ok])
    return q, ok


def locate(clock: ScheduleClock, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """``GaitScheduler.locate`` of times t (N,) [s]: (piece, segment, block, s, phase, powers),
    each robot's part of the timeline found by a search of ``part_starts``."""
    tau = t - clock.half_s
    part = clock.part_starts.searchsorted(t, "right")
    cycle = np.minimum(np.floor_divide(tau, clock.period_s), clock.repeats - 1)
    local = tau - cycle * clock.period_s
    block = clock.later_block_starts.searchsorted(local, "right")
    s = np.clip((local - clock.block_starts[block]) / clock.durations[block], 0, 1)
    piece, segment = block + 1, cycle.astype(np.intp) * clock.blocks + block + 1
    walking = part == 1
    s = np.where(walking, s, np.where(part == 0, t, tau - clock.walk_s) / clock.half_s)
    s[part == 3] = 1.0
    piece = np.where(walking, piece, clock.part_piece[part])
    segment = np.where(walking, segment, clock.part_segment[part])
    phase = tau / clock.period_s % 1.0
    phase[phase >= 1.0] = 0.0  # x % 1.0 rounds to 1.0 for tiny negative x
    powers = np.multiply.accumulate(
        np.concatenate([np.ones((len(t), 1)), np.repeat(s[:, None], clock.width - 1, 1)],
                       axis=1), axis=1)
    return piece, segment, np.where(walking, block, -1), s, phase, powers


def line_weight(line: CentreLine, t: np.ndarray) -> np.ndarray:
    """(N, 4) weight of the rest-y shift at times t (N,) [s]: 1 - (quintic ramp onto the line
    over the first swing) + (ramp back over the last)."""
    w = line.windows
    t = np.asarray(t, dtype=np.float64)[..., None]
    into = np.clip((t - w[:, 0]) / (w[:, 1] - w[:, 0]), 0.0, 1.0)
    back = np.clip((t - w[:, 2]) / (w[:, 3] - w[:, 2]), 0.0, 1.0)
    return 1.0 - into**3 * (10.0 - 15.0 * into + 6.0 * into * into) \
        + back**3 * (10.0 - 15.0 * back + 6.0 * back * back)


def targets(clock: ScheduleClock, tables: ScheduleTables, line: CentreLine | None,
            t: np.ndarray) -> np.ndarray:
    """``GaitScheduler.targets_trusted``'s targets (N, 4, 3) [m] at times t (N,) [s]: each
    robot's piece's coefficients times its powers of s, plus, for the robots not done whose
    feet are not all on the centre line, the rest-y shift times its weight."""
    piece, *_, powers = locate(clock, t)
    out = np.matmul(tables.position.take(piece, axis=0), powers[:, :, None]).reshape(
        -1, N_LEGS, 3)
    if line is not None:
        off = (line.on_line_starts.searchsorted(t, "right") != 1) \
            & (piece != clock.blocks + 2)
        out[off, :, 1] += line.shift * line_weight(line, t[off])
    return out


def placement(c: PlacementConstants, heading: np.ndarray, heading_rad: np.ndarray,
              stance: np.ndarray, was_stance: np.ndarray, offset: np.ndarray,
              lift_offset: np.ndarray, phase: np.ndarray, block: np.ndarray, s: np.ndarray,
              lateral: np.ndarray, capture: np.ndarray | None = None,
              reach: np.ndarray | None = None,
              roll: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``PathPlacement.update`` of N robots' state: the filtered heading (N,), each foot's
    offset at its last lift-off (N, 4) and the offsets (N, 4) [m]. A swinging foot moves from
    its lift-off offset towards -gain x lateral + heading_x tan(heading) (+ capture, then
    clipped so that it lands within ``reach`` of the centre line) along a quintic of its swing
    progress; stance feet keep theirs."""
    h = heading + (heading_rad - heading) * c.smoothing
    lifted = was_stance & ~stance
    lift = np.where(lifted, offset, lift_offset)
    since = (phase[:, None] - c.lift_phase) % 1.0
    progress = np.where(block[:, None] < 0, s[:, None],
                        np.clip(since / c.swing_width, 0.0, 1.0))
    tan = np.array([math.tan(v) for v in h.tolist()])
    target = -c.gain * lateral[:, None] + c.heading_x * tan[:, None]
    if capture is not None:
        target = target + capture[:, None]
    if reach is not None:
        sin_heading = np.array([math.sin(v) for v in heading_rad.tolist()])
        sin_roll = np.array([math.sin(v) for v in roll.tolist()])
        landing = (lateral + c.depth_m * sin_roll)[:, None] + c.landing_x * sin_heading[:, None]
        target = np.clip(target, -reach[:, None] - landing, reach[:, None] - landing)
    moved = lift + (target - lift) * (progress**3 * (10.0 - 15.0 * progress
                                                     + 6.0 * progress * progress))
    return h, lift, np.where(stance, offset, moved)


def rate_limit(bounds: JointBounds, target: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """``RateLimiter.limit_trusted``: the target moved at most ``step`` from the previous
    command, then saturated to the ranges [rad]."""
    cmd = np.minimum(np.maximum(target, previous - bounds.step), previous + bounds.step)
    return np.minimum(np.maximum(cmd, bounds.lower), bounds.upper)


__all__ = ["inverse", "line_weight", "locate", "placement", "planar_ik", "project",
           "rate_limit", "targets"]
