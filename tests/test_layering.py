"""The intended layering holds: pure cores import neither mujoco nor gymnasium.

Checked statically (every import statement of every module), so it holds whatever the package's
``__init__`` pulls in.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "husky_gym"
PURE = ("locomotion", "dynamics", "control")
FORBIDDEN = ("mujoco", "gymnasium", "torch", "stable_baselines3")
# Layers a package may import from, besides itself (arrows point down the architecture list);
# ``husky_gym.compiled`` (the kernels' decorator) sits below them all and imports no layer.
ALLOWED = {
    "robot": set(),
    "locomotion": {"robot", "compiled"},
    "dynamics": {"robot", "locomotion", "compiled"},
    "control": {"robot", "locomotion", "dynamics", "compiled"},
    "sim": {"robot", "compiled"},
}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
    return found


def _modules(layer: str) -> list[Path]:
    return sorted((PACKAGE / layer).glob("**/*.py"))


@pytest.mark.parametrize("layer", [p for p in PURE if (PACKAGE / p).is_dir()])
def test_pure_cores_do_not_import_simulators_or_learning_libraries(layer: str) -> None:
    for path in _modules(layer):
        bad = {m for m in _imports(path) if m.split(".")[0] in FORBIDDEN}
        assert not bad, f"{path.relative_to(PACKAGE)} imports {sorted(bad)}"


@pytest.mark.parametrize("layer", [p for p in ALLOWED if (PACKAGE / p).is_dir()])
def test_layers_import_only_layers_above_them(layer: str) -> None:
    for path in _modules(layer):
        for module in _imports(path):
            parts = module.split(".")
            if parts[0] != "husky_gym" or len(parts) < 2 or parts[1] == layer:
                continue
            assert parts[1] in ALLOWED[layer], (
                f"{path.relative_to(PACKAGE)} imports {module}; {layer} may import only "
                f"{sorted(ALLOWED[layer])}")
