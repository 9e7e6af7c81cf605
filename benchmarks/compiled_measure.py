"""The step's measurement as the env computes it (numpy over the batch) against the same
arithmetic compiled per robot (numba), on readings of a running env: time per call and whether
every field is equal to the bit.

    pip install numba   # not a husky-gym dependency; this script alone uses it
    python benchmarks/compiled_measure.py [--robots 1 16 64 256] [--calls 2000] [--repeats 5]

``husky_gym.envs.measurement.measure`` builds friction-cone metrics per foot, the
inverted-pendulum roll error and its rate, the path pose, the thrust fraction and the servos'
power from one ``SimReading``: a few dozen numpy calls whatever the number of robots. The
kernel here computes the same fields robot by robot in one compiled loop, in the order of
operations of the numpy code (sums in the same order, libm's atan2 and hypot per value, numpy's
min / max rules for signed zeros), so that its results can be compared bit for bit. Readings
come from ``HuskyNarrowPathPush-v2`` robots stepped with random actions (``--robots`` of them,
one reading per step); each call of either side builds its output arrays. Medians of
``--repeats`` over the same readings; the ratio is measured in the same run.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time

import gymnasium as gym
import numpy as np

import husky_gym  # noqa: F401
from husky_gym.envs.measurement import Measurement, measure

_PASSED_THROUGH = ("sim", "cone", "gait_phase", "stance")

try:
    import numba
except ImportError:  # pragma: no cover - the message is the behaviour
    numba = None


def _kernel():
    """The per-robot kernel, compiled on first use."""
    @numba.njit(cache=False)
    def kernel(normal, tangential, foot_vel, mu, min_normal, margin, slip_ref, viol_u, viol_s,
               com_pos, com_vel, feet_pos, stance, trunk_y, yaw, on_path, thrust, max_thrust,
               torque, joint_vel, kt, resistance, idle_total, voltage,
               in_contact, util, slip, cost, violation, roll_error, roll_rate, path,
               fraction, power, current):
        n, feet = normal.shape
        for i in range(n):
            for k in range(feet):
                f = normal[i, k]
                touching = f >= min_normal
                in_contact[i, k] = touching
                u = tangential[i, k] / (mu[i] * f) if touching else 0.0
                s = np.hypot(foot_vel[i, k, 0], foot_vel[i, k, 1]) if touching else 0.0
                util[i, k] = u
                slip[i, k] = s
                ramp = (u - margin) / (1.0 - margin)
                ramp = ramp if ramp >= 0.0 else 0.0  # np.maximum keeps the first of equals
                ramp = ramp if ramp <= 1.0 else 1.0
                part = s / slip_ref
                part = part if part <= 1.0 else 1.0
                cost[i, k] = ramp + part
                violation[i, k] = touching and (u >= viol_u or s >= viol_s)
            anyone = stance[i].any()
            count = 0.0
            sy, sz, vy, vz = -0.0, -0.0, 0.0, 0.0
            for k in range(feet):
                on = stance[i, k] or not anyone
                count += 1.0 if on else 0.0
                sy += feet_pos[i, k, 1] if on else -0.0
                sz += feet_pos[i, k, 2] if on else -0.0
                vy += foot_vel[i, k, 1] if on else -0.0
                vz += foot_vel[i, k, 2] if on else -0.0
            dy = com_pos[i, 1] - sy / count
            dz = com_pos[i, 2] - sz / count
            ry = com_vel[i, 1] - vy / count
            rz = com_vel[i, 2] - vz / count
            roll_error[i] = np.arctan2(-dy, dz)
            norm2 = dy * dy + dz * dz
            roll_rate[i] = (dy * rz - ry * dz) / norm2 if norm2 > 0.0 else 0.0
            path[i, 0] = trunk_y[i] if on_path else 0.0
            path[i, 1] = yaw[i] if on_path else 0.0
            for k in range(thrust.shape[1]):
                fraction[i, k] = thrust[i, k] / max_thrust
            p = idle_total
            for j in range(torque.shape[1]):
                c = abs(torque[i, j]) / kt
                w = torque[i, j] * joint_vel[i, j]
                p += c * c * resistance + (w if w >= 0.0 else 0.0)
            power[i] = p
            current[i] = p / voltage
    return kernel


def compiled_measure(kernel, r, stance, mu, max_thrust, on_path, cone, servo) -> dict:
    """The measurement's fields from the kernel, named as ``Measurement``'s."""
    n = len(mu)
    out = {"in_contact": np.empty((n, 4), bool), "utilisation": np.empty((n, 4)),
           "slip_speed": np.empty((n, 4)), "cost": np.empty((n, 4)),
           "violation": np.empty((n, 4), bool), "roll_error": np.empty(n),
           "roll_error_rate": np.empty(n), "path": np.empty((n, 2)),
           "thrust_fraction": np.empty((n, 4)), "servo_power_w": np.empty(n),
           "servo_current_a": np.empty(n)}
    idle = servo.supply_voltage_v * servo.idle_current_a * r.joint_torques.shape[1]
    kernel(r.foot_normal, r.foot_tangential, r.foot_velocities, mu, cone.min_normal_n,
           cone.utilisation_margin, cone.slip_speed_ref_mps, cone.violation_utilisation,
           cone.violation_slip_mps, r.com_position, r.com_velocity, r.foot_positions, stance,
           r.trunk_position[:, 1], r.trunk_rpy[:, 2], on_path, r.thrust, max_thrust,
           r.joint_torques, r.joint_velocities, servo.torque_constant_nm_per_a,
           servo.winding_resistance_ohm, idle, servo.supply_voltage_v, *out.values())
    return out


def _fields(m: Measurement) -> dict:
    """Every field ``measure`` computes (the cone metrics' and its own), by name; the inputs it
    passes through (the reading, the gait's phase and stance) left out."""
    own = [f.name for f in dataclasses.fields(m) if f.name not in _PASSED_THROUGH]
    return {**m.cone._asdict(), **{name: getattr(m, name) for name in own}}


def _readings(n: int, count: int) -> tuple[list, tuple]:
    """``count`` readings of n robots stepped with random actions with what else measure()
    takes per step (gait phase, stance, the robots' friction coefficients), and the batch's
    constants."""
    env = gym.make_vec("HuskyNarrowPathPush-v2", num_envs=n,
                       vectorization_mode="vector_entry_point")
    batch = env.unwrapped.batch
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    readings = []
    for _ in range(count):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
        readings.append((batch.sim.read(), batch.pipeline.phase.copy(),
                         batch.pipeline.stance.copy(), batch.sim.friction_coefficient()))
    const = (batch.max_thrust, batch.on_path, batch.cone_params, batch.robot.servo)
    env.close()
    return readings, const


def main(argv: list[str] | None = None) -> dict[int, dict[str, float]]:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, nargs="+", default=[1, 16, 64, 256])
    parser.add_argument("--calls", type=int, default=2000, help="readings per repeat")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    if numba is None:
        sys.exit("compiled_measure.py needs numba: pip install numba")
    kernel = _kernel()
    report = {}
    print(f"{'N':>4} {'numpy us':>9} {'kernel us':>10} {'ratio':>6}  bit-equal fields")
    for n in args.robots:
        readings, (max_thrust, on_path, cone, servo) = _readings(n, args.calls)
        equal: dict[str, bool] = {}
        for reading, phase, stance, mu in readings:  # also compiles the kernel at the first call
            ref = _fields(measure(reading, phase, stance, mu, max_thrust, on_path, cone, servo))
            got = compiled_measure(kernel, reading, stance, mu, max_thrust, on_path, cone, servo)
            for name in ref:
                equal[name] = equal.get(name, True) and ref[name].tobytes() == got[name].tobytes()
        numpy_us, kernel_us = [], []
        for _ in range(args.repeats):
            start = time.perf_counter()
            for reading, phase, stance, mu in readings:
                measure(reading, phase, stance, mu, max_thrust, on_path, cone, servo)
            numpy_us.append((time.perf_counter() - start) / len(readings) * 1e6)
            start = time.perf_counter()
            for reading, _, stance, mu in readings:
                compiled_measure(kernel, reading, stance, mu, max_thrust, on_path, cone, servo)
            kernel_us.append((time.perf_counter() - start) / len(readings) * 1e6)
        a, b = statistics.median(numpy_us), statistics.median(kernel_us)
        same = sum(equal.values())
        print(f"{n:>4} {a:>9.1f} {b:>10.1f} {a / b:>6.1f}  {same} of {len(equal)}"
              + ("" if same == len(equal) else
                 f" (differ: {', '.join(k for k, v in equal.items() if not v)})"), flush=True)
        report[n] = {"numpy_us": a, "kernel_us": b, "bit_equal": same == len(equal)}
    return report


if __name__ == "__main__":
    main()
