"""An online, conservative estimate of the wheel-ground friction from what a real robot measures.

The measurements: the yaw rate omega of a gyro [rad/s] (body z), the four wheel speeds w_k
[rad/s] and the commanded side torques (tau_L, tau_R) [N m]. Nothing else: not the body's lateral
velocity, not the contact forces, not the simulator's mu. The model (from the MJCF, passed in by
the caller): the yaw inertia I, the wheel positions (x_k, y_k), the radius r, the spin inertia J of
a wheel (rotor included), the static loads N_k and the DC motor's stall torque and no-load speed.

**The balance.** Per physics step dt, wheel k's longitudinal ground force and the yaw moment of the
lateral ground forces are

    F_x,k = (tau_k - J w_k') / r                     [N]   (tau_k the motor's delivered torque),
    M_lat = I omega' - sum_k (-y_k F_x,k)            [N m] (the yaw balance of the whole robot),

with w_k' and omega' the differences over the step, and tau_k the command (tau_side / 2 per wheel)
clipped to what the motor delivers at w_k: [max(-t, -t (1 + w/w0)), min(t, t (1 - w/w0))] (a DC
motor at its voltage limit; t the stall torque, w0 the no-load speed). Both are low-passed with
the time constant ``filter_time`` (exact first-order discretisation; the same filter on every term,
so the balance holds for the filtered signals).

**The tyre model.** A skid-steering robot that turns slides on every wheel, so each wheel's ground
force has the magnitude mu N_k (isotropic Coulomb friction: on MuJoCo's elliptic cone the measured
force is at the cone in 95 % of the turning samples, docs/friction_estimate.md). Its longitudinal
part is measured (F_x,k), so its lateral part has the magnitude sqrt((mu N_k)^2 - F_x,k^2), and
with the ICR inside the wheelbase the lateral forces all resist the turn. Hence, for a uniform mu,

    g(mu) = sum_k |x_k| sqrt(max((mu N_k)^2 - F_x,k^2, 0)) = -sgn(omega) M_lat,      (*)

an increasing, concave function of mu from mu_0 = max_k |F_x,k| / N_k (where the wheel with the
largest longitudinal force carries no lateral force) on. Its root ``raw`` (bisection, 48 halvings
of [mu_0, ``MU_CAP``]) is the friction the measured moment proves. When g(mu_0) already exceeds
the moment (some wheel is not sliding), ``raw`` = mu_0, the bound the longitudinal forces prove
alone. Every departure from the model makes the moment smaller than (*) says (a wheel that grips,
the ICR outside the wheelbase, a lateral force that does not resist), so ``raw`` errs low: it is a
lower bound on the load-weighted friction, up to measurement errors. It is one number for the
robot: which wheel is slippery is not observable from these measurements.

**Excitation.** (*) holds while the robot turns: the filtered |omega| >= ``omega_min`` and the
moment resists the turn. Otherwise (standing still, driving straight, a yaw reversal) there is no
information and the estimate is held, not forgotten.

**Conservative.** The output mu_hat, updated at each control tick: quick to go down (a ``raw``
below mu_hat is taken at once), slow to go up (towards a higher ``raw`` at most ``rise_rate`` per
second), held without excitation, starting at ``mu_start`` (the caller's, the lowest friction the
limit knows: it assumes the worst until the robot proves better). A non-finite measurement makes
mu_hat NaN for good: the caller stops that robot.

One formulation: per-robot compiled functions looped over N robots by
:class:`FrictionEstimatorBatch` (``bind`` gives the per-physics-step call, ``update`` the per-tick
one); robot i's estimate does not depend on the batch.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ._bind import bind_kernel
from ._checks import batch_array, params_tuple, row_columns
from ._checks import nonnegative as _nonnegative
from ._checks import positive as _positive
from ._checks import readonly as _readonly
from ._jit import kernel
from ._pymath import py_max, py_min
from .errors import ControllerError

_BOOL = np.dtype(np.bool_)

__all__ = [
    "MU_CAP",
    "FrictionEstimateParams",
    "FrictionEstimatorBatch",
    "friction_from_moment",
    "lateral_moment_bound",
]

#: The highest friction coefficient the balance is solved for [-]; a moment that needs more is
#: taken as no information.
MU_CAP = 10.0
_HALVINGS = 48


@dataclass(frozen=True)
class FrictionEstimateParams:
    """Settings of the friction estimate (scenario values, ``[limits.friction_estimate]``).

    Attributes:
        filter_time: time constant of the low-pass on the yaw balance [s] (> 0): longer averages
            more noise, shorter follows a change sooner.
        omega_min: the excitation: the filtered |omega| from which the balance counts [rad/s]
            (>= 0). Below it the lateral slip is small against the longitudinal one and the
            estimate is held.
        rise_rate: the fastest rise of mu_hat [1/s] (> 0); it falls at once.
        mu_start: mu_hat at t = 0 [-] (> 0); None = the lowest friction the caller's limit knows
            (on the MuJoCo plant the ICR boundary table's lowest mu).
    """

    filter_time: float = 0.05
    omega_min: float = 0.3
    rise_rate: float = 0.1
    mu_start: float = 0.25

    def __post_init__(self) -> None:
        _positive("filter_time", self.filter_time)
        _nonnegative("omega_min", self.omega_min)
        _positive("rise_rate", self.rise_rate)
        _positive("mu_start", self.mu_start)
        if self.mu_start > MU_CAP:
            raise ControllerError(f"mu_start must be <= {MU_CAP}, got {self.mu_start!r}")


_F8 = np.float64
#: A robot's row of the batch's work array, named: the state (previous measurement, filtered
#: balance, estimate), then the parameters (settings, then the shared model), every field
#: float64. The kernels read the (n,) record view of the (n, N_WS) float array; ``state`` and
#: ``prm`` are its float views. Body frame; wheels in paper order (fl, rl, rr, fr).
ROW = np.dtype(
    [
        # state
        ("started", _F8),  # 0: no measurement yet, 1: one, 2: the balance is flowing
        ("bad", _F8),  # 1: a measurement was not finite (mu_hat NaN for good)
        ("omega", _F8),  # the last yaw rate [rad/s]
        ("w", _F8, (4,)),  # the last wheel speeds [rad/s]
        ("tau_d", _F8, (4,)),  # the wheel torques delivered over the coming step [N m]
        ("m_f", _F8),  # filtered lateral moment M_lat [N m]
        ("fx_f", _F8, (4,)),  # filtered longitudinal forces F_x,k [N]
        ("omega_f", _F8),  # filtered yaw rate [rad/s]
        ("mu_hat", _F8),  # the estimate [-]
        ("raw", _F8),  # the last tick's friction of the balance [-], NaN if not excited
        ("excited", _F8),  # 1: the last tick's balance counted
        # parameters: settings
        ("alpha", _F8),  # the filters' pole exp(-dt / filter_time) [-] (set at the first call)
        ("omega_min", _F8),  # the excitation [rad/s]
        ("rise_rate", _F8),  # the fastest rise of mu_hat [1/s]
        ("mu_start", _F8),  # mu_hat at the start [-]
        # parameters: the model
        ("inertia", _F8),  # yaw inertia I [kg m^2]
        ("r", _F8),  # wheel radius [m]
        ("tau_max", _F8),  # a motor's stall torque [N m]
        ("w0", _F8),  # its no-load speed [rad/s]
        ("j", _F8, (4,)),  # wheel spin inertias J_k [kg m^2]
        ("x", _F8, (4,)),  # wheel contact x_k [m]
        ("y", _F8, (4,)),  # wheel contact y_k [m]
        ("loads", _F8, (4,)),  # static loads N_k [N]
    ]
)
#: The float columns of the state and of the parameters in a row of ``ROW``.
N_STATE, N_WS = row_columns(ROW, "alpha")
N_PRM = N_WS - N_STATE


@kernel
def _g(mu, fx, p):  # type: ignore[no-untyped-def]
    """g(mu) of (*) with the filtered longitudinal forces fx (4,) and the model in p (a record
    of ``ROW``)."""
    s = 0.0
    loads, x = p.loads, p.x
    for k in range(4):
        n = loads[k]
        d = (mu * n) * (mu * n) - fx[k] * fx[k]
        if d > 0.0:
            s += abs(x[k]) * math.sqrt(d)
    return s


@kernel
def _solve(moment, fx, p):  # type: ignore[no-untyped-def]
    """The friction (*) proves from the resisting moment [N m] and fx (4,) [N]; NaN if none."""
    mu0 = 0.0
    loads = p.loads
    for k in range(4):
        mu0 = py_max(mu0, abs(fx[k]) / loads[k])
    if mu0 > MU_CAP:
        return math.nan
    if _g(mu0, fx, p) >= moment:
        return mu0
    if _g(MU_CAP, fx, p) < moment:
        return math.nan
    lo, hi = mu0, MU_CAP
    for _ in range(_HALVINGS):
        mid = 0.5 * (lo + hi)
        if _g(mid, fx, p) >= moment:
            hi = mid
        else:
            lo = mid
    return hi


@kernel
def _delivered(tau, w, p):  # type: ignore[no-untyped-def]
    """The torque a DC motor at its voltage limit delivers for the command tau at speed w."""
    t, w0 = p.tau_max, p.w0
    hi = py_min(t, t * (1.0 - w / w0))
    lo = py_max(-t, -t * (1.0 + w / w0))
    return py_min(py_max(tau, lo), hi)


@kernel
def _measure_one(i, imu, col, wheel_speed, tau_side, dt, rows):  # type: ignore[no-untyped-def]
    """One physics step of robot i: the balance over the last step into the filters, and the
    torques delivered over the coming one (``rows``: the (n,) records of ``ROW``)."""
    p = rows[i]
    om = imu[i, col]
    tl, tr = tau_side[i, 0], tau_side[i, 1]
    total = om + tl + tr
    for k in range(4):
        total += wheel_speed[i, k]
    if not math.isfinite(total):
        p.bad = 1.0
        return
    w_last, tau_d, fx_f = p.w, p.tau_d, p.fx_f
    if p.started != 0.0:
        # the first balance fills the filters (no start-up bias towards zero), later ones blend in
        al = p.alpha if p.started == 2.0 else 0.0
        be = 1.0 - al
        m_lon = 0.0
        j, y = p.j, p.y
        for k in range(4):
            fx = (tau_d[k] - j[k] * (wheel_speed[i, k] - w_last[k]) / dt) / p.r
            m_lon -= y[k] * fx
            fx_f[k] = al * fx_f[k] + be * fx
        m_lat = p.inertia * (om - p.omega) / dt - m_lon
        p.m_f = al * p.m_f + be * m_lat
        p.omega_f = al * p.omega_f + be * (0.5 * (om + p.omega))
        p.started = 2.0
    else:
        p.started = 1.0
    p.omega = om
    for k in range(4):
        w = wheel_speed[i, k]
        w_last[k] = w
        tau_d[k] = _delivered(0.5 * (tl if k < 2 else tr), w, p)


@kernel
def _measure_batch(imu, col, wheel_speed, tau_side, dt, active, rows):  # type: ignore[no-untyped-def]
    for i in range(rows.shape[0]):
        if active[i]:
            _measure_one(i, imu, col, wheel_speed, tau_side, dt, rows)


@kernel
def _update_batch(tick, active, rows):  # type: ignore[no-untyped-def]
    """The per-tick estimate of every active robot (module docstring: excitation, conservative)."""
    for i in range(rows.shape[0]):
        if not active[i]:
            continue
        p = rows[i]
        if p.bad != 0.0:
            p.mu_hat = math.nan
        mu = p.mu_hat
        omf = p.omega_f
        resisting = -p.m_f if omf > 0.0 else p.m_f
        raw = math.nan
        if abs(omf) >= p.omega_min and resisting > 0.0 and abs(omf) > 0.0:
            raw = _solve(resisting, p.fx_f, p)
        p.excited = 1.0 if raw == raw else 0.0
        p.raw = raw
        if raw == raw and mu == mu:
            p.mu_hat = raw if raw < mu else py_min(raw, mu + p.rise_rate * tick)


@kernel
def _bound_batch(mu, fx, rows, out):  # type: ignore[no-untyped-def]
    for i in range(mu.shape[0]):
        out[i] = _g(mu[i], fx[i], rows[i])


@kernel
def _solve_batch(moment, fx, rows, out):  # type: ignore[no-untyped-def]
    for i in range(moment.shape[0]):
        out[i] = _solve(moment[i], fx[i], rows[i])


class FrictionEstimatorBatch:
    """The friction estimates of N robots on one model (module docstring).

    Args:
        params: one :class:`FrictionEstimateParams` per robot.
        I: yaw inertia of the robot about its COM [kg m^2].
        wheel_x, wheel_y: the four wheel contacts in the body frame [m], paper order.
        r: wheel radius [m].  wheel_inertia: spin inertia J_i of each wheel with its rotor
            [kg m^2] (4 values, paper order, or one for all).
        loads: the static normal loads N_k [N] (> 0).
        tau_max: a motor's stall torque [N m].  no_load_speed: its no-load speed w0 [rad/s].
        (All read from the MJCF by the caller.)

    Attributes:
        n: number of robots.
        mu_hat: (n,) the estimate [-] (a read-only view; NaN after a non-finite measurement).
        raw: (n,) the last tick's friction of the balance (*) [-], NaN where not excited.
        excited: (n,) whether the last tick's balance counted (1.0) or not (0.0).
        state: (n, N_STATE), prm: (n, N_PRM) the float views of one (n, N_WS) work array, which
            the kernels read as n records of ``ROW``, by field name.
    """

    def __init__(
        self,
        params: Sequence[FrictionEstimateParams],
        *,
        I: float,  # noqa: E741 - the paper's symbol
        wheel_x: Sequence[float] | np.ndarray,
        wheel_y: Sequence[float] | np.ndarray,
        r: float,
        wheel_inertia: float | Sequence[float] | np.ndarray,
        loads: Sequence[float] | np.ndarray,
        tau_max: float,
        no_load_speed: float,
    ) -> None:
        params = params_tuple(params, FrictionEstimateParams)
        self.params = params
        self.n = n = len(params)
        model = {
            "inertia": _positive("I", I),
            "r": _positive("r", r),
            "tau_max": _positive("tau_max", tau_max),
            "w0": _positive("no_load_speed", no_load_speed),
        }
        for name, v, field in (
            ("wheel_inertia", np.broadcast_to(np.asarray(wheel_inertia, dtype=float), (4,)), "j"),
            ("wheel_x", wheel_x, "x"),
            ("wheel_y", wheel_y, "y"),
            ("loads", loads, "loads"),
        ):
            a = np.asarray(v, dtype=float)
            if a.shape != (4,) or not np.all(np.isfinite(a)):
                raise ControllerError(f"{name} must be 4 finite numbers, got {a.tolist()}")
            model[field] = a
        if np.any(model["loads"] <= 0):
            raise ControllerError(f"loads must be > 0, got {model['loads'].tolist()}")
        if np.any(model["j"] < 0):
            raise ControllerError(f"wheel_inertia must be >= 0, got {model['j'].tolist()}")
        self._ws = np.zeros((n, N_WS))
        self.state = self._ws[:, :N_STATE]
        self.prm = self._ws[:, N_STATE:]
        self._rows = rows = self._ws.view(ROW).reshape(n)  # the same memory, named
        for row, prm in zip(rows, params, strict=True):
            row["omega_min"], row["rise_rate"] = prm.omega_min, prm.rise_rate
            row["mu_start"] = prm.mu_start
            for field, v in model.items():
                row[field] = v
        self.reset()

    def reset(self) -> None:
        """Every robot back to its start: mu_hat = mu_start, the filters empty (and the step dt
        free to be set again by the next call)."""
        self._dt: float | None = None
        rows = self._rows
        self.state[:] = 0.0
        rows["mu_hat"] = rows["mu_start"]
        rows["raw"] = np.nan

    @property
    def mu_hat(self) -> np.ndarray:
        """(n,) the estimate [-] (read-only view)."""
        return _readonly(self._rows["mu_hat"])

    @property
    def raw(self) -> np.ndarray:
        """(n,) the last tick's friction of the balance [-], NaN where not excited (read-only)."""
        return _readonly(self._rows["raw"])

    @property
    def excited(self) -> np.ndarray:
        """(n,) 1.0 where the last tick's balance counted, else 0.0 (read-only view)."""
        return _readonly(self._rows["excited"])

    def _check(
        self,
        imu: np.ndarray,
        col: int,
        wheel_speed: np.ndarray,
        tau_side: np.ndarray,
        dt: float,
        active: np.ndarray,
    ) -> float:
        n = self.n
        if type(imu) is not np.ndarray or imu.ndim != 2 or imu.shape[0] != n:
            raise ControllerError(f"imu must be a numpy array of {n} rows")
        batch_array("imu", imu, imu.shape)
        if isinstance(col, bool) or not isinstance(col, int) or not 0 <= col < imu.shape[1]:
            raise ControllerError(
                f"the yaw-rate column must be in [0, {imu.shape[1]}), got {col!r}"
            )
        batch_array("wheel_speed", wheel_speed, (n, 4))
        batch_array("tau_side", tau_side, (n, 2))
        batch_array("active", active, (n,), _BOOL)
        dt = _positive("dt", dt)
        if self._dt is None:
            self._dt = dt
            # the filters' pole: exact discretisation of x' = (u - x) / T over one step
            self._rows["alpha"] = [math.exp(-dt / p.filter_time) for p in self.params]
        elif dt != self._dt:
            raise ControllerError(f"dt must stay {self._dt} s between resets, got {dt}")
        return dt

    def step(
        self,
        imu: np.ndarray,
        col: int,
        wheel_speed: np.ndarray,
        tau_side: np.ndarray,
        dt: float,
        active: np.ndarray,
    ) -> None:
        """One physics step of the active robots.

        Args:
            imu: (n, K) rows holding each robot's yaw rate omega [rad/s] (body z) in column ``col``
                (e.g. MuJoCo's sensordata with the gyro's z).
            col: that column.
            wheel_speed: (n, 4) wheel speeds [rad/s], paper order, positive rolls forward.
            tau_side: (n, 2) the side torques (tau_L, tau_R) [N m] commanded for the coming step.
            dt: the physics step [s] (the same at every call).
            active: (n,) bool.

        Raises:
            ControllerError: arrays of the wrong shape or dtype, a bad column, dt not > 0.
        """
        dt = self._check(imu, col, wheel_speed, tau_side, dt, active)
        _measure_batch(imu, col, wheel_speed, tau_side, dt, active, self._rows)

    @property
    def records(self) -> np.ndarray:
        """(n,) the robots' records of ``ROW`` (state, gains, diagnostics): the memory the
        per-step measurement kernel ``_measure_batch`` reads and writes."""
        return self._rows

    def bind(
        self,
        imu: np.ndarray,
        col: int,
        wheel_speed: np.ndarray,
        tau_side: np.ndarray,
        dt: float,
        active: np.ndarray,
    ) -> Callable[[], object]:
        """:meth:`step` with its arguments checked once: the returned callable runs one physics
        step on the arrays' contents at call time (one kernel call)."""
        dt = self._check(imu, col, wheel_speed, tau_side, dt, active)
        return bind_kernel(_measure_batch, imu, col, wheel_speed, tau_side, dt, active, self._rows)

    def update(self, tick: float, active: np.ndarray) -> None:
        """The control tick: each active robot's mu_hat from its filtered balance.

        Args:
            tick: time since the last update [s] (> 0): the rise allowed is rise_rate * tick.
            active: (n,) bool.
        """
        batch_array("active", active, (self.n,), _BOOL)
        _update_batch(_positive("tick", tick), active, self._rows)

    # -- the model, for tests and studies ---------------------------------------------------

    def lateral_moment(self, mu: np.ndarray, fx: np.ndarray) -> np.ndarray:
        """(n,) g(mu) of (*) [N m] for mu (n,) [-] and longitudinal forces fx (n, 4) [N]."""
        mu = batch_array("mu", np.ascontiguousarray(mu, dtype=float), (self.n,))
        fx = batch_array("fx", np.ascontiguousarray(fx, dtype=float), (self.n, 4))
        out = np.empty(self.n)
        _bound_batch(mu, fx, self._rows, out)
        return out

    def solve(self, moment: np.ndarray, fx: np.ndarray) -> np.ndarray:
        """(n,) the friction (*) proves from the resisting moment (n,) [N m] and fx (n, 4) [N]
        (NaN where none below ``MU_CAP``)."""
        moment = batch_array("moment", np.ascontiguousarray(moment, dtype=float), (self.n,))
        fx = batch_array("fx", np.ascontiguousarray(fx, dtype=float), (self.n, 4))
        out = np.empty(self.n)
        _solve_batch(moment, fx, self._rows, out)
        return out


def lateral_moment_bound(
    mu: float, fx: Sequence[float], loads: Sequence[float], wheel_x: Sequence[float]
) -> float:
    """g(mu) = sum_k |x_k| sqrt(max((mu N_k)^2 - F_x,k^2, 0)) [N m] (module docstring, (*)): the
    largest lateral yaw moment four sliding wheels of friction mu can carry beside their
    longitudinal forces F_x,k [N], loads N_k [N] at body x_k [m]."""
    s = 0.0
    for f, n, x in zip(fx, loads, wheel_x, strict=True):
        d = (mu * n) ** 2 - f * f
        if d > 0.0:
            s += abs(x) * math.sqrt(d)
    return s


def friction_from_moment(
    moment: float, fx: Sequence[float], loads: Sequence[float], wheel_x: Sequence[float]
) -> float:
    """The root mu >= max |F_x,k| / N_k of g(mu) = moment (scipy's brentq; a reference for the
    kernel's bisection), mu_0 when g(mu_0) >= moment, NaN when g(MU_CAP) < moment."""
    from scipy.optimize import brentq

    mu0 = max(abs(f) / n for f, n in zip(fx, loads, strict=True))
    if lateral_moment_bound(mu0, fx, loads, wheel_x) >= moment:
        return mu0
    if lateral_moment_bound(MU_CAP, fx, loads, wheel_x) < moment:
        return math.nan
    return float(
        brentq(lambda m: lateral_moment_bound(m, fx, loads, wheel_x) - moment, mu0, MU_CAP,
               xtol=1e-15, rtol=4 * np.finfo(float).eps)
    )  # fmt: skip
