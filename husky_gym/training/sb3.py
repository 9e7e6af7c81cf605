"""The stable-baselines3 backend (torch) and the SBX backend (JAX, the ``jax`` extra): one
API, so one implementation; they differ in the classes (``hyperparams.algo_class``) and the
hyperparameter files (``hyperparams/<algo>.yml``, ``hyperparams/sbx/<algo>.yml``).

A session is the model, its training VecEnv (the native vector env by default, SB3's
DummyVecEnv or SubprocVecEnv with ``--vec-env``) wrapped in VecNormalize when the run
normalises, and an evaluation VecEnv; it learns through SB3's ``learn`` with the callbacks of
``husky_gym.training.callbacks`` (checkpoints at rollout boundaries, evaluations, the env's
signals) and a progress bar or progress lines.
"""

from __future__ import annotations

import contextlib
import pickle
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from husky_gym import runs
from husky_gym.envs.config import without_curriculum
from husky_gym.training import hyperparams as hp
from husky_gym.training.backend import (
    EVAL_SEED_OFFSET,
    MAX_EVAL_ROBOTS,
    PROGRESS_INTERVAL_S,
    Backend,
    Plan,
    ResumePoint,
    StopOnSigint,
    TrainingInterrupted,
    resume_command,
    session_seed,
)


