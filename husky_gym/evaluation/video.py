"""Showcase episodes: one seeded episode per policy, its time series and optionally a video.

Videos are MP4 (H.264 through imageio-ffmpeg) by default, GIF on request (``fmt="gif"``: what
the docs show) or when no MP4 writer is available.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from husky_gym.evaluation.plots import env_labels, plot_traces
from husky_gym.evaluation.runner import EnvSpec, Trace, env_kwargs_for, run_episode

FRAME_EVERY = 4  # a frame every 4 control steps: 25 frames/s of a 100 Hz env
VIDEO_FORMATS = ("mp4", "gif")


def record_showcase(policy_names: list[str], spec: EnvSpec, seed: int, out_dir: Path,
                    video: bool, width: int = 480, height: int = 352,
                    video_format: str = "mp4",
                    log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """One episode per policy: ``traces.png`` of all of them, and with ``video`` one video per
    policy. Returns ``{"traces": path, "videos": [paths]}``."""
    import gymnasium as gym

    import husky_gym  # noqa: F401
    from husky_gym import policies
    from husky_gym.policies.agent import EnvMismatchWarning

    traces: dict[str, Trace] = {}
    notes: dict[str, str] = {}
    failures: dict[str, str | None] = {}
    videos: list[Path] = []
    for name in policy_names:
        kwargs = env_kwargs_for(name, spec)
        if video:
            kwargs.update(render_mode="rgb_array", width=width, height=height)
        env = gym.make(spec.env_id, **kwargs)
        frames: list | None = [] if video else None
        with warnings.catch_warnings():  # the evaluation before showed them
            warnings.simplefilter("ignore", EnvMismatchWarning)
            policy = policies.make(name, env)
        episode, trace = run_episode(env, policy, seed, trace=True, frames=frames,
                                     frame_every=FRAME_EVERY)
        traces[name] = trace
        failures[name] = episode.failure
        if episode.failure:
            notes[name] = f"{episode.failure} at {trace.t[-1]:.1f} s"
        if frames:
            fps = env.unwrapped.metadata["render_fps"] // FRAME_EVERY
            videos.append(write_video(frames, out_dir, name, fps=fps, fmt=video_format))
        env.close()
        if log is not None:
            log(f"showcase: {name} on {spec.env_id}, seed {seed}: {episode.steps} steps"
                + (f", video {videos[-1]}" if frames else ""))
    _, caption = env_labels([spec.label])
    plot = plot_traces(traces, out_dir, f"{spec.env_id}, seed {seed}", notes=notes,
                       caption=caption, failures=failures)
    return {"traces": plot, "videos": videos}


def write_video(frames: list, out_dir: Path, name: str, fps: int, fmt: str = "mp4") -> Path:
    """``<name>.mp4`` (H.264) or ``<name>.gif`` of RGB frames in ``out_dir``. An MP4 that
    cannot be written (no ffmpeg) falls back to a GIF, with a warning."""
    import imageio.v3 as iio

    if fmt not in VIDEO_FORMATS:
        raise ValueError(f"video format must be one of {VIDEO_FORMATS}, got {fmt!r}")
    stem = (Path(name).name or name).replace("/", "_")
    stack = np.stack(frames)
    if fmt == "mp4":
        path = Path(out_dir) / f"{stem}.mp4"
        try:
            iio.imwrite(path, stack, fps=fps, codec="libx264")
            return path
        except Exception as err:  # no ffmpeg plugin: a GIF needs only pillow
            warnings.warn(f"could not write {path} ({err}); writing a GIF instead "
                          "(pip install imageio-ffmpeg for MP4)", stacklevel=2)
            path.unlink(missing_ok=True)
    path = Path(out_dir) / f"{stem}.gif"
    iio.imwrite(path, stack, duration=1000 / fps, loop=0)
    return path
