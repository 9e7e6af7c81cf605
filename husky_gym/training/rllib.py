"""``train.py --backend rllib``: PPO from Ray RLlib on any Husky id, on one machine or a cluster.

    python train.py --backend rllib --env HuskyNarrowPath-v1 --num-env-runners 2 \
        --envs-per-runner 8 --timesteps 200000
    python train.py --backend rllib --address HEAD:6379 ...     # join a running Ray cluster
    python train.py --resume runs/rllib-ppo/HuskyNarrowPath-v1_1

A backend of the one driver (``husky_gym.training.driver``): the command line, planning,
resuming, the run folder and the signals are the driver's; this module builds RLlib's PPO for a
plan and runs its training iterations.

RLlib's new API stack: EnvRunner actors sample, a Learner (in this process, or ``--num-learners``
Ray actors) updates the RLModule. Each EnvRunner builds the id's native vector env
(``HuskyVectorEnv``, ``gym.make_vec(..., vectorization_mode="vector_entry_point")``) from a
registered env creator, ``make_env``, which imports ``husky_gym`` in the worker: what travels to
the workers is the env id and its kwargs, never a live env. ``NextStepAutoreset`` hands RLlib
the episode boundaries in the NEXT_STEP convention its EnvRunners expect. A runner process that
dies is replaced by RLlib's fault tolerance (``restart_failed_env_runners``) and the run goes on.

The hyperparameters come from ``hyperparams/ppo.yml`` (the id's entry, ``--hyperparams`` for
another file), read as for stable-baselines3 and mapped to RLlib's PPO (``rllib_settings``):
one update per ``n_steps`` steps of every robot, minibatches of ``batch_size``, ``n_epochs``
epochs, the same learning rate, discount, GAE, clip range, entropy and value coefficients and
gradient norm, separate actor and critic MLPs of ``net_arch``, a state-independent log std
starting at ``log_std_init``, and observations normalised by RLlib's running ``MeanStdFilter``
(clipped like ``VecNormalize``). What differs from stable-baselines3: rewards are not
normalised, advantages are standardised over the whole batch, not per minibatch.

A run folder, ``runs/rllib-ppo/<env>_<n>/``, holds ``config.yml`` (the hyperparameters, env
kwargs and the RLlib settings used), ``args.yml``, ``command.txt``, RLlib checkpoints
(``checkpoints/rllib_<steps>_steps/``, written to a temporary folder and renamed) each with
the deterministic actor beside it (``checkpoints/actor_<steps>_steps.pt``), the final actor
``actor.pt``, the best evaluated one ``best_actor.pt``, ``evaluations.npz`` and TensorBoard
logs under ``tb/``. The actors are the TorchScript format of ``husky_gym.policies.export``
(observation filter, mean action, action bounds), so ``evaluate.py`` evaluates the run folder
beside the baselines without Ray installed. Needs the ``ray`` extra (``pip install
"husky-gym[ray]"``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import math
import os
import re
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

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
    TrainArgs,
    TrainingInterrupted,
    resume_command,
    session_seed,
)

ALGO_DIR = "rllib-ppo"  # run folders: <run dir>/rllib-ppo/<env>_<n>/
ENV_PREFIX = "husky_gym:"  # the RLlib env name of an id: husky_gym:<id>
CHECKPOINT_RE = re.compile(r"^rllib_(\d+)_steps$")
ACTOR_FILE, BEST_ACTOR_FILE = "actor.pt", "best_actor.pt"
# What the EnvRunners' env keeps of the info, for the episode metrics (the rest is dropped
# before RLlib copies it into every step of its episodes).
INFO_KEYS = ("failure", "x_position")
LAYOUT_DEFAULTS = {"num_env_runners": 2, "num_learners": 0}
# SB3 PPO keywords the mapping reads; any other keyword must keep SB3's default.
_MAPPED = ("n_steps", "batch_size", "n_epochs", "learning_rate", "gamma", "gae_lambda",
           "clip_range", "ent_coef", "vf_coef", "max_grad_norm")
_IGNORED = ("stats_window_size",)  # logging only
_POLICY_KWARGS = ("net_arch", "log_std_init", "ortho_init")


# ------------------------------------------------------------------------ the workers' env


class NextStepAutoreset(gym.vector.VectorWrapper):
    """A ``HuskyVectorEnv`` (SAME_STEP autoreset) in the NEXT_STEP convention of RLlib's
    EnvRunners.

    RLlib's ``SingleAgentEnvRunner`` takes the observation of the step after an episode's last
    as the next episode's first and drops that step's action and reward, as Gymnasium's
    NEXT_STEP vector envs behave. The native env resets a finished robot within the step
    instead, returning the new episode's first observation. So here the step that ends an
    episode returns its last observation and info (``final_obs``, ``final_info``), and on
    the next step that robot, stepped with the others, is reset again (``reset_mask``): the
    observation returned is the state it is in, its reward 0 and its flags False. Each
    finished episode costs one discarded step; every transition RLlib records is one the
    robot made.

    The info keeps only ``info_keys`` (with their ``_key`` masks).
    """

    def __init__(self, env: gym.vector.VectorEnv, info_keys: tuple[str, ...] = INFO_KEYS) -> None:
        super().__init__(env)
        mode = env.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(f"NextStepAutoreset wraps a SAME_STEP vector env, got {mode}")
        self.metadata = {**env.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self.info_keys = tuple(info_keys)
        self._pending = np.zeros(env.num_envs, dtype=bool)

    def _kept(self, info: dict[str, Any]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key in self.info_keys:
            if key in info:
                out[key] = np.asarray(info[key])
                out[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
        return out

    def reset(self, *, seed: Any = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        if options and "reset_mask" in options:
            self._pending &= ~np.asarray(options["reset_mask"], dtype=bool)
        else:
            self._pending[:] = False
        return obs, self._kept(info)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(actions)
        pending = self._pending
        ended = (terminated | truncated) & ~pending
        out = self._kept(info)
        if ended.any():
            obs = obs.copy()
            final_obs, final_info = info["final_obs"], info["final_info"]
            for i in np.flatnonzero(ended):
                obs[i] = final_obs[i]
            for key in self.info_keys:
                if key in out:
                    out[key] = np.where(ended, np.asarray(final_info[key]), out[key])
        if pending.any():
            fresh, fresh_info = self.env.reset(options={"reset_mask": pending})
            obs = obs.copy()
            obs[pending] = fresh[pending]
            reward = np.where(pending, 0.0, reward)
            terminated, truncated = terminated & ~pending, truncated & ~pending
            for key in self.info_keys:
                if key in out:
                    out[key] = np.where(pending, np.asarray(fresh_info[key]), out[key])
        self._pending = ended
        return obs, reward, terminated, truncated, out


def make_env(config: dict[str, Any]) -> gym.vector.VectorEnv:
    """The env creator RLlib's EnvRunners call (registered as ``husky_gym:<id>``).

    ``config`` is RLlib's env context: ``env_id``, ``num_envs``, ``threads`` and the env
    kwargs. Imports ``husky_gym`` (registering the ids) in whichever Ray worker calls it and
    builds the id's native vector env, wrapped in ``NextStepAutoreset``.
    """
    import husky_gym  # noqa: F401  (registers the ids in this worker)

    kwargs = dict(config)
    env_id = kwargs.pop("env_id")
    num_envs = int(kwargs.pop("num_envs", 1))
    threads = int(kwargs.pop("threads", 1))
    vec = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                       threads=threads, **kwargs)
    return NextStepAutoreset(vec)


def on_episode_end(*, episode: Any, metrics_logger: Any = None, **kwargs: Any) -> None:
    """RLlib callback: each finished episode's success, failure and distance, averaged per
    iteration into the result's ``env_runners`` (``husky_success``, ``husky_failure_<name>``,
    ``husky_distance_m``)."""
    if metrics_logger is None:
        return
    from husky_gym.envs.task import FAILURES

    first, last = episode.get_infos(0), episode.get_infos(-1)
    failure = last.get("failure")
    metrics_logger.log_value("husky_success", float(failure is None), reduce="mean")
    for name in FAILURES:
        metrics_logger.log_value(f"husky_failure_{name}", float(failure == name),
                                 reduce="mean")
    if "x_position" in last and "x_position" in first:
        metrics_logger.log_value("husky_distance_m",
                                 float(last["x_position"]) - float(first["x_position"]),
                                 reduce="mean")


def observation_filter(env: Any = None, spaces: Any = None, device: Any = None,
                       clip: float = 10.0) -> Any:
    """The EnvRunners' env-to-module connector: RLlib's running ``MeanStdFilter``."""
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    return MeanStdFilter(clip_by_value=clip)


# ------------------------------------------------------------------------ hyperparameters


def _ppo_defaults() -> dict[str, Any]:
    from stable_baselines3 import PPO

    return {name: p.default for name, p in inspect.signature(PPO.__init__).parameters.items()
            if p.default is not inspect.Parameter.empty}


def rllib_settings(params: hp.Hyperparams, robots: int, where: str) -> dict[str, Any]:
    """RLlib's PPO settings for an entry of ``hyperparams/ppo.yml`` trained on ``robots``
    robots in all; ValueError for what RLlib's PPO would do otherwise than SB3's."""
    defaults = _ppo_defaults()
    kw = params.algo_kwargs
    for key, value in kw.items():
        if key in _MAPPED or key in _IGNORED:
            continue
        if value != defaults.get(key, object()):
            raise ValueError(f"{where}: {key}={value!r} has no equivalent in the RLlib backend "
                             f"(it maps {list(_MAPPED)}; other PPO keywords must keep SB3's "
                             "defaults)")
    value = {k: kw.get(k, defaults[k]) for k in _MAPPED}
    for key in ("learning_rate", "clip_range"):
        if not isinstance(value[key], (int, float)) or isinstance(value[key], bool):
            raise ValueError(f"{where}: {key} must be a number for the RLlib backend "
                             f"(schedules are not mapped), got {value[key]!r}")
    if params.policy != "MlpPolicy":
        raise ValueError(f"{where}: the RLlib backend builds MLP policies (policy MlpPolicy), "
                         f"got {params.policy!r}")
    pk = params.policy_kwargs
    unknown = [k for k in pk if k not in _POLICY_KWARGS]
    if unknown:
        raise ValueError(f"{where}: policy_kwargs {unknown} are not mapped by the RLlib backend "
                         f"(it maps {list(_POLICY_KWARGS)})")
    arch = pk.get("net_arch", [64, 64])
    if isinstance(arch, dict):
        pi, vf = list(arch.get("pi", [64, 64])), list(arch.get("vf", [64, 64]))
        if pi != vf:
            raise ValueError(f"{where}: net_arch pi {pi} and vf {vf} differ; RLlib's default "
                             "PPO module gives actor and critic the same hidden layers")
        arch = pi
    normalize = params.normalize or {}
    obs_filter = params.normalize is not None and bool(normalize.get("norm_obs", True))
    return {
        "train_batch_size_per_learner": int(value["n_steps"]) * robots,
        "minibatch_size": int(value["batch_size"]),
        "num_epochs": int(value["n_epochs"]),
        "lr": float(value["learning_rate"]),
        "gamma": float(value["gamma"]),
        "lambda_": float(value["gae_lambda"]),
        "clip_param": float(value["clip_range"]),
        "entropy_coeff": float(value["ent_coef"]),
        "vf_loss_coeff": float(value["vf_coef"]),
        "vf_clip_param": float("inf"),  # SB3 does not clip the value loss
        "grad_clip": float(value["max_grad_norm"]),
        "grad_clip_by": "global_norm",
        "use_kl_loss": False,  # SB3's PPO has no KL penalty
        "fcnet_hiddens": [int(n) for n in arch],
        "fcnet_activation": "tanh",
        "vf_share_layers": False,
        "free_log_std": True,
        "log_std_init": float(pk.get("log_std_init", 0.0)),
        "ortho_init": bool(pk.get("ortho_init", True)),
        "observation_filter": obs_filter,
        "clip_obs": float(normalize.get("clip_obs", 10.0)),
    }


def ppo_config(settings: dict[str, Any], env_id: str, env_kwargs: dict[str, Any],
               args: TrainArgs, seed: int) -> Any:
    """The ``PPOConfig`` of a run: its recorded ``settings`` with the session's layout."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    runners, per_runner = args.num_env_runners, args.envs_per_runner
    robots = max(runners, 1) * per_runner
    batch = settings["train_batch_size_per_learner"]
    gpus = 1 if args.device.startswith("cuda") else 0
    env_config = {"env_id": env_id, "threads": args.sim_threads, **env_kwargs}
    config = (
        PPOConfig()
        .environment(ENV_PREFIX + env_id, env_config=env_config)
        .env_runners(num_env_runners=runners, num_envs_per_env_runner=per_runner,
                     num_cpus_per_env_runner=1,
                     rollout_fragment_length=math.ceil(batch / robots),
                     gym_env_vectorize_mode="vector_entry_point",
                     env_to_module_connector=(_FilterFactory(settings["clip_obs"])
                                              if settings["observation_filter"] else None))
        .learners(num_learners=args.num_learners, num_gpus_per_learner=gpus)
        .training(train_batch_size_per_learner=batch,
                  minibatch_size=settings["minibatch_size"],
                  num_epochs=settings["num_epochs"], lr=settings["lr"],
                  gamma=settings["gamma"], lambda_=settings["lambda_"],
                  clip_param=settings["clip_param"], entropy_coeff=settings["entropy_coeff"],
                  vf_loss_coeff=settings["vf_loss_coeff"],
                  vf_clip_param=settings["vf_clip_param"], grad_clip=settings["grad_clip"],
                  grad_clip_by=settings["grad_clip_by"], use_kl_loss=settings["use_kl_loss"])
        .rl_module(model_config=DefaultModelConfig(
            fcnet_hiddens=list(settings["fcnet_hiddens"]),
            fcnet_activation=settings["fcnet_activation"],
            vf_share_layers=settings["vf_share_layers"],
            free_log_std=settings["free_log_std"]))
        .callbacks(on_episode_end=on_episode_end)
        .fault_tolerance(restart_failed_env_runners=True, max_num_env_runner_restarts=1000,
                         delay_between_env_runner_restarts_s=1.0)
        .reporting(min_time_s_per_iteration=0, min_sample_timesteps_per_iteration=0)
        .debugging(seed=seed, log_level="WARN")
    )
    return config