class SB3Backend(Backend):
    """``sb3`` (stable-baselines3: PPO, SAC) or ``sbx`` (SBX: SAC, TQC, CrossQ)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.algos = hp.BACKEND_ALGOS[name]
        self.hp_backend = name

    def run_kind(self, algo: str) -> str:
        return hp.run_kind(algo, self.name)

    def check_algo(self, algo: str) -> None:
        hp.check_algo(algo, self.name)

    def resume_point(self, run: Path, explicit: Path | None,
                     params: hp.Hyperparams) -> ResumePoint:
        normalizes = params.normalize is not None
        newest, incomplete = runs.newest_state(run, normalizes)
        if explicit is not None:
            if explicit.suffix != ".zip" or not explicit.is_file():
                raise ValueError(f"--resume must be a run folder or a model .zip of one, got "
                                 f"{explicit}")
            steps = runs.num_timesteps(explicit)
            stats = runs.vecnormalize_for(explicit)
            if normalizes and stats is None:
                raise ValueError(f"--resume {explicit}: the run normalises observations but "
                                 f"{runs.stats_path_for(explicit)} (the statistics saved with "
                                 "that model) does not exist")
            state = runs.State(steps, explicit, stats)
            if newest is not None and newest.steps > steps and newest.model != explicit:
                raise ValueError(f"--resume {explicit}: the run has a newer state, "
                                 f"{newest.model} at {newest.steps} steps against {steps}; "
                                 f"resume the run folder (train.py --resume {run}) to continue "
                                 "from its newest state, or copy the run and delete the newer "
                                 "files there to branch off")
        else:
            state = newest
        start = state.steps if state is not None else 0
        return ResumePoint(steps=start, path=state.model if state else None,
                           stats=state.stats if state else None,
                           orphans=runs.orphans_after(run, start),
                           skipped=[s.model for s in incomplete])

    @contextlib.contextmanager
    def session(self, plan: Plan, **options: Any) -> Iterator[SB3Session]:
        if options:
            raise TypeError(f"the {self.name} backend takes no options, got {sorted(options)}")
        model, env, eval_env = _build(plan)
        try:
            yield SB3Session(model, env, eval_env)
        finally:
            env.close()
            eval_env.close()


@dataclass
class SB3Session:
    model: Any
    env: Any
    eval_env: Any

    @property
    def num_timesteps(self) -> int:
        return int(self.model.num_timesteps)

    def learn(self, plan: Plan, run: Path, stop: StopOnSigint) -> Path:
        return _learn(plan, run, self.model, self.eval_env, stop)

    def finish(self, plan: Plan) -> None:
        """model.zip brought up to the newest state if a stopped save left it behind."""
        final = plan.run / runs.MODEL_FILE
        if not final.is_file() or runs.num_timesteps(final) != self.num_timesteps:
            _save_final(self.model, plan.run)


def make_envs(env_id: str, vec_env: str, n_envs: int, env_kwargs: dict, seed: int,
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


def find_checkpoint(path: Path) -> tuple[Path, Path, Path | None]:
    """(run folder, model zip, its VecNormalize file or None) for a run folder (its newest
    saved state: the checkpoint with the most steps, or model.zip if that is newer) or a zip."""
    path = Path(path)
    if path.is_dir():
        normalizes = runs.run_normalizes(path)
        state, _ = runs.newest_state(path, normalizes)
        if state is None:
            raise ValueError(f"--resume: {path} holds no saved model yet (no checkpoints/ and "
                             "no model.zip)")
        return path, state.model, state.stats
    if path.suffix == ".zip" and path.is_file():
        return runs.run_folder_of(path), path, runs.vecnormalize_for(path)
    raise ValueError(f"--resume must be a run folder or a model .zip, got {path}")


def read_model_data(path: Path) -> dict[str, Any]:
    """The ``data`` entry of an SB3 (or SBX) zip, deserialised: spaces, policy class, steps."""
    from stable_baselines3.common.save_util import json_to_data

    try:
        with zipfile.ZipFile(path) as archive:
            text = archive.read("data").decode()
        data = json_to_data(text)
    except (zipfile.BadZipFile, KeyError, OSError, UnicodeDecodeError, ValueError,
            EOFError, pickle.UnpicklingError) as err:
        raise ValueError(f"{path} is not a stable-baselines3 model zip ({type(err).__name__}: "
                         f"{err})") from err
    missing = [k for k in ("num_timesteps", "policy_class", "observation_space",
                           "action_space") if k not in data]
    if missing:
        raise ValueError(f"{path} is not a stable-baselines3 model zip: its data lacks "
                         f"{missing}")
    return data


def _check_model_zip(state: ResumePoint, cls: type, env: Any, env_id: str) -> None:
    """ValueError saying what does not match, for a zip that cannot continue this run."""
    path = state.path
    data = read_model_data(path)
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


def _build(plan: Plan) -> tuple[Any, Any, Any]:
    """(model, training env, evaluation env) for the plan, or ValueError; writes nothing."""
    from stable_baselines3.common.vec_env import VecNormalize

    args, params = plan.args, plan.params
    cls = hp.algo_class(args.algo, args.backend)
    start = plan.start
    seed = session_seed(args.seed, start)
    env = make_envs(args.env, args.vec_env, params.n_envs, params.env_kwargs, seed,
                    args.sim_threads)
    # The native vector env runs an evaluation's episodes side by side (up to 16 at once).
    eval_robots = min(args.eval_episodes, MAX_EVAL_ROBOTS) if args.vec_env == "native" else 1
    eval_env = make_envs(args.env, args.vec_env, eval_robots,
                         without_curriculum(params.env_kwargs), seed + EVAL_SEED_OFFSET,
                         args.sim_threads)
    try:
        if params.normalize is not None:
            if plan.resume.path is not None:
                env = _load_stats(plan.resume.stats, env, args.env)
            else:
                env = VecNormalize(env, gamma=params.algo_kwargs.get("gamma", 0.99),
                                   **params.normalize)
            eval_env = VecNormalize(eval_env, training=False, norm_reward=False,
                                    **{k: v for k, v in params.normalize.items()
                                       if k != "norm_reward"})
        if plan.resume.path is not None:
            _check_model_zip(plan.resume, cls, env, args.env)
            try:
                model = cls.load(str(plan.resume.path), env=env, device=args.device)
            except (ValueError, KeyError, RuntimeError, EOFError) as err:
                raise ValueError(f"checkpoint {plan.resume.path} cannot be loaded as a "
                                 f"{cls.__name__} model for {args.env}: {err}") from err
            model.set_random_seed(seed)
            model.verbose = args.verbose
        else:
            where = plan.where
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


def _learn(plan: Plan, run: Path, model: Any, eval_env: Any, stop: StopOnSigint) -> Path:
    from stable_baselines3.common.callbacks import CallbackList, ProgressBarCallback

    from husky_gym.training.callbacks import (
        EnvSignalsCallback,
        RolloutCheckpointCallback,
        RunEvalCallback,
        StopTraining,
    )
    from husky_gym.training.progress import ProgressLogCallback

    args = plan.args
    start = model.num_timesteps
    remaining = plan.total - start
    if args.verbose and plan.run is not None:
        origin = plan.resume.path or "scratch (no saved model yet)"
        print(f"resuming {run} at step {start} (total {plan.total}) from {origin}"
              + (f" ({plan.history_dropped} later evaluations dropped)"
                 if plan.history_dropped else ""))
    best = run / runs.BEST_MODEL_FILE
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
    model.tensorboard_log = str(run / runs.TENSORBOARD_DIR)
    try:
        model.learn(remaining, callback=CallbackList(callbacks),
                    reset_num_timesteps=False, tb_log_name=args.algo)
    except StopTraining:
        _close_progress(progress)
        stop.saving = True
        saved = _save_final(model, run)
        print(f"\ninterrupted at step {model.num_timesteps}; saved {saved}. "
              f"Continue with: {resume_command(run)}", flush=True)
        raise TrainingInterrupted(run, model.num_timesteps, saved) from None
    except BaseException:  # the driver reports Ctrl-C twice and failures
        _close_progress(progress)
        raise
    stop.saving = True
    _save_final(model, run)
    if stop.requested:
        print(f"\nCtrl-C came as the run finished: its {model.num_timesteps} steps are "
              "trained and saved", flush=True)
        raise TrainingInterrupted(run, model.num_timesteps, run / runs.MODEL_FILE)
    return run


def _close_progress(progress: Any) -> None:
    if progress is not None and hasattr(progress, "pbar"):
        progress.pbar.close()


def _save_final(model: Any, run: Path) -> Path:
    """The state as a checkpoint (which resume prefers, paired by name), then as model.zip
    with vecnormalize.pkl (statistics first)."""
    from husky_gym.training.callbacks import save_checkpoint

    path = save_checkpoint(model, run)
    stats = model.get_vec_normalize_env()
    if stats is not None:
        runs.save_stats(stats, run / runs.STATS_FILE)
    runs.save_model(model, run / runs.MODEL_FILE)
    return path



__all__ = ["SB3Backend", "SB3Session", "find_checkpoint", "make_envs"]
