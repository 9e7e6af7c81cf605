"""Callbacks: the env's own signals to TensorBoard, and VecNormalize statistics kept beside models.

``EvalCallback`` saves ``best_model.zip`` but not the observation statistics that model needs;
``SaveVecNormalizeCallback`` closes that gap when it runs as ``callback_on_new_best``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

# Scalars of the env's info averaged over each rollout and logged under "env/".
_STEP_KEYS = ("roll", "roll_error", "cost", "x_velocity")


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
    """Saves the training env's VecNormalize statistics to ``path`` (use as on-new-best)."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = Path(path)

    def _on_step(self) -> bool:
        vec_normalize = self.model.get_vec_normalize_env()
        if vec_normalize is not None:
            vec_normalize.save(str(self.path))
        return True