class _FilterFactory:
    """A picklable ``env_to_module_connector`` callable: ``observation_filter`` with ``clip``."""

    def __init__(self, clip: float) -> None:
        self.clip = clip

    def __call__(self, env: Any = None, spaces: Any = None, device: Any = None) -> Any:
        return observation_filter(env, spaces, device, clip=self.clip)


# ------------------------------------------------------------------------ the actor


def obs_filter_stats(algo: Any) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(mean, divisor, clip) of the run's merged observation filter, or None without one:
    RLlib normalises as ``clip((obs - mean) / divisor, -clip, clip)``, ``divisor`` the
    float32 ``std + SMALL_NUMBER`` it computes."""
    from ray.rllib.utils.filter import RunningStat
    from ray.rllib.utils.numpy import SMALL_NUMBER

    state = algo.env_runner.get_state(components="env_to_module_connector")
    pieces = state.get("env_to_module_connector", {})
    filt = pieces.get("MeanStdFilter")
    if not filt:
        return None
    (agent_state,) = filt.values()
    stats = RunningStat.from_state(agent_state["running_stats"][0])
    divisor = (stats.std + SMALL_NUMBER).astype(np.float32)  # as MeanStdFilter computes it
    return (np.asarray(stats.mean, np.float64), divisor.astype(np.float64),
            float(agent_state["clip_by_value"]))


def actor_module(algo: Any, env_id: str, env_kwargs: dict[str, Any], source: str) -> Any:
    """The run's deterministic actor as ``husky_gym.policies.export.DeployedActor``: the
    observation filter, the actor MLP's mean action, clipped to the action bounds."""
    import copy
    import json

    import ray
    import torch
    from torch import nn

    from husky_gym.policies.export import DeployedActor, jsonable

    module = algo.get_module()
    layers = [copy.deepcopy(module.encoder.actor_encoder.net.mlp),
              copy.deepcopy(module.pi.net.mlp)]
    net = nn.Sequential(*layers).to("cpu").float().eval()
    for p in net.parameters():
        p.requires_grad_(False)
    env = gym.make(env_id, **env_kwargs)
    try:
        space = env.action_space
        obs_dim = int(env.observation_space.shape[0])
        structure = getattr(env.unwrapped, "observation_structure", None)
        units = getattr(env.unwrapped, "observation_units", None)
        obs_low, obs_high = env.observation_space.low, env.observation_space.high
    finally:
        env.close()
    stats = obs_filter_stats(algo)
    mean = var = None
    clip = 10.0
    if stats is not None:
        mean, divisor, clip = stats
        var = divisor ** 2  # DeployedActor divides by sqrt(var + 0)
    metadata = {
        "format_version": runs.EXPORT_FORMAT_VERSION, "format": "torchscript", "algo": "PPO",
        "backend": "rllib", "source": source, "env_id": env_id,
        "env_kwargs": jsonable(env_kwargs), "obs_dim": obs_dim,
        "action_dim": int(space.shape[0]), "action_low": space.low.tolist(),
        "action_high": space.high.tolist(), "observation_low": obs_low.tolist(),
        "observation_high": obs_high.tolist(), "observation_structure": jsonable(structure),
        "observation_units": jsonable(units), "normalised": stats is not None,
        "clip_obs": clip,
        "input": "obs: float32 (batch, obs_dim), in the env's layout and units, clipped to "
                 "observation_low/high as the env does",
        "output": "action: float32 (batch, action_dim), the env's action",
        "torch_version": torch.__version__, "ray_version": ray.__version__,
    }
    return DeployedActor(net, obs_dim, space.low, space.high, False, mean, var, clip, 0.0,
                         json.dumps(metadata, sort_keys=True)).eval()


