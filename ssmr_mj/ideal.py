"""The paper's own plants: kinematics (1) with lateral dynamics (12) and Coulomb friction (10).

The paper simulated

- kinematics (1): ``q-dot = Theta(q) eta`` with ``q = (theta, X, Y)`` (world frame) and
  ``eta = (omega, v_x, v_y)`` (body frame, at the COM);
- lateral dynamics (12): ``m v_y-dot + m v_x omega = F_ry``, ``F_ry = sum_i F_ryi``;
- Coulomb friction (10): ``F_ryi = -mu_i N_i sgn(v_yi)``, ``v_yi = v_y + omega x_i`` with
  ``x_i = +a`` for wheels 1, 4 and ``-b`` for wheels 2, 3, and ``N_i = gamma_i m g / 2`` the static
  loads (DESIGN.md slip 4, :attr:`Geometry.static_loads`);
- ``(omega, v_x)`` as inputs, "desired velocities realised with high accuracy".

:class:`IdealPlant` integrates that model; :class:`UnicyclePlant` is the same with ``v_y = 0``
(the paper's Figs. 7, 8). Both take the velocity command ``(omega, v_x)`` (``input_kind =
"velocity"``) held constant over each step (zero-order hold).

Numerics (see docs/ideal_plant.md for the reasons and measured numbers):

- ``v_y`` is advanced by Moreau's time-stepping (backward Euler with the set-valued sign): each step
  solves ``m (v+ - v)/h + m v_x omega in -sum_i mu_i N_i Sgn(v+ + omega x_i)`` exactly
  (:func:`lateral_step`). Sticking (``v_y = -omega x_i`` exactly, ICR at an axle) and slipping come
  out without chattering, and the friction power ``sum_i F_ryi v_yi`` is never positive.
- The pose is advanced by the exact SE(2) exponential of the body twist ``(omega, v_x, v_y+)``
  held over the step (:func:`se2_step`): constant velocities give the exact circle.
"""

from __future__ import annotations

import math
from typing import Literal, Self

import numpy as np

from controllers._checks import finite, vector

from .errors import InputError, ModelError, SimulationError
from .plant_base import Geometry, Measurement, icr_x

__all__ = ["IdealPlant", "UnicyclePlant", "lateral_step", "se2_step"]

# --------------------------------------------------------------------------------------------
# The two numerical building blocks (pure functions, also used by the tests)
# --------------------------------------------------------------------------------------------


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
    # Plain floats: this runs once per physics step on four wheels, where numpy's per-call
    # overhead would dominate.
    xs = [float(v) for v in np.asarray(wheel_x, dtype=float).ravel()]
    fm = [float(v) for v in np.asarray(f_max, dtype=float).ravel()]
    n = len(xs)
    u = v_y - h * v_x * omega  # free velocity: the step without friction
    k_of_m = h / m
    s = [-(omega * x) for x in xs]  # breakpoints: v+ at which wheel i has v_yi+ = 0
    f = [0.0] * n
    for s_k in sorted(set(s)):  # ascending, ties merged (wheels on one axle, omega = 0)
        b_k = a_k = g_k = 0.0
        for i in range(n):
            if s[i] < s_k:
                b_k += fm[i]
            elif s[i] > s_k:
                a_k += fm[i]
            else:
                g_k += fm[i]
        # g(v) = v - u + (h/m) sum_i f_max_i Sgn(v - s_i), monotone; its value set at s_k:
        base = (s_k - u) + k_of_m * (b_k - a_k)
        if base + k_of_m * g_k < 0.0:
            continue  # root lies above s_k
        if base - k_of_m * g_k <= 0.0:
            # stick: v+ = s_k; the group's sign sigma in [-1, 1] closes the inclusion
            sigma = -base / k_of_m / g_k if g_k > 0.0 else 0.0
            sigma = min(1.0, max(-1.0, sigma))  # only round-off can push it outside
            v_plus = s_k
        else:
            # slip in the open segment just below s_k: groups >= k have v_yi+ < 0
            sigma = -1.0
            v_plus = u - k_of_m * (b_k - a_k - g_k)
        for i in range(n):
            f[i] = -fm[i] if s[i] < s_k else (fm[i] if s[i] > s_k else -sigma * fm[i])
        return float(v_plus), np.array(f)
    # slip above every breakpoint: all v_yi+ > 0
    return float(u - k_of_m * sum(fm)), -np.array(fm)


