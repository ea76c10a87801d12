"""The transverse law's compiled kernels, and the records they read and write.

A robot's numbers are records, named fields, not columns with index constants: its parameters
(:data:`PRM`), the Phi of a tuning evaluated in Python (:data:`PHI`), its oscillator and filter
state (:data:`STATE`) and its last command (:data:`LAST`) are numpy structured dtypes, an array
of them one record per robot (numba reads a field at a fixed offset, as it reads a column). The
state and the last command are float arrays (n, 4) and (n, 4) for their users; the kernels read
them through a record view of the same memory (:func:`state_records`, :func:`last_records`).
The helper kernels return named tuples (:class:`AdaptivePhi`, :class:`HTerms`).

The conditions (32)-(33) on Phi are written once, in :func:`phi_violation`: the law's kernel
checks every call with it, and ``check_phi`` (the tunings' check at construction) names the
condition it returns.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from .._pymath import py_hypot, py_remainder
from ..laws import CMD_START, STATUS_NONFINITE_COMMAND, STATUS_OK

_HALF_PI = 0.5 * math.pi
_TWO_PI = 2.0 * math.pi
_QUARTER_PI2 = _HALF_PI * _HALF_PI
#: |det H| below this is treated as singular (H is O(1) for admissible Phi).
DET_H_MIN = 1e-9

# the command row's columns (``controllers.laws.CMD``), compile-time constants of compute_one
_OMEGA, _V_X, _OMEGA_BIG = CMD_START["omega"], CMD_START["v_x"], CMD_START["Omega"]
_QT, _Z, _XD, _XI = CMD_START["q_tilde"], CMD_START["z"], CMD_START["x_d"], CMD_START["xi"]
_ZS, _ZSD = CMD_START["z_s"], CMD_START["z_s_dot"]
_PHI, _CROSS = CMD_START["phi"], CMD_START["cross"]

#: Status codes of the transverse law (``TransverseBatch.describe`` gives the message):
#: Phi(z_s) violates (32)-(33); H is singular (|det H| < DET_H_MIN); the command is not finite
#: (``controllers.laws.STATUS_NONFINITE_COMMAND``: the single-robot ``compute`` returns it anyway,
#: the runner stops the robot).
STATUS_PHI, STATUS_H_SINGULAR = 1, 2

#: Tuning kinds: (47)-(48) in the kernel, constant Phi in the kernel, Phi given per call.
TUNING_ADAPTIVE, TUNING_CONSTANT, TUNING_GIVEN = 0, 1, 2

#: A robot's parameters (``TransverseBatch.prm``, one record per robot): the gain K [1/s] (3x3),
#: 1/T [1/s] of the filter (45), rho [m/s], eps_s [m^2/s], eps^2 [m^2], the tuning kind
#: (TUNING_*), the gains of (47) c11a [1/m], c11b [1/m^2], c22 [-] (adaptive kind), the
#: constant Phi1 [-], Phi2 [1/m] row-major (constant kind), and the hysteresis of the heading
#: error's wrap [rad] (:func:`heading_branch`; 0: the plain wrap).
PRM = np.dtype(
    [
        ("K", np.float64, (3, 3)),
        ("inv_T", np.float64),
        ("rho", np.float64),
        ("eps_s", np.float64),
        ("eps2", np.float64),
        ("kind", np.int64),
        ("c11a", np.float64),
        ("c11b", np.float64),
        ("c22", np.float64),
        ("phi1", np.float64, (4,)),
        ("phi2", np.float64, (4,)),
        ("heading_hysteresis", np.float64),
    ],
    align=True,
)
#: Phi1 [-], Phi2 [1/m] and their z_s-derivatives [1/m], [1/m^2] of a tuning evaluated in Python
#: (``TransverseBatch.phix``, the given kind), each row-major (11, 12, 21, 22).
PHI = np.dtype(
    [
        ("phi1", np.float64, (4,)),
        ("phi2", np.float64, (4,)),
        ("dphi1", np.float64, (4,)),
        ("dphi2", np.float64, (4,)),
    ],
    align=True,
)
#: A robot's state: the oscillator xi = (xi1, xi2) [-], the filter (45) z_s [m], z_s' [m/s].
STATE = np.dtype(
    [("xi1", np.float64), ("xi2", np.float64), ("z_s", np.float64), ("z_s_dot", np.float64)],
    align=True,
)
#: A robot's last command, held by ``advance``: Omega [rad/s], the filter's input
#: sqrt(z_2^2 + z_3^2 + eps^2) [m], whether there is one (1.0) or not (0.0), and its heading
#: error q~_1 [rad] (the branch the next command keeps, :func:`heading_branch`).
LAST = np.dtype(
    [
        ("Omega", np.float64),
        ("filter_input", np.float64),
        ("has_command", np.float64),
        ("e1", np.float64),
    ],
    align=True,
)


def _records(a: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """The (n,) record view of a C-ordered float array (n, fields) (the same memory)."""
    if a.dtype != np.float64 or a.ndim != 2 or not a.flags.c_contiguous:
        raise ValueError(f"a C-ordered float64 array (n, k) is needed, got {a.dtype} {a.shape}")
    return a.view(dtype).reshape(a.shape[0])


def state_records(state: np.ndarray) -> np.ndarray:
    """The (n,) :data:`STATE` view of a float state array (n, 4)."""
    return _records(state, STATE)


def last_records(last: np.ndarray) -> np.ndarray:
    """The (n,) :data:`LAST` view of a float last-command array (n, 4)."""
    return _records(last, LAST)


# ------------------------------------------------------------------------------------------------
# Phi: the tuning (47)-(48), the conditions (32)-(33), H (30)
# ------------------------------------------------------------------------------------------------


class AdaptivePhi(NamedTuple):
    """The non-zero entries of Phi1, Phi2 of (47), (48) and their z_s-derivatives at one z_s."""

    p11: float  #: 1phi11 [-]
    p22: float  #: 1phi22 [-]
    dp11: float  #: d 1phi11 / d z_s [1/m]
    dp22: float  #: d 1phi22 / d z_s [1/m]
    q12: float  #: 2phi12 = 2phi21 [1/m]
    dq12: float  #: d 2phi12 / d z_s [1/m^2]


@kernel
def adaptive_phi(c11a: float, c11b: float, c22: float, zs: float) -> AdaptivePhi:
    """(47), (48) at z_s [m]."""
    th = math.tanh(c11a * zs + c11b * zs * zs)
    p11 = _HALF_PI * th
    dp11 = _HALF_PI * (1.0 - th * th) * (c11a + 2.0 * c11b * zs)
    p22 = c22 * zs
    dp22 = c22
    q12 = 0.5 * p11 * p22
    dq12 = 0.5 * (dp11 * p22 + p11 * dp22)
    return AdaptivePhi(p11, p22, dp11, dp22, q12, dq12)


#: Which condition of (32)-(33) a Phi violates (phi_violation's answer; 0: none).
PHI_NONFINITE, PHI_NORM, PHI_21, PHI_22, PHI2_11, PHI2_SYM, PHI2_12, PHI2_22 = range(1, 9)


@kernel
def phi_violation(p11, p12, p21, p22, q11, q12, q21, q22, total):  # type: ignore[no-untyped-def]
    """The first condition of (32)-(33) that Phi1 = (p11, p12, p21, p22), Phi2 = (q11, ..., q22)
    (row-major) violate, 0 if none; ``total`` is the sum of Phi1, Phi2 and their z_s-derivatives
    (only its finiteness is checked).

    The norm |(1phi11, 1phi12)| <= pi/2 holds where its square is <= (pi/2)^2, else where
    ``hypot`` says so (hypot is taken only then: the law checks every call).
    """
    if not math.isfinite(total):
        return PHI_NONFINITE
    if not p11 * p11 + p12 * p12 <= _QUARTER_PI2 and py_hypot(p11, p12) > _HALF_PI:
        return PHI_NORM
    if not p21 >= 0.0:
        return PHI_21
    if not p22 > 0.0:
        return PHI_22
    if q11 != 0.0:
        return PHI2_11
    if q12 != q21:
        return PHI2_SYM
    if not q12 < p11 * p22:
        return PHI2_12
    if not q22 >= 0.0:
        return PHI2_22
    return 0


class HTerms(NamedTuple):
    """x_d1 and the columns of H (30) at one xi."""

    xd1: float  #: x_d1 = Phi1[0] xi [rad]
    n1: float  #: (n1, n2) = Phi1 J xi [rad, m]
    n2: float
    n3: float  #: xi^T Phi2 J xi [m]
    ca: float  #: cos x_d1
    sa: float  #: sin x_d1
    det_h: float  #: det H = n2 sin(x_d1) - n3 cos(x_d1) [m]


@kernel
def h_terms(p11, p12, p21, p22, q11, q12, q21, q22, x1, x2) -> HTerms:  # type: ignore[no-untyped-def]
    """x_d1 and the columns of H (30) at xi = (x1, x2), Phi1, Phi2 row-major."""
    xd1 = p11 * x1 + p12 * x2
    jx1, jx2 = -x2, x1
    n1 = p11 * jx1 + p12 * jx2
    n2 = p21 * jx1 + p22 * jx2
    n3 = x1 * (q11 * jx1 + q12 * jx2) + x2 * (q21 * jx1 + q22 * jx2)
    ca, sa = math.cos(xd1), math.sin(xd1)
    return HTerms(xd1, n1, n2, n3, ca, sa, n2 * sa - ca * n3)


@kernel
def det_h_circle(phi: np.ndarray, n: int) -> np.ndarray:
    """det H for xi = (cos a, sin a) at n angles a in [0, 2 pi); phi = (Phi1, Phi2) row-major."""
    out = np.empty(n)
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    for k in range(n):
        x1, x2 = math.cos(a[k]), math.sin(a[k])
        h = h_terms(phi[0], phi[1], phi[2], phi[3], phi[4], phi[5], phi[6], phi[7], x1, x2)
        out[k] = h.det_h
    return out


# ------------------------------------------------------------------------------------------------
# The law (corrected (34)) and the integration of its state
# ------------------------------------------------------------------------------------------------


@kernel
def heading_branch(e1, prev, h):  # type: ignore[no-untyped-def]
    """The heading error q~_1 [rad] on the branch of the last command: the wrapped e1 in
    (-pi, pi], or e1 -+ 2 pi where that is within pi of prev [rad] (the last command's q~_1) and
    stays within pi + h of 0; h [rad] > 0 is the hysteresis of the wrap.

    A wrap at exactly +-pi is a switching surface of the law: a robot facing away from its
    reference turns left on one side of it and right on the other, and a torque layer that
    tracks the yaw rate tightly can hold it there, wagging in place (docs/derivation.md,
    "The heading error's wrap"). With the branch kept, q~_1 stays continuous across +-pi until
    |q~_1| = pi + h, where it jumps by 2 pi to pi - h from the surface (a hysteresis of the
    wrap, as Mayhew and Teel's hybrid feedback on the circle). Where no branch is kept the
    answer is e1 itself, bit for bit: a run whose heading error never crosses +-pi is the run
    of the plain wrap.
    """
    if e1 - prev > math.pi:
        alt = e1 - _TWO_PI
        if alt >= -(math.pi + h):
            return alt
    elif prev - e1 > math.pi:
        alt = e1 + _TWO_PI
        if alt <= math.pi + h:
            return alt
    return e1


@kernel
def compute_one(i, q, rq, rdq, state, prm, phix, out, last, info):  # type: ignore[no-untyped-def]
    """The corrected (34) for robot i: writes out[i] (columns ``controllers.laws.CMD``), last[i]
    and, on a failure, info[i]; returns the status (STATUS_OK, STATUS_PHI, STATUS_H_SINGULAR,
    STATUS_NONFINITE_COMMAND). state, prm, phix, last are record arrays (STATE, PRM, PHI, LAST).
    Inputs are finite (the caller checks)."""
    th, X, Y = q[i, 0], q[i, 1], q[i, 2]
    thr, Xr, Yr = rq[i, 0], rq[i, 1], rq[i, 2]
    wr, Xrd, Yrd = rdq[i, 0], rdq[i, 1], rdq[i, 2]
    s = state[i]
    x1, x2 = s.xi1, s.xi2
    zs, zsd = s.z_s, s.z_s_dot
    p = prm[i]
    if p.kind == TUNING_ADAPTIVE:  # (47), (48)
        a = adaptive_phi(p.c11a, p.c11b, p.c22, zs)
        p11, p22, dp11, dp22, q12, dq12 = a.p11, a.p22, a.dp11, a.dp22, a.q12, a.dq12
        q21 = q12
        dq21 = dq12
        p12 = p21 = q11 = q22 = dp12 = dp21 = dq11 = dq22 = 0.0
        if not zs > 0.0:  # (32)-(33) hold for (47)-(48) exactly when z_s > 0
            info[i, 0] = zs
            return STATUS_PHI
    else:
        if p.kind == TUNING_CONSTANT:
            f1, f2 = p.phi1, p.phi2
            p11, p12, p21, p22 = f1[0], f1[1], f1[2], f1[3]
            q11, q12, q21, q22 = f2[0], f2[1], f2[2], f2[3]
            dp11 = dp12 = dp21 = dp22 = dq11 = dq12 = dq21 = dq22 = 0.0
        else:
            f = phix[i]
            f1, f2, d1, d2 = f.phi1, f.phi2, f.dphi1, f.dphi2
            p11, p12, p21, p22 = f1[0], f1[1], f1[2], f1[3]
            q11, q12, q21, q22 = f2[0], f2[1], f2[2], f2[3]
            dp11, dp12, dp21, dp22 = d1[0], d1[1], d1[2], d1[3]
            dq11, dq12, dq21, dq22 = d2[0], d2[1], d2[2], d2[3]
        total = p11 + p12 + p21 + p22 + (q11 + q12 + q21 + q22)
        total = total + (dp11 + dp12 + dp21 + dp22) + (dq11 + dq12 + dq21 + dq22)
        if phi_violation(p11, p12, p21, p22, q11, q12, q21, q22, total) != 0:  # (32), (33)
            info[i, 0] = zs
            return STATUS_PHI

    # q~ (corrected (18)), q~_1 wrapped, on the last command's branch (hysteresis of the wrap)
    e1 = py_remainder(th - thr, _TWO_PI)  # (-pi, pi] up to the sign at exactly +-pi
    if e1 == -math.pi:
        e1 = math.pi
    held = last[i]
    if p.heading_hysteresis > 0.0 and held.has_command == 1.0:
        e1 = heading_branch(e1, held.e1, p.heading_hysteresis)
    cr, sr = math.cos(thr), math.sin(thr)
    dx, dy = X - Xr, Y - Yr
    e2 = cr * dx + sr * dy
    e3 = -sr * dx + cr * dy

    # x_d (25)
    xd2 = p21 * x1 + p22 * x2
    xd3 = 0.5 * (x1 * (q11 * x1 + q12 * x2) + x2 * (q21 * x1 + q22 * x2))
    # H = [S(x_d), -N], N = (Phi1 J xi, xi^T Phi2 J xi) (30), Phi2 symmetric by (33)
    h = h_terms(p11, p12, p21, p22, q11, q12, q21, q22, x1, x2)
    xd1, n1, n2, n3, ca, sa, det_h = h.xd1, h.n1, h.n2, h.n3, h.ca, h.sa, h.det_h

    # z (22)
    z1 = e1 - xd1
    cz, sz = math.cos(z1), math.sin(z1)
    z2 = e2 - (cz * xd2 - sz * xd3)
    z3 = e3 - (sz * xd2 + cz * xd3)

    # R(z1) J (xd2, xd3) = (g2, g3); Sigma = [[1, 0], [-(g2, g3), R(z1)]] (29)
    g2 = -cz * xd3 - sz * xd2
    g3 = -sz * xd3 + cz * xd2
    if not abs(det_h) >= DET_H_MIN:
        info[i, 0], info[i, 1], info[i, 2], info[i, 3] = det_h, zs, x1, x2
        return STATUS_H_SINGULAR

    # f_Phi (31, corrected): x_d's rate from Phi' = dPhi/dz_s z_s'
    a1 = (dp11 * x1 + dp12 * x2) * zsd
    a2 = (dp21 * x1 + dp22 * x2) * zsd
    a3 = 0.5 * (x1 * (dq11 * x1 + dq12 * x2) + x2 * (dq21 * x1 + dq22 * x2)) * zsd
    i2 = -xd3 * a1 - a2
    i3 = xd2 * a1 - a3
    fp1 = -a1
    fp2 = cz * i2 - sz * i3
    fp3 = sz * i2 + cz * i3

    # f_r = f_d + dTheta(z1) x_d omega_r (20), (23)
    vr2 = cr * Xrd + sr * Yrd
    vr3 = -sr * Xrd + cr * Yrd
    fr1 = -wr
    fr2 = e3 * wr - vr2 + g2 * wr
    fr3 = -e2 * wr - vr3 + g3 * wr

    # robust term rho dbar f_s(dbar^T z) (36), dbar = (0, -sin q~1, cos q~1)
    c1, s1 = math.cos(e1), math.sin(e1)
    y = -s1 * z2 + c1 * z3
    rho = p.rho
    fs = rho * y / (rho * abs(y) + p.eps_s)
    rb2 = -rho * s1 * fs
    rb3 = rho * c1 * fs

    k = p.K
    r1 = -(k[0, 0] * z1 + k[0, 1] * z2 + k[0, 2] * z3) - fp1 - fr1
    r2 = -(k[1, 0] * z1 + k[1, 1] * z2 + k[1, 2] * z3) - fp2 - fr2 - rb2
    r3 = -(k[2, 0] * z1 + k[2, 1] * z2 + k[2, 2] * z3) - fp3 - fr3 - rb3

    # Sigma^-1: w1 = r1, (w2, w3) = R^T(z1) ((r2, r3) + (g2, g3) r1)
    t2 = r2 + g2 * r1
    t3 = r3 + g3 * r1
    w2 = cz * t2 + sz * t3
    w3 = -sz * t2 + cz * t3
    # H^-1: [[ca, -n2], [sa, -n3]] (v, Omega) = (w2, w3); omega = w1 + n1 Omega
    v_x = (-n3 * w2 + n2 * w3) / det_h
    Om = (ca * w3 - sa * w2) / det_h
    omega = r1 + n1 * Om

    o = out[i]
    o[_OMEGA], o[_V_X], o[_OMEGA_BIG] = omega, v_x, Om
    o[_QT], o[_QT + 1], o[_QT + 2] = e1, e2, e3
    o[_Z], o[_Z + 1], o[_Z + 2] = z1, z2, z3
    o[_XD], o[_XD + 1], o[_XD + 2] = xd1, xd2, xd3
    o[_XI], o[_XI + 1], o[_ZS], o[_ZSD] = x1, x2, zs, zsd
    o[_PHI], o[_PHI + 1], o[_PHI + 2], o[_PHI + 3] = p11, p22, q12, q22
    o[_CROSS], o[_CROSS + 1] = z1 - g2 * z2 - g3 * z3, c1 * z2 + s1 * z3
    held.Omega = Om
    held.filter_input = math.sqrt(z2 * z2 + z3 * z3 + p.eps2)
    held.has_command = 1.0
    held.e1 = e1
    if not math.isfinite(omega + v_x + Om):
        info[i, 0], info[i, 1], info[i, 2] = omega, v_x, Om
        return STATUS_NONFINITE_COMMAND
    return STATUS_OK


@kernel
def compute_batch(q, rq, rdq, active, out, status, state, prm, phix, last, info):  # type: ignore[no-untyped-def]
    """compute_one for every active robot; returns the first active robot whose q, ref.q or
    ref.dq is not finite (before computing anything), -1 if none."""
    n = q.shape[0]
    for i in range(n):
        if active[i]:
            s = q[i, 0] + q[i, 1] + q[i, 2] + rq[i, 0] + rq[i, 1] + rq[i, 2]
            if not math.isfinite(s + rdq[i, 0] + rdq[i, 1] + rdq[i, 2]):
                return i
    for i in range(n):
        if active[i]:
            status[i] = compute_one(i, q, rq, rdq, state, prm, phix, out, last, info)
    return -1


@kernel
def advance_one(i, dtau, state, prm, last):  # type: ignore[no-untyped-def]
    """Integrate robot i's (xi, z_s, z_s') over dtau [s] with its last command held: xi rotated
    exactly by Omega dtau (|xi| = 1 kept), the filter (45) integrated exactly for its held input."""
    held = last[i]
    Om, us = held.Omega, held.filter_input
    ang = Om * dtau
    c, s = math.cos(ang), math.sin(ang)
    st = state[i]
    x1, x2 = st.xi1, st.xi2
    x1, x2 = c * x1 - s * x2, s * x1 + c * x2
    n = py_hypot(x1, x2)
    st.xi1, st.xi2 = x1 / n, x2 / n
    # critically damped filter, e = z_s - u: e(t) = (e0 + (e0' + e0/T) t) exp(-t/T)
    it = prm[i].inv_T
    zs, zsd = st.z_s, st.z_s_dot
    e0 = zs - us
    b = zsd + e0 * it
    ex = math.exp(-dtau * it)
    st.z_s = us + (e0 + b * dtau) * ex
    st.z_s_dot = (zsd - b * dtau * it) * ex


#: Why advance_batch refused (its second answer; 0: it advanced every active robot).
ADVANCE_BAD_DTAU, ADVANCE_NO_COMMAND = 1, 2


@kernel
def advance_batch(dtau, active, state, prm, last):  # type: ignore[no-untyped-def]
    """advance_one for every active robot; returns (-1, 0), or (robot, ADVANCE_BAD_DTAU) for a
    dtau that is not finite and >= 0, (robot, ADVANCE_NO_COMMAND) for a robot without a computed
    command (nothing advanced then)."""
    n = state.shape[0]
    for i in range(n):
        if active[i]:
            d = dtau[i]
            if not (d >= 0.0 and d < math.inf):
                return i, ADVANCE_BAD_DTAU
            if last[i].has_command == 0.0:
                return i, ADVANCE_NO_COMMAND
    for i in range(n):
        if active[i]:
            advance_one(i, dtau[i], state, prm, last)
    return -1, 0
