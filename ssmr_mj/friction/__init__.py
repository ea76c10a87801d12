"""Per-wheel friction coefficients mu_i(t) and terrain patches; plant-agnostic.

The paper (Sec. IV) lets each wheel's friction coefficient vary in time within 0.4 < mu_i < 1.
This module describes such variation, independent of any simulator:

- schedules, one scalar signal mu(t) [-] of time t [s] each: ``Constant``, ``Steps``
  (piecewise constant), ``Sinusoid`` and ``SmoothRandom`` (a seeded smooth random signal strictly
  inside (lo, hi)). Each is a frozen dataclass with ``__call__(t) -> float`` and a vectorised
  ``evaluate(t) -> ndarray``; both give bit-identical values for the same t.
- ``WheelFriction``: four schedules in the paper's wheel order (1 FL, 2 RL, 3 RR, 4 FR),
  ``mu(t) -> (4,)``.
- ``Patch`` / ``Terrain``: axis-aligned floor regions (world frame, metres) with their own mu;
  ``Terrain.mu(t, wheel_xy)`` gives a wheel on a patch the patch's mu, otherwise its schedule.
- ``TerrainBatch``: the terrains of N robots (each its own schedules and patches, or the model's
  constant mu), evaluated at once: ``mu(t, wheel_xy, out)`` (N, 4, 2) -> (N, 4). The scalar
  ``WheelFriction.mu`` and ``Terrain.mu`` are facades over it, so every value comes from one
  formulation per schedule kind (``evaluate`` over times uses the same one).
- ``wheel_points(q, geometry)``: world (X, Y) of the four wheel contacts from the pose, so the
  paper's idealised plants can use terrain patches too (the MuJoCo plant measures them).

Dict schema (TOML tables), read by ``schedule_from_dict``, ``wheel_friction_from_dict``,
``patch_from_dict`` and ``terrain_from_dict``; every key is listed, unknown keys are errors::

    {kind = "constant", mu = 0.7}
    {kind = "steps", times = [0.0, 5.0, 10.0], values = [0.7, 0.4, 1.0]}
    {kind = "sinusoid", mean = 0.7, amplitude = 0.2, period = 10.0, phase = 0.0}
    {kind = "random", lo = 0.4, hi = 1.0, correlation_time = 2.0, seed = 0}
        # optional: modes = 32, stream = 0

    # wheel friction / terrain table, e.g. [friction] in a scenario:
    all = {kind = "random", lo = 0.4, hi = 1.0, correlation_time = 2.0, seed = 0}
    fl = {kind = "constant", mu = 0.5}     # optional per-wheel overrides: fl, rl, rr, fr
    independent = true                     # optional (default true), see WheelFriction.uniform
    patches = [{x_min = 0.0, x_max = 1.0, y_min = -0.5, y_max = 0.5, mu = 0.4}]   # terrain only

Errors: a bad value at construction raises ``ssmr_mj.errors.InputError`` naming the parameter;
the dict readers raise ``ssmr_mj.errors.ScenarioError`` whose message starts with ``where``.
"""

from __future__ import annotations

from .dicts import patch_from_dict, schedule_from_dict, terrain_from_dict, wheel_friction_from_dict
from .schedules import Constant, Schedule, Sinusoid, SmoothRandom, Steps
from .terrain import (
    Patch,
    Terrain,
    TerrainBatch,
    WheelFriction,
    wheel_points,
)

__all__ = [
    "Constant",
    "Patch",
    "Schedule",
    "Sinusoid",
    "SmoothRandom",
    "Steps",
    "Terrain",
    "TerrainBatch",
    "WheelFriction",
    "patch_from_dict",
    "schedule_from_dict",
    "terrain_from_dict",
    "wheel_friction_from_dict",
    "wheel_points",
]
