"""Test-wide set-up: a headless OpenGL backend before anything imports mujoco; the scripts of
benchmarks/ and experiments/ as modules."""

import importlib.util
import os
import sys
from pathlib import Path

import pytest

if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

ROOT = Path(__file__).resolve().parents[1]


def _loader(folder: str):
    """Load ``<folder>/<name>.py`` as a module, the folder first on the import path while it
    loads, so that a script finds its siblings (the benchmarks' ``timing``) as when it runs."""
    def load(name: str):
        path = ROOT / folder / f"{name}.py"
        spec = importlib.util.spec_from_file_location(f"{name}_{folder}", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # dataclasses look their module up there
        sys.path.insert(0, str(path.parent))
        try:
            spec.loader.exec_module(module)
        finally:
            sys.path.remove(str(path.parent))
        return module
    return load


@pytest.fixture(scope="session")
def load_benchmark():
    """``load_benchmark("mpc_timing")``: the script benchmarks/mpc_timing.py as a module."""
    return _loader("benchmarks")


@pytest.fixture(scope="session")
def load_experiment():
    """``load_experiment("sim_to_sim")``: the script experiments/sim_to_sim.py as a module."""
    return _loader("experiments")
