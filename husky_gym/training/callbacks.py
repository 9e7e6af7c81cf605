"""Callbacks: the env's own signals to TensorBoard, evaluations and checkpoints of a run.

``RunEvalCallback`` is SB3's ``EvalCallback`` made to continue a run across resumes: it
evaluates at multiples of the evaluation interval counted from step 0 of the run (not from the
start of the session), starts from the run's kept evaluation history and its best mean return,
and writes ``evaluations.npz``, ``best_model.zip`` and ``best_vecnormalize.pkl`` atomically
(the statistics before their model). ``RolloutCheckpointCallback`` saves checkpoints at rollout
boundaries, where the model is exactly what an uninterrupted run has at that step, and stops
training there when asked to.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import sync_envs_normalization

from husky_gym import runs

# Scalars of the env's info averaged over each rollout and logged under "env/".
_STEP_KEYS = ("roll", "roll_error", "cost", "x_velocity", "curriculum_level")


class EnvSignalsCallback(BaseCallback):
    """Logs reward terms, roll, cone violations and success to TensorBoard under ``env/``."""

    def __init__(self) -> None:
        super().__init__()
        self._sums: dict[str, float] = {}
        self._count = 0
        self._episodes = 0
        self._successes = 0
        self._failures: dict[str, int] = {}

    def _on_step(self) -> bool:
        infos = self.locals.get("infos", [])
        dones = self.locals.get("dones", np.zeros(len(infos), dtype=bool))
        for info, done in zip(infos, dones):
            for key, value in info.items():
                if key.startswith("reward_") or key in _STEP_KEYS:
                    self._sums[key] = self._sums.get(key, 0.0) + float(np.mean(value))
            if "roll" in info:
                self._sums["abs_roll"] = self._sums.get("abs_roll", 0.0) + abs(info["roll"])
            self._count += 1
            if done:
                self._episodes += 1
                failure = info.get("failure")
                if failure is None:
                    self._successes += 1
                else:
                    self._failures[failure] = self._failures.get(failure, 0) + 1
        return True

    def _on_rollout_end(self) -> None:
        if self._count:
            for key, total in self._sums.items():
                self.logger.record(f"env/{key}", total / self._count)
        if self._episodes:
            self.logger.record("env/success_rate", self._successes / self._episodes)
            for failure, n in self._failures.items():
                self.logger.record(f"env/failure_{failure}", n / self._episodes)
        self._sums, self._count = {}, 0
        self._episodes, self._successes, self._failures = 0, 0, {}


class SaveVecNormalizeCallback(BaseCallback):
    """Saves the training env's VecNormalize statistics to ``path``, atomically."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = Path(path)

    def _on_step(self) -> bool:
        vec_normalize = self.model.get_vec_normalize_env()
        if vec_normalize is not None:
            runs.save_stats(vec_normalize, self.path)
        return True


def save_checkpoint(model: Any, run: Path) -> Path:
    """``checkpoints/rl_model_<steps>_steps.zip``, its statistics written first."""
    steps = model.num_timesteps
    path = Path(run) / runs.CHECKPOINTS_DIR / f"rl_model_{steps}_steps.zip"
    stats = model.get_vec_normalize_env()
    if stats is not None:
        runs.save_stats(stats, runs.stats_path_for(path))
    runs.save_model(model, path)
    return path


class StopTraining(Exception):
    """Raised at a rollout boundary when a stop was asked for (training is then saved)."""


