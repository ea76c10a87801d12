"""Dotted scenario keys: ``"limits.scaling"``, ``"initial.q[0]"``, ``"terrain[1].mu"``.

A key names one place in a scenario's TOML data (``ssmr_mj.scenario.to_dict``): table keys joined
by ``.``, array elements as ``[i]``. ``parse_key`` splits it, ``check_key`` holds it against the
scenario schema (the ``Scenario`` dataclass tree: its fields and type hints) before any value is
looked at, and ``set_key`` writes a value into the data. The values themselves are validated by
the scenario loader (``from_dict``) afterwards, so every value gets the loader's own message.
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from typing import Any, Union, get_args, get_origin, get_type_hints

import numpy as np

from ..errors import ScenarioError
from ..scenario import Scenario
from ..scenario.convert import _suggest, is_free_table, toml_fields

__all__ = ["Path", "check_key", "format_key", "parse_key", "set_key"]

#: A parsed key: table names (str) and array indices (int), outermost first.
Path = tuple[str | int, ...]

_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*)((?:\[\d+\])*)")
_INDEX = re.compile(r"\[(\d+)\]")


def parse_key(key: str, where: str) -> Path:
    """``"initial.q[0]"`` -> ``("initial", "q", 0)``; ScenarioError at ``where`` if malformed."""
    if not isinstance(key, str) or not key:
        raise ScenarioError(f"{where}: a key must be a non-empty dotted name, got {key!r}")
    out: list[str | int] = []
    for part in key.split("."):
        m = _SEGMENT.fullmatch(part)
        if m is None:
            raise ScenarioError(
                f"{where}: malformed key (dotted names, array elements as key[i]): {part!r}"
            )
        out.append(m.group(1))
        out.extend(int(i) for i in _INDEX.findall(m.group(2)))
    return tuple(out)


def format_key(path: Path) -> str:
    """The inverse of ``parse_key``: ``("initial", "q", 0)`` -> ``"initial.q[0]"``."""
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else (f".{p}" if s else p)
    return s


def _unwrap_optional(tp: Any) -> Any:
    if get_origin(tp) in (Union, types.UnionType):
        opts = [a for a in get_args(tp) if a is not type(None)]
        if len(opts) == 1:
            return opts[0]
    return tp


def _free(tp: Any) -> bool:
    """A type whose content the schema does not describe (a free table, or any value)."""
    return tp is Any or is_free_table(tp)


def check_key(path: Path, where: str) -> None:
    """Refuse a key that is not in the scenario schema, naming the first unknown part.

    Tables of the schema (the sections, the component parameter classes, the ``kind``-tagged
    reference) must have the named field; arrays take ``[i]`` (the length is checked when the key
    is set); free tables (``dict`` fields, none in the shipped schema) take any key, checked by the
    loader with the value.

    Raises:
        ScenarioError: ``where: not a scenario key (did you mean 'limits.scaling'?)``.
    """
    tp: Any = Scenario
    for depth, part in enumerate(path):
        tp = _unwrap_optional(tp)
        done = format_key(path[:depth])
        if _free(tp):
            return
        if isinstance(part, int):
            origin = get_origin(tp)
            if tp is np.ndarray:
                tp = float
            elif origin is tuple:
                args = get_args(tp)
                tp = args[0] if len(args) == 2 and args[1] is Ellipsis else Any
            else:
                raise ScenarioError(f"{where}: {done} is not an array, it has no element [{part}]")
            continue
        if isinstance(tp, type) and dataclasses.is_dataclass(tp):
            fields = toml_fields(tp)
            if part not in fields:
                _unknown(path, depth, list(fields), where)
            f = fields[part]
            kinds = f.metadata.get("kinds")
            if kinds is not None:  # a tagged union: the kind, or a field of any of its classes
                if depth + 1 < len(path):
                    sub = path[depth + 1]
                    names = {"kind"} | {n for c in kinds.values() for n in toml_fields(c)}
                    if not isinstance(sub, str) or sub not in names:
                        _unknown(path, depth + 1, sorted(names), where)
                    if depth + 2 < len(path):
                        rest = format_key(path[: depth + 2])
                        raise ScenarioError(f"{where}: {rest} is a value, it has no keys below it")
                return
            tp = get_type_hints(tp)[part]
            continue
        if tp is np.ndarray or get_origin(tp) is tuple:
            raise ScenarioError(f"{where}: {done} is an array: name an element as {done}[i]")
        raise ScenarioError(f"{where}: {done} is a value, it has no key {part!r}")
    return


def _unknown(path: Path, depth: int, names: list[str], where: str) -> typing.NoReturn:
    prefix = format_key(path[:depth])
    full = [f"{prefix}.{n}" if prefix else n for n in names]
    hint = _suggest(format_key(path[: depth + 1]), full)
    raise ScenarioError(f"{where}: not a scenario key{hint}")


def set_key(data: dict[str, Any], path: Path, value: Any, where: str) -> None:
    """Write ``value`` at ``path`` into the TOML data ``data`` (in place).

    A missing table on the way is created (a section or a parameter table the base left at its
    defaults); an array element needs the array to exist in the base scenario and the index to be
    within it (the loader checks the length of the whole array anyway).

    Raises:
        ScenarioError: an index into a missing array, or out of range.
    """
    node: Any = data
    for depth, p in enumerate(path[:-1]):
        nxt = path[depth + 1]
        if isinstance(p, int):
            node = _element(node, path, depth, where)
            continue
        if p not in node or node[p] is None:
            if isinstance(nxt, int):
                here = format_key(path[: depth + 1])
                raise ScenarioError(
                    f"{where}: {here} is not set in the base scenario, so {format_key(path)} "
                    f"cannot be set; set {here} as a whole"
                )
            node[p] = {}
        node = node[p]
        if not isinstance(node, dict | list):
            here = format_key(path[: depth + 1])
            raise ScenarioError(f"{where}: {here} is a value in the base scenario, not a table")
    last = path[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            here = format_key(path[:-1])
            n = len(node) if isinstance(node, list) else 0
            raise ScenarioError(f"{where}: index [{last}] out of range: {here} has {n} elements")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise ScenarioError(f"{where}: {format_key(path[:-1])} is not a table")
        node[last] = value


def _element(node: Any, path: Path, depth: int, where: str) -> Any:
    i = path[depth]
    assert isinstance(i, int)
    if not isinstance(node, list) or i >= len(node):
        here = format_key(path[:depth])
        n = len(node) if isinstance(node, list) else 0
        raise ScenarioError(f"{where}: index [{i}] out of range: {here} has {n} elements")
    return node[i]
