"""The baseline torque layer ROS/Gazebo users run: a PI on each side's wheel speed.

The kinematic command (omega_d, v_xd) is turned into side wheel-speed targets as ROS 2
``diff_drive_controller`` turns a ``cmd_vel`` into wheel commands, with its multipliers: the
effective separation W = m 2c (``wheel_separation_multiplier`` m, physical track 2c) and the
effective radii r_L = k_L r, r_R = k_R r (``left/right_wheel_radius_multiplier``),

    w_L = (v_xd - omega_d W / 2) / r_L,   w_R = (v_xd + omega_d W / 2) / r_R   [rad/s],

which with m = k_L = k_R = 1 (the defaults) is the no-skid relation (v_xd -+ c omega_d) / r,
bit for bit. Each side's torque is a PI on the error to the mean measured speed of its two
wheels:

    tau_S = kp (w_S* - w_S) + x_S,   x_S-dot = ki (w_S* - w_S)   (S = L, R)

Anti-windup by conditional integration: a side's integrator x_S is frozen while that side
saturates and its error would push it further into saturation. Saturation is the same
yaw-priority box as the backstepping layer (:func:`controllers.sides.saturate_sides`).

On a skidding robot the no-skid targets (multipliers 1) do not achieve the commanded
(omega, v_x): the wheels turn at the targets but the body skids and turns short. A calibrated
``wheel_separation_multiplier`` (the effective track over the physical one, ``ssmr-mj
calibrate``) makes the wheels turn faster apart in proportion, which is what ROS users run on a
skid-steer robot (docs/torque_layer.md). It is here as the baseline to compare with.

One formulation: the compiled per-robot ``_step_one`` looped by :class:`WheelPIBatch`;
:class:`WheelSpeedPI` is the single-robot API over a batch of one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._checks import nonnegative as _nonnegative
from ._checks import params_tuple, row_columns
from ._checks import positive as _positive
from ._checks import vector as _vector
from ._jit import kernel
from .errors import ControllerError
from .laws import N_DIAG, TorqueLayerBase
from .sides import TorqueOutput, saturate_kernel

__all__ = [
    "MULTIPLIER_KEYS",
    "WheelPIBatch",
    "WheelPIParams",
    "WheelSpeedPI",
    "wheel_odometry",
    "wheel_targets",
]

#: The multipliers' keys, ``diff_drive_controller``'s parameter names, in its order.
MULTIPLIER_KEYS = (
    "wheel_separation_multiplier",
    "left_wheel_radius_multiplier",
    "right_wheel_radius_multiplier",
)


@dataclass(frozen=True)
class WheelPIParams:
    """Gains of the wheel-speed PI (scenario values).

    Attributes:
        kp: proportional gain [N m s / rad] (side torque per wheel-speed error).
        ki: integral gain [N m / rad].
        anti_windup: conditional integration while saturated (False only for comparisons).
        wheel_separation_multiplier: m [-], > 0: the targets use the effective separation
            m x the physical track 2c, as ``diff_drive_controller``'s parameter of that name.
            Unset: 1, or the calibration file's value.
        left_wheel_radius_multiplier: k_L [-], > 0: the left targets use the radius k_L r.
            Unset: 1, or the calibration file's value.
        right_wheel_radius_multiplier: k_R [-], > 0: the same for the right side.
        calibration: a ``calibration.json`` or ROS 2 ``diff_drive.yaml`` (written by
            ``ssmr-mj calibrate``), relative to the scenario file's folder or absolute, whose
            three multipliers fill those left unset (a multiplier given here overrides the
            file's). Read by ``ssmr_mj`` when the scenario is loaded (``controllers`` reads
            no file).
            Unset: no file.
    """

    kp: float = 0.4
    ki: float = 4.0
    anti_windup: bool = True
    wheel_separation_multiplier: float | None = None
    left_wheel_radius_multiplier: float | None = None
    right_wheel_radius_multiplier: float | None = None
    calibration: str | None = None

    def __post_init__(self) -> None:
        _positive("kp", self.kp)
        _nonnegative("ki", self.ki)
        if not isinstance(self.anti_windup, bool):
            raise ControllerError(f"anti_windup must be a bool, got {self.anti_windup!r}")
        for name in MULTIPLIER_KEYS:
            v = getattr(self, name)
            if v is not None:
                _positive(name, v)
        if self.calibration is not None and (
            not isinstance(self.calibration, str) or not self.calibration.strip()
        ):
            raise ControllerError(f"calibration must be a file path, got {self.calibration!r}")

    @property
    def multipliers(self) -> tuple[float, float, float]:
        """(m, k_L, k_R) [-]: the multipliers the targets use (an unset one is 1).

        Raises:
            ControllerError: ``calibration`` names a file whose values were not filled in
                (``ssmr_mj`` fills them when it loads the scenario).
        """
        vals = [getattr(self, k) for k in MULTIPLIER_KEYS]
        if self.calibration is not None and None in vals:
            missing = ", ".join(k for k, v in zip(MULTIPLIER_KEYS, vals, strict=True) if v is None)
            raise ControllerError(
                f"calibration {self.calibration!r} is not read here: {missing} unset "
                "(load the scenario with ssmr_mj, or give the multipliers)"
            )
        return tuple(1.0 if v is None else float(v) for v in vals)  # type: ignore[return-value]


_F8 = np.float64
#: A robot's row of the batch's one work array, named: its state, its parameters (gains, then
#: the effective geometry and the side torque limit) and the last step's diagnostics, every field
#: float64 (one kernel argument instead of three). The kernel reads the (n,) record view of the
#: (n, N_WS) float array; ``state``, ``prm`` and ``diag`` are its float views.
ROW = np.dtype(
    [
        # state
        ("integral", _F8, (2,)),  # the integral torques (x_L, x_R) [N m]
        # parameters
        ("kp", _F8),  # proportional gain [N m s / rad]
        ("ki", _F8),  # integral gain [N m / rad]
        ("freeze", _F8),  # 1: anti-windup (conditional integration)
        ("c", _F8),  # effective half separation m c [m]
        ("r_l", _F8),  # effective left radius k_L r [m]
        ("r_r", _F8),  # effective right radius k_R r [m]
        ("tau_side_max", _F8),  # one side's torque limit [N m]
        # the last step's diagnostics, columns controllers.laws.DIAG
        ("diag", _F8, (N_DIAG,)),
    ]
)
#: The float columns of the state, the parameters and the diagnostics in a row of ``ROW``.
N_STATE, _DIAG0, N_WS = row_columns(ROW, "kp", "diag")
N_PRM = _DIAG0 - N_STATE
assert N_WS == _DIAG0 + N_DIAG  # the diagnostics last


@kernel
def _targets(od, vd, c, rl, rr):  # type: ignore[no-untyped-def]
    """Side wheel-speed targets (w_L, w_R) [rad/s] of (omega_d [rad/s], v_xd [m/s]); c the
    effective half separation, rl, rr the effective radii [m]."""
    return (vd - c * od) / rl, (vd + c * od) / rr


def wheel_targets(
    omega: float, v_x: float, c: float, r: float, multipliers: Sequence[float] = (1.0, 1.0, 1.0)
) -> tuple[float, float]:
    """The side wheel-speed targets (w_L, w_R) [rad/s] of a body command (omega [rad/s],
    v_x [m/s]), as ``diff_drive_controller``: half track c and radius r [m] of the robot,
    multipliers (m, k_L, k_R) [-] (``MULTIPLIER_KEYS``)."""
    m, kl, kr = multipliers
    return _targets(float(omega), float(v_x), m * c, kl * r, kr * r)


def wheel_odometry(
    w_l: float, w_r: float, c: float, r: float, multipliers: Sequence[float] = (1.0, 1.0, 1.0)
) -> tuple[float, float]:
    """The body velocity (omega [rad/s], v_x [m/s]) that ``diff_drive_controller``'s odometry
    reads from side wheel speeds (w_L, w_R) [rad/s]: v_x = (k_L r w_L + k_R r w_R) / 2,
    omega = (k_R r w_R - k_L r w_L) / (m 2c); the inverse of :func:`wheel_targets`."""
    m, kl, kr = multipliers
    vl, vr = kl * r * w_l, kr * r * w_r
    return (vr - vl) / (2.0 * m * c), 0.5 * (vl + vr)


@kernel
def _step_one(i, eta, wheel_speed, cmd, dt, tau, saturated, rows):  # type: ignore[no-untyped-def]
    """One physics step of robot i's PI: writes tau[i], saturated[i] and its row of ``rows``
    (records of ``ROW``: state, diagnostics)."""
    p = rows[i]
    state = p.integral
    od, vd = cmd[i, 0], cmd[i, 1]
    t0, t1 = _targets(od, vd, p.c, p.r_l, p.r_r)
    w = wheel_speed[i]
    err0 = t0 - 0.5 * (w[0] + w[1])
    err1 = t1 - 0.5 * (w[2] + w[3])
    x0, x1 = state[0], state[1]
    kp = p.kp
    req0 = kp * err0 + x0
    req1 = kp * err1 + x1
    tl, tr, sat = saturate_kernel(req0, req1, p.tau_side_max)
    tau[i, 0], tau[i, 1] = tl, tr
    saturated[i] = sat
    d = p.diag
    d[0], d[1], d[2], d[3], d[4], d[5] = req0, req1, od, vd, 0.0, 0.0
    d[6], d[7], d[8], d[9], d[10] = eta[i, 0] - od, eta[i, 1] - vd, x0, x1, math.nan
    aw = p.freeze != 0.0
    if not (aw and (req0 - tl) * err0 > 0.0):  # > 0: clipped and winding further
        state[0] = x0 + dt * p.ki * err0
    if not (aw and (req1 - tr) * err1 > 0.0):
        state[1] = x1 + dt * p.ki * err1


@kernel
def _step_batch(eta, wheel_speed, cmd, dt, active, tau, saturated, rows):  # type: ignore[no-untyped-def]
    """_step_one for every active robot (``rows``: the (n,) records of ``ROW``)."""
    for i in range(eta.shape[0]):
        if active[i]:
            _step_one(i, eta, wheel_speed, cmd, dt, tau, saturated, rows)


class WheelPIBatch(TorqueLayerBase):
    """Per-side wheel-speed PIs for N robots on one model.

    Args:
        params: one :class:`WheelPIParams` per robot (its multipliers scale c and r per robot).
        c: half track [m].  r: wheel radius [m] (the physical ones, from the model).
        tau_side_max: torque limit of one side [N m] = 2 x the per-wheel actuator limit.

    Attributes:
        n: number of robots.
        multipliers: (n, 3) each robot's (m, k_L, k_R) [-].
        needs_wheel_speed: True (the PI reads the wheel speeds).
        diag: (n, N_DIAG) the last step's diagnostics (``controllers.laws.DIAG``): ``eta_ref`` is
            the raw command, ``error`` eta* - command, ``estimate`` the integral torques (L, R)
            [N m], ``mu_hat`` NaN.
        prm: (n, N_PRM) gains and effective geometry (the parameter fields of ``ROW``).
        state: (n, N_STATE) the integral torques (L, R) [N m] (the state field of ``ROW``).
        (state, prm and diag are float views of one (n, N_WS) work array; the kernel reads it
        as n records of ``ROW``, by field name.)
    """

    needs_wheel_speed = True

    def __init__(
        self, params: Sequence[WheelPIParams], c: float, r: float, tau_side_max: float
    ) -> None:
        params = params_tuple(params, WheelPIParams)
        self.params = params
        self.n = len(params)
        self.c = _positive("c", c)
        self.r = _positive("r", r)
        self.tau_side_max = _positive("tau_side_max", tau_side_max)
        self._work_array(N_STATE, N_PRM)
        self._rows = rows = self._ws.view(ROW).reshape(self.n)  # the same memory, named
        self.multipliers = np.array([p.multipliers for p in params], dtype=float).reshape(-1, 3)
        for row, p, (m, kl, kr) in zip(rows, params, self.multipliers, strict=True):
            row["kp"], row["ki"], row["freeze"] = p.kp, p.ki, float(p.anti_windup)
            row["c"], row["r_l"], row["r_r"] = m * self.c, kl * self.r, kr * self.r
            row["tau_side_max"] = self.tau_side_max

    def reset(self) -> None:
        """Zero every integrator."""
        self.state[:] = 0.0

    _kernel = staticmethod(_step_batch)

    def _kernel_args(self, eta, wheel_speed, cmd, cross, dt, active, tau, saturated):  # type: ignore[no-untyped-def]
        """The batch kernel's arguments (see ``controllers.laws.TorqueLayerBase``)."""
        return (eta, wheel_speed, cmd, dt, active, tau, saturated, self._rows)


