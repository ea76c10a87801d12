"""The paper's plants' compiled kernels: Moreau's step of the lateral dynamics (12) with Coulomb
friction (10), the exact SE(2) step, and the batch step, command and measurement of N robots."""

from __future__ import annotations

import math

import numpy as np

from ssmr_mj.controllers._jit import kernel

from ..friction.terrain import wheel_point
from ..plant_base import (
    icr_x,
    measured_ok,
    rolling_speeds,
)

# --------------------------------------------------------------------------------------------
# The two numerical building blocks, per robot (kernels)
# --------------------------------------------------------------------------------------------


@kernel
def moreau_step(v_y, omega, v_x, h, m, wheel_x, f_max, f):
    """One Moreau step of (12) with (10) (see :func:`lateral_step`); writes f, returns v+."""
    n = wheel_x.shape[0]
    u = v_y - h * v_x * omega  # free velocity: the step without friction
    k_of_m = h / m
    # the breakpoints s_i = -omega x_i (v+ at which wheel i has v_yi+ = 0), visited in ascending
    # order with ties merged; a tie group is represented by its first wheel's value
    last = 0.0
    for rnd in range(n):
        j_best = -1
        s_k = 0.0
        for j in range(n):
            s_j = -(omega * wheel_x[j])
            if rnd > 0 and not s_j > last:
                continue
            if j_best < 0 or s_j < s_k:
                j_best, s_k = j, s_j
        if j_best < 0:
            break
        last = s_k
        b_k = a_k = g_k = 0.0
        for i in range(n):
            s_i = -(omega * wheel_x[i])
            if s_i < s_k:
                b_k += f_max[i]
            elif s_i > s_k:
                a_k += f_max[i]
            else:
                g_k += f_max[i]
        # g(v) = v - u + (h/m) sum_i f_max_i Sgn(v - s_i), monotone; its value set at s_k:
        base = (s_k - u) + k_of_m * (b_k - a_k)
        if base + k_of_m * g_k < 0.0:
            continue  # root lies above s_k
        if base - k_of_m * g_k <= 0.0:
            # stick: v+ = s_k; the group's sign sigma in [-1, 1] closes the inclusion
            sigma = -base / k_of_m / g_k if g_k > 0.0 else 0.0
            sigma = sigma if sigma > -1.0 else -1.0  # only round-off can push it outside
            sigma = sigma if sigma < 1.0 else 1.0
            v_plus = s_k
        else:
            # slip in the open segment just below s_k: groups >= k have v_yi+ < 0
            sigma = -1.0
            v_plus = u - k_of_m * (b_k - a_k - g_k)
        for i in range(n):
            s_i = -(omega * wheel_x[i])
            f[i] = -f_max[i] if s_i < s_k else (f_max[i] if s_i > s_k else -sigma * f_max[i])
        return v_plus
    # slip above every breakpoint: all v_yi+ > 0
    total = 0.0
    for i in range(n):
        total += f_max[i]
        f[i] = -f_max[i]
    return u - k_of_m * total


def lateral_step(
    v_y: float,
    omega: float,
    v_x: float,
    h: float,
    m: float,
    wheel_x: np.ndarray,
    f_max: np.ndarray,
) -> tuple[float, np.ndarray]:
    """One Moreau (backward Euler, set-valued sign) step of the lateral dynamics (12) with (10).

    Solves exactly, for ``v+``, the monotone piecewise-linear inclusion

        m (v+ - v_y) / h + m v_x omega  in  -sum_i f_max_i Sgn(v+ + omega x_i),

    with ``Sgn`` the set-valued sign (``Sgn(0) = [-1, 1]``). The solution is unique; it is found by
    scanning the breakpoints ``v+ = -omega x_i`` in increasing order.

    Args:
        v_y: lateral velocity at the start of the step [m/s], body frame.
        omega: yaw rate held over the step [rad/s].
        v_x: longitudinal velocity held over the step [m/s], body frame.
        h: step length [s], > 0.
        m: mass [kg], > 0.
        wheel_x: body-frame x of each wheel contact [m], shape (k,).
        f_max: Coulomb force limit mu_i N_i of each wheel [N], shape (k,), >= 0.

    Returns:
        ``(v_plus, f)``: the lateral velocity at the end of the step [m/s] and each wheel's lateral
        friction force F_ryi [N] (body frame, +y) over the step, with ``f_i v_yi+ <= 0`` and
        ``|f_i| <= f_max_i``. Where a group of wheels at the same x sticks (``v_yi+ = 0``), their
        common reaction is shared in proportion to ``f_max_i``.
    """
    xs = np.ascontiguousarray(wheel_x, dtype=float).ravel()
    fm = np.ascontiguousarray(f_max, dtype=float).ravel()
    f = np.zeros(xs.shape[0])
    v_plus = moreau_step(float(v_y), float(omega), float(v_x), float(h), float(m), xs, fm, f)
    return float(v_plus), f


