"""Expand a sweep spec into runs: the grid's cartesian product times the samples, seeded draws.

Every generated scenario is validated by the scenario loader (``ssmr_mj.scenario.from_dict`` and
the scene, as ``load_scenario`` does) before anything runs, and the
loader's message is re-anchored at the sweep file and the key that produced the value::

    sweep.toml: grid."friction.all"[1]: mu: must be > 0, got -0.1

Run order and identity (a contract, ``sweeps/README.md``):

- run i = grid point g (row-major over the grid keys in file order, the last key fastest) times
  ``samples`` plus sample j: ``i = g * samples + j``;
- sample j's draw of a ``[random]`` key comes from a generator seeded by (seed, j, the key), so
  the grid points share the draws of a sample (paired comparisons: scaling on and off see the
  same start poses), and adding a key changes no other key's draws;
- run i's scenario ``seed`` (its random friction schedules) derives from (seed, i), unless the
  spec sets, grids or draws ``seed`` itself;
- ``run_id = f"{i:04d}-{h}"`` with h the first 8 hex digits of the sha256 of the run's scenario
  TOML: a stable function of the spec, unique, and a different scenario never gets an old id.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SsmrError
from ..scenario import (
    Scenario,
    from_dict,
    resolve_calibration,
    resolve_components,
    to_dict,
    to_toml,
    with_absolute_scene,
)
from ..scenario.toml import inline
from . import keys as K
from .overrides import Override, _schema_table
from .spec import SweepError, SweepSpec

__all__ = ["MAX_PLAN_RUNS", "Run", "check_size", "expand", "run_seed", "sample_rng"]

#: Most runs a sweep may have, even with ``--force``: each is a scenario validated as a file is
#: and exported as TOML (a file in ``scenarios/``), so a larger sweep could not be planned in
#: seconds; split it by ``seed``.
MAX_PLAN_RUNS = 20_000

#: The location every generated scenario is validated at (replaced in the messages).
_AT = "@"


@dataclass(frozen=True)
class Run:
    """One run of a sweep.

    Attributes:
        index: i, the run's position in the sweep (see the module docstring).
        run_id: the stable id (``0007-3f2a9c1b``), the key of its row and of its files.
        sample: j, the sample.
        values: every varied key (grid, then random) -> the run's value.
        scenario: the validated scenario (its ``name`` is ``<sweep>-<index>``).
        toml: the scenario as the file ``scenarios/<run_id>.toml`` holds it (``to_toml``; the
            run id hashes this text).
    """

    index: int
    run_id: str
    sample: int
    values: dict[str, Any]
    scenario: Scenario
    toml: str = dataclasses.field(repr=False)


def sample_rng(seed: int, sample: int, key: str) -> np.random.Generator:
    """The generator of sample ``sample``'s draw of ``key``."""
    return np.random.default_rng(
        np.random.SeedSequence(seed, spawn_key=(0, sample, zlib.crc32(key.encode())))
    )


def run_seed(seed: int, index: int) -> int:
    """Run ``index``'s scenario seed: an int in [0, 2^32) derived from the sweep's seed."""
    return int(np.random.SeedSequence(seed, spawn_key=(1, index)).generate_state(1)[0])


def _apply(data: dict[str, Any], path: K.Path, value: Any, where: str) -> None:
    """Set ``value`` at ``path``; a table for a scenario table sets the keys it names."""
    if isinstance(value, dict) and _schema_table(path):
        for k, v in value.items():
            sub = path + K.parse_key(k, where)
            K.check_key(sub, where)
            _apply(data, sub, v, where)
        return
    K.set_key(data, path, copy.deepcopy(value), where)


def _validate(data: dict[str, Any], base: Scenario) -> Scenario:
    """The scenario of ``data``, validated as ``load_scenario`` validates a file; messages are
    anchored at ``_AT`` (``"@: limits.safety: must be in (0, 1], got 1.2"``)."""
    sc = from_dict(Scenario, data, _AT)
    try:
        # a scene beside the base file: the exported scenario names it by its absolute path
        probe = with_absolute_scene(dataclasses.replace(sc, source=base.source))
        # a custom component's file beside the base: absolute too, its code read for the runs
        probe = resolve_calibration(resolve_components(probe))
    except SsmrError as exc:
        body = str(exc).split(": ", 1)[-1]
        raise SweepError(f"{_AT}: {body}") from None
    return dataclasses.replace(probe, source=sc.source)


@dataclass(frozen=True)
class _Blame:
    override: Override
    index: int | None = None  # the grid value's index
    drawn: Any = dataclasses.field(default=None)
    run: str | None = None  # the run a draw belongs to
    label: str | None = None  # the location, when not the key's own

    def where(self, spec: SweepSpec) -> str:
        if self.label is not None:
            return self.label
        where = self.override.where(spec.where, self.index)
        if self.run is not None:
            where += f" (run {self.run} drew {inline(self.drawn)})"
        return where


def _split(msg: str) -> tuple[str, str]:
    """``"@: a.b[0]: must be > 0"`` -> (``"a.b[0]"``, ``"must be > 0"``); ("", body) if no key."""
    body = msg[len(_AT) + 2 :] if msg.startswith(f"{_AT}: ") else msg
    key, sep, rest = body.partition(": ")
    if not sep:
        return "", body
    return key, rest


