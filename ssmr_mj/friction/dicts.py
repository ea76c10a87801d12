"""The dict (TOML table) readers of schedules, wheel friction, patches and terrain."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

from ..errors import InputError, ScenarioError
from ..plant_base import WHEELS
from .schedules import Constant, Schedule, Sinusoid, SmoothRandom, Steps
from .terrain import Patch, Terrain, WheelFriction

# --------------------------------------------------------------------------------------------
# dicts (TOML tables)

_KINDS: dict[str, tuple[type, tuple[str, ...], tuple[str, ...]]] = {
    # kind: (class, required keys, optional keys)
    "constant": (Constant, ("mu",), ()),
    "steps": (Steps, ("times", "values"), ()),
    "sinusoid": (Sinusoid, ("mean", "amplitude", "period"), ("phase",)),
    "random": (SmoothRandom, ("lo", "hi", "correlation_time", "seed"), ("stream", "modes")),
}
_INT_KEYS = ("seed", "stream", "modes")
_LIST_KEYS = ("times", "values")


def _table(d: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(d, Mapping):
        raise ScenarioError(f"{where}: must be a table, got {type(d).__name__}")
    return d


def _check_keys(d: Mapping[str, Any], where: str, allowed: Sequence[str], required: Sequence[str]):
    for k in d:
        if k not in allowed:
            raise ScenarioError(f"{where}: unknown key {k!r} (allowed: {', '.join(allowed)})")
    for k in required:
        if k not in d:
            raise ScenarioError(f"{where}: missing key {k!r}")


def _typed(where: str, key: str, v: Any) -> Any:
    if key in _INT_KEYS:
        if isinstance(v, bool) or not isinstance(v, int):
            raise ScenarioError(f"{where}.{key}: must be an integer, got {type(v).__name__}")
    elif key in _LIST_KEYS:
        if not isinstance(v, list | tuple) or any(
            isinstance(x, bool) or not isinstance(x, int | float) for x in v
        ):
            raise ScenarioError(f"{where}.{key}: must be a list of numbers")
        v = tuple(float(x) for x in v)
    elif isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(f"{where}.{key}: must be a number, got {type(v).__name__}")
    return v


def schedule_from_dict(d: Mapping[str, Any], where: str = "friction") -> Schedule:
    """A schedule from a table such as ``{kind = "constant", mu = 0.7}`` (schema: module doc).

    Raises:
        ScenarioError: ``f"{where}: ..."`` naming the key for an unknown kind or key, a missing
            key, a wrong type or a bad value.
    """
    d = _table(d, where)
    kind = d.get("kind")
    if kind is None:
        raise ScenarioError(f"{where}: missing key 'kind' (one of {', '.join(_KINDS)})")
    if kind not in _KINDS:
        raise ScenarioError(f"{where}.kind: unknown kind {kind!r} (one of {', '.join(_KINDS)})")
    cls, required, optional = _KINDS[kind]
    _check_keys(d, where, ("kind", *required, *optional), required)
    kwargs = {k: _typed(where, k, v) for k, v in d.items() if k != "kind"}
    try:
        return cls(**kwargs)
    except InputError as e:
        raise ScenarioError(f"{where}: {e}") from None


def wheel_friction_from_dict(d: Mapping[str, Any], where: str = "friction") -> WheelFriction:
    """Wheel schedules from ``{all = {...}, fl = {...}, ..., independent = true}``.

    ``all`` applies to every wheel not named; per-wheel keys fl, rl, rr, fr override it. Without
    ``all`` all four wheels must be given. ``independent`` as in ``WheelFriction.uniform``.
    """
    d = _table(d, where)
    _check_keys(d, where, ("all", *WHEELS, "independent"), ())
    return _wheels(d, where)


def _wheels(d: Mapping[str, Any], where: str) -> WheelFriction:
    indep = d.get("independent", True)
    if not isinstance(indep, bool):
        raise ScenarioError(f"{where}.independent: must be true or false")
    if "all" in d:
        base = WheelFriction.uniform(schedule_from_dict(d["all"], f"{where}.all"), indep)
        scheds = list(base.schedules)
    else:
        missing = [w for w in WHEELS if w not in d]
        if missing:
            raise ScenarioError(f"{where}: missing key 'all' or wheel(s) {', '.join(missing)}")
        scheds = [None] * 4
    for i, w in enumerate(WHEELS):
        if w in d:
            s = schedule_from_dict(d[w], f"{where}.{w}")
            if isinstance(s, SmoothRandom) and indep and "stream" not in d[w]:
                s = replace(s, stream=i)
            scheds[i] = s
    return WheelFriction(tuple(scheds))  # type: ignore[arg-type]


def patch_from_dict(d: Mapping[str, Any], where: str = "patch") -> Patch:
    """A patch from ``{x_min, x_max, y_min, y_max, mu}`` (world frame [m], mu [-])."""
    d = _table(d, where)
    keys = ("x_min", "x_max", "y_min", "y_max", "mu")
    _check_keys(d, where, keys, keys)
    try:
        return Patch(**{k: _typed(where, k, d[k]) for k in keys})
    except InputError as e:
        raise ScenarioError(f"{where}: {e}") from None


def terrain_from_dict(d: Mapping[str, Any], where: str = "friction") -> Terrain:
    """A terrain from a wheel-friction table plus an optional ``patches`` list of patch tables."""
    d = _table(d, where)
    _check_keys(d, where, ("all", *WHEELS, "independent", "patches"), ())
    pl = d.get("patches", [])
    if not isinstance(pl, list | tuple):
        raise ScenarioError(f"{where}.patches: must be a list of tables")
    patches = tuple(patch_from_dict(p, f"{where}.patches[{k}]") for k, p in enumerate(pl))
    return Terrain(_wheels(d, where), patches)
