"""The run folder's format: its layout, records, saved states and evaluation history.

A run folder is what a training run writes and what every other part reads: evaluation,
policies (``policies.make`` of a run folder or a shipped agent), shipping, export and resuming.
Each name of the layout is defined here once and every module takes it from here::

    <run>/args.yml              the run's arguments (env id, algo, backend, steps, seed, ...)
    <run>/config.yml            its hyperparameters and env kwargs
    <run>/command.txt           every command that trained it, one line each
    <run>/model.zip             the final model; vecnormalize.pkl its observation statistics
    <run>/best_model.zip        the best evaluation's model; best_vecnormalize.pkl
    <run>/checkpoints/rl_model_<steps>_steps.zip, rl_model_vecnormalize_<steps>_steps.pkl
    <run>/evaluations.npz       the evaluation history (timesteps, results, ep_lengths,
                                successes)
    <run>/tb/                   TensorBoard logs
    <run>/README.md, learning_curve.png   a shipped agent's model card

An RLlib run (``training.rllib``, which names these files) holds RLlib checkpoint folders
``checkpoints/rllib_<steps>_steps/`` with ``checkpoints/actor_<steps>_steps.pt`` beside each,
and the exported actors ``actor.pt`` (final) and ``best_actor.pt`` instead of the model zips
(``policies.exported`` evaluates them).

A shipped agent is a run folder inside the package (``husky_gym/agents/<name>/``, holding
``model.zip``); :func:`resolve` turns its name into that folder wherever a run folder is
accepted.

Every file is written through :func:`atomic_write`: the bytes go to a hidden temporary file in
the same folder (``.<name>.<pid>.tmp``), which then replaces the file with ``os.replace``. A
process killed at any moment leaves each file either as it was or as it was meant to be, never
half written; a killed writer leaves at most its temporary file, which the next resume removes.

A *state* is a model zip with the VecNormalize statistics saved with it: a checkpoint or the
final ``model.zip`` with ``vecnormalize.pkl``. The statistics are written before their model,
so a checkpoint zip always has its statistics beside it; the step count of ``model.zip`` is
read from the ``num_timesteps`` of its ``data`` entry.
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

ARGS_FILE = "args.yml"
CONFIG_FILE = "config.yml"
COMMAND_FILE = "command.txt"
MODEL_FILE = "model.zip"
STATS_FILE = "vecnormalize.pkl"
BEST_MODEL_FILE = "best_model.zip"
BEST_STATS_FILE = "best_vecnormalize.pkl"
CHECKPOINTS_DIR = "checkpoints"
EVALUATIONS_FILE = "evaluations.npz"
TENSORBOARD_DIR = "tb"
MODEL_CARD_FILE = "README.md"
LEARNING_CURVE_FILE = "learning_curve.png"
# The model files a run folder may hold, the preferred first (policies load the best model).
MODEL_FILES = (BEST_MODEL_FILE, MODEL_FILE)
# The JSON record an exported actor carries (policies.export), and its format's version.
METADATA_FILE = "metadata.json"
EXPORT_FORMAT_VERSION = 1
AGENTS_DIR = Path(__file__).resolve().parent / "agents"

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
    """Removes the temporary files and folders a killed writer left in the run folder and its
    checkpoints/, and returns them."""
    import shutil

    removed = []
    for folder in (run, run / CHECKPOINTS_DIR):
        if folder.is_dir():
            for p in folder.iterdir():
                if not TEMP_RE.match(p.name):
                    continue
                with contextlib.suppress(OSError):
                    if p.is_dir():  # a checkpoint folder written before its rename
                        shutil.rmtree(p)
                    else:
                        p.unlink()
                    removed.append(p)
    return removed


# ------------------------------------------------------------------------ shipped agents


def shipped_agents() -> dict[str, Path]:
    """Name -> folder of every shipped agent (folders holding a model.zip; not the hidden ones
    ``ship`` builds an agent in)."""
    if not AGENTS_DIR.is_dir():
        return {}
    return {p.name: p for p in sorted(AGENTS_DIR.iterdir())
            if p.is_dir() and not p.name.startswith(".") and (p / MODEL_FILE).is_file()}


def resolve(name: str | os.PathLike) -> Path:
    """The folder of a shipped agent's name, else ``name`` as a path."""
    agents = shipped_agents()
    if isinstance(name, str) and name in agents:
        return agents[name]
    return Path(name)


# ------------------------------------------------------------------------ records


_RUN_NAME_RE = re.compile(r"(.+)_\d+$")


def read_yaml(path: Path, what: str) -> dict[str, Any]:
    """A run file holding a YAML mapping ({} for an empty file); a ValueError naming ``what``
    and the file for unreadable YAML or anything but a mapping."""
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"{what} {path} is not valid YAML: {err}") from err
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"{what} {path} is unreadable: {err}") from err
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{what} {path} must hold a mapping, got {type(data).__name__}")
    return data


def recorded_env_kwargs(run: Path) -> dict[str, Any] | None:
    """The env kwargs a run was trained with (its config.yml), None when it has no config."""
    config = Path(run) / CONFIG_FILE
    if not config.is_file():
        return None
    return dict(read_yaml(config, "run config").get("env_kwargs") or {})


def training_env_kwargs(path: str | Path) -> dict[str, Any]:
    """The env kwargs a run (a shipped agent's name, a run folder or a model inside one) was
    trained with, {} for a zip outside a run."""
    kwargs = recorded_env_kwargs(run_folder_of(resolve(path)))
    return {} if kwargs is None else kwargs


