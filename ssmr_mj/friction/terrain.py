"""Four wheels' schedules, floor patches, the terrains of N robots, and the wheel contact points.

``WheelFriction`` (four schedules, paper order), ``Patch`` / ``Terrain`` (floor regions with their
own mu), ``TerrainBatch`` (N robots' terrains evaluated at once: every value comes from one
formulation per schedule kind), ``wheel_points`` (world (X, Y) of the contacts from the pose).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ssmr_mj.controllers._bind import bind_kernel
from ssmr_mj.controllers._jit import kernel

from ..errors import InputError
from ..plant_base import WHEELS
from .formulas import _positive, _real, _time
from .schedules import Constant, Schedule, SmoothRandom
from .stack import _ScheduleStack, _terrain_mu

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


class TerrainBatch:
    """The wheel friction of N robots: each robot's schedules and patches, evaluated at once.

    Robot i's terrain ``terrains[i]`` gives its four wheels' mu_i(t) off the patches and its
    patches (a wheel on a patch gets the patch's mu; the later patch wins on overlap); a robot
    without terrain (None) keeps the model's constant ``mu_model[i]`` on every wheel. All robots'
    schedules and patches are evaluated together, in one kernel call per time
    (``friction.stack._terrain_mu``: each schedule through its kind's formula kernel, one of
    another class called first in Python; the patches padded to the most patches of any robot);
    the values are bit-identical to each robot's ``Terrain.mu``.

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
        # _terrain_mu bound to the out of the last call (checked once per out object)
        self._out: np.ndarray | None = None
        self._call: Callable[..., int] | None = None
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
        xy = wheel_xy
        if not (type(xy) is np.ndarray and xy.dtype == np.float64 and xy.ndim == 3):
            xy = self._points(xy)  # else the kernel checks the shape and that they are finite
        if not xy.flags.c_contiguous:
            xy = np.ascontiguousarray(xy)
        if out is not self._out:  # a new out: checked, and the kernel bound to it
            self._check_out(out)
            st = self._stack
            self._call = bind_kernel(
                _terrain_mu, st.kind, st.par, st.count, st.times, st.values, st.w, st.phi,
                st.other, self._patch, self._n_patch, out, given=(t, xy),
            )  # fmt: skip
            self._out = out
        self._stack.fill_other(t)
        if self._call(t, xy):  # type: ignore[misc]
            # the kernel wrote nothing: say what is wrong, as the checks in Python say it
            self._points(wheel_xy)
            self._check_out(out)
            raise InputError("TerrainBatch.mu: the kernel refused its arrays")  # pragma: no cover

    def _points(self, wheel_xy: ArrayLike) -> np.ndarray:
        p = _points(wheel_xy)
        if p.shape != (self.n, 4, 2):
            raise InputError(f"wheel_xy: must have shape ({self.n}, 4, 2), got {p.shape}")
        return p

    def _check_out(self, out: np.ndarray) -> None:
        if (
            not isinstance(out, np.ndarray)
            or out.shape != (self.n, 4)
            or out.dtype != np.float64
            or not out.flags.c_contiguous
        ):
            raise InputError(f"TerrainBatch.mu: out must be a float64 array of shape ({self.n}, 4)")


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
