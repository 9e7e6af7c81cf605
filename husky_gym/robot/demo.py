"""Stand the robot on both scenes for a few seconds; write a frame and a height/roll plot.

    python -m husky_gym.robot.demo --out results [--seconds 3]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from husky_gym.robot.model import build_model
from husky_gym.robot.params import SCENES
from husky_gym.sim import HuskySim
from husky_gym.sim.render import FrameRenderer


def stand(scene: str, seconds: float) -> tuple[HuskySim, np.ndarray]:
    """Simulate standing from the keyframe; rows of (t, trunk height, roll)."""
    sim = HuskySim(build_model(scene=scene))
    sim.reset()
    steps = int(round(seconds / sim.timestep))
    rows = np.empty((steps, 3))
    for k in range(steps):
        sim.step()
        rows[k] = sim.time, sim.trunk_position()[2], sim.trunk_rpy()[0]
    return sim, rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m husky_gym.robot.demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("results"))
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    import imageio.v3 as iio
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_h, ax_r) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    for scene in SCENES:
        sim, rows = stand(scene, args.seconds)
        drift = rows[-1, 1] - rows[0, 1]
        ax_h.plot(rows[:, 0], rows[:, 1] - rows[0, 1], label=scene)
        ax_r.plot(rows[:, 0], np.degrees(rows[:, 2]), label=scene)
        renderer = FrameRenderer(sim.model)
        frame_path = args.out / f"stand_{scene}.png"
        iio.imwrite(frame_path, renderer.rgb(sim.data))
        renderer.close()
        print(json.dumps({"scene": scene, "seconds": args.seconds,
                          "height_drift_m": round(float(drift), 5),
                          "max_abs_roll_deg": round(float(np.degrees(np.abs(rows[:, 2]).max())), 5),
                          "self_contacts": sim.self_contact_count(), "frame": str(frame_path)}))
    ax_h.set_ylabel("trunk height change (m)")
    ax_r.set_ylabel("roll (deg)")
    ax_r.set_xlabel("time (s)")
    ax_h.legend()
    fig.suptitle("Husky Carbon standing from the keyframe")
    fig.tight_layout()
    fig.savefig(args.out / "stand.png", dpi=100)
    print(f"wrote {args.out / 'stand.png'}")


if __name__ == "__main__":
    main()
