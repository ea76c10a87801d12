"""The layer's compiled kernels and the record they read: a robot's row (:data:`ROW`: state,
gains and geometry, the last step's diagnostics), the nominal model
Q_hat and the per-physics-step law (``_step_one``, looped over the robots by ``_step_batch``).

The transcendental functions are libm's (``math.tanh``, ``math.exp``), the same in every lane of a
batch.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import row_columns
from .._jit import kernel
from .._pymath import py_max, py_min
from ..laws import N_DIAG
from ..reduced_dynamics import coulomb_terms
from ..sides import saturate_kernel, saturate_sides

__all__ = ["N_PRM", "N_STATE", "N_WS", "ROW", "saturate_sides"]


@kernel
def _force_to_torques(u0, u1, r, c):  # type: ignore[no-untyped-def]
    """Side torques (tau_L, tau_R) [N m] producing u = (M [N m], F [N]) of (11)."""
    diff = r * u0 / c  # tau_R - tau_L
    total = r * u1  # tau_L + tau_R
    return 0.5 * (total - diff), 0.5 * (total + diff)


_F8 = np.float64
#: A robot's row of the batch's one work array, named: its state, its parameters (gains, then
#: the geometry) and the last step's diagnostics, every field float64 (one kernel argument
#: instead of three: each array argument costs ~75 ns of call overhead). The kernel reads the
#: (n,) record view of the (n, N_WS) float array; ``state``, ``prm`` and ``diag`` are its float
#: views. Units as :class:`BacksteppingParams`; vectors in the body frame, channels (omega, v_x).
ROW = np.dtype(
    [
        # state
        ("ref", _F8, (2,)),  # the command filter's output (omega [rad/s], v_x [m/s])
        ("ref_dot", _F8, (2,)),  # its rate [rad/s^2, m/s^2]
        ("d_hat", _F8, (2,)),  # adaptive offset (M [N m], F [N])
        ("mu_hat", _F8),  # friction estimate [-]
        ("started", _F8),  # 0: the filter starts at the next measured (omega, v_x)
        # parameters: gains
        ("k", _F8, (2,)),  # (k_omega, k_v) [1/s]
        ("w", _F8),  # filter bandwidth [rad/s]
        ("mu_nom", _F8),  # nominal friction coefficient [-]
        ("f_roll", _F8),  # nominal rolling-resistance coefficient [-]
        ("v_eps", _F8),  # regularisation speed of the Coulomb sign [m/s]
        ("k_r", _F8, (2,)),  # robust gains (k_r_omega [N m], k_r_v [N])
        ("eps", _F8, (2,)),  # their tanh widths (eps_omega [rad/s], eps_v [m/s])
        ("gamma", _F8, (2,)),  # adaptation gains of d_hat (gamma_omega, gamma_v)
        ("d_max", _F8, (2,)),  # bounds of d_hat (d_max_omega [N m], d_max_v [N])
        ("gamma_mu", _F8),  # adaptation gain of mu_hat
        ("mu_min", _F8),  # bounds of mu_hat [-]
        ("mu_max", _F8),
        ("freeze", _F8),  # 1: anti-windup, no adaptation on a saturated step
        ("nominal", _F8),  # 1: the nominal Coulomb model is on
        # parameters: the geometry
        ("mass", _F8),  # m [kg]
        ("inertia", _F8),  # I [kg m^2]
        ("c", _F8),  # half track [m]
        ("r", _F8),  # wheel radius [m]
        ("tau_side_max", _F8),  # one side's torque limit [N m]
        ("x", _F8, (4,)),  # wheel contact x_i [m], paper order
        ("y", _F8, (4,)),  # wheel contact y_i [m]
        ("normal", _F8, (4,)),  # static loads N_i [N]
        ("at_ref", _F8),  # 1: the Coulomb model at the filtered command, 0: at the measured eta
        # the last step's diagnostics, columns controllers.laws.DIAG
        ("diag", _F8, (N_DIAG,)),
    ]
)
#: The float columns of the state, the parameters and the diagnostics in a row of ``ROW``.
N_STATE, _WS_D, N_WS = row_columns(ROW, "k", "diag")
N_PRM = _WS_D - N_STATE
_WS_P = N_STATE
assert N_WS == _WS_D + N_DIAG  # the diagnostics last


@kernel
def _q_nominal(omega, v_x, v_y, mu, p, omega_c, v_xc):  # type: ignore[no-untyped-def]
    """The law's nominal model: (M_r [N m], F_rx + m v_y omega [N], Y = dM_r/dmu [N m]), body
    frame, with mu [-] on every wheel. The Coriolis term m v_y omega takes the measured
    (omega [rad/s], v_y [m/s]); the Coulomb terms are evaluated at (omega_c [rad/s], v_xc [m/s])
    and the measured v_y (the law passes the filtered command or the measured (omega, v_x), see
    ``coulomb_at_reference``); zeros but the Coriolis term when the layer runs without the
    Coulomb model (``nominal`` = 0). ``p``: the robot's row (a record of ``ROW``)."""
    coriolis = p.mass * v_y * omega
    if p.nominal != 0.0:
        f = p.f_roll
        m_r, f_rx, _, y = coulomb_terms(
            omega_c, v_xc, v_y, p.x, p.y, p.normal, (mu, mu, mu, mu), (f, f, f, f), p.v_eps
        )
        return m_r, f_rx + coriolis, y
    return 0.0, coriolis, 0.0


