"""Scenarios: frozen dataclasses <-> TOML, validated with one-line errors naming file and key.

A scenario says everything a run needs that is not physics: the reference, the initial state, the
plant, the kinematic law and the torque layer with their gains, the velocity limits, the friction
schedules and terrain, the rates, the metrics window and the recording. Geometry, masses, motor
limits and the physics time step are *not* here: they live in the MJCF (``plant.scene``).

The generic machinery works for any frozen dataclass:

- ``from_dict(cls, data, where)`` builds ``cls`` from a TOML table using its fields and type hints;
- ``to_dict(obj)`` turns it back into plain TOML-able data
  (``from_dict(type(x), to_dict(x)) == x``);
- ``to_toml(obj)`` writes that data as TOML text.

Components' own parameter classes (``controllers.transverse.TransverseParams``,
``controllers.kanayama.KanayamaParams``, ``controllers.backstepping.BacksteppingParams``,
``controllers.wheel_pi.WheelPIParams``, ``controllers.references.*``, ``ssmr_mj.friction.Patch``)
are the one home of their defaults and their validation; this module nests them.

``load_scenario("figure-eight")`` reads ``scenarios/figure_eight.toml``; a path to a ``.toml``
file or to a ``.py`` file defining ``scenario() -> Scenario`` works too. The schema is documented
in ``scenarios/README.md``.
"""

from __future__ import annotations

from controllers.references import Circle, FigureEight, FixedPoint, Line

from .convert import display_path, from_dict, to_dict
from .limits import LimitsSection
from .load import builtin_names, load_scenario, resolve_scene
from .overrides import with_overrides
from .schema import PAPER_MU_RANGE, Scenario, mu_warnings
from .sections import (
    REFERENCE_KINDS,
    ControllerSection,
    FrictionSection,
    InitialSection,
    MetricsSection,
    PlantSection,
    RatesSection,
    RecordingSection,
    TorqueLayerSection,
)
from .toml import to_toml

__all__ = [
    "PAPER_MU_RANGE",
    "REFERENCE_KINDS",
    "Circle",
    "ControllerSection",
    "FigureEight",
    "FixedPoint",
    "FrictionSection",
    "InitialSection",
    "LimitsSection",
    "Line",
    "MetricsSection",
    "PlantSection",
    "RatesSection",
    "RecordingSection",
    "Scenario",
    "TorqueLayerSection",
    "builtin_names",
    "display_path",
    "from_dict",
    "load_scenario",
    "mu_warnings",
    "resolve_scene",
    "to_dict",
    "to_toml",
    "with_overrides",
]
