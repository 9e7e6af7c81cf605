"""Ship a trained run inside the package: ``python -m husky_gym.training.ship RUN --name NAME``.

Copies the run's chosen model (its best model by evaluation return if present, else the final
one, or the checkpoint given by ``--model``) with its VecNormalize statistics, ``config.yml``,
``args.yml``, ``command.txt`` and ``evaluations.npz`` into ``husky_gym/agents/NAME/``, draws
``learning_curve.png`` (evaluation return and success rate against env steps, for the run and
any ``--seed-runs`` of the same recipe) and writes the model card ``README.md`` from what the
run recorded. Sections measured afterwards (the evaluation tables) are appended with
``--append FILE.md``.
"""

from __future__ import annotations

import argparse
import re
import shlex
import shutil
import sys
from pathlib import Path

import numpy as np
import yaml

from husky_gym import runs

_NAME = re.compile(r"[a-z0-9][a-z0-9+-]*")
_COPIED = (runs.CONFIG_FILE, runs.ARGS_FILE, runs.COMMAND_FILE, runs.EVALUATIONS_FILE)


def chosen_model(run: Path, checkpoint: Path | None = None) -> tuple[Path, Path | None, str]:
    """(model zip, its statistics or None, which) of a run folder: ``checkpoint``, a zip in the
    run's checkpoints/ folder, or else its best model, or else its final one."""
    if checkpoint is not None:
        m = runs.CHECKPOINT_RE.search(checkpoint.name)
        if m is None or checkpoint.resolve().parent != (run / runs.CHECKPOINTS_DIR).resolve():
            raise ValueError(f"--model must be a checkpoint of the run, "
                             f"{run / 'checkpoints'}/rl_model_<steps>_steps.zip, got {checkpoint}")
        if not checkpoint.is_file():
            raise ValueError(f"--model {checkpoint}: no such file")
        candidates = [(checkpoint, f"checkpoint at {int(m.group(1)):,} steps")]
    else:
        candidates = [(run / runs.BEST_MODEL_FILE, "best"), (run / runs.MODEL_FILE, "final model")]
    for model, which in candidates:
        if model.is_file():
            stats = runs.stats_path_for(model)  # the name train.py saved it under
            return model, (stats if stats.is_file() else None), which
    raise ValueError(f"{run} holds neither best_model.zip nor model.zip")


def learning_curve(run: Path, max_steps: int) -> dict[str, np.ndarray]:
    """Evaluation steps, mean return and success rate (episodes that reached the time limit)."""
    data = np.load(run / runs.EVALUATIONS_FILE)
    lengths = np.asarray(data["ep_lengths"])
    return {"steps": np.asarray(data["timesteps"]),
            "return": np.asarray(data["results"]).mean(axis=1),
            "success": (lengths >= max_steps).mean(axis=1)}


def wall_time_s(run: Path) -> float:
    """Training wall time from the run's files: args.yml is written first, the last
    checkpoint or final model last (a resumed run counts its pauses too)."""
    start = (run / runs.ARGS_FILE).stat().st_mtime
    saved = [run / runs.MODEL_FILE, *(run / runs.CHECKPOINTS_DIR).glob("*.zip")]
    ends = [p.stat().st_mtime for p in saved if p.is_file()]
    return max(ends, default=start) - start


def plot_learning_curves(folders: list[Path], max_steps: int, out: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_r, ax_s) = plt.subplots(1, 2, figsize=(10, 3.6))
    for run in folders:
        curve = learning_curve(run, max_steps)
        seed = yaml.safe_load((run / runs.ARGS_FILE).read_text()).get("seed")
        label = f"seed {seed}" + (" (shipped)" if run == folders[0] else "")
        ax_r.plot(curve["steps"], curve["return"], marker=".", label=label)
        ax_s.plot(curve["steps"], 100 * curve["success"], marker=".", label=label)
    ax_r.set(xlabel="env steps", ylabel="mean evaluation return", title=title)
    ax_s.set(xlabel="env steps", ylabel="evaluation success %", ylim=(-5, 105))
    for ax in (ax_r, ax_s):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _overrides(args: dict, total_steps: int | None = None) -> str:
    """The run's steps (``total_steps``, config.yml's total, which a resume may have extended;
    else its command line's) and env kwargs, as train.py arguments ("" if none)."""
    steps = total_steps or args.get("timesteps")
    text = f" --timesteps {steps}" if steps else ""
    kwargs = args.get("env_kwargs") or {}
    if kwargs:
        def literal(v: object) -> str:
            if isinstance(v, str):  # a bare word reads back as itself (action_mode=wrench)
                bare = v.isidentifier() and v not in ("True", "False", "None")
                return v if bare else repr(v)
            return repr(tuple(v) if isinstance(v, list) else v).replace(" ", "")

        text += " --env-kwargs " + " ".join(shlex.quote(f"{k}={literal(v)}")
                                            for k, v in kwargs.items())
    return text


