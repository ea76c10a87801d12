"""The single-robot facades ``IdealPlant`` and ``UnicyclePlant`` over the batch of one."""

from __future__ import annotations

from typing import Literal, Self

import numpy as np

from ..one_robot import OneRobot
from ..plant_base import Geometry, Measurement
from .batch import (
    IdealBatchPlant,
    UnicycleBatchPlant,
    _finite_scalar,
    _model_args,
    _VelocityBatch,
)

# --------------------------------------------------------------------------------------------
# The single-robot facades
# --------------------------------------------------------------------------------------------


class _VelocityPlant(OneRobot):
    """One robot of a velocity-input plant: the batch plant of one behind today's API (``step``
    and ``wheel_contact_xy`` are ``OneRobot``'s, the batch's own calls)."""

    input_kind: Literal["torque", "velocity"] = "velocity"
    _batch_cls: type[_VelocityBatch] = _VelocityBatch
    batch_plant: _VelocityBatch

    def __init__(
        self, geometry: Geometry | None = None, dt: float | None = None, mu: object | None = None
    ) -> None:
        super().__init__(self._batch_cls(geometry, dt, mu, n=1))  # it checks mu (same messages)
        self.geometry: Geometry = self.batch_plant.geometry
        self.dt: float = self.batch_plant.dt
        self._cmd = np.zeros((1, 2))

    @classmethod
    def from_model(cls, mj_model: object, mu: object | None = None) -> Self:
        """The plant for an already compiled ``mujoco.MjModel``: its geometry, time step and (unless
        ``mu`` is given) its wheel geoms' sliding friction, without compiling the MJCF again."""
        return cls(*_model_args(mj_model, mu))

    # -- state --------------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulation time [s] since the last reset (steps * dt, no accumulated round-off)."""
        return int(self.batch_plant.steps[0]) * self.dt

    @property
    def mu(self) -> np.ndarray:
        """Each wheel's friction coefficient mu_i [-], paper order (copy)."""
        return self.batch_plant.mu[0].copy()

    @property
    def command(self) -> tuple[float, float]:
        """The held command (omega [rad/s], v_x [m/s]), body frame."""
        omega, v_x = self.batch_plant.eta[0, :2].tolist()
        return (omega, v_x)

    def reset(self, q: np.ndarray, eta: np.ndarray | None = None) -> None:
        """Place the robot at pose q with body velocity eta (default zero); time restarts at 0.

        Args:
            q: (theta [rad], X [m], Y [m]), world frame.
            eta: (omega [rad/s], v_x [m/s], v_y [m/s]), body frame. Its (omega, v_x) also becomes
                the held command until :meth:`set_velocity` is called.
        """
        self._reset(q, eta, "pose q", "velocity eta")

    def set_velocity(self, omega: float, v_x: float) -> None:
        """Set the command (omega [rad/s], v_x [m/s]), body frame; held from the next step on."""
        self._cmd[0, 0] = _finite_scalar("omega", omega)
        self._cmd[0, 1] = _finite_scalar("v_x", v_x)
        self.batch_plant.set_velocity(self._cmd, self._one)

    def set_friction(self, mu: object) -> None:
        """Set mu_i [-] of the four wheels (a scalar sets all); each finite and > 0."""
        self.batch_plant.set_friction(mu)  # the batch of one checks it (the same messages)

    # -- measurement --------------------------------------------------------------------------

    @property
    def eta(self) -> np.ndarray:
        """(omega [rad/s], v_x [m/s], v_y [m/s]) now, body frame."""
        return self.batch_plant.eta[0].copy()

    def wheel_lateral_force(self) -> np.ndarray:
        """Lateral force F_ryi on each wheel over the last step [N], body frame +y, paper order."""
        return self.batch_plant.lateral_force[0].copy()

    def measure(self) -> Measurement:
        """The state now, as the kinematic values of the paper's model.

        ``eta`` is (commanded omega, commanded v_x, integrated v_y); ``p_ix = -v_y/omega``;
        ``v_yi = v_y + omega x_i``; ``normal_force`` is the static loads gamma_i m g / 2;
        ``wheel_speed`` is what rolling wheels would spin at, (v_x - c omega)/r on the left and
        (v_x + c omega)/r on the right, and ``slip`` is zero: this model has no longitudinal wheel
        dynamics, so these two are kinematic values, not measured ones.
        """
        return super().measure()


class IdealPlant(_VelocityPlant):
    """The paper's SSMR model for one robot: kinematics (1), lateral dynamics (12), Coulomb (10).

    Input: the body velocities (omega [rad/s], v_x [m/s]) via :meth:`set_velocity`, held over each
    step; v_y [m/s] (body frame) follows (12) with F_ryi = -mu_i N_i sgn(v_yi), N_i the static
    loads. v_y is integrated by Moreau time-stepping (exact solution of the backward-Euler
    inclusion, :func:`lateral_step`), the pose by the exact SE(2) exponential (:func:`se2_step`).
    The facade of :class:`IdealBatchPlant` with N = 1.

    Args:
        geometry: robot parameters; default: read from the default MJCF scene
            (``ssmr_mj.model.load_geometry()``).
        dt: step [s]; default: the MJCF's physics time step.
        mu: friction coefficient of each wheel [-] (a scalar sets all four); finite, > 0;
            default: the MJCF wheel geoms' sliding friction (0.7 in the shipped model).
    """

    _batch_cls = IdealBatchPlant


class UnicyclePlant(_VelocityPlant):
    """The unicycle model (16): kinematics (1) with v_y = 0 (p_Ix = 0), the paper's Figs. 7, 8.

    Same interface as :class:`IdealPlant`; ``mu`` is only reported by :meth:`measure` (the lateral
    constraint is ideal). :meth:`wheel_lateral_force` returns the constraint force that holds
    v_y = 0, m v_x omega in total, shared in proportion to the static loads [N], body frame.
    A nonzero v_y in :meth:`reset` is an InputError. The facade of :class:`UnicycleBatchPlant`.
    """

    _batch_cls = UnicycleBatchPlant
