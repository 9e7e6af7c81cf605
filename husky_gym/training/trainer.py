"""Training PPO, SAC, TQC or CrossQ on a Husky env: arguments, run folders, checkpoints and
resuming.

stable-baselines3 (torch) trains PPO and SAC; SBX (JAX, ``--backend sbx``, the ``jax`` extra)
trains SAC, TQC and CrossQ with the same API, callbacks and files. A run folder
(``runs/<algo>/<env>_<n>/``; ``runs/sbx-<algo>/...`` for SBX) holds the final and best models
with their VecNormalize statistics, checkpoints at rollout boundaries, the evaluation history,
the configuration it was started with and TensorBoard logs. Every file is written atomically,
so a run killed at any moment resumes from its newest checkpoint. Ctrl-C saves at the end of
the current rollout and exits with status 130. ``--resume RUN`` continues a run exactly as it
was recorded; flags that would change its results must agree with it. Nothing is written
before the whole set-up (hyperparameters, env kwargs, the model to resume) has been checked.
The docs' Training page has the file table, the resume rules and every flag.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import re
import shlex
import signal
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from husky_gym import runs
from husky_gym.envs.config import without_curriculum
from husky_gym.runs import CHECKPOINT_RE, State, vecnormalize_for
from husky_gym.training import hyperparams as hp

__all__ = ["CHECKPOINT_RE", "TrainArgs", "TrainingInterrupted", "find_checkpoint", "main",
           "parse_args", "parse_env_kwargs", "train", "vecnormalize_for"]

# The defaults of the arguments a run records; on --resume the run's own values replace them.
DEFAULTS: dict[str, Any] = {"env": "HuskyNarrowPath-v1", "algo": "ppo", "seed": 0,
                            "run_dir": "runs", "eval_freq": 20_000, "eval_episodes": 5,
                            "checkpoint_freq": 50_000}
# Arguments that do not change what a run computes; they may differ on --resume.
RUN_INDEPENDENT = ("vec_env", "sim_threads", "device", "threads", "progress_bar", "verbose")
_COUNTS = ("timesteps", "n_envs", "eval_freq", "eval_episodes", "checkpoint_freq", "threads",
           "sim_threads")
VEC_ENVS = ("native", "dummy", "subproc")
BACKENDS = ("sb3", "sbx", "rllib")
_RLLIB_FLAGS = ("num_env_runners", "envs_per_runner", "num_learners", "address")
_MAX_EVAL_ROBOTS = 16
PROGRESS_INTERVAL_S = 20.0  # seconds between progress lines when the progress bar is off
_EVAL_SEED_OFFSET = 10_000


@dataclass
class TrainArgs:
    """The command line of train.py; logged as args.yml in the run folder.

    ``None`` means "not given": a new run takes the default (``DEFAULTS``, or the
    hyperparameter file for ``timesteps`` and ``n_envs``), a resumed run the value it recorded.
    """

    env: str | None = None  # default HuskyNarrowPath-v1
    algo: str | None = None  # default ppo
    # "sb3" (stable-baselines3, torch) or "sbx" (SBX, JAX); default: sb3, sbx for tqc/crossq
    backend: str | None = None
    timesteps: int | None = None  # total steps; default from the hyperparameter file
    n_envs: int | None = None  # default from the hyperparameter file
    # "native": the robots of one HuskyVectorEnv in this process (MuJoCo stepped in C threads);
    # "dummy" / "subproc": SB3's one env per robot, in this process or one process each.
    vec_env: str = "native"
    seed: int | None = None  # default 0
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: str | None = None  # YAML file; default hyperparams/<algo>.yml
    run_dir: str | None = None  # default runs
    resume: str | None = None
    device: str = "auto"
    # torch's CPU threads. One: on a small machine torch's default (one per core) contends with
    # the env and any process beside it (benchmarks/train_eval_speed.py --threads-only: on 2
    # cores beside a busy process 156 env steps/s with 2 threads against 693 with 1).
    threads: int = 1
    eval_freq: int | None = None  # env steps between evaluations; default 20000
    eval_episodes: int | None = None  # default 5
    checkpoint_freq: int | None = None  # env steps between checkpoints; default 50000
    progress_bar: bool = True
    verbose: int = 1
    sim_threads: int = 1  # C threads stepping MuJoCo in the native vector env


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C during training, after the state was saved (``saved``: its model zip, or None
    when a second Ctrl-C stopped without saving)."""

    def __init__(self, run: Path, num_timesteps: int, saved: Path | None) -> None:
        super().__init__(f"interrupted at step {num_timesteps}")
        self.run = run
        self.num_timesteps = num_timesteps
        self.saved = saved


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


