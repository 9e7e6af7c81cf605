"""Hyperparameters in RL Zoo's format: one YAML file per algorithm, keyed by env id.

``hyperparams/<algo>.yml`` holds stable-baselines3's (torch) settings,
``hyperparams/sbx/<algo>.yml`` SBX's (JAX, the ``jax`` extra: ``train.py --backend sbx``). Each
entry may hold ``n_timesteps``, ``policy``, ``n_envs``, ``normalize`` (bool, or a ``dict(...)``
string of VecNormalize arguments), ``policy_kwargs`` (a ``dict(...)`` string), ``env_kwargs``
and any keyword of the algorithm's constructor.

Every key is checked when the file is read: the algorithm's keywords against the signature of
its constructor (``PPO``, ``ResidualSAC`` or an SBX class), ``policy_kwargs`` against the
policy's constructor and ``normalize`` against ``VecNormalize``'s, so a misspelt key is a
ValueError naming the key, the file and the accepted keys, before anything is trained.
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ALGOS = ("ppo", "sac", "tqc", "crossq")
# The algorithms of each backend train.py runs in this process: stable-baselines3 (torch) and SBX
# (JAX, the jax extra). TQC and CrossQ train on SBX only.
BACKEND_ALGOS = {"sb3": ("ppo", "sac"), "sbx": ("sac", "tqc", "crossq")}
JAX_EXTRA = 'pip install "husky-gym[jax]"'
HYPERPARAMS_DIR = Path(__file__).resolve().parents[2] / "hyperparams"
_SPECIAL = ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "policy_kwargs",
            "env_wrapper", "frame_stack", "callback")
_UNSUPPORTED = ("env_wrapper", "frame_stack", "callback")
# Constructor arguments train.py sets itself, and the command-line flag that sets each.
_SET_BY_DRIVER = {"policy": "the entry's policy", "env": "--env",
                   "tensorboard_log": "the run folder", "policy_kwargs": "policy_kwargs",
                   "verbose": "--verbose", "seed": "--seed", "device": "--device",
                   "_init_setup_model": "train.py"}
# Policy arguments the algorithm passes itself, and VecNormalize arguments train.py sets.
_POLICY_SET_BY_ALGO = ("self", "observation_space", "action_space", "lr_schedule", "use_sde")
_NORMALIZE_SET_BY_DRIVER = ("self", "venv", "training", "gamma")


@dataclass
class Hyperparams:
    """One env id's settings, split into what the driver uses and the algorithm's kwargs."""

    n_timesteps: int
    policy: str = "MlpPolicy"
    n_envs: int = 1
    normalize: dict[str, Any] | None = None  # VecNormalize kwargs, or None for no normalising
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_config(cls, config: dict[str, Any], where: str) -> Hyperparams:
        """The settings a run's config.yml records (``where`` names the file in errors)."""
        if not isinstance(config, dict):
            raise ValueError(f"{where} must hold a mapping of hyperparameters, got "
                             f"{type(config).__name__}")
        names = [f.name for f in dataclasses.fields(cls)]
        missing = [name for name in names if name not in config]
        if missing:
            raise ValueError(f"{where} lacks {missing}; a run's config.yml holds {names}")
        return cls(n_timesteps=positive_int("n_timesteps", config["n_timesteps"], where),
                   policy=config["policy"],
                   n_envs=positive_int("n_envs", config["n_envs"], where),
                   normalize=_mapping("normalize", config["normalize"], where, none_ok=True),
                   env_kwargs=_mapping("env_kwargs", config["env_kwargs"], where),
                   policy_kwargs=_mapping("policy_kwargs", config["policy_kwargs"], where),
                   algo_kwargs=_mapping("algo_kwargs", config["algo_kwargs"], where))


def positive_int(name: str, value: Any, where: str) -> int:
    """``value`` as an int >= 1 (floats such as YAML's ``!!float 8e5`` allowed if whole)."""
    number = value
    if isinstance(value, str):
        try:
            number = float(value)
        except ValueError:
            number = None
    if isinstance(number, bool) or not isinstance(number, (int, float)) \
            or number != number or number in (float("inf"), float("-inf")) \
            or int(number) != number or number < 1:
        raise ValueError(f"{where}: {name} must be an integer >= 1, got {value!r}")
    return int(number)


