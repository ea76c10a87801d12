"""Per-wheel friction coefficients mu_i(t) and terrain patches; plant-agnostic.

The paper (Sec. IV) lets each wheel's friction coefficient vary in time within 0.4 < mu_i < 1.
This module describes such variation, independent of any simulator:

- schedules, one scalar signal mu(t) [-] of time t [s] each: ``Constant``, ``Steps``
  (piecewise constant), ``Sinusoid`` and ``SmoothRandom`` (a seeded smooth random signal strictly
  inside (lo, hi)). Each is a frozen dataclass with ``__call__(t) -> float`` and a vectorised
  ``evaluate(t) -> ndarray``; both give bit-identical values for the same t.
- ``WheelFriction``: four schedules in the paper's wheel order (1 FL, 2 RL, 3 RR, 4 FR),
  ``mu(t) -> (4,)``.
- ``Patch`` / ``Terrain``: axis-aligned floor regions (world frame, metres) with their own mu;
  ``Terrain.mu(t, wheel_xy)`` gives a wheel on a patch the patch's mu, otherwise its schedule.
- ``TerrainBatch``: the terrains of N robots (each its own schedules and patches, or the model's
  constant mu), evaluated at once: ``mu(t, wheel_xy, out)`` (N, 4, 2) -> (N, 4). The scalar
  ``WheelFriction.mu`` and ``Terrain.mu`` are facades over it, so every value comes from one
  formulation per schedule kind (``evaluate`` over times uses the same one).
- ``wheel_points(q, geometry)``: world (X, Y) of the four wheel contacts from the pose, so the
  paper's idealised plants can use terrain patches too (the MuJoCo plant measures them).

Dict schema (TOML tables), read by ``schedule_from_dict``, ``wheel_friction_from_dict``,
``patch_from_dict`` and ``terrain_from_dict``; every key is listed, unknown keys are errors::

    {kind = "constant", mu = 0.7}
    {kind = "steps", times = [0.0, 5.0, 10.0], values = [0.7, 0.4, 1.0]}
    {kind = "sinusoid", mean = 0.7, amplitude = 0.2, period = 10.0, phase = 0.0}
    {kind = "random", lo = 0.4, hi = 1.0, correlation_time = 2.0, seed = 0}
        # optional: modes = 32, stream = 0

    # wheel friction / terrain table, e.g. [friction] in a scenario:
    all = {kind = "random", lo = 0.4, hi = 1.0, correlation_time = 2.0, seed = 0}
    fl = {kind = "constant", mu = 0.5}     # optional per-wheel overrides: fl, rl, rr, fr
    independent = true                     # optional (default true), see WheelFriction.uniform
    patches = [{x_min = 0.0, x_max = 1.0, y_min = -0.5, y_max = 0.5, mu = 0.4}]   # terrain only

Errors: a bad value at construction raises ``ssmr_mj.errors.InputError`` naming the parameter;
the dict readers raise ``ssmr_mj.errors.ScenarioError`` whose message starts with ``where``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from controllers._jit import kernel

from .errors import InputError, ScenarioError
from .plant_base import WHEELS

__all__ = [
    "Constant",
    "Patch",
    "Schedule",
    "Sinusoid",
    "SmoothRandom",
    "Steps",
    "Terrain",
    "TerrainBatch",
    "WheelFriction",
    "patch_from_dict",
    "schedule_from_dict",
    "terrain_from_dict",
    "wheel_friction_from_dict",
    "wheel_points",
]


# --------------------------------------------------------------------------------------------
# validation helpers


def _real(name: str, value: Any) -> float:
    """``value`` as a finite float, else InputError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{name}: must be a real number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{name}: must be finite, got {v}")
    return v


def _positive(name: str, value: Any) -> float:
    v = _real(name, value)
    if v <= 0.0:
        raise InputError(f"{name}: must be > 0, got {v}")
    return v


def _times(t: ArrayLike) -> np.ndarray:
    """Time argument as a float array; NaN/inf is an InputError."""
    arr = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"friction schedule: time t must be finite, got {t!r}")
    return arr


def _time(t: float) -> float:
    """One time [s] as a float; NaN/inf (or not a number) is an InputError."""
    try:
        v = float(t)
    except (TypeError, ValueError):
        raise InputError(f"friction schedule: time t must be a number, got {t!r}") from None
    if not math.isfinite(v):
        raise InputError(f"friction schedule: time t must be finite, got {t!r}")
    return v


