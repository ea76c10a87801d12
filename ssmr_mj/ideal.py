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

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Literal, Self

import numpy as np

from controllers._checks import finite, vector
from controllers._jit import kernel

from . import model as _model
from .errors import InputError, SimulationError
from .friction.terrain import wheel_point, wheel_points_batch
from .plant_base import (
    MEASURED,
    Geometry,
    Measurement,
    active_mask,
    check_out,
    friction_rows,
    icr_x,
    log_arrays,
    measurement_buffers,
    out_ok,
    rows,
)

__all__ = [
    "IdealBatchPlant",
    "IdealPlant",
    "UnicycleBatchPlant",
    "UnicyclePlant",
    "lateral_step",
    "se2_step",
]

# --------------------------------------------------------------------------------------------
# The two numerical building blocks, per robot (kernels)
# --------------------------------------------------------------------------------------------


@kernel
def moreau_step(v_y, omega, v_x, h, m, wheel_x, f_max, f):
    """One Moreau step of (12) with (10) (see :func:`lateral_step`); writes f, returns v+."""
    n = wheel_x.shape[0]
    u = v_y - h * v_x * omega  # free velocity: the step without friction
    k_of_m = h / m
    # the breakpoints s_i = -omega x_i (v+ at which wheel i has v_yi+ = 0), visited in ascending
    # order with ties merged; a tie group is represented by its first wheel's value
    last = 0.0
    for rnd in range(n):
        j_best = -1
        s_k = 0.0
        for j in range(n):
            s_j = -(omega * wheel_x[j])
            if rnd > 0 and not s_j > last:
                continue
            if j_best < 0 or s_j < s_k:
                j_best, s_k = j, s_j
        if j_best < 0:
            break
        last = s_k
        b_k = a_k = g_k = 0.0
        for i in range(n):
            s_i = -(omega * wheel_x[i])
            if s_i < s_k:
                b_k += f_max[i]
            elif s_i > s_k:
                a_k += f_max[i]
            else:
                g_k += f_max[i]
        # g(v) = v - u + (h/m) sum_i f_max_i Sgn(v - s_i), monotone; its value set at s_k:
        base = (s_k - u) + k_of_m * (b_k - a_k)
        if base + k_of_m * g_k < 0.0:
            continue  # root lies above s_k
        if base - k_of_m * g_k <= 0.0:
            # stick: v+ = s_k; the group's sign sigma in [-1, 1] closes the inclusion
            sigma = -base / k_of_m / g_k if g_k > 0.0 else 0.0
            sigma = sigma if sigma > -1.0 else -1.0  # only round-off can push it outside
            sigma = sigma if sigma < 1.0 else 1.0
            v_plus = s_k
        else:
            # slip in the open segment just below s_k: groups >= k have v_yi+ < 0
            sigma = -1.0
            v_plus = u - k_of_m * (b_k - a_k - g_k)
        for i in range(n):
            s_i = -(omega * wheel_x[i])
            f[i] = -f_max[i] if s_i < s_k else (f_max[i] if s_i > s_k else -sigma * f_max[i])
        return v_plus
    # slip above every breakpoint: all v_yi+ > 0
    total = 0.0
    for i in range(n):
        total += f_max[i]
        f[i] = -f_max[i]
    return u - k_of_m * total


def lateral_step(
    v_y: float,
    omega: float,
    v_x: float,
    h: float,
    m: float,
    wheel_x: np.ndarray,
    f_max: np.ndarray,
) -> tuple[float, np.ndarray]:
    """One Moreau (backward Euler, set-valued sign) step of the lateral dynamics (12) with (10).

    Solves exactly, for ``v+``, the monotone piecewise-linear inclusion

        m (v+ - v_y) / h + m v_x omega  in  -sum_i f_max_i Sgn(v+ + omega x_i),

    with ``Sgn`` the set-valued sign (``Sgn(0) = [-1, 1]``). The solution is unique; it is found by
    scanning the breakpoints ``v+ = -omega x_i`` in increasing order.

    Args:
        v_y: lateral velocity at the start of the step [m/s], body frame.
        omega: yaw rate held over the step [rad/s].
        v_x: longitudinal velocity held over the step [m/s], body frame.
        h: step length [s], > 0.
        m: mass [kg], > 0.
        wheel_x: body-frame x of each wheel contact [m], shape (k,).
        f_max: Coulomb force limit mu_i N_i of each wheel [N], shape (k,), >= 0.

    Returns:
        ``(v_plus, f)``: the lateral velocity at the end of the step [m/s] and each wheel's lateral
        friction force F_ryi [N] (body frame, +y) over the step, with ``f_i v_yi+ <= 0`` and
        ``|f_i| <= f_max_i``. Where a group of wheels at the same x sticks (``v_yi+ = 0``), their
        common reaction is shared in proportion to ``f_max_i``.
    """
    xs = np.ascontiguousarray(wheel_x, dtype=float).ravel()
    fm = np.ascontiguousarray(f_max, dtype=float).ravel()
    f = np.zeros(xs.shape[0])
    v_plus = moreau_step(float(v_y), float(omega), float(v_x), float(h), float(m), xs, fm, f)
    return float(v_plus), f


