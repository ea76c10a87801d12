"""The wheel-torque layer: kinematic commands (omega_d, v_xd) -> side torques (tau_L, tau_R).

Command-filtered backstepping on the fully actuated subsystem (11) of the paper,

    M eta*-dot = u + Q,   eta* = (omega, v_x),   M = diag(I, m),
    u = ((c/r)(tau_R - tau_L), (1/r)(tau_L + tau_R))   [N m, N]   (generalized input, body frame),
    Q = (M_r, F_rx + m v_y omega)                        [N m, N]   (resistive terms).

Per physics step, with the filtered command eta_f (a critically damped second-order filter of
the held kinematic command, advanced in closed form), eta_f-dot its exact mean derivative over the
coming step, and e = eta* - eta_f:

    u = M (eta_f-dot - K e) - Q_hat(eta, v_y) - d_hat - cross - k_r * tanh(e / eps)

Q_hat is the Coulomb model of :mod:`controllers.reduced_dynamics` with one friction coefficient
mu_hat on every wheel and the measured v_y: Q_hat = (mu_hat Y + M_roll, F_rx + m v_y omega),
linear in mu with the regressor Y = dM_r/dmu. Its Coulomb terms are evaluated at the filtered
command eta_f (``coulomb_at_reference``, the default), the Coriolis term m v_y omega at the
measurement: at the measured (omega, v_x) (``coulomb_at_reference = False``) the compensation's
sign feeds the yaw rate back and the loop limit-cycles near omega = 0 on high friction
(docs/torque_layer.md, "Chatter at low yaw rates"). With the true
Q = (mu Y + M_roll + d_1, ... + d_2), d constant, and V the kinematic Lyapunov function,

    d/dt [V + 1/2 e^T M e + 1/2 d~^T Gamma^-1 d~ + (mu_hat - mu)^2 / (2 gamma_mu)]
        = -z^T K_z z (kinematic part) - e^T M K e - e^T k_r tanh(e / eps)
          [+ e^T (Q(eta) - Q(eta_f)) with ``coulomb_at_reference``] <= 0,

because the kinematic layer's V-dot carries + cross^T e (cross = (Sigma H)[:, :2]^T z), and the
adaptive laws d_hat-dot = Gamma e, mu_hat-dot = gamma_mu Y e_omega (box projections) cancel the
estimation errors (and, with the model at the command, Coulomb friction is monotone:
e^T (Q(eta) - Q(eta_f)) <= 0). The robust term k_r tanh(e/eps) covers what is neither
constant nor Coulomb.

Torques saturate at +-tau_side_max per side with yaw priority (the difference tau_R - tau_L is
kept first, the sum gets what is left); the adaptive estimates are frozen while saturated
(no wind-up). See docs/torque_layer.md for the derivation and the choices.

One formulation: the step is one compiled per-robot function (``kernels._step_one``) looped over
N robots by :class:`BacksteppingBatch` (its ``step`` or ``bind`` is one kernel call per physics
step); :class:`BacksteppingTorque` is the single-robot API over a batch of one. The transcendental
functions are libm's (``math.tanh``, ``math.exp``), the same in every lane of a batch; before the
batch engine the float code called numpy's SIMD ``tanh``/``exp``, which differ from libm in the
last bit for a few percent of inputs, so torques differ from that code in the last bits.

The package, by job:

- ``params``: :class:`BacksteppingParams`, the gains and their checks, ``REDUCED_MODEL_GAINS``,
  and :class:`TorqueOutput`, a torque layer's output for one robot and one step;
- ``kernels``: the compiled kernels and the record they read (:data:`ROW`: a robot's state,
  gains, geometry and diagnostics), :func:`saturate_sides`;
- ``batch``: :class:`BacksteppingBatch`; ``single``: :class:`BacksteppingTorque`.

This module is the facade: every public name is importable from ``controllers.backstepping``.
"""

from __future__ import annotations

from .batch import BacksteppingBatch
from .kernels import N_PRM, N_STATE, N_WS, ROW, saturate_sides
from .params import REDUCED_MODEL_GAINS, BacksteppingParams, TorqueOutput
from .single import BacksteppingTorque

__all__ = [
    "N_PRM",
    "N_STATE",
    "N_WS",
    "REDUCED_MODEL_GAINS",
    "ROW",
    "BacksteppingBatch",
    "BacksteppingParams",
    "BacksteppingTorque",
    "TorqueOutput",
    "saturate_sides",
]
