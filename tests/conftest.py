"""Shared fixtures: the default scene's plant and geometry (kept small; others may add)."""

from __future__ import annotations

import pytest

from ssmr_mj.model import load_geometry
from ssmr_mj.plant import MujocoPlant
from ssmr_mj.plant_base import Geometry


@pytest.fixture(scope="session")
def geometry() -> Geometry:
    """Geometry of the default scene, read from the compiled model."""
    return load_geometry()


@pytest.fixture
def plant() -> MujocoPlant:
    """A fresh MujocoPlant of the default scene, at rest at the origin."""
    return MujocoPlant()