@kernel
def _sinc(x):
    """sin(x)/x; its Taylor series below |x| = 1e-4 (truncation error < 1e-18)."""
    if abs(x) < 1e-4:
        return 1.0 - x * x / 6.0
    return math.sin(x) / x


@kernel
def _py_square(v, h):
    """v ** 2 as Python's float power rounds it: libm's pow(v, 2.0), which differs from v * v in
    the last bit for ~0.1 % of v (kept so that the plant's trajectories stay those of its former
    Python formulation bit for bit). The exponent 2.0 + 0.0 * h (h finite) is opaque to the
    compiler, which would otherwise replace pow(v, 2.0) by v * v."""
    return v ** (2.0 + 0.0 * h)


@kernel
def se2_exp(theta, x, y, omega, v_x, v_y, h, out):
    """Pose (theta, X, Y) after holding the body twist (omega, v_x, v_y) for h, into out (3,)."""
    phi = omega * h
    s1 = _sinc(phi)  # sin(phi)/phi
    s2 = 0.5 * phi * _py_square(_sinc(0.5 * phi), h)  # (1 - cos(phi))/phi
    dx = h * (s1 * v_x - s2 * v_y)  # displacement in the body frame at the start of the step
    dy = h * (s2 * v_x + s1 * v_y)
    c, s = math.cos(theta), math.sin(theta)
    out[0] = theta + phi
    out[1] = x + c * dx - s * dy
    out[2] = y + s * dx + c * dy


def se2_step(q: np.ndarray, eta: np.ndarray, h: float) -> np.ndarray:
    """Exact pose after holding the body twist eta for h seconds (the SE(2) exponential).

    Args:
        q: pose (theta [rad], X [m], Y [m]), world frame.
        eta: (omega [rad/s], v_x [m/s], v_y [m/s]), body frame, constant over the step.
        h: duration [s].

    Returns:
        The new pose (theta + omega h, X, Y), world frame; theta is not wrapped.
    """
    out = np.empty(3)
    se2_exp(
        float(q[0]),
        float(q[1]),
        float(q[2]),
        float(eta[0]),
        float(eta[1]),
        float(eta[2]),
        float(h),
        out,
    )
    return out


# --------------------------------------------------------------------------------------------
# The batch kernels
# --------------------------------------------------------------------------------------------

#: Lateral models of the batch kernel.
_COULOMB, _UNICYCLE = 0, 1
#: ``status`` code of a robot whose state became non-finite.
NONFINITE = 1

# constants handed to the kernels in one array
_P_M, _P_H, _P_C, _P_R, _P_LOADSUM = range(5)
_P_WX = 5  # 4 wheel x [m]
_P_WY = 9  # 4 wheel y [m]
_P_LOADS = 13  # 4 static loads [N]
_P_SIZE = 17