def trained_env_id(path: str | Path, registered: Any = ()) -> str | None:
    """The env id a run was trained on: its args.yml, else the folder name ``<env>_<n>`` when
    that id is in ``registered`` (e.g. ``gymnasium.registry``), else None."""
    run = run_folder_of(resolve(path))
    args = run / ARGS_FILE
    if args.is_file():
        env = read_yaml(args, "run arguments").get("env")
        if env:
            return str(env)
    m = _RUN_NAME_RE.fullmatch(run.name)
    if m and m.group(1) in registered:
        return m.group(1)
    return None


def run_normalizes(run: Path) -> bool:
    """Whether the run normalises observations: its config.yml, else any statistics file."""
    config = Path(run) / CONFIG_FILE
    if config.is_file():
        try:
            return read_yaml(config, "run config").get("normalize") is not None
        except ValueError:
            pass
    return any(Path(run).glob("*vecnormalize*.pkl")) or any(
        (Path(run) / CHECKPOINTS_DIR).glob("*vecnormalize*.pkl"))


def new_run_folder(root: Path, kind: str, env_id: str) -> Path:
    """A new folder ``<root>/<kind>/<env_id>_<n>``, n one more than the highest taken."""
    base = Path(root) / kind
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


# ------------------------------------------------------------------------ model zips

# What a stable-baselines3 model zip holds: the data and the torch policy's weights (an SBX zip
# keeps its JAX parameters in the data).
_SB3_MEMBERS = ("data", "policy.pth")
_SBX_POLICY_MODULES = {"sbx.sac.policies": "sac", "sbx.tqc.policies": "tqc",
                       "sbx.crossq.policies": "crossq"}


def sbx_algo(path: Path) -> str | None:
    """"sac", "tqc" or "crossq" for an SBX model zip (its data names the policy's module),
    None for any other zip."""
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
        module = data["policy_class"]["__module__"]
    except (KeyError, TypeError, ValueError, OSError, zipfile.BadZipFile, EOFError):
        return None
    return _SBX_POLICY_MODULES.get(module)


def check_model_zip(path: Path) -> None:
    """A ValueError naming ``path`` unless it is a zip file holding a stable-baselines3 (or
    SBX) model."""
    if not path.is_file():
        raise ValueError(f"model {path}: no such file; a policy path must be a run folder or "
                         "a model .zip")
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.namelist()
    except (zipfile.BadZipFile, EOFError, OSError) as err:
        raise ValueError(f"model {path} is corrupt or truncated: not a readable zip file "
                         f"({err})") from err
    if sbx_algo(path) is not None:  # SBX keeps everything in its data
        return
    missing = [m for m in _SB3_MEMBERS if m not in members]
    if missing:
        shown = members[:10] + (["..."] if len(members) > 10 else [])
        raise ValueError(f"model {path} is a zip file but not a stable-baselines3 model: it "
                         f"lacks {' and '.join(map(repr, missing))} (it holds {shown})")


def model_files(path: Path) -> tuple[Path, Path | None]:
    """(model zip, its statistics file or None) that a run folder or a model zip stands for:
    a run folder's best model if it has one, else its final model."""
    path = Path(path)
    if path.is_dir():
        for model in MODEL_FILES:
            if (path / model).is_file():
                return path / model, vecnormalize_for(path / model)
        held = sorted(p.name for p in path.iterdir())
        shown = held[:10] + (["..."] if len(held) > 10 else [])
        raise ValueError(f"run folder {path} holds no model: expected {' or '.join(MODEL_FILES)}"
                         f" in it (it holds {shown or 'nothing'})")
    if path.suffix != ".zip":
        raise ValueError(f"a policy path must be a run folder or a model .zip, got {path}")
    check_model_zip(path)
    return path, vecnormalize_for(path)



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
    elif model.name == BEST_MODEL_FILE:
        candidate = model.with_name(BEST_STATS_FILE)
    else:
        candidate = model.with_name(STATS_FILE)
    return candidate if candidate.is_file() else None


def stats_path_for(model: Path) -> Path:
    """Where the statistics of a model zip go (whether or not they exist)."""
    m = CHECKPOINT_RE.search(model.name)
    if m:
        return model.with_name(f"rl_model_vecnormalize_{m.group(1)}_steps.pkl")
    if model.name == BEST_MODEL_FILE:
        return model.with_name(BEST_STATS_FILE)
    return model.with_name(STATS_FILE)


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


def run_folder_of(path: Path) -> Path:
    """The run folder of a run folder, or of a model file or checkpoint inside one."""
    path = Path(path)
    if path.parent.name == CHECKPOINTS_DIR:  # a checkpoint's zip, or an RLlib checkpoint folder
        return path.parent.parent
    return path if path.is_dir() else path.parent


def states(run: Path) -> list[State]:
    """Every model of the run that can be resumed: checkpoints and model.zip, oldest first;
    on equal steps a checkpoint sorts after model.zip (it is the newer, paired by name)."""
    found = []
    for p in (run / CHECKPOINTS_DIR).glob("rl_model_*_steps.zip"):
        m = CHECKPOINT_RE.search(p.name)
        if m and p.is_file():
            found.append(State(int(m.group(1)), p, vecnormalize_for(p)))
    final = run / MODEL_FILE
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
    folder = run / CHECKPOINTS_DIR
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