# --------------------------------------------------------------------------------------------
# the formulas, one per schedule kind; each broadcasts over times or over stacked schedules


def _steps_index(t: np.ndarray | float, times: np.ndarray) -> np.ndarray:
    """Index of the value in force at t: the number of switch times <= t, minus 1, at least 0.

    ``times`` (..., J) strictly increasing along the last axis (padded with +inf); t broadcasts
    against times[..., 0]."""
    k = np.sum(times <= np.asarray(t)[..., None], axis=-1) - 1
    return np.maximum(k, 0)


def _sinusoid(t: np.ndarray | float, mean, amplitude, period, phase) -> np.ndarray:
    """mean + amplitude sin(2 pi t / period + phase), broadcast."""
    return mean + amplitude * np.sin(2.0 * np.pi * t / period + phase)


def _mode_sums(t: np.ndarray | float, w: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Running sums over modes of cos(w_k t + phi_k), along the last axis of w, phi (..., K).

    The modes are summed sequentially in mode order (``add.accumulate``, not the pairwise sum of
    ``np.sum``): bit-identical to a loop over modes, and the sum of the first K' modes is column
    K' - 1 whatever follows (so schedules with fewer modes can be padded)."""
    return np.add.accumulate(np.cos(np.asarray(t)[..., None] * w + phi), axis=-1)


def _squash(x: np.ndarray, mid, half) -> np.ndarray:
    """mid + half tanh(x): the random signal squashed into (mid - half, mid + half)."""
    return mid + half * np.tanh(x)


# --------------------------------------------------------------------------------------------
# schedules


@runtime_checkable
class Schedule(Protocol):
    """A friction coefficient signal mu(t) [-] of simulation time t [s]."""

    def __call__(self, t: float) -> float: ...

    def evaluate(self, t: ArrayLike) -> np.ndarray: ...

    @property
    def bounds(self) -> tuple[float, float]:
        """(min, max) that mu(t) can take over all t [-]; both > 0."""
        ...


class _ScheduleBase:
    """Shared ``__call__``: the scalar path is the vectorised one, so both agree bit for bit."""

    def evaluate(self, t: ArrayLike) -> np.ndarray:  # pragma: no cover - overridden
        raise NotImplementedError

    def __call__(self, t: float) -> float:
        return float(self.evaluate(np.array([t], dtype=float))[0])


@dataclass(frozen=True)
class Constant(_ScheduleBase):
    """mu(t) = mu for all t.

    Attributes:
        mu: friction coefficient [-], finite and > 0.
    """

    mu: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu", _positive("Constant.mu", self.mu))

    def evaluate(self, t: ArrayLike) -> np.ndarray:
        """mu at each time in t [s]; same shape as t."""
        return np.full(_times(t).shape, self.mu)

    @property
    def bounds(self) -> tuple[float, float]:
        return (self.mu, self.mu)


@dataclass(frozen=True)
class Steps(_ScheduleBase):
    """Piecewise-constant mu(t): ``values[k]`` holds on [times[k], times[k+1]).

    The switch happens exactly at ``times[k]`` (at t = times[k] the new value already holds).
    Before ``times[0]`` the first value holds; after the last time the last value holds.

    Attributes:
        times: switch times [s], finite and strictly increasing (at least one).
        values: friction coefficients [-], finite and > 0, one per time.
    """

    times: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        times = _seq("Steps.times", self.times)
        values = _seq("Steps.values", self.values)
        if len(times) == 0:
            raise InputError("Steps.times: needs at least one time")
        if len(values) != len(times):
            raise InputError(
                f"Steps.values: needs one value per time, got {len(values)} values "
                f"for {len(times)} times"
            )
        for k in range(1, len(times)):
            if not times[k] > times[k - 1]:
                raise InputError(
                    f"Steps.times: must be strictly increasing, got times[{k - 1}] = "
                    f"{times[k - 1]} and times[{k}] = {times[k]}"
                )
        for k, v in enumerate(values):
            _positive(f"Steps.values[{k}]", v)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)

    def evaluate(self, t: ArrayLike) -> np.ndarray:
        """mu at each time in t [s]; same shape as t."""
        tt = _times(t)
        return np.asarray(self.values)[_steps_index(tt, np.asarray(self.times))]

    @property
    def bounds(self) -> tuple[float, float]:
        return (min(self.values), max(self.values))


