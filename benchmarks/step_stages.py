"""Where an env step's time goes: milliseconds per step in each stage of the batched step.

    python benchmarks/step_stages.py [--robots 1 64] [--steps 12000] [--repeats 3]
        [--id HuskyNarrowPath-v1] [--base none] [--threads 1] [--actions zero random]

N robots (N = 1: ``gym.make``; N > 1: the native vector env) step ``--steps // N`` times, from
``reset(seed=repeat)``, with zero actions (the open-loop gait, no EDF saturation; without a base
thrust it falls in roll after a few seconds, on the MPC it mostly walks whole episodes) or uniform
random ones (EDFs saturate, some feet are out of reach, and an episode ends every ~70 steps, so
most steps of 64 robots reset one). Every stage of ``HuskyBatch`` is
timed where it is called, the outermost stage owning what it calls: a reset (SAME_STEP autoreset:
draw, restart, measure and observe the robots that ended) is one stage, the measurement inside
it is not counted again. "rest" is the step's wall time minus the stages': the vector env's
and single env's own code, the step's arithmetic between stages, the timers. Medians over
``--repeats`` of each stage's ms per env step; the physics' share and the ratio
N x frame_skip x (bare single-threaded ``mj_step``, timed in the same run) / (step time).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from timing import mj_steps_per_second, random_actions, step_through

import husky_gym  # noqa: F401
from husky_gym.envs import task as signals
from husky_gym.robot.model import build_model
from husky_gym.robot.params import RobotParams, SceneParams

# (stage, where its function lives, attribute): timed in this order of the step.
_BATCH_STAGES = (("check actions", "batch", "check_actions"),
                 ("thrust command", "batch", "_thrust_command"),
                 ("leg pipeline", "pipeline", "step_trusted"),
                 ("disturbances", "batch", "_disturbances"),
                 ("write controls", "sim", "set_controls"),
                 ("physics", "sim", "step"),
                 ("measure", "batch", "_measure"),
                 ("reset", "batch", "reset"))
_SIGNAL_STAGES = ("observation", "reward_terms", "total_reward", "failure_codes", "info")
STAGES = tuple(s for s, _, _ in _BATCH_STAGES[:-1]) + _SIGNAL_STAGES + ("reset", "rest")


class _Clock:
    """Per-stage seconds; a call inside another timed call counts for the outer one only."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self._depth = 0

    def wrap(self, stage: str, f: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            if self._depth:
                return f(*args, **kwargs)
            self._depth += 1
            start = time.perf_counter()
            try:
                return f(*args, **kwargs)
            finally:
                self.seconds[stage] += time.perf_counter() - start
                self._depth -= 1
        return timed

    def clear(self) -> None:
        self.seconds = dict.fromkeys(STAGES, 0.0)


def _instrument(env: Any, clock: _Clock) -> None:
    batch = env.unwrapped.batch
    owners = {"batch": batch, "pipeline": batch.pipeline, "sim": batch.sim}
    for stage, owner, name in _BATCH_STAGES:
        obj = owners[owner]
        setattr(obj, name, clock.wrap(stage, getattr(obj, name)))


def _run(env: Any, steps: int, seed: int, zero: bool, clock: _Clock) -> dict[str, float]:
    """ms per env step of each stage over one run of ``steps`` env steps."""
    shape = env.action_space.shape
    actions = (np.zeros((steps, *shape), dtype=np.float32) if zero
               else random_actions(env, steps, seed))
    env.reset(seed=seed)
    clock.clear()
    wall = step_through(env, actions)
    out = {stage: s / steps * 1e3 for stage, s in clock.seconds.items()}
    out["rest"] = wall / steps * 1e3 - sum(out.values())
    out["step"] = wall / steps * 1e3
    return out


def _measure_columns(args: argparse.Namespace, clock: _Clock) -> tuple[dict, float]:
    """Each (N, actions) column's medians, and the bare mj_step time, s."""
    beam = build_model(RobotParams(), SceneParams(name="beam"))
    bare_s = 1.0 / mj_steps_per_second(beam)
    results = {}
    for n in args.robots:
        for kind in args.actions:
            if n == 1:
                env = gym.make(args.id, base_thrust=args.base)
            else:
                env = gym.make_vec(args.id, num_envs=n, base_thrust=args.base,
                                   threads=args.threads, vectorization_mode="vector_entry_point")
            _instrument(env, clock)
            steps = max(args.steps // n, 20)
            runs = [_run(env, steps, r, kind == "zero", clock) for r in range(args.repeats)]
            results[n, kind] = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
            results[n, kind]["frame_skip"] = env.unwrapped.config.frame_skip
            env.close()
    return results, bare_s


def main(argv: list[str] | None = None) -> dict[tuple[int, str], dict[str, float]]:
    """Print the table; returns {(N, actions): {stage: ms per step, "step": ..., ...}}."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, nargs="+", default=[1, 64])
    parser.add_argument("--steps", type=int, default=12_000, help="robot steps per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--id", default="HuskyNarrowPath-v1")
    parser.add_argument("--base", default="none", help="base thrust controller")
    parser.add_argument("--threads", type=int, default=1, help="MuJoCo threads (N > 1)")
    parser.add_argument("--actions", nargs="+", default=["zero", "random"],
                        choices=["zero", "random"])
    args = parser.parse_args(argv)

    clock = _Clock()
    originals = {name: getattr(signals, name) for name in _SIGNAL_STAGES}
    for name, f in originals.items():  # batch.py calls them through the module
        setattr(signals, name, clock.wrap(name, f))
    try:
        results, bare_s = _measure_columns(args, clock)
    finally:
        for name, f in originals.items():
            setattr(signals, name, f)
    columns = list(results)
    print(f"{args.id}, base thrust {args.base}, {args.threads} MuJoCo thread(s); bare mj_step, "
          f"beam model, one thread: {bare_s * 1e6:.1f} us; ms per env step, median of "
          f"{args.repeats}")
    print(f"{'stage':<16}" + "".join(f"{f'N={n} {kind}':>14}" for n, kind in columns))
    rows = {stage: [results[c][stage] for c in columns] for stage in (*STAGES, "step")}
    rows["beside physics"] = [results[c]["step"] - results[c]["physics"] for c in columns]
    for stage, values in rows.items():
        print(f"{stage:<16}" + "".join(f"{v:>14.3f}" for v in values))
    print(f"{'steps/s':<16}" + "".join(f"{n / results[n, k]['step'] * 1e3:>14.0f}"
                                       for n, k in columns))
    for c in columns:
        results[c]["ratio"] = c[0] * results[c]["frame_skip"] * bare_s * 1e3 / results[c]["step"]
    print(f"{'ratio':<16}" + "".join(f"{results[c]['ratio']:>14.2f}" for c in columns))
    return results


if __name__ == "__main__":
    main()
