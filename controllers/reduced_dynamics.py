"""The paper's Coulomb wrench and static loads: the pure functions of the model (11)-(12).

The torque layer's model-based feedforward (``controllers.backstepping``) uses them (the wrench's
one formulation is the kernel :func:`coulomb_terms`, which the layer's kernel calls); the model
itself, integrated as a plant to test the torque layers without MuJoCo, is
``ssmr_mj.ideal.ReducedDynamics``.

State: ``eta = (omega [rad/s], v_x [m/s], v_y [m/s])``, body frame, at the centre of mass (COM).
Input: side torques ``tau_L`` (wheels 1, 2) and ``tau_R`` (wheels 3, 4) [N m], each the sum of
its two wheels' torques. The equations, with M = diag(I, m, m):

    I omega-dot = (c/r)(tau_R - tau_L) + M_r
    m v_x-dot   = (1/r)(tau_L + tau_R) + F_rx + m v_y omega          (11)
    m v_y-dot   = F_ry - m v_x omega                                  (12)

The resistive wrench comes from a Coulomb model per wheel i (paper order 1 FL, 2 RL, 3 RR, 4 FR;
contact at body (x_i, y_i) = (+a, +c), (-b, +c), (-b, -c), (+a, -c)), with static loads
N_i = gamma_i m g / 2 (corrected (13)-(14)) and a regularised sign sgn(v) ~ tanh(v / v_eps):

    v_xi = v_x - omega y_i,   v_yi = v_y + omega x_i            (contact velocity, body frame)
    F_xi = -f_i N_i sgn(v_xi)   (rolling resistance, coefficient f_i)
    F_yi = -mu_i N_i sgn(v_yi)  (lateral Coulomb friction (10))
    F_rx = sum F_xi,  F_ry = sum F_yi,  M_r = sum (x_i F_yi - y_i F_xi)

M_r is the z-moment about the COM of the ground forces. Written out it is
c(-sum_{1,2} F_xi + sum_{3,4} F_xi) + a sum_{1,4} F_yi - b sum_{2,3} F_yi: the paper's (9) prints
the lateral terms with the opposite signs, which is the same moment only if F_ryi there stands
for the resistive magnitude mu_i N_i sgn(v_yi) rather than the signed force (10).

The longitudinal traction is tau / r exactly (no longitudinal slip, no wheel inertia): this is the
idealisation of (11). Wheel speeds are therefore the rolling speeds (v_x -+ c omega) / r.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import kernel


def static_loads(a: float, b: float, m: float, g: float) -> np.ndarray:
    """Static normal loads N_i = gamma_i m g / 2 [N], paper order (b, a, a, b) m g / (2 (a + b))."""
    gamma = np.array([b, a, a, b]) / (a + b)
    return gamma * m * g / 2.0


@kernel
def coulomb_terms(omega, v_x, v_y, x, y, normal, mu, f_roll, v_eps):  # type: ignore[no-untyped-def]
    """The Coulomb model's wrench and friction regressor, body frame: (M_r [N m], F_rx [N],
    F_ry [N], Y [N m]), Y = sum_i x_i dF_yi/dmu_i = dM_r/dmu when every wheel has the same mu.

    A compiled kernel (the torque layer's kernel calls it per step): ``omega`` [rad/s], ``v_x``,
    ``v_y`` [m/s] at the COM; ``x``, ``y`` the wheels' contact coordinates [m], ``normal`` their
    loads N_i [N], ``mu`` [-] and ``f_roll`` [-] their lateral friction and rolling-resistance
    coefficients: four each, paper order, as arrays or tuples (the layer passes one mu as
    ``(mu,) * 4``); ``v_eps`` the regularisation speed of sgn(v) ~ tanh(v / v_eps) [m/s]. The
    wheels are summed in paper order.
    """
    m_r = 0.0
    f_rx = 0.0
    f_ry = 0.0
    y_reg = 0.0
    for k in range(4):
        xk, yk, nk = x[k], y[k], normal[k]
        f_x = -f_roll[k] * nk * math.tanh((v_x - omega * yk) / v_eps)
        ty = math.tanh((v_y + omega * xk) / v_eps)
        f_y = -mu[k] * nk * ty
        m_r += xk * f_y - yk * f_x
        f_rx += f_x
        f_ry += f_y
        y_reg += xk * (-1.0 * nk * ty)
    return m_r, f_rx, f_ry, y_reg


def coulomb_wrench(
    eta: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    normal: np.ndarray,
    mu: np.ndarray,
    f_roll: np.ndarray,
    v_eps: float,
) -> tuple[float, float, float]:
    """Resistive wrench (M_r [N m], F_rx [N], F_ry [N]) of the Coulomb model, body frame
    (:func:`coulomb_terms`).

    Args:
        eta: (omega [rad/s], v_x [m/s], v_y [m/s]), body frame at the COM.
        x, y: body-frame contact coordinates of the four wheels [m], paper order.
        normal: normal loads N_i [N].
        mu: lateral friction coefficients mu_i [-].
        f_roll: rolling-resistance coefficients f_i [-].
        v_eps: regularisation speed of the sign, sgn(v) ~ tanh(v / v_eps) [m/s].
    """
    f64 = np.float64
    m_r, f_rx, f_ry, _ = coulomb_terms(
        float(eta[0]), float(eta[1]), float(eta[2]),
        np.ascontiguousarray(x, dtype=f64), np.ascontiguousarray(y, dtype=f64),
        np.ascontiguousarray(normal, dtype=f64), np.ascontiguousarray(mu, dtype=f64),
        np.ascontiguousarray(f_roll, dtype=f64), float(v_eps),
    )  # fmt: skip
    return float(m_r), float(f_rx), float(f_ry)
