"""Proposition 2 of the paper with its corrections: transverse-function tracking with a tunable
oscillator and the adaptive tuning (45), (47), (48).

The law (derived in ``docs/derivation.md``), with every vector below of the form
(heading [rad], x [m], y [m]):

- error (corrected (18)): q~ = Theta^T(theta_r) (q - q_r), q~_1 wrapped to (-pi, pi];
- transverse function (25): x_d = (Phi1 xi, 1/2 xi^T Phi2 xi), oscillator (26) xi' = J xi Omega;
- auxiliary error (22): z = q~ o x_d^-1 = q~ - Theta(q~_1 - x_d1) x_d;
- dynamics (28): z' = Sigma H (eta*, Omega) + f_Phi + f_r + d, with the complete (31);
- control (corrected (34)):
  (eta*, Omega) = (Sigma H)^-1 (-K z - f_Phi - f_r - rho dbar f_s(dbar^T z)),
  so that z' = -K z + d - rho dbar f_s(dbar^T z) in closed loop;
- z_s filter (45): T^2 z_s'' + 2 T z_s' + z_s = sqrt(z_2^2 + z_3^2 + eps^2), and Phi_i = Phi_i(z_s),
  so Phi_i' = dPhi_i/dz_s z_s' is analytic.

Time: the law lives in the reference's time tau. The runner calls
``cmd = compute(q, ref.sample(tau))``, applies ``s * (cmd.omega, cmd.v_x)`` for a scale factor s
in (0, 1], then ``advance(s * dt)`` and ``tau += s * dt``; in tau the closed loop is the paper's.

One formulation: the law is one compiled per-robot function (``kernels.compute_one``,
``kernels.advance_one``) looped over a batch by :class:`TransverseBatch` (N robots, each with its
own gains, tuning and state); :class:`TransverseController` is the single-robot API over a batch
of one. The tunings (47)-(48) and constant Phi run inside the kernel; any other :class:`Tuning` is
evaluated in Python per robot and its Phi fed to the same kernel. (Python's ``math.remainder`` and
``math.hypot`` are ported bit for bit in ``controllers._pymath``.)

The package, by job:

- ``params``: :class:`TransverseParams`, the gains and their checks;
- ``tuning``: the tunings (:class:`AdaptiveTuning`, :class:`ConstantTuning`, the :class:`Tuning`
  protocol) and their checks (:func:`check_phi`, :func:`check_tuning`, :func:`det_h_on_circle`);
- ``kernels``: the compiled kernels and the records they read (a robot's parameters, state, last
  command), the conditions (32)-(33) written once;
- ``batch``: :class:`TransverseBatch`; ``single``: :class:`TransverseController`.

This module is the facade: every public name is importable from ``controllers.transverse``.
"""

from __future__ import annotations

from ..laws import STATUS_NONFINITE_COMMAND, KinematicCommand, KinematicLaw, pose3
from .batch import TransverseBatch
from .kernels import DET_H_MIN, STATUS_H_SINGULAR, STATUS_PHI
from .params import TransverseParams, gain_matrix
from .single import TransverseController
from .tuning import (
    ZS_CHECK_MAX,
    AdaptiveTuning,
    ConstantTuning,
    PhiEval,
    Tuning,
    check_phi,
    check_tuning,
    det_h_on_circle,
)

__all__ = [
    "DET_H_MIN",
    "STATUS_H_SINGULAR",
    "STATUS_NONFINITE_COMMAND",
    "STATUS_PHI",
    "ZS_CHECK_MAX",
    "AdaptiveTuning",
    "ConstantTuning",
    "KinematicCommand",
    "KinematicLaw",
    "PhiEval",
    "TransverseBatch",
    "TransverseController",
    "TransverseParams",
    "Tuning",
    "check_phi",
    "check_tuning",
    "det_h_on_circle",
    "gain_matrix",
    "pose3",
]
