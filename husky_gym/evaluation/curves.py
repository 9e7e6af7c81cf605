"""Learning curves from a run folder's TensorBoard logs (``RUN/tb/``), one colour per run.

Every event file under ``tb/`` is read (a resumed run writes a new one), the scalars of a tag
are merged by step (the later file wins a step both hold), and each panel shows one tag over
the training steps: the evaluation return and success the callbacks log, the rollout return
and the training speed.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from husky_gym import runs
from husky_gym.evaluation.plots import policy_colours, policy_label

# (tag, panel title); a tag a run did not log is left out of its panel.
CURVES = (("eval/mean_reward", "evaluation return"),
          ("env/success_rate", "episodes ended without a failure (training)"),
          ("rollout/ep_rew_mean", "training episode return"),
          ("time/fps", "training speed (env steps/s)"))
_DPI = 110


def has_logs(run: Path) -> bool:
    """Whether ``run`` is a run folder with TensorBoard event files."""
    logs = Path(run) / runs.TENSORBOARD_DIR
    return Path(run).is_dir() and any(logs.glob("**/events.out.tfevents.*"))


def read_scalars(run: Path, tags: Sequence[str] = tuple(t for t, _ in CURVES)
                 ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{tag: (steps, values)} of the run's TensorBoard scalars, sorted by step."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted((Path(run) / runs.TENSORBOARD_DIR).glob("**/events.out.tfevents.*"),
                   key=lambda p: p.stat().st_mtime)
    if not files:
        raise ValueError(f"run {str(run)!r} has no TensorBoard logs under tb/")
    merged: dict[str, dict[int, float]] = {tag: {} for tag in tags}
    for path in files:
        acc = EventAccumulator(str(path), size_guidance={"scalars": 0})
        acc.Reload()
        present = set(acc.Tags().get("scalars", ()))
        for tag in tags:
            if tag in present:
                merged[tag].update({e.step: e.value for e in acc.Scalars(tag)})
    out = {}
    for tag, points in merged.items():
        if points:
            steps = np.array(sorted(points))
            out[tag] = (steps, np.array([points[s] for s in steps]))
    return out


def plot_learning_curves(runs: Sequence[Path | str], out_dir: Path,
                         name: str = "learning_curves.png") -> Path:
    """One panel per tag of ``CURVES``, one line per run; writes ``out_dir / name``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [str(r) for r in runs]
    colours = policy_colours(labels)
    data = {label: read_scalars(Path(label)) for label in labels}
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), squeeze=False)
    for ax, (tag, title) in zip(axes.flat, CURVES):
        drawn = False
        for label in labels:
            if tag in data[label]:
                steps, values = data[label][tag]
                ax.plot(steps, values, color=colours[label], label=policy_label(label),
                        marker="o" if len(steps) < 20 else None, markersize=3)
                drawn = True
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("training steps")
        ax.grid(alpha=0.3)
        if not drawn:
            ax.text(0.5, 0.5, f"not logged ({tag})", ha="center", va="center",
                    transform=ax.transAxes, color="grey")
    handles, names = axes[0, 0].get_legend_handles_labels()
    if not handles:
        handles, names = axes[1, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=min(len(names), 4) or 1,
               fontsize=9, frameon=False)
    fig.suptitle("learning curves (TensorBoard logs)", fontsize=11)
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / name
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path


__all__ = ["CURVES", "has_logs", "plot_learning_curves", "read_scalars"]