def _at_least(low: int):
    """An argparse type: an integer >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}") \
                from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {value}")
        return value

    return parse


_count, _seed = _at_least(1), _at_least(0)


_RESUME_HELP = """\
resuming: train.py --resume RUN continues a run as it was recorded (env, algorithm, seed,
hyperparameters, env kwargs, n_envs, evaluation and checkpoint settings, total steps), from
its newest saved state, keeping its evaluation history and best model. Flags given with
--resume must agree with the run, else it is an error; --vec-env, --device, --threads,
--no-progress-bar and --verbose may differ, and --timesteps may extend the run to a larger
total (written to config.yml's n_timesteps and logged in command.txt). Ctrl-C saves at the end
of the current rollout and exits with status 130 (twice: stop at once, unsaved)."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of train.py (the docs' flag table is generated from it)."""
    d = DEFAULTS
    p = argparse.ArgumentParser(prog="train.py",
                                description="Train PPO, SAC, TQC or CrossQ on a Husky env.",
                                epilog=_RESUME_HELP,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default=None,
                   help=f"env id (default {d['env']}; on --resume the run's)")
    p.add_argument("--algo", default=None, choices=hp.ALGOS,
                   help=f"default {d['algo']}; on --resume the run's")
    p.add_argument("--timesteps", type=_count, default=None,
                   help="total env steps (default: the hyperparameter file's n_timesteps; "
                        "on --resume the run's; a larger value extends it)")
    p.add_argument("--n-envs", type=_count, default=None,
                   help="default: the hyperparameter file's; on --resume the run's")
    p.add_argument("--vec-env", default="native", choices=VEC_ENVS,
                   help="native (default): the robots of one HuskyVectorEnv in this process; "
                        "dummy / subproc: SB3's one env per robot, in this process or one "
                        "process each")
    p.add_argument("--sim-threads", type=_count, default=1,
                   help="C threads stepping MuJoCo in the native vector env (default 1)")
    p.add_argument("--seed", type=_seed, default=None,
                   help=f"default {d['seed']}; on --resume the run's")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE",
                   help="env keyword arguments, Python literals, over the file's env_kwargs")
    p.add_argument("--hyperparams", default=None,
                   help="RL Zoo style YAML file (default hyperparams/<algo>.yml; on --resume "
                        "the run's config.yml)")
    p.add_argument("--run-dir", default=None,
                   help=f"folder of the run folders (default {d['run_dir']})")
    p.add_argument("--resume", default=None, metavar="RUN_OR_CHECKPOINT",
                   help="continue a run folder (from its newest state) or a model zip of it")
    p.add_argument("--device", default="auto",
                   help="torch device: auto (default), cpu, cuda, ...")
    p.add_argument("--threads", type=_count, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--eval-freq", type=_count, default=None,
                   help=f"env steps between evaluations (default {d['eval_freq']})")
    p.add_argument("--eval-episodes", type=_count, default=None,
                   help=f"episodes per evaluation (default {d['eval_episodes']})")
    p.add_argument("--checkpoint-freq", type=_count, default=None,
                   help=f"env steps between checkpoints (default {d['checkpoint_freq']})")
    p.add_argument("--no-progress-bar", action="store_true",
                   help="no progress bar: a line with steps, steps/s, the last evaluation "
                        f"return and the ETA every {PROGRESS_INTERVAL_S:.0f} s instead")
    p.add_argument("--verbose", type=int, default=1,
                   help="0: quiet, 1 (default): evaluations and new best models, 2: also "
                        "checkpoints")
    p.add_argument("--backend", default=None, choices=BACKENDS,
                   help="sb3 (default for ppo and sac): stable-baselines3 (torch) in this "
                        "process; sbx (default for tqc and crossq): SBX, the JAX "
                        "implementation with SB3's API, for sac, tqc and crossq (the jax "
                        "extra; hyperparams/sbx/<algo>.yml); rllib: PPO from Ray RLlib, "
                        "sampling in EnvRunner processes on this machine or a Ray cluster (the "
                        "ray extra; docs/distributed.md); on --resume the run's")
    rllib = p.add_argument_group("RLlib backend (--backend rllib)")
    rllib.add_argument("--num-env-runners", type=_seed, default=None,
                       help="RLlib EnvRunner processes that sample, each with one native vector "
                            "env (default 2; 0: sample in this process)")
    rllib.add_argument("--envs-per-runner", type=_count, default=None,
                       help="robots in each EnvRunner's vector env (default: the hyperparameter "
                            "file's n_envs spread over the runners)")
    rllib.add_argument("--num-learners", type=_seed, default=None,
                       help="RLlib Learner processes updating the policy data-parallel "
                            "(default 0: learn in this process)")
    rllib.add_argument("--address", default=None, metavar="HOST:PORT",
                       help="a running Ray cluster to join (ray start --head prints it; auto: "
                            "the one on this machine); default: start Ray on this machine")
    return p


