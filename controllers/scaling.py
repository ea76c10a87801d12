"""Velocity limitation by scaling of signals and time (Sec. III.D).

A kinematic command (omega, v_x) is multiplied by one factor s in (0, 1], the largest that keeps

- |s v_x| <= v_max,
- |s omega| <= omega_max,
- |s (v_x +- c omega)| / r <= wheel_speed_max (the no-slip wheel speeds of each side),
- s^2 |v_x omega| <= a_max (the lateral-acceleration bound of Proposition 1, corrected (13)),

and the whole closed loop (reference clock, oscillator, filter) runs on the scaled time tau with
d tau / dt = s. Because every rate of the closed loop is multiplied by the same s, the closed-loop
path as a function of tau is the unscaled one: the motion is slowed down, not distorted.

One formulation: :func:`scale_one` and :func:`rate_one` are the compiled per-robot kernels (a
caller's own kernel, ``ssmr_mj.command``, calls them per robot);
:func:`scale_factors` and :func:`rate_limited_factors` loop them over N robots (limits packed in
(N, 6) and (N, 2) arrays, columns :data:`LIMITS` and :data:`RATES`), :func:`scale_factor` and
:func:`rate_limited_factor` call them for one robot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._checks import batch_array
from ._checks import positive as _positive
from ._jit import kernel
from ._pymath import py_max, py_min
from .errors import ControllerError

_BOOL = np.dtype(np.bool_)

__all__ = [
    "LIMITS",
    "RATES",
    "RateLimits",
    "VelocityLimits",
    "a_max_from_friction",
    "pack_limits",
    "pack_rates",
    "rate_limited_factor",
    "rate_limited_factors",
    "rate_one",
    "scale_factor",
    "scale_factors",
    "scale_one",
]

#: Columns of packed velocity limits (N, 6) (the fields of VelocityLimits). a_max may be rewritten
#: per tick by the caller (a friction-aware limit): it is a plain array.
LIMITS = ("v_max", "omega_max", "wheel_speed_max", "a_max", "c", "r")
#: Columns of packed rate limits (N, 2) (the channel order (omega, v_x) of the command).
RATES = ("alpha_max", "accel_max")


@dataclass(frozen=True)
class VelocityLimits:
    """The limits the scaling keeps (all finite and > 0).

    Attributes:
        v_max: forward-speed limit |v_x| [m/s], body x.
        omega_max: yaw-rate limit |omega| [rad/s].
        wheel_speed_max: wheel spin limit [rad/s] on (v_x +- c omega) / r.
        a_max: limit on |v_x omega| [m/s^2] (see :func:`a_max_from_friction`).
        c: half track [m] (from the model).
        r: wheel radius [m] (from the model).
    """

    v_max: float
    omega_max: float
    wheel_speed_max: float
    a_max: float
    c: float
    r: float

    def __post_init__(self) -> None:
        for name in ("v_max", "omega_max", "wheel_speed_max", "a_max", "c", "r"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))

    def violations(self, omega: float, v_x: float, tol: float = 0.0) -> list[str]:
        """Names of the limits (omega [rad/s], v_x [m/s]) exceeds by more than ``tol`` (rel.)."""
        f = 1.0 + tol
        out = []
        if abs(v_x) > self.v_max * f:
            out.append("v_max")
        if abs(omega) > self.omega_max * f:
            out.append("omega_max")
        w = max(abs(v_x + self.c * omega), abs(v_x - self.c * omega)) / self.r
        if w > self.wheel_speed_max * f:
            out.append("wheel_speed_max")
        if abs(v_x * omega) > self.a_max * f:
            out.append("a_max")
        return out


def a_max_from_friction(
    mu: Sequence[float], g: float, a: float, b: float, safety: float = 1.0
) -> float:
    """The |v_x omega| bound of Proposition 1 with the corrected (13), times a safety factor.

    (g / 2) sum_i gamma_i mu_i * safety [m/s^2], gamma = (b, a, a, b) / (a + b) (14): the
    static loads are N_i = gamma_i m g / 2, so sum(mu_i N_i) / m = (g/2) sum(gamma_i mu_i), which
    is mu g for a uniform mu (the printed (13) is twice that).

    Args:
        mu: friction coefficients of the wheels 1 FL, 2 RL, 3 RR, 4 FR [-] (> 0).
        g: gravity [m/s^2] (> 0).
        a: COM to front axle [m] (> 0).
        b: COM to rear axle [m] (> 0).
        safety: factor in (0, 1] [-]; MuJoCo's soft contacts lose the ICR bound earlier than the
            ideal Coulomb model, so the bound should be measured and this factor set from it.

    Raises:
        ControllerError: naming the bad argument.
    """
    if len(mu) != 4:
        raise ControllerError(f"mu must have 4 entries (wheels 1..4), got {len(mu)}")
    m = [_positive(f"mu[{i}]", x) for i, x in enumerate(mu)]
    g = _positive("g", g)
    a = _positive("a", a)
    b = _positive("b", b)
    safety = _positive("safety", safety)
    if safety > 1.0:
        raise ControllerError(f"safety must be in (0, 1], got {safety!r}")
    gam = (b, a, a, b)
    return 0.5 * g * sum(gi * mi for gi, mi in zip(gam, m, strict=True)) / (a + b) * safety


@kernel
def scale_one(omega, v_x, v_max, omega_max, wheel_speed_max, a_max, c, r):  # type: ignore[no-untyped-def]
    """The largest s in (0, 1] with s (omega, v_x) inside the limits: :func:`scale_factor` as a
    compiled kernel of one robot, for other kernels (nothing checked: omega [rad/s] and v_x [m/s],
    body frame, finite; the limits as the columns :data:`LIMITS`, in their units)."""
    s = 1.0
    av = abs(v_x)
    aw = abs(omega)
    if av * s > v_max:
        s = v_max / av
    if aw * s > omega_max:
        s = omega_max / aw
    cw = c * aw
    wheel = (av + cw) / r  # max(|v + c w|, |v - c w|) = |v| + c |w|
    if wheel * s > wheel_speed_max:
        s = wheel_speed_max / wheel
    p = av * aw
    if p * s * s > a_max:
        s = math.sqrt(a_max / p)
    return s


@kernel
def _scale_batch(omega, v_x, limits, active, out):  # type: ignore[no-untyped-def]
    """scale_one for every active robot; returns the first active robot with a non-finite
    command (nothing written then), -1 if none."""
    n = omega.shape[0]
    for i in range(n):
        if active[i] and not math.isfinite(omega[i] + v_x[i]):
            return i
    for i in range(n):
        if active[i]:
            lim = limits[i]
            out[i] = scale_one(omega[i], v_x[i], lim[0], lim[1], lim[2], lim[3], lim[4], lim[5])
    return -1


def pack_limits(limits: Sequence[VelocityLimits]) -> np.ndarray:
    """The limits of N robots as an (N, 6) array, columns :data:`LIMITS`."""
    limits = tuple(limits)
    for i, lim in enumerate(limits):
        if not isinstance(lim, VelocityLimits):
            raise ControllerError(f"limits[{i}] must be VelocityLimits, got {type(lim).__name__}")
    return np.array([[getattr(lim, f) for f in LIMITS] for lim in limits], dtype=float).reshape(
        -1, len(LIMITS)
    )


def scale_factor(omega: float, v_x: float, limits: VelocityLimits) -> float:
    """The largest s in (0, 1] with s (omega, v_x) inside ``limits``.

    Args:
        omega: commanded yaw rate [rad/s].
        v_x: commanded forward speed [m/s], body x.
        limits: the limits.

    Returns:
        s = min(1, v_max/|v_x|, omega_max/|omega|, r w_max/|v_x +- c omega|,
        sqrt(a_max/|v_x omega|)) [-] (terms with a zero denominator are absent).

    Raises:
        ControllerError: if omega or v_x is not finite.
    """
    if not math.isfinite(omega + v_x):
        raise ControllerError(f"scale_factor: omega = {omega!r}, v_x = {v_x!r} must be finite")
    lim = limits
    return scale_one(
        float(omega), float(v_x), lim.v_max, lim.omega_max, lim.wheel_speed_max, lim.a_max,
        lim.c, lim.r,
    )  # fmt: skip


def scale_factors(
    omega: np.ndarray, v_x: np.ndarray, limits: np.ndarray, active: np.ndarray, out: np.ndarray
) -> None:
    """:func:`scale_factor` of every active robot: omega [rad/s], v_x [m/s] (N,), limits (N, 6)
    (:func:`pack_limits`), active (N,) bool; writes out (N,) (inactive robots untouched).

    Raises:
        ControllerError: arrays of the wrong shape, or an active robot's command not finite.
    """
    n = len(omega) if isinstance(omega, np.ndarray) else -1
    batch_array("omega", omega, (n,))
    batch_array("v_x", v_x, (n,))
    batch_array("limits", limits, (n, len(LIMITS)))
    batch_array("active", active, (n,), _BOOL)
    batch_array("out", out, (n,))
    i = _scale_batch(omega, v_x, limits, active, out)
    if i >= 0:
        raise ControllerError(
            f"scale_factor: robot {i}: omega = {float(omega[i])!r}, v_x = {float(v_x[i])!r} "
            "must be finite"
        )


@dataclass(frozen=True)
class RateLimits:
    """Limits on how fast the scaled command s (omega, v_x) may change.

    The kinematic law can demand a velocity step (from rest, at the start, it does) and, with its
    oscillator running at |Omega| up to ~10 rad/s, reversals faster than the tyres' traction can
    follow: the front wheels spin up, the torque layer lags and the ICR swings out of the
    wheelbase. The same time scaling that keeps the velocities in bounds also bounds their rate.
    With the scaled command eta(t) = s u(tau), d eta/dt = s' u + s^2 du/dtau: the second term is
    kept below the limits by s <= sqrt(limit / |du/dtau|) (as a_max bounds s^2 |v_x omega|), the
    first by the step bound of :func:`rate_limited_factor`. A smaller s slows the closed loop's
    clock, so the path in tau is kept.

    Attributes:
        accel_max: limit on |d(s v_x)/dt| [m/s^2], body x.
        alpha_max: limit on |d(s omega)/dt| [rad/s^2].
    """

    accel_max: float
    alpha_max: float

    def __post_init__(self) -> None:
        for name in ("accel_max", "alpha_max"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))


@kernel
def _worst(x, omega, v_x, p0, p1, h0, h1):  # type: ignore[no-untyped-def]
    """The larger normalised step max_i |x u_i - p_i| / h_i."""
    return py_max(abs(x * omega - p0) / h0, abs(x * v_x - p1) / h1)


@kernel
def rate_one(s, omega, v_x, p0, p1, alpha_max, accel_max, dt, d0, d1, has_du):  # type: ignore[no-untyped-def]
    """(s', met) of :func:`rate_limited_factor` as a compiled kernel of one robot, for other
    kernels (nothing checked: the caller's): s in (0, 1]; the raw command (omega [rad/s], v_x
    [m/s]) and the previous held one (p0, p1), body frame; the limits alpha_max [rad/s^2] and
    accel_max [m/s^2] (:data:`RATES`); the tick dt [s]; d(omega, v_x)/d tau (d0, d1) when
    ``has_du``."""
    if has_du:  # s^2 |du/dtau| <= limit per channel
        if abs(d0) * s * s > alpha_max:
            s = math.sqrt(alpha_max / abs(d0))
        if abs(d1) * s * s > accel_max:
            s = math.sqrt(accel_max / abs(d1))
    h0 = alpha_max * dt
    h1 = accel_max * dt
    lo, hi = 0.0, s
    feasible = True
    if omega == 0.0:
        feasible &= abs(p0) <= h0
    else:
        a, b = (p0 - h0) / omega, (p0 + h0) / omega
        if a > b:
            a, b = b, a
        lo, hi = py_max(lo, a), py_min(hi, b)
    if v_x == 0.0:
        feasible &= abs(p1) <= h1
    else:
        a, b = (p1 - h1) / v_x, (p1 + h1) / v_x
        if a > b:
            a, b = b, a
        lo, hi = py_max(lo, a), py_min(hi, b)
    if feasible and hi > 0.0 and hi >= lo:
        return hi, True
    # no s' meets both: minimise the larger normalised step over [s/100, s] at its breakpoints
    floor = 0.01 * s
    a0, b0 = omega / h0, p0 / h0
    a1, b1 = v_x / h1, p1 / h1
    cands = np.empty(6)
    cands[0], cands[1] = floor, s
    nc = 2
    if a0 != 0.0:
        cands[nc] = b0 / a0  # this channel's step is zero
        nc += 1
    for sign in (1.0, -1.0):  # |a0 x - b0| = |a1 x - b1| at a crossing
        den = a0 - sign * a1
        if den != 0.0:
            cands[nc] = (b0 - sign * b1) / den
            nc += 1
    if a1 != 0.0:
        cands[nc] = b1 / a1
        nc += 1
    best = math.nan
    best_key = math.nan
    found = False
    for k in range(nc):  # max over the candidates of (-worst, c), the first maximal one
        c = cands[k]
        if not (floor <= c <= s):
            continue
        key = -_worst(c, omega, v_x, p0, p1, h0, h1)
        if not found or key > best_key or (key == best_key and c > best):
            best, best_key, found = c, key, True
    return best, False


@kernel
def _rate_batch(s, omega, v_x, prev, rates, dt, du, has_du, active, out_s, out_met):  # type: ignore[no-untyped-def]
    """rate_one for every active robot; returns (-1, 0), or (robot, 1) for s outside (0, 1],
    (robot, 2) for a non-finite du_dtau (nothing written then)."""
    n = s.shape[0]
    for i in range(n):
        if active[i]:
            if not (0.0 < s[i] <= 1.0):
                return i, 1
            if has_du[i] and not (math.isfinite(du[i, 0]) and math.isfinite(du[i, 1])):
                return i, 2
    for i in range(n):
        if active[i]:
            r = rate_one(
                s[i], omega[i], v_x[i], prev[i, 0], prev[i, 1], rates[i, 0], rates[i, 1], dt,
                du[i, 0], du[i, 1], has_du[i],
            )  # fmt: skip
            out_s[i], out_met[i] = r
    return -1, 0


def pack_rates(rates: Sequence[RateLimits]) -> np.ndarray:
    """The rate limits of N robots as an (N, 2) array, columns :data:`RATES`."""
    rates = tuple(rates)
    for i, r in enumerate(rates):
        if not isinstance(r, RateLimits):
            raise ControllerError(f"rates[{i}] must be RateLimits, got {type(r).__name__}")
    return np.array([[r.alpha_max, r.accel_max] for r in rates], dtype=float).reshape(-1, 2)


def rate_limited_factor(
    s: float,
    omega: float,
    v_x: float,
    prev: tuple[float, float],
    rates: RateLimits,
    dt: float,
    du_dtau: tuple[float, float] | None = None,
) -> tuple[float, bool]:
    """The largest s' in (0, s] whose command s' (omega, v_x) keeps ``rates``.

    First, with the law's rates in tau ``du_dtau`` = (d omega/d tau, d v_x/d tau) (e.g. a backward
    difference over the last tick), s' <= sqrt(limit / |du/dtau|) per channel. Then the step from
    ``prev``: each channel u with previous scaled value p and step bound h = limit * dt admits
    the s' with |s' u - p| <= h, an interval (s' -> s' u is linear); s' is the top of the
    intersection of both intervals with (0, s].

    When that intersection is empty (the law reverses a command faster than the bound, or the two
    channels ask for different s'), no single s' meets both: s' then minimises the larger
    normalised step max_i |s' u_i - p_i| / h_i over [s/100, s] (a convex piecewise-linear
    function: the optimum is at a breakpoint), and ``False`` is returned so the caller can count
    the tick. The velocity limits hold in every case (s' <= s).

    Args:
        s: the velocity-limited factor in (0, 1] (from :func:`scale_factor`).
        omega: the law's yaw-rate command [rad/s] (unscaled).
        v_x: the law's forward-speed command [m/s] (unscaled), body x.
        prev: the previous tick's scaled command (omega [rad/s], v_x [m/s]).
        rates: the rate limits.
        dt: time since the previous tick [s] (> 0).
        du_dtau: the law's (d omega/d tau [rad/s^2], d v_x/d tau [m/s^2]); None skips that part.

    Returns:
        (s', met): s' in (0, s] [-] and whether both bounds are met.
    """
    if not (0.0 < s <= 1.0):
        raise ControllerError(f"rate_limited_factor: s must be in (0, 1], got {s!r}")
    dt = _positive("dt", dt)
    if du_dtau is None:
        d0 = d1 = 0.0
    else:
        d0, d1 = du_dtau
        if not (math.isfinite(d0) and math.isfinite(d1)):
            raise ControllerError(f"rate_limited_factor: du_dtau = {du_dtau!r} not finite")
    p0, p1 = prev
    s2, met = rate_one(
        float(s), float(omega), float(v_x), float(p0), float(p1), rates.alpha_max,
        rates.accel_max, dt, float(d0), float(d1), du_dtau is not None,
    )  # fmt: skip
    return s2, bool(met)


def rate_limited_factors(
    s: np.ndarray,
    omega: np.ndarray,
    v_x: np.ndarray,
    prev: np.ndarray,
    rates: np.ndarray,
    dt: float,
    du_dtau: np.ndarray,
    has_du: np.ndarray,
    active: np.ndarray,
    out_s: np.ndarray,
    out_met: np.ndarray,
) -> None:
    """:func:`rate_limited_factor` of every active robot.

    Args:
        s: (N,) velocity-limited factors in (0, 1].
        omega, v_x: (N,) the laws' commands [rad/s], [m/s] (unscaled).
        prev: (N, 2) the previous tick's scaled (omega, v_x).
        rates: (N, 2) rate limits, columns :data:`RATES` (:func:`pack_rates`).
        dt: time since the previous tick [s] (> 0).
        du_dtau: (N, 2) the laws' (d omega/d tau, d v_x/d tau); read where has_du.
        has_du: (N,) bool, False where there is no previous tick (du_dtau skipped).
        active: (N,) bool.
        out_s: (N,) s'; out_met: (N,) bool, both bounds met (inactive robots untouched).

    Raises:
        ControllerError: arrays of the wrong shape, dt <= 0, an active robot's s outside (0, 1]
            or a non-finite du_dtau where has_du.
    """
    n = len(s) if isinstance(s, np.ndarray) else -1
    for name, a in (("s", s), ("omega", omega), ("v_x", v_x), ("out_s", out_s)):
        batch_array(name, a, (n,))
    for name, a in (("prev", prev), ("rates", rates), ("du_dtau", du_dtau)):
        batch_array(name, a, (n, 2))
    for name, a in (("has_du", has_du), ("active", active), ("out_met", out_met)):
        batch_array(name, a, (n,), _BOOL)
    dt = _positive("dt", dt)
    i, code = _rate_batch(s, omega, v_x, prev, rates, dt, du_dtau, has_du, active, out_s, out_met)
    if i >= 0:
        if code == 1:
            raise ControllerError(
                f"rate_limited_factor: robot {i}: s must be in (0, 1], got {float(s[i])!r}"
            )
        raise ControllerError(
            f"rate_limited_factor: robot {i}: du_dtau = {du_dtau[i].tolist()} not finite"
        )
