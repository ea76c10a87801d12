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

import copy
import dataclasses
import difflib
import importlib.util
import math
import re
import sys
import tomllib
import traceback
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

import numpy as np

from controllers._checks import positive
from controllers.backstepping import BacksteppingParams
from controllers.errors import ControllerError
from controllers.friction_estimate import FrictionEstimateParams
from controllers.kanayama import KanayamaParams
from controllers.references import Circle, FigureEight, FixedPoint, Line
from controllers.scaling import a_max_from_friction
from controllers.transverse import TransverseParams
from controllers.wheel_pi import WheelPIParams

from .errors import InputError, ScenarioError
from .friction import Patch, Terrain, WheelFriction, wheel_friction_from_dict
from .paths import models_dir, scenarios_dir
from .plant_base import WHEELS, Geometry

__all__ = [
    "PAPER_MU_RANGE",
    "ControllerSection",
    "FrictionSection",
    "InitialSection",
    "LimitsSection",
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

#: Errors a component's own validation may raise; from_dict wraps them into ScenarioError.
_COMPONENT_ERRORS: tuple[type[Exception], ...] = (ControllerError, InputError, ValueError)


# --------------------------------------------------------------------------------------------
# Locations in messages: "file: dotted.key"
# --------------------------------------------------------------------------------------------


def _child(where: str, key: str | int) -> str:
    """Location of ``key`` inside ``where``.

    "f.toml" -> "f.toml: key"; "f.toml: a" -> "f.toml: a.key"; an int index -> "...[i]".
    """
    if isinstance(key, int):
        return f"{where}[{key}]"
    if ": " in where:
        return f"{where}.{key}"
    return f"{where}: {key}" if where else key


def _suggest(word: str, choices: typing.Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def display_path(path: Path) -> str:
    """``path`` relative to the working directory when it lies below it, else absolute."""
    p = Path(path).resolve()
    try:
        return str(p.relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(p)


# --------------------------------------------------------------------------------------------
# Generic typed conversion
# --------------------------------------------------------------------------------------------


def _type_name(tp: Any) -> str:
    if tp is type(None):
        return "None"
    if isinstance(tp, type):
        return tp.__name__
    return str(tp).replace("typing.", "")


def _toml_kind(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, Mapping):
        return "a table"
    return type(value).__name__


def _convert(value: Any, tp: Any, where: str) -> Any:
    """Convert TOML data ``value`` to type ``tp``; ScenarioError naming ``where`` if it cannot."""
    origin = get_origin(tp)
    if tp is Any:
        return copy.deepcopy(value)
    if origin in (Union, types.UnionType):
        options = [a for a in get_args(tp) if a is not type(None)]
        if value is None and len(options) < len(get_args(tp)):
            return None
        errors = []
        for opt in options:
            try:
                return _convert(value, opt, where)
            except ScenarioError as exc:
                errors.append(str(exc))
        if len(errors) == 1:
            raise ScenarioError(errors[0])
        wanted = " or ".join(_type_name(o) for o in options)
        raise ScenarioError(f"{where}: expected {wanted}, got {_toml_kind(value)} {value!r}")
    if origin is Literal:
        choices = get_args(tp)
        if value not in choices or type(value) is not type(choices[0]):
            names = ", ".join(repr(c) for c in choices)
            hint = _suggest(value, [str(c) for c in choices]) if isinstance(value, str) else ""
            raise ScenarioError(f"{where}: must be one of {names}, got {value!r}{hint}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected a boolean, got {_toml_kind(value)} {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: expected an integer, got {_toml_kind(value)} {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"{where}: expected a number, got {_toml_kind(value)} {value!r}")
        if not math.isfinite(value):
            raise ScenarioError(f"{where}: must be finite, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected a string, got {_toml_kind(value)} {value!r}")
        return value
    if tp is np.ndarray:
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise ScenarioError(
                f"{where}: expected an array of numbers, got {_toml_kind(value)} {value!r}"
            ) from None
        if isinstance(value, bool) or not isinstance(value, list | tuple):
            raise ScenarioError(f"{where}: expected an array, got {_toml_kind(value)} {value!r}")
        if not np.all(np.isfinite(arr)):
            raise ScenarioError(f"{where}: must be finite, got {value!r}")
        return arr
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, list | tuple):
            raise ScenarioError(f"{where}: expected an array, got {_toml_kind(value)} {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], _child(where, i)) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(
                f"{where}: expected an array of {len(args)} elements, got {len(value)}: {value!r}"
            )
        pairs = enumerate(zip(value, args, strict=True))
        return tuple(_convert(v, a, _child(where, i)) for i, (v, a) in pairs)
    if tp is dict or origin in (dict, Mapping) or tp is Mapping:
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{where}: expected a table, got {_toml_kind(value)} {value!r}")
        return copy.deepcopy(dict(value))
    if isinstance(tp, type) and (dataclasses.is_dataclass(tp)):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{where}: expected a table, got {_toml_kind(value)} {value!r}")
        return from_dict(tp, value, where)
    raise ScenarioError(f"{where}: type {_type_name(tp)} cannot be read from TOML")


def _wrap_component_error(exc: Exception, names: list[str], where: str) -> ScenarioError:
    """A component's own validation message, re-anchored at ``where`` plus the field it names."""
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    file = where.split(": ", 1)[0]
    if isinstance(exc, ScenarioError) and file and msg.startswith(file):
        return exc  # already anchored
    # The field the message is about: the earliest whole-word mention of a field name.
    best: tuple[int, str] | None = None
    for name in names:
        m = re.search(rf"(?<!\w){re.escape(name)}(?!\w)", msg)
        if m and (best is None or m.start() < best[0]):
            best = (m.start(), name)
    if best is None:
        return ScenarioError(f"{where}: {msg}")
    start, name = best
    rest = msg[start + len(name) :]
    if rest.startswith(".") and (start == 0 or msg[:start].rstrip().endswith(":")):
        return ScenarioError(f"{_child(where, name)}{rest}")  # "metrics.steady_from: ..."
    if start == 0 or msg[:start].rstrip().endswith((":", ".")):
        # "eps_s must be > 0" / "TransverseParams.eps_s: must be > 0" -> "must be > 0"
        rest = rest.lstrip(" :=")
        return ScenarioError(f"{_child(where, name)}: {rest}")
    return ScenarioError(f"{_child(where, name)}: {msg}")


def _kinds(f: dataclasses.Field) -> dict[str, type] | None:
    return f.metadata.get("kinds")


def from_dict(cls: type, data: Mapping[str, Any], where: str = "") -> Any:
    """Build the frozen dataclass ``cls`` from the TOML table ``data``.

    Args:
        cls: a dataclass type; every field must have a type hint that TOML can express (bool, int,
            float (accepts an int), str, Literal choices, tuple[...] (from an array, length
            checked), nested dataclasses (from a table), ``X | None`` (missing means the default),
            dict (a table kept as is), np.ndarray (an array of numbers)). A field whose metadata has
            ``kinds`` ({kind name: dataclass}) is a tagged union: its table's ``kind`` key picks
            the class and the other keys are that class's fields.
        data: the table.
        where: location for messages, ``"file.toml"`` or ``"file.toml: dotted.key"``.

    Raises:
        ScenarioError: unknown key (with a "did you mean"), missing required key, wrong type, or
            the component's own validation error (ControllerError / InputError) re-anchored at the
            dotted key, e.g. ``x.toml: controller.transverse.eps_s: must be > 0, got -1``.
    """
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"from_dict needs a dataclass type, got {cls!r}")
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{where}: expected a table, got {_toml_kind(data)} {data!r}")
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init and f.metadata.get("toml", True)}
    for key in data:
        if key not in fields:
            where_key = _child(where, key)
            raise ScenarioError(f"{where_key}: unknown key{_suggest(str(key), fields)}")
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        sub = _child(where, name)
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ScenarioError(f"{sub}: missing required key")
            continue
        value = data[name]
        kinds = _kinds(f)
        if kinds is not None:
            kwargs[name] = _from_tagged(kinds, value, sub)
        else:
            kwargs[name] = _convert(value, hints[name], sub)
    try:
        return cls(**kwargs)
    except _COMPONENT_ERRORS as exc:
        raise _wrap_component_error(exc, list(fields), where) from None


def _from_tagged(kinds: Mapping[str, type], value: Any, where: str) -> Any:
    if not isinstance(value, Mapping):
        raise ScenarioError(f"{where}: expected a table, got {_toml_kind(value)} {value!r}")
    if "kind" not in value:
        names = ", ".join(repr(k) for k in kinds)
        raise ScenarioError(f"{_child(where, 'kind')}: missing required key (one of {names})")
    kind = value["kind"]
    if kind not in kinds:
        names = ", ".join(repr(k) for k in kinds)
        hint = _suggest(kind, kinds) if isinstance(kind, str) else ""
        raise ScenarioError(f"{_child(where, 'kind')}: must be one of {names}, got {kind!r}{hint}")
    rest = {k: v for k, v in value.items() if k != "kind"}
    return from_dict(kinds[kind], rest, where)


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_dict(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, np.generic):
        return value.item()
    return value


def to_dict(obj: Any) -> dict[str, Any]:
    """The TOML-able data of the dataclass ``obj`` (the inverse of ``from_dict``).

    Fields whose value is None are left out (TOML has no null; missing means the default), as are
    fields marked ``metadata={"toml": False}``. A tagged-union field gets its ``kind`` key back.
    """
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        if not f.init or not f.metadata.get("toml", True):
            continue
        value = getattr(obj, f.name)
        if value is None:
            continue
        kinds = _kinds(f)
        if kinds is not None:
            kind = next((k for k, c in kinds.items() if type(value) is c), None)
            if kind is None:
                raise TypeError(f"{f.name}: {type(value).__name__} is none of {list(kinds)}")
            out[f.name] = {"kind": kind, **to_dict(value)}
        else:
            out[f.name] = _plain(value)
    return out


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return repr(v) if math.isfinite(v) else ("-inf" if v < 0 else "inf")
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_value(k)


def _toml_table(d: Mapping[str, Any], prefix: str, lines: list[str]) -> None:
    scalars = {k: v for k, v in d.items() if not _is_table(v) and not _is_table_array(v)}
    tables = {k: v for k, v in d.items() if _is_table(v)}
    arrays = {k: v for k, v in d.items() if _is_table_array(v)}
    if prefix and (scalars or not (tables or arrays)):
        lines.append(f"\n[{prefix}]")
    for k, v in scalars.items():
        lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in tables.items():
        _toml_table(v, f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k), lines)
    for k, v in arrays.items():
        name = f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k)
        for item in v:
            lines.append(f"\n[[{name}]]")
            for ik, iv in item.items():
                lines.append(f"{_toml_key(ik)} = {_toml_value(iv)}")


