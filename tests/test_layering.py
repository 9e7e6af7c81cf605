"""The intended layering holds, for every module of husky_gym: arrows point down the order
below, deferred (function-level) imports included, and the pure cores import neither mujoco
nor gymnasium nor a learning library.

Checked statically (every import statement of every module, wherever it sits), so it holds
whatever a package's ``__init__`` pulls in, and a circular import between layers cannot hide
inside a function.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "husky_gym"
# The layers, lowest first (docs/architecture.md). A layer may import the layers before it in
# this order and never one after it. ``compiled`` (the kernels' decorator) imports no layer;
# ``agents`` is package data.
ORDER = ("compiled", "robot", "sim", "locomotion", "dynamics", "control", "envs", "runs",
         "policies", "evaluation", "training")
PURE = ("locomotion", "dynamics", "control")
FORBIDDEN_IN_PURE = ("mujoco", "gymnasium", "torch", "stable_baselines3", "jax", "sbx", "ray")
# Libraries only training and trained agents may import: a core install has none of them.
LEARNING = ("torch", "stable_baselines3", "sbx", "jax", "ray", "optuna", "tensorboard")
LEARNING_FREE = ("compiled", "robot", "sim", "locomotion", "dynamics", "control", "envs",
                 "runs")


def _imports(path: Path, source: str | None = None) -> set[str]:
    """Every module an import statement of ``path`` (or ``source`` as if it were that file)
    names, relative imports resolved."""
    tree = ast.parse(path.read_text() if source is None else source, filename=str(path))
    package = ["husky_gym", *path.relative_to(PACKAGE).parent.parts]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.add(module)
            # ``from husky_gym import runs``: the layer is the imported name
            if module == "husky_gym":
                found.update(f"husky_gym.{alias.name}" for alias in node.names)
    return found


def _layer(path: Path) -> str:
    relative = path.relative_to(PACKAGE)
    return relative.parts[0] if len(relative.parts) > 1 else relative.stem


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.glob("**/*.py") if "agents" not in p.parts)


def test_every_module_belongs_to_a_layer() -> None:
    stray = [str(p.relative_to(PACKAGE)) for p in _modules()
             if _layer(p) not in ORDER and p.name not in ("__init__.py",)]
    assert not stray, f"modules outside the declared layers {ORDER}: {stray}"


def layer_violations(path: Path, source: str | None = None) -> list[str]:
    """The imports of ``path`` (or of ``source`` placed there) that point up the order or
    across to an undeclared layer."""
    layer = _layer(path)
    if layer not in ORDER:  # husky_gym/__init__.py registers the envs and sits above all
        return []
    rank = ORDER.index(layer)
    out = []
    for module in sorted(_imports(path, source)):
        parts = module.split(".")
        if parts[0] != "husky_gym" or len(parts) < 2 or parts[1] == layer:
            continue
        target = parts[1]
        if target not in ORDER:
            out.append(f"{module} (not a declared layer)")
        elif ORDER.index(target) > rank:
            out.append(f"{module} ({target} is above {layer})")
    return out


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_down_the_order(path: Path) -> None:
    bad = layer_violations(path)
    assert not bad, f"{path.relative_to(PACKAGE)} imports {bad}; the order is {ORDER}"


@pytest.mark.parametrize("layer", PURE)
def test_pure_cores_do_not_import_simulators_or_learning_libraries(layer: str) -> None:
    for path in sorted((PACKAGE / layer).glob("**/*.py")):
        bad = {m for m in _imports(path) if m.split(".")[0] in FORBIDDEN_IN_PURE}
        assert not bad, f"{path.relative_to(PACKAGE)} imports {sorted(bad)}"


@pytest.mark.parametrize("layer", LEARNING_FREE)
def test_the_envs_and_below_need_no_learning_library(layer: str) -> None:
    paths = [PACKAGE / f"{layer}.py"] if (PACKAGE / f"{layer}.py").is_file() else \
        sorted((PACKAGE / layer).glob("**/*.py"))
    for path in paths:
        bad = {m for m in _imports(path) if m.split(".")[0] in LEARNING}
        assert not bad, f"{path.relative_to(PACKAGE)} imports {sorted(bad)}"


def test_an_upward_import_is_caught() -> None:
    """The check itself: deferred imports of training and evaluation inside a policies module
    fail it."""
    probe = PACKAGE / "policies" / "probe.py"  # never written: the source is checked as if
    source = ("def f():\n    from husky_gym.training import driver\n"
              "    from husky_gym import evaluation\n")
    assert layer_violations(probe, source) == [
        "husky_gym.evaluation (evaluation is above policies)",
        "husky_gym.training (training is above policies)"]
    assert layer_violations(probe, "from husky_gym import runs\n") == []