def parse_args(argv: list[str] | None = None) -> TrainArgs:
    p = build_parser()
    a = p.parse_args(argv)
    try:
        env_kwargs = parse_env_kwargs(a.env_kwargs)
    except ValueError as err:
        p.error(str(err))
    return TrainArgs(env=a.env, algo=a.algo, backend=a.backend, timesteps=a.timesteps,
                     n_envs=a.n_envs,
                     vec_env=a.vec_env, seed=a.seed, env_kwargs=env_kwargs,
                     hyperparams=a.hyperparams, run_dir=a.run_dir, resume=a.resume,
                     device=a.device, threads=a.threads, eval_freq=a.eval_freq,
                     eval_episodes=a.eval_episodes, checkpoint_freq=a.checkpoint_freq,
                     progress_bar=not a.no_progress_bar, verbose=a.verbose,
                     sim_threads=a.sim_threads)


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
    """(run folder, model zip, its VecNormalize file or None) for a run folder (its newest
    saved state: the checkpoint with the most steps, or model.zip if that is newer) or a zip."""
    path = Path(path)
    if path.is_dir():
        normalizes = _run_normalizes(path)
        state, _ = runs.newest_state(path, normalizes)
        if state is None:
            raise ValueError(f"--resume: {path} holds no saved model yet (no checkpoints/ and "
                             "no model.zip)")
        return path, state.model, state.stats
    if path.suffix == ".zip" and path.is_file():
        return runs.run_folder_of(path), path, vecnormalize_for(path)
    raise ValueError(f"--resume must be a run folder or a model .zip, got {path}")


def _run_normalizes(run: Path) -> bool:
    """Whether the run normalises observations: its config.yml, else any statistics file."""
    config = run / "config.yml"
    if config.is_file():
        try:
            return (yaml.safe_load(config.read_text()) or {}).get("normalize") is not None
        except yaml.YAMLError:
            pass
    return any(run.glob("*vecnormalize*.pkl")) or any(run.glob("checkpoints/*.pkl"))


# ------------------------------------------------------------------------ planning


@dataclass
class _Plan:
    """What a training session does, decided before anything is written."""

    args: TrainArgs  # every recorded argument filled in
    params: hp.Hyperparams
    config: dict[str, Any]  # as config.yml holds it
    total: int
    run: Path | None = None  # None: a new run folder is made
    state: State | None = None
    history: runs.EvalHistory = field(default_factory=runs.EvalHistory)
    history_dropped: int = 0
    extend_from: int | None = None
    orphans: list[Path] = field(default_factory=list)  # checkpoint files without their pair
    skipped: list[Path] = field(default_factory=list)  # newer models without their statistics


def _check_counts(args: TrainArgs) -> None:
    for name in _COUNTS:
        value = getattr(args, name)
        if value is None and name != "threads":
            continue
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be an integer >= 1, "
                             f"got {value!r}")
    if args.seed is not None and (isinstance(args.seed, bool) or not isinstance(args.seed, int)
                                  or args.seed < 0):
        raise ValueError(f"--seed must be an integer >= 0, got {args.seed!r}")
    if args.vec_env not in VEC_ENVS:
        raise ValueError(f"--vec-env must be one of {VEC_ENVS}, got {args.vec_env!r}")
    if args.algo is not None and args.algo not in hp.ALGOS:
        raise ValueError(f"--algo must be one of {hp.ALGOS}, got {args.algo!r}")
    if args.backend is not None and args.backend not in hp.BACKEND_ALGOS:
        raise ValueError(f"--backend must be one of {tuple(hp.BACKEND_ALGOS)} here, got "
                         f"{args.backend!r}")


def _check_env_id(env_id: str) -> None:
    import gymnasium as gym

    import husky_gym  # noqa: F401  (registers the ids)

    if env_id not in gym.registry:
        raise ValueError(f"unknown env id {env_id!r}; Husky ids: "
                         f"{sorted(k for k in gym.registry if k.startswith('Husky'))}")


def _round_trip(config: dict[str, Any]) -> dict[str, Any]:
    """The config as config.yml will hold it (tuples as lists, numpy scalars as numbers)."""
    return yaml.safe_load(yaml.safe_dump(_plain(config), sort_keys=False))


def _plan_new(args: TrainArgs) -> _Plan:
    resolved = dataclasses.replace(args, **{k: v for k, v in DEFAULTS.items()
                                            if getattr(args, k) is None})
    resolved.backend = resolved.backend or hp.default_backend(resolved.algo)
    try:
        hp.check_algo(resolved.algo, resolved.backend)
    except ValueError as err:
        raise ValueError(f"--algo {resolved.algo} --backend {resolved.backend}: {err}") \
            from None
    _check_env_id(resolved.env)
    hp_path = Path(resolved.hyperparams) if resolved.hyperparams else None
    params = hp.load(resolved.algo, resolved.env, hp_path, resolved.backend)
    config = {**dataclasses.asdict(params),
              "env_kwargs": {**params.env_kwargs, **resolved.env_kwargs},
              "n_envs": resolved.n_envs or params.n_envs,
              "n_timesteps": resolved.timesteps or params.n_timesteps}
    config = _round_trip(config)
    params = hp.Hyperparams.from_config(config, "config")
    return _Plan(args=resolved, params=params, config=config, total=params.n_timesteps)