@kernel
def _sinc(x):
    """sin(x)/x; its Taylor series below |x| = 1e-4 (truncation error < 1e-18)."""
    if abs(x) < 1e-4:
        return 1.0 - x * x / 6.0
    return math.sin(x) / x


@kernel
def _py_square(v, h):
    """v ** 2 as Python's float power rounds it: libm's pow(v, 2.0), which differs from v * v in
    the last bit for ~0.1 % of v (kept so that the plant's trajectories stay those of its former
    Python formulation bit for bit). The exponent 2.0 + 0.0 * h (h finite) is opaque to the
    compiler, which would otherwise replace pow(v, 2.0) by v * v."""
    return v ** (2.0 + 0.0 * h)


@kernel
def se2_exp(theta, x, y, omega, v_x, v_y, h, out):
    """Pose (theta, X, Y) after holding the body twist (omega, v_x, v_y) for h, into out (3,)."""
    phi = omega * h
    s1 = _sinc(phi)  # sin(phi)/phi
    s2 = 0.5 * phi * _py_square(_sinc(0.5 * phi), h)  # (1 - cos(phi))/phi
    dx = h * (s1 * v_x - s2 * v_y)  # displacement in the body frame at the start of the step
    dy = h * (s2 * v_x + s1 * v_y)
    c, s = math.cos(theta), math.sin(theta)
    out[0] = theta + phi
    out[1] = x + c * dx - s * dy
    out[2] = y + s * dx + c * dy


def se2_step(q: np.ndarray, eta: np.ndarray, h: float) -> np.ndarray:
    """Exact pose after holding the body twist eta for h seconds (the SE(2) exponential).

    Args:
        q: pose (theta [rad], X [m], Y [m]), world frame.
        eta: (omega [rad/s], v_x [m/s], v_y [m/s]), body frame, constant over the step.
        h: duration [s].

    Returns:
        The new pose (theta + omega h, X, Y), world frame; theta is not wrapped.
    """
    out = np.empty(3)
    se2_exp(
        float(q[0]),
        float(q[1]),
        float(q[2]),
        float(eta[0]),
        float(eta[1]),
        float(eta[2]),
        float(h),
        out,
    )
    return out


# --------------------------------------------------------------------------------------------
# The batch kernels
# --------------------------------------------------------------------------------------------

#: Lateral models of the batch kernel.
_COULOMB, _UNICYCLE = 0, 1
#: ``status`` code of a robot whose state became non-finite.
NONFINITE = 1

_F8 = np.float64
#: The plant's constants, one record for the batch (the robots share one model): the kernels
#: take a (1,) array of it and read ``par[0].m``, ``par[0].wheel_x``, ... by name. Body frame,
#: wheels in paper order (fl, rl, rr, fr).
PAR = np.dtype(
    [
        ("m", _F8),  # robot mass [kg]
        ("h", _F8),  # the step dt [s]
        ("c", _F8),  # half track [m]
        ("r", _F8),  # wheel radius [m]
        ("loads_sum", _F8),  # the sum of the static loads [N] (= m g)
        ("wheel_x", _F8, (4,)),  # wheel contact x_i [m]
        ("wheel_y", _F8, (4,)),  # wheel contact y_i [m]
        ("loads", _F8, (4,)),  # static loads N_i [N]
    ]
)


