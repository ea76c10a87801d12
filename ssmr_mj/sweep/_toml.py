"""A small TOML writer for the sweep's own files (the resolved ``sweep.toml``) and for values.

Scenario files are written by ``ssmr_mj.scenario.to_toml``; this writes plain data: top-level
scalars, then one ``[table]`` per top-level table with quoted dotted keys and inline values.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from typing import Any

__all__ = ["dumps", "inline"]

_BARE = re.compile(r"[A-Za-z0-9_-]+")


def _key(k: str) -> str:
    return k if _BARE.fullmatch(k) else json.dumps(k)


def inline(v: Any) -> str:
    """``v`` as an inline TOML value: ``{ kind = "constant", mu = 0.4 }``, ``[1.0, 2.0]``."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return repr(v) if math.isfinite(v) else ("-inf" if v < 0 else "inf")
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(inline(x) for x in v) + "]"
    if isinstance(v, Mapping):
        if not v:
            return "{}"
        return "{ " + ", ".join(f"{_key(str(k))} = {inline(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(data: Mapping[str, Any], header: str = "") -> str:
    """TOML text of ``data``: scalars and arrays first, then each table as ``[name]``."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    tables = {k: v for k, v in data.items() if isinstance(v, Mapping)}
    for k, v in data.items():
        if k not in tables:
            lines.append(f"{_key(k)} = {inline(v)}")
    for name, table in tables.items():
        lines.append("")
        lines.append(f"[{_key(name)}]")
        for k, v in table.items():
            lines.append(f"{_key(str(k))} = {inline(v)}")
    return "\n".join(lines) + "\n"
