"""Hyperparameter search with Optuna over ``train.py``'s training, in one shared study.

    python -m husky_gym.training.tune --algo ppo --env HuskyNarrowPathPush-v2 \
        --storage runs/tune/study.log --study-name push-ppo --n-trials 20 --workers 2

Each trial samples hyperparameters (``SPACES``) over the id's entry of ``hyperparams/<algo>.yml``,
trains a run with them (``train.py``'s code: a run folder per trial under ``--run-dir``,
evaluated every ``--timesteps / --evaluations`` steps) and reports the mean evaluation return
to Optuna, which prunes a trial whose intermediate returns fall behind (median pruner).

The study lives in ``--storage``: a path ending in ``.log`` is an Optuna journal file (safe for
several processes on one machine, no server), anything else an RDB URL (``sqlite:///x.db`` on
one machine; ``postgresql://user:pass@host/db`` for workers on several machines). ``--workers``
starts that many processes here, each taking trials from the same study until ``--n-trials``
have been run in total; a worker on another machine joins by running the same command with the
same ``--storage`` and ``--study-name``. Needs the ``tune`` extra (``pip install
"husky-gym[tune]"``).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from husky_gym import runs
from husky_gym.training import hyperparams as hp

# Search spaces: name -> a function of an Optuna trial giving the value.
SPACES: dict[str, dict[str, Callable[[Any], Any]]] = {
    "ppo": {
        "learning_rate": lambda t: t.suggest_float("learning_rate", 1e-5, 1e-3, log=True),
        "gamma": lambda t: t.suggest_categorical("gamma", [0.98, 0.99, 0.995]),
        "gae_lambda": lambda t: t.suggest_categorical("gae_lambda", [0.9, 0.95, 0.98]),
        "clip_range": lambda t: t.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
        "ent_coef": lambda t: t.suggest_float("ent_coef", 1e-8, 1e-2, log=True),
        "n_epochs": lambda t: t.suggest_categorical("n_epochs", [5, 10, 20]),
    },
    "sac": {
        "learning_rate": lambda t: t.suggest_float("learning_rate", 1e-5, 1e-3, log=True),
        "gamma": lambda t: t.suggest_categorical("gamma", [0.98, 0.99, 0.995]),
        "tau": lambda t: t.suggest_categorical("tau", [0.005, 0.01, 0.02]),
        "batch_size": lambda t: t.suggest_categorical("batch_size", [128, 256, 512]),
        "gradient_steps": lambda t: t.suggest_categorical("gradient_steps", [1, 2, 4]),
    },
}


def storage_for(url: str) -> Any:
    """The Optuna storage of ``--storage``: a journal file for ``*.log``, else an RDB URL."""
    import optuna

    if url.endswith(".log"):
        from optuna.storages.journal import JournalFileBackend

        Path(url).parent.mkdir(parents=True, exist_ok=True)
        return optuna.storages.JournalStorage(JournalFileBackend(url))
    return optuna.storages.RDBStorage(url)


def trial_hyperparams(algo: str, env_id: str, values: dict[str, Any],
                      path: Path | None = None) -> dict[str, Any]:
    """The id's entry of the algorithm's file with ``values`` over it (checked like a file)."""
    source = path or hp.default_path(algo)
    with open(source) as f:
        entry = dict(yaml.safe_load(f)[env_id])
    entry.update(values)
    return entry


class _Objective:
    """One trial: sample, train a run with the sampled entry, return its mean eval return."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args

    def __call__(self, trial: Any) -> float:
        import optuna

        from husky_gym.training.driver import TrainArgs, train

        a = self.args
        values = {name: sample(trial) for name, sample in SPACES[a.algo].items()}
        folder = Path(a.run_dir) / a.study_name / f"trial_{trial.number}"
        folder.mkdir(parents=True, exist_ok=True)
        entry = trial_hyperparams(a.algo, a.env, values)
        path = folder / "hyperparams.yml"
        path.write_text(yaml.safe_dump({a.env: entry}, sort_keys=True))
        freq = max(1, a.timesteps // a.evaluations)
        run = train(TrainArgs(env=a.env, algo=a.algo, timesteps=a.timesteps, n_envs=a.n_envs,
                              seed=a.seed + trial.number, hyperparams=str(path),
                              run_dir=str(folder), eval_freq=freq,
                              eval_episodes=a.eval_episodes, checkpoint_freq=a.timesteps,
                              progress_bar=False, verbose=0, threads=a.threads))
        trial.set_user_attr("run", str(run))
        returns = np.load(run / runs.EVALUATIONS_FILE)["results"].mean(axis=1)
        for step, value in enumerate(returns):
            trial.report(float(value), step)
            if trial.should_prune():
                raise optuna.TrialPruned()
        return float(returns[-1])


def _work(args: argparse.Namespace, trials: int) -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name=args.study_name, storage=storage_for(args.storage),
                              sampler=optuna.samplers.TPESampler(n_startup_trials=5),
                              pruner=optuna.pruners.MedianPruner(n_startup_trials=3))
    try:
        study.optimize(_Objective(args), n_trials=trials)
    except KeyboardInterrupt:  # the running trial's run was saved; Optuna marked it failed
        print("tune: interrupted: the running trial is marked failed (its run folder was "
              "saved); the study keeps every finished trial, and the same command goes on",
              file=sys.stderr)
        raise SystemExit(130) from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m husky_gym.training.tune", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", default="ppo", choices=sorted(SPACES))
    p.add_argument("--env", default="HuskyNarrowPathPush-v2", help="env id")
    p.add_argument("--storage", required=True,
                   help="the study's storage: a journal file (*.log) or an RDB URL")
    p.add_argument("--study-name", required=True, help="the study (created if new)")
    p.add_argument("--n-trials", type=int, default=20,
                   help="trials this command runs in total, over its workers")
    p.add_argument("--workers", type=int, default=1, help="processes on this machine")
    p.add_argument("--timesteps", type=int, default=200_000, help="env steps per trial")
    p.add_argument("--evaluations", type=int, default=4,
                   help="evaluations per trial (the pruner's intermediate values)")
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--n-envs", type=int, default=None,
                   help="robots per trial (default: the hyperparameter file's)")
    p.add_argument("--seed", type=int, default=0, help="trial k trains with seed + k")
    p.add_argument("--run-dir", default="runs/tune", help="folder of the trials' run folders")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads per worker")
    return p


