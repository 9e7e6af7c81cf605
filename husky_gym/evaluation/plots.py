"""Figures of an evaluation: metric bars per env and policy, and time series of one episode.

Every figure colours a policy the same way (``policy_colours``): the baselines and the shipped
agents have fixed colours, other agents (run folders, model zips) take the next free colour
of a palette in the order they were given. Env labels on an axis are the ids alone; their
kwargs go into a caption below the figure.
"""

from __future__ import annotations

import re
import textwrap
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from husky_gym.evaluation.runner import Trace

# Fixed colours (matplotlib's tab10 and tab20 tones): controllers blue/orange, agents green.
POLICY_COLOURS: dict[str, str] = {
    "open-loop": "#7f7f7f",
    "pid": "#1f77b4",
    "pid+erg": "#aec7e8",
    "mpc": "#ff7f0e",
    "mpc+erg": "#ffbb78",
    "stabilize": "#8c564b",
    "ppo-narrowpath-push": "#2ca02c",
    "ppo-narrowpath-push-v2": "#98df8a",
    "sac-narrowpath-push": "#9467bd",
}
# For any other policy, in the order the policies were given.
AGENT_PALETTE = ("#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22",
                 "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2", "#9edae5", "#dbdb8d")
# Policies whose episode ended by falling: left out of a trace panel's autoscale.
_FELL = ("roll_limit", "trunk_low", "trunk_contact", "physics_diverged")
_COMPARED = (("success_rate", "success, % (95 % CI)", 100.0),
             ("distance_m", "distance (m)", 1.0),
             ("rms_roll_deg", "RMS roll (deg)", 1.0),
             ("cone_violation_rate", "cone-violation rate", 1.0),
             ("thrust_energy_j", "EDF energy (J)", 1.0))
_DPI = 110


def policy_colours(names: Iterable[str]) -> dict[str, str]:
    """The colour of each policy name: fixed for baselines and shipped agents, the palette's
    next free colour for any other (cycling when it runs out)."""
    out: dict[str, str] = {}
    free = [c for c in AGENT_PALETTE if c not in POLICY_COLOURS.values()]
    k = 0
    for name in dict.fromkeys(names):
        if name in POLICY_COLOURS:
            out[name] = POLICY_COLOURS[name]
        else:
            out[name] = free[k % len(free)]
            k += 1
    return out


def policy_label(name: str) -> str:
    """A short label: a baseline's or shipped agent's name as it is, a run folder as its last
    two parts (``ppo/HuskyWalk-v1_1``), a model zip as ``<folder>/<file>``."""
    path = Path(name)
    if len(path.parts) <= 1:
        return name
    return "/".join(path.parts[-2:])


def split_env_label(label: str) -> tuple[str, str]:
    """``EnvSpec.label`` (``id[k=v,...]``) split into the id and its kwargs text."""
    env_id, sep, rest = label.partition("[")
    return env_id, (rest[:-1] if sep and rest.endswith("]") else rest)


def env_labels(labels: Sequence[str]) -> tuple[dict[str, str], str]:
    """Short axis labels of env specs and a caption with their kwargs.

    The label is the env id; specs sharing an id get letters, ``HuskyWalk-v1 (a)``. The
    caption lists each spec's kwargs (once when every spec has the same).
    """
    unique = list(dict.fromkeys(labels))
    parts = [split_env_label(label) for label in unique]
    ids = [env_id for env_id, _ in parts]
    short, notes = {}, []
    for i, (label, (env_id, kwargs)) in enumerate(zip(unique, parts)):
        short[label] = env_id if ids.count(env_id) == 1 else f"{env_id} ({chr(97 + i)})"
        if kwargs:
            notes.append((short[label], _kwargs_text(kwargs)))
    if not notes:
        return short, ""
    if len(notes) == len(parts) > 1 and len({k for _, k in notes}) == 1:
        return short, f"env kwargs of every env: {notes[0][1]}"
    return short, "env kwargs: " + "; ".join(f"{name}: {kwargs}" for name, kwargs in notes)


def _kwargs_text(kwargs: str) -> str:
    """``a=(1.0, 1.0),b=2`` as ``a=(1.0, 1.0), b=2``, each value kept on one line."""
    items = re.split(r",(?=\w+=)", kwargs)
    return ", ".join(item.replace(" ", "\u00a0") for item in items)


def _value_text(value: float) -> str:
    if not np.isfinite(value):
        return ""
    return f"{value:.0f}" if abs(value) >= 100 else f"{value:.3g}"


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _caption(fig: Any, text: str, width_in: float, y: float) -> None:
    if text:
        chars = max(40, int(width_in * 13))  # about 13 characters per inch at 8 pt
        fig.text(0.5, y, textwrap.fill(text, chars), ha="center", va="top", fontsize=8,
                 color="0.25")