def _read_yaml(path: Path, what: str) -> dict[str, Any]:
    if not path.is_file():
        raise ValueError(f"--resume: {path.parent} has no {path.name}; it is not a run folder "
                         f"train.py made ({what})")
    try:
        value = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"--resume: {path} is not valid YAML: {err}") from err
    if not isinstance(value, dict):
        raise ValueError(f"--resume: {path} must hold a mapping, got {type(value).__name__}")
    return value


def _plan_resume(args: TrainArgs) -> _Plan:
    target = Path(args.resume)
    if target.is_dir():
        run, explicit = target, None
    elif target.suffix == ".zip" and target.is_file():
        run, explicit = runs.run_folder_of(target), target
    else:
        raise ValueError(f"--resume must be a run folder or a model .zip of one, got {target}")
    config = _read_yaml(run / "config.yml", "the hyperparameters it was trained with")
    recorded = _read_yaml(run / "args.yml", "the arguments it was started with")
    rec = {k: recorded.get(k, v) for k, v in DEFAULTS.items()}
    rec["backend"] = recorded.get("backend") or "sb3"  # runs before SBX record none
    rec_env_kwargs = dict(recorded.get("env_kwargs") or {})
    where = str(run / "config.yml")
    params = hp.Hyperparams.from_config(config, where)
    try:
        hp.check_algo(rec["algo"], rec["backend"])
    except ValueError as err:
        raise ValueError(f"--resume: {run / 'args.yml'} records algo {rec['algo']!r} on "
                         f"backend {rec['backend']!r}: {err}") from None
    hp.check(params, rec["algo"], where, rec["backend"])
    _check_env_id(rec["env"])

    def contradiction(flag: str, given: Any, runs: Any, source: str) -> ValueError:
        return ValueError(f"--resume {run}: {flag} is {given!r} but the run's is {runs!r} "
                          f"({source}); leave {flag} out to resume with the run's value, or "
                          "start a new run without --resume")

    for name, flag in (("env", "--env"), ("algo", "--algo"), ("backend", "--backend"),
                       ("seed", "--seed"),
                       ("eval_freq", "--eval-freq"), ("eval_episodes", "--eval-episodes"),
                       ("checkpoint_freq", "--checkpoint-freq")):
        given = getattr(args, name)
        if given is not None and given != rec[name]:
            raise contradiction(flag, given, rec[name], "args.yml")
    if args.n_envs is not None and args.n_envs != params.n_envs:
        raise contradiction("--n-envs", args.n_envs, params.n_envs, "config.yml n_envs")
    for key, value in args.env_kwargs.items():
        if key not in params.env_kwargs:
            raise ValueError(f"--resume {run}: --env-kwargs {key}={value!r} but the run was "
                             f"trained without {key} (the env's default; config.yml "
                             "env_kwargs); leave it out to resume with the run's env kwargs, "
                             "or start a new run without --resume")
        if _plain(value) != params.env_kwargs[key]:
            raise contradiction(f"--env-kwargs {key}", value, params.env_kwargs[key],
                                "config.yml env_kwargs")
    if args.run_dir is not None and Path(args.run_dir).resolve() != run.resolve().parent.parent:
        raise contradiction("--run-dir", args.run_dir, str(run.parent.parent),
                            "the folder the run is in")
    if args.hyperparams is not None:
        _compare_hyperparams(run, Path(args.hyperparams), rec, rec_env_kwargs,
                             recorded.get("n_envs"), params)

    normalizes = params.normalize is not None
    newest, incomplete = runs.newest_state(run, normalizes)
    if explicit is not None:
        steps = runs.num_timesteps(explicit)
        stats = vecnormalize_for(explicit)
        if normalizes and stats is None:
            raise ValueError(f"--resume {explicit}: the run normalises observations but "
                             f"{runs.stats_path_for(explicit)} (the statistics saved with "
                             "that model) does not exist")
        state = State(steps, explicit, stats)
        if newest is not None and newest.steps > steps and newest.model != explicit:
            raise ValueError(f"--resume {explicit}: the run has a newer state, {newest.model} "
                             f"at {newest.steps} steps against {steps}; resume the run folder "
                             f"(train.py --resume {run}) to continue from its newest state, or "
                             "copy the run and delete the newer files there to branch off")
    else:
        state = newest
    start = state.steps if state is not None else 0

    total = params.n_timesteps
    extend_from = None
    if args.timesteps is not None and args.timesteps != total:
        if args.timesteps < start:
            raise ValueError(f"--resume {run}: --timesteps {args.timesteps} is below the "
                             f"{start} steps the run has already trained "
                             f"({state.model if state else ''})")
        if args.timesteps < total:
            raise ValueError(f"--resume {run}: --timesteps {args.timesteps} is below the run's "
                             f"total of {total} steps (config.yml n_timesteps); on --resume "
                             "--timesteps may only extend the run to a larger total")
        extend_from, total = total, args.timesteps

    history = runs.EvalHistory.load(run / "evaluations.npz")
    kept = history.up_to(start)
    resolved = dataclasses.replace(
        args, env=rec["env"], algo=rec["algo"], backend=rec["backend"], seed=rec["seed"],
        n_envs=params.n_envs,
        env_kwargs=dict(params.env_kwargs), run_dir=str(run.parent.parent),
        eval_freq=rec["eval_freq"], eval_episodes=rec["eval_episodes"],
        checkpoint_freq=rec["checkpoint_freq"])
    _check_counts(resolved)
    return _Plan(args=resolved, params=params, config=config, total=total, run=run,
                 state=state, history=kept, history_dropped=len(history) - len(kept),
                 extend_from=extend_from, orphans=runs.orphans_after(run, start),
                 skipped=[s.model for s in incomplete])