def _is_table(v: Any) -> bool:
    return isinstance(v, Mapping)


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and len(v) > 0 and all(isinstance(x, Mapping) for x in v)


def to_toml(obj: Any) -> str:
    """``to_dict(obj)`` written as TOML text (``tomllib.loads`` reads it back)."""
    lines: list[str] = []
    _toml_table(to_dict(obj), "", lines)
    return "\n".join(lines).lstrip("\n") + "\n"


# --------------------------------------------------------------------------------------------
# Components
# --------------------------------------------------------------------------------------------


def _positive_fields(obj: Any, *names: str) -> None:
    """Each named field of ``obj`` that is set (not None) is > 0 (the controllers' one check)."""
    for name in names:
        v = getattr(obj, name)
        if v is not None:
            positive(name, v, InputError)


#: [reference] kind -> class (its fields are the table's other keys).
REFERENCE_KINDS: dict[str, type] = {
    "figure-eight": FigureEight,
    "circle": Circle,
    "line": Line,
    "point": FixedPoint,
}


# --------------------------------------------------------------------------------------------
# The scenario's sections
# --------------------------------------------------------------------------------------------


def _finite3(v: tuple[float, ...] | None, name: str) -> None:
    if v is not None and not all(math.isfinite(x) for x in v):
        raise InputError(f"{name}: must be finite, got {v}")


