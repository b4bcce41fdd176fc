from pathlib import Path

import pytest

import netpen

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="session")
def argus():
    return netpen.vehicle_model("argus-mini")


@pytest.fixture(scope="session")
def wall_scenario():
    return netpen.load_scenario(EXAMPLES / "wall.toml")