@dataclass(frozen=True)
class Sinusoid(_ScheduleBase):
    """mu(t) = mean + amplitude * sin(2 pi t / period + phase).

    Attributes:
        mean: mean friction coefficient [-].
        amplitude: amplitude [-], >= 0 and < mean (so mu stays > 0).
        period: period [s], > 0.
        phase: phase at t = 0 [rad].
    """

    mean: float
    amplitude: float
    period: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        mean = _positive("Sinusoid.mean", self.mean)
        amp = _real("Sinusoid.amplitude", self.amplitude)
        if amp < 0.0:
            raise InputError(f"Sinusoid.amplitude: must be >= 0, got {amp}")
        if amp >= mean:
            raise InputError(
                f"Sinusoid.amplitude: must be < mean = {mean} so that mu stays > 0, got {amp}"
            )
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "amplitude", amp)
        object.__setattr__(self, "period", _positive("Sinusoid.period", self.period))
        object.__setattr__(self, "phase", _real("Sinusoid.phase", self.phase))

    def evaluate(self, t: ArrayLike) -> np.ndarray:
        """mu at each time in t [s]; same shape as t."""
        return _sinusoid(_times(t), self.mean, self.amplitude, self.period, self.phase)

    @property
    def bounds(self) -> tuple[float, float]:
        return (self.mean - self.amplitude, self.mean + self.amplitude)


@dataclass(frozen=True)
class SmoothRandom(_ScheduleBase):
    """A seeded smooth random mu(t), strictly inside (lo, hi).

    Construction: x(t) = sqrt(2/K) sum_k cos(w_k t + phi_k) with K = ``modes`` frequencies
    w_k ~ N(0, 1/T^2) [rad/s] (T = ``correlation_time``) and phases phi_k ~ U[0, 2 pi): for large K
    a stationary Gaussian signal of unit variance with autocorrelation exp(-s^2 / (2 T^2)) at lag
    s. It is squashed into the interval by mu = (lo + hi)/2 + (hi - lo)/2 * tanh(x). Since
    |x| <= sqrt(2 K), mu stays within ``bounds``, strictly inside (lo, hi); its rate obeys
    |d mu / dt| <= ``rate_bound`` = (hi - lo)/2 * sqrt(2/K) * sum_k |w_k| [1/s], and its RMS rate
    is of order (hi - lo) / (2 T).

    The draw is reproducible bit for bit from (seed, stream): the generator is
    ``numpy.random.SeedSequence(seed, spawn_key=(stream,))``, i.e. child ``stream`` of
    ``SeedSequence(seed).spawn``. ``WheelFriction.uniform`` gives each wheel its own stream, so one
    seed yields four independent signals.

    Attributes:
        lo: lower bound [-], > 0.
        hi: upper bound [-], > lo.
        seed: non-negative integer seed.
        correlation_time: T [s], > 0; larger is slower.
        stream: non-negative integer stream (the wheel index when built for four wheels).
        modes: number K of sinusoids, >= 1.
    """

    lo: float
    hi: float
    seed: int
    correlation_time: float
    stream: int = 0
    modes: int = 32
    _w: np.ndarray = field(init=False, repr=False, compare=False)
    _phi: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lo = _positive("SmoothRandom.lo", self.lo)
        hi = _real("SmoothRandom.hi", self.hi)
        if not hi > lo:
            raise InputError(f"SmoothRandom.hi: must be > lo = {lo}, got {hi}")
        for name in ("seed", "stream"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
                raise InputError(f"SmoothRandom.{name}: must be an integer >= 0, got {v!r}")
        m = self.modes
        if isinstance(m, bool) or not isinstance(m, int | np.integer) or m < 1:
            raise InputError(f"SmoothRandom.modes: must be an integer >= 1, got {m!r}")
        tc = _positive("SmoothRandom.correlation_time", self.correlation_time)
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "stream", int(self.stream))
        object.__setattr__(self, "modes", int(m))
        object.__setattr__(self, "correlation_time", tc)
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(self.stream,)))
        w = rng.standard_normal(self.modes) / tc
        phi = rng.uniform(0.0, 2.0 * np.pi, self.modes)
        w.setflags(write=False)
        phi.setflags(write=False)
        object.__setattr__(self, "_w", w)
        object.__setattr__(self, "_phi", phi)
        blo, bhi = self.bounds
        if not (lo < blo and bhi < hi):  # only when hi - lo is below float resolution
            raise InputError(
                f"SmoothRandom.hi: interval ({lo}, {hi}) is too narrow to stay strictly inside"
            )

    @property
    def frequencies(self) -> np.ndarray:
        """The K angular frequencies w_k [rad/s] (read-only)."""
        return self._w

    @property
    def phases(self) -> np.ndarray:
        """The K phases phi_k [rad] (read-only)."""
        return self._phi

    @property
    def scale(self) -> float:
        """sqrt(2 / K) [-]: x(t) = scale sum_k cos(w_k t + phi_k) has unit variance."""
        return math.sqrt(2.0 / self.modes)

    @property
    def mid(self) -> float:
        """(lo + hi) / 2 [-]."""
        return 0.5 * (self.lo + self.hi)

    @property
    def half(self) -> float:
        """(hi - lo) / 2 [-]."""
        return 0.5 * (self.hi - self.lo)

    def unsquashed(self, t: ArrayLike) -> np.ndarray:
        """x(t) before squashing [-]: zero mean, unit variance; same shape as t [s]."""
        acc = _mode_sums(_times(t), self._w, self._phi)[..., -1]
        return self.scale * acc

    def evaluate(self, t: ArrayLike) -> np.ndarray:
        """mu at each time in t [s]; same shape as t."""
        return _squash(self.unsquashed(t), self.mid, self.half)

    @property
    def bounds(self) -> tuple[float, float]:
        """Guaranteed range of mu [-], strictly inside (lo, hi)."""
        s = math.tanh(math.sqrt(2.0 * self.modes))
        mid, half = 0.5 * (self.lo + self.hi), 0.5 * (self.hi - self.lo)
        return (mid - half * s, mid + half * s)

    @property
    def rate_bound(self) -> float:
        """Upper bound on |d mu / dt| [1/s] for this draw."""
        return (
            0.5 * (self.hi - self.lo) * math.sqrt(2.0 / self.modes) * float(np.sum(np.abs(self._w)))
        )