@dataclass(frozen=True)
class InitialSection:
    """``[initial]``: the robot's state at t = 0.

    Attributes:
        q: pose (theta [rad], X [m], Y [m]), world frame.
        eta: body velocity (omega [rad/s], v_x [m/s], v_y [m/s]), body frame; None = at rest.
    """

    q: tuple[float, float, float] = (0.0, 1.0, -1.0)
    eta: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        _finite3(self.q, "q")
        _finite3(self.eta, "eta")


@dataclass(frozen=True)
class PlantSection:
    """``[plant]``: which plant and which scene.

    Attributes:
        kind: "mujoco" (contact physics), "ideal" (the paper's model (1), (12)) or "unicycle".
        scene: MJCF scene, relative to the scenario file's folder or to the models dir (absolute
            allowed). The paper's plants read the robot's geometry from it too.
    """

    kind: Literal["mujoco", "ideal", "unicycle"] = "mujoco"
    scene: str = "mms/scene.xml"


@dataclass(frozen=True)
class ControllerSection:
    """``[controller]``: the kinematic law; the sub-table of the chosen kind is used.

    Attributes:
        kind: "transverse" (the paper's Proposition 2) or "kanayama" (the baseline).
        transverse: ``controllers.transverse.TransverseParams``.
        kanayama: ``controllers.kanayama.KanayamaParams``.
    """

    kind: Literal["transverse", "kanayama"] = "transverse"
    transverse: TransverseParams = field(default_factory=TransverseParams)
    kanayama: KanayamaParams = field(default_factory=KanayamaParams)

    @property
    def params(self) -> Any:
        """The parameters of the chosen kind."""
        return getattr(self, self.kind)


@dataclass(frozen=True)
class TorqueLayerSection:
    """``[torque_layer]``: (omega, v_x) commands -> wheel torques (MuJoCo plant only).

    Attributes:
        kind: "backstepping" (Sec. III.E on the measured body velocities) or "wheel-pi" (a PI per
            wheel on the speeds (v_x +- c omega) / r).
        backstepping: ``controllers.backstepping.BacksteppingParams``.
        wheel_pi: ``controllers.wheel_pi.WheelPIParams``.
    """

    kind: Literal["backstepping", "wheel-pi"] = "backstepping"
    backstepping: BacksteppingParams = field(default_factory=BacksteppingParams)
    wheel_pi: WheelPIParams = field(default_factory=WheelPIParams)

    @property
    def params(self) -> Any:
        """The parameters of the chosen kind."""
        return getattr(self, self.kind.replace("-", "_"))


