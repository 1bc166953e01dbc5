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
