"""Velocity limitation by scaling of signals and time (Sec. III.D).

A kinematic command (omega, v_x) is multiplied by one factor s in (0, 1], the largest that keeps

- |s v_x| <= v_max,
- |s omega| <= omega_max,
- |s (v_x +- c omega)| / r <= wheel_speed_max (the no-slip wheel speeds of each side),
- s^2 |v_x omega| <= a_max (the lateral-acceleration bound of Proposition 1, corrected (13)),

and the whole closed loop (reference clock, oscillator, filter) runs on the scaled time tau with
d tau / dt = s. Because every rate of the closed loop is multiplied by the same s, the closed-loop
path as a function of tau is the unscaled one: the motion is slowed down, not distorted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from controllers._checks import positive as _positive
from controllers.errors import ControllerError

__all__ = [
    "RateLimits",
    "VelocityLimits",
    "a_max_from_friction",
    "rate_limited_factor",
    "scale_factor",
]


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
    s = 1.0
    av = abs(v_x)
    aw = abs(omega)
    if av * s > limits.v_max:
        s = limits.v_max / av
    if aw * s > limits.omega_max:
        s = limits.omega_max / aw
    cw = limits.c * aw
    wheel = (av + cw) / limits.r  # max(|v + c w|, |v - c w|) = |v| + c |w|
    if wheel * s > limits.wheel_speed_max:
        s = limits.wheel_speed_max / wheel
    p = av * aw
    if p * s * s > limits.a_max:
        s = math.sqrt(limits.a_max / p)
    return s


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
    limits = (rates.alpha_max, rates.accel_max)
    u = (omega, v_x)
    if du_dtau is not None:
        for d, lim in zip(du_dtau, limits, strict=True):
            if not math.isfinite(d):
                raise ControllerError(f"rate_limited_factor: du_dtau = {du_dtau!r} not finite")
            if abs(d) * s * s > lim:
                s = math.sqrt(lim / abs(d))
    h = (limits[0] * dt, limits[1] * dt)
    lo, hi = 0.0, s
    feasible = True
    for ui, pi, hi_ in zip(u, prev, h, strict=True):
        if ui == 0.0:
            feasible &= abs(pi) <= hi_
            continue
        a, b = (pi - hi_) / ui, (pi + hi_) / ui
        if a > b:
            a, b = b, a
        lo, hi = max(lo, a), min(hi, b)
    if feasible and hi > 0.0 and hi >= lo:
        return hi, True

    def worst(x: float) -> float:
        return max(abs(x * ui - pi) / hi_ for ui, pi, hi_ in zip(u, prev, h, strict=True))

    floor = 0.01 * s
    cands = [floor, s]
    terms = [(ui / hi_, pi / hi_) for ui, pi, hi_ in zip(u, prev, h, strict=True)]
    for k, (ak, bk) in enumerate(terms):
        if ak != 0.0:
            cands.append(bk / ak)  # this channel's step is zero
        for aj, bj in terms[k + 1 :]:
            for sign in (1.0, -1.0):  # |ak x - bk| = |aj x - bj| at a crossing
                den = ak - sign * aj
                if den != 0.0:
                    cands.append((bk - sign * bj) / den)
    best = max(
        (c for c in cands if floor <= c <= s),
        key=lambda c: (-worst(c), c),
    )
    return best, False
