"""Run scenarios: one robot (``run``) or N robots stepped together (``run_batch``).

``run_batch(scenarios)`` builds one batch of every component (``build_batch``), steps the closed
loop of ``ssmr_mj.loop.ClosedLoop`` and returns one ``RunResult`` per scenario; ``run(scenario)``
is the batch of one. Robot i's result does not depend on the batch: the same scenario gives the
same trajectory and metrics alone or at any position of any batch (tested).

Robots of one batch must share what one physics batch and one loop clock need: the scene, the
plant kind, the law kind, the torque-layer kind, the rates and the duration. Anything else may
differ per robot: seed, friction schedules, terrain, initial pose, reference, gains, limits,
scaling on or off.

A batch whose log would not fit in memory is refused before anything is built
(``ssmr_mj.runlog.check_memory``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.backstepping import BacksteppingBatch
from controllers.kanayama import KanayamaBatch
from controllers.references import ReferenceBatch
from controllers.scaling import (
    RateLimits,
    VelocityLimits,
    pack_limits,
    rate_limited_factors,
    scale_factors,
)
from controllers.transverse import TransverseBatch
from controllers.wheel_pi import WheelPIBatch

from .errors import InputError, SsmrError
from .friction import Terrain, TerrainBatch
from .ideal import IdealBatchPlant, UnicycleBatchPlant
from .loop import DIVERGENCE, ClosedLoop
from .metrics import compute_metrics_batch
from .model import RobotIds, load_model, measured_vx_omega_limit, read_geometry
from .plant import MujocoBatchPlant
from .plant_base import Geometry
from .runlog import BatchLog, RunLog, check_memory
from .scenario import Scenario, resolve_scene

__all__ = ["DIVERGENCE", "Parts", "RunResult", "SsmrError", "build", "run", "run_batch"]


@dataclass
class RunResult:
    """What one run produced.

    Attributes:
        scenario: the scenario that ran (after overrides).
        log: every logged signal (see ``ssmr_mj.runlog.SIGNALS``).
        metrics: the flat ``metrics.json`` content.
        diverged: the run stopped early (MuJoCo warning, NaN, unstable state, failed law).
        reason: one line saying why it stopped early, else None.
    """

    scenario: Scenario
    log: RunLog
    metrics: dict[str, Any]
    diverged: bool = False
    reason: str | None = None


@dataclass(frozen=True)
class Parts:
    """One scenario resolved against its model: what its robot needs beyond the shared batch.

    Attributes:
        scene: the MJCF scene file.
        geometry: the robot read from the compiled model.
        limits: the velocity limits of the scaling, or None when scaling is off.
        rates: the rate limits, or None when off.
        a_max: the |v_x omega| bound [m/s^2] the scaling uses (reported even when scaling is off).
        terrain: the friction schedules and patches, or None (the MJCF's friction holds).
        mu_model: the MJCF's wheel friction [-].
    """

    scene: Path
    geometry: Geometry
    limits: VelocityLimits | None
    rates: RateLimits | None
    a_max: float
    terrain: Terrain | None
    mu_model: float


def _steps_per(period: float, dt: float, name: str) -> int:
    """Physics steps in ``period``; refused unless a whole, positive number."""
    n = round(period / dt)
    if n < 1 or abs(n * dt - period) > 1e-9 * max(1.0, period):
        raise InputError(
            f"rates.{name}: {period} s must be a whole multiple of the physics step {dt} s"
        )
    return n


def _resolve(scenario: Scenario, model: Any, scene: Path, geometry: Geometry) -> Parts:
    """The scenario's limits, rates and terrain on its model: the one path from the MJCF and
    the scenario to ``VelocityLimits``."""
    ids = RobotIds.resolve(model)
    mu_model = float(model.geom_friction[int(ids.wheel_geoms[0]), 0])
    terrain = scenario.terrain_model(mu_model)
    mu_low = terrain.bounds[0] if terrain is not None else mu_model
    ls = scenario.limits
    measured = measured_vx_omega_limit(scene) if scenario.plant.kind == "mujoco" else None
    if ls.a_max is None and measured is not None:
        # on contact physics the ICR leaves the wheelbase far below the friction bound (13):
        # scale to the model's measured boundary (models/mms/README.md, "Stability boundary")
        lim = ls.resolved(geometry, mu_low, a_max=ls.safety * measured)
    else:
        lim = ls.resolved(geometry, mu_low)
    limits = VelocityLimits(c=geometry.c, r=geometry.r, **lim) if scenario.limits.scaling else None
    rates = (
        RateLimits(ls.accel_max, ls.alpha_max)
        if ls.scaling and ls.accel_max is not None and ls.alpha_max is not None
        else None
    )
    return Parts(scene, geometry, limits, rates, lim["a_max"], terrain, mu_model)


def build(scenario: Scenario) -> Parts:
    """Resolve one scenario against its model (limits, rates, terrain); see :class:`Parts`."""
    scene = resolve_scene(scenario)
    model = load_model(scene)
    return _resolve(scenario, model, scene, read_geometry(model))


_SHARED = (
    ("plant.kind", lambda s: s.plant.kind),
    ("controller.kind", lambda s: s.controller.kind),
    ("torque_layer.kind", lambda s: s.torque_layer.kind),
    ("rates.control_dt", lambda s: s.rates.control_dt),
    ("rates.log_dt", lambda s: s.rates.log_dt),
    ("duration", lambda s: s.duration),
)


def _check_shared(scenarios: Sequence[Scenario], scenes: Sequence[Path]) -> None:
    first = scenarios[0]
    for i, sc in enumerate(scenarios[1:], start=1):
        for key, get in _SHARED:
            if key == "torque_layer.kind" and first.plant.kind != "mujoco":
                continue  # velocity plants use no torque layer
            if get(sc) != get(first):
                raise InputError(
                    f"batch: every robot must share {key}: robot {i} ({sc.name}) has "
                    f"{get(sc)!r}, robot 0 ({first.name}) has {get(first)!r}"
                )
        if scenes[i].resolve() != scenes[0].resolve():
            raise InputError(
                f"batch: every robot must share plant.scene: robot {i} ({sc.name}) has "
                f"{scenes[i]}, robot 0 ({first.name}) has {scenes[0]}"
            )


@dataclass
class BatchParts:
    """Everything the loop of N robots steps (see ``ssmr_mj.loop``); built by ``build_batch``."""

    scenarios: list[Scenario]
    parts: list[Parts]
    model: Any
    geometry: Geometry
    plant: Any
    reference: ReferenceBatch
    law: Any
    layer: Any
    terrain: TerrainBatch | None
    q0: np.ndarray
    eta0: np.ndarray
    scaled: np.ndarray
    limits: np.ndarray
    rated: np.ndarray
    rates: np.ndarray
    dt: float
    control_dt: float
    n_steps: int
    k_ctrl: int
    k_log: int
    n_samples: int
    bodies: tuple[str, ...]

    scale_factors = staticmethod(scale_factors)
    rate_limited_factors = staticmethod(rate_limited_factors)

    @property
    def n(self) -> int:
        """Robots in the batch."""
        return len(self.scenarios)


def build_batch(scenarios: Sequence[Scenario], *, nthread: int = 0) -> BatchParts:
    """Build the batch of every component for ``scenarios`` (one robot each).

    Raises:
        InputError: the robots do not share what a batch must share, a rate is not a whole
            number of physics steps, or the log would not fit in memory (with the estimate).
        SsmrError: any bad input met while building (scene, parameters).
    """
    scenarios = list(scenarios)
    if not scenarios:
        raise InputError("batch: needs at least one scenario")
    scenes = [resolve_scene(sc) for sc in scenarios]
    _check_shared(scenarios, scenes)
    first = scenarios[0]
    model = load_model(scenes[0])
    geometry = read_geometry(model)
    dt = float(model.opt.timestep)
    k_ctrl = _steps_per(first.rates.control_dt, dt, "control_dt")
    k_log = _steps_per(first.rates.log_dt, dt, "log_dt")
    kind = first.plant.kind
    n_bodies = len(RobotIds.resolve(model).bodies) if kind == "mujoco" else 0
    n_steps_f = first.duration / dt
    check_memory(len(scenarios), n_steps_f / k_log + 1, n_bodies, first.name)
    n_steps = round(n_steps_f)
    parts = [_resolve(sc, model, scenes[0], geometry) for sc in scenarios]
    n = len(scenarios)

    if kind == "mujoco":
        plant: Any = MujocoBatchPlant(model, n=n, nthread=nthread)
    elif kind == "ideal":
        plant = IdealBatchPlant.from_model(model, n=n)
    else:
        plant = UnicycleBatchPlant.from_model(model, n=n)

    if first.controller.kind == "transverse":
        law: Any = TransverseBatch([sc.controller.transverse for sc in scenarios])
    else:
        law = KanayamaBatch([sc.controller.kanayama for sc in scenarios])

    layer: Any = None
    if plant.input_kind == "torque":
        side = 2.0 * geometry.tau_max
        if first.torque_layer.kind == "backstepping":
            g = geometry
            layer = BacksteppingBatch(
                [sc.torque_layer.backstepping for sc in scenarios],
                g.m,
                g.I,
                g.c,
                g.r,
                side,
                a=g.a,
                b=g.b,
                g=g.g,
            )
        else:
            layer = WheelPIBatch(
                [sc.torque_layer.wheel_pi for sc in scenarios], geometry.c, geometry.r, side
            )

    terrains = [p.terrain for p in parts]
    terrain = (
        TerrainBatch(terrains, parts[0].mu_model) if any(t is not None for t in terrains) else None
    )
    scaled = np.array([p.limits is not None for p in parts])
    limits = pack_limits(
        [p.limits if p.limits is not None else _unlimited(geometry) for p in parts]
    )
    rated = np.array([p.rates is not None for p in parts])
    rates = np.array(
        [(p.rates.alpha_max, p.rates.accel_max) if p.rates else (1.0, 1.0) for p in parts]
    )
    q0 = np.array([sc.initial.q for sc in scenarios], dtype=float)
    eta0 = np.array(
        [sc.initial.eta if sc.initial.eta is not None else (0.0, 0.0, 0.0) for sc in scenarios],
        dtype=float,
    )
    bodies = tuple(plant.body_names) if plant.input_kind == "torque" else ()
    return BatchParts(
        scenarios,
        parts,
        model,
        geometry,
        plant,
        ReferenceBatch([sc.reference for sc in scenarios]),
        law,
        layer,
        terrain,
        q0,
        eta0,
        scaled,
        limits,
        rated,
        rates,
        dt,
        first.rates.control_dt,
        n_steps,
        k_ctrl,
        k_log,
        n_steps // k_log + 1,
        bodies,
    )


def _unlimited(g: Geometry) -> VelocityLimits:
    """A limits row for a robot with scaling off (its row is never read)."""
    return VelocityLimits(1.0, 1.0, 1.0, 1.0, g.c, g.r)


def _identity(scenario: Scenario, has_layer: bool, dt: float) -> dict[str, Any]:
    """What ran: shared by the log's metadata and metrics.json."""
    return {
        "scenario": scenario.name,
        "plant": scenario.plant.kind,
        "controller": scenario.controller.kind,
        "torque_layer": scenario.torque_layer.kind if has_layer else None,
        "scaling": scenario.limits.scaling,
        "seed": scenario.seed,
        "physics_dt_s": dt,
        "control_dt_s": scenario.rates.control_dt,
    }


def run_meta(
    scenario: Scenario, parts: Parts, has_layer: bool, dt: float, bodies: Sequence[str]
) -> dict[str, Any]:
    """Metadata stored with the log: what ran, the bounds, patches and the bodies' names."""
    g = parts.geometry
    return {
        **_identity(scenario, has_layer, dt),
        "log_dt_s": scenario.rates.log_dt,
        # the wheelbase in the body frame: rear axle x = -b, front axle x = +a (the paper's (15)
        # prints [-a, b]; the two agree for the MMS, a = b; see docs/derivation.md)
        "icr_low": -g.b,
        "icr_high": g.a,
        "a_max": parts.a_max,
        "rho": getattr(scenario.controller.params, "rho", None),
        "bodies": list(bodies),
        "scene": str(parts.scene),
        "patches": [
            {"x_min": p.x_min, "x_max": p.x_max, "y_min": p.y_min, "y_max": p.y_max, "mu": p.mu}
            for p in scenario.terrain
        ],
    }


def run_batch(
    scenarios: Sequence[Scenario],
    *,
    progress: Callable[[float], None] | None = None,
    nthread: int = 0,
) -> list[RunResult]:
    """Run N scenarios together, one robot each, and compute each one's metrics.

    Args:
        scenarios: what to run (see ``ssmr_mj.scenario``); they must share the scene, plant kind,
            law kind, torque-layer kind, rates and duration.
        progress: called with the simulated time [s] after each logged sample (the CLI's bar).
        nthread: threads of the MuJoCo batch (0: all cores); results do not depend on it.

    Returns:
        One result per scenario, in order; ``diverged``/``reason`` say whether and why a robot
        stopped early (the others ran on).

    Raises:
        SsmrError: bad input found while building (scene, parameters, rates, memory).
    """
    wall0 = time.perf_counter()
    bp = build_batch(scenarios, nthread=nthread)
    log = BatchLog(bp.n, bp.n_samples, len(bp.bodies))
    loop = ClosedLoop(bp, log)
    loop.reset()
    loop.run(progress)
    wall = time.perf_counter() - wall0
    st = loop.state
    has_layer = bp.layer is not None
    metas = [
        run_meta(sc, p, has_layer, bp.dt, bp.bodies)
        for sc, p in zip(bp.scenarios, bp.parts, strict=True)
    ]
    metrics = compute_metrics_batch(
        log.signals,
        log.count,
        steady_from_s=[sc.steady_from_s for sc in bp.scenarios],
        icr_bounds=(-bp.geometry.b, bp.geometry.a),
        vx_omega_limit=[
            p.a_max if sc.limits.scaling else None
            for sc, p in zip(bp.scenarios, bp.parts, strict=True)
        ],
    )
    results = []
    for i, sc in enumerate(bp.scenarios):
        steps = int(st.steps[i])
        reason = st.reason[i]
        m: dict[str, Any] = {
            **_identity(sc, has_layer, bp.dt),
            "duration_s": steps * bp.dt,
            "steps": steps,
            **metrics[i],
            "diverged": reason is not None,
            "reason": reason,
            "wall_s": wall,
            "real_time_factor": (steps * bp.dt) / wall if wall > 0 else None,
            "batch_size": bp.n,
            "rate_limit_misses": int(st.rate_misses[i]) if bp.rated[i] else None,
        }
        results.append(
            RunResult(sc, log.run_log(i, metas[i]), m, diverged=reason is not None, reason=reason)
        )
    return results


def run(scenario: Scenario, *, progress: Callable[[float], None] | None = None) -> RunResult:
    """Run one scenario's closed loop and compute its metrics: ``run_batch([scenario])[0]``.

    Args:
        scenario: what to run (see ``ssmr_mj.scenario``).
        progress: called with the simulated time [s] after each logged sample.

    Returns:
        The run's log and metrics; ``diverged``/``reason`` say whether and why it stopped early.

    Raises:
        SsmrError: bad input found while building the loop (scene, parameters, rates, memory).
    """
    return run_batch([scenario], progress=progress)[0]
