"""Statistics of evaluated episodes: one summary row per (env, policy), with Wilson intervals."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from husky_gym.evaluation.runner import METRICS, Episode


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate (sound at 0 % and 100 %, unlike the
    normal approximation)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def summarise(episodes: Iterable[Episode]) -> list[dict[str, Any]]:
    """One row per (env, policy): the success rate with its interval, the mean of every other
    metric (over finite values) and the count of each failure."""
    groups: dict[tuple[str, str], list[Episode]] = {}
    for e in episodes:
        groups.setdefault((e.env, e.policy), []).append(e)
    rows = []
    for (env, policy), eps in groups.items():
        n, wins = len(eps), sum(e.success for e in eps)
        low, high = wilson_interval(wins, n)
        row: dict[str, Any] = {"env": env, "policy": policy, "episodes": n,
                               "success_rate": wins / n, "success_low": low,
                               "success_high": high}
        for metric in METRICS[1:]:
            values = np.array([getattr(e, metric) for e in eps], dtype=float)
            finite = values[np.isfinite(values)]
            row[metric] = float(finite.mean()) if finite.size else math.inf
        failures: dict[str, int] = {}
        for e in eps:
            if e.failure:
                failures[e.failure] = failures.get(e.failure, 0) + 1
        row["failures"] = failures
        rows.append(row)
    return rows