@kernel
def _velocity_step(lateral_model, par, active, q, eta, lateral, mu, steps, status, bad):
    """One step of dt = par[_P_H] of each active robot with status 0; returns the new failures.

    eta[i, :2] is the held command; eta[i, 2] (v_y) follows the Moreau step of (12) with (10)
    (``lateral_model`` _COULOMB) or stays 0 with the constraint force m v_x omega shared in
    proportion to the static loads (_UNICYCLE); the pose follows the SE(2) exponential. A robot
    whose new state is not finite keeps its state, gets status NONFINITE and bad[i] = (v_y, theta,
    X, Y) tried.
    """
    m, h, loads_sum = par[_P_M], par[_P_H], par[_P_LOADSUM]
    wheel_x = par[_P_WX : _P_WX + 4]
    loads = par[_P_LOADS : _P_LOADS + 4]
    f_max = np.empty(4)
    f = np.empty(4)
    pose = np.empty(3)
    nfail = 0
    for i in range(q.shape[0]):
        if not active[i] or status[i] != 0:
            continue
        omega, v_x = eta[i, 0], eta[i, 1]
        if lateral_model == _UNICYCLE:
            v_plus = 0.0
            for k in range(4):
                f[k] = m * v_x * omega * loads[k] / loads_sum
        else:
            for k in range(4):
                f_max[k] = mu[i, k] * loads[k]
            v_plus = moreau_step(eta[i, 2], omega, v_x, h, m, wheel_x, f_max, f)
        se2_exp(q[i, 0], q[i, 1], q[i, 2], omega, v_x, v_plus, h, pose)
        if not (
            math.isfinite(v_plus)
            and math.isfinite(pose[0])
            and math.isfinite(pose[1])
            and math.isfinite(pose[2])
        ):
            status[i] = NONFINITE
            bad[i, 0] = v_plus
            bad[i, 1:] = pose
            nfail += 1
            continue
        eta[i, 2] = v_plus
        q[i] = pose
        lateral[i] = f
        steps[i] += 1
    return nfail


@kernel
def _rolling(par, eta, wheel_speed, i):
    """Robot i's kinematic wheel speeds [rad/s]: (v_x - c omega) / r left, (v_x + c omega) / r
    right (rolling without slip)."""
    c, r = par[_P_C], par[_P_R]
    omega, v_x = eta[i, 0], eta[i, 1]
    for k in range(4):
        side = -1.0 if k < 2 else 1.0  # left wheels at y = +c: v_xi = v_x - c omega
        wheel_speed[i, k] = (v_x + side * c * omega) / r


@kernel
def _command(cmd, active, par, eta, wheel_speed):
    """Hold cmd (N, 2) (omega [rad/s], v_x [m/s]) for the active robots; returns -1, or the first
    active robot whose command is not finite (then nothing is written)."""
    n = eta.shape[0]
    if cmd.ndim != 2 or cmd.shape[0] != n or cmd.shape[1] != 2:
        return -2
    if active.ndim != 1 or active.shape[0] != n:
        return -3
    for i in range(n):
        if active[i] and not (math.isfinite(cmd[i, 0]) and math.isfinite(cmd[i, 1])):
            return i
    for i in range(n):
        if active[i]:
            eta[i, 0] = cmd[i, 0]
            eta[i, 1] = cmd[i, 1]
            _rolling(par, eta, wheel_speed, i)
    return -1


@kernel
def _measure(
    par,
    q,
    eta,
    wheel_speed,
    mu,
    active,
    row,
    o_q,
    o_eta,
    o_pix,
    o_ws,
    o_slip,
    o_vy,
    o_nf,
    o_mu,
    o_xy,
):
    """Sample ``row`` of every active robot (see ``IdealBatchPlant.measure``); False, writing
    nothing, unless every log array is (N, S, ...) with row < S and active is (N,)."""
    n = q.shape[0]
    ok = (
        active.shape[0] == n
        and out_ok(o_q, n, row, (3,))
        and out_ok(o_eta, n, row, (3,))
        and out_ok(o_pix, n, row, ())
        and out_ok(o_ws, n, row, (4,))
        and out_ok(o_slip, n, row, (4,))
        and out_ok(o_vy, n, row, (4,))
        and out_ok(o_nf, n, row, (4,))
        and out_ok(o_mu, n, row, (4,))
        and out_ok(o_xy, n, row, (4, 2))
    )
    if not ok:
        return False
    wheel_x = par[_P_WX : _P_WX + 4]
    wheel_y = par[_P_WY : _P_WY + 4]
    loads = par[_P_LOADS : _P_LOADS + 4]
    for i in range(n):
        if not active[i]:
            continue
        omega, v_y = eta[i, 0], eta[i, 2]
        for j in range(3):
            o_q[i, row, j] = q[i, j]
            o_eta[i, row, j] = eta[i, j]
        o_pix[i, row] = icr_x(omega, v_y)
        for k in range(4):
            o_ws[i, row, k] = wheel_speed[i, k]
            o_slip[i, row, k] = 0.0
            o_vy[i, row, k] = v_y + omega * wheel_x[k]
            o_nf[i, row, k] = loads[k]
            o_mu[i, row, k] = mu[i, k]
        wheel_point(q[i, 0], q[i, 1], q[i, 2], wheel_x, wheel_y, o_xy[i, row])
    return True