def _compare_hyperparams(run: Path, path: Path, rec: dict[str, Any],
                         rec_env_kwargs: dict[str, Any], rec_n_envs: Any,
                         params: hp.Hyperparams) -> None:
    """--hyperparams given on resume must hold the run's hyperparameters (its total aside)."""
    given = hp.load(rec["algo"], rec["env"], path, rec["backend"])
    flag = f"--hyperparams {path}"
    pairs = [("policy", given.policy, params.policy),
             ("normalize", given.normalize, params.normalize),
             ("policy_kwargs", given.policy_kwargs, params.policy_kwargs)]
    if rec_n_envs is None:
        pairs.append(("n_envs", given.n_envs, params.n_envs))
    for key in sorted(set(given.algo_kwargs) | set(params.algo_kwargs)):
        pairs.append((key, given.algo_kwargs.get(key, "<unset>"),
                      params.algo_kwargs.get(key, "<unset>")))
    for key, value in given.env_kwargs.items():
        if key not in rec_env_kwargs:
            pairs.append((f"env_kwargs {key}", value, params.env_kwargs.get(key, "<unset>")))
    for key, value, theirs in pairs:
        if _plain(value) != _plain(theirs):
            raise ValueError(f"--resume {run}: {flag} has {key} {_plain(value)!r} but the "
                             f"run's is {_plain(theirs)!r} (config.yml); leave --hyperparams out "
                             "to resume with the run's hyperparameters, or start a new run "
                             "without --resume")


# ------------------------------------------------------------------------ building


