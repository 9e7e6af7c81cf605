"""What a training backend gets from the one driver (``husky_gym.training.driver``) and what it
supplies to it.

It gets: ``TrainArgs`` (the command line, as args.yml records it), a ``Plan`` (every argument
filled in, the hyperparameters, where to resume), ``StopOnSigint`` (Ctrl-C asks to stop at the
next rollout boundary), ``TrainingInterrupted`` (what it raises then), the session seed and the
evaluation constants. It supplies:

- ``check_flags`` / ``check_algo``: refuse, by name, flags and algorithms it lacks;
- ``layout`` / ``robots`` / ``settings``: its own recorded arguments and config entries
  (RLlib: the EnvRunner layout and the PPO settings mapped from the hyperparameter file);
- ``resume_point``: the newest saved state of a run folder it made;
- ``session``: a context manager that builds the model and envs for a plan (writing nothing)
  and yields a :class:`Session`, which learns up to the plan's total and saves.

``BACKENDS`` and ``get_backend`` (in the driver) name them: ``sb3`` and ``sbx``
(``husky_gym.training.sb3``, stable-baselines3 on torch and SBX on JAX, one API) and ``rllib``
(``husky_gym.training.rllib``). A new backend subclasses :class:`Backend` and is added to both.
"""

from __future__ import annotations

import contextlib
import shlex
import signal
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from husky_gym import runs
from husky_gym.training import hyperparams as hp

PROGRESS_INTERVAL_S = 20.0  # seconds between progress lines when the progress bar is off
EVAL_SEED_OFFSET = 10_000  # evaluation episodes use seeds seed + 10000 + i
MAX_EVAL_ROBOTS = 16  # an evaluation's episodes run side by side, up to this many at once
# Flags of RLlib's layout; a backend without EnvRunners refuses them.
RLLIB_FLAGS = ("num_env_runners", "envs_per_runner", "num_learners", "address")


@dataclass
class ResumePoint:
    """Where a resumed session starts: the steps of the saved state (0: from scratch), its
    file or folder, its statistics file, and files the driver clears or reports."""

    steps: int = 0
    path: Path | None = None
    stats: Path | None = None
    orphans: list[Path] = field(default_factory=list)  # checkpoint files without their pair
    skipped: list[Path] = field(default_factory=list)  # newer models without their statistics


@dataclass
class TrainArgs:
    """The command line of train.py; logged as args.yml in the run folder.

    ``None`` means "not given": a new run takes the default (``DEFAULTS``, the backend's, or
    the hyperparameter file for ``timesteps`` and ``n_envs``), a resumed run the value it
    recorded.
    """

    env: str | None = None  # default HuskyNarrowPath-v1
    algo: str | None = None  # default ppo
    # "sb3" (stable-baselines3, torch), "sbx" (SBX, JAX) or "rllib" (Ray RLlib); default sb3,
    # sbx for tqc/crossq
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
    # RLlib's layout (--backend rllib only; None elsewhere)
    num_env_runners: int | None = None  # EnvRunner processes (0: sample in this process)
    envs_per_runner: int | None = None  # robots in each runner's vector env
    num_learners: int | None = None  # Learner processes (0: learn in this process)
    address: str | None = None  # a Ray cluster to join; None: start Ray on this machine


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C during training, after the state was saved (``saved``: its model zip or
    checkpoint, or None when a second Ctrl-C stopped without saving)."""

    def __init__(self, run: Path, num_timesteps: int, saved: Path | None) -> None:
        super().__init__(f"interrupted at step {num_timesteps}")
        self.run = run
        self.num_timesteps = num_timesteps
        self.saved = saved


def session_seed(seed: int, steps: int) -> int:
    """The seed of a session starting at ``steps``: the run's seed at step 0, else one drawn
    from (seed, steps), so a resumed session does not replay the episodes of the first."""
    if steps == 0:
        return seed
    return int(np.random.SeedSequence([seed, steps]).generate_state(1)[0] % (2**31 - 1))


class StopOnSigint:
    """While active, the first SIGINT asks training to stop at the next rollout boundary;
    a second one raises KeyboardInterrupt (stop at once); during saving SIGINT waits."""

    def __init__(self) -> None:
        self.requested = False
        self.saving = False
        self._previous: Any = None
        self._installed = False

    def __enter__(self) -> StopOnSigint:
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


def resume_command(run: Path) -> str:
    return f"train.py --resume {shlex.quote(str(run))}"


@dataclass
class Plan:
    """What a training session does, decided before anything is written."""

    args: TrainArgs  # every recorded argument filled in
    backend: Backend
    params: hp.Hyperparams
    config: dict[str, Any]  # as config.yml holds it
    total: int
    run: Path | None = None  # None: a new run folder is made
    resume: ResumePoint = field(default_factory=ResumePoint)
    history: runs.EvalHistory = field(default_factory=runs.EvalHistory)
    history_dropped: int = 0
    extend_from: int | None = None

    @property
    def start(self) -> int:
        """The step the session starts at (0 for a new run)."""
        return self.resume.steps

    @property
    def where(self) -> str:
        """The hyperparameters' source, for error messages."""
        if self.run is not None:
            return str(self.run / runs.CONFIG_FILE)
        path = self.args.hyperparams or hp.default_path(self.args.algo, self.backend.hp_backend)
        return f"{path}: {self.args.env}"