def _seq(name: str, value: Any) -> tuple[float, ...]:
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        raise InputError(f"{name}: must be a list of numbers, got {type(value).__name__}")
    return tuple(_real(f"{name}[{k}]", v) for k, v in enumerate(value))


# --------------------------------------------------------------------------------------------
# four wheels


@dataclass(frozen=True)
class WheelFriction:
    """Four schedules, one per wheel in the paper's order (1 FL, 2 RL, 3 RR, 4 FR).

    Attributes:
        schedules: four ``Schedule`` objects, wheel order of ``ssmr_mj.plant_base.WHEELS``.
    """

    schedules: tuple[Schedule, Schedule, Schedule, Schedule]

    def __post_init__(self) -> None:
        s = tuple(self.schedules)
        if len(s) != 4:
            raise InputError(f"WheelFriction.schedules: needs 4 schedules, got {len(s)}")
        for i, sch in enumerate(s):
            if not isinstance(sch, Schedule):
                raise InputError(
                    f"WheelFriction.schedules[{i}] ({WHEELS[i]}): not a friction schedule, "
                    f"got {type(sch).__name__}"
                )
        object.__setattr__(self, "schedules", s)

    @cached_property
    def _stack(self) -> _ScheduleStack:
        return _ScheduleStack(self.schedules)

    @classmethod
    def uniform(cls, schedule: Schedule, independent: bool = True) -> WheelFriction:
        """The same schedule on all four wheels.

        With ``independent`` (default) a ``SmoothRandom`` schedule is re-drawn per wheel with
        ``stream`` = wheel index 0..3 (independent signals from one seed); with
        ``independent=False`` all wheels see the identical signal. Other kinds are deterministic
        and shared as given.
        """
        if isinstance(schedule, SmoothRandom) and independent:
            return cls(tuple(replace(schedule, stream=i) for i in range(4)))  # type: ignore[arg-type]
        return cls((schedule, schedule, schedule, schedule))

    @classmethod
    def constant(cls, mu: float) -> WheelFriction:
        """Uniform constant friction mu [-] on all wheels."""
        return cls.uniform(Constant(mu))

    def mu(self, t: float) -> np.ndarray:
        """Each wheel's mu at time t [s], shape (4,), paper order (the four schedules at once,
        as ``TerrainBatch``)."""
        return self._stack.values(_time(t))

    def evaluate(self, t: ArrayLike) -> np.ndarray:
        """mu at each time in t [s]: shape t.shape + (4,)."""
        return np.stack([s.evaluate(t) for s in self.schedules], axis=-1)

    @property
    def bounds(self) -> tuple[float, float]:
        """(min, max) of mu [-] over all wheels and times."""
        b = [s.bounds for s in self.schedules]
        return (min(x[0] for x in b), max(x[1] for x in b))


