"""The command line of evaluate.py: policies side by side on identical seeded episodes."""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from husky_gym.envs.kwargs import parse_env_kwargs
from husky_gym.evaluation import (
    VIDEO_FORMATS,
    EnvSpec,
    env_kwargs_for,
    evaluate,
    markdown_table,
    plot_comparison,
    record_showcase,
    summarise,
    write_report,
)
from husky_gym.evaluation.curves import has_logs, plot_learning_curves
from husky_gym.evaluation.grid import ENV_ID as GRID_ENV_ID
from husky_gym.evaluation.grid import GRID, run_grid

# The defaults of a comparison, and those of --grid (its env is the grid's own).
DEFAULTS: dict[str, Any] = {"policies": ["open-loop", "pid"], "envs": ["HuskyNarrowPath-v1"],
                            "episodes": 20, "out": Path("results/eval")}
GRID_DEFAULTS: dict[str, Any] = {"policies": ["pid", "mpc"], "episodes": 50,
                                 "out": Path("results/robustness_grid")}


def _integer(low: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``low``; argparse names the flag in its error."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text}")
        return value

    return parse


def _policy_name(text: str) -> str:
    from husky_gym.policies import check_name

    try:
        return check_name(text, argument="each entry")
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from err


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of evaluate.py (the docs' flag table is generated from it)."""
    from husky_gym.policies import BASELINES

    p = argparse.ArgumentParser(prog="evaluate.py", description=__doc__)
    p.add_argument("--policies", nargs="+", default=None, type=_policy_name,
                   help=f"baseline names ({', '.join(BASELINES)}; the +erg ones on envs with "
                        "speed_action=True), shipped agents, run folders (their best model), "
                        "model zips or exported TorchScript actors (.pt; an RLlib run folder "
                        "gives its best_actor.pt); the observation statistics saved beside a "
                        "model are applied (default: " + " ".join(DEFAULTS["policies"]) + "; "
                        "with --grid " + " ".join(GRID_DEFAULTS["policies"]) + ")")
    p.add_argument("--envs", nargs="+", default=None,
                   help="env ids; every policy runs on each (default "
                        f"{' '.join(DEFAULTS['envs'])})")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE",
                   help="env kwargs (Python literals) applied to every env, e.g. "
                        "'friction_range=(0.5, 0.5)'; an agent's training kwargs come first")
    p.add_argument("--episodes", type=_integer(1), default=None,
                   help="episodes per policy and env (>= 1; default "
                        f"{DEFAULTS['episodes']}, with --grid {GRID_DEFAULTS['episodes']})")
    p.add_argument("--seed", type=_integer(0), default=0,
                   help="first seed (>= 0); episodes use seed .. seed+N-1, the same for "
                        "every policy")
    p.add_argument("--workers", type=_integer(1), default=1, help="worker processes (>= 1)")
    p.add_argument("--one-at-a-time", action="store_true",
                   help="run every episode in its own env; by default the baselines that act "
                        "on batches and trained agents run their episodes as one vector env "
                        "(the same episodes and metrics, except control_time_us)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder: results.md, results.csv, results.json, "
                        f"comparison.png, traces.png, videos (default {DEFAULTS['out']}, with "
                        f"--grid {GRID_DEFAULTS['out']})")
    p.add_argument("--video", action="store_true",
                   help="a video of the first seed's episode per policy")
    p.add_argument("--video-format", choices=VIDEO_FORMATS, default="mp4",
                   help="mp4 (default; H.264 through imageio-ffmpeg) or gif")
    p.add_argument("--no-plots", action="store_true",
                   help="skip comparison.png, traces.png and the videos")
    p.add_argument("--no-progress-bar", action="store_true",
                   help="no progress bar: one line per finished task instead")
    p.add_argument("--grid", nargs="*", default=None, choices=list(GRID), metavar="POINT",
                   help="the robustness grid instead of --envs: every policy on "
                        f"{GRID_ENV_ID} with one condition changed at a time and domain "
                        f"randomisation off, at the given points (default all: "
                        f"{', '.join(GRID)}); writes results.md, results.json and grid.png "
                        "to --out")
    p.add_argument("--with-rows", type=Path, default=None, metavar="RESULTS_JSON",
                   help="with --grid: an earlier grid's results.json over the same points "
                        "and seeds; its other policies join the table and the figure "
                        "without being run again")
    return p


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line, the defaults of its mode (a comparison, or --grid) filled in."""
    args = build_parser().parse_args(argv)
    for name, value in (GRID_DEFAULTS if args.grid is not None else DEFAULTS).items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    if args.grid is not None:
        _main_grid(args)
        return
    if args.with_rows is not None:
        sys.exit("evaluate.py: error: --with-rows applies to --grid only")
    import gymnasium as gym

    import husky_gym  # noqa: F401
    from husky_gym import policies
    from husky_gym.policies.agent import EnvMismatchWarning

    try:
        kwargs = parse_env_kwargs(args.env_kwargs)
        specs = [EnvSpec(env_id, kwargs) for env_id in args.envs]
        for spec in specs:  # fail fast, in this process, on any bad name or mismatch
            if spec.env_id not in gym.registry:
                raise ValueError(f"unknown env id {spec.env_id!r}")
            for name in args.policies:
                try:
                    env = gym.make(spec.env_id, **env_kwargs_for(name, spec))
                except ValueError as err:
                    raise ValueError(f"policy {name} on {spec.env_id}: {err}") from err
                with warnings.catch_warnings():  # evaluate() shows them, once
                    warnings.simplefilter("ignore", EnvMismatchWarning)
                    policies.make(name, env)
                env.close()
    except ValueError as err:
        sys.exit(f"evaluate.py: error: {err}")
    seeds = list(range(args.seed, args.seed + args.episodes))
    log = None if not args.no_progress_bar else _log
    episodes = evaluate(args.policies, specs, seeds, args.workers,
                        progress=not args.no_progress_bar, batched=not args.one_at_a_time,
                        log=log)
    paths = write_report(episodes, args.out)
    rows = summarise(episodes)
    print(markdown_table(rows))
    if not args.no_plots:
        paths["comparison"] = plot_comparison(rows, args.out)
        for spec in specs:
            out = args.out if len(specs) == 1 else args.out / spec.env_id
            out.mkdir(parents=True, exist_ok=True)
            shown = record_showcase(args.policies, spec, seeds[0], out, args.video,
                                    video_format=args.video_format, log=log)
            paths[f"traces {spec.env_id}"] = shown["traces"]
            for v in shown["videos"]:
                paths[f"video {spec.env_id} {v.stem}"] = v
        runs = [name for name in args.policies if has_logs(Path(name))]
        if runs:
            paths["learning curves"] = plot_learning_curves(runs, args.out)
    for what, path in paths.items():
        print(f"wrote {what}: {path}")


def _log(line: str) -> None:
    print(line, flush=True)


def _main_grid(args: argparse.Namespace) -> None:
    """``evaluate.py --grid``: the robustness grid (husky_gym.evaluation.grid)."""
    given = [flag for flag, value, default in (
        ("--envs", args.envs, None), ("--env-kwargs", args.env_kwargs, []),
        ("--video", args.video, False), ("--one-at-a-time", args.one_at_a_time, False))
        if value != default]
    if given:
        sys.exit(f"evaluate.py: error: {', '.join(given)} do not apply to --grid (its envs are "
                 f"{GRID_ENV_ID} at the grid's points)")
    out = args.out
    try:
        table = run_grid(args.policies, args.grid or list(GRID), args.episodes, out,
                         seed=args.seed, workers=args.workers, with_rows=args.with_rows,
                         progress=not args.no_progress_bar, figure=not args.no_plots)
    except ValueError as err:
        sys.exit(f"evaluate.py: error: {err}")
    print(table)
    print(f"wrote {out / 'results.md'}, results.json" + ("" if args.no_plots else " and grid.png"))
