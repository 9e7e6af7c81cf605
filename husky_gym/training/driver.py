"""The one training driver: train.py's command line, the plan, the run folder, resuming,
signals and the messages, for every backend.

A backend (``husky_gym.training.backend``: stable-baselines3 on torch, SBX on JAX, Ray RLlib)
builds the model and learns; everything a user sees besides is written here once, so a flag
means the same on every backend or is refused by name where a backend lacks it.

A run folder (``runs/<kind>/<env>_<n>/``, ``husky_gym.runs``; kind ``ppo``, ``sbx-tqc``,
``rllib-ppo``, ...) holds the final and best models, checkpoints, the evaluation history, the
configuration it was started with and TensorBoard logs. Every file is written atomically, so a
run killed at any moment resumes from its newest checkpoint. Ctrl-C saves at the end of the
current rollout (an RLlib iteration) and exits with status 130. ``--resume RUN`` continues a
run exactly as it was recorded; flags that would change its results must agree with it.
Nothing is written before the whole set-up (hyperparameters, env kwargs, the model to resume)
has been checked. The docs' Training page has the file table, the resume rules and every flag.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import shlex
import sys
from pathlib import Path
from typing import Any

import yaml

from husky_gym import runs
from husky_gym.envs.kwargs import parse_env_kwargs
from husky_gym.training import hyperparams as hp
from husky_gym.training.backend import (
    PROGRESS_INTERVAL_S,
    Backend,
    Plan,
    StopOnSigint,
    TrainArgs,
    TrainingInterrupted,
    resume_command,
    session_seed,
)

__all__ = ["DEFAULTS", "Plan", "StopOnSigint", "TrainArgs", "TrainingInterrupted", "main",
           "parse_args", "plain", "session_seed", "train"]

# The defaults of the arguments a run records; on --resume the run's own values replace them.
DEFAULTS: dict[str, Any] = {"env": "HuskyNarrowPath-v1", "algo": "ppo", "seed": 0,
                            "run_dir": "runs", "eval_freq": 20_000, "eval_episodes": 5,
                            "checkpoint_freq": 50_000}
_COUNTS = ("timesteps", "n_envs", "eval_freq", "eval_episodes", "checkpoint_freq", "threads",
           "sim_threads", "envs_per_runner")
_NATURALS = ("seed", "num_env_runners", "num_learners")
VEC_ENVS = ("native", "dummy", "subproc")
BACKENDS = ("sb3", "sbx", "rllib")


def get_backend(name: str) -> Backend:
    """The backend called ``name`` (its module is imported here, so a backend's libraries load
    only when it trains)."""
    if name in ("sb3", "sbx"):
        from husky_gym.training.sb3 import SB3Backend

        return SB3Backend(name)
    if name == "rllib":
        from husky_gym.training.rllib import RLlibBackend

        return RLlibBackend()
    raise ValueError(f"--backend must be one of {BACKENDS}, got {name!r}")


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
                     sim_threads=a.sim_threads, num_env_runners=a.num_env_runners,
                     envs_per_runner=a.envs_per_runner, num_learners=a.num_learners,
                     address=a.address)




# ------------------------------------------------------------------------ planning


def check_args(args: TrainArgs) -> None:
    """ValueError naming the flag for a count, seed or choice out of range."""
    for name in _COUNTS:
        value = getattr(args, name)
        if value is None and name != "threads":
            continue
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be an integer >= 1, "
                             f"got {value!r}")
    for name in _NATURALS:
        value = getattr(args, name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                  or value < 0):
            raise ValueError(f"--{name.replace('_', '-')} must be an integer >= 0, "
                             f"got {value!r}")
    if args.vec_env not in VEC_ENVS:
        raise ValueError(f"--vec-env must be one of {VEC_ENVS}, got {args.vec_env!r}")
    if args.algo is not None and args.algo not in hp.ALGOS:
        raise ValueError(f"--algo must be one of {hp.ALGOS}, got {args.algo!r}")
    if args.backend is not None and args.backend not in BACKENDS:
        raise ValueError(f"--backend must be one of {BACKENDS}, got {args.backend!r}")


def check_env_id(env_id: str) -> None:
    """ValueError for an unknown env id."""
    import gymnasium as gym

    import husky_gym  # noqa: F401  (registers the ids)

    if env_id not in gym.registry:
        raise ValueError(f"unknown env id {env_id!r}; Husky ids: "
                         f"{sorted(k for k in gym.registry if k.startswith('Husky'))}")


def check_env(env_id: str, env_kwargs: dict[str, Any]) -> None:
    """ValueError for an unknown env id or kwargs that do not make the env."""
    import gymnasium as gym

    check_env_id(env_id)
    try:
        gym.make(env_id, **env_kwargs).close()
    except TypeError as err:
        raise ValueError(f"env kwargs {env_kwargs} do not make {env_id}: {err}") from err


def round_trip(config: dict[str, Any]) -> dict[str, Any]:
    """The config as config.yml will hold it (tuples as lists, numpy scalars as numbers)."""
    return yaml.safe_load(yaml.safe_dump(plain(config), sort_keys=False))


def plan_new(args: TrainArgs) -> Plan:
    resolved = dataclasses.replace(args, **{k: v for k, v in DEFAULTS.items()
                                            if getattr(args, k) is None})
    resolved.backend = resolved.backend or hp.default_backend(resolved.algo)
    backend = get_backend(resolved.backend)
    backend.check_flags(resolved)
    try:
        backend.check_algo(resolved.algo)
    except ValueError as err:
        raise ValueError(f"--algo {resolved.algo} --backend {resolved.backend}: {err}") \
            from None
    check_env_id(resolved.env)
    hp_path = Path(resolved.hyperparams) if resolved.hyperparams else None
    params = hp.load(resolved.algo, resolved.env, hp_path, backend.hp_backend)
    where = f"{hp_path or hp.default_path(resolved.algo, backend.hp_backend)}: {resolved.env}"
    resolved = backend.layout(resolved, params.n_envs)
    config = {**dataclasses.asdict(params),
              "env_kwargs": {**params.env_kwargs, **resolved.env_kwargs},
              "n_envs": backend.robots(resolved) or resolved.n_envs or params.n_envs,
              "n_timesteps": resolved.timesteps or params.n_timesteps}
    config = round_trip({**config, **backend.settings(params, config["n_envs"], where)})
    params = hp.Hyperparams.from_config(_hyperparams_of(config), "config")
    check_env(resolved.env, params.env_kwargs)
    return Plan(args=resolved, backend=backend, params=params, config=config,
                total=params.n_timesteps)


def _hyperparams_of(config: dict[str, Any]) -> dict[str, Any]:
    """The Hyperparams fields of a config (a backend's own settings sit beside them)."""
    names = {f.name for f in dataclasses.fields(hp.Hyperparams)}
    return {k: v for k, v in config.items() if k in names}


def _read_record(path: Path, what: str) -> dict[str, Any]:
    if not path.is_file():
        raise ValueError(f"--resume: {path.parent} has no {path.name}; it is not a run folder "
                         f"train.py made ({what})")
    record = runs.read_yaml(path, "--resume:")
    if not record:
        raise ValueError(f"--resume: {path} is empty; it should hold {what}")
    return record


def plan_resume(args: TrainArgs) -> Plan:
    target = Path(args.resume)
    if not target.exists():
        raise ValueError(f"--resume must be a run folder or a model .zip of one, got {target}")
    run = runs.run_folder_of(target)
    explicit = None if target.resolve() == run.resolve() else target
    config = _read_record(run / runs.CONFIG_FILE, "the hyperparameters it was trained with")
    recorded = _read_record(run / runs.ARGS_FILE, "the arguments it was started with")
    rec = {k: recorded.get(k, v) for k, v in DEFAULTS.items()}
    rec["backend"] = recorded.get("backend") or "sb3"  # runs before SBX record none
    if rec["backend"] not in BACKENDS:
        raise ValueError(f"--resume: {run / runs.ARGS_FILE} records backend "
                         f"{rec['backend']!r}; train.py has {BACKENDS}")
    backend = get_backend(rec["backend"])
    rec_env_kwargs = dict(recorded.get("env_kwargs") or {})
    where = str(run / runs.CONFIG_FILE)
    params = hp.Hyperparams.from_config(_hyperparams_of(config), where)
    try:
        backend.check_algo(rec["algo"])
    except ValueError as err:
        raise ValueError(f"--resume: {run / runs.ARGS_FILE} records algo {rec['algo']!r} on "
                         f"backend {rec['backend']!r}: {err}") from None
    hp.check(params, rec["algo"], where, backend.hp_backend)
    backend.check_resumed_config(config, where)
    check_env_id(rec["env"])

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
    backend.check_flags(dataclasses.replace(args, backend=rec["backend"]))
    if args.n_envs is not None and args.n_envs != params.n_envs:
        raise contradiction("--n-envs", args.n_envs, params.n_envs, "config.yml n_envs")
    for key, value in args.env_kwargs.items():
        if key not in params.env_kwargs:
            raise ValueError(f"--resume {run}: --env-kwargs {key}={value!r} but the run was "
                             f"trained without {key} (the env's default; config.yml "
                             "env_kwargs); leave it out to resume with the run's env kwargs, "
                             "or start a new run without --resume")
        if plain(value) != params.env_kwargs[key]:
            raise contradiction(f"--env-kwargs {key}", value, params.env_kwargs[key],
                                "config.yml env_kwargs")
    if args.run_dir is not None and Path(args.run_dir).resolve() != run.resolve().parent.parent:
        raise contradiction("--run-dir", args.run_dir, str(run.parent.parent),
                            "the folder the run is in")
    if args.hyperparams is not None:
        _compare_hyperparams(run, backend, Path(args.hyperparams), rec, rec_env_kwargs,
                             recorded.get("n_envs"), params)

    point = backend.resume_point(run, explicit, params)
    start = point.steps

    total = params.n_timesteps
    extend_from = None
    if args.timesteps is not None and args.timesteps != total:
        if args.timesteps < start:
            raise ValueError(f"--resume {run}: --timesteps {args.timesteps} is below the "
                             f"{start} steps the run has already trained "
                             f"({point.path or ''})")
        if args.timesteps < total:
            raise ValueError(f"--resume {run}: --timesteps {args.timesteps} is below the run's "
                             f"total of {total} steps (config.yml n_timesteps); on --resume "
                             "--timesteps may only extend the run to a larger total")
        extend_from, total = total, args.timesteps

    history = runs.EvalHistory.load(run / runs.EVALUATIONS_FILE)
    kept = history.up_to(start)
    resolved = dataclasses.replace(
        args, env=rec["env"], algo=rec["algo"], backend=rec["backend"], seed=rec["seed"],
        n_envs=params.n_envs if backend.has_n_envs else None,
        env_kwargs=dict(params.env_kwargs), run_dir=str(run.parent.parent),
        eval_freq=rec["eval_freq"], eval_episodes=rec["eval_episodes"],
        checkpoint_freq=rec["checkpoint_freq"])
    resolved = backend.resumed_layout(resolved, recorded, params.n_envs)
    check_args(resolved)
    check_env(resolved.env, params.env_kwargs)
    return Plan(args=resolved, backend=backend, params=params, config=config, total=total,
                run=run, resume=point, history=kept, history_dropped=len(history) - len(kept),
                extend_from=extend_from)


def _compare_hyperparams(run: Path, backend: Backend, path: Path, rec: dict[str, Any],
                         rec_env_kwargs: dict[str, Any], rec_n_envs: Any,
                         params: hp.Hyperparams) -> None:
    """--hyperparams given on resume must hold the run's hyperparameters (its total aside)."""
    given = hp.load(rec["algo"], rec["env"], path, backend.hp_backend)
    flag = f"--hyperparams {path}"
    pairs = [("policy", given.policy, params.policy),
             ("normalize", given.normalize, params.normalize),
             ("policy_kwargs", given.policy_kwargs, params.policy_kwargs)]
    if rec_n_envs is None and backend.has_n_envs:
        pairs.append(("n_envs", given.n_envs, params.n_envs))
    for key in sorted(set(given.algo_kwargs) | set(params.algo_kwargs)):
        pairs.append((key, given.algo_kwargs.get(key, "<unset>"),
                      params.algo_kwargs.get(key, "<unset>")))
    for key, value in given.env_kwargs.items():
        if key not in rec_env_kwargs:
            pairs.append((f"env_kwargs {key}", value, params.env_kwargs.get(key, "<unset>")))
    for key, value, theirs in pairs:
        if plain(value) != plain(theirs):
            raise ValueError(f"--resume {run}: {flag} has {key} {plain(value)!r} but the "
                             f"run's is {plain(theirs)!r} (config.yml); leave --hyperparams out "
                             "to resume with the run's hyperparameters, or start a new run "
                             "without --resume")




# ------------------------------------------------------------------------ the session


def train(args: TrainArgs, command: str | None = None, **backend_options: Any) -> Path:
    """Train (or resume) and return the run folder.

    Raises ValueError for bad input (nothing written), and :class:`TrainingInterrupted`
    after Ctrl-C (the state saved at a rollout boundary unless Ctrl-C came twice).
    ``backend_options`` go to the backend's session (RLlib: ``on_iteration``).
    """
    check_args(args)
    _limit_xla_threads(args.threads)  # before anything runs on JAX (planning may import it)
    plan = plan_resume(args) if args.resume else plan_new(args)
    import torch

    torch.set_num_threads(plan.args.threads)
    with plan.backend.session(plan, **backend_options) as session:
        if plan.run is not None and plan.total <= session.num_timesteps:
            session.finish(plan)
            print(f"{plan.run} has trained {session.num_timesteps} steps, its total is "
                  f"{plan.total}: nothing to train (give --timesteps above the total to "
                  "extend it)")
            return plan.run
        with StopOnSigint() as stop:
            stop.saving = True  # Ctrl-C while the folder is written takes effect after it
            run = prepare_folder(plan, command)
            stop.saving = False
            if stop.requested:
                print(f"\ninterrupted before training; continue with: {resume_command(run)}",
                      flush=True)
                raise TrainingInterrupted(run, session.num_timesteps, None)
            try:
                return session.learn(plan, run, stop)
            except TrainingInterrupted:
                raise
            except KeyboardInterrupt:  # Ctrl-C twice: stopped at once, nothing saved
                print(f"\nstopped at once at step {session.num_timesteps} without saving; the "
                      f"run's newest saved state: {_newest(plan, run)}. Continue with: "
                      f"{resume_command(run)}", flush=True)
                raise TrainingInterrupted(run, session.num_timesteps, None) from None
            except Exception:
                print(f"\ntraining failed at step {session.num_timesteps}; nothing was saved "
                      f"since the run's newest checkpoint. Continue with: "
                      f"{resume_command(run)}", file=sys.stderr, flush=True)
                raise


def _newest(plan: Plan, run: Path) -> str:
    """The run's newest saved state, for a message."""
    try:
        point = plan.backend.resume_point(run, None, plan.params)
    except ValueError as err:
        return f"unreadable ({err})"
    return f"{point.path} ({point.steps} steps)" if point.path else "none yet"


def _limit_xla_threads(threads: int) -> None:
    """With ``--threads 1``, XLA's CPU work on one thread too (SBX), unless XLA_FLAGS is set;
    XLA reads the flags when its CPU backend starts, so one started before keeps its own."""
    import os

    if threads == 1 and "XLA_FLAGS" not in os.environ:
        os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false"


def prepare_folder(plan: Plan, command: str | None) -> Path:
    """Make the run folder or bring the resumed one up to the plan; the first writes."""
    args = plan.args
    line = command or " ".join(shlex.quote(a) for a in sys.argv)
    if plan.run is None:
        run = runs.new_run_folder(Path(args.run_dir), plan.backend.run_kind(args.algo),
                                  args.env)
        (run / runs.CHECKPOINTS_DIR).mkdir(exist_ok=True)
        runs.write_text(run / runs.CONFIG_FILE,
                        yaml.safe_dump(plain(plan.config), sort_keys=False))
        runs.write_text(run / runs.ARGS_FILE,
                        yaml.safe_dump(plain(dataclasses.asdict(args)), sort_keys=False))
        runs.append_line(run / runs.COMMAND_FILE, line)
        return run
    run = plan.run
    (run / runs.CHECKPOINTS_DIR).mkdir(exist_ok=True)
    runs.remove_temporary_files(run)
    for orphan in plan.resume.orphans:
        if orphan.is_file():
            orphan.unlink()
            print(f"removed {orphan}: a checkpoint file without its pair, left by a stopped "
                  "save")
    for model in plan.resume.skipped:
        if model.is_file():
            print(f"not resuming from {model}: the statistics saved with it "
                  f"({runs.stats_path_for(model).name}) are missing; this session "
                  "overwrites it when it saves")
    if plan.history_dropped:
        if len(plan.history):
            plan.history.save(run / runs.EVALUATIONS_FILE)
        else:
            (run / runs.EVALUATIONS_FILE).unlink()
    if plan.extend_from is not None:
        path = run / runs.CONFIG_FILE
        text, n = re.subn(r"(?m)^n_timesteps: .*$", f"n_timesteps: {plan.total}",
                          path.read_text(), count=1)
        if n != 1:
            raise ValueError(f"{path} has no top-level n_timesteps line to extend")
        runs.write_text(path, text)
        print(f"extending {run} from {plan.extend_from} to {plan.total} steps "
              "(config.yml n_timesteps)")
    runs.append_line(run / runs.COMMAND_FILE, line)
    return run


def plain(value: Any) -> Any:
    """Tuples to lists and numpy scalars to floats, for YAML."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "item"):
        return value.item()
    return value


def main(argv: list[str] | None = None) -> None:
    """train.py."""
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