def save_actor(module: Any, path: Path) -> None:
    """The actor as TorchScript with its metadata (``husky_gym.policies.export``'s format),
    written atomically."""
    import io

    import torch

    buffer = io.BytesIO()
    torch.jit.save(torch.jit.script(module), buffer,
                   _extra_files={runs.METADATA_FILE: module.metadata_json})
    runs.atomic_write(path, lambda f: f.write(buffer.getvalue()))


def evaluate_actor(module: Any, env_id: str, env_kwargs: dict[str, Any], seeds: list[int],
                   threads: int = 1) -> tuple[list[float], list[int], list[bool]]:
    """(returns, lengths, successes) of the actor's episodes of ``seeds`` on the native
    vector env, one robot per seed, each counted to its first end."""
    import torch

    vec = gym.make_vec(env_id, num_envs=len(seeds), vectorization_mode="vector_entry_point",
                       threads=threads, **env_kwargs)
    try:
        obs, _ = vec.reset(seed=[int(s) for s in seeds])
        n = len(seeds)
        returns, lengths = np.zeros(n), np.zeros(n, dtype=int)
        success = np.zeros(n, dtype=bool)
        running = np.ones(n, dtype=bool)
        while running.any():
            with torch.no_grad():
                action = module(torch.as_tensor(obs)).numpy()
            obs, reward, terminated, truncated, info = vec.step(action)
            returns[running] += reward[running]
            lengths[running] += 1
            done = (terminated | truncated) & running
            for i in np.flatnonzero(done):
                success[i] = info["final_info"]["failure"][i] is None
            running &= ~(terminated | truncated)
    finally:
        vec.close()
    return returns.tolist(), lengths.tolist(), success.tolist()