@dataclass(frozen=True)
class LimitsSection:
    """``[limits]``: velocity limitation by scaling of signals and time (Sec. III.D).

    Attributes:
        scaling: scale the commands (and the closed loop's time) into the limits; False passes
            the law's commands through unscaled.
        v_max: forward-speed limit [m/s], body x; None = r * wheel_speed_max (from the model).
        omega_max: yaw-rate limit [rad/s]; None = r * wheel_speed_max / c (from the model).
        wheel_speed_max: wheel spin limit [rad/s]; None = (1 - motor_headroom) times the
            model's motor no-load speed.
        motor_headroom: fraction of the stall torque a DC motor keeps at the default wheel-speed
            limit [-], in [0, 1): its torque falls linearly to zero at the no-load speed, so a
            wheel at the no-load speed cannot accelerate, brake less hard, or turn the robot.
        a_max: limit on |v_x omega| [m/s^2], fixed; None = as a_max_from says, and with
            "fixed" on the MuJoCo plant safety times the model's measured ICR boundary at
            mu = 0.4 (``ssmr_mj.model.measured_vx_omega_limit``: the table
            models/mms/icr_boundary.csv, see models/mms/README.md); on the paper's plants (or a
            scene whose robot has no table), safety * (g/2) sum(gamma_i mu_i), the corrected (13)
            at the lowest mu_i of the friction schedules.
        safety: factor in (0, 1] on the friction bound when a_max is None [-].
        accel_max: limit on the rate of the scaled forward-speed command [m/s^2]; with
            alpha_max, the scaling also slows the clock so that the command ramps instead of
            stepping (``controllers.scaling.rate_limited_factor``). None = no rate limit.
        alpha_max: limit on the rate of the scaled yaw-rate command [rad/s^2]; given together
            with accel_max.
        a_max_from: how the limits are chosen (``ssmr_mj.limits``): "estimate" (at every
            control tick a_max = safety times the ICR boundary at the online friction estimate,
            and v_max, accel_max, alpha_max times min(1, mu_hat / 0.4); the default on the MuJoCo
            plant when the robot has a table and a_max is not given), "oracle" (the same with the
            wheels' true mu, for comparison only) or "fixed" (one a_max, as above; the default on
            the paper's plants); None = the plant's default.
        friction_estimate: settings of the estimate,
            ``controllers.friction_estimate.FrictionEstimateParams``.
    """

    scaling: bool = True
    v_max: float | None = None
    omega_max: float | None = None
    wheel_speed_max: float | None = None
    motor_headroom: float = 0.4
    a_max: float | None = None
    safety: float = 0.8
    accel_max: float | None = None
    alpha_max: float | None = None
    a_max_from: Literal["estimate", "oracle", "fixed"] | None = None
    friction_estimate: FrictionEstimateParams = field(default_factory=FrictionEstimateParams)

    def __post_init__(self) -> None:
        _positive_fields(
            self,
            "v_max",
            "omega_max",
            "wheel_speed_max",
            "a_max",
            "safety",
            "accel_max",
            "alpha_max",
        )
        if not (0.0 <= self.motor_headroom < 1.0):
            raise InputError(f"motor_headroom: must be in [0, 1), got {self.motor_headroom}")
        if (self.accel_max is None) != (self.alpha_max is None):
            raise InputError("accel_max, alpha_max: give both or neither")
        if self.safety > 1.0:
            raise InputError(f"safety: must be in (0, 1], got {self.safety}")
        modes = ("estimate", "oracle", "fixed")
        if self.a_max_from is not None and self.a_max_from not in modes:
            names = ", ".join(repr(m) for m in modes)
            raise InputError(f"a_max_from: must be one of {names}, got {self.a_max_from!r}")
        if self.a_max is not None and self.a_max_from in ("estimate", "oracle"):
            raise InputError(
                f"a_max_from: {self.a_max_from!r} makes a_max follow friction, but a_max = "
                f"{self.a_max} fixes it: give one of them"
            )

    def resolved(
        self, geometry: Geometry, mu_low: float | np.ndarray, a_max: float | None = None
    ) -> dict[str, float]:
        """The limits with every None filled in from the model and the friction bound.

        Args:
            geometry: the robot read from the compiled model.
            mu_low: the lowest friction coefficient each wheel will see (scalar or 4 values in
                the order fl, rl, rr, fr) [-].
            a_max: the plant's default |v_x omega| bound [m/s^2] when the section gives none
                (the MuJoCo plant's measured ICR boundary times ``safety``); None = the
                friction bound (13).

        Returns:
            {"v_max" [m/s], "omega_max" [rad/s], "wheel_speed_max" [rad/s], "a_max" [m/s^2]}.
        """
        mu = np.broadcast_to(np.asarray(mu_low, dtype=float), (4,))
        if not np.all(np.isfinite(mu)) or np.any(mu <= 0):
            raise InputError(f"limits: mu_low must be finite and > 0, got {mu_low}")
        w = (
            self.wheel_speed_max
            if self.wheel_speed_max is not None
            else (1.0 - self.motor_headroom) * geometry.wheel_speed_max
        )
        v = self.v_max if self.v_max is not None else geometry.r * w
        om = self.omega_max if self.omega_max is not None else geometry.r * w / geometry.c
        if self.a_max is not None:
            a = self.a_max
        elif a_max is not None:
            a = a_max
        else:
            a = a_max_from_friction(mu.tolist(), geometry.g, geometry.a, geometry.b, self.safety)
        return {"v_max": float(v), "omega_max": float(om), "wheel_speed_max": float(w), "a_max": a}


