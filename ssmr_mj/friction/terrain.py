"""Four wheels' schedules, floor patches, the terrains of N robots, and the wheel contact points.

``WheelFriction`` (four schedules, paper order), ``Patch`` / ``Terrain`` (floor regions with their
own mu), ``TerrainBatch`` (N robots' terrains evaluated at once: every value comes from one
formulation per schedule kind), ``wheel_points`` (world (X, Y) of the contacts from the pose).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from controllers._jit import kernel

from ..errors import InputError
from ..plant_base import WHEELS
from .schedules import (
    Constant,
    Schedule,
    Sinusoid,
    SmoothRandom,
    Steps,
    _positive,
    _real,
    _time,
    random_value,
    sinusoid_value,
    steps_value,
)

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
        return self._stack.values_at(_time(t))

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


# kinds of a stacked schedule (the column ``kind`` of _ScheduleStack)
_CONST, _STEPS, _SIN, _RAND, _OTHER = 0, 1, 2, 3, 4


class _ScheduleStack:
    """S schedules of any kinds, packed for one kernel that evaluates them at one time.

    Each stacked kind goes through its own kernel (``steps_value``, ``sinusoid_value``,
    ``random_value``, the one formulation its ``evaluate`` calls too), so every value is
    bit-identical to the schedule's own ``s(t)``. A schedule of another class (any ``Schedule``)
    is called alone, in Python.
    """

    def __init__(self, schedules: Sequence[Schedule]) -> None:
        self.size = s = len(schedules)
        steps = [x for x in schedules if type(x) is Steps]
        rands = [x for x in schedules if type(x) is SmoothRandom]
        width = max((len(x.times) for x in steps), default=1)
        modes = max((x.modes for x in rands), default=1)
        self.kind = np.full(s, _OTHER, dtype=np.int64)
        self.par = np.zeros((s, 4))  # const: mu; sin: mean, amplitude, period, phase;
        #                              random: scale, mid, half
        self.count = np.zeros(s, dtype=np.int64)  # steps: switch times; random: modes
        self.times = np.full((s, width), np.inf)
        self.values = np.zeros((s, width))
        self.w = np.zeros((s, modes))
        self.phi = np.zeros((s, modes))
        self._other: list[tuple[int, Schedule]] = []
        for j, sch in enumerate(schedules):
            kind = type(sch)
            if kind is Constant:
                self.kind[j], self.par[j, 0] = _CONST, sch.mu
            elif kind is Steps:
                n = len(sch.times)
                self.kind[j], self.count[j] = _STEPS, n
                self.times[j, :n], self.values[j, :n] = sch.times, sch.values
            elif kind is Sinusoid:
                self.kind[j] = _SIN
                self.par[j] = (sch.mean, sch.amplitude, sch.period, sch.phase)
            elif kind is SmoothRandom:
                self.kind[j], self.count[j] = _RAND, sch.modes
                self.par[j, :3] = (sch.scale, sch.mid, sch.half)
                self.w[j, : sch.modes], self.phi[j, : sch.modes] = sch.frequencies, sch.phases
            else:
                self._other.append((j, sch))
        self.other = np.zeros(s)  # the values of the other schedules, filled per call

    def fill_other(self, t: float) -> None:
        """The schedules of other classes at time t [s], into ``other``."""
        for j, sch in self._other:
            self.other[j] = sch(t)

    def values_at(self, t: float, out: np.ndarray | None = None) -> np.ndarray:
        """(S,) each schedule's mu at time t [s] (a finite float)."""
        out = np.empty(self.size) if out is None else out
        self.fill_other(t)
        _stack_values(
            t, self.kind, self.par, self.count, self.times, self.values, self.w, self.phi,
            self.other, out,
        )  # fmt: skip
        return out


@kernel
def _schedule_value(t, j, kind, par, count, times, values, w, phi, other):  # type: ignore[no-untyped-def]
    """Stacked schedule j's mu at t [s]."""
    k = kind[j]
    if k == _CONST:
        return par[j, 0]
    if k == _STEPS:
        return steps_value(t, times[j], values[j], count[j])
    if k == _SIN:
        return sinusoid_value(t, par[j, 0], par[j, 1], par[j, 2], par[j, 3])
    if k == _RAND:
        return random_value(t, w[j], phi[j], count[j], par[j, 0], par[j, 1], par[j, 2])
    return other[j]


@kernel
def _stack_values(t, kind, par, count, times, values, w, phi, other, out):  # type: ignore[no-untyped-def]
    for j in range(kind.shape[0]):
        out[j] = _schedule_value(t, j, kind, par, count, times, values, w, phi, other)


@kernel
def _terrain_mu(t, kind, par, count, times, values, w, phi, other, patch, n_patch, xy, out):  # type: ignore[no-untyped-def]
    """Robot i's wheel k: its schedule 4 i + k at t [s], or the last patch (x_min, x_max, y_min,
    y_max, mu) of robot i that holds its contact point xy[i, k] (world [m])."""
    for i in range(out.shape[0]):
        for k in range(4):
            v = _schedule_value(t, 4 * i + k, kind, par, count, times, values, w, phi, other)
            x, y = xy[i, k, 0], xy[i, k, 1]
            for q in range(n_patch[i]):
                pa = patch[i, q]
                if x >= pa[0] and x <= pa[1] and y >= pa[2] and y <= pa[3]:
                    v = pa[4]
            out[i, k] = v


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
        self._patch = np.zeros((n, max(n_patches, 1), 5))  # x_min, x_max, y_min, y_max, mu
        self._n_patch = np.zeros(n, dtype=np.int64)
        for i, terr in enumerate(terrains):
            if terr is None:
                schedules += [Constant(mus[i])] * 4
                bounds[i] = mus[i]
                continue
            schedules += list(terr.base.schedules)
            bounds[i] = terr.bounds
            for k, pa in enumerate(terr.patches):
                self._patch[i, k] = (pa.x_min, pa.x_max, pa.y_min, pa.y_max, pa.mu)
            self._n_patch[i] = len(terr.patches)
        self._stack = _ScheduleStack(schedules)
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
        if (
            not isinstance(out, np.ndarray)
            or out.shape != (self.n, 4)
            or out.dtype != np.float64
            or not out.flags.c_contiguous
        ):
            raise InputError(f"TerrainBatch.mu: out must be a float64 array of shape ({self.n}, 4)")
        st = self._stack
        st.fill_other(t)
        _terrain_mu(
            t, st.kind, st.par, st.count, st.times, st.values, st.w, st.phi, st.other,
            self._patch, self._n_patch, np.ascontiguousarray(p), out,
        )  # fmt: skip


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
