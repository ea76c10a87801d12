"""The paper's own plants: kinematics (1) with lateral dynamics (12) and Coulomb friction (10).

The paper simulated

- kinematics (1): ``q-dot = Theta(q) eta`` with ``q = (theta, X, Y)`` (world frame) and
  ``eta = (omega, v_x, v_y)`` (body frame, at the COM);
- lateral dynamics (12): ``m v_y-dot + m v_x omega = F_ry``, ``F_ry = sum_i F_ryi``;
- Coulomb friction (10): ``F_ryi = -mu_i N_i sgn(v_yi)``, ``v_yi = v_y + omega x_i`` with
  ``x_i = +a`` for wheels 1, 4 and ``-b`` for wheels 2, 3, and ``N_i = gamma_i m g / 2`` the static
  loads (:attr:`Geometry.static_loads`);
- ``(omega, v_x)`` as inputs, "desired velocities realised with high accuracy".

:class:`IdealBatchPlant` integrates that model for N robots at once, :class:`UnicycleBatchPlant`
is the same with ``v_y = 0`` (the paper's Figs. 7, 8); :class:`IdealPlant` and
:class:`UnicyclePlant` are the single-robot facades over the batch of one. All take the velocity
command ``(omega, v_x)`` (``input_kind = "velocity"``) held constant over each step (zero-order
hold).

Numerics (see docs/ideal_plant.md for the reasons and measured numbers):

- ``v_y`` is advanced by Moreau's time-stepping (backward Euler with the set-valued sign): each step
  solves ``m (v+ - v)/h + m v_x omega in -sum_i mu_i N_i Sgn(v+ + omega x_i)`` exactly
  (:func:`lateral_step`). Sticking (``v_y = -omega x_i`` exactly, ICR at an axle) and slipping come
  out without chattering, and the friction power ``sum_i F_ryi v_yi`` is never positive.
- The pose is advanced by the exact SE(2) exponential of the body twist ``(omega, v_x, v_y+)``
  held over the step (:func:`se2_step`): constant velocities give the exact circle.

Both are compiled kernels (``controllers._jit.kernel``): one formulation per robot, called by the
batch step over the robots and by the scalar functions ``lateral_step`` and ``se2_step``.
"""

from .batch import IdealBatchPlant, UnicycleBatchPlant
from .kernels import NONFINITE, lateral_step, moreau_step, se2_exp, se2_step
from .reduced import ReducedDynamics, ReducedParams
from .single import IdealPlant, UnicyclePlant

__all__ = [
    "NONFINITE",
    "IdealBatchPlant",
    "IdealPlant",
    "ReducedDynamics",
    "ReducedParams",
    "UnicycleBatchPlant",
    "UnicyclePlant",
    "lateral_step",
    "moreau_step",
    "se2_exp",
    "se2_step",
]