def plot_comparison(rows: list[dict[str, Any]], out_dir: Path,
                    title: str | None = None) -> Path:
    """``comparison.png`` in ``out_dir`` (``comparison_figure``)."""
    plt = _pyplot()
    fig = comparison_figure(rows, title)
    path = Path(out_dir) / "comparison.png"
    fig.savefig(path, dpi=_DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def comparison_figure(rows: list[dict[str, Any]], title: str | None = None) -> Any:
    """One panel per metric, bars grouped by env, one colour per policy, success with its
    95 % Wilson interval as error bars; ``rows`` as ``summarise`` gives them."""
    plt = _pyplot()
    envs = list(dict.fromkeys(r["env"] for r in rows))
    names = list(dict.fromkeys(r["policy"] for r in rows))
    colours = policy_colours(names)
    short, caption = env_labels(envs)
    by_key = {(r["env"], r["policy"]): r for r in rows}
    width = 0.8 / len(names)
    x = np.arange(len(envs))
    fig, axes = plt.subplots(2, 3, figsize=(11.0, 6.4))
    flat = axes.ravel()
    for ax, (metric, heading, scale) in zip(flat, _COMPARED):
        for j, name in enumerate(names):
            cells = [(i, by_key[(env, name)]) for i, env in enumerate(envs)
                     if (env, name) in by_key]
            xs = np.array([x[i] for i, _ in cells]) + (j - (len(names) - 1) / 2) * width
            values = np.array([r[metric] for _, r in cells], dtype=float) * scale
            yerr = None
            if metric == "success_rate":
                low = np.array([r["success_low"] for _, r in cells]) * scale
                high = np.array([r["success_high"] for _, r in cells]) * scale
                yerr = np.maximum(np.vstack([values - low, high - values]), 0.0)
            ax.bar(xs, values, width, color=colours[name], yerr=yerr, capsize=3,
                   error_kw={"elinewidth": 1, "ecolor": "0.2"}, label=policy_label(name))
            if len(envs) * len(names) <= 12:
                tops = values if yerr is None else values + yerr[1]
                for xi, top, v in zip(xs, tops, values):
                    ax.annotate(_value_text(v), (xi, top), xytext=(0, 2),
                                textcoords="offset points", ha="center", va="bottom",
                                fontsize=7)
        ax.set_title(heading, fontsize=10)
        ax.set_xticks(x)
        ax.set_xticklabels([short[e] for e in envs], fontsize=8)
        ax.tick_params(axis="y", labelsize=8)
        ax.grid(axis="y", alpha=0.3)
        ax.set_axisbelow(True)
        ax.margins(y=0.12)
        if metric == "success_rate":
            ax.set_ylim(0, 112)
    legend_ax = flat[len(_COMPARED)]
    legend_ax.axis("off")
    handles, labels = flat[0].get_legend_handles_labels()
    legend_ax.legend(handles, labels, loc="center", fontsize=9, title="policy",
                     title_fontsize=9, frameon=False)
    n = max((r["episodes"] for r in rows), default=0)
    fig.suptitle(title or f"{n} seeded episodes per policy and env", fontsize=11)
    fig.tight_layout()
    if _ticks_overlap(fig, flat[:len(_COMPARED)]):  # too many or too long env labels
        for ax in flat[:len(_COMPARED)]:
            ax.tick_params(axis="x", labelrotation=90)
        fig.tight_layout()
    _caption(fig, caption, 11.0, 0.0)
    return fig


def _ticks_overlap(fig: Any, axes: Sequence[Any]) -> bool:
    """Whether neighbouring x tick labels of any of ``axes`` overlap as drawn."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in axes:
        boxes = sorted((t.get_window_extent(renderer) for t in ax.get_xticklabels()
                        if t.get_text()), key=lambda b: b.x0)
        if any(a.overlaps(b) for a, b in zip(boxes, boxes[1:])):
            return True
    return False


def plot_traces(traces: dict[str, Trace], out_dir: Path, title: str,
                notes: dict[str, str] | None = None, caption: str = "",
                failures: dict[str, str | None] | None = None) -> Path:
    """``traces.png`` in ``out_dir`` (``traces_figure``)."""
    plt = _pyplot()
    fig = traces_figure(traces, title, notes, caption, failures)
    path = Path(out_dir) / "traces.png"
    fig.savefig(path, dpi=_DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def traces_figure(traces: dict[str, Trace], title: str, notes: dict[str, str] | None = None,
                  caption: str = "", failures: dict[str, str | None] | None = None) -> Any:
    """Roll, lateral position, total thrust and total foot normal force against time, one
    line per policy. ``notes`` adds text to a policy's legend entry (how its episode ended);
    the panels are scaled to the policies that did not fall (``failures``), so a fall does
    not flatten the others' lines."""
    plt = _pyplot()
    colours = policy_colours(traces)
    notes, failures = notes or {}, failures or {}
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(8.0, 8.0))
    series = (("roll (deg)", lambda tr: np.asarray(tr.roll_deg)),
              ("lateral position y (m)", lambda tr: np.asarray(tr.y_m)),
              ("total thrust (N)", lambda tr: np.sum(tr.thrust_n, axis=1)),
              ("total foot normal force (N)", lambda tr: np.sum(tr.normal_n, axis=1)))
    standing = [n for n in traces if failures.get(n) not in _FELL] or list(traces)
    for ax, (label, values) in zip(axes, series):
        for name, tr in traces.items():
            if not tr.t:
                continue
            legend = policy_label(name) + (f" ({notes[name]})" if name in notes else "")
            ax.plot(tr.t, values(tr), color=colours[name], linewidth=1, label=legend)
        shown = [values(traces[n]) for n in standing if traces[n].t]
        if shown and len(standing) < len(traces):
            low = min(float(v.min()) for v in shown)
            high = max(float(v.max()) for v in shown)
            pad = 0.1 * (high - low) or 1.0
            ax.set_ylim(low - pad, high + pad)
        ax.set_ylabel(label, fontsize=8)
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)", fontsize=9)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(len(labels), 3), fontsize=8,
               frameon=False, bbox_to_anchor=(0.5, 0.965))
    fig.suptitle(title, fontsize=11, y=0.995)
    rows = -(-len(labels) // 3)
    fig.tight_layout(rect=(0, 0, 1, 0.95 - 0.025 * max(rows - 1, 0)))
    if len(standing) < len(traces):
        caption = (caption + "; " if caption else "") + \
            "panels are scaled to the policies that did not fall"
    _caption(fig, caption, 8.0, 0.0)
    return fig