# --------------------------------------------------------------------------------------------
# terrain


@dataclass(frozen=True)
class Patch:
    """An axis-aligned floor region with its own friction coefficient.

    The region is closed: a point on an edge (x == x_min, ...) is on the patch.

    Attributes:
        x_min, x_max: extent in world X [m], x_min < x_max.
        y_min, y_max: extent in world Y [m], y_min < y_max.
        mu: friction coefficient on the patch [-], > 0.
    """

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    mu: float

    def __post_init__(self) -> None:
        for name in ("x_min", "x_max", "y_min", "y_max"):
            object.__setattr__(self, name, _real(f"Patch.{name}", getattr(self, name)))
        if not self.x_max > self.x_min:
            raise InputError(f"Patch.x_max: must be > x_min = {self.x_min}, got {self.x_max}")
        if not self.y_max > self.y_min:
            raise InputError(f"Patch.y_max: must be > y_min = {self.y_min}, got {self.y_max}")
        object.__setattr__(self, "mu", _positive("Patch.mu", self.mu))

    def contains(self, xy: ArrayLike) -> np.ndarray:
        """Whether each world point (X, Y) [m] lies on the patch; xy shape (..., 2) -> (...)."""
        p = _points(xy)
        x, y = p[..., 0], p[..., 1]
        return (x >= self.x_min) & (x <= self.x_max) & (y >= self.y_min) & (y <= self.y_max)


