"""The sweep file: a base scenario, fixed overrides, grid axes, random draws (sweeps/README.md).

``load_spec(path)`` reads and checks the file itself (its keys, types, the distributions, that
every override key is in the scenario schema); ``ssmr_mj.sweep.plan`` then expands it into runs
and validates every generated scenario with the scenario loader. Every message is one line that
starts with the sweep file and names the key: ``sweep.toml: grid."limits.scaling": empty axis``.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import hashlib
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_type_hints

import numpy as np

from ..errors import ScenarioError, SsmrError
from ..scenario import Scenario, builtin_names, display_path, load_scenario, to_toml
from ..scenario.toml import read_toml
from . import keys as K

__all__ = [
    "DEFAULT_MAX_RUNS",
    "DISTRIBUTIONS",
    "Distribution",
    "FiguresSpec",
    "Override",
    "SweepError",
    "SweepSpec",
    "load_spec",
]

#: A spec that expands to more runs than this (or than its own ``max_runs``) needs ``--force``.
DEFAULT_MAX_RUNS = 4096

#: Distribution name -> what its array holds (for messages).
DISTRIBUTIONS: dict[str, str] = {
    "uniform": "[lo, hi] with lo < hi",
    "normal": "[mean, sd] with sd > 0",
    "integers": "[lo, hi], integers with lo <= hi (both included)",
    "choice": "a non-empty array of values",
}

_TOP = ("base", "name", "description", "samples", "seed", "max_runs", "set", "grid", "random",
        "figures")  # fmt: skip
_FIGURE_KEYS = ("metric", "heatmap", "histograms", "scatter")


class SweepError(ScenarioError):
    """A bad sweep file, a generated scenario the loader refuses, or a bad out folder."""


def _suggest(word: str, choices: Any) -> str:
    close = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _kind(v: Any) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a float"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    if isinstance(v, Mapping):
        return "a table"
    return type(v).__name__


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class Distribution:
    """One ``[random]`` entry: a draw per sample.

    Attributes:
        kind: "uniform" (lo, hi), "normal" (mean, sd), "integers" (lo, hi, both included) or
            "choice" (the values, drawn with equal probability).
        args: the array of the table, as given.
    """

    kind: Literal["uniform", "normal", "integers", "choice"]
    args: tuple[Any, ...]

    def draw(self, rng: np.random.Generator) -> Any:
        """One value (a Python float, int or a copy of a choice) from ``rng``."""
        if self.kind == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        if self.kind == "normal":
            return float(rng.normal(self.args[0], self.args[1]))
        if self.kind == "integers":
            return int(rng.integers(self.args[0], self.args[1], endpoint=True))
        return copy.deepcopy(self.args[int(rng.integers(0, len(self.args)))])

    def data(self) -> dict[str, Any]:
        """The TOML table of this distribution."""
        return {self.kind: list(self.args)}


@dataclass(frozen=True)
class Override:
    """One key of ``[set]``, ``[grid]`` or ``[random]``.

    Attributes:
        section: "set", "grid" or "random".
        key: the canonical dotted key (``"initial.q[0]"``): the results' column name.
        path: the parsed key.
        value: the value ([set]), the axis values ([grid]) or the Distribution ([random]).
    """

    section: Literal["set", "grid", "random"]
    key: str
    path: K.Path
    value: Any

    def where(self, spec_where: str, index: int | None = None) -> str:
        """``sweep.toml: grid."friction.all"[1]``: this key (and value) in messages."""
        at = f"[{index}]" if index is not None else ""
        return f'{spec_where}: {self.section}."{self.key}"{at}'


@dataclass(frozen=True)
class FiguresSpec:
    """``[figures]``: which figures the sweep draws (columns of the results).

    Attributes:
        metric: the heatmap's colour and the "worst by error" ranking.
        heatmap: the two grid keys of the heatmap; None = the grid's keys if it has exactly two.
        histograms: columns drawn as distributions.
        scatter: (x, y) or (x, y, colour) column triples, one figure each.
    """

    metric: str = "err_pos_rms_steady"
    heatmap: tuple[str, str] | None = None
    histograms: tuple[str, ...] = (
        "err_pos_rms_steady",
        "err_theta_max_steady",
        "icr_margin",
        "vy_max_abs_steady",
        "s_min",
    )
    scatter: tuple[tuple[str, ...], ...] = (("mu_low", "icr_margin"),)


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep file.

    Attributes:
        where: the file as shown in messages (relative to the working directory when below it).
        source: the file.
        name: the study's name (default the file's stem, ``_`` -> ``-``).
        description: one line.
        base: the base scenario as written (a built-in name or a path).
        base_scenario: the base scenario, loaded and validated.
        samples: random draws per grid point (>= 1).
        seed: seeds the draws and the runs' scenario seeds (>= 0).
        max_runs: more runs than this need ``--force``.
        overrides: every [set], [grid] and [random] key in file order (set, then grid, then
            random).
        figures: the [figures] table.
    """

    where: str
    source: Path | None
    name: str
    description: str
    base: str
    base_scenario: Scenario
    samples: int = 1
    seed: int = 0
    max_runs: int = DEFAULT_MAX_RUNS
    overrides: tuple[Override, ...] = ()
    figures: FiguresSpec = field(default_factory=FiguresSpec)

    def section(self, name: str) -> list[Override]:
        """The overrides of one section, in file order."""
        return [o for o in self.overrides if o.section == name]

    @property
    def grid_shape(self) -> tuple[int, ...]:
        """The number of values of every grid axis, in file order."""
        return tuple(len(o.value) for o in self.section("grid"))

    @property
    def n_runs(self) -> int:
        """The product of the grid sizes times ``samples``."""
        return int(math.prod(self.grid_shape)) * self.samples

    @property
    def varied(self) -> list[str]:
        """The keys that differ between runs: the grid's, then the random ones."""
        return [o.key for o in self.overrides if o.section != "set"]

    def base_ref(self) -> str:
        """The base as the resolved spec writes it: a built-in name, or an absolute path."""
        if self.base in builtin_names() and not _looks_like_path(self.base):
            return self.base
        src = self.base_scenario.source
        return str(Path(src).resolve()) if src is not None else self.base

    def data(self) -> dict[str, Any]:
        """The resolved spec as TOML data (defaults filled in, the base resolved)."""
        fig = self.figures
        figures: dict[str, Any] = {
            "metric": fig.metric,
            "histograms": list(fig.histograms),
            "scatter": [list(s) for s in fig.scatter],
        }
        if fig.heatmap is not None:
            figures["heatmap"] = list(fig.heatmap)
        return {
            "base": self.base_ref(),
            "name": self.name,
            "description": self.description,
            "samples": self.samples,
            "seed": self.seed,
            "max_runs": self.max_runs,
            "set": {o.key: o.value for o in self.section("set")},
            "grid": {o.key: list(o.value) for o in self.section("grid")},
            "random": {o.key: o.value.data() for o in self.section("random")},
            "figures": figures,
        }

    def spec_hash(self) -> str:
        """sha256 of the resolved spec and of the base scenario's full TOML (what the runs are)."""
        h = hashlib.sha256()
        h.update(json.dumps(self.data(), sort_keys=True, default=str).encode())
        h.update(b"\0")
        h.update(to_toml(self.base_scenario).encode())
        return h.hexdigest()