def _mapping(name: str, value: Any, where: str, none_ok: bool = False) -> dict[str, Any] | None:
    if value is None and none_ok:
        return None
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"{where}: {name} must be a mapping, got {value!r}")
    return dict(value)


def parse_dict_string(text: str, what: str) -> dict[str, Any]:
    """A ``dict(a=1, b=[2, 3])`` string (RL Zoo's format) as a dict, without ``eval``."""
    try:
        node = ast.parse(text.strip(), mode="eval").body
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "dict" \
                and not node.args:
            return {kw.arg: _literal(kw.value) for kw in node.keywords}
        value = ast.literal_eval(node)
        if isinstance(value, dict):
            return value
    except (SyntaxError, ValueError) as err:
        raise ValueError(f"{what} must be a dict(...) string of literals, got {text!r}: "
                         f"{err}") from err
    raise ValueError(f"{what} must be a dict(...) string of literals, got {text!r}")


def _literal(node: ast.expr) -> Any:
    if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "dict":
        return {kw.arg: _literal(kw.value) for kw in node.keywords}
    return ast.literal_eval(node)


def default_backend(algo: str) -> str:
    """The backend an algorithm trains on when none is given: sb3 for PPO and SAC, sbx for
    TQC and CrossQ."""
    check_algo(algo)
    return "sb3" if algo in BACKEND_ALGOS["sb3"] else "sbx"


def check_algo(algo: str, backend: str | None = None) -> None:
    """ValueError unless ``backend`` (or any backend, for None) trains ``algo``."""
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    if backend is None:
        return
    if backend not in BACKEND_ALGOS:
        raise ValueError(f"backend must be one of {tuple(BACKEND_ALGOS)}, got {backend!r}")
    if algo not in BACKEND_ALGOS[backend]:
        others = [b for b, algos in BACKEND_ALGOS.items() if algo in algos]
        raise ValueError(f"backend {backend} does not train {algo} (it trains "
                         f"{BACKEND_ALGOS[backend]}); {algo} trains on {' or '.join(others)}")


def default_path(algo: str, backend: str = "sb3") -> Path:
    """``hyperparams/<algo>.yml`` for stable-baselines3, ``hyperparams/sbx/<algo>.yml`` for
    SBX."""
    check_algo(algo, backend)
    folder = HYPERPARAMS_DIR if backend == "sb3" else HYPERPARAMS_DIR / backend
    return folder / f"{algo}.yml"


def run_kind(algo: str, backend: str = "sb3") -> str:
    """The folder of a run's folder under the run directory: ``ppo``, ``sac``, ``sbx-tqc``..."""
    check_algo(algo, backend)
    return algo if backend == "sb3" else f"{backend}-{algo}"


def load(algo: str, env_id: str, path: Path | None = None, backend: str = "sb3") -> Hyperparams:
    """The entry for ``env_id`` in ``path`` (default: :func:`default_path`), checked."""
    check_algo(algo, backend)
    path = default_path(algo, backend) if path is None else Path(path)
    if not path.is_file():
        raise ValueError(f"hyperparameter file {path} does not exist")
    try:
        table = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"hyperparameter file {path} is not valid YAML: {err}") from err
    table = {} if table is None else table
    if not isinstance(table, dict):
        raise ValueError(f"hyperparameter file {path} must map env ids to settings, got "
                         f"{type(table).__name__}")
    if env_id not in table:
        raise ValueError(f"{path} has no entry for {env_id!r}; it has {sorted(table)}")
    where = f"{path}: {env_id}"
    if not isinstance(table[env_id], dict):
        raise ValueError(f"{where} must be a mapping of hyperparameters, got "
                         f"{table[env_id]!r}")
    entry = dict(table[env_id])
    if "n_timesteps" not in entry:
        raise ValueError(f"{where} needs n_timesteps")
    unsupported = [k for k in _UNSUPPORTED if k in entry]
    if unsupported:
        raise ValueError(f"{where} uses {unsupported}, which train.py does not support")
    normalize = entry.get("normalize", False)
    if isinstance(normalize, str):
        normalize = parse_dict_string(normalize, f"{where}: normalize")
    elif normalize is True:
        normalize = {"norm_obs": True, "norm_reward": True}
    elif normalize is False or normalize is None:
        normalize = None
    elif not isinstance(normalize, dict):
        raise ValueError(f"{where}: normalize must be true, false or a dict(...) string of "
                         f"VecNormalize arguments, got {normalize!r}")
    policy_kwargs = entry.get("policy_kwargs", {}) or {}
    if isinstance(policy_kwargs, str):
        policy_kwargs = parse_dict_string(policy_kwargs, f"{where}: policy_kwargs")
    params = Hyperparams(
        n_timesteps=positive_int("n_timesteps", entry["n_timesteps"], where),
        policy=entry.get("policy", "MlpPolicy"),
        n_envs=positive_int("n_envs", entry.get("n_envs", 1), where),
        normalize=normalize,
        env_kwargs=_mapping("env_kwargs", entry.get("env_kwargs"), where),
        policy_kwargs=_mapping("policy_kwargs", policy_kwargs, where),
        algo_kwargs={k: v for k, v in entry.items() if k not in _SPECIAL},
    )
    check(params, algo, where, backend)
    return params