# ------------------------------------------------------------------------ run folders


def checkpoints(run: Path) -> list[tuple[int, Path]]:
    """(steps, folder) of the run's complete RLlib checkpoints, oldest first."""
    found = []
    for p in (run / runs.CHECKPOINTS_DIR).glob("rllib_*_steps"):
        m = CHECKPOINT_RE.match(p.name)
        if m and p.is_dir() and (p / "rllib_checkpoint.json").is_file():
            found.append((int(m.group(1)), p))
    return sorted(found)


def _save_checkpoint(algo: Any, run: Path, steps: int) -> Path:
    """``checkpoints/rllib_<steps>_steps/`` (written to a hidden folder, then renamed)."""
    folder = run / runs.CHECKPOINTS_DIR
    final = folder / f"rllib_{steps}_steps"
    tmp = folder / f".rllib_{steps}_steps.{os.getpid()}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    algo.save_to_path(str(tmp.resolve()))
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    return final


# ------------------------------------------------------------------------ training


def _start_ray(args: TrainArgs) -> bool:
    """Connect to ``--address``, or start Ray on this machine; True if this process started
    it (and so shuts it down)."""
    import logging

    import ray

    logging.getLogger("ray.rllib").setLevel(logging.WARNING)
    # "You are running PPO on the new API stack!": on purpose
    logging.getLogger("ray.rllib.algorithms.algorithm_config").setLevel(logging.ERROR)
    if ray.is_initialized():
        return False
    common = {"include_dashboard": False, "logging_level": logging.WARNING,
              "log_to_driver": True}
    if args.address:
        ray.init(address=args.address, **common)
        return True
    # Every EnvRunner and Learner actor asks for a CPU: a local Ray offers at least that many.
    cpus = max(os.cpu_count() or 1, args.num_env_runners + args.num_learners)
    ray.init(num_cpus=cpus, **common)
    return True


