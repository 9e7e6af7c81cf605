"""One training run on the pushed narrow path (SAC by default, any train.py algorithm): train.py
with overrides of the env's entry in the algorithm's hyperparameter file, then evaluate.py on
the nominal env; one JSON line per run.
Feeds docs/results/index.md#off-policy-sac (the ablation table).

    python experiments/sac_ablation.py NAME [--algo ppo|sac|tqc|crossq] [--backend sb3|sbx]
        [--set KEY=VALUE ...] [--policy-kwargs "dict(...)"] [--timesteps 200000]
        [--eval-freq 25000] [--eval-episodes 16] [--episodes 20]
        [--env HuskyNarrowPathPush-v2] [--out results/sac_ablation]

The file is hyperparams/<algo>.yml for stable-baselines3 (torch), hyperparams/sbx/<algo>.yml
for SBX (JAX; the default backend of tqc and crossq). experiments/offpolicy_table.py runs one
such row per algorithm and backend and prints the table.

``--set`` values are YAML (``learning_starts=0``, ``ent_coef=auto_0.01``, ``use_sde=true``;
``residual_l2=0 mean_init_gain=1`` is plain SAC: train.py's SAC is ``ResidualSAC``);
the merged entry is written to ``<out>/<NAME>.yml`` and given to train.py as ``--hyperparams``
(so the env kwargs stay the recipe's: base_thrust mpc, 1 cm residuals, cone cost 0.5 and the
randomisation ranges). Training runs with one torch thread into ``<out>/runs``. The run's
evaluation history (evaluations.npz: mean success per evaluation on the randomised training
env, deterministic actions) gives the steps to the first evaluation at >= 80 % success; then
evaluate.py runs the run folder (its best model) on ``--episodes`` seeded episodes of the
nominal env (friction, trunk mass, thrust gain and beam width at 1.0). The row (command, wall
time of training, env steps/s, final success, RMS roll, cone violations, steps to 80 % and to
95 %) is appended to
``<out>/runs.jsonl`` and printed.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from husky_gym.training import hyperparams as hp  # noqa: E402

MAX_STEPS = 1000  # the episode limit (20 s at 50 Hz)
NOMINAL = ["friction_range=(1.0,1.0)", "trunk_mass_range=(1.0,1.0)",
           "thrust_gain_range=(1.0,1.0)", "beam_width_range=(1.0,1.0)"]


def entry_with(env_id: str, overrides: dict, policy_kwargs: str | None, algo: str,
               backend: str) -> dict:
    table = yaml.safe_load(hp.default_path(algo, backend).read_text())
    entry = dict(table[env_id])
    entry.update(overrides)
    if policy_kwargs is not None:
        entry["policy_kwargs"] = policy_kwargs
    return entry


def steps_to(history: Path, level: float) -> tuple[int | None, list[tuple[int, float]]]:
    if not history.is_file():
        return None, []
    with np.load(history) as data:
        if "successes" in data.files:
            hits = [np.asarray(s, dtype=float) for s in data["successes"]]
        else:  # the envs report no is_success: an episode succeeds if it runs to the limit
            hits = [np.asarray(n) >= MAX_STEPS for n in data["ep_lengths"]]
        curve = [(int(t), float(np.mean(h))) for t, h in zip(data["timesteps"], hits)]
    first = next((t for t, s in curve if s >= level), None)
    return first, curve


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("name")
    p.add_argument("--algo", default="sac", choices=hp.ALGOS)
    p.add_argument("--backend", default=None, choices=tuple(hp.BACKEND_ALGOS),
                   help="default: sb3 for sac, sbx for tqc and crossq")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--policy-kwargs", default=None)
    p.add_argument("--timesteps", type=int, default=None,
                   help="default: the entry's n_timesteps")
    p.add_argument("--eval-freq", type=int, default=25_000)
    p.add_argument("--eval-episodes", type=int, default=16)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--env", default="HuskyNarrowPathPush-v2")
    p.add_argument("--out", type=Path, default=ROOT / "results" / "sac_ablation")
    p.add_argument("--run", type=Path, default=None,
                   help="score this finished run folder instead of training (wall time from "
                        "its files)")
    args = p.parse_args()
    backend = args.backend or hp.default_backend(args.algo)

    overrides = {}
    for item in args.set:
        key, _, text = item.partition("=")
        overrides[key] = yaml.safe_load(text)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    hp_file = out / f"{args.name}.yml"
    entry = entry_with(args.env, overrides, args.policy_kwargs, args.algo, backend)
    hp_file.write_text(yaml.safe_dump({args.env: entry}, sort_keys=False))
    timesteps = args.timesteps or hp.positive_int("n_timesteps", entry["n_timesteps"],
                                                  str(hp_file))
    cmd = [sys.executable, "train.py", "--algo", args.algo, "--backend", backend,
           "--env", args.env, "--threads", "1",
           "--timesteps", str(timesteps), "--seed", str(args.seed),
           "--hyperparams", str(hp_file), "--run-dir", str(out / "runs"),
           "--eval-freq", str(args.eval_freq), "--eval-episodes", str(args.eval_episodes),
           "--checkpoint-freq", str(max(timesteps, 50_000)), "--no-progress-bar",
           "--verbose", "0"]
    env = {**os.environ, "MUJOCO_GL": "egl"}
    if args.run is not None:
        run = args.run
        wall = (run / "model.zip").stat().st_mtime - (run / "args.yml").stat().st_mtime
    else:
        start = time.perf_counter()
        done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - start
        sys.stdout.write(done.stdout[-2000:])
        sys.stderr.write(done.stderr[-4000:])
        match = re.search(r"run folder: (.+)", done.stdout)
        if done.returncode != 0 or match is None:
            sys.exit(f"train.py failed ({done.returncode})")
        run = Path(match.group(1).strip())
    reached, curve = steps_to(run / "evaluations.npz", 0.8)
    reached_95, _ = steps_to(run / "evaluations.npz", 0.95)

    eval_out = out / "eval" / args.name
    ecmd = [sys.executable, "evaluate.py", "--policies", str(run), "--envs", args.env,
            "--env-kwargs", *NOMINAL, "--episodes", str(args.episodes), "--workers", "1",
            "--out", str(eval_out), "--no-plots", "--no-progress-bar"]
    subprocess.run(ecmd, cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    summary = json.loads((eval_out / "results.json").read_text())["summary"][0]
    row = {"name": args.name, "algo": args.algo, "backend": backend, "seed": args.seed,
           "overrides": overrides, "policy_kwargs": args.policy_kwargs,
           "command": " ".join(shlex.quote(str(c)) for c in cmd[1:]), "run": str(run),
           "steps": timesteps, "wall_s": round(wall, 1),
           "steps_per_s": round(timesteps / wall, 1),
           "success": summary["success_rate"], "episodes": args.episodes,
           "rms_roll_deg": summary["rms_roll_deg"],
           "cone_violation_rate": summary["cone_violation_rate"],
           "failures": summary.get("failures"), "steps_to_80": reached,
           "steps_to_95": reached_95,
           "eval_curve": curve}
    with open(out / "runs.jsonl", "a") as f:
        f.write(json.dumps(row) + "\n")
    print(json.dumps({k: v for k, v in row.items() if k != "command"}))


if __name__ == "__main__":
    main()
