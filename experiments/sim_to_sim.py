"""Sim-to-sim: the roll response of the HROM and of MuJoCo to the same thrust step while standing.
Feeds docs/results/tuning.md#the-reduced-order-model-against-mujoco.

    python experiments/sim_to_sim.py [--step 1.0] [--bias 5.0] [--duration 0.3] [--window 0.3]
                                    [--hrom-dt 1e-4] [--out results/sim_to_sim.png] [--diagnose]

Both models stand on flat ground with a bias thrust on all four EDFs (default 5 N each):

- MuJoCo: the standing keyframe with the servos holding the stance targets, the lagged thrust
  set to the bias (as if spooled up), then ``--settle`` s (default 0.5) to settle.
- HROM: its standing equilibrium with MuJoCo's settled feet (``feet_from_world`` of MuJoCo's
  foot positions, in the state ``from_observation`` gives), raised by the bias' share of the
  spring compression, then 0.1 s at the bias to let the unbalanced pitch lever settle.

At t = 0 the left EDFs (FL, BL) step by ``--step`` N each. MuJoCo lags the command by its own
actuator dynamics (first-order, tau = ThrusterParams.time_constant_s, ``filterexact``); the HROM
gets the same lag applied here, integrated exactly and held over each RK4 step at its mean. The
HROM step is 1e-4 s (the lab's): its regularised friction needs dt below ~eps m / (mu_s F_n),
about 3e-4 s at these loads, and 2e-4 s already lets a left-right asymmetry grow while settling.

Printed: roll and roll rate of both at 0.05 s intervals, the smallest foot load of each, and the
agreement: max |roll_hrom - roll_mujoco| / max |roll_mujoco| over the window, the same for the
roll rate, and roll_hrom / roll_mujoco at the end of the window. A PNG of both curves goes to
``--out``. ``--diagnose`` reruns MuJoCo with 10x stiffer servos and/or a 5x faster contact
(solref time constant 0.004 s instead of MuJoCo's 0.02 s) to show where MuJoCo's extra roll
compliance sits; the HROM is never retuned.

Roll is the Z-Y-X Euler roll of the trunk in both (``quat_to_rpy`` / ``euler_from_rotation``),
the roll rate the body-frame x angular velocity.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass

import numpy as np

from husky_gym.dynamics.hrom import HROM, euler_from_rotation, unpack
from husky_gym.robot.model import build_model
from husky_gym.robot.params import RobotParams
from husky_gym.sim import HuskySim

LEFT = np.array([0.0, 1.0, 0.0, 1.0])  # FL and BL, in the EDF order FR FL BR BL
HROM_SETTLE_S = 0.1


@dataclass
class Response:
    """Samples at t = 0, dt, 2 dt, ... (dt = MuJoCo's timestep) after the step."""

    t: np.ndarray  # s
    roll: np.ndarray  # rad
    roll_rate: np.ndarray  # rad/s, body x
    min_foot_load_n: float  # smallest normal force on any foot over the run


@dataclass
class Standing:
    """MuJoCo's settled stance, handed to the HROM."""

    trunk_position_m: np.ndarray
    quat: np.ndarray
    linvel_world_mps: np.ndarray
    angvel_body_radps: np.ndarray
    feet_world_m: np.ndarray


def mujoco_response(robot: RobotParams, bias_n: float, step_n: float, duration_s: float,
                    settle_s: float = 0.5, servo_scale: float = 1.0,
                    contact_timeconst_s: float | None = None) -> tuple[Response, Standing]:
    """Stand, settle at the bias, step the left EDFs; record roll every MuJoCo step."""
    model = build_model(robot, "flat")
    sim = HuskySim(model)
    if servo_scale != 1.0:
        sim.set_servo_gain_scale(servo_scale)
    if contact_timeconst_s is not None:
        model.geom_solref[:, 0] = contact_timeconst_s
    sim.reset()
    bias = np.full(4, bias_n)
    sim.set_thrust(bias)
    sim.set_thrust_state(bias)
    sim.step(int(round(settle_s / sim.timestep)))
    standing = Standing(sim.trunk_position(), sim.trunk_quat(), sim.trunk_linvel_world(),
                        sim.trunk_angvel_body(), sim.foot_positions_world())
    sim.set_thrust(bias + step_n * LEFT)
    n = int(round(duration_s / sim.timestep))
    t, roll, rate = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)
    roll[0], rate[0] = sim.trunk_rpy()[0], sim.trunk_angvel_body()[0]
    min_load = float(sim.foot_contact_forces()[0].min())
    for k in range(1, n + 1):
        sim.step()
        t[k] = k * sim.timestep
        roll[k], rate[k] = sim.trunk_rpy()[0], sim.trunk_angvel_body()[0]
        min_load = min(min_load, float(sim.foot_contact_forces()[0].min()))
    return Response(t, roll, rate, min_load), standing