def register_env_creator(env_id: str) -> None:
    from ray.tune.registry import register_env

    register_env(ENV_PREFIX + env_id, make_env)


def init_module(algo: Any, log_std: float, ortho: bool) -> None:
    """A new run's RLModule initialised as stable-baselines3 initialises its PPO policy, on
    every learner, then synced to the EnvRunners: the free log std at ``log_std_init`` and,
    with ``ortho_init`` (SB3's default), orthogonal weights and zero biases, gain sqrt(2) in
    the hidden layers, 0.01 in the action mean's layer and 1 in the value layer. The small
    action layer matters on the residual envs: the first actions are near zero, the base
    controller alone, instead of RLlib's default initialisation's large random residuals."""

    def initialise(learner: Any) -> None:
        import torch
        from ray.rllib.core import DEFAULT_MODULE_ID

        module = learner.module[DEFAULT_MODULE_ID]
        with torch.no_grad():
            module.pi.log_std.fill_(log_std)
            if not ortho:
                return
            for part, gain in ((module.encoder.actor_encoder, math.sqrt(2)),
                               (module.encoder.critic_encoder, math.sqrt(2)),
                               (module.pi.net, 0.01), (module.vf.net, 1.0)):
                for layer in part.modules():
                    if isinstance(layer, torch.nn.Linear):
                        torch.nn.init.orthogonal_(layer.weight, gain=gain)
                        layer.bias.zero_()

    from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_RL_MODULE

    algo.learner_group.foreach_learner(initialise)
    # Pushed to every EnvRunner and waited for: sync_weights sends the weights without waiting
    # and skips a runner with a request of that kind still in flight (one from the build),
    # which would leave the first iteration sampling with RLlib's own initialisation.
    state = algo.learner_group.get_state(components=f"{COMPONENT_LEARNER}/{COMPONENT_RL_MODULE}",
                                         inference_only=True)
    weights = {COMPONENT_RL_MODULE: state[COMPONENT_LEARNER][COMPONENT_RL_MODULE]}
    algo.env_runner_group.foreach_env_runner(lambda runner: runner.set_state(weights),
                                             local_env_runner=True)