@kernel
def _step_one(i, eta, cmd, cross, dt, tau, saturated, rows):  # type: ignore[no-untyped-def]
    """One physics step of robot i's layer: writes tau[i], saturated[i] and its row of ``rows``
    (records of ``ROW``: state, diagnostics)."""
    p = rows[i]
    ref, ref_dot, d_hat = p.ref, p.ref_dot, p.d_hat
    omega, v_x, v_y = eta[i, 0], eta[i, 1], eta[i, 2]
    od, vd = cmd[i, 0], cmd[i, 1]
    if p.started == 0.0:  # the filter starts at the first measured (omega, v_x)
        ref[0], ref[1] = omega, v_x
        ref_dot[0], ref_dot[1] = 0.0, 0.0
        p.started = 1.0
    # filter: reference and its derivative now, then advance under the held command by the exact
    # transition of x'' = w^2 (u - x) - 2 w x'
    r0, r1 = ref[0], ref[1]
    rd0, rd1 = ref_dot[0], ref_dot[1]
    w = p.w
    ex = math.exp(-w * dt)
    fa, fb, fc = 1.0 + w * dt, -(w * w) * dt, 1.0 - w * dt
    dx0, dx1 = r0 - od, r1 - vd
    n0 = od + ex * (fa * dx0 + dt * rd0)
    n1 = vd + ex * (fa * dx1 + dt * rd1)
    ref[0], ref[1] = n0, n1
    ref_dot[0] = ex * (fb * dx0 + fc * rd0)
    ref_dot[1] = ex * (fb * dx1 + fc * rd1)
    # feed-forward: the filter's exact mean derivative over the coming step (its secant under
    # the held command) = ref_dot + O(dt); it makes the sampled error recursion exact:
    # M (e_k+1 - e_k) / dt = -M K e_k - k_r tanh(e_k / eps) - d_hat - cross + (Q_mean - Q_nom)
    ff0, ff1 = (n0 - r0) / dt, (n1 - r1) / dt
    e0, e1 = omega - r0, v_x - r1
    m = p.mass
    mu = p.mu_hat
    if p.at_ref != 0.0:  # desired compensation: no feedback of omega through the Coulomb sign
        q0, q1, y_reg = _q_nominal(omega, v_x, v_y, mu, p, r0, r1)
    else:
        q0, q1, y_reg = _q_nominal(omega, v_x, v_y, mu, p, omega, v_x)
    k, k_r, eps = p.k, p.k_r, p.eps
    t0, t1 = math.tanh(e0 / eps[0]), math.tanh(e1 / eps[1])
    dh0, dh1 = d_hat[0], d_hat[1]
    u0 = p.inertia * (ff0 - k[0] * e0) - q0 - dh0 - cross[i, 0] - k_r[0] * t0
    u1 = m * (ff1 - k[1] * e1) - q1 - dh1 - cross[i, 1] - k_r[1] * t1
    tl_req, tr_req = _force_to_torques(u0, u1, p.r, p.c)
    tl, tr, sat = saturate_kernel(tl_req, tr_req, p.tau_side_max)
    if not (sat and p.freeze != 0.0):
        d_max, gamma = p.d_max, p.gamma
        m0, m1 = d_max[0], d_max[1]
        d_hat[0] = py_min(py_max(dh0 + dt * gamma[0] * e0, -m0), m0)
        d_hat[1] = py_min(py_max(dh1 + dt * gamma[1] * e1, -m1), m1)
        if p.gamma_mu > 0.0:
            mu_new = mu + dt * p.gamma_mu * y_reg * e0
            p.mu_hat = py_min(py_max(mu_new, p.mu_min), p.mu_max)
    tau[i, 0], tau[i, 1] = tl, tr
    saturated[i] = sat
    d = p.diag
    d[0], d[1] = tl_req, tr_req
    d[2], d[3], d[4], d[5] = r0, r1, rd0, rd1
    d[6], d[7], d[8], d[9] = e0, e1, dh0, dh1
    d[10] = mu


@kernel
def _step_batch(eta, cmd, cross, dt, active, tau, saturated, rows):  # type: ignore[no-untyped-def]
    """_step_one for every active robot (``rows``: the (n,) records of ``ROW``)."""
    for i in range(eta.shape[0]):
        if active[i]:
            _step_one(i, eta, cmd, cross, dt, tau, saturated, rows)


@kernel
def _nominal_batch(eta, mu, rows, out):  # type: ignore[no-untyped-def]
    """Q_nom = (M_r, F_rx + m v_y omega) and Y at eta (N, 3) with mu (N,): out (N, 3)."""
    for i in range(eta.shape[0]):
        p = rows[i]
        w, vx, vy = eta[i, 0], eta[i, 1], eta[i, 2]
        out[i, 0], out[i, 1], out[i, 2] = _q_nominal(w, vx, vy, mu[i], p, w, vx)
