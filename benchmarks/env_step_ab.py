"""Env steps/s of two checkouts of husky-gym, taking turns on the same machine.

    python benchmarks/env_step_ab.py --a /path/to/checkout_a --b /path/to/checkout_b
        [--ids HuskyNarrowPath-v1 HuskyNarrowPathPush-v2] [--robots 1 64] [--threads 1 2]
        [--steps 20000] [--single-steps 3000] [--repeats 5]

Each checkout runs in a worker process of its own (its folder first on the import path), which
makes every env once and then times runs on request: ``env.reset(seed=repeat)`` then
``steps // N`` env steps with random actions (base thrust "none"), N = 1 through ``gym.make``,
N > 1 through ``gym.make_vec``'s native vector env. The driver asks the two workers in turn,
one run at a time, so that both see the same machine load; in every repeat it also times the
bare single-threaded ``mj_step`` of the beam model as benchmarks/env_step_rate.py does (one
MjData, 20,000 steps in one call, from the keyframe). The workers time every
``HuskySimBatch.step`` call too, the physics inside the env step. Prints per configuration the
medians of the aggregate robot steps/s, the median over repeats of b / a in the same repeat, the
ratio N x frame_skip x (bare mj_step) / (batched step time) of each, then the physics' share:
its ms per env step, the ratio the physics alone would reach ("ceiling", no time beside it)
and the time beside the physics, ms per env step.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def _worker() -> None:
    """Answer JSON requests on stdin, one per line, with one JSON line each."""
    import gymnasium as gym
    import mujoco
    from timing import bare_step_s, random_actions, step_through  # env_step_rate.py's timing

    import husky_gym  # noqa: F401  (registers the ids)
    from husky_gym.robot.model import build_model
    from husky_gym.sim.batch import HuskySimBatch

    physics = [0.0]
    step = HuskySimBatch.step

    def timed_step(self, nstep: int = 1) -> None:
        start = time.perf_counter()
        step(self, nstep)
        physics[0] += time.perf_counter() - start

    HuskySimBatch.step = timed_step

    envs: dict[str, object] = {}
    beam = build_model(scene="beam")
    bare = mujoco.MjData(beam)

    def env_of(env_id: str, n: int, threads: int):
        key = f"{env_id}/{n}/{threads}"
        if key not in envs:
            if n == 1:
                envs[key] = gym.make(env_id, base_thrust="none")
            else:
                envs[key] = gym.make_vec(env_id, num_envs=n, base_thrust="none",
                                         vectorization_mode="vector_entry_point",
                                         threads=threads)
        return envs[key]

    def rate(env_id: str, n: int, threads: int, steps: int, seed: int) -> dict:
        env = env_of(env_id, n, threads)
        actions = random_actions(env, steps, seed)
        env.reset(seed=seed)
        physics[0] = 0.0
        wall = step_through(env, actions)
        return {"rate": n * steps / wall, "frame_skip": env.unwrapped.config.frame_skip,
                "physics_ms": physics[0] / steps * 1e3, "wall_ms": wall / steps * 1e3}

    for line in sys.stdin:
        req = json.loads(line)
        if req["op"] == "rate":
            out = rate(req["id"], req["n"], req["threads"], req["steps"], req["seed"])
        elif req["op"] == "bare":
            out = {"bare": bare_step_s(beam, bare)}
        else:
            out = {"file": husky_gym.__file__}
        print(json.dumps(out), flush=True)


class _Worker:
    """A worker process on one checkout."""

    def __init__(self, checkout: str) -> None:
        env = {**os.environ, "PYTHONPATH": checkout}
        self.proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--worker"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     env=env, cwd=checkout)

    def ask(self, **req) -> dict:
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--a", help="checkout A (the baseline)")
    parser.add_argument("--b", help="checkout B")
    parser.add_argument("--ids", nargs="+",
                        default=["HuskyNarrowPath-v1", "HuskyNarrowPathPush-v2"])
    parser.add_argument("--robots", type=int, nargs="+", default=[1, 64])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--steps", type=int, default=20_000, help="robot steps per run, N > 1")
    parser.add_argument("--single-steps", type=int, default=3000, help="env steps per run, N = 1")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    if args.worker:
        _worker()
        return
    workers = {"a": _Worker(args.a), "b": _Worker(args.b)}
    for name, w in workers.items():
        print(f"{name}: {w.ask(op='file')['file']}")
    configs = [(env_id, n, t) for env_id in args.ids for n in args.robots
               for t in (args.threads if n > 1 else [1])]
    rates = {(c, name): [] for c in configs for name in workers}
    runs: dict[tuple, list[dict]] = {(c, name): [] for c in configs for name in workers}
    skips: dict[tuple, int] = {}
    bares: list[float] = []
    for r in range(args.repeats):
        bares.append(workers["a"].ask(op="bare")["bare"])
        for c in configs:
            env_id, n, t = c
            steps = args.single_steps if n == 1 else max(args.steps // n, 20)
            order = ("a", "b") if r % 2 == 0 else ("b", "a")
            for name in order:
                out = workers[name].ask(op="rate", id=env_id, n=n, threads=t, steps=steps,
                                        seed=r)
                rates[(c, name)].append(out["rate"])
                runs[(c, name)].append(out)
                skips[c] = out["frame_skip"]
    bare = statistics.median(bares)
    print(f"bare mj_step, beam model, one thread: median {bare * 1e6:.2f} us over "
          f"{args.repeats} repeats (min {min(bares) * 1e6:.2f}, max {max(bares) * 1e6:.2f})")
    print(f"{'env':<24} {'N':>4} {'threads':>7} {'a steps/s':>10} {'b steps/s':>10} "
          f"{'b/a':>6} {'ratio a':>8} {'ratio b':>8}")
    for c in configs:
        env_id, n, t = c
        a, b, skip = rates[(c, "a")], rates[(c, "b")], skips[c]
        paired = statistics.median(y / x for x, y in zip(a, b))
        ra = statistics.median(x * skip * m for x, m in zip(a, bares))
        rb = statistics.median(y * skip * m for y, m in zip(b, bares))
        print(f"{env_id:<24} {n:>4} {t:>7} {statistics.median(a):>10.0f} "
              f"{statistics.median(b):>10.0f} {paired:>6.3f} {ra:>8.3f} {rb:>8.3f}")
    print(f"\n{'env':<24} {'N':>4} {'threads':>7} {'run':>3} {'physics ms':>10} "
          f"{'step ms':>8} {'beside ms':>9} {'ceiling':>8}")
    for c in configs:
        env_id, n, t = c
        for name in workers:
            out = runs[(c, name)]
            phys = statistics.median(o["physics_ms"] for o in out)
            wall = statistics.median(o["wall_ms"] for o in out)
            beside = statistics.median(o["wall_ms"] - o["physics_ms"] for o in out)
            ceiling = statistics.median(n * skips[c] * m * 1e3 / o["physics_ms"]
                                        for o, m in zip(out, bares))
            print(f"{env_id:<24} {n:>4} {t:>7} {name:>3} {phys:>10.3f} {wall:>8.3f} "
                  f"{beside:>9.3f} {ceiling:>8.3f}")
    for w in workers.values():
        w.close()


if __name__ == "__main__":
    main()
