"""Regenerate the docs' GIFs and evaluation figures (not run by ``make docs``: minutes of CPU).

    MUJOCO_GL=egl python docs/make_media.py             # GIFs and figures
    MUJOCO_GL=egl python docs/make_media.py --figures   # figures only

GIFs: one seeded episode per latest id, rendered by the env's tracking camera and written by
evaluate.py's video writer (``husky_gym.evaluation.video``). Figures: evaluate.py's
plotting code, the comparison from the published 100-episode table (``docs/data``), the traces
from one fresh showcase episode per policy.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np

DOCS = Path(__file__).resolve().parent
IMAGES = DOCS / "images"
# Randomisation off: the agents were trained with it, the baselines are evaluated without.
NOMINAL = {"friction_range": (1.0, 1.0), "trunk_mass_range": (1.0, 1.0),
           "thrust_gain_range": (1.0, 1.0), "beam_width_range": (1.0, 1.0)}
# file, env id, policy, seed, seconds, frame size
GIFS = (("beam_pid.gif", "HuskyNarrowPath-v1", "pid", 0, 5.0, (320, 240)),
        ("walk_pid.gif", "HuskyWalk-v1", "pid", 0, 4.0, (256, 192)),
        ("push_agent.gif", "HuskyNarrowPathPush-v2", "ppo-narrowpath-push-v2", 0, 6.0,
         (256, 192)),
        ("lab_trot.gif", "HuskyLabTrot-v0", "open-loop", 0, 5.0, (256, 192)),
        ("line_pid.gif", "HuskyLine-v0", "pid", 0, 5.0, (256, 192)),
        ("speed_pid.gif", "HuskyNarrowPathSpeed-v0", "pid", 0, 5.0, (256, 192)))
FRAME_EVERY = 8  # 12.5 frames/s of the 100 Hz envs


def gif(path: Path, env_id: str, policy_name: str, seed: int, seconds: float,
        size: tuple[int, int]) -> None:
    import gymnasium as gym
    from PIL import Image

    import husky_gym  # noqa: F401
    from husky_gym import policies
    from husky_gym.evaluation import EnvSpec, env_kwargs_for

    kwargs = env_kwargs_for(policy_name, EnvSpec(env_id, NOMINAL if "Push" in env_id else {}))
    env = gym.make(env_id, render_mode="rgb_array", width=size[0], height=size[1], **kwargs)
    policy = policies.make(policy_name, env)
    obs, info = env.reset(seed=seed)
    policy.reset(seed)
    frames = []
    for step in range(int(seconds / env.unwrapped.dt)):
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        if step % FRAME_EVERY == 0:
            frames.append(env.render())
        if terminated or truncated:
            break
    env.close()
    # One palette for every frame, no dithering: a GIF a tenth of the size of a dithered one.
    images = [Image.fromarray(np.asarray(f)) for f in frames]
    palette = images[len(images) // 2].quantize(colors=48, method=Image.Quantize.MEDIANCUT)
    quantised = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    fps = 1.0 / (env.unwrapped.dt * FRAME_EVERY)
    quantised[0].save(path, save_all=True, append_images=quantised[1:],
                      duration=round(1000 / fps), loop=0, optimize=True)
    print(f"wrote {path} ({len(frames)} frames, {path.stat().st_size // 1024} KiB)")


def comparison() -> None:
    from husky_gym.evaluation import plot_comparison, wilson_interval

    data = json.loads((DOCS / "data" / "push_v1_100_episodes.json").read_text())
    n = data["episodes"]
    rows = []
    for r in data["rows"]:
        low, high = wilson_interval(r["successes"], n)
        rows.append({**r, "env": data["env"], "episodes": n, "success_rate": r["successes"] / n,
                     "success_low": low, "success_high": high})
    with tempfile.TemporaryDirectory() as tmp:
        path = plot_comparison(rows, Path(tmp), title=f"{n} seeded pushed episodes per policy")
        shutil.copy(path, IMAGES / "agents_push_comparison.png")
    print(f"wrote {IMAGES / 'agents_push_comparison.png'}")


def traces() -> None:
    from husky_gym.evaluation import EnvSpec, record_showcase

    spec = EnvSpec("HuskyNarrowPathPush-v1", NOMINAL)
    with tempfile.TemporaryDirectory() as tmp:
        shown = record_showcase(["open-loop", "pid", "mpc", "ppo-narrowpath-push"], spec, 0,
                                Path(tmp), video=False)
        shutil.copy(shown["traces"], IMAGES / "agents_push_traces.png")
    print(f"wrote {IMAGES / 'agents_push_traces.png'}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--figures", action="store_true", help="figures only, no GIFs")
    p.add_argument("--gifs", action="store_true", help="GIFs only, no figures")
    p.add_argument("--only", nargs="+", metavar="GIF", help="only these GIFs (file names)")
    args = p.parse_args()
    IMAGES.mkdir(exist_ok=True)
    p_only = args.only
    if not args.figures:
        for name, *rest in GIFS:
            if p_only is None or name in p_only:
                gif(IMAGES / name, *rest)
    if not args.gifs:
        comparison()
        traces()


if __name__ == "__main__":
    main()
