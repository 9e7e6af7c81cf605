"""Env steps/s of PPO on Ray RLlib (1 and 2 EnvRunners) beside stable-baselines3 on the native
vector env, in one run.

    python benchmarks/rllib_rate.py [--env HuskyNarrowPath-v0] [--envs-per-runner 16]
        [--iterations 3] [--repeats 3] [--quiet 0.1] [--max-wait 900]

Every row trains the id's PPO recipe (hyperparams/ppo.yml, its env kwargs and network) with
rollouts of 128 steps per robot, so an update every 128 x robots env steps for both libraries:

- SB3: ``train.py``'s native path (one ``HuskyVectorEnv`` in this process, ``VecNormalize``),
  with as many robots as each RLlib row has in all;
- RLlib: ``train.py --backend rllib``'s config (``rllib.ppo_config``), each EnvRunner
  a Ray actor with its own native vector env of ``--envs-per-runner`` robots, the Learner in
  this process, on a Ray started here.

Two figures per row, medians of ``--repeats``, each over ``--iterations`` updates after a
warm-up one: *sampling*, the env steps/s of collecting rollouts alone (SB3's
``collect_rollouts``; RLlib's ``synchronous_parallel_sample`` over its EnvRunners, as PPO's
training step calls it, episodes returned to this process), and *training*, env steps/s of
whole iterations (sampling, then the PPO epochs). One torch thread everywhere. Each
measurement starts when the machine's other processes use under ``--quiet`` cores and is
taken again when they used more meanwhile; the load they caused is printed with it. Needs the
``ray`` extra (``pip install "husky-gym[ray]"``).
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time

import torch

from husky_gym.training import hyperparams as hp

N_STEPS = 128


def _foreign_cpu() -> dict[int, float]:
    """CPU seconds of every process on the machine that is not this one or a descendant of it
    (Ray's processes and workers are), by pid: what else ran beside the benchmark."""
    import os

    tick = os.sysconf("SC_CLK_TCK")
    parent, cpu = {}, {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parent[int(entry)] = int(fields[1])
        cpu[int(entry)] = (int(fields[11]) + int(fields[12])) / tick
    me = os.getpid()

    def ours(pid: int) -> bool:
        while pid > 1:
            if pid == me:
                return True
            pid = parent.get(pid, 1)
        return False

    return {pid: t for pid, t in cpu.items() if not ours(pid)}


def _foreign_cores(before: dict[int, float], after: dict[int, float], seconds: float) -> float:
    """Cores that other processes used between two ``_foreign_cpu`` snapshots."""
    used = sum(t - before.get(pid, 0.0) for pid, t in after.items())
    return used / max(seconds, 1e-9)


def _wait_until_quiet(threshold: float, max_wait_s: float) -> float:
    """Wait (2 s windows, up to ``max_wait_s``) until other processes use under
    ``threshold`` cores; the load of the last window."""
    deadline = time.monotonic() + max_wait_s
    while True:
        before, start = _foreign_cpu(), time.perf_counter()
        time.sleep(2.0)
        load = _foreign_cores(before, _foreign_cpu(), time.perf_counter() - start)
        if load < threshold or time.monotonic() > deadline:
            return load


def measure_quietly(measure, threshold: float, max_wait_s: float, tries: int = 3
                    ) -> tuple[tuple[float, float], float]:
    """``measure()`` once other processes are quiet, again (up to ``tries``) while others used
    ``threshold`` cores or more during it; (its result, the others' cores during it)."""
    for _ in range(tries):
        _wait_until_quiet(threshold, max_wait_s)
        before, start = _foreign_cpu(), time.perf_counter()
        result = measure()
        load = _foreign_cores(before, _foreign_cpu(), time.perf_counter() - start)
        if load < threshold:
            break
    return result, load


def _params(env_id: str) -> hp.Hyperparams:
    params = hp.load("ppo", env_id)
    params.algo_kwargs["n_steps"] = N_STEPS
    return params


def sb3_rates(env_id: str, robots: int, iterations: int, seed: int) -> tuple[float, float]:
    """(sampling, training) env steps/s of SB3 PPO on ``robots`` robots of the native env."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from husky_gym.training.sb3_vec_env import make_sb3_vec_env

    params = _params(env_id)
    env = make_sb3_vec_env(env_id, robots, seed=seed, env_kwargs=params.env_kwargs)
    if params.normalize is not None:
        env = VecNormalize(env, gamma=params.algo_kwargs.get("gamma", 0.99), **params.normalize)
    model = PPO(params.policy, env, seed=seed, policy_kwargs=params.policy_kwargs or None,
                verbose=0, **params.algo_kwargs)
    per_update = N_STEPS * robots
    model.learn(per_update)  # warm-up
    start = time.perf_counter()
    model.learn(iterations * per_update, reset_num_timesteps=False)
    training = iterations * per_update / (time.perf_counter() - start)
    _, callback = model._setup_learn(iterations * per_update, reset_num_timesteps=False)
    callback.on_training_start(locals(), globals())
    start = time.perf_counter()
    for _ in range(iterations):
        model.collect_rollouts(model.env, callback, model.rollout_buffer, N_STEPS)
    sampling = iterations * per_update / (time.perf_counter() - start)
    env.close()
    return sampling, training


def rllib_rates(env_id: str, runners: int, per_runner: int, iterations: int,
                seed: int) -> tuple[float, float]:
    """(sampling, training) env steps/s of RLlib PPO with ``runners`` EnvRunners."""
    from ray.rllib.execution.rollout_ops import synchronous_parallel_sample

    from husky_gym.training import rllib as rb
    from husky_gym.training.driver import TrainArgs

    params = _params(env_id)
    args = TrainArgs(backend="rllib", env=env_id, num_env_runners=runners,
                     envs_per_runner=per_runner, num_learners=0)
    robots = runners * per_runner
    settings = rb.rllib_settings(params, robots, "benchmark")
    rb.register_env_creator(env_id)
    algo = rb.ppo_config(settings, env_id, params.env_kwargs, args, seed).build_algo()
    try:
        rb.init_module(algo, settings["log_std_init"], settings["ortho_init"])
        algo.train()  # warm-up
        before = int(algo.train()["num_env_steps_sampled_lifetime"])
        start = time.perf_counter()
        for _ in range(iterations):
            after = int(algo.train()["num_env_steps_sampled_lifetime"])
        training = (after - before) / (time.perf_counter() - start)
        steps = 0
        start = time.perf_counter()
        for _ in range(iterations):
            episodes = synchronous_parallel_sample(
                worker_set=algo.env_runner_group,
                max_env_steps=settings["train_batch_size_per_learner"],
                _uses_new_env_runners=True)
            steps += sum(len(e) for e in episodes)
        sampling = steps / (time.perf_counter() - start)
    finally:
        algo.stop()
    return sampling, training


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="HuskyNarrowPath-v0")
    parser.add_argument("--envs-per-runner", type=int, default=16)
    parser.add_argument("--iterations", type=int, default=3,
                        help="timed updates per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quiet", type=float, default=0.1,
                        help="measure when other processes use under this many cores, and "
                             "measure again (3 tries) when they used more meanwhile")
    parser.add_argument("--max-wait", type=float, default=900.0,
                        help="seconds to wait for that before measuring anyway")
    args = parser.parse_args()
    try:
        import ray
    except ImportError:
        raise SystemExit('rllib_rate: Ray RLlib is not installed: pip install '
                         '"husky-gym[ray]"') from None
    torch.set_num_threads(1)
    logging.getLogger("ray.rllib").setLevel(logging.ERROR)
    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.ERROR)
    n = args.envs_per_runner
    rows = [("SB3 PPO, native vector env", "-", n, lambda s: sb3_rates(args.env, n,
                                                                        args.iterations, s)),
            ("SB3 PPO, native vector env", "-", 2 * n,
             lambda s: sb3_rates(args.env, 2 * n, args.iterations, s)),
            ("RLlib PPO", "1", n, lambda s: rllib_rates(args.env, 1, n, args.iterations, s)),
            ("RLlib PPO", "2", 2 * n,
             lambda s: rllib_rates(args.env, 2, n, args.iterations, s))]
    results: dict[int, list[tuple[float, float]]] = {i: [] for i in range(len(rows))}
    loads: list[float] = []
    try:
        for r in range(args.repeats):
            for i, (name, runners, robots, measure) in enumerate(rows):
                result, load = measure_quietly(lambda m=measure, r=r: m(r), args.quiet,
                                               args.max_wait)
                results[i].append(result)
                loads.append(load)
                sampling, training = result
                print(f"repeat {r}: {name}, runners {runners}, {robots} robots: sampling "
                      f"{sampling:.0f}, training {training:.0f} env steps/s (other processes "
                      f"{load:.2f} cores)", flush=True)
    finally:
        ray.shutdown()
    import os

    print(f"\n{args.env}, rollouts of {N_STEPS} steps per robot, one torch thread, "
          f"{args.iterations} updates per repeat, median of {args.repeats}; {os.cpu_count()} "
          f"cores; other processes used at most {max(loads):.2f} cores during a "
          "measurement:\n")
    print("| backend | EnvRunners | robots | sampling env steps/s | training env steps/s |")
    print("|---|---|---|---|---|")
    for i, (name, runners, robots, _) in enumerate(rows):
        sampling = statistics.median(s for s, _ in results[i])
        training = statistics.median(t for _, t in results[i])
        print(f"| {name} | {runners} | {robots} | {sampling:,.0f} | {training:,.0f} |")
    base = {robots: statistics.median(t for _, t in results[i])
            for i, (name, _, robots, _) in enumerate(rows) if name.startswith("SB3")}
    for i, (name, runners, robots, _) in enumerate(rows):
        if name.startswith("RLlib"):
            training = statistics.median(t for _, t in results[i])
            print(f"\nRLlib with {runners} EnvRunner(s), {robots} robots: training "
                  f"{training / base[robots]:.2f} x SB3's with as many robots", end="")
    print()


if __name__ == "__main__":
    main()