def _sinc(x: float) -> float:
    """sin(x)/x; its Taylor series below |x| = 1e-4 (truncation error < 1e-18)."""
    if abs(x) < 1e-4:
        return 1.0 - x * x / 6.0
    return math.sin(x) / x


def se2_step(q: np.ndarray, eta: np.ndarray, h: float) -> np.ndarray:
    """Exact pose after holding the body twist eta for h seconds (the SE(2) exponential).

    Args:
        q: pose (theta [rad], X [m], Y [m]), world frame.
        eta: (omega [rad/s], v_x [m/s], v_y [m/s]), body frame, constant over the step.
        h: duration [s].

    Returns:
        The new pose (theta + omega h, X, Y), world frame; theta is not wrapped.
    """
    theta, x, y = float(q[0]), float(q[1]), float(q[2])
    omega, v_x, v_y = float(eta[0]), float(eta[1]), float(eta[2])
    phi = omega * h
    s1 = _sinc(phi)  # sin(phi)/phi
    s2 = 0.5 * phi * _sinc(0.5 * phi) ** 2  # (1 - cos(phi))/phi
    dx = h * (s1 * v_x - s2 * v_y)  # displacement in the body frame at the start of the step
    dy = h * (s2 * v_x + s1 * v_y)
    c, s = math.cos(theta), math.sin(theta)
    return np.array([theta + phi, x + c * dx - s * dy, y + s * dx + c * dy])


# --------------------------------------------------------------------------------------------
# Validation helpers: one-line typed errors naming what is wrong
# --------------------------------------------------------------------------------------------


def _finite_vector(name: str, value: object, n: int) -> np.ndarray:
    """``value`` as n finite floats, else InputError naming ``name``."""
    return vector(name, value, n, InputError)  # type: ignore[arg-type]


def _finite_scalar(name: str, value: object) -> float:
    """``value`` as a finite float, else InputError naming ``name``."""
    return finite(name, value, InputError)