# --------------------------------------------------------------------------------------------
# Validation helpers: one-line typed errors naming what is wrong
# --------------------------------------------------------------------------------------------


def _finite_vector(name: str, value: object, n: int) -> np.ndarray:
    """``value`` as n finite floats, else InputError naming ``name``."""
    return vector(name, value, n, InputError)  # type: ignore[arg-type]


def _finite_scalar(name: str, value: object) -> float:
    """``value`` as a finite float, else InputError naming ``name``."""
    return finite(name, value, InputError)


def _check_geometry(geometry: Geometry) -> Geometry:
    if not isinstance(geometry, Geometry):
        raise InputError(f"geometry must be a ssmr_mj.plant_base.Geometry, got {type(geometry)}")
    for name in ("a", "b", "c", "r", "m", "g"):
        val = getattr(geometry, name)
        if not (math.isfinite(val) and val > 0.0):
            raise InputError(f"geometry.{name} must be finite and > 0, got {val}")
    return geometry


def _model_defaults(
    geometry: Geometry | None, dt: float | None, mu: object | None
) -> tuple[Geometry, float, object]:
    """Fill geometry, dt and mu from the compiled default MJCF where not given (one compile)."""
    if geometry is None or dt is None or mu is None:
        mj_model = _model.load_model()
        if geometry is None:
            geometry = _model.read_geometry(mj_model)
        if dt is None:
            dt = float(mj_model.opt.timestep)
        if mu is None:
            mu = _mjcf_mu(mj_model)
    geometry = _check_geometry(geometry)
    dt = _finite_scalar("dt", dt)
    if dt <= 0.0:
        raise InputError(f"dt must be > 0 [s], got {dt}")
    return geometry, dt, mu


def _mjcf_mu(mj_model: object) -> np.ndarray:
    """The wheel geoms' sliding friction [-] of a compiled model, paper order."""
    wheel_geoms = _model.RobotIds.resolve(mj_model).wheel_geoms  # type: ignore[arg-type]
    return np.array(mj_model.geom_friction[wheel_geoms, 0], dtype=float)  # type: ignore[attr-defined]


# --------------------------------------------------------------------------------------------
# The batch plants
# --------------------------------------------------------------------------------------------


