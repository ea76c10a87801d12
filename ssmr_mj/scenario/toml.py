"""The project's one TOML reader and writer: scenario files, sweep files, values in messages.

Reading is ``tomllib``'s with the project's messages (``read_toml``: ``file:line:col: malformed
TOML: ...``). Writing is done here by hand rather than by ``tomli-w``: the layout of the text is a
contract (``ssmr-mj show``, the scenarios a sweep exports, and the sweep's run ids, which hash that
text), and ``tomli-w`` writes arrays one element per line and ``[[terrain]]`` as an inline array.

- ``inline(v)``: one value as inline TOML (``{ kind = "constant", mu = 0.4 }``, ``[1.0, 2.0]``);
  strings are JSON strings, which are valid TOML basic strings with every control character
  escaped;
- ``to_toml(obj)``: a scenario (any dataclass of the schema), ``to_dict(obj)`` as TOML text:
  scalars, then ``[tables]`` (nested as ``[a.b]``), then ``[[arrays of tables]]``;
- ``dumps(data, header)``: plain data (the resolved sweep file): top-level scalars, then one
  ``[table]`` per top-level table with quoted dotted keys and inline values.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import ScenarioError, SsmrError
from .convert import to_dict

__all__ = ["dumps", "inline", "read_toml", "to_toml"]

_BARE = re.compile(r"[A-Za-z0-9_-]+")
_TOML_POS = re.compile(r"\(at line (\d+), column (\d+)\)")


def read_toml(
    path: Path,
    where: str,
    error: type[SsmrError] = ScenarioError,
    missing: str | None = None,
) -> dict[str, Any]:
    """The TOML data of the file ``path``; ``error`` with a one-line message at ``where`` if not.

    Args:
        path: the file.
        where: the file as messages name it.
        error: the exception type raised.
        missing: the message (after ``where: ``) for a file that does not exist; None treats it
            as any file that cannot be read.

    Raises:
        error: ``where: cannot read: ...``, ``where: not UTF-8 text: ...``,
            ``where:LINE:COL: malformed TOML: ...``.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        if missing is not None:
            raise error(f"{where}: {missing}") from None
        raise error(f"{where}: cannot read: {exc.strerror or exc}") from None
    except OSError as exc:
        raise error(f"{where}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise error(f"{where}: not UTF-8 text: {exc.reason}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = _TOML_POS.search(msg)
        if m:
            bare = _TOML_POS.sub("", msg).strip()
            raise error(f"{where}:{m.group(1)}:{m.group(2)}: malformed TOML: {bare}") from None
        raise error(f"{where}: malformed TOML: {msg}") from None


def _key(k: str) -> str:
    return k if _BARE.fullmatch(k) else json.dumps(k, ensure_ascii=False)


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


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and len(v) > 0 and all(isinstance(x, Mapping) for x in v)


def _table(d: Mapping[str, Any], prefix: str, lines: list[str]) -> None:
    tables = {k: v for k, v in d.items() if isinstance(v, Mapping)}
    arrays = {k: v for k, v in d.items() if _is_table_array(v)}
    scalars = {k: v for k, v in d.items() if k not in tables and k not in arrays}
    if prefix and (scalars or not (tables or arrays)):
        lines.append(f"\n[{prefix}]")
    for k, v in scalars.items():
        lines.append(f"{_key(k)} = {inline(v)}")
    for k, v in tables.items():
        _table(v, f"{prefix}.{_key(k)}" if prefix else _key(k), lines)
    for k, v in arrays.items():
        name = f"{prefix}.{_key(k)}" if prefix else _key(k)
        for item in v:
            lines.append(f"\n[[{name}]]")
            for ik, iv in item.items():
                lines.append(f"{_key(ik)} = {inline(iv)}")


def to_toml(obj: Any) -> str:
    """``to_dict(obj)`` written as TOML text (``tomllib.loads`` reads it back)."""
    lines: list[str] = []
    _table(to_dict(obj), "", lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def dumps(data: Mapping[str, Any], header: str = "") -> str:
    """TOML text of plain ``data``: scalars and arrays first, then each table as ``[name]`` with
    its keys (quoted when dotted) and inline values; ``header`` as leading comment lines."""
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
