"""The baseline torque layer ROS/Gazebo users run: a PI on each side's wheel speed.

The kinematic command (omega_d, v_xd) is turned into side wheel-speed targets by the no-skid
relation w_L = (v_xd - c omega_d) / r, w_R = (v_xd + c omega_d) / r [rad/s], and each side's
torque is a PI on the error to the mean measured speed of its two wheels:

    tau_S = kp (w_S* - w_S) + x_S,   x_S-dot = ki (w_S* - w_S)   (S = L, R)

Anti-windup by conditional integration: a side's integrator x_S is frozen while that side
saturates and its error would push it further into saturation. Saturation is the same
yaw-priority box as the backstepping layer (:func:`controllers.backstepping.saturate_sides`).

On a skidding robot this layer does not achieve the commanded (omega, v_x): the wheels turn at
the targets but the body skids (DESIGN.md, pitfalls). It is here as the baseline to compare with.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers._checks import nonnegative as _nonnegative
from controllers._checks import positive as _positive
from controllers._checks import vector as _vector
from controllers.backstepping import TorqueOutput, saturate_sides
from controllers.errors import ControllerError


@dataclass(frozen=True)
class WheelPIParams:
    """Gains of the wheel-speed PI (scenario values).

    Attributes:
        kp: proportional gain [N m s / rad] (side torque per wheel-speed error).
        ki: integral gain [N m / rad].
        anti_windup: conditional integration while saturated (False only for comparisons).
    """

    kp: float = 0.4
    ki: float = 4.0
    anti_windup: bool = True

    def __post_init__(self) -> None:
        _positive("kp", self.kp)
        _nonnegative("ki", self.ki)
        if not isinstance(self.anti_windup, bool):
            raise ControllerError(f"anti_windup must be a bool, got {self.anti_windup!r}")


class WheelSpeedPI:
    """Per-side wheel-speed PI.

    Args:
        params: gains, see :class:`WheelPIParams`.
        c: half track [m].  r: wheel radius [m].
        tau_side_max: torque limit of one side [N m] = 2 x the per-wheel actuator limit.
    """

    def __init__(self, params: WheelPIParams, c: float, r: float, tau_side_max: float) -> None:
        if not isinstance(params, WheelPIParams):
            raise ControllerError(f"params must be WheelPIParams, got {type(params).__name__}")
        self.params = params
        self.c = _positive("c", c)
        self.r = _positive("r", r)
        self.tau_side_max = _positive("tau_side_max", tau_side_max)
        self.integral = np.zeros(2)

    def reset(self) -> None:
        """Zero both integrators."""
        self.integral = np.zeros(2)

    def targets(self, eta_d: np.ndarray) -> np.ndarray:
        """Side wheel-speed targets (w_L, w_R) [rad/s] from (omega_d [rad/s], v_xd [m/s])."""
        eta_d = _vector("eta_d", eta_d, 2)
        return np.array(
            [(eta_d[1] - self.c * eta_d[0]) / self.r, (eta_d[1] + self.c * eta_d[0]) / self.r]
        )

    def torques(
        self,
        eta: np.ndarray,
        eta_d: np.ndarray,
        dt: float,
        wheel_speed: np.ndarray,
    ) -> TorqueOutput:
        """Side torques for one physics step.

        Args:
            eta: measured (omega [rad/s], v_x [m/s], v_y [m/s]), body frame; only reported in
                ``error`` (the PI itself uses the wheel speeds).
            eta_d: commanded (omega_d [rad/s], v_xd [m/s]), body frame, held between updates.
            dt: physics time step [s].
            wheel_speed: measured spin rate of each wheel [rad/s], paper order (fl, rl, rr, fr),
                positive rolls the robot forward.

        Returns a :class:`~controllers.backstepping.TorqueOutput` whose ``eta_ref`` is the raw
        command, ``error`` is eta* - eta_d and ``estimate`` the integral torques (L, R) [N m].
        """
        eta = _vector("eta", eta, 3)
        w_target = self.targets(eta_d)
        dt = _positive("dt", dt)
        w = _vector("wheel_speed", wheel_speed, 4)
        w_side = np.array([0.5 * (w[0] + w[1]), 0.5 * (w[2] + w[3])])
        err = w_target - w_side
        req = self.params.kp * err + self.integral
        tl, tr, sat = saturate_sides(float(req[0]), float(req[1]), self.tau_side_max)
        out = TorqueOutput(
            tau_L=float(tl),
            tau_R=float(tr),
            saturated=sat,
            tau_L_request=float(req[0]),
            tau_R_request=float(req[1]),
            eta_ref=np.asarray(eta_d, dtype=float).copy(),
            eta_ref_dot=np.zeros(2),
            error=eta[:2] - np.asarray(eta_d, dtype=float),
            estimate=self.integral.copy(),
        )
        applied = np.array([tl, tr])
        for i in range(2):
            cut = req[i] - applied[i]  # > 0: clipped from above
            winding = cut * err[i] > 0.0
            if not (self.params.anti_windup and winding):
                self.integral[i] += dt * self.params.ki * err[i]
        return out