class _VelocityBatch:
    """N robots of a velocity-input plant: state, command, stepping, measurement (see subclasses).

    Attributes:
        n: number of robots N.
        input_kind: ``"velocity"``.
        geometry: robot parameters (one model for the batch).
        dt: step [s].
        q: (N, 3) pose (theta [rad], X [m], Y [m]) now, world frame; theta continuous.
        eta: (N, 3) (omega [rad/s], v_x [m/s], v_y [m/s]) now, body frame: the held command and the
            integrated v_y.
        wheel_speed: (N, 4) rolling speeds (v_x -+ c omega) / r [rad/s] of the command (kinematic:
            no wheel dynamics in this model).
        lateral_force: (N, 4) lateral force F_ryi on each wheel over the last step [N], body +y.
        mu: (N, 4) friction coefficient of each wheel [-].
        steps: (N,) steps taken since the reset (the time is steps * dt, no round-off).
        failed: (N,) bool, robots stopped by a non-finite state.
        n_failed: how many (an int: a loop can test it after every step for free).
        status: (N,) int32 failure code (0: none, NONFINITE), see ``describe``.
        reasons: one line per failed robot (None for the others).
    """

    input_kind: Literal["torque", "velocity"] = "velocity"
    _lateral: int = _COULOMB  # the lateral model of the batch kernel

    def __init__(
        self,
        geometry: Geometry | None = None,
        dt: float | None = None,
        mu: object | None = None,
        n: int = 1,
    ) -> None:
        """N robots of the given geometry, step dt [s] and wheel friction mu [-] (a number, 4
        numbers for every robot, or (N, 4)); defaults from the default MJCF. All at rest at the
        origin."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise InputError(f"n must be an integer >= 1, got {n!r}")
        self.n = int(n)
        self.geometry, self.dt, mu = _model_defaults(geometry, dt, mu)
        self.mu: np.ndarray = np.array(friction_rows(mu, self.n))  # its own copy
        g = self.geometry
        loads = g.static_loads
        par = np.zeros(_P_SIZE)
        par[_P_M], par[_P_H], par[_P_C], par[_P_R] = g.m, self.dt, g.c, g.r
        par[_P_LOADSUM] = loads.sum()
        par[_P_WX : _P_WX + 4] = g.wheel_x
        par[_P_WY : _P_WY + 4] = g.wheel_y
        par[_P_LOADS : _P_LOADS + 4] = loads
        self._par = par
        self._wheel_x = np.ascontiguousarray(g.wheel_x)
        self._wheel_y = np.ascontiguousarray(g.wheel_y)
        n_ = self.n
        self.q = np.zeros((n_, 3))
        self.eta = np.zeros((n_, 3))
        self.wheel_speed = np.zeros((n_, 4))
        self.lateral_force = np.zeros((n_, 4))
        self.steps = np.zeros(n_, dtype=np.int64)
        self.status = np.zeros(n_, dtype=np.int32)
        self.failed = np.zeros(n_, dtype=bool)
        self.n_failed = 0
        self.reasons: list[str | None] = [None] * n_
        self._bad = np.zeros((n_, 4))
        self._all = np.ones(n_, dtype=bool)
        self.reset(np.zeros((n_, 3)))

    @classmethod
    def from_model(cls, mj_model: object, mu: object | None = None, n: int = 1) -> Self:
        """The plant for an already compiled ``mujoco.MjModel``: its geometry, time step and (unless
        ``mu`` is given) its wheel geoms' sliding friction, without compiling the MJCF again."""
        mu = _mjcf_mu(mj_model) if mu is None else mu
        geometry = _model.read_geometry(mj_model)  # type: ignore[arg-type]
        return cls(geometry, float(mj_model.opt.timestep), mu, n=n)  # type: ignore[attr-defined]

    @property
    def t(self) -> np.ndarray:
        """(N,) time since the reset [s]: steps * dt."""
        return self.steps * self.dt

    def reset(self, q: np.ndarray, eta: np.ndarray | None = None) -> None:
        """Every robot to pose q (N, 3) with body velocity eta (N, 3) (default zero); time 0.

        Args:
            q: (theta [rad], X [m], Y [m]) per robot, world frame.
            eta: (omega [rad/s], v_x [m/s], v_y [m/s]) per robot, body frame. Its (omega, v_x) also
                becomes the held command until :meth:`set_velocity` is called.
        """
        q = rows("pose q", q, self.n, 3)
        eta = np.zeros((self.n, 3)) if eta is None else rows("velocity eta", eta, self.n, 3)
        self._check_initial_vy(eta[:, 2])
        self.q[:] = q
        self.eta[:] = eta
        self.lateral_force[:] = 0.0
        self.steps[:] = 0
        self.status[:] = 0
        self.failed[:] = False
        self.n_failed = 0
        self.reasons = [None] * self.n
        _command(eta[:, :2].copy(), self._all, self._par, self.eta, self.wheel_speed)

    def _check_initial_vy(self, v_y: np.ndarray) -> None:  # overridden by the unicycle
        pass

    def set_velocity(self, cmd: np.ndarray, active: np.ndarray) -> None:
        """Hold the command (omega [rad/s], v_x [m/s]) (N, 2), body frame, of the active robots
        from the next step on; one kernel call.

        Raises:
            InputError: cmd is not (N, 2) or an active robot's command is not finite (then no
                command is changed).
        """
        if type(cmd) is not np.ndarray:
            cmd = np.ascontiguousarray(cmd, dtype=float)
        if type(active) is not np.ndarray:
            active = active_mask(active, self.n)
        code = _command(cmd, active, self._par, self.eta, self.wheel_speed)
        if code == -2:
            raise InputError(f"velocity command must have shape ({self.n}, 2), got {cmd.shape}")
        if code == -3:
            active_mask(active, self.n)
        if code >= 0:
            who = f" of robot {code}" if self.n > 1 else ""
            got = [float(v) for v in cmd[code]]
            raise InputError(f"velocity command (omega, v_x){who} must be finite, got {got}")

    def set_friction(self, mu: np.ndarray) -> None:
        """Set mu_i [-] of every robot's four wheels: (N, 4), 4 numbers or one for all; each finite
        and > 0. Acts from the next step."""
        self.mu[:] = friction_rows(mu, self.n)

    def step(self, active: np.ndarray) -> None:
        """One step of dt of the active, not failed robots, holding their commands (one kernel)."""
        if type(active) is not np.ndarray or active.shape != (self.n,) or active.dtype != bool:
            active = active_mask(active, self.n)
        nfail = _velocity_step(
            self._lateral,
            self._par,
            active,
            self.q,
            self.eta,
            self.lateral_force,
            self.mu,
            self.steps,
            self.status,
            self._bad,
        )
        if nfail:
            for i in np.flatnonzero((self.status != 0) & ~self.failed).tolist():
                self.failed[i] = True
                self.reasons[i] = self.describe(int(self.status[i]), i)
            self.n_failed = int(self.failed.sum())

    def describe(self, code: int, i: int) -> str:
        """The one-line reason for failure ``code`` of robot i."""
        if code == NONFINITE:
            t = (int(self.steps[i]) + 1) * self.dt
            v_y, *q = (float(v) for v in self._bad[i])
            return f"state became non-finite at t = {t:.6g} s (v_y = {v_y}, q = {q})"
        return f"unknown failure code {code}"

    def wheel_contact_xy(self) -> np.ndarray:
        """(N, 4, 2) world (X, Y) [m] of each wheel's contact point, paper order."""
        out = np.empty((self.n, 4, 2))
        wheel_points_batch(self.q, self._wheel_x, self._wheel_y, out)
        return out

    def measure(self, out: Mapping[str, np.ndarray], row: int, active: np.ndarray) -> None:
        """Write sample ``row`` of the active, not failed robots into ``out[name][:, row, ...]``;
        one kernel.

        The kinematic values of the paper's model: ``q``, ``eta`` (commanded omega, commanded v_x,
        integrated v_y); ``p_ix`` = -v_y / omega; ``wheel_speed`` the rolling speeds; ``wheel_slip``
        zero (no longitudinal wheel dynamics in this model); ``wheel_vy`` v_y + omega x_i;
        ``wheel_normal`` the static loads gamma_i m g / 2; ``mu``; ``wheel_xy`` the contact points
        (world). Shapes as ``MujocoBatchPlant.measure``; no ``body_pos``/``body_quat``.
        """
        arrays = log_arrays(out, MEASURED)
        if type(active) is not np.ndarray:
            active = active_mask(active, self.n)
        if self.failed.any() and active.shape == self.failed.shape:
            active = active & ~self.failed  # a failed robot's last good sample is logged already
        if not (
            arrays
            and _measure(
                self._par, self.q, self.eta, self.wheel_speed, self.mu, active, int(row), *arrays
            )
        ):
            active_mask(active, self.n)
            check_out(out, row, self.n)  # raises the error


