"""Evaluation: policies side by side on identical seeded episodes, with tables, plots and video.

One module per job: ``runner`` (episodes, one at a time or as vector envs, over worker
processes), ``stats`` (summary rows, Wilson intervals), ``report`` (markdown, CSV, JSON),
``plots`` (figures, one colour per policy), ``curves`` (learning curves from a run's
TensorBoard logs), ``video`` (showcase episodes, MP4 or GIF), ``grid`` (the robustness grid),
``cli`` (evaluate.py's command line) and ``walk`` (a baseline's walk with its figures,
``husky-walk``). The functions of the first six are importable from here.
"""

from husky_gym.evaluation.plots import (
    POLICY_COLOURS,
    comparison_figure,
    env_labels,
    plot_comparison,
    plot_traces,
    policy_colours,
    policy_label,
    traces_figure,
)
from husky_gym.evaluation.report import markdown_table, write_report
from husky_gym.evaluation.runner import (
    BATCH_SIZE,
    METRICS,
    EnvSpec,
    Episode,
    Trace,
    batchable,
    env_kwargs_for,
    evaluate,
    format_seconds,
    run_batch,
    run_episode,
)
from husky_gym.evaluation.stats import summarise, wilson_interval
from husky_gym.evaluation.video import VIDEO_FORMATS, record_showcase, write_video

__all__ = ["BATCH_SIZE", "METRICS", "POLICY_COLOURS", "VIDEO_FORMATS", "EnvSpec", "Episode",
           "Trace", "batchable", "comparison_figure", "env_kwargs_for", "env_labels",
           "evaluate", "format_seconds", "markdown_table", "plot_comparison",
           "plot_traces", "policy_colours", "policy_label", "record_showcase",
           "run_batch", "run_episode", "summarise", "traces_figure", "wilson_interval",
           "write_report", "write_video"]
