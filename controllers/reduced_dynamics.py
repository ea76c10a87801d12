"""The paper's Coulomb wrench and static loads: the pure functions of the model (11)-(12).

The torque layer's model-based feedforward (``controllers.backstepping``) uses them; the model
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

import numpy as np


def static_loads(a: float, b: float, m: float, g: float) -> np.ndarray:
    """Static normal loads N_i = gamma_i m g / 2 [N], paper order (b, a, a, b) m g / (2 (a + b))."""
    gamma = np.array([b, a, a, b]) / (a + b)
    return gamma * m * g / 2.0


def coulomb_wrench(
    eta: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    normal: np.ndarray,
    mu: np.ndarray,
    f_roll: np.ndarray,
    v_eps: float,
) -> tuple[float, float, float]:
    """Resistive wrench (M_r [N m], F_rx [N], F_ry [N]) of the Coulomb model, body frame.

    Args:
        eta: (omega [rad/s], v_x [m/s], v_y [m/s]), body frame at the COM.
        x, y: body-frame contact coordinates of the four wheels [m], paper order.
        normal: normal loads N_i [N].
        mu: lateral friction coefficients mu_i [-].
        f_roll: rolling-resistance coefficients f_i [-].
        v_eps: regularisation speed of the sign, sgn(v) ~ tanh(v / v_eps) [m/s].
    """
    omega, v_x, v_y = float(eta[0]), float(eta[1]), float(eta[2])
    v_xi = v_x - omega * y
    v_yi = v_y + omega * x
    f_x = -f_roll * normal * np.tanh(v_xi / v_eps)
    f_y = -mu * normal * np.tanh(v_yi / v_eps)
    m_r = float(np.sum(x * f_y - y * f_x))
    return m_r, float(np.sum(f_x)), float(np.sum(f_y))
