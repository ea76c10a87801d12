"""The base scenario of ``icr_constant_mu.toml``: the paper scenario with each wheel on its own
constant mu (the sweep draws the four values).

A sweep file cannot add a table and draw a value inside it in one go (a key is set, a grid axis
or drawn, once), so the per-wheel tables are made here; everything else is the built-in
``figure-eight``.
"""

from __future__ import annotations

import dataclasses

from ssmr_mj.friction import Constant
from ssmr_mj.plant_base import WHEELS
from ssmr_mj.scenario import FrictionSection, Scenario, load_scenario


def scenario() -> Scenario:
    """The figure-eight with ``friction.fl``, ``rl``, ``rr``, ``fr`` constant tables (mu 0.6)."""
    sc = load_scenario("figure-eight")
    tables = {w: Constant(0.6) for w in WHEELS}
    return dataclasses.replace(
        sc,
        name="figure-eight-per-wheel-mu",
        description="Paper Sec. IV with each wheel on its own constant mu",
        friction=FrictionSection(**tables),
    )
