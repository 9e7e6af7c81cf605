"""A fingerprint of seeded rollouts: every latest env id, single and vector, each base thrust.

Each rollout runs seeded random actions and records, per step, the observation, reward,
terminated, truncated and every info array (a vector env's ``final_obs`` / ``final_info`` too,
NaN where a robot did not finish). ``--save PATH`` writes them to an .npz; ``--compare PATH``
prints, per key, the largest absolute and relative difference against a saved fingerprint and
the first step at which any entry differs by more than the tolerance, then per rollout the first
step that differs at all and the largest relative difference up to each of a few steps (how a
rounding difference grows through the contacts). A difference is relative to the largest
magnitude of its key in the reference rollout, and beyond the tolerance where it exceeds both
``--atol`` and ``--rtol`` times that magnitude.

    PYTHONPATH=$PWD python experiments/fingerprint.py --save /tmp/fp.npz
    PYTHONPATH=$PWD python experiments/fingerprint.py --compare /tmp/fp.npz
"""

from __future__ import annotations

import argparse
import time
import zlib
from typing import Any

import gymnasium as gym
import numpy as np

import husky_gym  # noqa: F401  (registers the ids)
from husky_gym.envs import ENV_IDS, LATEST_IDS

BASE_THRUSTS = ("none", "pid", "mpc")
ROBOTS = 4
ACTION_SCALE = 0.5  # full-range random actions end most episodes within a few dozen steps
WINDOWS = (25, 50, 100, 200, 400)


def _modes(env_id: str) -> tuple[str, ...]:
    own = ENV_IDS[env_id].get("base_thrust")
    return BASE_THRUSTS + ((own,) if own and own not in BASE_THRUSTS else ())


def _num(value: Any) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype.kind in "USO":  # a termination reason: compared by its CRC-32
        return np.vectorize(lambda v: float(zlib.crc32(str(v).encode())), otypes=[float])(arr)
    return arr.astype(np.float64)


def _flat(prefix: str, info: dict[str, Any], out: dict[str, np.ndarray], n: int | None) -> None:
    for key, value in info.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            _flat(f"{name}.", value, out, n)
        elif isinstance(value, np.ndarray) and value.dtype == object \
                and any(v is None or np.ndim(v) for v in value):
            rows = [_num(v) for v in value if v is not None]
            shape = rows[0].shape if rows else ()
            filled = np.full((len(value),) + shape, np.nan)
            for i, v in enumerate(value):
                if v is not None:
                    filled[i] = _num(v)
            out[name] = filled
        else:
            out[name] = _num(value)


