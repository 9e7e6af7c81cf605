"""A run folder's saved states and evaluation history, and writing its files atomically.

Every file train.py writes in a run folder goes through :func:`atomic_write`: the bytes go to a
hidden temporary file in the same folder (``.<name>.<pid>.tmp``), which then replaces the
file with ``os.replace``. A process killed at any moment leaves each file either as it was or
as it was meant to be, never half written; a killed writer leaves at most its temporary file,
which the next resume removes.

A *state* is a model zip with the VecNormalize statistics saved with it: a checkpoint
(``checkpoints/rl_model_<steps>_steps.zip`` with ``rl_model_vecnormalize_<steps>_steps.pkl``)
or the final ``model.zip`` with ``vecnormalize.pkl``. The statistics are written before their
model, so a checkpoint zip always has its statistics beside it; the step count of ``model.zip``
is read from the ``num_timesteps`` of its ``data`` entry.
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import re
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

CHECKPOINT_RE = re.compile(r"rl_model_(\d+)_steps\.zip$")
STATS_RE = re.compile(r"rl_model_vecnormalize_(\d+)_steps\.pkl$")
TEMP_RE = re.compile(r"^\..+\.\d+\.tmp$")


# ------------------------------------------------------------------------ atomic writing


def atomic_write(path: Path, write: Callable[[BinaryIO], Any]) -> None:
    """Write ``path`` through ``write(file)`` on a temporary file, then replace it at once."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_text(path: Path, text: str) -> None:
    atomic_write(path, lambda f: f.write(text.encode()))


def append_line(path: Path, line: str) -> None:
    """Add a line to a text file, atomically (the file holds every line or none of the new)."""
    old = Path(path).read_bytes() if Path(path).is_file() else b""
    if old and not old.endswith(b"\n"):
        old += b"\n"
    atomic_write(path, lambda f: f.write(old + line.rstrip("\n").encode() + b"\n"))


def save_model(model: Any, path: Path) -> None:
    atomic_write(path, model.save)


def save_stats(vec_normalize: Any, path: Path) -> None:
    """VecNormalize statistics, as ``VecNormalize.save`` writes them (a pickle of the wrapper)."""
    atomic_write(path, lambda f: pickle.dump(vec_normalize, f))


def save_npz(path: Path, **arrays: Any) -> None:
    atomic_write(path, lambda f: np.savez(f, **arrays))


def remove_temporary_files(run: Path) -> list[Path]:
    """Temporary files a killed writer left in the run folder and its checkpoints/."""
    removed = []
    for folder in (run, run / "checkpoints"):
        if folder.is_dir():
            for p in folder.iterdir():
                if p.is_file() and TEMP_RE.match(p.name):
                    with contextlib.suppress(OSError):
                        p.unlink()
                        removed.append(p)
    return removed


# ------------------------------------------------------------------------ model zips


def read_model_data(path: Path) -> dict[str, Any]:
    """The ``data`` entry of an SB3 zip, deserialised (spaces, policy class, step count)."""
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


def num_timesteps(path: Path) -> int:
    """The step count an SB3 zip was saved at, read without loading the model."""
    try:
        with zipfile.ZipFile(path) as archive:
            value = json.loads(archive.read("data").decode())["num_timesteps"]
    except (zipfile.BadZipFile, KeyError, OSError, UnicodeDecodeError, ValueError) as err:
        raise ValueError(f"{path} is not a stable-baselines3 model zip ({type(err).__name__}: "
                         f"{err})") from err
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{path}: num_timesteps in its data is {value!r}, not an integer")
    return value


def vecnormalize_for(model: Path) -> Path | None:
    """The statistics saved beside a model zip, by the naming train.py uses."""
    model = Path(model)
    m = CHECKPOINT_RE.search(model.name)
    if m:
        candidate = model.with_name(f"rl_model_vecnormalize_{m.group(1)}_steps.pkl")
    elif model.name == "best_model.zip":
        candidate = model.with_name("best_vecnormalize.pkl")
    else:
        candidate = model.with_name("vecnormalize.pkl")
    return candidate if candidate.is_file() else None


def stats_path_for(model: Path) -> Path:
    """Where the statistics of a model zip go (whether or not they exist)."""
    m = CHECKPOINT_RE.search(model.name)
    if m:
        return model.with_name(f"rl_model_vecnormalize_{m.group(1)}_steps.pkl")
    if model.name == "best_model.zip":
        return model.with_name("best_vecnormalize.pkl")
    return model.with_name("vecnormalize.pkl")


# ------------------------------------------------------------------------ states