@dataclass(frozen=True)
class FrictionSection:
    """``[friction]``: per-wheel friction schedules mu_i(t) in ``ssmr_mj.friction``'s dict schema.

    A ``kind = "random"`` schedule without ``seed`` takes the scenario's ``seed`` (so ``--seed``
    re-draws it); with an explicit ``seed`` it is fixed.

    Attributes:
        all: schedule of every wheel not named below; None = keep the MJCF's friction.
        fl, rl, rr, fr: schedule of one wheel (paper's wheels 1..4); overrides ``all``. Without
            ``all``, either none or all four must be given.
        independent: a random ``all`` schedule is drawn independently per wheel (else one signal
            shared by the four wheels).
    """

    all: dict[str, Any] | None = None
    fl: dict[str, Any] | None = None
    rl: dict[str, Any] | None = None
    rr: dict[str, Any] | None = None
    fr: dict[str, Any] | None = None
    independent: bool = True

    __hash__ = None  # type: ignore[assignment]  # holds dicts

    @property
    def given(self) -> bool:
        """Whether any schedule is given (else the MJCF's friction holds)."""
        return any(getattr(self, k) is not None for k in ("all", *WHEELS))

    def table(self, seed: int) -> dict[str, Any] | None:
        """The table for ``ssmr_mj.friction.wheel_friction_from_dict``; None if none is given.

        Args:
            seed: the scenario's seed, given to random schedules that have no ``seed`` of their own.
        """
        if not self.given:
            return None
        out: dict[str, Any] = {}
        for key in ("all", *WHEELS):
            d = getattr(self, key)
            if d is not None:
                d = copy.deepcopy(d)
                if isinstance(d, dict) and d.get("kind") == "random" and "seed" not in d:
                    d["seed"] = seed
                out[key] = d
        out["independent"] = self.independent
        return out


@dataclass(frozen=True)
class RatesSection:
    """``[rates]``.

    Attributes:
        control_dt: period of the kinematic law (zero-order hold between ticks) [s]; the torque
            layer runs every physics step.
        log_dt: period of the logged samples [s].
    """

    control_dt: float = 0.01
    log_dt: float = 0.01

    def __post_init__(self) -> None:
        _positive_fields(self, "control_dt", "log_dt")


@dataclass(frozen=True)
class MetricsSection:
    """``[metrics]``.

    Attributes:
        steady_from: start of the steady-state window [s]; None = the last third of the run.
    """

    steady_from: float | None = None

    def __post_init__(self) -> None:
        if self.steady_from is not None and self.steady_from < 0:
            raise InputError(f"steady_from: must be >= 0, got {self.steady_from}")


@dataclass(frozen=True)
class RecordingSection:
    """``[recording]``.

    Attributes:
        enabled: write ``recording.rrd``.
        rate_3d: rate of the 3D body poses in the recording [Hz].
    """

    enabled: bool = True
    rate_3d: float = 30.0

    def __post_init__(self) -> None:
        _positive_fields(self, "rate_3d")