class _Writer:
    """TensorBoard scalars under the run's tb/, with the tags SB3 runs use where they mean the
    same (``rollout/ep_rew_mean``, ``time/fps``, ``env/success_rate``, ``eval/mean_reward``)."""

    def __init__(self, folder: Path) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(log_dir=str(folder))

    def iteration(self, result: dict[str, Any], steps: int, fps: float) -> None:
        runners = result.get("env_runners", {})
        learner = result.get("learners", {}).get("default_policy", {})
        scalars = {"time/fps": fps,
                   "rollout/ep_rew_mean": runners.get("episode_return_mean"),
                   "rollout/ep_len_mean": runners.get("episode_len_mean"),
                   "env/success_rate": runners.get("husky_success"),
                   "env/distance_m": runners.get("husky_distance_m"),
                   "train/policy_loss": learner.get("policy_loss"),
                   "train/value_loss": learner.get("vf_loss"),
                   "train/entropy": learner.get("entropy"),
                   "train/approx_kl": learner.get("mean_kl_loss"),
                   "train/explained_variance": learner.get("vf_explained_var"),
                   "rllib/healthy_env_runners":
                       result.get("fault_tolerance", {}).get("num_healthy_workers"),
                   "rllib/env_runner_restarts":
                       result.get("fault_tolerance", {}).get("num_remote_worker_restarts")}
        for key, value in runners.items():
            if key.startswith("husky_failure_"):
                scalars[f"env/failure_{key[len('husky_failure_'):]}"] = value
        for tag, value in scalars.items():
            if value is not None and np.isfinite(float(value)):
                self.writer.add_scalar(tag, float(value), steps)

    def evaluation(self, returns: list[float], lengths: list[int], successes: list[bool],
                   steps: int) -> None:
        self.writer.add_scalar("eval/mean_reward", float(np.mean(returns)), steps)
        self.writer.add_scalar("eval/mean_ep_length", float(np.mean(lengths)), steps)
        self.writer.add_scalar("eval/success_rate", float(np.mean(successes)), steps)

    def close(self) -> None:
        self.writer.close()


