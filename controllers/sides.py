"""What every torque layer shares: its output for one robot and one step (:class:`TorqueOutput`,
read from the ``controllers.laws.DIAG`` columns of a batch's diagnostics) and the yaw-priority
saturation of the side torques (:func:`saturate_sides`, and :func:`saturate_kernel` for the
layers' kernels). The backstepping layer and the wheel-speed PI both use them; neither imports
the other."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jit import kernel
from ._pymath import py_max, py_min

__all__ = ["TorqueOutput", "count_saturated", "saturate_kernel", "saturate_sides"]


@kernel
def count_saturated(sat_steps, sat):  # type: ignore[no-untyped-def]
    """sat_steps_i += 1 where sat_i, for every robot (n,): the torque steps that saturated (a
    loop's count between samples)."""
    for i in range(sat_steps.shape[0]):
        if sat[i]:
            sat_steps[i] += 1


@kernel
def saturate_kernel(tau_l, tau_r, tau_side_max):  # type: ignore[no-untyped-def]
    """(tau_L, tau_R, saturated) of :func:`saturate_sides`, as a kernel for other kernels."""
    d_req = tau_r - tau_l
    s_req = tau_r + tau_l
    d = py_min(py_max(d_req, -2.0 * tau_side_max), 2.0 * tau_side_max)
    s_lim = 2.0 * tau_side_max - abs(d)
    s = py_min(py_max(s_req, -s_lim), s_lim)
    if d == d_req and s == s_req:
        return tau_l, tau_r, False
    return 0.5 * (s - d), 0.5 * (s + d), True


def saturate_sides(tau_l: float, tau_r: float, tau_side_max: float) -> tuple[float, float, bool]:
    """Saturate side torques at +-tau_side_max [N m] with yaw priority.

    The difference D = tau_R - tau_L is clipped to +-2 tau_side_max first; the sum S is then
    clipped to +-(2 tau_side_max - |D|), the most that both sides can still carry. Inside the box
    the torques pass unchanged. Returns (tau_L, tau_R, saturated).
    """
    tl, tr, sat = saturate_kernel(float(tau_l), float(tau_r), float(tau_side_max))
    return tl, tr, bool(sat)


@dataclass(frozen=True)
class TorqueOutput:
    """One output of a torque layer.

    Attributes:
        tau_L: left side torque (wheels 1, 2 together) [N m], applied (saturated).
        tau_R: right side torque (wheels 3, 4 together) [N m], applied (saturated).
        saturated: True when the applied torques differ from the law's request.
        tau_L_request: left side torque the law asked for before saturation [N m].
        tau_R_request: right side torque the law asked for before saturation [N m].
        eta_ref: the velocity (omega [rad/s], v_x [m/s]) the layer tracked this step, body frame
            (the filtered command for backstepping, the raw command for the PI).
        eta_ref_dot: its time derivative [rad/s^2, m/s^2] (zeros for the PI).
        error: tracking error e = eta* - eta_ref [rad/s, m/s].
        estimate: adaptive offset d_hat (M [N m], F [N]) or the PI's integral torques (L, R) [N m].
        mu_hat: the backstepping layer's friction estimate used this step [-] (NaN for the PI).
    """

    tau_L: float
    tau_R: float
    saturated: bool
    tau_L_request: float
    tau_R_request: float
    eta_ref: np.ndarray
    eta_ref_dot: np.ndarray
    error: np.ndarray
    estimate: np.ndarray
    mu_hat: float = float("nan")

    @property
    def wheel_torques(self) -> np.ndarray:
        """Per-wheel torques [N m], paper order (fl, rl, rr, fr): each side split equally."""
        return np.array([self.tau_L, self.tau_L, self.tau_R, self.tau_R]) / 2.0

    @classmethod
    def from_row(cls, tau: np.ndarray, saturated: object, diag: np.ndarray) -> TorqueOutput:
        """One robot's output from a batch's rows: tau (2,) applied (tau_L, tau_R) [N m],
        saturated, and diag (N_DIAG,) in the columns of ``controllers.laws.DIAG``."""
        d = diag.tolist()
        tl, tr = tau.tolist()
        return cls(
            tau_L=tl,
            tau_R=tr,
            saturated=bool(saturated),
            tau_L_request=d[0],
            tau_R_request=d[1],
            eta_ref=np.array(d[2:4]),
            eta_ref_dot=np.array(d[4:6]),
            error=np.array(d[6:8]),
            estimate=np.array(d[8:10]),
            mu_hat=d[10],
        )