@dataclass(frozen=True)
class Scenario:
    """One run's description (the top level of a scenario file).

    Attributes:
        name: short name (defaults to the file's stem with '_' -> '-').
        description: one line for listings.
        duration: simulated time [s].
        seed: seed of every random schedule [-], int >= 0.
        reference: the reference trajectory; table with ``kind`` = "figure-eight" | "circle" |
            "line" | "point" and that class's parameters.
        initial, plant, controller, torque_layer, limits, friction, rates, metrics, recording:
            the sections (see their classes).
        terrain: ``[[terrain]]`` patches of the floor with their own mu
            (``ssmr_mj.friction.Patch``).
        source: the file this was loaded from (not part of the TOML).
    """

    name: str
    description: str = ""
    duration: float = 60.0
    seed: int = 0
    reference: Any = field(
        default_factory=lambda: REFERENCE_KINDS["figure-eight"](),
        metadata={"kinds": REFERENCE_KINDS},
    )
    initial: InitialSection = field(default_factory=InitialSection)
    plant: PlantSection = field(default_factory=PlantSection)
    controller: ControllerSection = field(default_factory=ControllerSection)
    torque_layer: TorqueLayerSection = field(default_factory=TorqueLayerSection)
    limits: LimitsSection = field(default_factory=LimitsSection)
    friction: FrictionSection = field(default_factory=FrictionSection)
    terrain: tuple[Patch, ...] = ()
    rates: RatesSection = field(default_factory=RatesSection)
    metrics: MetricsSection = field(default_factory=MetricsSection)
    recording: RecordingSection = field(default_factory=RecordingSection)
    source: Path | None = field(default=None, compare=False, metadata={"toml": False})

    def __post_init__(self) -> None:
        if not self.name.strip():
            raise InputError("name: must not be empty")
        _positive_fields(self, "duration")
        if self.seed < 0:
            raise InputError(f"seed: must be >= 0, got {self.seed}")
        if self.metrics.steady_from is not None and self.metrics.steady_from >= self.duration:
            raise InputError(
                f"metrics.steady_from: must be < duration = {self.duration}, "
                f"got {self.metrics.steady_from}"
            )

    @property
    def steady_from_s(self) -> float:
        """Start of the steady-state window [s]: metrics.steady_from or 2/3 of the duration."""
        sf = self.metrics.steady_from
        return float(sf) if sf is not None else 2.0 * self.duration / 3.0

    def __hash__(self) -> int:  # friction holds dicts
        return hash(to_toml(self))

    def terrain_model(self, mu_model: float | None = None) -> Terrain | None:
        """The friction of the run: the wheels' schedules plus the ``[[terrain]]`` patches.

        Args:
            mu_model: the MJCF's wheel friction [-], used off the patches when ``[friction]``
                gives no schedule.

        Returns:
            ``ssmr_mj.friction.Terrain``, or None when neither schedules nor patches are given
            (the MJCF's friction holds).

        Raises:
            ScenarioError: a bad schedule, or patches without a schedule and without mu_model.
        """
        where = display_path(self.source) if self.source is not None else self.name
        table = self.friction.table(self.seed)
        if table is None:
            if not self.terrain:
                return None
            if mu_model is None:
                raise ScenarioError(
                    f"{where}: terrain: patches need a [friction] schedule or the model's mu"
                )
            base = WheelFriction.constant(mu_model)
        else:
            base = wheel_friction_from_dict(table, f"{where}: friction")
        return Terrain(base, tuple(self.terrain))


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------


_DEFINES_SCENARIO = re.compile(r"^def scenario\(", re.MULTILINE)


def _is_scenario_script(path: Path) -> bool:
    """A ``.py`` file is a scenario when it defines ``scenario()`` at top level (read, not run)."""
    try:
        return bool(_DEFINES_SCENARIO.search(path.read_text(encoding="utf-8")))
    except (OSError, UnicodeDecodeError):
        return False


def builtin_names() -> list[str]:
    """Names of the built-in scenarios in scenarios_dir() ('_' of the file name written as '-').

    Every ``.toml`` file, and every ``.py`` file that defines ``scenario()`` (other scripts in the
    folder, such as measurement scripts, are not scenarios).
    """
    d = scenarios_dir()
    names = {p.stem.replace("_", "-") for p in d.glob("*.toml")}
    names |= {p.stem.replace("_", "-") for p in d.glob("*.py") if _is_scenario_script(p)}
    return sorted(names)


def _not_a_directory(p: Path) -> None:
    if p.is_dir():
        raise ScenarioError(
            f"{p}: is a directory, not a scenario file (give a .toml or .py file in it, "
            "or a built-in name: ssmr-mj list)"
        )


def _resolve(path_or_name: str | Path) -> Path:
    p = Path(path_or_name)
    if p.suffix in (".toml", ".py") or len(p.parts) > 1:
        _not_a_directory(p)
        if not p.is_file():
            raise ScenarioError(f"{p}: no such scenario file")
        return p
    stem = str(path_or_name).replace("-", "_")
    for ext in (".toml", ".py"):  # a built-in name wins over a folder of that name
        cand = scenarios_dir() / f"{stem}{ext}"
        if cand.is_file():
            return cand
    if p.is_file():
        return p
    _not_a_directory(p)
    names = builtin_names()
    hint = _suggest(str(path_or_name), names)
    raise ScenarioError(
        f"{path_or_name}: no such scenario file or built-in name{hint}; "
        f"built-ins: {', '.join(names)}"
    )


