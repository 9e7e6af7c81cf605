"""Trained agents shipped inside the package, by name (``ppo-narrowpath-push``, ...).

Each agent is a folder under ``husky_gym/agents/<name>/`` laid out like a training run folder
(``husky_gym.training.trainer``): ``model.zip``, ``vecnormalize.pkl``, ``config.yml`` (the
hyperparameters and the env kwargs it was trained with), ``args.yml`` (env id, algo, steps,
seed), ``command.txt``, and its model card ``README.md`` with ``learning_curve.png``. A name
resolves to that folder wherever a run folder is accepted: ``husky_gym.policies.make``,
``evaluate.py --policies``, ``python -m husky_gym.policies.export``.
"""

from __future__ import annotations

from pathlib import Path

AGENTS_DIR = Path(__file__).resolve().parent.parent / "agents"


def shipped_agents() -> dict[str, Path]:
    """Name -> folder of every shipped agent (folders holding a model.zip; not the hidden ones
    ``ship`` builds an agent in)."""
    if not AGENTS_DIR.is_dir():
        return {}
    return {p.name: p for p in sorted(AGENTS_DIR.iterdir())
            if p.is_dir() and not p.name.startswith(".") and (p / "model.zip").is_file()}


def resolve(name: str | Path) -> Path:
    """The folder of a shipped agent's name, else ``name`` as a path."""
    agents = shipped_agents()
    if isinstance(name, str) and name in agents:
        return agents[name]
    return Path(name)


__all__ = ["AGENTS_DIR", "resolve", "shipped_agents"]