def _points(xy: ArrayLike) -> np.ndarray:
    p = np.asarray(xy, dtype=float)
    if p.ndim < 1 or p.shape[-1] != 2:
        raise InputError(f"wheel_xy: must have shape (..., 2) world (X, Y), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError("wheel_xy: must be finite")
    return p


@dataclass(frozen=True)
class Terrain:
    """Wheel friction schedules plus floor patches.

    A wheel whose contact point is on a patch gets that patch's mu; on overlapping patches the
    later patch in ``patches`` wins. A wheel on no patch gets its schedule's mu(t).

    Attributes:
        base: the wheels' schedules off the patches.
        patches: floor patches, later ones take precedence on overlap.
    """

    base: WheelFriction
    patches: tuple[Patch, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.base, WheelFriction):
            got = type(self.base).__name__
            raise InputError(f"Terrain.base: must be a WheelFriction, got {got}")
        p = tuple(self.patches)
        for k, pa in enumerate(p):
            if not isinstance(pa, Patch):
                raise InputError(f"Terrain.patches[{k}]: must be a Patch, got {type(pa).__name__}")
        object.__setattr__(self, "patches", p)

    @cached_property
    def _batch(self) -> TerrainBatch:
        return TerrainBatch([self], 1.0)  # the model's mu is not used: there is a terrain

    def mu(self, t: float, wheel_xy: ArrayLike) -> np.ndarray:
        """Each wheel's mu [-] at time t [s] with contacts at wheel_xy (4, 2) world [m]."""
        p = _points(wheel_xy)
        if p.shape != (4, 2):
            raise InputError(f"wheel_xy: must have shape (4, 2), got {p.shape}")
        out = np.empty((1, 4))
        self._batch.mu(t, p[None], out)
        return out[0]

    @property
    def bounds(self) -> tuple[float, float]:
        """(min, max) of mu [-] anywhere, any time."""
        lo, hi = self.base.bounds
        for p in self.patches:
            lo, hi = min(lo, p.mu), max(hi, p.mu)
        return (lo, hi)


# --------------------------------------------------------------------------------------------
# many schedules at once


class _ScheduleStack:
    """S schedules of any kinds evaluated at one time with one array operation per kind.

    Each kind's stacked parameters go through the same formula as its ``evaluate``
    (``_steps_index``, ``_sinusoid``, ``_mode_sums``, ``_squash``), elementwise, so every value is
    bit-identical to the schedule's own ``s(t)``. A schedule of another class (any ``Schedule``)
    is called alone.
    """

    def __init__(self, schedules: Sequence[Schedule]) -> None:
        self.size = len(schedules)
        kinds: dict[type, list[int]] = {}
        for j, sch in enumerate(schedules):
            kinds.setdefault(type(sch) if type(sch) in _STACKED else object, []).append(j)
        self._const = self._index(kinds, Constant)
        self._const_mu = np.array([schedules[j].mu for j in self._const.tolist()])
        self._steps = self._index(kinds, Steps)
        steps = [schedules[j] for j in self._steps.tolist()]
        width = max((len(x.times) for x in steps), default=1)
        self._times = np.full((len(steps), width), np.inf)
        self._values = np.zeros((len(steps), width))
        for r, x in enumerate(steps):
            self._times[r, : len(x.times)] = x.times
            self._values[r, : len(x.values)] = x.values
        self._sin = self._index(kinds, Sinusoid)
        sins = [schedules[j] for j in self._sin.tolist()]
        self._sin_par = [
            np.array([getattr(x, a) for x in sins])
            for a in ("mean", "amplitude", "period", "phase")
        ]
        self._rand = self._index(kinds, SmoothRandom)
        rands = [schedules[j] for j in self._rand.tolist()]
        modes = max((x.modes for x in rands), default=1)
        self._w = np.zeros((len(rands), modes))
        self._phi = np.zeros((len(rands), modes))
        for r, x in enumerate(rands):
            self._w[r, : x.modes] = x.frequencies
            self._phi[r, : x.modes] = x.phases
        self._last = np.array([x.modes - 1 for x in rands], dtype=np.intp)
        self._scale = np.array([x.scale for x in rands])
        self._mid = np.array([x.mid for x in rands])
        self._half = np.array([x.half for x in rands])
        self._other = [(j, schedules[j]) for j in self._index(kinds, object).tolist()]

    @staticmethod
    def _index(kinds: dict[type, list[int]], kind: type) -> np.ndarray:
        return np.array(kinds.get(kind, []), dtype=np.intp)

    def values(self, t: float, out: np.ndarray | None = None) -> np.ndarray:
        """(S,) each schedule's mu at time t [s] (a finite float)."""
        out = np.empty(self.size) if out is None else out
        out[self._const] = self._const_mu
        if self._steps.size:
            k = _steps_index(t, self._times)
            out[self._steps] = self._values[np.arange(self._steps.size), k]
        if self._sin.size:
            out[self._sin] = _sinusoid(t, *self._sin_par)
        if self._rand.size:
            acc = _mode_sums(t, self._w, self._phi)[np.arange(self._rand.size), self._last]
            out[self._rand] = _squash(self._scale * acc, self._mid, self._half)
        for j, sch in self._other:
            out[j] = sch(t)
        return out


_STACKED = (Constant, Steps, Sinusoid, SmoothRandom)


class TerrainBatch:
    """The wheel friction of N robots: each robot's schedules and patches, evaluated at once.

    Robot i's terrain ``terrains[i]`` gives its four wheels' mu_i(t) off the patches and its
    patches (a wheel on a patch gets the patch's mu; the later patch wins on overlap); a robot
    without terrain (None) keeps the model's constant ``mu_model[i]`` on every wheel. All robots'
    schedules are evaluated together (one array operation per schedule kind: the SmoothRandom modes
    of every robot and wheel in one ``cos`` and one ``add.accumulate``) and all robots' patches
    together (padded to the most patches of any robot); the values are bit-identical to each
    robot's ``Terrain.mu``.

    Args:
        terrains: one ``Terrain`` or None per robot.
        mu_model: the model's wheel friction [-] for the robots without terrain: one number or one
            per robot, finite and > 0.

    Attributes:
        n: number of robots N.
        bounds: (N, 2) (min, max) of each robot's mu [-] anywhere, any time.
    """

    def __init__(
        self, terrains: Sequence[Terrain | None], mu_model: float | Sequence[float]
    ) -> None:
        terrains = list(terrains)
        self.n = n = len(terrains)
        if n < 1:
            raise InputError("TerrainBatch.terrains: needs at least one robot")
        if isinstance(mu_model, Sequence | np.ndarray):
            mus = [_positive(f"TerrainBatch.mu_model[{i}]", v) for i, v in enumerate(mu_model)]
            if len(mus) != n:
                raise InputError(
                    f"TerrainBatch.mu_model: needs one value per robot ({n}), got {len(mus)}"
                )
        else:
            mus = [_positive("TerrainBatch.mu_model", mu_model)] * n
        for i, terr in enumerate(terrains):
            if terr is not None and not isinstance(terr, Terrain):
                got = type(terr).__name__
                raise InputError(
                    f"TerrainBatch.terrains[{i}]: must be a Terrain or None, got {got}"
                )
        schedules: list[Schedule] = []
        bounds = np.zeros((n, 2))
        n_patches = max((len(x.patches) for x in terrains if x is not None), default=0)
        self._patch = np.zeros((5, n, n_patches))  # x_min, x_max, y_min, y_max, mu
        self._has = np.zeros((n, n_patches), dtype=bool)
        for i, terr in enumerate(terrains):
            if terr is None:
                schedules += [Constant(mus[i])] * 4
                bounds[i] = mus[i]
                continue
            schedules += list(terr.base.schedules)
            bounds[i] = terr.bounds
            for k, pa in enumerate(terr.patches):
                self._patch[:, i, k] = (pa.x_min, pa.x_max, pa.y_min, pa.y_max, pa.mu)
                self._has[i, k] = True
        self._stack = _ScheduleStack(schedules)
        self._flat = np.empty(4 * n)
        bounds.setflags(write=False)
        self.bounds = bounds

    def mu(self, t: float, wheel_xy: np.ndarray, out: np.ndarray) -> None:
        """Each robot's wheel friction at simulation time t [s] with its contacts at wheel_xy.

        Args:
            t: the simulation time [s], shared by the batch.
            wheel_xy: (N, 4, 2) world (X, Y) [m] of each robot's wheel contacts, paper order.
            out: (N, 4) written with mu_i [-].

        Raises:
            InputError: t or wheel_xy not finite, or a wrong shape.
        """
        t = _time(t)
        p = _points(wheel_xy)
        if p.shape != (self.n, 4, 2):
            raise InputError(f"wheel_xy: must have shape ({self.n}, 4, 2), got {p.shape}")
        if np.shape(out) != (self.n, 4):
            raise InputError(f"TerrainBatch.mu: out must have shape ({self.n}, 4)")
        mu = self._stack.values(t, self._flat).reshape(self.n, 4)
        x, y = p[..., 0], p[..., 1]
        x_min, x_max, y_min, y_max, pmu = self._patch
        for k in range(self._has.shape[1]):  # later patches overwrite earlier ones
            on = (
                self._has[:, k, None]
                & (x >= x_min[:, k, None])
                & (x <= x_max[:, k, None])
                & (y >= y_min[:, k, None])
                & (y <= y_max[:, k, None])
            )
            mu = np.where(on, pmu[:, k, None], mu)
        out[...] = mu


@kernel
def wheel_point(theta, x, y, wheel_x, wheel_y, out):
    """World (X, Y) [m] of the wheel contacts of a robot at pose (theta [rad], X [m], Y [m]) into
    out (k, 2), from their body-frame coordinates wheel_x, wheel_y (k,) [m]: the rigid layout."""
    c, s = math.cos(theta), math.sin(theta)
    for k in range(wheel_x.shape[0]):
        out[k, 0] = x + c * wheel_x[k] - s * wheel_y[k]
        out[k, 1] = y + s * wheel_x[k] + c * wheel_y[k]


@kernel
def wheel_points_batch(q, wheel_x, wheel_y, out):
    """``wheel_point`` for N poses q (N, 3) world into out (N, k, 2) [m]."""
    for i in range(q.shape[0]):
        wheel_point(q[i, 0], q[i, 1], q[i, 2], wheel_x, wheel_y, out[i])


def wheel_points(q: ArrayLike, geometry: Any) -> np.ndarray:
    """World (X, Y) [m] of the four wheel contacts, paper order, shape (4, 2).

    Args:
        q: pose (theta [rad], X [m], Y [m]), world frame.
        geometry: an object with ``wheel_x`` and ``wheel_y`` (4,) body-frame contact coordinates
            [m], e.g. ``ssmr_mj.plant_base.Geometry``.
    """
    qq = np.asarray(q, dtype=float)
    if qq.shape != (3,) or not np.all(np.isfinite(qq)):
        raise InputError(f"wheel_points: q must be 3 finite numbers (theta, X, Y), got {q!r}")
    bx = np.ascontiguousarray(geometry.wheel_x, dtype=float)
    by = np.ascontiguousarray(geometry.wheel_y, dtype=float)
    out = np.empty((bx.shape[0], 2))
    wheel_point(float(qq[0]), float(qq[1]), float(qq[2]), bx, by, out)
    return out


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