class IdealBatchPlant(_VelocityBatch):
    """N robots of the paper's SSMR model: kinematics (1), lateral dynamics (12), Coulomb (10).

    Input: the body velocities (omega [rad/s], v_x [m/s]) (N, 2) via :meth:`set_velocity`, held
    over each step; v_y [m/s] (body frame) follows (12) with F_ryi = -mu_i N_i sgn(v_yi), N_i the
    static loads, integrated by Moreau time-stepping (:func:`lateral_step`); the pose by the exact
    SE(2) exponential (:func:`se2_step`). One kernel per step for the whole batch.

    Args:
        geometry: robot parameters; default: read from the default MJCF scene.
        dt: step [s]; default: the MJCF's physics time step.
        mu: friction coefficient of each wheel [-]: a number, 4 numbers (every robot) or (N, 4);
            finite, > 0; default: the MJCF wheel geoms' sliding friction (0.7 in the shipped model).
        n: number of robots N.
    """

    _lateral = _COULOMB


class UnicycleBatchPlant(_VelocityBatch):
    """N robots of the unicycle model (16): kinematics (1) with v_y = 0 (p_Ix = 0), Figs. 7, 8.

    Same interface as :class:`IdealBatchPlant`; ``mu`` is only reported by :meth:`measure` (the
    lateral constraint is ideal). ``lateral_force`` is the constraint force that holds v_y = 0,
    m v_x omega in total, shared in proportion to the static loads [N], body frame. A nonzero v_y
    in :meth:`reset` is an InputError.
    """

    _lateral = _UNICYCLE

    def _check_initial_vy(self, v_y: np.ndarray) -> None:
        bad = np.flatnonzero(v_y != 0.0)
        if bad.size:
            i = int(bad[0])
            who = f" of robot {i}" if self.n > 1 else ""
            raise InputError(f"the unicycle plant has v_y = 0; reset got eta[2] = {v_y[i]}{who}")