_TOML_POS = re.compile(r"\(at line (\d+), column (\d+)\)")


def _check_friction(sc: Scenario, where: str) -> None:
    table = sc.friction.table(sc.seed)
    if table is not None:
        wheel_friction_from_dict(table, f"{where}: friction")


def resolve_scene(scenario: Scenario) -> Path:
    """The scene file of ``scenario``: absolute, next to the scenario file, or in models_dir()."""
    scene = Path(scenario.plant.scene)
    if scene.is_absolute():
        cands = [scene]
    else:
        cands = []
        if scenario.source is not None:
            cands.append(Path(scenario.source).parent / scene)
        cands.append(models_dir() / scene)
    for c in cands:
        if c.is_file():
            return c
    where = display_path(scenario.source) if scenario.source is not None else scenario.name
    tried = ", ".join(display_path(c) for c in cands)
    raise ScenarioError(
        f"{where}: plant.scene: no such file {scenario.plant.scene!r} (tried {tried})"
    )


def _validate(sc: Scenario, where: str) -> Scenario:
    _check_friction(sc, where)
    resolve_scene(sc)
    return sc


def _load_toml(path: Path) -> Scenario:
    where = display_path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{where}: not UTF-8 text: {exc.reason}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = _TOML_POS.search(msg)
        if m:
            bare = _TOML_POS.sub("", msg).strip()
            pos = f"{where}:{m.group(1)}:{m.group(2)}"
            raise ScenarioError(f"{pos}: malformed TOML: {bare}") from None
        raise ScenarioError(f"{where}: malformed TOML: {msg}") from None
    if not data:
        raise ScenarioError(
            f"{where}: holds no settings (empty, or only comments); start from a built-in: "
            f"ssmr-mj show figure-eight > {where}"
        )
    data.setdefault("name", path.stem.replace("_", "-"))
    sc = from_dict(Scenario, data, where)
    sc = dataclasses.replace(sc, source=path)
    return _validate(sc, where)


def _script_failure(exc: BaseException, path: Path, where: str) -> str:
    """One line for an exception raised by a scenario script: ``file:line: Type: message``.

    The line is the script's own innermost line in the traceback (for a SyntaxError, the line
    the parser names). A validation error of the package's components (a bad value given to a
    Scenario, a gain class) already names its key, and keeps that message without the type.
    """
    line: int | None = None
    target = path.resolve()
    if isinstance(exc, SyntaxError) and exc.filename and Path(exc.filename).resolve() == target:
        line = exc.lineno
        text = exc.msg
    else:
        for frame in traceback.extract_tb(exc.__traceback__):
            if Path(frame.filename).resolve() == target:
                line = frame.lineno
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    loc = f"{where}:{line}" if line is not None else where
    if isinstance(exc, InputError | ControllerError):
        names = [f.name for f in dataclasses.fields(Scenario)]
        return str(_wrap_component_error(exc, names, loc))
    return f"{loc}: {type(exc).__name__}: {text}" if text else f"{loc}: {type(exc).__name__}"