def _learn(plan: Plan, run: Path, session: RLlibSession, stop: StopOnSigint) -> Path:
    """Training iterations up to the plan's total; ``session.num_timesteps`` follows them."""
    args, algo, on_iteration = plan.args, session.algo, session.on_iteration
    start = session.num_timesteps
    robots = max(args.num_env_runners, 1) * args.envs_per_runner
    if args.verbose:
        where = args.address or "a Ray started on this machine"
        batch = plan.config["rllib"]["train_batch_size_per_learner"]
        print(f"rllib: {args.env} on {where}: {args.num_env_runners} EnvRunner(s) x "
              f"{args.envs_per_runner} robot(s), {args.num_learners or 'no'} Learner actor(s) "
              f"(0: learning in this process), {batch} "
              f"steps per update; run folder {run}", flush=True)
        if plan.resume.path is not None:
            print(f"resuming {run} at step {start} from {plan.resume.path}", flush=True)
    logs = run / runs.TENSORBOARD_DIR
    sessions = len(list(logs.glob("rllib_ppo_*"))) if logs.is_dir() else 0
    writer = _Writer(logs / f"rllib_ppo_{sessions + 1}")
    eval_seeds = [args.seed + EVAL_SEED_OFFSET + i for i in range(args.eval_episodes)]
    history = plan.history
    steps = start
    next_eval = (steps // args.eval_freq + 1) * args.eval_freq
    next_ckpt = (steps // args.checkpoint_freq + 1) * args.checkpoint_freq
    bar = _progress(plan.total, start, args.progress_bar)
    t0 = last_line = time.monotonic()
    last_return: float | None = None
    try:
        while steps < plan.total:
            began = time.monotonic()
            result = algo.train()
            new_steps = int(result["num_env_steps_sampled_lifetime"])
            fps = (new_steps - steps) / max(time.monotonic() - began, 1e-9)
            steps = session.num_timesteps = new_steps
            writer.iteration(result, steps, fps)
            if on_iteration is not None:
                on_iteration(algo, result)
            if bar is not None:
                bar.update(min(steps, plan.total) - bar.n)
            done = steps >= plan.total
            if steps >= next_eval or done:
                next_eval = (steps // args.eval_freq + 1) * args.eval_freq
                last_return = _evaluate(plan, run, algo, steps, eval_seeds, history, writer)
            if steps >= next_ckpt or done or stop.requested:
                next_ckpt = (steps // args.checkpoint_freq + 1) * args.checkpoint_freq
                stop.saving = True
                _checkpoint(plan, run, algo, steps, final=done or stop.requested)
                stop.saving = False
            now = time.monotonic()
            if bar is None and args.verbose and (now - last_line >= PROGRESS_INTERVAL_S or done):
                last_line = now
                rate = (steps - start) / max(now - t0, 1e-9)
                extra = "" if last_return is None else f", eval return {last_return:.1f}"
                print(f"train: {steps:,}/{plan.total:,} steps, {rate:,.0f} steps/s{extra}, "
                      f"{robots} robots, healthy runners "
                      f"{result['fault_tolerance'].get('num_healthy_workers')}", flush=True)
            if stop.requested and not done:
                print(f"\ninterrupted at step {steps}; saved its checkpoint. Continue with: "
                      f"{resume_command(run)}", flush=True)
                raise TrainingInterrupted(run, steps, checkpoints(run)[-1][1])
    finally:
        if bar is not None:
            bar.close()
        writer.close()
    return run


def _progress(total: int, start: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=start, unit="steps", dynamic_ncols=True)


def _evaluate(plan: Plan, run: Path, algo: Any, steps: int, seeds: list[int],
              history: runs.EvalHistory, writer: _Writer) -> float:
    args = plan.args
    module = actor_module(algo, args.env, plan.params.env_kwargs, str(run))
    best = history.best_mean_reward
    returns, lengths, successes = [], [], []
    for i in range(0, len(seeds), MAX_EVAL_ROBOTS):
        r, n, s = evaluate_actor(module, args.env, without_curriculum(plan.params.env_kwargs),
                                 seeds[i:i + MAX_EVAL_ROBOTS], args.sim_threads)
        returns += r
        lengths += n
        successes += s
    history.timesteps.append(steps)
    history.results.append(returns)
    history.ep_lengths.append(lengths)
    history.successes.append(successes)
    history.save(run / runs.EVALUATIONS_FILE)
    writer.evaluation(returns, lengths, successes, steps)
    mean = float(np.mean(returns))
    if mean > best:
        save_actor(module, run / BEST_ACTOR_FILE)
        if args.verbose:
            print(f"eval at step {steps}: return {mean:.1f}, success {np.mean(successes):.0%}"
                  f" (new best: {BEST_ACTOR_FILE})", flush=True)
    elif args.verbose:
        print(f"eval at step {steps}: return {mean:.1f}, success {np.mean(successes):.0%}",
              flush=True)
    return mean


def _checkpoint(plan: Plan, run: Path, algo: Any, steps: int, final: bool) -> Path:
    """An RLlib checkpoint and its actor; at the end also ``actor.pt``."""
    module = actor_module(algo, plan.args.env, plan.params.env_kwargs, str(run))
    save_actor(module, run / runs.CHECKPOINTS_DIR / f"actor_{steps}_steps.pt")
    path = _save_checkpoint(algo, run, steps)
    if final:
        save_actor(module, run / ACTOR_FILE)
    if plan.args.verbose >= 2 or (final and plan.args.verbose):
        print(f"saved {path}" + (f" and {run / ACTOR_FILE}" if final else ""), flush=True)
    return path


# ------------------------------------------------------------------------ the backend


class RLlibBackend(Backend):
    """``--backend rllib``: RLlib's PPO, sampling in EnvRunner processes."""

    name = "rllib"
    algos = ("ppo",)
    hp_backend = "sb3"  # hyperparams/ppo.yml, mapped by rllib_settings
    has_n_envs = False  # the robots are --num-env-runners x --envs-per-runner

    def run_kind(self, algo: str) -> str:
        return ALGO_DIR

    def check_flags(self, args: TrainArgs) -> None:
        if args.vec_env != "native":
            raise ValueError("--vec-env: the RLlib backend's EnvRunners build the native "
                             "vector env; leave --vec-env out")
        if args.n_envs is not None:
            raise ValueError("--n-envs: with --backend rllib the robots are --num-env-runners "
                             "x --envs-per-runner")

    def layout(self, args: TrainArgs, n_envs: int) -> TrainArgs:
        """Runners and robots per runner filled in: by default the file's n_envs spread over
        the runners (at least one robot each)."""
        runners = (LAYOUT_DEFAULTS["num_env_runners"] if args.num_env_runners is None
                   else args.num_env_runners)
        per_runner = args.envs_per_runner or max(1, math.ceil(n_envs / max(runners, 1)))
        learners = (LAYOUT_DEFAULTS["num_learners"] if args.num_learners is None
                    else args.num_learners)
        return dataclasses.replace(args, num_env_runners=runners, envs_per_runner=per_runner,
                                   num_learners=learners)

    def resumed_layout(self, args: TrainArgs, recorded: dict[str, Any],
                       n_envs: int) -> TrainArgs:
        layout = {k: (getattr(args, k) if getattr(args, k) is not None else recorded.get(k))
                  for k in ("num_env_runners", "envs_per_runner", "num_learners")}
        return self.layout(dataclasses.replace(args, **layout), n_envs)

    def robots(self, args: TrainArgs) -> int | None:
        if args.envs_per_runner is None or args.num_env_runners is None:
            return None
        return max(args.num_env_runners, 1) * args.envs_per_runner

    def settings(self, params: hp.Hyperparams, robots: int, where: str) -> dict[str, Any]:
        return {"rllib": rllib_settings(params, robots, where)}

    def check_resumed_config(self, config: dict[str, Any], where: str) -> None:
        if not isinstance(config.get("rllib"), dict):
            raise ValueError(f"--resume: {where} has no rllib settings")

    def resume_point(self, run: Path, explicit: Path | None,
                     params: hp.Hyperparams) -> ResumePoint:
        found = checkpoints(run)
        newest = found[-1] if found else None
        if explicit is not None:  # a checkpoint folder given: it must be the newest
            m = CHECKPOINT_RE.match(explicit.name)
            if not m or newest is None or newest[1].resolve() != explicit.resolve():
                raise ValueError(f"--resume {explicit}: resume the run folder ({run}) from its "
                                 "newest checkpoint")
        if newest is None:
            return ResumePoint()
        return ResumePoint(steps=newest[0], path=newest[1])

    @contextlib.contextmanager
    def session(self, plan: Plan, on_iteration: Callable[[Any, dict[str, Any]], None]
                | None = None) -> Iterator[RLlibSession]:
        """RLlib's PPO for the plan, on a Ray this process starts or joins (``--address``).

        ``on_iteration(algo, result)``, if given, is called after every training iteration with
        the RLlib ``Algorithm`` and the iteration's result dict (the tests kill an EnvRunner
        there)."""
        try:
            import ray  # noqa: F401
            from ray.rllib.algorithms.ppo import PPOConfig  # noqa: F401
        except ImportError as err:
            raise ValueError('the RLlib backend needs Ray RLlib: pip install "husky-gym[ray]" '
                             f"({err})") from err
        args, settings = plan.args, plan.config["rllib"]
        started = _start_ray(args)
        algo = None
        try:
            register_env_creator(args.env)
            seed = session_seed(args.seed, plan.start)
            config = ppo_config(settings, args.env, plan.params.env_kwargs, args, seed)
            algo = config.build_algo()
            if plan.resume.path is not None:
                algo.restore_from_path(str(plan.resume.path.resolve()))
            else:
                init_module(algo, settings["log_std_init"], settings["ortho_init"])
            yield RLlibSession(algo, plan.start, on_iteration)
        finally:
            if algo is not None:
                algo.stop()
            if started:
                import ray

                ray.shutdown()


class RLlibSession:
    def __init__(self, algo: Any, steps: int,
                 on_iteration: Callable[[Any, dict[str, Any]], None] | None) -> None:
        self.algo, self.num_timesteps, self.on_iteration = algo, steps, on_iteration

    def learn(self, plan: Plan, run: Path, stop: StopOnSigint) -> Path:
        return _learn(plan, run, self, stop)

    def finish(self, plan: Plan) -> None:
        """Every checkpoint writes its actor; nothing is left behind to bring up."""


__all__ = ["ALGO_DIR", "NextStepAutoreset", "RLlibBackend", "actor_module", "checkpoints",
           "evaluate_actor", "make_env", "obs_filter_stats", "ppo_config", "rllib_settings",
           "save_actor"]
