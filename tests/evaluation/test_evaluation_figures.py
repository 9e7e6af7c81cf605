"""evaluate.py's figures: one colour per policy in every figure, success with its Wilson
interval as error bars, short env labels with the kwargs in a caption, nothing cut off."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.colors import to_hex

from husky_gym.evaluation import (
    POLICY_COLOURS,
    Trace,
    comparison_figure,
    env_labels,
    plot_comparison,
    plot_traces,
    policy_colours,
    policy_label,
    traces_figure,
    wilson_interval,
)

matplotlib.use("Agg")
SPEC = ("HuskyNarrowPathPush-v2[beam_width_range=(1.0, 1.0),friction_range=(1.0, 1.0)]")
AGENT = "results/demo_runs/ppo/HuskyNarrowPathPush-v2_1"


def _rows(envs=("HuskyNarrowPath-v1", SPEC),
          policies=("open-loop", "pid", "mpc", AGENT)) -> list[dict]:
    rows = []
    for e, env in enumerate(envs):
        for p, policy in enumerate(policies):
            wins = 5 * p + e
            low, high = wilson_interval(wins, 20)
            rows.append({"env": env, "policy": policy, "episodes": 20,
                         "success_rate": wins / 20, "success_low": low, "success_high": high,
                         "distance_m": 1.0 + p, "rms_roll_deg": 1.0 / (p + 1),
                         "cone_violation_rate": 0.1 * p, "thrust_energy_j": 1000.0 * p})
    return rows


def _bar_colours(ax) -> dict[str, str]:
    return {c.get_label(): to_hex(c.patches[0].get_facecolor())
            for c in ax.containers if hasattr(c, "patches") and c.patches}


def test_colours_are_fixed_for_baselines_and_shipped_agents_in_any_order() -> None:
    a = policy_colours(["mpc", "pid", "ppo-narrowpath-push", "runs/x"])
    b = policy_colours(["runs/x", "ppo-narrowpath-push", "pid", "mpc"])
    assert a == b
    for name in ("open-loop", "pid", "mpc", "mpc+erg", "ppo-narrowpath-push"):
        assert policy_colours([name])[name] == POLICY_COLOURS[name]
    others = policy_colours(["runs/a", "runs/b", "pid"])
    assert len(set(others.values())) == 3
    assert not set(others.values()) - {others["pid"]} & set(POLICY_COLOURS.values())


def test_the_same_policy_has_the_same_colour_in_both_figures() -> None:
    rows = _rows()
    fig = comparison_figure(rows)
    trace = Trace(t=[0.01, 0.02], roll_deg=[0.0, 0.1], y_m=[0.0, 0.0], x_m=[0.0, 0.01],
                  thrust_n=[[5.0] * 4] * 2, normal_n=[[10.0] * 4] * 2)
    traces = {name: trace for name in ("mpc", AGENT, "pid")}  # another order on purpose
    tfig = traces_figure(traces, "HuskyNarrowPath-v1, seed 0")
    expected = policy_colours([r["policy"] for r in rows])
    for ax in fig.axes[:5]:
        assert _bar_colours(ax) == {policy_label(p): expected[p] for p in expected}
    lines = {line.get_label(): to_hex(line.get_color()) for line in tfig.axes[0].lines}
    assert lines == {policy_label(p): expected[p] for p in traces}


def test_success_has_wilson_error_bars_and_short_env_labels() -> None:
    fig = comparison_figure(_rows())
    success = fig.axes[0]
    assert "95 %" in success.get_title()
    bars = [c for c in success.containers if hasattr(c, "errorbar") and c.errorbar]
    assert len(bars) == 4  # one per policy, each with an error bar per env
    low, high = wilson_interval(0, 20)
    segments = bars[0].errorbar.lines[2][0].get_segments()
    assert np.isclose(segments[0][0][1], 100 * low) and np.isclose(segments[0][1][1], 100 * high)
    ticks = [t.get_text() for t in success.get_xticklabels()]
    assert ticks == ["HuskyNarrowPath-v1", "HuskyNarrowPathPush-v2"]
    texts = " ".join(t.get_text() for t in fig.texts)
    assert "friction_range=(1.0,\u00a01.0)" in texts  # the kwargs in the caption


def test_env_labels_tell_apart_specs_of_one_id() -> None:
    short, caption = env_labels(["HuskyWalk-v1[friction_range=(0.5, 0.5)]",
                                 "HuskyWalk-v1[friction_range=(1.0, 1.0)]"])
    assert sorted(short.values()) == ["HuskyWalk-v1 (a)", "HuskyWalk-v1 (b)"]
    assert "(a): friction_range" in caption and "(b): friction_range" in caption
    assert env_labels(["HuskyWalk-v1"]) == ({"HuskyWalk-v1": "HuskyWalk-v1"}, "")


@pytest.mark.parametrize("n_envs", [1, 3, 5])
def test_titles_fit_and_env_labels_do_not_overlap(tmp_path: Path, n_envs: int) -> None:
    import matplotlib.pyplot as plt

    envs = ["HuskyNarrowPath-v1", SPEC, "HuskyLabTrot-v0", "HuskyWalk-v1",
            "HuskyNarrowPathPush-v0"][:n_envs]
    fig = comparison_figure(_rows(envs=envs))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes[:5]:
        panel = ax.get_window_extent(renderer)
        assert ax.title.get_window_extent(renderer).width <= panel.width, ax.get_title()
        ticks = sorted((t.get_window_extent(renderer) for t in ax.get_xticklabels()),
                       key=lambda b: b.x0)
        for left, right in zip(ticks, ticks[1:]):
            assert not left.overlaps(right), [t.get_text() for t in ax.get_xticklabels()]
    plt.close(fig)
    assert plot_comparison(_rows(envs=envs), tmp_path).is_file()


def test_plot_traces_writes_the_png(tmp_path: Path) -> None:
    trace = Trace(t=[0.01, 0.02], roll_deg=[0.0, 40.0], y_m=[0.0, 0.1], x_m=[0.0, 0.01],
                  thrust_n=[[5.0] * 4] * 2, normal_n=[[10.0] * 4] * 2)
    path = plot_traces({"open-loop": trace, "pid": trace}, tmp_path, "t",
                       notes={"open-loop": "roll_limit at 0.0 s"},
                       failures={"open-loop": "roll_limit", "pid": None})
    assert path.name == "traces.png" and path.stat().st_size > 0
