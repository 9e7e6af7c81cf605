"""What a training backend supplies to the one driver (``husky_gym.training.driver``).

The driver owns the command line, the plan (new or resumed, every check), the run folder, the
signals and the messages; a backend owns what differs between learning libraries:

- ``check_flags`` / ``check_algo``: refuse, by name, flags and algorithms it lacks;
- ``layout`` / ``robots`` / ``settings``: its own recorded arguments and config entries
  (RLlib: the EnvRunner layout and the PPO settings mapped from the hyperparameter file);
- ``resume_point``: the newest saved state of a run folder it made;
- ``session``: a context manager that builds the model and envs for a plan (writing nothing)
  and yields a :class:`Session`, which learns up to the plan's total and saves.

``BACKENDS`` (in the driver) names them: ``sb3`` and ``sbx`` (``husky_gym.training.sb3``,
stable-baselines3 on torch and SBX on JAX, one API) and ``rllib``
(``husky_gym.training.rllib``). A new backend subclasses :class:`Backend` and joins that table.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from husky_gym.training import hyperparams as hp
    from husky_gym.training.driver import Plan, StopOnSigint, TrainArgs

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


__all__ = ["RLLIB_FLAGS", "Backend", "ResumePoint", "Session"]
