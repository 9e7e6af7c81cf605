"""Env steps per second and the overhead ratio against bare physics, for each registered id.

    python benchmarks/env_step_rate.py [--steps 3000] [--repeats 5]

ratio = (frame_skip x bare mj_step time) / (env.step time), measured in the same run, for our
ids and for Gymnasium's Ant-v5 (1.0 would mean no overhead at all). Also: `import husky_gym` +
`gym.make` time in a fresh process, and resident memory per extra env instance.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import time

import gymnasium as gym
import mujoco
import numpy as np
from mj_step_rate import steps_per_second  # this folder: the same bare-step timing

import husky_gym  # noqa: F401
from husky_gym.envs import ENV_IDS


def _bare_step_s(model: mujoco.MjModel, steps: int, repeats: int) -> float:
    return 1.0 / steps_per_second(model, steps, repeats)


def _env_step_s(env: gym.Env, steps: int, repeats: int, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps,) + env.action_space.shape).astype(np.float32)
    samples = []
    for r in range(repeats):
        env.reset(seed=r)
        start = time.perf_counter()
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        samples.append((time.perf_counter() - start) / steps)
    return statistics.median(samples)


def _fresh_import_s(env_id: str) -> float:
    code = ("import time; t = time.perf_counter(); import gymnasium as gym, husky_gym; "
            f"gym.make('{env_id}'); print(time.perf_counter() - t); import sys; "
            "print(int(any(m in sys.modules for m in ('torch', 'stable_baselines3'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    if out[1] != "0":
        print("warning: the env path imported torch or stable_baselines3")
    return float(out[0])


def _rss_mb() -> float:
    """Current resident set size (Linux /proc), else the peak."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rows = []
    for env_id in [*sorted(ENV_IDS), "Ant-v5"]:
        env = gym.make(env_id)
        base = env.unwrapped
        model = base.sim.model if hasattr(base, "sim") else base.model
        frame_skip = base.config.frame_skip if hasattr(base, "config") else base.frame_skip
        bare = _bare_step_s(model, 20 * args.steps, args.repeats)
        step = _env_step_s(env, args.steps, args.repeats)
        rows.append((env_id, 1.0 / step, frame_skip * bare / step))
        env.close()
    print(f"{'env':<24} {'steps/s':>9} {'ratio':>6}")
    for env_id, rate, ratio in rows:
        print(f"{env_id:<24} {rate:>9.0f} {ratio:>6.2f}")
    imports = [_fresh_import_s("HuskyNarrowPath-v1") for _ in range(args.repeats)]
    print(f"import husky_gym + gym.make in a fresh process: {statistics.median(imports):.3f} s "
          f"(median of {args.repeats})")
    before = _rss_mb()
    extra = [gym.make("HuskyNarrowPath-v1") for _ in range(10)]
    for env in extra:
        env.reset(seed=0)
    print(f"resident memory per extra env: {(_rss_mb() - before) / len(extra):.2f} MB")


if __name__ == "__main__":
    main()