def _make_envs(env_id: str, vec_env: str, n_envs: int, env_kwargs: dict, seed: int,
               sim_threads: int = 1):
    """``n_envs`` robots of ``env_id`` as an SB3 VecEnv, robot i seeded ``seed + i`` (the same
    episodes whichever ``vec_env``)."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if vec_env == "native":
        from husky_gym.training.sb3_vec_env import make_sb3_vec_env

        return make_sb3_vec_env(env_id, n_envs, seed=seed, env_kwargs=env_kwargs,
                                threads=sim_threads)

    import husky_gym  # noqa: F401  (registers the ids)

    vec_cls = SubprocVecEnv if vec_env == "subproc" else DummyVecEnv
    return make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs,
                        vec_env_cls=vec_cls)


def session_seed(seed: int, steps: int) -> int:
    """The seed of a session starting at ``steps``: the run's seed at step 0, else one drawn
    from (seed, steps), so a resumed session does not replay the episodes of the first."""
    if steps == 0:
        return seed
    return int(np.random.SeedSequence([seed, steps]).generate_state(1)[0] % (2**31 - 1))


def _check_model_zip(state: State, cls: type, env: Any, env_id: str) -> None:
    """ValueError saying what does not match, for a zip that cannot continue this run."""
    path = state.model
    data = runs.read_model_data(path)
    if data["num_timesteps"] != state.steps:
        raise ValueError(f"checkpoint {path} holds a model at {data['num_timesteps']} steps, "
                         f"not the {state.steps} its name says")
    policy_class = data["policy_class"]
    accepted = tuple(cls.policy_aliases.values())
    if not (isinstance(policy_class, type) and issubclass(policy_class, accepted)):
        name = getattr(policy_class, "__qualname__", repr(policy_class))
        module = getattr(policy_class, "__module__", "?")
        raise ValueError(f"checkpoint {path} is not a {cls.__name__} model: its policy is "
                         f"{module}.{name}, a {cls.__name__} model's is one of "
                         f"{sorted({c.__name__ for c in accepted})}")
    for what, model_space, env_space in (
            ("observation", data["observation_space"], env.observation_space),
            ("action", data["action_space"], env.action_space)):
        if model_space != env_space:
            raise ValueError(f"checkpoint {path} does not fit {env_id}: {what} space "
                             f"{_describe_space(model_space, env_space)} of the model vs "
                             f"{_describe_space(env_space, model_space)} of the env")


def _describe_space(space: Any, other: Any) -> str:
    """A Box as ``Box(low, high, shape, dtype)``, its bounds elided unless uniform; where the
    two spaces differ only in their bounds, the indices where they do."""
    from gymnasium import spaces

    if not isinstance(space, spaces.Box):
        return str(space)

    def bound(values: np.ndarray) -> str:
        flat = np.unique(values)
        return f"{flat[0]}" if flat.size == 1 else "..."

    text = f"Box({bound(space.low)}, {bound(space.high)}, {space.shape}, {space.dtype})"
    if isinstance(other, spaces.Box) and other.shape == space.shape:
        differ = np.flatnonzero((space.low != other.low) | (space.high != other.high))
        if differ.size:
            text += f" (bounds differ at indices {differ[:10].tolist()})"
    return text


def _load_stats(path: Path, venv: Any, env_id: str) -> Any:
    import pickle

    from stable_baselines3.common.vec_env import VecNormalize

    try:
        with open(path, "rb") as f:
            stats = pickle.load(f)
    except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ImportError,
            IndexError, TypeError, ValueError) as err:
        raise ValueError(f"statistics file {path} is not a VecNormalize pickle "
                         f"({type(err).__name__}: {err})") from err
    if not isinstance(stats, VecNormalize):
        raise ValueError(f"statistics file {path} holds a {type(stats).__name__}, not "
                         "VecNormalize statistics")
    shape = getattr(stats.observation_space, "shape", None)
    if shape != venv.observation_space.shape:
        raise ValueError(f"statistics {path} do not fit {env_id}: observation shape {shape} "
                         f"of the statistics vs {venv.observation_space.shape} of the env")
    stats.set_venv(venv)
    return stats


def _build(plan: _Plan) -> tuple[Any, Any, Any]:
    """(model, training env, evaluation env) for the plan, or ValueError; writes nothing."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecNormalize

    args, params = plan.args, plan.params
    cls = hp.algo_class(args.algo, args.backend)
    try:
        gym.make(args.env, **params.env_kwargs).close()  # bad env kwargs fail here
    except TypeError as err:
        raise ValueError(f"env kwargs {params.env_kwargs} do not make {args.env}: {err}") \
            from err
    start = plan.state.steps if plan.state is not None else 0
    seed = session_seed(args.seed, start)
    env = _make_envs(args.env, args.vec_env, params.n_envs, params.env_kwargs, seed,
                     args.sim_threads)
    # The native vector env runs an evaluation's episodes side by side (up to 16 at once).
    eval_robots = min(args.eval_episodes, _MAX_EVAL_ROBOTS) if args.vec_env == "native" else 1
    eval_env = _make_envs(args.env, args.vec_env, eval_robots,
                          without_curriculum(params.env_kwargs), seed + _EVAL_SEED_OFFSET,
                          args.sim_threads)
    try:
        if params.normalize is not None:
            if plan.state is not None:
                env = _load_stats(plan.state.stats, env, args.env)
            else:
                env = VecNormalize(env, gamma=params.algo_kwargs.get("gamma", 0.99),
                                   **params.normalize)
            eval_env = VecNormalize(eval_env, training=False, norm_reward=False,
                                    **{k: v for k, v in params.normalize.items()
                                       if k != "norm_reward"})
        if plan.state is not None:
            _check_model_zip(plan.state, cls, env, args.env)
            try:
                model = cls.load(str(plan.state.model), env=env, device=args.device)
            except (ValueError, KeyError, RuntimeError, EOFError) as err:
                raise ValueError(f"checkpoint {plan.state.model} cannot be loaded as a "
                                 f"{cls.__name__} model for {args.env}: {err}") from err
            model.set_random_seed(seed)
            model.verbose = args.verbose
        else:
            where = (str(plan.run / "config.yml") if plan.run is not None else
                     f"{args.hyperparams or hp.default_path(args.algo, args.backend)}: "
                     f"{args.env}")
            try:
                model = cls(params.policy, env, seed=seed, device=args.device,
                            verbose=args.verbose, policy_kwargs=params.policy_kwargs or None,
                            **params.algo_kwargs)
            except (TypeError, ValueError, AssertionError) as err:
                raise ValueError(f"{where}: the hyperparameters do not make a "
                                 f"{cls.__name__} model: {err}") from err
    except BaseException:
        env.close()
        eval_env.close()
        raise
    return model, env, eval_env


# ------------------------------------------------------------------------ training