def _looks_like_path(s: str) -> bool:
    p = Path(s)
    return p.suffix in (".toml", ".py") or len(p.parts) > 1


# --------------------------------------------------------------------------------------------
# reading the file


def _int(data: Mapping[str, Any], key: str, default: int, low: int, where: str) -> int:
    v = data.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int):
        raise SweepError(f"{where}: {key}: expected an integer, got {_kind(v)} {v!r}")
    if v < low:
        raise SweepError(f"{where}: {key}: must be >= {low}, got {v}")
    return v


def _str(data: Mapping[str, Any], key: str, default: str, where: str) -> str:
    v = data.get(key, default)
    if not isinstance(v, str):
        raise SweepError(f"{where}: {key}: expected a string, got {_kind(v)} {v!r}")
    return v


def _load_base(base: Any, folder: Path | None, where: str) -> tuple[str, Scenario]:
    if not isinstance(base, str) or not base.strip():
        raise SweepError(f"{where}: base: expected a built-in scenario or a path, got {base!r}")
    target: str | Path = base
    if _looks_like_path(base) and not Path(base).is_absolute() and folder is not None:
        beside = folder / base
        if beside.exists() or not Path(base).exists():
            target = beside  # a path is relative to the sweep file's folder
    try:
        return base, load_scenario(target)
    except SsmrError as exc:
        raise SweepError(f"{where}: base: {exc}") from None