class RolloutCheckpointCallback(BaseCallback):
    """A checkpoint at the first rollout boundary at or after every ``save_freq`` steps of
    the run (counted from step 0), and :class:`StopTraining` at the first boundary after
    ``stop_requested()`` turns true.

    At a boundary (the start of a rollout) the last update is complete, so a checkpoint
    there is what an uninterrupted run holds at that step, and a run resumed from it collects
    the same rollouts (same step counts, same evaluation steps) as an uninterrupted one.
    """

    def __init__(self, run: Path, save_freq: int,
                 stop_requested: Callable[[], bool] = lambda: False, verbose: int = 0) -> None:
        super().__init__(verbose)
        if save_freq < 1:
            raise ValueError(f"save_freq must be an integer >= 1, got {save_freq!r}")
        self.run = Path(run)
        self.save_freq = save_freq
        self.stop_requested = stop_requested
        self._start = 0
        self._next = save_freq

    def _on_training_start(self) -> None:
        self._start = self.model.num_timesteps
        self._next = (self._start // self.save_freq + 1) * self.save_freq

    def _on_rollout_start(self) -> None:
        steps = self.model.num_timesteps
        if self.stop_requested():
            raise StopTraining(steps)
        if steps > self._start and steps >= self._next:
            path = save_checkpoint(self.model, self.run)
            self._next = (steps // self.save_freq + 1) * self.save_freq
            if self.verbose >= 2:
                print(f"Saving model checkpoint to {path}")

    def _on_step(self) -> bool:
        return True


class RunEvalCallback(EvalCallback):
    """``EvalCallback`` at multiples of ``eval_freq`` env steps of the whole run.

    ``history`` is the run's evaluation record up to the step training resumes from: new
    entries are appended to it and the best mean return starts from its best, so
    ``best_model.zip`` is the best over the whole run. A resumed session whose first step is
    an evaluation step without an entry (the process stopped during that evaluation)
    evaluates before it trains.
    """

    def __init__(self, eval_env: Any, run: Path, eval_freq: int, n_envs: int,
                 n_eval_episodes: int, history: runs.EvalHistory | None = None,
                 verbose: int = 1) -> None:
        if eval_freq < 1 or n_envs < 1 or n_eval_episodes < 1:
            raise ValueError(f"eval_freq, n_envs and n_eval_episodes must be integers >= 1, "
                             f"got {eval_freq!r}, {n_envs!r}, {n_eval_episodes!r}")
        super().__init__(eval_env, n_eval_episodes=n_eval_episodes,
                         eval_freq=max(eval_freq // n_envs, 1), log_path=None,
                         best_model_save_path=None, verbose=verbose)
        self.run = Path(run)
        history = history or runs.EvalHistory()
        self.evaluations_timesteps = list(history.timesteps)
        self.evaluations_results = list(history.results)
        self.evaluations_length = list(history.ep_lengths)
        self.evaluations_successes = list(history.successes)
        self.best_mean_reward = history.best_mean_reward

    @property
    def last_eval_return(self) -> float | None:
        """The newest evaluation's mean return (resumed runs: kept history included)."""
        if not self.evaluations_results:
            return None
        return float(np.mean(self.evaluations_results[-1]))

    def _on_training_start(self) -> None:
        # n_calls counts env.step calls of the whole run, so the evaluation steps do not move
        # when a run is resumed.
        self.n_calls = self.model.num_timesteps // self.training_env.num_envs
        steps = self.model.num_timesteps
        done = self.evaluations_timesteps and self.evaluations_timesteps[-1] >= steps
        if steps > 0 and self.n_calls % self.eval_freq == 0 and not done:
            self._evaluate()

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            return self._evaluate()
        return True

    def _evaluate(self) -> bool:
        if self.model.get_vec_normalize_env() is not None:
            sync_envs_normalization(self.training_env, self.eval_env)
        self._is_success_buffer = []
        rewards, lengths = evaluate_policy(
            self.model, self.eval_env, n_eval_episodes=self.n_eval_episodes,
            render=self.render, deterministic=self.deterministic,
            return_episode_rewards=True, warn=self.warn, callback=self._log_success_callback)
        steps = self.model.num_timesteps
        mean_reward, std_reward = float(np.mean(rewards)), float(np.std(rewards))
        mean_length, std_length = float(np.mean(lengths)), float(np.std(lengths))
        self.last_mean_reward = mean_reward
        if mean_reward > self.best_mean_reward:
            # The statistics first: a best_model.zip always has its own beside it.
            stats = self.model.get_vec_normalize_env()
            if stats is not None:
                runs.save_stats(stats, self.run / runs.BEST_STATS_FILE)
            runs.save_model(self.model, self.run / runs.BEST_MODEL_FILE)
            self.best_mean_reward = mean_reward
            if self.verbose >= 1:
                print("New best mean reward!")
        self.evaluations_timesteps.append(steps)
        self.evaluations_results.append([float(r) for r in rewards])
        self.evaluations_length.append([int(n) for n in lengths])
        if self._is_success_buffer:
            self.evaluations_successes.append(list(self._is_success_buffer))
        runs.EvalHistory(self.evaluations_timesteps, self.evaluations_results,
                              self.evaluations_length,
                              self.evaluations_successes).save(self.run / runs.EVALUATIONS_FILE)
        if self.verbose >= 1:
            print(f"Eval num_timesteps={steps}, episode_reward={mean_reward:.2f} +/- "
                  f"{std_reward:.2f}")
            print(f"Episode length: {mean_length:.2f} +/- {std_length:.2f}")
        self.logger.record("eval/mean_reward", mean_reward)
        self.logger.record("eval/mean_ep_length", mean_length)
        if self._is_success_buffer:
            self.logger.record("eval/success_rate", float(np.mean(self._is_success_buffer)))
        self.logger.record("time/total_timesteps", steps, exclude="tensorboard")
        self.logger.dump(steps)
        return True