def _anchor(exc: Exception, blames: Sequence[_Blame], spec: SweepSpec, context: str) -> SweepError:
    """The loader's message re-anchored at the sweep file and the key that set the value."""
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    key, rest = _split(msg)
    try:
        err = K.parse_key(key, "") if key else None
    except SsmrError:
        err = None
    if err is not None:
        for b in blames:
            o = b.override.path
            where = b.where(spec)
            if err == o:
                return SweepError(f"{where}: {rest}")
            if err[: len(o)] == o:
                tail = K.format_key(err[len(o) :]).lstrip(".")
                return SweepError(f"{where}: {tail}: {rest}")
            if o[: len(err)] == err:
                return SweepError(f"{where}: {key}: {rest}")
    body = f"{key}: {rest}" if key else rest
    return SweepError(f"{spec.where}: {context}: {body}")


def _checked(
    data: dict[str, Any], base: Scenario, blames: Sequence[_Blame], spec: SweepSpec, context: str
) -> Scenario:
    try:
        return _validate(data, base)
    except SsmrError as exc:
        raise _anchor(exc, blames, spec, context) from None


def check_size(spec: SweepSpec, *, force: bool = False) -> int:
    """The number of runs of ``spec``, refused before any is planned when it is too many.

    Raises:
        SweepError: more than ``spec.max_runs`` runs without ``force``; more than
            ``MAX_PLAN_RUNS`` in any case (the number and the limit named).
    """
    n = spec.n_runs
    sizes = " x ".join(str(s) for s in (*spec.grid_shape, spec.samples)) + " = "
    if not spec.grid_shape:
        sizes = ""
    if n > MAX_PLAN_RUNS:
        raise SweepError(
            f"{spec.where}: {sizes}{n} runs is more than the {MAX_PLAN_RUNS} runs one sweep "
            "can plan (each is a validated scenario and an exported TOML file, about 1 ms each); "
            "split it into sweeps of other seeds"
        )
    if n > spec.max_runs and not force:
        raise SweepError(
            f"{spec.where}: {sizes}{n} runs is more than max_runs = {spec.max_runs}; "
            "raise max_runs or pass --force"
        )
    return n


#: Runs planned between two calls of ``expand``'s progress.
_PROGRESS_EVERY = 256


def expand(
    spec: SweepSpec,
    *,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> list[Run]:
    """Every run of ``spec``, validated (see the module docstring for the order and the ids).

    Args:
        spec: the checked sweep file.
        force: allow more than ``spec.max_runs`` runs (never more than ``MAX_PLAN_RUNS``).
        progress: called with (runs planned, runs) every few hundred runs and at the end.

    Raises:
        SweepError: too many runs (``check_size``), before any is planned; a generated scenario
            the loader refuses, naming the sweep file and the key (and the value's index in its
            axis, or the run and the value drawn).
    """
    n = check_size(spec, force=force)
    base = spec.base_scenario
    base_data = to_dict(base)
    sets = spec.section("set")
    grid = spec.section("grid")
    rand = spec.section("random")

    # [set] alone, then every grid value and every choice alone: a bad value is named precisely
    set_data = copy.deepcopy(base_data)
    for o in sets:
        _apply(set_data, o.path, o.value, _Blame(o).where(spec))
    set_blames = [_Blame(o) for o in sets]
    _checked(copy.deepcopy(set_data), base, set_blames, spec, "base with [set]")
    for o in grid:
        for k, v in enumerate(o.value):
            d = copy.deepcopy(set_data)
            b = _Blame(o, k)
            _apply(d, o.path, v, b.where(spec))
            _checked(d, base, [b, *set_blames], spec, f'grid."{o.key}"[{k}]')
    for o in rand:
        if o.value.kind == "choice":
            for k, v in enumerate(o.value.args):
                d = copy.deepcopy(set_data)
                b = _Blame(o, label=f"{o.where(spec.where)}: choice[{k}]")
                _apply(d, o.path, v, b.where(spec))
                _checked(d, base, [b, *set_blames], spec, f'random."{o.key}": choice[{k}]')

    draws = [
        {o.key: o.value.draw(sample_rng(spec.seed, j, o.key)) for o in rand}
        for j in range(spec.samples)
    ]
    width = max(4, len(str(n - 1)))
    sets_seed = any(o.path == ("seed",) for o in spec.overrides)
    runs: list[Run] = []
    axes = [range(len(o.value)) for o in grid]
    for g, gi in enumerate(itertools.product(*axes)):
        for j in range(spec.samples):
            i = g * spec.samples + j
            d = copy.deepcopy(set_data)
            d["name"] = f"{spec.name}-{i:0{width}d}"
            if not sets_seed:
                d["seed"] = run_seed(spec.seed, i)
            values: dict[str, Any] = {}
            blames: list[_Blame] = []
            for o, k in zip(grid, gi, strict=True):
                b = _Blame(o, k)
                _apply(d, o.path, o.value[k], b.where(spec))
                values[o.key] = o.value[k]
                blames.append(b)
            for o in rand:
                v = draws[j][o.key]
                b = _Blame(o, None, v, f"{i:0{width}d}")
                _apply(d, o.path, v, b.where(spec))
                values[o.key] = v
                blames.append(b)
            label = ", ".join(f"{k} = {inline(v)}" for k, v in values.items())
            context = f"run {i:0{width}d}" + (f" ({label})" if label else "")
            sc = _checked(d, base, [*blames, *set_blames], spec, context)
            text = to_toml(sc)
            h = hashlib.sha256(text.encode()).hexdigest()[:8]
            runs.append(Run(i, f"{i:0{width}d}-{h}", j, values, sc, text))
            if progress is not None and (i + 1) % _PROGRESS_EVERY == 0:
                progress(i + 1, n)
    if progress is not None:
        progress(len(runs), n)
    return runs


def scenario_path(out: Path, run: Run) -> Path:
    """Where the run's scenario is exported: ``out/scenarios/<run_id>.toml``."""
    return out / "scenarios" / f"{run.run_id}.toml"