class Session(Protocol):
    """A built model with its envs, for one training session."""

    num_timesteps: int

    def learn(self, plan: Plan, run: Path, stop: StopOnSigint) -> Path:
        """Train to ``plan.total``, evaluating and checkpointing as the plan says; save the
        final state; raise ``TrainingInterrupted`` after Ctrl-C."""

    def finish(self, plan: Plan) -> None:
        """Nothing is left to train: bring the final files up to the newest state."""


class Backend:
    """The defaults of a backend: SB3's vector-env flags, no RLlib layout, no own settings."""

    name = "?"
    algos: tuple[str, ...] = ()
    hp_backend = "sb3"  # the hyperparameter files it reads (husky_gym.training.hyperparams)
    has_n_envs = True  # --n-envs sets its robots

    def run_kind(self, algo: str) -> str:
        """The folder of its run folders under the run directory."""
        return f"{self.name}-{algo}"

    def check_algo(self, algo: str) -> None:
        if algo not in self.algos:
            raise ValueError(f"backend {self.name} trains {list(self.algos)}, not {algo}")

    def check_flags(self, args: TrainArgs) -> None:
        """ValueError naming each given flag that means nothing on this backend."""
        given = [f"--{n.replace('_', '-')}" for n in RLLIB_FLAGS if getattr(args, n) is not None]
        if given:
            raise ValueError(f"{', '.join(given)} apply to --backend rllib only")

    def layout(self, args: TrainArgs, n_envs: int) -> TrainArgs:
        """``args`` with the backend's own arguments filled in for a new run."""
        return args

    def resumed_layout(self, args: TrainArgs, recorded: dict[str, Any],
                       n_envs: int) -> TrainArgs:
        """``args`` with the backend's own arguments of a resumed run filled in."""
        return args

    def robots(self, args: TrainArgs) -> int | None:
        """The robots the backend's layout gives (None: --n-envs or the file decides)."""
        return None

    def settings(self, params: hp.Hyperparams, robots: int, where: str) -> dict[str, Any]:
        """Entries the backend adds to config.yml beside the hyperparameters."""
        return {}

    def check_resumed_config(self, config: dict[str, Any], where: str) -> None:
        """ValueError if a resumed run's config.yml lacks what the backend needs."""

    def resume_point(self, run: Path, explicit: Path | None,
                     params: hp.Hyperparams) -> ResumePoint:
        raise NotImplementedError

    @contextlib.contextmanager
    def session(self, plan: Plan, **options: Any) -> Iterator[Session]:
        raise NotImplementedError
        yield


__all__ = ["EVAL_SEED_OFFSET", "MAX_EVAL_ROBOTS", "PROGRESS_INTERVAL_S", "RLLIB_FLAGS", "Backend",
           "Plan", "ResumePoint", "Session", "StopOnSigint", "TrainArgs", "TrainingInterrupted",
           "resume_command", "session_seed"]
