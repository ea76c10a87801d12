"""Build what the closed loop of N robots steps: their scene read once (``ResolvedScene``), each
scenario resolved on it, then one batch of every component (``build_batch``).

Robots of one batch must share what one physics batch and one loop clock need (``batch_key``):
the scene, the plant kind, the law kind, the torque-layer kind (on the MuJoCo plant), a custom
component's factory, whether the reference is a built-in one, the rates and the duration.
Anything else may differ per robot: seed, friction schedules, terrain, initial pose, reference,
gains (a custom component's ``params``: one object per distinct set), limits (and how a_max is
chosen), scaling on or off.

Every component is built by its kind's builder in its registry (``ssmr_mj.kinds``), the custom
ones included; an object passed from Python (``build_batch(..., law=...)``) takes the place of
the scenario's.

A batch whose log would not fit in memory is refused before anything is built
(``ssmr_mj.runlog.check_memory``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ssmr_mj.controllers.laws import KinematicLawBatch, TorqueLayerBatch
from ssmr_mj.controllers.references import ReferenceBatch
from ssmr_mj.controllers.scaling import (
    RateLimits,
    VelocityLimits,
    pack_limits,
)

from .adapters import PythonReferenceBatch
from .components import Context, custom_label
from .custom import CustomReference
from .errors import InputError
from .friction import Terrain, TerrainBatch
from .icr_boundary import IcrBoundary, icr_boundary_path, load_icr_boundary
from .kinds import CUSTOM, LAWS, PLANTS, REFERENCES, TORQUE_LAYERS
from .limits import GYRO_SENSOR, FrictionLimit, RobotLimits, resolve_limits
from .model import RobotIds, load_robot, model_mu, read_geometry
from .plant_base import Geometry, TorqueBatchPlant, VelocityBatchPlant
from .runlog import check_memory
from .scenario import Scenario, resolve_calibration, resolve_components, resolve_scene

__all__ = [
    "BatchParts",
    "Parts",
    "ResolvedScene",
    "batch_key",
    "build",
    "build_batch",
    "log_samples",
]


@dataclass(frozen=True)
class Parts:
    """One scenario resolved against its model: what its robot needs beyond the shared batch.

    Attributes:
        scene: the MJCF scene file.
        geometry: the robot read from the compiled model.
        limit: the resolved limits (``ssmr_mj.limits.RobotLimits``).
        terrain: the friction schedules and patches, or None (the MJCF's friction holds).
        mu_model: the MJCF's wheel friction [-].
    """

    scene: Path
    geometry: Geometry
    limit: RobotLimits
    terrain: Terrain | None
    mu_model: float

    @property
    def limits(self) -> VelocityLimits | None:
        """The velocity limits of the scaling, or None when scaling is off."""
        return self.limit.velocity

    @property
    def rates(self) -> RateLimits | None:
        """The rate limits, or None when off."""
        return self.limit.rates

    @property
    def a_max(self) -> float:
        """The |v_x omega| bound [m/s^2]: fixed, or the ceiling of one that follows friction
        (reported even when scaling is off)."""
        return self.limit.a_max


def _steps_per(period: float, dt: float, name: str) -> int:
    """Physics steps in ``period``; refused unless a whole, positive number."""
    n = round(period / dt)
    if n < 1 or abs(n * dt - period) > 1e-9 * max(1.0, period):
        raise InputError(
            f"rates.{name}: {period} s must be a whole multiple of the physics step {dt} s"
        )
    return n


@dataclass(frozen=True)
class ResolvedScene:
    """What every robot of a batch reads from their one scene, read once (:meth:`read`).

    Attributes:
        path: the MJCF scene file.
        model: the compiled scene.
        geometry: the robot read from it.
        plant_kind: ``"mujoco"``, ``"ideal"`` or ``"unicycle"``.
        ids: the robot's ids in the model.
        mu_model: the MJCF's wheel friction [-].
        boundary: the robot's ICR boundary table (read on the MuJoCo plant only), or None.
        gyro: the model has the friction estimate's gyro (``ssmr_mj.limits.GYRO_SENSOR``).
    """

    path: Path
    model: Any
    geometry: Geometry
    plant_kind: str
    ids: RobotIds
    mu_model: float
    boundary: IcrBoundary | None
    gyro: bool

    @classmethod
    def read(cls, path: Path, plant_kind: str) -> ResolvedScene:
        """Compile the scene at ``path`` and read what its robots share.

        Raises:
            ModelError: the scene or its robot's ICR boundary table is malformed.
        """
        model, ids = load_robot(path)  # the ids its naming check resolved
        table = icr_boundary_path(path) if plant_kind == "mujoco" else None
        return cls(
            path=path,
            model=model,
            geometry=read_geometry(model, ids),
            plant_kind=plant_kind,
            ids=ids,
            mu_model=model_mu(model, ids),
            boundary=load_icr_boundary(table) if table is not None else None,
            gyro=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, GYRO_SENSOR) >= 0,
        )


def _resolve(scenario: Scenario, scene: ResolvedScene) -> Parts:
    """The scenario's limits, rates and terrain on its scene (limits: ``resolve_limits``)."""
    mu_model = scene.mu_model
    terrain = scenario.terrain_model(mu_model)
    bounds = terrain.bounds if terrain is not None else (mu_model, mu_model)
    limit = resolve_limits(
        scenario.limits,
        plant_kind=scene.plant_kind,
        scene=scene.path,
        geometry=scene.geometry,
        mu_bounds=(np.asarray(bounds[0]), np.asarray(bounds[1])),
        boundary=scene.boundary,
        gyro=scene.gyro,
    )
    return Parts(scene.path, scene.geometry, limit, terrain, mu_model)


def build(scenario: Scenario) -> Parts:
    """Resolve one scenario against its model (limits, rates, terrain); see :class:`Parts`."""
    return _resolve(scenario, ResolvedScene.read(resolve_scene(scenario), scenario.plant.kind))


#: What the robots of one batch must share (``batch_key``), in the order they are checked.
_SHARED = (
    ("plant.kind", lambda s: s.plant.kind),
    ("controller.kind", lambda s: s.controller.kind),
    # velocity plants use no torque layer
    ("torque_layer.kind", lambda s: s.torque_layer.kind if s.plant.kind == "mujoco" else None),
    ("controller.custom.factory", lambda s: _factory(s.controller)),
    (
        "torque_layer.custom.factory",
        lambda s: _factory(s.torque_layer) if s.plant.kind == "mujoco" else None,
    ),
    ("reference (custom)", lambda s: _reference_key(s.reference)),
    ("rates.control_dt", lambda s: s.rates.control_dt),
    ("rates.log_dt", lambda s: s.rates.log_dt),
    ("duration", lambda s: s.duration),
    ("plant.scene", lambda s: str(resolve_scene(s).resolve())),
)


def _factory(section: Any) -> str | None:
    """A custom section's factory (None for a built-in kind)."""
    return section.custom.factory if section.is_custom else None


def _reference_key(ref: Any) -> str | None:
    """A custom reference's factory; None for the built-ins (any mix of them shares a batch)."""
    return ref.factory if isinstance(ref, CustomReference) else None


def batch_key(scenario: Scenario) -> tuple[Any, ...]:
    """What the robots of one batch must share: plant kind, law kind, torque-layer kind (on the
    MuJoCo plant), a custom component's factory, rates, duration and scene (the file, resolved);
    equal keys can share one."""
    return tuple(get(scenario) for _, get in _SHARED)


def _check_shared(scenarios: Sequence[Scenario]) -> None:
    first = scenarios[0]
    key0 = batch_key(first)
    for i, sc in enumerate(scenarios[1:], start=1):
        for (name, _), mine, theirs in zip(_SHARED, batch_key(sc), key0, strict=True):
            if mine != theirs:
                raise InputError(
                    f"batch: every robot must share {name}: robot {i} ({sc.name}) has "
                    f"{mine!r}, robot 0 ({first.name}) has {theirs!r}"
                )


def log_samples(duration: float, dt: float, k_log: int) -> int:
    """Samples of one robot's log, as ``ssmr_mj.loop.ClosedLoop.run`` takes them: one at t = 0
    and one every ``k_log`` physics steps of ``dt`` [s] over the duration's round(duration / dt)
    steps (``duration`` [s]).

    Raises:
        InputError: a duration of more physics steps than a float holds.
    """
    steps = duration / dt
    if not math.isfinite(steps):
        raise InputError(f"duration: {duration} s is too many physics steps of {dt} s to count")
    return round(steps) // k_log + 1


@dataclass
class BatchParts:
    """Everything the loop of N robots steps (see ``ssmr_mj.loop``); built by ``build_batch``.

    ``limits`` (N, 6) is the scaling's packed limits (``controllers.scaling.LIMITS``); its a_max
    column is rewritten at every tick for the robots whose limit follows friction (``friction``).
    The components are typed by their protocols: a plant of either input kind
    (``plant.input_kind`` says which; ``layer`` is None on the velocity plants), the law's and
    the layer's batch protocols (``controllers.laws``), the built-in reference batch or a user's
    (``adapters.PythonReferenceBatch``). ``model`` is the compiled scene (every plant kind reads
    its geometry from it).
    """

    scenarios: list[Scenario]
    parts: list[Parts]
    model: mujoco.MjModel
    geometry: Geometry
    plant: TorqueBatchPlant | VelocityBatchPlant
    reference: ReferenceBatch | PythonReferenceBatch
    law: KinematicLawBatch
    layer: TorqueLayerBatch | None
    terrain: TerrainBatch | None
    friction: FrictionLimit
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
    labels: dict[str, str | None] = field(default_factory=dict)
    gyro_adr: int = -1

    @property
    def n(self) -> int:
        """Robots in the batch."""
        return len(self.scenarios)


#: The components a caller may pass from Python instead of the scenario's.
GIVEN = ("law", "torque_layer", "reference")


def _labels(first: Scenario, torque: bool, given: dict[str, Any]) -> dict[str, str | None]:
    """What ran, by component: a built-in's kind, a custom one's factory (``custom_label``)."""
    out: dict[str, str | None] = {}
    for key, name, registry in (
        ("law", "controller", LAWS),
        ("torque_layer", "torque_layer", TORQUE_LAYERS),
    ):
        section = getattr(first, name)
        kind = registry.get(section.kind)
        if given.get(key) is not None or kind.params is None:
            out[name] = custom_label(kind, section.custom, given.get(key))
        else:
            out[name] = kind.name
    if not torque:
        out["torque_layer"] = None
    ref = first.reference
    if given.get("reference") is not None or isinstance(ref, CustomReference):
        kind = REFERENCES.get(CUSTOM)
        out["reference"] = custom_label(kind, ref, given.get("reference"))  # type: ignore[arg-type]
    else:
        out["reference"] = None  # per robot: its kind (the scenario's)
    return out


def _gyro_id(model: Any) -> int:
    """The id of the gyro (``ssmr_mj.limits.GYRO_SENSOR``) in the model, -1 if none."""
    return int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, GYRO_SENSOR))


