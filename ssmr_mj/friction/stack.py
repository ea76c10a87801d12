"""S friction schedules of any kinds packed for one kernel, and the kernel that evaluates N robots'
schedules and floor patches at one time (``ssmr_mj.friction.terrain.TerrainBatch``)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ssmr_mj.controllers._jit import kernel

from .formulas import random_value, sinusoid_value, steps_value
from .schedules import Constant, Schedule, Sinusoid, SmoothRandom, Steps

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
def _terrain_mu(kind, par, count, times, values, w, phi, other, patch, n_patch, out, t, xy):  # type: ignore[no-untyped-def]
    """Robot i's wheel k: its schedule 4 i + k at t [s], or the last patch (x_min, x_max, y_min,
    y_max, mu) of robot i that holds its contact point xy[i, k] (world [m]), into out (N, 4).

    Returns 0 when written; else nothing is written and it returns 1 (xy is not (N, 4, 2)), 2
    (a contact point is not finite) or 3 (out is not (N, 4)): checked here, once per call.
    """
    n = out.shape[0]
    if xy.shape[0] != n or xy.shape[1] != 4 or xy.shape[2] != 2:
        return 1
    for i in range(n):
        for k in range(4):
            if not (math.isfinite(xy[i, k, 0]) and math.isfinite(xy[i, k, 1])):
                return 2
    if out.shape[1] != 4 or n_patch.shape[0] != n:
        return 3
    for i in range(n):
        for k in range(4):
            v = _schedule_value(t, 4 * i + k, kind, par, count, times, values, w, phi, other)
            x, y = xy[i, k, 0], xy[i, k, 1]
            for q in range(n_patch[i]):
                pa = patch[i, q]
                if x >= pa[0] and x <= pa[1] and y >= pa[2] and y <= pa[3]:
                    v = pa[4]
            out[i, k] = v
    return 0
