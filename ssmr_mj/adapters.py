"""A user's plain-Python law, torque layer and reference on the loop's batch protocols.

The loop drives batches (``controllers.laws.KinematicLawBatch``, ``TorqueLayerBatch``,
``ReferenceBatch.sample``); these adapters are such batches around the user's objects, and build
what the user's code sees: the observation records :class:`LawObs` (at a control tick) and
:class:`LayerObs` (at a physics step), the contract of ``docs/extending.md``. The records are the
loop's public view of a tick and a step: filled in place from the loop's arrays (:class:`LoopViews`,
given by ``ssmr_mj.loop.ClosedLoop.reset`` through ``attach``), one record per *group* of robots.

A group is the robots that share one object: one per distinct set of ``params`` (an object passed
from Python is one group for the whole batch). Its rows are always all its robots, in batch order
(``robot`` names each row's robot); ``active`` says which still run: the rows of stopped robots
hold their last values and their outputs are ignored.

What the user's code gets wrong:

- an output of the wrong type, dtype or shape: ``InputError`` at that call, naming the shape
  expected (the run stops: exit 2);
- a non-finite output for one robot: that robot stops alone (the loop's own checks, or the
  plant's for torques), the others run on;
- an exception: the robots of that call stop with ``controller raised RuntimeError: <message>
  (file:line)`` (``failures``, or a law status), their data up to then kept.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ssmr_mj.controllers._jit import kernel
from ssmr_mj.controllers.laws import CMD_START, N_DIAG
from ssmr_mj.controllers.references import RefArrays

from .custom import raised
from .errors import InputError
from .plant_base import Geometry

__all__ = [
    "STATUS_RAISED",
    "Group",
    "LawObs",
    "LayerObs",
    "LoopViews",
    "PythonLawBatch",
    "PythonLayerBatch",
    "PythonReferenceBatch",
    "group_robots",
]

#: The law status of a robot whose law raised (its message: ``describe``).
STATUS_RAISED = 101

_QT, _CROSS = CMD_START["q_tilde"], CMD_START["cross"]
#: The columns a user's law writes: (omega, v_x), adjacent in the command row.
_OMEGA_VX = slice(CMD_START["omega"], CMD_START["v_x"] + 1)
assert CMD_START["v_x"] == CMD_START["omega"] + 1, "a user's (omega, v_x) is written as one slice"
_PERM = np.array([1, 2, 0])  # (theta, X, Y) -> (x, y, theta)


@dataclass
class LoopViews:
    """The loop's arrays a user's component reads (views, updated in place by the loop).

    Attributes:
        tau: (N,) each robot's reference time tau [s] at the last control tick.
        q: (N, 3) measured pose (theta [rad], X [m], Y [m]), world frame (the plant's order).
        eta: (N, 3) measured body velocity (omega [rad/s], v_x, v_y [m/s]), body frame.
        ref: the reference at tau (``controllers.references.RefArrays``).
        wheel_speed: (N, 4) wheel speeds [rad/s] (paper order FL, RL, RR, FR), or None.
        gyro: (N, 3) the gyro's angular rate [rad/s], body frame, or None (no gyro).
    """

    tau: np.ndarray
    q: np.ndarray
    eta: np.ndarray
    ref: RefArrays
    wheel_speed: np.ndarray | None = None
    gyro: np.ndarray | None = None


@dataclass
class LawObs:
    """What a kinematic law sees at a control tick: one row per robot of its group.

    Attributes:
        t: (N,) the robot's reference time [s] (the scaled time tau under scaling).
        dt: the control period [s].
        q: (N, 3) measured pose (x [m], y [m], theta [rad]), world frame.
        eta: (N, 3) measured body velocity (omega [rad/s], v_x [m/s], v_y [m/s]), body frame.
        q_r: (N, 3) reference pose (x_r [m], y_r [m], theta_r [rad], continuous) at t, world.
        eta_r: (N, 2) reference velocity (omega_r [rad/s], v_r [m/s]) at t.
        active: (N,) bool, the robots still running (others: last values, output ignored).
        robot: (N,) int, each row's robot in the batch (scenario order).
    """

    t: np.ndarray
    dt: float
    q: np.ndarray
    eta: np.ndarray
    q_r: np.ndarray
    eta_r: np.ndarray
    active: np.ndarray
    robot: np.ndarray

    @classmethod
    def empty(cls, robot: np.ndarray, dt: float) -> LawObs:
        n = len(robot)
        z3 = np.zeros((n, 3))
        return cls(np.zeros(n), dt, z3, z3.copy(), z3.copy(), np.zeros((n, 2)),
                   np.ones(n, dtype=bool), robot.copy())  # fmt: skip


@dataclass
class LayerObs(LawObs):
    """What a torque layer sees at a physics step: :class:`LawObs` (``dt`` the physics step [s],
    ``t``, ``q_r``, ``eta_r`` those of the last control tick) and what a real robot measures.

    Attributes:
        wheel_speed: (N, 4) wheel speeds [rad/s], paper order (FL, RL, RR, FR), positive forward.
        gyro: (N, 3) the gyro's rate [rad/s], body frame (z: the yaw rate), or None (no gyro).
    """

    wheel_speed: np.ndarray | None = None
    gyro: np.ndarray | None = None


@kernel
def _fill_all(tau, q, eta, rq, romega, rv, active, t, oq, oeta, oqr, oetar, oact):  # type: ignore[no-untyped-def]  # fmt: skip
    """Every robot's row of the loop's arrays into a record; returns the active count."""
    n_on = 0
    for i in range(tau.shape[0]):
        t[i] = tau[i]
        oq[i, 0], oq[i, 1], oq[i, 2] = q[i, 1], q[i, 2], q[i, 0]
        oeta[i, 0], oeta[i, 1], oeta[i, 2] = eta[i, 0], eta[i, 1], eta[i, 2]
        oqr[i, 0], oqr[i, 1], oqr[i, 2] = rq[i, 1], rq[i, 2], rq[i, 0]
        oetar[i, 0], oetar[i, 1] = romega[i], rv[i]
        oact[i] = active[i]
        if active[i]:
            n_on += 1
    return n_on


@kernel
def _q_tilde(q, rq, active, out, qt0, c0, c1):  # type: ignore[no-untyped-def]
    """q~ = Theta^T(theta_r)(q - q_r), q~_1 wrapped to [-pi, pi), into out[:, qt0:qt0 + 3] of
    the active robots; the coupling columns c0, c1 zero."""
    for i in range(q.shape[0]):
        if active[i]:
            th_r = rq[i, 0]
            c, s = math.cos(th_r), math.sin(th_r)
            dx, dy = q[i, 1] - rq[i, 1], q[i, 2] - rq[i, 2]
            e = (q[i, 0] - th_r + math.pi) % (2.0 * math.pi) - math.pi
            out[i, qt0], out[i, qt0 + 1], out[i, qt0 + 2] = e, c * dx + s * dy, -s * dx + c * dy
            out[i, c0], out[i, c1] = 0.0, 0.0


def _fill(o: LawObs, v: LoopViews, idx: np.ndarray | None, active: np.ndarray) -> bool:
    """The group's rows of the loop's arrays into its record (``idx`` None: every robot);
    whether any of them is active."""
    ref = v.ref
    if idx is None:
        return _fill_all(v.tau, v.q, v.eta, ref.q, ref.omega, ref.v, active, o.t, o.q, o.eta,
                         o.q_r, o.eta_r, o.active) > 0  # fmt: skip
    else:
        o.t[:] = v.tau[idx]
        o.q[:] = v.q[idx][:, _PERM]
        o.eta[:] = v.eta[idx]
        o.q_r[:] = ref.q[idx][:, _PERM]
        o.eta_r[:, 0] = ref.omega[idx]
        o.eta_r[:, 1] = ref.v[idx]
        o.active[:] = active[idx]
        return bool(o.active.any())


def _output(u: Any, n: int, cols: int, who: str, what: str) -> np.ndarray:
    """``u`` if it is a float array of shape (n, cols), else InputError naming the shape."""
    if isinstance(u, np.ndarray) and u.dtype.kind == "f" and u.shape == (n, cols):
        return u
    got = f"a {u.dtype} array of shape {u.shape}" if isinstance(u, np.ndarray) else (
        f"{type(u).__name__}")  # fmt: skip
    raise InputError(f"{who} returned {got}; expected a float array of shape ({n}, {cols}): {what}")


@dataclass
class Group:
    """The robots that share one user object.

    Attributes:
        obj: the user's object.
        robots: (k,) int, its robots in batch order.
        label: what it is, for messages (``my_law.py:MyLaw``).
    """

    obj: Any
    robots: np.ndarray
    label: str


def group_robots(
    params: Sequence[dict[str, Any]], make: Callable[[dict[str, Any], int], Any], label: str
) -> list[Group]:
    """One object per distinct ``params`` (``make(params, first_robot)``), in order of first use."""
    keys: dict[str, list[int]] = {}
    first: dict[str, dict[str, Any]] = {}
    for i, p in enumerate(params):
        k = json.dumps(p, sort_keys=True, default=repr)
        keys.setdefault(k, []).append(i)
        first.setdefault(k, p)
    return [
        Group(make(first[k], rows[0]), np.array(rows, dtype=np.int64), label)
        for k, rows in keys.items()
    ]


class _Grouped:
    """What the three adapters share: groups, their records, the loop's views."""

    def __init__(self, groups: Sequence[Group], n: int, dt: float, obs: type[LawObs]) -> None:
        self.n = n
        self.groups = list(groups)
        self._idx = [None if len(g.robots) == n else g.robots for g in self.groups]
        self._obs = [obs.empty(g.robots, dt) for g in self.groups]
        self.views: LoopViews | None = None
        self.failures: list[tuple[int, str]] = []  # (robot, reason), drained by the loop
        self.why = [""] * n

    def attach(self, views: LoopViews) -> None:
        """Bind the loop's arrays (``ssmr_mj.loop.ClosedLoop.reset``)."""
        self.views = views

    def _reset(self, geometry: Geometry, what: str) -> None:
        for g in self.groups:
            reset = getattr(g.obj, "reset", None)
            if callable(reset):
                try:
                    reset(len(g.robots), geometry)
                except Exception as exc:
                    raise InputError(f"{what}: {g.label}.reset {raised(exc)}") from None

    def _raised(self, g: Group, active: np.ndarray, exc: Exception) -> list[int]:
        why = f"controller raised {raised(exc).removeprefix('raised ')}"
        rows = [int(i) for i in g.robots if active[i]]
        for i in rows:
            self.why[i] = why
        return rows


class PythonLawBatch(_Grouped):
    """A user's kinematic law as a ``controllers.laws.KinematicLawBatch``: ``compute(obs)`` gives
    (omega [rad/s], v_x [m/s]) per row; the loop scales, rate-limits and holds it as any law's.

    Its command columns: omega, v_x; q_tilde (the tracking error in the reference frame, as the
    built-ins give it); ``cross`` = 0 (no coupling for the torque layer); the rest NaN (absent).
    """

    def __init__(self, groups: Sequence[Group], n: int, control_dt: float, geometry: Geometry):
        super().__init__(groups, n, control_dt, LawObs)
        self.geometry = geometry

    def reset(self) -> None:
        """Each object's ``reset(n, robot)`` (if it has one), with the robot read from the model."""
        self._reset(self.geometry, "controller.custom")

    def compute(self, q: np.ndarray, ref: RefArrays, active: np.ndarray, out: np.ndarray,
                status: np.ndarray) -> None:  # fmt: skip
        """Every group's ``compute(obs)`` (see the class); writes ``out`` and ``status``."""
        v = self.views
        assert v is not None, "attach() the loop's views first"
        for g, idx, o in zip(self.groups, self._idx, self._obs, strict=True):
            if not _fill(o, v, idx, active):
                continue
            try:
                u = g.obj.compute(o)
            except Exception as exc:
                for i in self._raised(g, active, exc):
                    status[i] = STATUS_RAISED
                continue
            if type(u) is not np.ndarray or u.dtype.kind != "f" or u.shape != o.q_r[:, :2].shape:
                u = _output(u, len(g.robots), 2, f"{g.label}.compute",
                            "(omega [rad/s], v_x [m/s])")  # fmt: skip
            if idx is None and o.active.all():
                out[:, _OMEGA_VX] = u
            else:
                out[g.robots[o.active], _OMEGA_VX] = u[o.active]
        # q~ = Theta^T(theta_r)(q - q_r), q~_1 wrapped: the error every law's log shows
        _q_tilde(q, ref.q, active, out, _QT, _CROSS, _CROSS + 1)

    def advance(self, dtau: np.ndarray, active: np.ndarray) -> None:
        """Nothing: the law's own state, if any, is its business (it gets t at each tick)."""

    def describe(self, code: int, i: int) -> str:
        """The reason of robot i's status."""
        return self.why[i] or f"unknown status {code}"


class PythonLayerBatch(_Grouped):
    """A user's torque layer as a ``controllers.laws.TorqueLayerBatch``: ``compute(obs, cmd)``
    gives (tau_L, tau_R) [N m] per row every physics step, ``cmd`` (N, 2) the held (omega_d
    [rad/s], v_xd [m/s]). A torque beyond the side limit +-2 tau_max (two motors a side) is
    saturated there and counted (``saturated``), as the built-in layers do; a non-finite one
    stops that robot (the plant's check). ``diag``: the requested torques, the rest NaN.
    """

    needs_wheel_speed = True

    def __init__(self, groups: Sequence[Group], n: int, geometry: Geometry, side_limit: float):
        super().__init__(groups, n, float("nan"), LayerObs)
        self.geometry = geometry
        self.side = float(side_limit)
        self.diag = np.full((n, N_DIAG), np.nan)
        self._cmd = [np.zeros((len(g.robots), 2)) for g in self.groups]

    def reset(self) -> None:
        """Each object's ``reset(n, robot)`` (if it has one)."""
        self._reset(self.geometry, "torque_layer.custom")
        self.diag[:] = np.nan
        self.failures = []

    def bind(self, eta: np.ndarray, wheel_speed: np.ndarray | None, cmd: np.ndarray,
             cross: np.ndarray, dt: float, active: np.ndarray, tau: np.ndarray,
             saturated: np.ndarray) -> Callable[[], None]:  # fmt: skip
        """One physics step of every group on these arrays (see ``TorqueLayerBatch.bind``)."""
        v = self.views
        assert v is not None, "attach() the loop's views first"
        for o in self._obs:
            o.dt = float(dt)
            o.wheel_speed = np.zeros((len(o.robot), 4))
            o.gyro = np.zeros((len(o.robot), 3)) if v.gyro is not None else None
        side = self.side
        diag = self.diag

        def step() -> None:
            for g, idx, o, c in zip(self.groups, self._idx, self._obs, self._cmd, strict=True):
                if not _fill(o, v, idx, active):
                    continue
                rows = g.robots if idx is not None else slice(None)
                if wheel_speed is not None:
                    o.wheel_speed[:] = wheel_speed[rows]  # type: ignore[index]
                if v.gyro is not None:
                    o.gyro[:] = v.gyro[rows]  # type: ignore[index]
                c[:] = cmd[rows]
                try:
                    u = g.obj.compute(o, c)
                except Exception as exc:
                    for i in self._raised(g, active, exc):
                        self.failures.append((i, self.why[i]))
                        tau[i] = 0.0
                    continue
                u = _output(u, len(g.robots), 2, f"{g.label}.compute", "(tau_L, tau_R) [N m]")
                on = g.robots[o.active]
                req = u[o.active]
                diag[on, 0:2] = req
                applied = np.clip(req, -side, side)
                applied[~np.isfinite(req)] = req[~np.isfinite(req)]  # the plant refuses NaN
                tau[on] = applied
                saturated[on] = np.any(np.abs(req) > side, axis=1)

        return step

    def step(self, eta: np.ndarray, wheel_speed: np.ndarray | None, cmd: np.ndarray,
             cross: np.ndarray, dt: float, active: np.ndarray, tau: np.ndarray,
             saturated: np.ndarray) -> None:  # fmt: skip
        """One physics step (``bind`` and call)."""
        self.bind(eta, wheel_speed, cmd, cross, dt, active, tau, saturated)()


class PythonReferenceBatch(_Grouped):
    """A user's reference as the loop's reference batch: ``sample(t)`` with t (N,) [s] gives
    ``(q_r, eta_r)``: (N, 3) (x_r [m], y_r [m], theta_r [rad], continuous), world frame, and (N, 2)
    (omega_r [rad/s], v_r [m/s]). The derivatives the laws read are formed from them (X_r' =
    v_r cos theta_r, Y_r' = v_r sin theta_r, theta_r' = omega_r); the second derivatives, which
    no law reads, are NaN. A robot whose sample is not finite stops alone; an exception stops
    the robots of that call.
    """

    def __init__(self, groups: Sequence[Group], n: int, geometry: Geometry) -> None:
        super().__init__(groups, n, float("nan"), LawObs)
        self.geometry = geometry
        self._last = RefArrays.empty(n)
        self._t = [np.zeros(len(g.robots)) for g in self.groups]
        self.stopped = np.zeros(n, dtype=bool)
        self._ready = False

    def reset(self, geometry: Geometry | None = None) -> None:
        """Each object's ``reset(n, robot)`` (if it has one), before its first ``sample``."""
        self._reset(geometry or self.geometry, "reference")
        self.stopped[:] = False
        self.failures = []
        self._ready = True

    def sample(self, tau: np.ndarray, out: RefArrays | None = None) -> RefArrays:
        """Every robot's reference at its own tau (N,) [s] into ``out`` (see the class)."""
        if not self._ready:
            self.reset()
        out = RefArrays.empty(self.n) if out is None else out
        for g, t in zip(self.groups, self._t, strict=True):
            rows = g.robots
            t[:] = tau[rows]
            try:
                got = g.obj.sample(t.copy())
                if not (isinstance(got, tuple) and len(got) == 2):
                    raise InputError(
                        f"{g.label}.sample returned {type(got).__name__}; expected a tuple "
                        "(q_r, eta_r)"
                    )
            except InputError:
                raise
            except Exception as exc:
                why = f"the reference raised {raised(exc).removeprefix('raised ')}"
                for i in rows:
                    if not self.stopped[i]:
                        self.stopped[i] = True
                        self.failures.append((int(i), why))
                got = None
            if got is not None:
                k = len(rows)
                qr = _output(got[0], k, 3, f"{g.label}.sample", "q_r (x_r, y_r, theta_r)")
                er = _output(got[1], k, 2, f"{g.label}.sample", "eta_r (omega_r, v_r)")
                th, v, w = qr[:, 2], er[:, 1], er[:, 0]
                ok = np.isfinite(qr).all(axis=1) & np.isfinite(er).all(axis=1)
                for j in np.flatnonzero(~ok):
                    i = int(rows[j])
                    if not self.stopped[i]:
                        self.stopped[i] = True
                        why = f"the reference gave q_r = {qr[j]}, eta_r = {er[j]}"
                        self.failures.append((i, f"{why} at t = {t[j]:.3f} s"))
                good = rows[ok]
                out.q[good, 0], out.q[good, 1], out.q[good, 2] = th[ok], qr[ok, 0], qr[ok, 1]
                out.v[good], out.omega[good] = v[ok], w[ok]
                out.dq[good, 0] = w[ok]
                out.dq[good, 1] = v[ok] * np.cos(th[ok])
                out.dq[good, 2] = v[ok] * np.sin(th[ok])
                self._keep(out, good)
            bad = rows[self.stopped[rows]]
            if bad.size:  # a stopped robot keeps its last good sample
                for name in ("q", "dq", "v", "omega"):
                    getattr(out, name)[bad] = getattr(self._last, name)[bad]
        return out

    def _keep(self, out: RefArrays, rows: np.ndarray) -> None:
        for name in ("q", "dq", "v", "omega"):
            getattr(self._last, name)[rows] = getattr(out, name)[rows]
