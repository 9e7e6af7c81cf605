"""Where SAC's training time goes on this CPU: env step, action selection, replay add,
replay sampling and the gradient step, on the native vector env.

    python benchmarks/sac_time_breakdown.py [--env HuskyNarrowPathPush-v2] [--robots 16]
        [--batch-sizes 256 512 1024] [--nets 256,256 ...] [--gradient-steps 1 2 4 8]
        [--repeats 5] [--learn-steps 8000] [--threads 1]

Everything runs with the env's SAC entry of hyperparams/sac.yml (its env kwargs, its
VecNormalize settings) and ``--threads`` torch threads (default 1, as train.py). Each figure is
the median of ``--repeats`` timed blocks (after a warm-up block):

* env step: one ``VecNormalize(HuskySB3VecEnv).step`` of all robots (the thrust MPC, the gait and
  MuJoCo for every robot), per call and per env step (one robot);
* action: the SAC actor's stochastic action for all robots (``model.predict``), per call;
* replay add: ``ReplayBuffer.add`` of one vector step's transitions;
* replay sample: ``ReplayBuffer.sample(batch)`` through the VecNormalize statistics (SAC
  normalises the stored raw observations at sampling time);
* gradient step: one SAC update (actor, both critics, entropy coefficient, target update) on a
  fixed sampled batch (``SAC.train`` with its sampling taken out), per batch size and net;
* learn: ``SAC.learn`` end to end with ``train_freq=1`` and each ``--gradient-steps`` per
  vector step, env steps/s, and the per-vector-step cost that the parts above predict.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch


def _median_ms(fn: Callable[[], None], calls: int, repeats: int) -> float:
    """Median over ``repeats`` blocks of the mean ms per call of ``fn`` (``calls`` a block)."""
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - start) / calls * 1e3)
    return statistics.median(times)


def _make(env_id: str, robots: int, net: list[int], extra: dict | None = None):
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import VecNormalize

    from husky_gym.training import hyperparams as hp
    from husky_gym.training.trainer import _make_envs

    params = hp.load("sac", env_id)
    env = _make_envs(env_id, "native", robots, params.env_kwargs, 0)
    if params.normalize is not None:
        env = VecNormalize(env, gamma=params.algo_kwargs.get("gamma", 0.99), **params.normalize)
    kwargs = {**params.algo_kwargs, "learning_starts": 0, "train_freq": 1,
              "gradient_steps": 1, **(extra or {})}
    kwargs["buffer_size"] = min(int(kwargs.get("buffer_size", 300_000)), 200_000)
    policy_kwargs = {**params.policy_kwargs, "net_arch": net}
    model = SAC(params.policy, env, seed=0, policy_kwargs=policy_kwargs, verbose=0, **kwargs)
    from stable_baselines3.common.logger import configure

    model.set_logger(configure(None, [""]))
    return model, env


def _fill(model, env, transitions: int) -> None:
    """Fill the replay buffer with ``transitions`` transitions of the initial policy."""
    obs = env.reset()
    n = env.num_envs
    for _ in range(max(transitions // n, 1)):
        actions, _ = model.predict(obs, deterministic=False)
        new_obs, rewards, dones, infos = env.step(actions)
        model.replay_buffer.add(env.get_original_obs() if hasattr(env, "get_original_obs")
                                else obs, new_obs, actions, rewards, dones, infos)
        obs = new_obs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="HuskyNarrowPathPush-v2")
    parser.add_argument("--robots", type=int, default=16)
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[256, 512, 1024])
    parser.add_argument("--nets", nargs="+", default=["256,256", "128,128", "400,300"],
                        help="hidden layer sizes, comma separated, one net per argument")
    parser.add_argument("--gradient-steps", type=int, nargs="+", default=[1, 2, 4, 8])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--learn-steps", type=int, default=8000,
                        help="env steps per timed SAC.learn block (0: skip the learn timing)")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    nets = [[int(x) for x in text.split(",")] for text in args.nets]
    n, reps = args.robots, args.repeats

    model, env = _make(args.env, n, nets[0])
    _fill(model, env, 20_000)
    obs = env.reset()
    zero = np.zeros((n, *env.action_space.shape), dtype=np.float32)
    env_ms = _median_ms(lambda: env.step(zero), 100, reps)
    act_ms = _median_ms(lambda: model.predict(obs, deterministic=False), 200, reps)
    step = env.step(zero)
    raw = env.get_original_obs()
    add_ms = _median_ms(lambda: model.replay_buffer.add(raw, raw, zero, step[1], step[2],
                                                        step[3]), 500, reps)
    print(f"{args.env}, {n} robots, torch threads {args.threads}, median of {reps} blocks")
    print(f"  env step (all robots):       {env_ms:7.3f} ms  ({env_ms / n * 1e3:6.1f} us per "
          f"env step, {n / env_ms * 1e3:6.0f} env steps/s alone)")
    print(f"  action (actor, all robots):  {act_ms:7.3f} ms")
    print(f"  replay add (one vec step):   {add_ms:7.3f} ms")
    venv = model._vec_normalize_env
    for batch in args.batch_sizes:
        sample_ms = _median_ms(lambda b=batch: model.replay_buffer.sample(b, env=venv), 100,
                               reps)
        print(f"  replay sample, batch {batch:5d}: {sample_ms:7.3f} ms")
    env.close()

    print("  gradient step (SAC.train of one fixed batch, sampling excluded):")
    grad = {}
    for net in nets:
        m, e = _make(args.env, n, net)
        _fill(m, e, 4_000)
        for batch in args.batch_sizes:
            data = m.replay_buffer.sample(batch, env=m._vec_normalize_env)
            real = m.replay_buffer.sample
            m.replay_buffer.sample = lambda *a, d=data, **k: d  # type: ignore[method-assign]
            ms = _median_ms(lambda b=batch, m=m: m.train(1, b), 50, reps)
            m.replay_buffer.sample = real  # type: ignore[method-assign]
            grad[(tuple(net), batch)] = ms
            print(f"    net {str(net):12s} batch {batch:5d}: {ms:7.3f} ms")
        e.close()

    if args.learn_steps <= 0:
        return
    batch = args.batch_sizes[0]
    print(f"  SAC.learn end to end (net {nets[0]}, batch {batch}, train_freq 1, "
          f"{n} robots):")
    for g in args.gradient_steps:
        m, e = _make(args.env, n, nets[0], {"gradient_steps": g, "batch_size": batch})
        m.learn(16 * n, progress_bar=False)  # warm-up
        rates = []
        for _ in range(max(reps // 2, 1)):
            start = time.perf_counter()
            m.learn(args.learn_steps, reset_num_timesteps=False, progress_bar=False)
            rates.append(args.learn_steps / (time.perf_counter() - start))
        rate = statistics.median(rates)
        per_vec = n / rate * 1e3
        sample_ms = _median_ms(lambda m=m: m.replay_buffer.sample(batch, env=m._vec_normalize_env),
                               50, reps)
        step_ms = grad[(tuple(nets[0]), batch)]
        parts = env_ms + act_ms + add_ms + g * (step_ms + sample_ms)
        print(f"    gradient_steps {g} (update-to-data {g / n:.3f}): {rate:6.0f} env steps/s, "
              f"{per_vec:6.2f} ms per vec step (parts predict {parts:6.2f}: env "
              f"{env_ms / per_vec:4.0%}, gradient {g * step_ms / per_vec:4.0%}"
              f", sampling {g * sample_ms / per_vec:4.0%})")
        e.close()


if __name__ == "__main__":
    main()
