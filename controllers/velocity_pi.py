"""A PI on the measured body velocities (omega, v_x) -> side torques: the stability study's device.

Each side's two wheels together; with e_v = v_xd - v_x [m/s] and e_w = omega_d - omega [rad/s]
(body frame) and the integrals I_v = int e_v dt [m], I_w = int e_w dt [rad]:

    tau_L + tau_R = kp_v e_v + ki_v I_v,    tau_R - tau_L = kp_w e_w + ki_w I_w

Each side is clipped to +-tau_side_max. Anti-windup: while either side's raw command exceeds the
limit (``saturated``) both integrals hold. It reads no wheel speeds and uses no model, so it
measures the plant rather than compensating it: ``studies/stability_boundary.py`` drives the
robot on steady circles with it to find where the ICR leaves the wheelbase. It is not a scenario
torque layer (``[torque_layer]`` offers backstepping and the wheel-speed PI), but it is one batch
like them (``controllers.laws.TorqueLayerBatch``).

One formulation: the compiled per-robot ``_step_one`` looped by :class:`VelocityPIBatch`;
:class:`VelocityPI` is the single-robot API over a batch of one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._bind import bind_kernel
from ._checks import finite as _finite
from ._checks import nonnegative as _nonnegative
from ._checks import params_tuple, row_columns
from ._checks import positive as _positive
from ._jit import kernel
from .laws import N_DIAG, TorqueLayerBase

__all__ = ["VelocityPI", "VelocityPIBatch", "VelocityPIParams"]


@dataclass(frozen=True)
class VelocityPIParams:
    """Gains of the velocity PI on side torques.

    Attributes:
        kp_v: [N m / (m/s)].
        ki_v: [N m / m].
        kp_w: [N m / (rad/s)].
        ki_w: [N m / rad].
    """

    kp_v: float = 60.0
    ki_v: float = 200.0
    kp_w: float = 16.0
    ki_w: float = 80.0

    def __post_init__(self) -> None:
        _positive("kp_v", self.kp_v)
        _nonnegative("ki_v", self.ki_v)
        _positive("kp_w", self.kp_w)
        _nonnegative("ki_w", self.ki_w)


_F8 = np.float64
#: A robot's row of the batch's one work array, named: its state, its gains and the last step's
#: diagnostics, every field float64. The kernel reads the (n,) record view of the (n, N_WS) float
#: array; ``state``, ``prm`` and ``diag`` are its float views.
ROW = np.dtype(
    [
        # state
        ("int_v", _F8),  # I_v = int e_v dt [m]
        ("int_w", _F8),  # I_w = int e_w dt [rad]
        # parameters
        ("kp_v", _F8),  # [N m / (m/s)]
        ("ki_v", _F8),  # [N m / m]
        ("kp_w", _F8),  # [N m / (rad/s)]
        ("ki_w", _F8),  # [N m / rad]
        ("tau_side_max", _F8),  # one side's torque limit [N m]
        # the last step's diagnostics, columns controllers.laws.DIAG
        ("diag", _F8, (N_DIAG,)),
    ]
)
#: The float columns of the state, the parameters and the diagnostics in a row of ``ROW``.
N_STATE, _DIAG0, N_WS = row_columns(ROW, "kp_v", "diag")
N_PRM = _DIAG0 - N_STATE
assert N_WS == _DIAG0 + N_DIAG  # the diagnostics last


@kernel
def _step_one(i, eta, cmd, dt, tau, saturated, rows):  # type: ignore[no-untyped-def]
    """One physics step of robot i's PI: writes tau[i], saturated[i] and its row of ``rows``
    (records of ``ROW``: state, diagnostics)."""
    p = rows[i]
    od, vd = cmd[i, 0], cmd[i, 1]
    e_v = vd - eta[i, 1]
    e_w = od - eta[i, 0]
    i_v, i_w = p.int_v, p.int_w
    s = p.kp_v * e_v + p.ki_v * i_v
    d = p.kp_w * e_w + p.ki_w * i_w
    tau_l = 0.5 * (s - d)
    tau_r = 0.5 * (s + d)
    lim = p.tau_side_max
    sat = max(abs(tau_l), abs(tau_r)) > lim
    tau[i, 0] = min(max(tau_l, -lim), lim)
    tau[i, 1] = min(max(tau_r, -lim), lim)
    saturated[i] = sat
    g = p.diag
    iv, iw = p.ki_v * i_v, p.ki_w * i_w
    g[0], g[1], g[2], g[3], g[4], g[5] = tau_l, tau_r, od, vd, 0.0, 0.0
    g[6], g[7], g[8], g[9], g[10] = -e_w, -e_v, 0.5 * (iv - iw), 0.5 * (iv + iw), math.nan
    if not sat:
        p.int_v = i_v + e_v * dt
        p.int_w = i_w + e_w * dt


@kernel
def _step_batch(eta, cmd, dt, active, tau, saturated, rows):  # type: ignore[no-untyped-def]
    """_step_one for every active robot (``rows``: the (n,) records of ``ROW``)."""
    for i in range(eta.shape[0]):
        if active[i]:
            _step_one(i, eta, cmd, dt, tau, saturated, rows)


class VelocityPIBatch(TorqueLayerBase):
    """Velocity PIs on side torques for N robots.

    Args:
        params: one :class:`VelocityPIParams` per robot.
        tau_side_max: torque limit of one side [N m] = 2 x the per-wheel actuator limit.

    Attributes:
        n: number of robots.
        needs_wheel_speed: False (the PI reads the body velocities).
        diag: (n, N_DIAG) the last step's diagnostics (``controllers.laws.DIAG``): ``eta_ref`` is
            the raw command, ``error`` eta* - command, ``estimate`` the integral terms as side
            torques (L, R) [N m], ``mu_hat`` NaN.
        state: (n, N_STATE) the integrals (I_v [m], I_w [rad]); prm (n, N_PRM) the gains and
            the side limit: float views of one (n, N_WS) work array, which the kernel reads as
            n records of ``ROW``, by field name.
    """

    needs_wheel_speed = False

    def __init__(self, params: Sequence[VelocityPIParams], tau_side_max: float) -> None:
        params = params_tuple(params, VelocityPIParams)
        self.params = params
        self.n = len(params)
        self.tau_side_max = _positive("tau_side_max", tau_side_max)
        self._work_array(N_STATE, N_PRM)
        self._rows = rows = self._ws.view(ROW).reshape(self.n)  # the same memory, named
        for row, p in zip(rows, params, strict=True):
            row["kp_v"], row["ki_v"], row["kp_w"], row["ki_w"] = p.kp_v, p.ki_v, p.kp_w, p.ki_w
            row["tau_side_max"] = self.tau_side_max

    def reset(self) -> None:
        """Zero every integral."""
        self.state[:] = 0.0

    _kernel = staticmethod(_step_batch)

    def _kernel_args(self, eta, wheel_speed, cmd, cross, dt, active, tau, saturated):  # type: ignore[no-untyped-def]
        """The batch kernel's arguments (see ``controllers.laws.TorqueLayerBase``)."""
        return (eta, cmd, dt, active, tau, saturated, self._rows)


