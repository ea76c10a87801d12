"""Overrides of a loaded scenario (the CLI's options), validated like the file."""

from __future__ import annotations

import dataclasses
from typing import Any, get_type_hints

from ..errors import ScenarioError
from .convert import (
    _COMPONENT_ERRORS,
    _child,
    _convert,
    _kinds,
    _suggest,
    component_error,
    kind_of,
    toml_fields,
)
from .schema import Scenario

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
    top = toml_fields(Scenario)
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
            kinds = _kinds(top[key])
            if kinds is not None:
                if kind_of(kinds, value) is None:
                    names = ", ".join(c.__name__ for c in kinds.values())
                    raise ScenarioError(f"{at}: expected one of {names}")
                changes[key] = value
            else:
                changes[key] = _convert(value, hints[key], at)
        else:
            names = sorted({*top, *_SHORTCUTS})
            raise ScenarioError(f"{at}: unknown keyword{_suggest(key, names)}")
    try:
        return dataclasses.replace(scenario, **changes)
    except _COMPONENT_ERRORS as exc:
        raise component_error(exc, top, where) from None


def _override_error(exc: Exception, at: str) -> ScenarioError:
    """A section's validation message at the override keyword ``at``, its own field name dropped
    (``limits: scaling: ...`` -> ``NAME: override.scaling: ...``)."""
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return ScenarioError(f"{at}: {msg}")
