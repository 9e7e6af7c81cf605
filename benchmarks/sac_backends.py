"""SAC's training speed on torch (stable-baselines3) and on JAX (SBX), side by side.

    python benchmarks/sac_backends.py [--steps 20000] [--repeats 2]

Both train plain SAC with the ``HuskyNarrowPathPush-v2`` recipe's settings that both libraries
share (16 robots of the native vector env, one gradient step of batch 256 per vector step,
128x128 nets, gSDE off, learning_starts 1000, the recipe's env kwargs, one CPU thread each),
for ``--steps`` env steps, alternating backends; prints env steps/s (median of ``--repeats``)
and their ratio. Needs the ``jax`` extra (``pip install "husky-gym[jax]"``, SBX). Speed only,
of plain SAC; ``experiments/offpolicy_table.py`` trains each algorithm's recipe on each backend
(``ResidualSAC`` and its SBX counterparts) and compares what they learn.
"""

from __future__ import annotations

import argparse
import os
import statistics

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false "
                      "intra_op_parallelism_threads=1")

import torch  # noqa: E402
from timing import learn_rate  # noqa: E402

from husky_gym.training import hyperparams as hp  # noqa: E402
from husky_gym.training.sb3_vec_env import make_sb3_vec_env  # noqa: E402

ENV = "HuskyNarrowPathPush-v2"
SHARED = {"learning_rate": 3e-4, "buffer_size": 300_000, "batch_size": 256,
          "learning_starts": 1000, "train_freq": 1, "gradient_steps": 1, "gamma": 0.99,
          "tau": 0.005, "ent_coef": "auto_0.01"}


def rate(backend: str, steps: int, seed: int) -> float:
    env_kwargs = hp.load("sac", ENV).env_kwargs
    env = make_sb3_vec_env(ENV, 16, seed=seed, env_kwargs=env_kwargs)
    if backend == "torch":
        from stable_baselines3 import SAC
    else:
        from sbx import SAC
    model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": [128, 128]}, seed=seed,
                verbose=0, **SHARED)
    steps_per_s = learn_rate(model, 2_000, steps)
    env.close()
    return steps_per_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    try:
        import sbx  # noqa: F401
    except ImportError:
        raise SystemExit('sac_backends: SBX is not installed: pip install "husky-gym[jax]"') \
            from None
    torch.set_num_threads(1)
    rates: dict[str, list[float]] = {"torch": [], "jax": []}
    for r in range(args.repeats):
        for backend in rates:
            rates[backend].append(rate(backend, args.steps, r))
            print(f"repeat {r}: {backend} {rates[backend][-1]:.0f} env steps/s", flush=True)
    torch_rate = statistics.median(rates["torch"])
    jax_rate = statistics.median(rates["jax"])
    print(f"SB3 (torch) {torch_rate:.0f} env steps/s, SBX (JAX) {jax_rate:.0f}: "
          f"{jax_rate / torch_rate:.2f} x")


if __name__ == "__main__":
    main()