def hrom_response(robot: RobotParams, standing: Standing, bias_n: float, step_n: float,
                  duration_s: float, sample_dt_s: float, dt_s: float = 1e-4) -> Response:
    """The HROM at its standing equilibrium on MuJoCo's feet, same bias, same lagged step."""
    hrom = HROM(robot)
    x_obs, feet = hrom.from_observation(standing.trunk_position_m, standing.quat,
                                        standing.linvel_world_mps, standing.angvel_body_radps,
                                        standing.feet_world_m)
    x = hrom.equilibrium_state(feet)
    # equilibrium_state carries the full weight on the springs; the bias thrust takes its share.
    x[2] += 4.0 * bias_n / (4.0 * hrom.ground.stiffness_n_per_m)
    x[0:2] = x_obs[0:2]
    bias = np.full(4, bias_n)
    for _ in range(int(round(HROM_SETTLE_S / dt_s))):
        x = hrom.step(x, bias, feet, dt_s)
    tau = robot.thruster.time_constant_s
    decay = math.exp(-dt_s / tau)
    hold = tau / dt_s * (1.0 - decay)  # mean of the lag's transient over one step
    command = bias + step_n * LEFT
    u = bias.copy()
    per_sample = int(round(sample_dt_s / dt_s))
    n = int(round(duration_s / sample_dt_s))
    t, roll, rate = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)
    s = unpack(x)
    roll[0], rate[0] = euler_from_rotation(s.r)[0], s.w[0]
    min_load = float(hrom.ground_forces(x, feet)[:, 2].min())
    for k in range(1, n + 1):
        for _ in range(per_sample):
            x = hrom.step(x, command + (u - command) * hold, feet, dt_s)
            u = command + (u - command) * decay
        s = unpack(x)
        t[k] = k * sample_dt_s
        roll[k], rate[k] = euler_from_rotation(s.r)[0], s.w[0]
        min_load = min(min_load, float(hrom.ground_forces(x, feet)[:, 2].min()))
    return Response(t, roll, rate, min_load)


def agreement(hrom: Response, mj: Response, window_s: float) -> dict[str, float]:
    """Relative errors of the HROM against MuJoCo over t <= window_s."""
    w = mj.t <= window_s + 1e-9
    end = int(np.flatnonzero(w)[-1])
    return {
        "roll_error": float(np.abs(hrom.roll[w] - mj.roll[w]).max() / np.abs(mj.roll[w]).max()),
        "rate_error": float(np.abs(hrom.roll_rate[w] - mj.roll_rate[w]).max()
                            / np.abs(mj.roll_rate[w]).max()),
        "end_ratio": float(hrom.roll[end] / mj.roll[end]),
        "end_s": float(mj.t[end]),
    }


def run(step_n: float = 1.0, bias_n: float = 5.0, duration_s: float = 0.3,
        hrom_dt_s: float = 1e-4, settle_s: float = 0.5,
        robot: RobotParams | None = None) -> tuple[Response, Response]:
    """(HROM, MuJoCo) responses to the same lagged left-EDF step, sampled at MuJoCo's step."""
    robot = RobotParams() if robot is None else robot
    mj, standing = mujoco_response(robot, bias_n, step_n, duration_s, settle_s)
    sample_dt = float(mj.t[1] - mj.t[0])
    return hrom_response(robot, standing, bias_n, step_n, duration_s, sample_dt, hrom_dt_s), mj