@kernel
def _velocity_step(lateral_model, par, q, eta, lateral, mu, steps, status, bad, active):
    """One step of dt = par[0].h of each active robot with status 0; returns the new failures.

    eta[i, :2] is the held command; eta[i, 2] (v_y) follows the Moreau step of (12) with (10)
    (``lateral_model`` _COULOMB) or stays 0 with the constraint force m v_x omega shared in
    proportion to the static loads (_UNICYCLE); the pose follows the SE(2) exponential. A robot
    whose new state is not finite keeps its state, gets status NONFINITE and bad[i] = (v_y, theta,
    X, Y) tried.
    """
    p = par[0]
    m, h, loads_sum = p.m, p.h, p.loads_sum
    wheel_x, loads = p.wheel_x, p.loads
    f_max = np.empty(4)
    f = np.empty(4)
    pose = np.empty(3)
    nfail = 0
    for i in range(q.shape[0]):
        if not active[i] or status[i] != 0:
            continue
        omega, v_x = eta[i, 0], eta[i, 1]
        if lateral_model == _UNICYCLE:
            v_plus = 0.0
            for k in range(4):
                f[k] = m * v_x * omega * loads[k] / loads_sum
        else:
            for k in range(4):
                f_max[k] = mu[i, k] * loads[k]
            v_plus = moreau_step(eta[i, 2], omega, v_x, h, m, wheel_x, f_max, f)
        se2_exp(q[i, 0], q[i, 1], q[i, 2], omega, v_x, v_plus, h, pose)
        if not (
            math.isfinite(v_plus)
            and math.isfinite(pose[0])
            and math.isfinite(pose[1])
            and math.isfinite(pose[2])
        ):
            status[i] = NONFINITE
            bad[i, 0] = v_plus
            bad[i, 1:] = pose
            nfail += 1
            continue
        eta[i, 2] = v_plus
        q[i] = pose
        lateral[i] = f
        steps[i] += 1
    return nfail


@kernel
def _rolling(par, eta, wheel_speed, i):
    """Robot i's kinematic wheel speeds [rad/s]: (v_x - c omega) / r left, (v_x + c omega) / r
    right (rolling without slip)."""
    p = par[0]
    w_left, w_right = rolling_speeds(eta[i, 1], eta[i, 0], p.c, p.r)
    for k in range(4):
        wheel_speed[i, k] = w_left if k < 2 else w_right


@kernel
def _command(cmd, active, par, eta, wheel_speed):
    """Hold cmd (N, 2) (omega [rad/s], v_x [m/s]) for the active robots; returns -1, or the first
    active robot whose command is not finite (then nothing is written)."""
    n = eta.shape[0]
    if cmd.ndim != 2 or cmd.shape[0] != n or cmd.shape[1] != 2:
        return -2
    if active.ndim != 1 or active.shape[0] != n:
        return -3
    for i in range(n):
        if active[i] and not (math.isfinite(cmd[i, 0]) and math.isfinite(cmd[i, 1])):
            return i
    for i in range(n):
        if active[i]:
            eta[i, 0] = cmd[i, 0]
            eta[i, 1] = cmd[i, 1]
            _rolling(par, eta, wheel_speed, i)
    return -1


@kernel
def _measure(par, q, eta, wheel_speed, mu, status, out, active, row):
    """Sample ``row`` of every active robot that has not failed (status 0; see
    ``IdealBatchPlant.measure``) into ``out`` (``ssmr_mj.plant_base.MeasuredLog``), from the
    plant's constants ``par`` ((1,) of :data:`PAR`), pose q (N, 3) world, velocity eta (N, 3)
    body, wheel speeds (N, 4) [rad/s] and friction mu (N, 4); False, writing nothing, unless every
    log array is (N, S, ...) with row < S and active is (N,)."""
    n = q.shape[0]
    if not (active.shape[0] == n and measured_ok(out, n, row)):
        return False
    p = par[0]
    wheel_x, wheel_y, loads = p.wheel_x, p.wheel_y, p.loads
    for i in range(n):
        if not active[i] or status[i] != 0:
            continue
        omega, v_y = eta[i, 0], eta[i, 2]
        for j in range(3):
            out.q[i, row, j] = q[i, j]
            out.eta[i, row, j] = eta[i, j]
        out.p_ix[i, row] = icr_x(omega, v_y)
        for k in range(4):
            out.wheel_speed[i, row, k] = wheel_speed[i, k]
            out.wheel_slip[i, row, k] = 0.0
            out.wheel_vy[i, row, k] = v_y + omega * wheel_x[k]
            out.wheel_normal[i, row, k] = loads[k]
            out.mu[i, row, k] = mu[i, k]
        wheel_point(q[i, 0], q[i, 1], q[i, 2], wheel_x, wheel_y, out.wheel_xy[i, row])
    return True
