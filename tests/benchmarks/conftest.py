"""The benchmark scripts are not a package: load one by its path, as a module."""

import importlib.util
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def load_script(name):
    """``benchmarks/<name>.py`` as a module (its own imports of sibling scripts work)."""
    if name in sys.modules:
        return sys.modules[name]
    if str(BENCHMARKS) not in sys.path:
        sys.path.insert(0, str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def criterion():
    return load_script("equilibrium_criterion")


@pytest.fixture(scope="session")
def peer_ensemble():
    return load_script("peer_ensemble")