def main(argv: list[str] | None = None) -> None:
    try:
        _main(argv)
    except KeyboardInterrupt:  # before or between trials: nothing of the study is lost
        print("tune: interrupted", file=sys.stderr)
        raise SystemExit(130) from None


def _main(argv: list[str] | None) -> None:
    args = build_parser().parse_args(argv)
    for name in ("n_trials", "workers", "timesteps", "evaluations", "eval_episodes"):
        if getattr(args, name) < 1:
            sys.exit(f"tune: error: --{name.replace('_', '-')} must be >= 1, got "
                     f"{getattr(args, name)}")
    try:
        import optuna
    except ImportError:
        sys.exit('tune: error: Optuna is not installed: pip install "husky-gym[tune]"')
    try:
        hp.load(args.algo, args.env)  # a bad id or file fails here, before any worker
    except (ValueError, KeyError) as err:
        sys.exit(f"tune: error: {err}")
    optuna.create_study(study_name=args.study_name, storage=storage_for(args.storage),
                        direction="maximize", load_if_exists=True)
    shares = [len(part) for part in np.array_split(np.arange(args.n_trials), args.workers)]
    if args.workers == 1:
        _work(args, args.n_trials)
    else:
        context = mp.get_context("spawn")
        procs = [context.Process(target=_work, args=(args, n)) for n in shares if n]
        for proc in procs:
            proc.start()
        try:
            for proc in procs:
                proc.join()
        except KeyboardInterrupt:  # the workers got it too: let them save and stop
            for proc in procs:
                proc.join()
            raise SystemExit(130) from None
        failed = [proc.exitcode for proc in procs if proc.exitcode]
        if 130 in failed:
            raise SystemExit(130)
        if failed:
            sys.exit(f"tune: error: {len(failed)} worker(s) failed (exit codes {failed})")
    study = optuna.load_study(study_name=args.study_name, storage=storage_for(args.storage))
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    print(f"study {args.study_name!r}: {len(study.trials)} trials, {len(done)} complete")
    if done:
        best = study.best_trial
        print(f"best: trial {best.number}, return {best.value:.1f}, {best.params}, run "
              f"{best.user_attrs.get('run')}")


if __name__ == "__main__":
    main()