def _is_distribution(v: Any) -> bool:
    return isinstance(v, Mapping) and len(v) == 1 and next(iter(v)) in DISTRIBUTIONS


def _schema_table(path: K.Path) -> bool:
    """Whether ``path`` names a scenario table of the schema (a section or parameter class, not a
    free table or a choice of kind, the reference or a friction schedule): a table given there
    sets the keys it names."""
    tp: Any = Scenario
    for part in path:
        if not (isinstance(tp, type) and dataclasses.is_dataclass(tp)) or isinstance(part, int):
            return False
        f = next((f for f in dataclasses.fields(tp) if f.name == part), None)
        if f is None or f.metadata.get("kinds") is not None:
            return False
        tp = K._unwrap_optional(get_type_hints(tp)[part])
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _entries(
    table: Any, section: str, where: str, prefix: K.Path = ()
) -> list[tuple[K.Path, str, Any]]:
    """(path, canonical key, value) of a [set]/[grid]/[random] table, file order.

    A table given for a scenario table (``plant.kind = ...`` written as TOML dotted keys, or
    ``"limits" = { scaling = false }``) is flattened into the keys it names.
    """
    if not isinstance(table, Mapping):
        raise SweepError(f"{where}: {section}: expected a table, got {_kind(table)} {table!r}")
    out: list[tuple[K.Path, str, Any]] = []
    for raw, value in table.items():
        loc = f'{where}: {section}."{K.format_key(prefix) + "." if prefix else ""}{raw}"'
        path = prefix + K.parse_key(raw, loc)
        key = K.format_key(path)
        loc = f'{where}: {section}."{key}"'
        K.check_key(path, loc)
        flatten = isinstance(value, Mapping) and _schema_table(path)
        if section == "random" and _is_distribution(value):
            flatten = False
        if flatten:
            out.extend(_entries(value, section, where, path))
        else:
            out.append((path, key, value))
    return out


def _distribution(value: Any, loc: str) -> Distribution:
    if not isinstance(value, Mapping):
        names = ", ".join(DISTRIBUTIONS)
        raise SweepError(
            f"{loc}: expected a distribution table {{ NAME = [...] }}"
            f", got {_kind(value)} {value!r} (one of {names})"
        )
    if len(value) != 1:
        raise SweepError(f"{loc}: a distribution has exactly one key, got {sorted(value)}")
    kind, args = next(iter(value.items()))
    if kind not in DISTRIBUTIONS:
        raise SweepError(
            f"{loc}: unknown distribution {kind!r}{_suggest(kind, DISTRIBUTIONS)}; "
            f"one of {', '.join(DISTRIBUTIONS)}"
        )
    want = f"{loc}: {kind}: expected {DISTRIBUTIONS[kind]}, got {args!r}"
    if not isinstance(args, list):
        raise SweepError(want)
    if kind == "choice":
        if not args:
            raise SweepError(want)
        return Distribution("choice", tuple(args))
    if len(args) != 2:
        raise SweepError(want)
    if kind == "integers":
        if not all(isinstance(a, int) and not isinstance(a, bool) for a in args):
            raise SweepError(want)
        if args[0] > args[1]:
            raise SweepError(want)
    else:
        if not all(_number(a) for a in args):
            raise SweepError(want)
        if kind == "uniform" and not args[0] < args[1]:
            raise SweepError(want)
        if kind == "normal" and not args[1] > 0:
            raise SweepError(want)
    return Distribution(kind, tuple(args))  # type: ignore[arg-type]


def _overlap(a: K.Path, b: K.Path) -> bool:
    n = min(len(a), len(b))
    return a[:n] == b[:n]