def _stack(steps: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Per key a (T, ...) array; a key missing from a step (final_obs of a step where no robot
    finished) is NaN there."""
    shapes: dict[str, tuple[int, ...]] = {}
    for step in steps:
        for key, value in step.items():
            shapes.setdefault(key, value.shape)
    out = {}
    for key, shape in shapes.items():
        arr = np.full((len(steps),) + shape, np.nan)
        for t, step in enumerate(steps):
            if key in step and step[key].shape == shape:
                arr[t] = step[key]
        out[key] = arr
    return out


def rollout(env_id: str, mode: str, vector: bool, steps: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    records: list[dict[str, np.ndarray]] = []
    if vector:
        env = gym.make_vec(env_id, num_envs=ROBOTS, vectorization_mode="vector_entry_point",
                           base_thrust=mode)
    else:
        env = gym.make(env_id, base_thrust=mode)
    obs, info = env.reset(seed=seed)
    rec: dict[str, np.ndarray] = {"obs": np.asarray(obs, dtype=np.float64)}
    _flat("info.", info, rec, None)
    records.append(rec)
    shape = env.action_space.shape
    for _ in range(steps):
        action = (ACTION_SCALE * rng.uniform(-1.0, 1.0, shape)).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        rec = {"obs": np.asarray(obs, dtype=np.float64),
               "reward": np.asarray(reward, dtype=np.float64),
               "terminated": np.asarray(terminated, dtype=np.float64),
               "truncated": np.asarray(truncated, dtype=np.float64)}
        _flat("info.", info, rec, None)
        records.append(rec)
        if not vector and (terminated or truncated):
            env.reset()
    env.close()
    return _stack(records)


def fingerprint(steps: int, seed: int) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for env_id in LATEST_IDS:
        for mode in _modes(env_id):
            for vector in (False, True):
                t0 = time.perf_counter()
                run = f"{env_id}/{mode}/{'vector' if vector else 'single'}"
                for key, value in rollout(env_id, mode, vector, steps, seed).items():
                    out[f"{run}/{key}"] = value
                print(f"{run}: {time.perf_counter() - t0:.1f} s", flush=True)
    return out


def _rel(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| relative to the largest |a| of the key (1 where that is 0): entries that pass
    through zero (a velocity, a torque) are measured against the key's size, not their own."""
    finite = np.abs(a[np.isfinite(a)])
    scale = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    diff = np.abs(a - b)
    diff = np.where(np.isnan(a) & np.isnan(b), 0.0, np.where(np.isnan(diff), np.inf, diff))
    return diff / scale


def compare(new: dict[str, np.ndarray], ref: dict[str, np.ndarray], rtol: float,
            atol: float, within: int | None = None) -> bool:
    """Print the differences; True where every key agrees within the tolerance over the first
    ``within`` steps (None: all)."""
    ok = True
    missing = sorted(set(ref) ^ set(new))
    for key in missing:
        print(f"{key}: only in {'the reference' if key in ref else 'this run'}")
        ok = False
    print(f"{'key':70s} {'max abs':>10s} {'max rel':>10s} first step beyond tol")
    runs: dict[str, list[np.ndarray]] = {}
    for key in sorted(set(ref) & set(new)):
        a, b = ref[key], new[key]
        if a.shape != b.shape:
            print(f"{key}: shape {a.shape} against {b.shape}")
            ok = False
            continue
        both_nan = np.isnan(a) & np.isnan(b)
        absd = np.where(both_nan, 0.0, np.abs(a - b))
        absd = np.where(np.isnan(absd), np.inf, absd)
        rel = _rel(a, b)
        beyond = (absd > atol) & (rel > rtol)
        per_step = beyond.reshape(len(a), -1).any(axis=1)[:None if within is None else within + 1]
        first = int(np.argmax(per_step)) if per_step.any() else None
        ok &= first is None
        if absd.max(initial=0.0) > 0 or first is not None:
            print(f"{key:70s} {absd.max(initial=0.0):10.3g} {rel.max(initial=0.0):10.3g} "
                  f"{'-' if first is None else first}")
        step_rel = rel.reshape(len(a), -1).max(axis=1, initial=0.0)
        runs.setdefault(key.rsplit("/", 1)[0], []).append(step_rel)
    print("\nper rollout: first step that differs at all; largest relative difference up to "
          "each step")
    print(f"{'rollout':45s} {'first':>6s} " + " ".join(f"{'<=' + str(w):>9s}" for w in WINDOWS))
    for run, rels in runs.items():
        rel = np.max(np.stack(rels), axis=0)
        first = int(np.argmax(rel > 0)) if (rel > 0).any() else "-"
        cols = " ".join(f"{rel[: w + 1].max():9.2g}" for w in WINDOWS if w < len(rel))
        print(f"{run:45s} {first!s:>6s} {cols}")
    span = "every step" if within is None else f"the first {within} steps"
    print(f"{'equal within' if ok else 'DIFFERS beyond'} the tolerance (rtol {rtol:g}, atol "
          f"{atol:g}) over {span}")
    return ok


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--save", help="write the fingerprint to this .npz")
    parser.add_argument("--compare", help="compare against this .npz")
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--rtol", type=float, default=1e-12)
    parser.add_argument("--atol", type=float, default=1e-12)
    parser.add_argument("--within", type=int, default=None,
                        help="hold the tolerance over the first WITHIN steps only")
    args = parser.parse_args()
    new = fingerprint(args.steps, args.seed)
    if args.save:
        np.savez_compressed(args.save, **new)
        print(f"saved {len(new)} arrays to {args.save}")
    if args.compare:
        with np.load(args.compare) as ref:
            raise SystemExit(0 if compare(new, dict(ref), args.rtol, args.atol, args.within) else 1)


if __name__ == "__main__":
    main()
