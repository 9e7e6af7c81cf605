"""The sim kernels' readable reference forms, in numpy and ``math``.

tests/test_kernels.py holds each kernel (and the adapter's contact scan, a plain loop over the
contacts) to its form here; they are not on the step's path.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from husky_gym.sim.adapter import ContactGeoms


def rpy_rows(quat: np.ndarray) -> np.ndarray:
    """``adapter.rpy_rows``: (N, 3) roll, pitch, yaw (ZYX) of (N, 4) unit quaternions (w, x, y,
    z), the pitch's sine clamped to [-1, 1] (a NaN sine to 1, as the kernel's comparisons do)."""
    w, x, y, z = np.asarray(quat, dtype=float).T
    s = 2.0 * (w * y - z * x)
    s = np.where(s < 1.0, s, 1.0)
    s = np.where(s > -1.0, s, -1.0)
    roll = [math.atan2(a, b) for a, b in zip(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))]
    yaw = [math.atan2(a, b) for a, b in zip(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))]
    pitch = [math.asin(v) for v in s]
    return np.stack([np.array(roll), np.array(pitch), np.array(yaw)], axis=1)


def contact_sums(data: mujoco.MjData, geoms: ContactGeoms, ngeom: int
                 ) -> tuple[np.ndarray, np.ndarray, bool]:
    """``HuskySim.scan_contacts`` of one robot's data: per leg (4,) the total normal force and
    the magnitude of the total tangential force [N] of its feet's contacts with the scene, and
    whether the trunk touches the scene. Each contact's tangential force is taken as the foot
    receives it (negated where the foot is the contact's second geom), summed per foot geom in
    contact order, then over a leg's geoms in order."""
    normal_g, tangential_g = np.zeros(ngeom), np.zeros((ngeom, 3))
    ncon = data.ncon
    touches = False
    if ncon:
        pair = data.contact.geom[:ncon]
        second = geoms.foot_of_geom[pair[:, 0]] < 0
        foot_geom = np.where(second, pair[:, 1], pair[:, 0])
        scene = ~geoms.robot_geom[pair].all(axis=1)
        touches = bool((geoms.trunk_geom[pair].any(axis=1) & scene).any())
        keep = np.flatnonzero((geoms.foot_of_geom[foot_geom] >= 0) & scene
                              & (data.contact.efc_address[:ncon] >= 0))
        if keep.size:
            adr = data.contact.efc_address[keep]
            f = data.efc_force[adr[:, None] + np.arange(3)]
            frame = data.contact.frame[keep].reshape(-1, 3, 3)
            t_world = f[:, 1:2] * frame[:, 1] + f[:, 2:3] * frame[:, 2]
            t_world[second[keep]] *= -1.0
            np.add.at(normal_g, foot_geom[keep], f[:, 0])
            np.add.at(tangential_g, foot_geom[keep], t_world)
    normal, tangential = np.zeros(4), np.zeros((4, 3))
    for leg, leg_geoms in enumerate(geoms.leg_foot_geoms):
        normal[leg] = normal_g[leg_geoms[0]]
        tangential[leg] = tangential_g[leg_geoms[0]]
        for g in leg_geoms[1:]:
            normal[leg] += normal_g[g]
            tangential[leg] += tangential_g[g]
    return normal, np.linalg.norm(tangential, axis=1), touches


__all__ = ["contact_sums", "rpy_rows"]
