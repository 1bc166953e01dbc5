import os
from pathlib import Path

import pytest

os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("MUJOCO_GL", "disable")

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "models" / "scenarios"


@pytest.fixture(scope="session")
def static_scenario():
    from psomfb.scenario import load_scenario

    return load_scenario(SCENARIOS / "paper_static.toml")


@pytest.fixture(scope="session")
def dynamic_scenario():
    from psomfb.scenario import load_scenario

    return load_scenario(SCENARIOS / "paper_dynamic.toml")