def algo_class(algo: str, backend: str = "sb3") -> type:
    """The class train.py builds: SB3's PPO, for SAC ``ResidualSAC`` (SB3's SAC, with options
    for a residual policy that are off unless the entry sets them); on SBX its SAC, TQC or
    CrossQ with the same options (husky_gym/training/residual_sbx.py)."""
    check_algo(algo, backend)
    if backend == "sbx":
        try:
            from husky_gym.training.residual_sbx import SBX_CLASSES
        except ImportError as err:
            raise ValueError(f"backend sbx needs SBX (JAX): {JAX_EXTRA} ({err})") from None
        return SBX_CLASSES[algo]
    from stable_baselines3 import PPO

    from husky_gym.training.residual_sac import ResidualSAC

    return {"ppo": PPO, "sac": ResidualSAC}[algo]


def check(params: Hyperparams, algo: str, where: str, backend: str = "sb3") -> None:
    """ValueError naming ``where`` and the key, for any key the constructors would refuse."""
    from stable_baselines3.common.vec_env import VecNormalize

    cls = algo_class(algo, backend)
    accepted = _parameters(cls.__init__, exclude=("self", *_SET_BY_DRIVER))
    for key in params.algo_kwargs:
        if key in _SET_BY_DRIVER:
            raise ValueError(f"{where}: {key} is set by {_SET_BY_DRIVER[key]}, not by the "
                             "hyperparameter file; remove it")
        if key not in accepted:
            raise ValueError(_unknown(where, repr(key), f"{cls.__name__}'s constructor", key,
                                      accepted, extra=("n_timesteps", "policy", "n_envs",
                                                       "normalize", "env_kwargs",
                                                       "policy_kwargs")))
    if not isinstance(params.policy, str) or params.policy not in cls.policy_aliases:
        raise ValueError(f"{where}: policy must be one of {sorted(cls.policy_aliases)} for "
                         f"{cls.__name__}, got {params.policy!r}")
    policy_cls = cls.policy_aliases[params.policy]
    accepted = _parameters(policy_cls.__init__, exclude=_POLICY_SET_BY_ALGO)
    for key in params.policy_kwargs:
        if key not in accepted:
            raise ValueError(_unknown(where, f"policy_kwargs key {key!r}",
                                      f"{policy_cls.__name__} ({params.policy} of "
                                      f"{cls.__name__})", key, accepted))
    if params.normalize is not None:
        accepted = _parameters(VecNormalize.__init__, exclude=_NORMALIZE_SET_BY_DRIVER)
        for key in params.normalize:
            if key not in accepted:
                hint = " (gamma comes from the algorithm's gamma)" if key == "gamma" else ""
                raise ValueError(_unknown(where, f"normalize key {key!r}", "VecNormalize", key,
                                          accepted) + hint)


def _parameters(function: Any, exclude: tuple[str, ...]) -> list[str]:
    return [name for name, p in inspect.signature(function).parameters.items()
            if name not in exclude and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


def _unknown(where: str, what: str, owner: str, key: str, accepted: list[str],
             extra: tuple[str, ...] = ()) -> str:
    close = difflib.get_close_matches(key, [*accepted, *extra], n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return (f"{where}: unknown hyperparameter {what}{hint}; {owner} accepts "
            f"{sorted(accepted)}" + (f", and the file's own keys {list(extra)}" if extra else ""))
