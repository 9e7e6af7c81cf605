"""The command line of evaluate.py."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from husky_gym.training.evaluation import (
    EnvSpec,
    env_kwargs_for,
    evaluate,
    markdown_table,
    plot_comparison,
    record_showcase,
    summarise,
    write_report,
)
from husky_gym.training.trainer import parse_env_kwargs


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


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="evaluate.py", description=__doc__)
    p.add_argument("--policies", nargs="+", default=["open-loop", "pid"], type=_policy_name,
                   help="baseline names (open-loop, pid, mpc, mpc+erg, pid+erg), shipped "
                        "agents, run folders or model zips")
    p.add_argument("--envs", nargs="+", default=["HuskyNarrowPath-v1"])
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE",
                   help="applied to every env")
    p.add_argument("--episodes", type=_integer(1), default=20, help="episodes per policy and "
                   "env (>= 1)")
    p.add_argument("--seed", type=_integer(0), default=0,
                   help="first seed (>= 0); episodes use seed.. seed+N-1")
    p.add_argument("--workers", type=_integer(1), default=1, help="worker processes (>= 1)")
    p.add_argument("--one-at-a-time", action="store_true",
                   help="run every episode in its own env; by default the baselines that act "
                        "on batches and trained agents run their episodes as one vector env "
                        "(the same episodes and metrics, except control_time_us)")
    p.add_argument("--out", type=Path, default=Path("results/eval"))
    p.add_argument("--video", action="store_true", help="mp4 (or gif) of one episode per policy")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-progress-bar", action="store_true")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    import gymnasium as gym

    import husky_gym  # noqa: F401
    from husky_gym import policies

    try:
        kwargs = parse_env_kwargs(args.env_kwargs)
        specs = [EnvSpec(env_id, kwargs) for env_id in args.envs]
        for spec in specs:  # fail fast, in this process, on any bad name or mismatch
            if spec.env_id not in gym.registry:
                raise ValueError(f"unknown env id {spec.env_id!r}")
            for name in args.policies:
                env = gym.make(spec.env_id, **env_kwargs_for(name, spec))
                policies.make(name, env)
                env.close()
    except ValueError as err:
        sys.exit(f"evaluate.py: error: {err}")
    seeds = list(range(args.seed, args.seed + args.episodes))
    episodes = evaluate(args.policies, specs, seeds, args.workers,
                        progress=not args.no_progress_bar, batched=not args.one_at_a_time)
    paths = write_report(episodes, args.out)
    rows = summarise(episodes)
    print(markdown_table(rows))
    if not args.no_plots:
        paths["comparison"] = plot_comparison(rows, args.out)
        for spec in specs:
            out = args.out if len(specs) == 1 else args.out / spec.env_id
            out.mkdir(parents=True, exist_ok=True)
            shown = record_showcase(args.policies, spec, seeds[0], out, args.video)
            paths[f"traces {spec.label}"] = shown["traces"]
            for v in shown["videos"]:
                paths[f"video {spec.env_id} {v.stem}"] = v
    for what, path in paths.items():
        print(f"wrote {what}: {path}")