def _friction_vector(value: object) -> np.ndarray:
    """mu as 4 values (a scalar applies to every wheel); each finite and > 0."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"friction mu must be a number or 4 numbers, got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.full(4, float(arr))
    if arr.shape != (4,):
        raise InputError(f"friction mu must be a number or 4 numbers, got shape {arr.shape}")
    bad = [i for i in range(4) if not (math.isfinite(arr[i]) and arr[i] > 0.0)]
    if bad:
        i = bad[0]
        raise InputError(f"friction mu[{i}] (wheel {i + 1}) must be finite and > 0, got {arr[i]}")
    return arr


def _check_geometry(geometry: Geometry) -> Geometry:
    if not isinstance(geometry, Geometry):
        raise InputError(f"geometry must be a ssmr_mj.plant_base.Geometry, got {type(geometry)}")
    for name in ("a", "b", "m", "g"):
        val = getattr(geometry, name)
        if not (math.isfinite(val) and val > 0.0):
            raise InputError(f"geometry.{name} must be finite and > 0, got {val}")
    for name in ("c", "r"):
        val = getattr(geometry, name)
        if not (math.isfinite(val) and val > 0.0):
            raise InputError(f"geometry.{name} must be finite and > 0, got {val}")
    return geometry


def _model_defaults(
    geometry: Geometry | None, dt: float | None, mu: object | None
) -> tuple[Geometry, float, np.ndarray]:
    """Fill geometry, dt and mu from the compiled default MJCF where not given (one compile)."""
    if geometry is None or dt is None or mu is None:
        try:
            from . import model as _model  # the MuJoCo side; imported only when needed
        except ImportError as exc:
            raise ModelError(
                f"cannot read defaults from the MJCF ({exc}); pass geometry, dt and mu explicitly"
            ) from exc
        mj_model = _model.load_model()
        if geometry is None:
            geometry = _model.read_geometry(mj_model)
        if dt is None:
            dt = float(mj_model.opt.timestep)
        if mu is None:
            wheel_geoms = _model.RobotIds.resolve(mj_model).wheel_geoms
            mu = np.array(mj_model.geom_friction[wheel_geoms, 0], dtype=float)
    geometry = _check_geometry(geometry)
    dt = _finite_scalar("dt", dt)
    if dt <= 0.0:
        raise InputError(f"dt must be > 0 [s], got {dt}")
    return geometry, dt, _friction_vector(mu)


# --------------------------------------------------------------------------------------------
# The plants
# --------------------------------------------------------------------------------------------


class _VelocityPlant:
    """Shared machinery of the velocity-input plants: state, command, pose, measurement."""

    input_kind: Literal["torque", "velocity"] = "velocity"

    def __init__(
        self, geometry: Geometry | None = None, dt: float | None = None, mu: object | None = None
    ) -> None:
        self.geometry, self.dt, self._mu = _model_defaults(geometry, dt, mu)
        self._q = np.zeros(3)
        self._v_y = 0.0
        self._cmd = (0.0, 0.0)  # (omega [rad/s], v_x [m/s])
        self._steps = 0
        self._f = np.zeros(4)  # lateral wheel forces over the last step [N], body frame

    @classmethod
    def from_model(cls, mj_model: object, mu: object | None = None) -> Self:
        """The plant for an already compiled ``mujoco.MjModel``: its geometry, time step and (unless
        ``mu`` is given) its wheel geoms' sliding friction, without compiling the MJCF again."""
        from . import model as _model

        if mu is None:
            wheel_geoms = _model.RobotIds.resolve(mj_model).wheel_geoms
            mu = np.array(mj_model.geom_friction[wheel_geoms, 0], dtype=float)
        return cls(_model.read_geometry(mj_model), float(mj_model.opt.timestep), mu)

    # -- state --------------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulation time [s] since the last reset (steps * dt, no accumulated round-off)."""
        return self._steps * self.dt

    @property
    def mu(self) -> np.ndarray:
        """Each wheel's friction coefficient mu_i [-], paper order (copy)."""
        return self._mu.copy()

    @property
    def command(self) -> tuple[float, float]:
        """The held command (omega [rad/s], v_x [m/s]), body frame."""
        return self._cmd

    def reset(self, q: np.ndarray, eta: np.ndarray | None = None) -> None:
        """Place the robot at pose q with body velocity eta (default zero); time restarts at 0.

        Args:
            q: (theta [rad], X [m], Y [m]), world frame.
            eta: (omega [rad/s], v_x [m/s], v_y [m/s]), body frame. Its (omega, v_x) also becomes
                the held command until :meth:`set_velocity` is called.
        """
        q_arr = _finite_vector("pose q", q, 3)
        eta_arr = np.zeros(3) if eta is None else _finite_vector("velocity eta", eta, 3)
        self._check_initial_vy(float(eta_arr[2]))
        self._q = q_arr
        self._cmd = (float(eta_arr[0]), float(eta_arr[1]))
        self._v_y = float(eta_arr[2])
        self._steps = 0
        self._f = np.zeros(4)

    def _check_initial_vy(self, v_y: float) -> None:  # overridden by the unicycle
        pass

    def set_velocity(self, omega: float, v_x: float) -> None:
        """Set the command (omega [rad/s], v_x [m/s]), body frame; held from the next step on."""
        self._cmd = (_finite_scalar("omega", omega), _finite_scalar("v_x", v_x))

    def set_friction(self, mu: object) -> None:
        """Set mu_i [-] of the four wheels (a scalar sets all); each finite and > 0."""
        self._mu = _friction_vector(mu)

    def step(self, n: int = 1) -> None:
        """Advance n steps of dt holding the current command (omega, v_x)."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise InputError(f"step count n must be an integer >= 1, got {n!r}")
        omega, v_x = self._cmd
        for _ in range(int(n)):
            self._v_y, self._f = self._advance_vy(self._v_y, omega, v_x)
            self._q = se2_step(self._q, np.array([omega, v_x, self._v_y]), self.dt)
            self._steps += 1
        if not (math.isfinite(self._v_y) and np.all(np.isfinite(self._q))):
            raise SimulationError(
                f"state became non-finite at t = {self.time:.6g} s (v_y = {self._v_y}, q = "
                f"{self._q.tolist()})"
            )

    def _advance_vy(self, v_y: float, omega: float, v_x: float) -> tuple[float, np.ndarray]:
        raise NotImplementedError

    # -- measurement --------------------------------------------------------------------------

    @property
    def eta(self) -> np.ndarray:
        """(omega [rad/s], v_x [m/s], v_y [m/s]) now, body frame."""
        return np.array([self._cmd[0], self._cmd[1], self._v_y])

    def wheel_lateral_force(self) -> np.ndarray:
        """Lateral force F_ryi on each wheel over the last step [N], body frame +y, paper order."""
        return self._f.copy()

    def measure(self) -> Measurement:
        """The state now, as the kinematic values of the paper's model.

        ``eta`` is (commanded omega, commanded v_x, integrated v_y); ``p_ix = -v_y/omega``;
        ``v_yi = v_y + omega x_i``; ``normal_force`` is the static loads gamma_i m g / 2;
        ``wheel_speed`` is what rolling wheels would spin at, (v_x - c omega)/r on the left and
        (v_x + c omega)/r on the right, and ``slip`` is zero: this model has no longitudinal wheel
        dynamics, so these two are kinematic values, not measured ones.
        """
        g = self.geometry
        omega, v_x = self._cmd
        v_y = self._v_y
        side = np.array([-1.0, -1.0, 1.0, 1.0])  # left wheels at y = +c: v_xi = v_x - c omega
        return Measurement(
            t=self.time,
            q=self._q.copy(),
            eta=np.array([omega, v_x, v_y]),
            p_ix=icr_x(omega, v_y),
            wheel_speed=(v_x + side * g.c * omega) / g.r,
            slip=np.zeros(4),
            v_yi=v_y + omega * g.wheel_x,
            normal_force=g.static_loads,
            mu=self._mu.copy(),
        )

    def wheel_contact_xy(self) -> np.ndarray:
        """World (X, Y) [m] of each wheel's contact point, shape (4, 2), paper order."""
        theta, x, y = self._q
        c, s = math.cos(theta), math.sin(theta)
        wx, wy = self.geometry.wheel_x, self.geometry.wheel_y
        return np.column_stack([x + c * wx - s * wy, y + s * wx + c * wy])