def _figures(data: Any, where: str, grid: list[Override]) -> FiguresSpec:
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise SweepError(f"{where}: figures: expected a table, got {_kind(data)} {data!r}")
    for k in data:
        if k not in _FIGURE_KEYS:
            raise SweepError(f"{where}: figures.{k}: unknown key{_suggest(k, _FIGURE_KEYS)}")
    d = FiguresSpec()
    metric = data.get("metric", d.metric)
    if not isinstance(metric, str):
        raise SweepError(f"{where}: figures.metric: expected a column name, got {metric!r}")
    grid_keys = [o.key for o in grid]
    heat = data.get("heatmap")
    if heat is not None:
        if (
            not isinstance(heat, list)
            or len(heat) != 2
            or not all(isinstance(h, str) for h in heat)
            or heat[0] == heat[1]
        ):
            raise SweepError(f"{where}: figures.heatmap: expected two grid keys, got {heat!r}")
        for h in heat:
            if h not in grid_keys:
                hint = _suggest(h, grid_keys)
                raise SweepError(f"{where}: figures.heatmap: {h!r} is not a grid key{hint}")
        heatmap: tuple[str, str] | None = (heat[0], heat[1])
    else:
        heatmap = (grid_keys[0], grid_keys[1]) if len(grid_keys) == 2 else None
    hist = data.get("histograms", list(d.histograms))
    if not isinstance(hist, list) or not all(isinstance(h, str) for h in hist):
        raise SweepError(f"{where}: figures.histograms: expected an array of column names")
    scatter = data.get("scatter", [list(s) for s in d.scatter])
    if not isinstance(scatter, list) or not all(
        isinstance(s, list) and len(s) in (2, 3) and all(isinstance(c, str) for c in s)
        for s in scatter
    ):
        raise SweepError(
            f"{where}: figures.scatter: expected an array of [x, y] or [x, y, colour] column names"
        )
    return FiguresSpec(metric, heatmap, tuple(hist), tuple(tuple(s) for s in scatter))


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep file (``sweeps/README.md``); the base scenario is loaded too.

    Raises:
        SweepError: the file is missing or malformed, an unknown top-level key, a wrong type, a
            key that is not in the scenario schema, an empty axis, a bad distribution, a key given
            twice (or overlapping another), or a base scenario that does not load.
    """
    p = Path(path)
    where = display_path(p)
    data = read_toml(p, where, SweepError, missing="no such sweep file")
    for k in data:
        if k not in _TOP:
            raise SweepError(f"{where}: {k}: unknown key{_suggest(k, _TOP)}")
    if "base" not in data:
        raise SweepError(f"{where}: base: missing required key (a built-in scenario or a path)")
    base, scenario = _load_base(data["base"], p.parent, where)
    name = _str(data, "name", p.stem.replace("_", "-"), where)
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
        raise SweepError(f"{where}: name: letters, digits, '-', '_' and '.' only, got {name!r}")
    description = _str(data, "description", "", where)
    samples = _int(data, "samples", 1, 1, where)
    seed = _int(data, "seed", 0, 0, where)
    max_runs = _int(data, "max_runs", DEFAULT_MAX_RUNS, 1, where)

    overrides: list[Override] = []
    for section in ("set", "grid", "random"):
        for path_, key, value in _entries(data.get(section, {}), section, where):
            o_where = f'{where}: {section}."{key}"'
            if section == "grid":
                if not isinstance(value, list):
                    raise SweepError(
                        f"{o_where}: expected an array of the axis' values, got "
                        f"{_kind(value)} {value!r}"
                    )
                if not value:
                    raise SweepError(f"{o_where}: empty axis: give at least one value")
                value = tuple(value)
            elif section == "random":
                value = _distribution(value, o_where)
            for other in overrides:
                if _overlap(other.path, path_):
                    what = "the same key" if other.path == path_ else "an overlapping key"
                    raise SweepError(
                        f'{o_where}: {what} as {other.section}."{other.key}"; a key is fixed, '
                        "a grid axis or drawn, once"
                    )
            overrides.append(Override(section, key, path_, value))  # type: ignore[arg-type]
    grid = [o for o in overrides if o.section == "grid"]
    figures = _figures(data.get("figures"), where, grid)
    return SweepSpec(
        where=where,
        source=p,
        name=name,
        description=description,
        base=base,
        base_scenario=scenario,
        samples=samples,
        seed=seed,
        max_runs=max_runs,
        overrides=tuple(overrides),
        figures=figures,
    )