def model_card(name: str, run: Path, which: str, seed_runs: list[Path], max_steps: int) -> str:
    args = yaml.safe_load((run / runs.ARGS_FILE).read_text())
    config = yaml.safe_load((run / runs.CONFIG_FILE).read_text())
    commands = [c for c in (run / runs.COMMAND_FILE).read_text().splitlines() if c.strip()]
    curve = learning_curve(run, max_steps)
    best = int(np.argmax(curve["return"]))
    n_eval = np.load(run / runs.EVALUATIONS_FILE)["ep_lengths"].shape[1]
    overrides = _overrides(args, int(config["n_timesteps"]))
    if which == "best":
        shipped = (f"the run's best model (highest mean evaluation return, "
                   f"{curve['return'][best]:.0f} at {int(curve['steps'][best]):,} steps, "
                   f"evaluation success {100 * curve['success'][best]:.0f} % of {n_eval} "
                   "episodes)")
    else:
        shipped = f"the run's {which}"
    lines = [
        f"# {name}",
        "",
        f"{args['algo'].upper()} on `{args['env']}`, shipped with husky-gym: "
        f"`husky_gym.policies.make(\"{name}\", env)` or `evaluate.py --policies {name}`; "
        "the env is made with the kwargs below (evaluate.py does this itself).",
        "",
        "## Training",
        "",
        ("- command run: " if len(commands) == 1 else "- commands run, in turn: ")
        + ", then ".join(f"`{c}`" for c in commands),
        f"- to reproduce (the repo's `hyperparams/{args['algo']}.yml` entry for the id"
        + (", with the run's own steps and env kwargs over it" if overrides else "")
        + f"): `python train.py --algo {args['algo']} --env {args['env']} --seed {args['seed']}"
        f"{overrides} --eval-freq {args['eval_freq']} "
        f"--eval-episodes {args['eval_episodes']}`",
        f"- env steps: {int(config['n_timesteps']):,}; training seed {args['seed']}",
        f"- wall time: {wall_time_s(run) / 60:.0f} min on a 2-core machine (from the run's "
        "file times)",
        f"- shipped model: {shipped}",
        "",
        "Env kwargs it was trained with:",
        "",
        "```yaml",
        yaml.safe_dump(config.get("env_kwargs") or {}, sort_keys=False).strip(),
        "```",
        "",
        "Hyperparameters (`config.yml`):",
        "",
        "```yaml",
        yaml.safe_dump({k: v for k, v in config.items() if k != "env_kwargs"},
                       sort_keys=False).strip(),
        "```",
        "",
        "![learning curve](learning_curve.png)",
        "",
    ]
    if seed_runs:
        lines += ["Other seeds of the same recipe are drawn in the curve: "
                  + ", ".join(f"seed {yaml.safe_load((r / 'args.yml').read_text())['seed']}"
                              for r in seed_runs) + ".", ""]
    return "\n".join(lines)


def ship(run: Path, name: str, seed_runs: list[Path], append: list[Path],
         agents_dir: Path = runs.AGENTS_DIR, checkpoint: Path | None = None) -> Path:
    if not _NAME.fullmatch(name):
        raise ValueError(f"name must be lower-case letters, digits, '-' or '+', got {name!r}")
    model, stats, which = chosen_model(run, checkpoint)
    for f in _COPIED:
        if not (run / f).is_file():
            raise ValueError(f"{run} has no {f}: is it a run folder of train.py?")
    if stats is None and yaml.safe_load((run / runs.CONFIG_FILE).read_text()).get("normalize"):
        raise ValueError(f"{model} has no VecNormalize statistics beside it "
                         f"({runs.stats_path_for(model).name}) and the run normalises: the agent "
                         "would see unnormalised observations")
    import gymnasium as gym

    import husky_gym  # noqa: F401

    env_id = yaml.safe_load((run / runs.ARGS_FILE).read_text())["env"]
    max_steps = int(gym.spec(env_id).max_episode_steps)
    dest = agents_dir / name
    # Built beside it and swapped in whole: an error or Ctrl-C on the way leaves the agent
    # shipped before (if any) as it was.
    part, old = agents_dir / f".{name}.partial", agents_dir / f".{name}.old"
    for leftover in (part, old):  # of a ship interrupted before
        if leftover.exists():
            shutil.rmtree(leftover)
    part.mkdir(parents=True)
    try:
        shutil.copy2(model, part / runs.MODEL_FILE)
        if stats is not None:
            shutil.copy2(stats, part / runs.STATS_FILE)
        for f in _COPIED:
            shutil.copy2(run / f, part / f)
        plot_learning_curves([run, *seed_runs], max_steps, part / runs.LEARNING_CURVE_FILE,
                             f"{name} on {env_id}")
        card = model_card(name, run, which, seed_runs, max_steps)
        for extra in append:
            card += "\n" + extra.read_text().strip() + "\n"
        (part / runs.MODEL_CARD_FILE).write_text(card)
    except BaseException:
        shutil.rmtree(part, ignore_errors=True)
        raise
    if dest.exists():  # two renames: at every moment one whole agent is at dest or at old
        dest.rename(old)
    part.rename(dest)
    shutil.rmtree(old, ignore_errors=True)
    return dest


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m husky_gym.training.ship", description=__doc__)
    p.add_argument("run", type=Path, help="run folder written by train.py")
    p.add_argument("--name", required=True, help="shipped name, e.g. ppo-narrowpath-push")
    p.add_argument("--seed-runs", nargs="*", type=Path, default=[],
                   help="other seeds of the same recipe, drawn in the learning curve")
    p.add_argument("--append", nargs="*", type=Path, default=[],
                   help="Markdown files appended to the card (evaluation tables)")
    p.add_argument("--agents-dir", type=Path, default=runs.AGENTS_DIR)
    p.add_argument("--model", type=Path, default=None,
                   help="a checkpoint of the run (RUN/checkpoints/rl_model_<steps>_steps.zip) to "
                        "ship instead of its best model")
    a = p.parse_args(argv)
    try:
        dest = ship(a.run, a.name, a.seed_runs, a.append, a.agents_dir, a.model)
    except (ValueError, FileNotFoundError) as err:
        sys.exit(f"ship: error: {err}")
    print(f"shipped {a.run} as {a.name}: {dest}")


if __name__ == "__main__":
    main()