class VelocityPI:
    """The velocity PI of one robot (a :class:`VelocityPIBatch` of one), called every step.

    Args:
        params: the gains.
        side_max: the side limit [N m] (2 wheels x the motor's tau_max, as
            ``ssmr_mj.plant.MujocoPlant.set_torques``).
        dt: the physics step [s].
    """

    def __init__(self, params: VelocityPIParams, side_max: float, dt: float) -> None:
        # the batch checks params: one message for both APIs
        self.params = params
        self.batch = VelocityPIBatch([params], side_max)
        self.side_max = self.batch.tau_side_max
        self.dt = _positive("dt", dt)
        self._eta = np.zeros((1, 3))
        self._cmd = np.zeros((1, 2))
        self._active = np.ones(1, dtype=bool)
        self._tau = np.zeros((1, 2))
        self._sat = np.zeros(1, dtype=bool)
        # the batch's kernel bound once to these one-row buffers (a call every physics step)
        self._step = bind_kernel(
            _step_batch, self._eta, self._cmd, self.dt, self._active, self._tau, self._sat,
            self.batch._rows,
        )  # fmt: skip

    @property
    def int_v(self) -> float:
        """The integral of e_v [m]."""
        return float(self.batch._rows["int_v"][0])

    @property
    def int_w(self) -> float:
        """The integral of e_w [rad]."""
        return float(self.batch._rows["int_w"][0])

    def reset(self) -> None:
        """Zero both integrals."""
        self.batch.reset()

    def __call__(
        self, omega_d: float, v_xd: float, omega: float, v_x: float
    ) -> tuple[float, float, bool]:
        """Side torques (tau_L, tau_R) [N m], clipped, and whether the raw ones exceeded the limit
        (the integrals then held), for the command (omega_d [rad/s], v_xd [m/s]) and the measured
        (omega [rad/s], v_x [m/s])."""
        self._cmd[0, 0] = _finite("omega_d", omega_d)
        self._cmd[0, 1] = _finite("v_xd", v_xd)
        self._eta[0, 0] = _finite("omega", omega)
        self._eta[0, 1] = _finite("v_x", v_x)
        self._step()
        return float(self._tau[0, 0]), float(self._tau[0, 1]), bool(self._sat[0])
