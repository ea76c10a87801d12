"""A checkerboard of low- and high-friction tiles under the figure-eight.

What TOML can't say briefly: 64 terrain patches computed in a loop. A scenario script defines
``scenario() -> Scenario``; ``ssmr_mj.scenario.load_scenario("checkerboard")`` loads it.
"""

from __future__ import annotations

from ssmr_mj.friction import Constant, Patch
from ssmr_mj.scenario import FrictionSection, PlantSection, Scenario

TILE = 0.25  # tile edge [m]
MU_LOW, MU_HIGH = 0.4, 1.0  # [-], the paper's range
N = 8  # tiles per side: the board spans [-1, 1] m in X and Y (world frame)


def scenario() -> Scenario:
    """The figure-eight (paper defaults) over an 8 x 8 board of mu 0.4 / 1.0 tiles."""
    patches = tuple(
        Patch(
            x_min=-1.0 + i * TILE,
            x_max=-1.0 + (i + 1) * TILE,
            y_min=-1.0 + j * TILE,
            y_max=-1.0 + (j + 1) * TILE,
            mu=MU_LOW if (i + j) % 2 else MU_HIGH,
        )
        for i in range(N)
        for j in range(N)
    )
    return Scenario(
        name="checkerboard",
        description="Figure-eight over an 8 x 8 checkerboard of mu 0.4 / 1.0 tiles (0.25 m)",
        duration=60.0,
        plant=PlantSection(kind="mujoco"),
        friction=FrictionSection(all=Constant(0.7)),
        terrain=patches,
    )
