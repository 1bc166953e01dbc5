import os
from pathlib import Path

import pytest

from world.scenario import load_scenario

os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("MUJOCO_GL", "disable")

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "models" / "scenarios"


@pytest.fixture(scope="session")
def static_scenario():
    return load_scenario(SCENARIOS / "paper_static.toml")


@pytest.fixture(scope="session")
def dynamic_scenario():
    return load_scenario(SCENARIOS / "paper_dynamic.toml")


def pytest_collection_modifyitems(items):
    """The files with tests marked ``slow`` first, those tests first in them.

    Spread over cores (``make test``), the longest then start early; a file's tests stay
    together, so its fixtures are made once.
    """
    def slow(item):
        return item.get_closest_marker("slow") is not None

    first = {}  # module -> rank, in collection order
    for item in items:
        if slow(item):
            first.setdefault(item.module, len(first))
    items.sort(key=lambda item: (first.get(item.module, len(first)), not slow(item)))