def _reference_kind(ref: Any) -> str:
    from .scenario import kind_of

    return kind_of(REFERENCES.classes(), ref) or CUSTOM


def build_batch(
    scenarios: Sequence[Scenario],
    *,
    nthread: int = 0,
    law: Any = None,
    torque_layer: Any = None,
    reference: Any = None,
) -> BatchParts:
    """Build the batch of every component for ``scenarios`` (one robot each).

    Args:
        scenarios: one robot each.
        nthread: threads of the MuJoCo batch (0: all cores).
        law, torque_layer, reference: a user's component from Python, instead of the scenario's:
            an instance (one for the whole batch; its ``compute``/``sample`` gets every robot's
            row) or a class or factory (called with the scenario's ``[... .custom.params]``, one
            object per distinct set). The contract: ``docs/extending.md``.

    Raises:
        InputError: the robots do not share what a batch must share, a rate is not a whole
            number of physics steps, or the log would not fit in memory (with the estimate).
        SsmrError: any bad input met while building (scene, parameters, limits).
    """
    given = {"law": law, "torque_layer": torque_layer, "reference": reference}
    skip = {k for k, v in given.items() if v is not None}
    scenarios = [
        resolve_calibration(resolve_components(sc, skip=skip), reread=False) for sc in scenarios
    ]
    if not scenarios:
        raise InputError("batch: needs at least one scenario")
    _check_shared(scenarios)
    first = scenarios[0]
    kind = first.plant.kind
    scene = ResolvedScene.read(resolve_scene(first), kind)
    model, geometry = scene.model, scene.geometry
    dt = float(model.opt.timestep)
    k_ctrl = _steps_per(first.rates.control_dt, dt, "control_dt")
    k_log = _steps_per(first.rates.log_dt, dt, "log_dt")
    n_samples = log_samples(first.duration, dt, k_log)
    n_bodies = len(scene.ids.bodies) if kind == "mujoco" else 0
    check_memory(len(scenarios), n_samples, n_bodies, first.name)
    n_steps = round(first.duration / dt)
    parts = [_resolve(sc, scene) for sc in scenarios]
    n = len(scenarios)
    plant_kind = PLANTS.get(kind)
    plant = plant_kind.load()(plant_kind, model, n, nthread)

    def ctx(key: str) -> Context:
        return Context(n, geometry, first.rates.control_dt, dt, given[key])

    def build(registry: Any, name: str, key: str, sections: list[Any]) -> Any:
        k = registry.get(CUSTOM if given[key] is not None else name)
        return k.load()(k, sections, ctx(key))

    the_law = build(LAWS, first.controller.kind, "law", [sc.controller for sc in scenarios])
    torque = plant.input_kind == "torque"
    if torque_layer is not None and not torque:
        raise InputError(
            f"torque_layer: the {kind} plant takes (omega, v_x) directly and uses no torque "
            "layer; run it on the mujoco plant"
        )
    layer = None
    if torque:
        sections = [sc.torque_layer for sc in scenarios]
        layer = build(TORQUE_LAYERS, first.torque_layer.kind, "torque_layer", sections)
    refs = [sc.reference for sc in scenarios]
    ref_batch = build(REFERENCES, _reference_kind(first.reference), "reference", refs)
    terrains = [p.terrain for p in parts]
    terrain = (
        TerrainBatch(terrains, scene.mu_model) if any(t is not None for t in terrains) else None
    )
    friction = FrictionLimit(
        [p.limit for p in parts], geometry, model if torque else None, scene.mu_model
    )
    unlimited = VelocityLimits(1.0, 1.0, 1.0, 1.0, geometry.c, geometry.r)  # rows never read
    limits = pack_limits([p.limits if p.limits is not None else unlimited for p in parts])
    q0 = np.array([sc.initial.q for sc in scenarios], dtype=float)
    eta0 = np.array(
        [sc.initial.eta if sc.initial.eta is not None else (0.0, 0.0, 0.0) for sc in scenarios],
        dtype=float,
    )
    return BatchParts(
        scenarios=scenarios,
        parts=parts,
        model=model,
        geometry=geometry,
        plant=plant,
        reference=ref_batch,
        law=the_law,
        layer=layer,
        terrain=terrain,
        friction=friction,
        q0=q0,
        eta0=eta0,
        scaled=np.array([p.limits is not None for p in parts]),
        limits=limits,
        rated=friction.rated,
        rates=friction.rates0.copy(),  # the rates in force (follow friction, ``FrictionLimit``)
        dt=dt,
        control_dt=first.rates.control_dt,
        n_steps=n_steps,
        k_ctrl=k_ctrl,
        k_log=k_log,
        n_samples=n_samples,
        bodies=tuple(plant.body_names) if torque else (),
        labels=_labels(first, torque, given),
        gyro_adr=int(model.sensor_adr[gyro]) if (gyro := _gyro_id(model)) >= 0 else -1,
    )
