"""Progress lines for training without a progress bar (logs, ``make demo``, CI).

Every ``interval_s`` seconds of wall time one line: steps done of the total, steps per second
over the session, the newest evaluation's mean return, and the time left at that rate.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from stable_baselines3.common.callbacks import BaseCallback

from husky_gym.evaluation.runner import format_seconds


class ProgressLogCallback(BaseCallback):
    """Prints a progress line every ``interval_s`` seconds and a last one at the end.

    Args:
        total_timesteps: the run's total env steps (a resumed run counts from its step 0).
        interval_s: seconds between lines (> 0).
        eval_return: the newest evaluation's mean return, or None before the first.
        clock: seconds, monotonic (a test passes its own).
        out: where lines go (``print`` by default, flushed).
    """

    def __init__(self, total_timesteps: int, interval_s: float = 20.0,
                 eval_return: Callable[[], float | None] | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 out: Callable[[str], None] | None = None) -> None:
        super().__init__()
        if not interval_s > 0:
            raise ValueError(f"interval_s must be > 0, got {interval_s!r}")
        self.total = int(total_timesteps)
        self.interval_s = float(interval_s)
        self.eval_return = eval_return or (lambda: None)
        self.clock = clock
        self.out = out or (lambda line: print(line, flush=True))
        self._t0 = self._last = 0.0
        self._start = 0

    def _on_training_start(self) -> None:
        self._t0 = self._last = self.clock()
        self._start = self.num_timesteps
        self.out(f"train: step {self.num_timesteps:,} of {self.total:,}; a line every "
                 f"{self.interval_s:.0f} s")

    def _on_step(self) -> bool:
        now = self.clock()
        if now - self._last >= self.interval_s:
            self._last = now
            self.out(self.line(now))
        return True

    def _on_training_end(self) -> None:
        now = self.clock()
        elapsed = now - self._t0
        done = self.num_timesteps - self._start
        rate = done / elapsed if elapsed > 0 else 0.0
        self.out(f"train: {self.num_timesteps:,} steps, {done:,} in {format_seconds(elapsed)} "
                 f"({rate:,.0f} steps/s){self._eval_text()}")

    def line(self, now: float) -> str:
        """The progress line at clock time ``now``."""
        elapsed = now - self._t0
        steps = self.num_timesteps
        done = steps - self._start
        rate = done / elapsed if elapsed > 0 else 0.0
        left = max(self.total - steps, 0)
        eta = format_seconds(left / rate) if rate > 0 else "unknown"
        share = 100.0 * steps / self.total if self.total else 100.0
        return (f"train: {steps:,}/{self.total:,} steps ({share:.0f} %), {rate:,.0f} steps/s"
                f"{self._eval_text()}, {format_seconds(elapsed)} elapsed, ETA {eta}")

    def _eval_text(self) -> str:
        value = self.eval_return()
        return "" if value is None else f", eval return {value:.1f}"