class _StopOnSigint:
    """While active, the first SIGINT asks training to stop at the next rollout boundary;
    a second one raises KeyboardInterrupt (stop at once); during saving SIGINT waits."""

    def __init__(self) -> None:
        self.requested = False
        self.saving = False
        self._previous: Any = None
        self._installed = False

    def __enter__(self) -> _StopOnSigint:
        try:
            self._previous = signal.signal(signal.SIGINT, self._handle)
            self._installed = True
        except ValueError:  # not the main thread: Ctrl-C cannot reach this thread anyway
            pass
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, self._previous)

    def _handle(self, signum: int, frame: Any) -> None:
        if self.saving:
            self.requested = True
            print("\nCtrl-C: writing the run's files, please wait", file=sys.stderr,
                  flush=True)
            return
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        print("\nCtrl-C: stopping at the end of this rollout to save the run (Ctrl-C again "
              "to stop at once without saving)", file=sys.stderr, flush=True)


def _resume_command(run: Path) -> str:
    return f"train.py --resume {shlex.quote(str(run))}"


def train(args: TrainArgs, command: str | None = None) -> Path:
    """Train (or resume) and return the run folder.

    Raises ValueError for bad input (nothing written), and :class:`TrainingInterrupted`
    after Ctrl-C (the state saved at a rollout boundary unless Ctrl-C came twice).
    """
    _check_counts(args)
    _limit_xla_threads(args.threads)  # before anything runs on JAX (planning may import it)
    plan = _plan_resume(args) if args.resume else _plan_new(args)
    args = plan.args
    import torch

    torch.set_num_threads(args.threads)
    model, env, eval_env = _build(plan)
    try:
        if plan.run is not None and plan.total <= model.num_timesteps:
            return _finish(plan, model)
        with _StopOnSigint() as stop:
            stop.saving = True  # Ctrl-C while the folder is written takes effect after it
            run = _prepare_folder(plan, command)
            stop.saving = False
            if stop.requested:
                print(f"\ninterrupted before training; continue with: "
                      f"{_resume_command(run)}", flush=True)
                raise TrainingInterrupted(run, model.num_timesteps, None)
            return _learn(plan, run, model, env, eval_env, stop)
    finally:
        env.close()
        eval_env.close()


def _limit_xla_threads(threads: int) -> None:
    """With ``--threads 1``, XLA's CPU work on one thread too (SBX), unless XLA_FLAGS is set;
    XLA reads the flags when its CPU backend starts, so one started before keeps its own."""
    import os

    if threads == 1 and "XLA_FLAGS" not in os.environ:
        os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false"


def _prepare_folder(plan: _Plan, command: str | None) -> Path:
    """Make the run folder or bring the resumed one up to the plan; the first writes."""
    args = plan.args
    line = command or " ".join(shlex.quote(a) for a in sys.argv)
    if plan.run is None:
        run = new_run_folder(Path(args.run_dir), hp.run_kind(args.algo, args.backend), args.env)
        (run / "checkpoints").mkdir(exist_ok=True)
        runs.write_text(run / "config.yml",
                             yaml.safe_dump(_plain(plan.config), sort_keys=False))
        runs.write_text(run / "args.yml",
                             yaml.safe_dump(_plain(dataclasses.asdict(args)), sort_keys=False))
        runs.append_line(run / "command.txt", line)
        return run
    run = plan.run
    (run / "checkpoints").mkdir(exist_ok=True)
    runs.remove_temporary_files(run)
    for orphan in plan.orphans:
        if orphan.is_file():
            orphan.unlink()
            print(f"removed {orphan}: a checkpoint file without its pair, left by a stopped "
                  "save")
    for model in plan.skipped:
        if model.is_file():
            print(f"not resuming from {model}: the statistics saved with it "
                  f"({runs.stats_path_for(model).name}) are missing; this session "
                  "overwrites it when it saves")
    if plan.history_dropped:
        if len(plan.history):
            plan.history.save(run / "evaluations.npz")
        else:
            (run / "evaluations.npz").unlink()
    if plan.extend_from is not None:
        path = run / "config.yml"
        text, n = re.subn(r"(?m)^n_timesteps: .*$", f"n_timesteps: {plan.total}",
                          path.read_text(), count=1)
        if n != 1:
            raise ValueError(f"{path} has no top-level n_timesteps line to extend")
        runs.write_text(path, text)
        print(f"extending {run} from {plan.extend_from} to {plan.total} steps "
              "(config.yml n_timesteps)")
    runs.append_line(run / "command.txt", line)
    return run


