"""Training PPO or SAC on a Husky env: arguments, run folders, checkpoints and resuming.

A run folder (``runs/<algo>/<env>_<n>/``) holds::

    model.zip, vecnormalize.pkl            the final model and its observation statistics
    best_model.zip, best_vecnormalize.pkl  the best model by periodic evaluation, and its stats
    checkpoints/rl_model_<steps>_steps.zip (+ rl_model_vecnormalize_<steps>_steps.pkl)
    evaluations.npz                        EvalCallback's results
    config.yml, args.yml, command.txt      hyperparameters, arguments, the command line
    tb/                                    TensorBoard logs (losses, env/* signals)

Ctrl-C saves a checkpoint; ``--resume RUN_OR_CHECKPOINT`` continues the step count from it.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import re
import shlex
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from husky_gym.training import hyperparams as hp

CHECKPOINT_RE = re.compile(r"rl_model_(\d+)_steps\.zip$")


@dataclass
class TrainArgs:
    """The command line of train.py; logged as args.yml in the run folder."""

    env: str = "HuskyNarrowPath-v0"
    algo: str = "ppo"
    timesteps: int | None = None  # total steps; default from the hyperparameter file
    n_envs: int | None = None  # default from the hyperparameter file
    vec_env: str = "dummy"
    seed: int = 0
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: str | None = None  # YAML file; default hyperparams/<algo>.yml
    run_dir: str = "runs"
    resume: str | None = None
    device: str = "auto"
    # torch's CPU threads. One: on a small machine torch's default (one per core) contends with
    # the env and any process beside it (benchmarks/train_eval_speed.py --threads-only: on 2
    # cores beside a busy process 156 env steps/s with 2 threads against 693 with 1).
    threads: int = 1
    eval_freq: int = 20_000  # env steps between evaluations
    eval_episodes: int = 5
    checkpoint_freq: int = 50_000  # env steps between checkpoints
    progress_bar: bool = True
    verbose: int = 1


def parse_env_kwargs(items: list[str]) -> dict[str, Any]:
    """``key=value`` pairs; values are Python literals (numbers, tuples, strings...)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.isidentifier():
            raise ValueError(f"--env-kwargs entries must look like name=value, got {item!r}")
        try:
            out[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            out[key] = text  # a bare word, e.g. action_mode=wrench
    return out


def parse_args(argv: list[str] | None = None) -> TrainArgs:
    defaults = TrainArgs()
    p = argparse.ArgumentParser(prog="train.py", description="Train PPO or SAC on a Husky env.")
    p.add_argument("--env", default=defaults.env)
    p.add_argument("--algo", default=defaults.algo, choices=hp.ALGOS)
    p.add_argument("--timesteps", type=int, default=None, help="total env steps")
    p.add_argument("--n-envs", type=int, default=None)
    p.add_argument("--vec-env", default=defaults.vec_env, choices=("dummy", "subproc"))
    p.add_argument("--seed", type=int, default=defaults.seed)
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--hyperparams", default=None, help="RL Zoo style YAML file")
    p.add_argument("--run-dir", default=defaults.run_dir)
    p.add_argument("--resume", default=None, metavar="RUN_OR_CHECKPOINT")
    p.add_argument("--device", default=defaults.device)
    p.add_argument("--threads", type=int, default=defaults.threads,
                   help="torch CPU threads (default 1)")
    p.add_argument("--eval-freq", type=int, default=defaults.eval_freq)
    p.add_argument("--eval-episodes", type=int, default=defaults.eval_episodes)
    p.add_argument("--checkpoint-freq", type=int, default=defaults.checkpoint_freq)
    p.add_argument("--no-progress-bar", action="store_true")
    p.add_argument("--verbose", type=int, default=defaults.verbose)
    a = p.parse_args(argv)
    try:
        env_kwargs = parse_env_kwargs(a.env_kwargs)
    except ValueError as err:
        p.error(str(err))
    return TrainArgs(env=a.env, algo=a.algo, timesteps=a.timesteps, n_envs=a.n_envs,
                     vec_env=a.vec_env, seed=a.seed, env_kwargs=env_kwargs,
                     hyperparams=a.hyperparams, run_dir=a.run_dir, resume=a.resume,
                     device=a.device, threads=a.threads, eval_freq=a.eval_freq,
                     eval_episodes=a.eval_episodes, checkpoint_freq=a.checkpoint_freq,
                     progress_bar=not a.no_progress_bar, verbose=a.verbose)


def algo_class(name: str) -> type:
    from stable_baselines3 import PPO, SAC

    classes = {"ppo": PPO, "sac": SAC}
    if name not in classes:
        raise ValueError(f"algo must be one of {tuple(classes)}, got {name!r}")
    return classes[name]


def new_run_folder(root: Path, algo: str, env_id: str) -> Path:
    base = root / algo
    base.mkdir(parents=True, exist_ok=True)
    taken = [int(m.group(1)) for p in base.iterdir()
             if (m := re.fullmatch(re.escape(env_id) + r"_(\d+)", p.name))]
    number = max(taken, default=0) + 1
    while True:  # runs started at the same moment each get their own folder
        run = base / f"{env_id}_{number}"
        try:
            run.mkdir()
            return run
        except FileExistsError:
            number += 1


def find_checkpoint(path: Path) -> tuple[Path, Path, Path | None]:
    """(run folder, model zip, its VecNormalize file or None) for a run folder or a zip."""
    path = Path(path)
    if path.is_dir():
        ckpts = sorted(((int(m.group(1)), p) for p in (path / "checkpoints").glob("*.zip")
                        if (m := CHECKPOINT_RE.search(p.name))), key=lambda t: t[0])
        if ckpts:
            model = ckpts[-1][1]
        elif (path / "model.zip").is_file():
            model = path / "model.zip"
        else:
            raise ValueError(f"--resume: {path} has no checkpoints/ and no model.zip")
        run = path
    elif path.suffix == ".zip" and path.is_file():
        model = path
        run = path.parent.parent if path.parent.name == "checkpoints" else path.parent
    else:
        raise ValueError(f"--resume must be a run folder or a model .zip, got {path}")
    return run, model, vecnormalize_for(model)


def vecnormalize_for(model: Path) -> Path | None:
    """The statistics saved beside a model zip, by the naming train.py uses."""
    m = CHECKPOINT_RE.search(model.name)
    if m:
        candidate = model.with_name(f"rl_model_vecnormalize_{m.group(1)}_steps.pkl")
    elif model.name == "best_model.zip":
        candidate = model.with_name("best_vecnormalize.pkl")
    else:
        candidate = model.with_name("vecnormalize.pkl")
    return candidate if candidate.is_file() else None


def _make_envs(args: TrainArgs, n_envs: int, env_kwargs: dict, seed: int):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    import husky_gym  # noqa: F401  (registers the ids)

    vec_cls = SubprocVecEnv if args.vec_env == "subproc" else DummyVecEnv
    return make_vec_env(args.env, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs,
                        vec_env_cls=vec_cls)


def _load_model(cls: type, model_path: Path, env: Any, device: str) -> Any:
    try:
        return cls.load(str(model_path), env=env, device=device)
    except (zipfile.BadZipFile, EOFError, KeyError) as err:
        raise ValueError(f"checkpoint {model_path} is corrupt or not a stable-baselines3 "
                         f"model: {err}") from err
    except ValueError as err:
        raise ValueError(f"checkpoint {model_path} does not match the environment "
                         f"{env.get_attr('spec')[0].id if hasattr(env, 'get_attr') else env}: "
                         f"{err}") from err


def train(args: TrainArgs, command: str | None = None) -> Path:
    """Train (or resume) and return the run folder."""
    import gymnasium as gym
    from stable_baselines3.common.callbacks import (
        CallbackList,
        CheckpointCallback,
        EvalCallback,
    )
    from stable_baselines3.common.vec_env import VecNormalize

    import husky_gym  # noqa: F401

    if args.env not in gym.registry:
        raise ValueError(f"unknown env id {args.env!r}; Husky ids: "
                         f"{sorted(k for k in gym.registry if k.startswith('Husky'))}")
    if args.vec_env not in ("dummy", "subproc"):
        raise ValueError(f"vec_env must be 'dummy' or 'subproc', got {args.vec_env!r}")
    if not (isinstance(args.threads, int) and args.threads >= 1):
        raise ValueError(f"threads must be an int >= 1, got {args.threads!r}")
    import torch

    torch.set_num_threads(args.threads)
    cls = algo_class(args.algo)
    params = hp.load(args.algo, args.env, Path(args.hyperparams) if args.hyperparams else None)
    env_kwargs = {**params.env_kwargs, **args.env_kwargs}
    gym.make(args.env, **env_kwargs).close()  # bad env kwargs fail here, with their message
    n_envs = args.n_envs or params.n_envs
    total = args.timesteps or params.n_timesteps

    resume_model = resume_stats = None
    if args.resume:
        run, resume_model, resume_stats = find_checkpoint(Path(args.resume))
    else:
        run = new_run_folder(Path(args.run_dir), args.algo, args.env)
    (run / "checkpoints").mkdir(exist_ok=True)

    env = _make_envs(args, n_envs, env_kwargs, args.seed)
    eval_env = _make_envs(args, 1, env_kwargs, args.seed + 10_000)
    if params.normalize is not None:
        if resume_stats is not None:
            env = VecNormalize.load(str(resume_stats), env)
        else:
            env = VecNormalize(env, gamma=params.algo_kwargs.get("gamma", 0.99),
                               **params.normalize)
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False,
                                **{k: v for k, v in params.normalize.items()
                                   if k != "norm_reward"})
    elif resume_stats is not None:
        raise ValueError(f"{resume_stats} holds VecNormalize statistics but the "
                         "hyperparameters do not normalise")

    if resume_model is not None:
        model = _load_model(cls, resume_model, env, args.device)
        if args.verbose:
            print(f"resuming {resume_model} at step {model.num_timesteps}")
    else:
        model = cls(params.policy, env, seed=args.seed, device=args.device,
                    tensorboard_log=str(run / "tb"), verbose=args.verbose,
                    policy_kwargs=params.policy_kwargs or None, **params.algo_kwargs)

    config = {**dataclasses.asdict(params), "env_kwargs": env_kwargs, "n_envs": n_envs,
              "n_timesteps": total}
    (run / "config.yml").write_text(yaml.safe_dump(_plain(config), sort_keys=False))
    (run / "args.yml").write_text(yaml.safe_dump(_plain(dataclasses.asdict(args)),
                                                 sort_keys=False))
    line = command or " ".join(shlex.quote(a) for a in sys.argv)
    with open(run / "command.txt", "a") as f:
        f.write(line + "\n")

    from husky_gym.training.callbacks import EnvSignalsCallback, SaveVecNormalizeCallback

    callbacks = CallbackList([
        CheckpointCallback(max(args.checkpoint_freq // n_envs, 1), str(run / "checkpoints"),
                           save_vecnormalize=params.normalize is not None),
        EvalCallback(eval_env, n_eval_episodes=args.eval_episodes,
                     eval_freq=max(args.eval_freq // n_envs, 1), log_path=str(run),
                     best_model_save_path=str(run), verbose=args.verbose,
                     callback_on_new_best=SaveVecNormalizeCallback(
                         run / "best_vecnormalize.pkl")),
        EnvSignalsCallback(),
    ])
    remaining = total - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(remaining, callback=callbacks, reset_num_timesteps=False,
                        progress_bar=args.progress_bar, tb_log_name=args.algo)
    except KeyboardInterrupt:
        saved = _save_checkpoint(model, run)
        print(f"\ninterrupted at step {model.num_timesteps}; saved {saved}. "
              f"Continue with: train.py --algo {args.algo} --env {args.env} --resume {run}")
    finally:
        model.save(str(run / "model.zip"))
        if model.get_vec_normalize_env() is not None:
            model.get_vec_normalize_env().save(str(run / "vecnormalize.pkl"))
        env.close()
        eval_env.close()
    return run


def _save_checkpoint(model: Any, run: Path) -> Path:
    path = run / "checkpoints" / f"rl_model_{model.num_timesteps}_steps.zip"
    model.save(str(path))
    stats = model.get_vec_normalize_env()
    if stats is not None:
        stats.save(str(run / "checkpoints" /
                       f"rl_model_vecnormalize_{model.num_timesteps}_steps.pkl"))
    return path


def _plain(value: Any) -> Any:
    """Tuples to lists and numpy scalars to floats, for YAML."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "item"):
        return value.item()
    return value


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    try:
        run = train(args)
    except ValueError as err:
        sys.exit(f"train.py: error: {err}")
    print(f"run folder: {run}")
