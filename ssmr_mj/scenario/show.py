"""``ssmr-mj show``: a scenario as TOML, every default filled in, unset keys as comments."""

from __future__ import annotations

import dataclasses
import inspect
import re
import textwrap
from collections.abc import Iterator
from typing import Any

from .convert import display_path, toml_fields
from .load import with_absolute_scene
from .schema import Scenario
from .toml import to_toml

__all__ = ["show_toml"]


def _field_docs(cls: type) -> dict[str, str]:
    """Field name -> its text in the class docstring's ``Attributes:`` block (one line)."""
    doc = inspect.getdoc(cls) or ""
    docs: dict[str, str] = {}
    names: list[str] = []
    inside = False
    for line in doc.splitlines():
        if line.strip() == "Attributes:":
            inside = True
            continue
        if not inside:
            continue
        m = re.match(r"^ {4}([\w, ]+): (.*)$", line)
        if m:
            names = [n.strip() for n in m.group(1).split(",")]
            for n in names:
                docs[n] = m.group(2).strip()
        elif line.startswith(" " * 8) and names:
            for n in names:
                docs[n] += " " + line.strip()
        elif line.strip():
            break  # the block ended
    return docs


def _unset_fields(obj: Any, path: str) -> Iterator[tuple[str, str, str]]:
    """(section path, field, its documentation) of every field left unset (None) under obj."""
    docs = _field_docs(type(obj))
    for f in toml_fields(obj).values():
        value = getattr(obj, f.name)
        if value is None:
            yield path, f.name, docs.get(f.name, "")
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            yield from _unset_fields(value, f"{path}.{f.name}" if path else f.name)


def show_toml(sc: Scenario) -> str:
    """The scenario as TOML, every default filled in, unset keys as comments (``ssmr-mj show``).

    ``load_scenario`` of the text gives a scenario equal to ``sc``: the unset keys are only
    comments, and a scene that is found next to the scenario file (not in the models folder) is
    written as its absolute path, so the text works from any folder.
    """
    sc = with_absolute_scene(sc)
    lines = to_toml(sc).splitlines()
    headers = {ln[1:-1]: i for i, ln in enumerate(lines) if ln.startswith("[") and "[[" not in ln}
    groups: dict[tuple[str, str], list[str]] = {}  # fields with one text share one comment
    for path, name, doc in _unset_fields(sc, ""):
        groups.setdefault((path, doc), []).append(name)
    inserts: dict[int, list[str]] = {}
    for (path, doc), names in groups.items():
        text = re.sub(r"\bNone\b", "unset", doc.replace("``", "")) or "computed at run time"
        comment = textwrap.wrap(
            f"{', '.join(names)} (unset): {text}",
            width=97,
            initial_indent="# ",
            subsequent_indent="#   ",
            break_on_hyphens=False,
        )
        if path in headers:
            end = headers[path] + 1
            while end < len(lines) and lines[end] and not lines[end].startswith("["):
                end += 1
        else:
            end = next((i for i, ln in enumerate(lines) if ln.startswith("[")), len(lines))
            comment = [f"# [{path}]", *comment] if path else comment
        inserts.setdefault(end, []).extend(comment)
    body: list[str] = []
    for i, ln in enumerate(lines):
        body.extend(inserts.get(i, []))
        body.append(ln)
    body.extend(inserts.get(len(lines), []))
    source = display_path(sc.source) if sc.source is not None else "Python"
    head = [
        *textwrap.wrap(
            f"Scenario {sc.name} ({source}) as a run resolves it: every key with the value the "
            "run uses, defaults filled in; a key left unset is a comment saying what the run "
            "computes instead.",
            width=97,
            initial_indent="# ",
            subsequent_indent="# ",
            break_on_hyphens=False,
        ),
        f"# Start your own: ssmr-mj show {sc.name} > mine.toml; edit; ssmr-mj run mine.toml",
    ]
    return "\n".join([*head, *body]) + "\n"