# --------------------------------------------------------------------------------------------
# The single-robot facades
# --------------------------------------------------------------------------------------------


class _VelocityPlant:
    """One robot of a velocity-input plant: the batch plant of one behind today's API."""

    input_kind: Literal["torque", "velocity"] = "velocity"
    _batch_cls: type[_VelocityBatch] = _VelocityBatch

    def __init__(
        self, geometry: Geometry | None = None, dt: float | None = None, mu: object | None = None
    ) -> None:
        if mu is not None:
            mu = friction_rows(mu, 1)[0]
        self.batch_plant = self._batch_cls(geometry, dt, mu, n=1)
        self.geometry: Geometry = self.batch_plant.geometry
        self.dt: float = self.batch_plant.dt
        self._one = np.ones(1, dtype=bool)
        self._cmd = np.zeros((1, 2))
        self._out = measurement_buffers(1, 1)
        self._sample = {name: a[0, 0] for name, a in self._out.items() if a.ndim > 2}  # views

    @classmethod
    def from_model(cls, mj_model: object, mu: object | None = None) -> Self:
        """The plant for an already compiled ``mujoco.MjModel``: its geometry, time step and (unless
        ``mu`` is given) its wheel geoms' sliding friction, without compiling the MJCF again."""
        mu = _mjcf_mu(mj_model) if mu is None else mu
        geometry = _model.read_geometry(mj_model)  # type: ignore[arg-type]
        return cls(geometry, float(mj_model.opt.timestep), mu)  # type: ignore[attr-defined]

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
        q_arr = _finite_vector("pose q", q, 3)
        eta_arr = None if eta is None else _finite_vector("velocity eta", eta, 3)[None]
        self.batch_plant.reset(q_arr[None], eta_arr)

    def set_velocity(self, omega: float, v_x: float) -> None:
        """Set the command (omega [rad/s], v_x [m/s]), body frame; held from the next step on."""
        self._cmd[0, 0] = _finite_scalar("omega", omega)
        self._cmd[0, 1] = _finite_scalar("v_x", v_x)
        self.batch_plant.set_velocity(self._cmd, self._one)

    def set_friction(self, mu: object) -> None:
        """Set mu_i [-] of the four wheels (a scalar sets all); each finite and > 0."""
        self.batch_plant.set_friction(friction_rows(mu, 1))

    def step(self, n: int = 1) -> None:
        """Advance n steps of dt holding the current command (omega, v_x).

        Raises:
            InputError: n is not an integer >= 1.
            SimulationError: the state became non-finite (the step that did; the plant keeps the
                state before it).
        """
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise InputError(f"step count n must be an integer >= 1, got {n!r}")
        bp, one = self.batch_plant, self._one
        for _ in range(int(n)):
            bp.step(one)
            if bp.failed[0]:
                raise SimulationError(bp.reasons[0])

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
        bp = self.batch_plant
        if bp.failed[0]:
            raise SimulationError(f"no measurement after the failure: {bp.reasons[0]}")
        bp.measure(self._out, 0, self._one)
        r = self._sample
        return Measurement(
            t=self.time,
            q=r["q"].copy(),
            eta=r["eta"].copy(),
            p_ix=float(self._out["p_ix"][0, 0]),  # a scalar: not a view in _sample
            wheel_speed=r["wheel_speed"].copy(),
            slip=r["wheel_slip"].copy(),
            v_yi=r["wheel_vy"].copy(),
            normal_force=r["wheel_normal"].copy(),
            mu=r["mu"].copy(),
        )

    def wheel_contact_xy(self) -> np.ndarray:
        """World (X, Y) [m] of each wheel's contact point, shape (4, 2), paper order."""
        return self.batch_plant.wheel_contact_xy()[0]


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