def _learn(plan: _Plan, run: Path, model: Any, env: Any, eval_env: Any,
           stop: _StopOnSigint) -> Path:
    from stable_baselines3.common.callbacks import CallbackList, ProgressBarCallback

    from husky_gym.training.callbacks import (
        EnvSignalsCallback,
        RolloutCheckpointCallback,
        RunEvalCallback,
        StopTraining,
        save_checkpoint,
    )
    from husky_gym.training.progress import ProgressLogCallback

    args = plan.args
    start = model.num_timesteps
    remaining = plan.total - start
    if args.verbose and plan.run is not None:
        origin = plan.state.model if plan.state is not None else "scratch (no saved model yet)"
        print(f"resuming {run} at step {start} (total {plan.total}) from {origin}"
              + (f" ({plan.history_dropped} later evaluations dropped)"
                 if plan.history_dropped else ""))
    best = run / "best_model.zip"
    if plan.run is not None and best.is_file():
        try:
            best_steps = runs.num_timesteps(best)
        except ValueError:
            best_steps = -1
        if best_steps > start and args.verbose:
            print(f"{best} comes from step {best_steps}, after the resumed step; the first "
                  f"evaluation above the kept best ({plan.history.best_mean_reward:.2f}) "
                  "replaces it")
    callbacks = [
        RolloutCheckpointCallback(run, args.checkpoint_freq, lambda: stop.requested,
                                  verbose=args.verbose),
        RunEvalCallback(eval_env, run, args.eval_freq, plan.params.n_envs, args.eval_episodes,
                        history=plan.history, verbose=args.verbose),
        EnvSignalsCallback(),
    ]
    progress = ProgressBarCallback() if args.progress_bar else None
    if progress is not None:
        callbacks.append(progress)
    else:
        evaluator = callbacks[1]
        callbacks.append(ProgressLogCallback(
            plan.total, PROGRESS_INTERVAL_S,
            eval_return=lambda: evaluator.last_eval_return))
    model.tensorboard_log = str(run / "tb")
    try:
        model.learn(remaining, callback=CallbackList(callbacks),
                    reset_num_timesteps=False, tb_log_name=args.algo)
    except StopTraining:
        _close_progress(progress)
        stop.saving = True
        saved = _save_final(model, run, save_checkpoint)
        print(f"\ninterrupted at step {model.num_timesteps}; saved {saved}. "
              f"Continue with: {_resume_command(run)}", flush=True)
        raise TrainingInterrupted(run, model.num_timesteps, saved) from None
    except KeyboardInterrupt:
        _close_progress(progress)
        newest, _ = runs.newest_state(run, plan.params.normalize is not None)
        kept = f"{newest.model} ({newest.steps} steps)" if newest else "none yet"
        print(f"\nstopped at once at step {model.num_timesteps} without saving; the "
              f"run's newest saved state: {kept}. Continue with: {_resume_command(run)}",
              flush=True)
        raise TrainingInterrupted(run, model.num_timesteps, None) from None
    except Exception:
        _close_progress(progress)
        print(f"\ntraining failed at step {model.num_timesteps}; nothing was saved since "
              f"the run's newest checkpoint. Continue with: {_resume_command(run)}",
              file=sys.stderr, flush=True)
        raise
    stop.saving = True
    _save_final(model, run, save_checkpoint)
    if stop.requested:
        print(f"\nCtrl-C came as the run finished: its {model.num_timesteps} steps are "
              "trained and saved", flush=True)
        raise TrainingInterrupted(run, model.num_timesteps, run / "model.zip")
    return run


def _finish(plan: _Plan, model: Any) -> Path:
    """A resumed run with nothing left to train: model.zip brought up to its newest state
    if a stopped save left it behind, nothing else written."""
    from husky_gym.training.callbacks import save_checkpoint

    run, steps = plan.run, model.num_timesteps
    final = run / "model.zip"
    if not final.is_file() or runs.num_timesteps(final) != steps:
        _save_final(model, run, save_checkpoint)
    print(f"{run} has trained {steps} steps, its total is {plan.total}: nothing to train "
          "(give --timesteps above the total to extend it)")
    return run


def _close_progress(progress: Any) -> None:
    if progress is not None and hasattr(progress, "pbar"):
        progress.pbar.close()


def _save_final(model: Any, run: Path, save_checkpoint: Any) -> Path:
    """The state as a checkpoint (which resume prefers, paired by name), then as model.zip
    with vecnormalize.pkl (statistics first)."""
    path = save_checkpoint(model, run)
    stats = model.get_vec_normalize_env()
    if stats is not None:
        runs.save_stats(stats, run / "vecnormalize.pkl")
    runs.save_model(model, run / "model.zip")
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
    namespace = build_parser().parse_args(argv)
    from husky_gym.training import rllib_backend

    if namespace.backend == "rllib" or rllib_backend.is_rllib_run(namespace.resume):
        rllib_backend.main(namespace)  # train.py --backend rllib; docs/distributed.md
        return
    given = [f"--{n.replace('_', '-')}" for n in _RLLIB_FLAGS if getattr(namespace, n) is not None]
    if given:
        sys.exit(f"train.py: error: {', '.join(given)} apply to --backend rllib only")
    args = parse_args(argv)
    try:
        run = train(args)
    except ValueError as err:
        sys.exit(f"train.py: error: {err}")
    except TrainingInterrupted:
        raise SystemExit(130) from None
    except KeyboardInterrupt:
        print("\ninterrupted before training started; nothing was saved", file=sys.stderr)
        raise SystemExit(130) from None
    print(f"run folder: {run}")