class IdealPlant(_VelocityPlant):
    """The paper's SSMR model: kinematics (1), lateral dynamics (12), Coulomb friction (10).

    Input: the body velocities (omega [rad/s], v_x [m/s]) via :meth:`set_velocity`, held over each
    step; v_y [m/s] (body frame) follows (12) with F_ryi = -mu_i N_i sgn(v_yi), N_i the static
    loads. v_y is integrated by Moreau time-stepping (exact solution of the backward-Euler
    inclusion, :func:`lateral_step`), the pose by the exact SE(2) exponential (:func:`se2_step`).

    Args:
        geometry: robot parameters; default: read from the default MJCF scene
            (``ssmr_mj.model.load_geometry()``).
        dt: step [s]; default: the MJCF's physics time step.
        mu: friction coefficient of each wheel [-] (a scalar sets all four); finite, > 0;
            default: the MJCF wheel geoms' sliding friction (0.7 in the shipped model).
    """

    def _advance_vy(self, v_y: float, omega: float, v_x: float) -> tuple[float, np.ndarray]:
        g = self.geometry
        return lateral_step(v_y, omega, v_x, self.dt, g.m, g.wheel_x, self._mu * g.static_loads)


class UnicyclePlant(_VelocityPlant):
    """The unicycle model (16): kinematics (1) with v_y = 0 (p_Ix = 0), the paper's Figs. 7, 8.

    Same interface as :class:`IdealPlant`; ``mu`` is only reported by :meth:`measure` (the lateral
    constraint is ideal). :meth:`wheel_lateral_force` returns the constraint force that holds
    v_y = 0, m v_x omega in total, shared in proportion to the static loads [N], body frame.
    A nonzero v_y in :meth:`reset` is an InputError.
    """

    def _check_initial_vy(self, v_y: float) -> None:
        if v_y != 0.0:
            raise InputError(f"the unicycle plant has v_y = 0; reset got eta[2] = {v_y}")

    def _advance_vy(self, v_y: float, omega: float, v_x: float) -> tuple[float, np.ndarray]:
        loads = self.geometry.static_loads
        return 0.0, self.geometry.m * v_x * omega * loads / loads.sum()