def _load_py(path: Path) -> Scenario:
    where = display_path(path)
    mod_name = f"_ssmr_scenario_{abs(hash(str(path.resolve())))}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise ScenarioError(f"{where}: cannot load as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module  # dataclasses defined in the script look their module up
    try:
        spec.loader.exec_module(module)
        fn = getattr(module, "scenario", None)
        if not callable(fn):
            raise ScenarioError(f"{where}: defines no function scenario() -> Scenario")
        sc = fn()
    except ScenarioError:
        raise
    except Exception as exc:
        raise ScenarioError(_script_failure(exc, path, where)) from None
    finally:
        sys.modules.pop(mod_name, None)
    if not isinstance(sc, Scenario):
        raise ScenarioError(f"{where}: scenario() returned {type(sc).__name__}, not a Scenario")
    sc = dataclasses.replace(sc, source=path)
    return _validate(sc, where)


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Load a scenario from a built-in name (``"figure-eight"``), a ``.toml`` or a ``.py`` path.

    A built-in name maps to ``scenarios_dir() / name.replace('-', '_')`` with ``.toml`` (or
    ``.py``). A ``.py`` file must define ``scenario() -> Scenario``.

    Raises:
        ScenarioError: missing file, unknown name, malformed TOML (``file:line:col: ...``), an
            unknown key, a wrong type or an out-of-range value (``file: dotted.key: ...``).
    """
    path = _resolve(path_or_name)
    if path.suffix == ".py":
        return _load_py(path)
    return _load_toml(path)


#: The paper's range of the friction coefficients (Sec. IV assumes 0.4 < mu_i < 1) [-]. A mu
#: outside it is physically allowed and accepted with a warning (``mu_warnings``); its ends (the
#: split-mu and patch scenarios sit on them) count as inside.
PAPER_MU_RANGE = (0.4, 1.0)


def mu_warnings(scenario: Scenario) -> list[str]:
    """One line per friction schedule or terrain patch whose mu leaves ``PAPER_MU_RANGE``.

    Computed from the schedules' bounds (over all times) and the patches' mu before a run, so
    nothing is simulated. The MJCF's own friction (no ``[friction]`` schedule) is not checked.

    Returns:
        Lines like ``FILE: friction.all: mu in [0.2, 0.9] on wheels fl, rl, rr, fr is outside the
        paper's range [0.4, 1] (accepted)``; empty when every mu is inside.
    """
    where = display_path(scenario.source) if scenario.source is not None else scenario.name
    lo_ok, hi_ok = PAPER_MU_RANGE
    out: list[str] = []
    table = scenario.friction.table(scenario.seed)
    if table is not None:
        wheels = wheel_friction_from_dict(table, f"{where}: friction")
        by_key: dict[str, list[int]] = {}
        for i, w in enumerate(WHEELS):
            by_key.setdefault(w if w in table else "all", []).append(i)
        for key, idx in by_key.items():
            bounds = [wheels.schedules[i].bounds for i in idx]
            lo, hi = min(b[0] for b in bounds), max(b[1] for b in bounds)
            if lo < lo_ok or hi > hi_ok:
                names = ", ".join(WHEELS[i] for i in idx)
                out.append(
                    f"{where}: friction.{key}: mu in [{lo:.3g}, {hi:.3g}] on wheel"
                    f"{'s' if len(idx) > 1 else ''} {names} is outside the paper's range "
                    f"[{lo_ok:g}, {hi_ok:g}] (accepted)"
                )
    for k, patch in enumerate(scenario.terrain):
        if not lo_ok <= patch.mu <= hi_ok:
            out.append(
                f"{where}: terrain[{k}]: mu = {patch.mu:.3g} under any wheel on the patch is "
                f"outside the paper's range [{lo_ok:g}, {hi_ok:g}] (accepted)"
            )
    return out


#: Shortcuts of with_overrides for the CLI: keyword -> (section, field).
_SHORTCUTS: dict[str, tuple[str, str]] = {
    "plant": ("plant", "kind"),
    "scaling": ("limits", "scaling"),
    "record": ("recording", "enabled"),
}


def with_overrides(scenario: Scenario, **overrides: Any) -> Scenario:
    """``scenario`` with some values replaced (dataclasses.replace), validated like the file.

    Keywords: any top-level field (``duration=30.0``, ``seed=3``, ``name=...``) and the shortcuts
    ``plant="ideal"`` (plant.kind), ``scaling=False`` (limits.scaling), ``record=False``
    (recording.enabled). A value of None means "not given" and is skipped (CLI options left out).

    Raises:
        ScenarioError: unknown keyword (with a suggestion) or a value of the wrong type / range,
            as ``NAME: override.KEYWORD: ...`` (e.g. ``figure-eight: override.duration: must be >
            0, got -1.0``).
    """
    where = f"{scenario.name}: override"
    hints = get_type_hints(Scenario)
    top = {f.name for f in dataclasses.fields(Scenario) if f.metadata.get("toml", True)}
    changes: dict[str, Any] = {}
    for key, value in overrides.items():
        if value is None:
            continue
        at = _child(where, key)
        if key in _SHORTCUTS:
            sec, name = _SHORTCUTS[key]
            base = changes.get(sec, getattr(scenario, sec))
            tp = get_type_hints(type(base))[name]
            converted = _convert(value, tp, at)
            try:
                changes[sec] = dataclasses.replace(base, **{name: converted})
            except _COMPONENT_ERRORS as exc:
                raise _override_error(exc, at) from None
        elif key in top:
            f = next(f for f in dataclasses.fields(Scenario) if f.name == key)
            kinds = _kinds(f)
            if kinds is not None:
                if not any(type(value) is c for c in kinds.values()):
                    names = ", ".join(c.__name__ for c in kinds.values())
                    raise ScenarioError(f"{at}: expected one of {names}")
                changes[key] = value
            else:
                changes[key] = _convert(value, hints[key], at)
        else:
            names = sorted(top | set(_SHORTCUTS))
            raise ScenarioError(f"{at}: unknown keyword{_suggest(key, names)}")
    try:
        return dataclasses.replace(scenario, **changes)
    except _COMPONENT_ERRORS as exc:
        raise _wrap_component_error(exc, list(top), where) from None


def _override_error(exc: Exception, at: str) -> ScenarioError:
    """A section's validation message at the override keyword ``at``, its own field name dropped
    (``limits: scaling: ...`` -> ``NAME: override.scaling: ...``)."""
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return ScenarioError(f"{at}: {msg}")