def table(hrom: Response, mj: Response, every_s: float = 0.05) -> str:
    rows = [" t [s]   roll MuJoCo  roll HROM [deg]   rate MuJoCo  rate HROM [deg/s]"]
    dt = mj.t[1] - mj.t[0]
    stride = int(round(every_s / dt))
    for k in range(0, len(mj.t), stride):
        rows.append(f" {mj.t[k]:5.2f}   {math.degrees(mj.roll[k]):11.4f}  "
                    f"{math.degrees(hrom.roll[k]):9.4f}         "
                    f"{math.degrees(mj.roll_rate[k]):11.4f}  "
                    f"{math.degrees(hrom.roll_rate[k]):9.4f}")
    return "\n".join(rows)


def plot(hrom: Response, mj: Response, path: str, title: str,
         extra: list[tuple[str, Response]] = ()) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_roll, ax_rate) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for label, r, style in [("MuJoCo", mj, "-"), ("HROM", hrom, "--")] + [
            (label, r, ":") for label, r in extra]:
        ax_roll.plot(r.t, np.degrees(r.roll), style, label=label)
        ax_rate.plot(r.t, np.degrees(r.roll_rate), style, label=label)
    ax_roll.set_ylabel("roll [deg]")
    ax_rate.set_ylabel("roll rate [deg/s]")
    ax_rate.set_xlabel("time after the step [s]")
    ax_roll.set_title(title, fontsize=10)
    for ax in (ax_roll, ax_rate):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    folder = os.path.dirname(path)
    if folder:
        os.makedirs(folder, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--step", type=float, default=1.0,
                        help="thrust step on each left EDF, N (default 1.0: all feet stay loaded)")
    parser.add_argument("--bias", type=float, default=5.0, help="bias thrust per EDF, N")
    parser.add_argument("--duration", type=float, default=0.3, help="run length, s")
    parser.add_argument("--window", type=float, default=0.3, help="agreement window, s")
    parser.add_argument("--settle", type=float, default=0.5, help="MuJoCo settle time, s")
    parser.add_argument("--hrom-dt", type=float, default=1e-4, help="HROM RK4 step, s")
    parser.add_argument("--out", default="results/sim_to_sim.png", help="PNG of the curves")
    parser.add_argument("--diagnose", action="store_true",
                        help="also run MuJoCo with stiffer servos and/or a stiffer contact")
    args = parser.parse_args(argv)
    robot = RobotParams()
    hrom, mj = run(args.step, args.bias, args.duration, args.hrom_dt, args.settle, robot)
    m = agreement(hrom, mj, min(args.window, args.duration))
    print(f"left EDFs +{args.step:g} N each over {args.bias:g} N on all four, lag "
          f"{robot.thruster.time_constant_s * 1e3:g} ms; HROM dt {args.hrom_dt:g} s")
    print(table(hrom, mj))
    print(f"smallest foot load: MuJoCo {mj.min_foot_load_n:.2f} N, HROM "
          f"{hrom.min_foot_load_n:.2f} N")
    print(f"over {m['end_s']:.2f} s: max|roll_hrom - roll_mujoco| / max|roll_mujoco| = "
          f"{m['roll_error']:.1%}; same for the roll rate = {m['rate_error']:.1%}; "
          f"roll_hrom / roll_mujoco at {m['end_s']:.2f} s = {m['end_ratio']:.3f}")
    extra = []
    if args.diagnose:
        print("MuJoCo variants (HROM unchanged), roll [deg] at the table's times:")
        for label, kw in (("servo kp, kv x10", dict(servo_scale=10.0)),
                          ("contact timeconst 0.004 s", dict(contact_timeconst_s=0.004)),
                          ("both", dict(servo_scale=10.0, contact_timeconst_s=0.004))):
            variant, _ = mujoco_response(robot, args.bias, args.step, args.duration,
                                         args.settle, **kw)
            mv = agreement(hrom, variant, min(args.window, args.duration))
            stride = int(round(0.05 / (variant.t[1] - variant.t[0])))
            rolls = " ".join(f"{math.degrees(v):7.4f}" for v in variant.roll[::stride])
            print(f"  {label:26s} {rolls}   HROM error vs it {mv['roll_error']:.1%}")
            extra.append((f"MuJoCo, {label}", variant))
    title = (f"left EDFs +{args.step:g} N over {args.bias:g} N bias: roll error "
             f"{m['roll_error']:.1%}, end ratio {m['end_ratio']:.2f}")
    plot(hrom, mj, args.out, title, extra)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
