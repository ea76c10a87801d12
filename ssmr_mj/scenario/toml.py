"""The TOML writer of scenarios: ``to_toml(obj)`` is ``to_dict(obj)`` as TOML text."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

from .convert import to_dict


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