@dataclass(frozen=True)
class State:
    """A model zip of a run, its step count and its statistics file (None if absent)."""

    steps: int
    model: Path
    stats: Path | None

    @property
    def is_checkpoint(self) -> bool:
        return CHECKPOINT_RE.search(self.model.name) is not None


def run_folder_of(model: Path) -> Path:
    model = Path(model)
    return model.parent.parent if model.parent.name == "checkpoints" else model.parent


def states(run: Path) -> list[State]:
    """Every model of the run that can be resumed: checkpoints and model.zip, oldest first;
    on equal steps a checkpoint sorts after model.zip (it is the newer, paired by name)."""
    found = []
    for p in (run / "checkpoints").glob("rl_model_*_steps.zip"):
        m = CHECKPOINT_RE.search(p.name)
        if m and p.is_file():
            found.append(State(int(m.group(1)), p, vecnormalize_for(p)))
    final = run / "model.zip"
    if final.is_file():
        try:
            steps = num_timesteps(final)
        except ValueError as err:
            raise ValueError(f"{err}; move it out of the run folder to resume from the "
                             "checkpoints") from err
        found.append(State(steps, final, vecnormalize_for(final)))
    return sorted(found, key=lambda s: (s.steps, s.is_checkpoint))


def newest_state(run: Path, normalizes: bool) -> tuple[State | None, list[State]]:
    """The newest complete state (None if the run saved none) and the incomplete ones newer
    than it (a model without the statistics the run needs)."""
    incomplete: list[State] = []
    for state in reversed(states(run)):
        if normalizes and state.stats is None:
            incomplete.append(state)
            continue
        return state, incomplete
    return None, incomplete


def orphans_after(run: Path, steps: int) -> list[Path]:
    """Checkpoint files beyond ``steps`` that make no complete state: a zip without its
    statistics or statistics without their zip (left by a writer killed between the two)."""
    out = []
    folder = run / "checkpoints"
    zips = {int(m.group(1)): p for p in folder.glob("rl_model_*_steps.zip")
            if (m := CHECKPOINT_RE.search(p.name))}
    pkls = {int(m.group(1)): p for p in folder.glob("rl_model_vecnormalize_*_steps.pkl")
            if (m := STATS_RE.search(p.name))}
    for n in sorted(set(zips) | set(pkls)):
        if n > steps and (n in zips) != (n in pkls):
            out.append(zips.get(n) or pkls[n])
    return out


# ------------------------------------------------------------------------ evaluations


@dataclass
class EvalHistory:
    """The columns of evaluations.npz, one entry per evaluation."""

    timesteps: list[int] = field(default_factory=list)
    results: list[list[float]] = field(default_factory=list)
    ep_lengths: list[list[int]] = field(default_factory=list)
    successes: list[list[bool]] = field(default_factory=list)

    @classmethod
    def load(cls, path: Path) -> EvalHistory:
        if not Path(path).is_file():
            return cls()
        try:
            with np.load(path) as data:
                history = cls(
                    timesteps=[int(t) for t in data["timesteps"]],
                    results=[list(map(float, r)) for r in data["results"]],
                    ep_lengths=[list(map(int, n)) for n in data["ep_lengths"]],
                    successes=([list(map(bool, s)) for s in data["successes"]]
                               if "successes" in data.files else []))
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as err:
            raise ValueError(f"{path} is unreadable ({type(err).__name__}: {err}); move it "
                             "out of the run folder to resume without the evaluation "
                             "history") from err
        if not (len(history.timesteps) == len(history.results) == len(history.ep_lengths)):
            raise ValueError(f"{path}: timesteps, results and ep_lengths differ in length")
        return history

    def up_to(self, steps: int) -> EvalHistory:
        """The entries at or before ``steps``."""
        keep = [i for i, t in enumerate(self.timesteps) if t <= steps]
        return EvalHistory(
            timesteps=[self.timesteps[i] for i in keep],
            results=[self.results[i] for i in keep],
            ep_lengths=[self.ep_lengths[i] for i in keep],
            successes=[self.successes[i] for i in keep
                       if i < len(self.successes)] if self.successes else [])

    @property
    def best_mean_reward(self) -> float:
        return max((float(np.mean(r)) for r in self.results), default=float("-inf"))

    def save(self, path: Path) -> None:
        arrays: dict[str, Any] = {"timesteps": self.timesteps, "results": self.results,
                                  "ep_lengths": self.ep_lengths}
        if self.successes:
            arrays["successes"] = self.successes
        save_npz(path, **arrays)

    def __len__(self) -> int:
        return len(self.timesteps)