class WheelSpeedPI:
    """Per-side wheel-speed PI for one robot (a :class:`WheelPIBatch` of one).

    Args:
        params: gains, see :class:`WheelPIParams`.
        c: half track [m].  r: wheel radius [m].
        tau_side_max: torque limit of one side [N m] = 2 x the per-wheel actuator limit.
    """

    def __init__(self, params: WheelPIParams, c: float, r: float, tau_side_max: float) -> None:
        # the batch checks params: one message for both APIs
        self.batch = WheelPIBatch([params], c, r, tau_side_max)
        self.params = params
        self.c, self.r, self.tau_side_max = self.batch.c, self.batch.r, self.batch.tau_side_max
        self._eta = np.zeros((1, 3))
        self._w = np.zeros((1, 4))
        self._cmd = np.zeros((1, 2))
        self._active = np.ones(1, dtype=bool)
        self._tau = np.zeros((1, 2))
        self._sat = np.zeros(1, dtype=bool)

    def reset(self) -> None:
        """Zero both integrators."""
        self.batch.reset()

    @property
    def integral(self) -> np.ndarray:
        """The integral torques (L, R) [N m] (a copy)."""
        return self.batch.state[0].copy()

    def targets(self, eta_d: np.ndarray) -> np.ndarray:
        """Side wheel-speed targets (w_L, w_R) [rad/s] from (omega_d [rad/s], v_xd [m/s]), with
        the params' multipliers."""
        od, vd = _vector("eta_d", eta_d, 2).tolist()
        p = self.batch._rows[0]
        return np.array(_targets(od, vd, float(p["c"]), float(p["r_l"]), float(p["r_r"])))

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

        Returns a :class:`~controllers.sides.TorqueOutput` whose ``eta_ref`` is the raw
        command, ``error`` is eta* - eta_d and ``estimate`` the integral torques (L, R) [N m].
        """
        self._eta[0] = _vector("eta", eta, 3)
        self._cmd[0] = _vector("eta_d", eta_d, 2)
        dt = _positive("dt", dt)
        self._w[0] = _vector("wheel_speed", wheel_speed, 4)
        b = self.batch
        _step_batch(self._eta, self._w, self._cmd, dt, self._active, self._tau, self._sat, b._rows)
        return TorqueOutput.from_row(self._tau[0], self._sat[0], b.diag[0])
