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

One formulation: the step is one compiled per-robot function (``_step_one``) looped over N robots
by :class:`BacksteppingBatch` (its ``step`` or ``bind`` is one kernel call per physics step);
:class:`BacksteppingTorque` is the single-robot API over a batch of one. The transcendental
functions are libm's (``math.tanh``, ``math.exp``), the same in every lane of a batch; before the
batch engine the float code called numpy's SIMD ``tanh``/``exp``, which differ from libm in the
last bit for a few percent of inputs, so torques differ from that code in the last bits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._checks import batch_array, params_tuple
from ._checks import nonnegative as _nonnegative
from ._checks import positive as _positive
from ._checks import readonly as _readonly
from ._checks import vector as _vector
from ._jit import kernel
from ._pymath import py_max, py_min
from .errors import ControllerError
from .laws import N_DIAG, TorqueLayerBase
from .reduced_dynamics import coulomb_terms, static_loads

__all__ = [
    "REDUCED_MODEL_GAINS",
    "BacksteppingBatch",
    "BacksteppingParams",
    "BacksteppingTorque",
    "TorqueOutput",
    "saturate_sides",
]


@dataclass(frozen=True)
class BacksteppingParams:
    """Gains of the torque layer (the paper gives none). The defaults are tuned on the default
    MuJoCo plant (models/mms/scene.xml, 1 ms): a stiff loop (k = 40 1/s) behind a fast command
    filter (150 rad/s, 13 ms lag against the law's ~3 Hz commands). On the reduced model of the
    tests, k_omega = k_v = 10 1/s and filter_bandwidth = 25 rad/s (``REDUCED_MODEL_GAINS``).

    Attributes:
        k_omega: yaw-rate error gain [1/s] (closed-loop pole of e_omega).
        k_v: forward-speed error gain [1/s] (closed-loop pole of e_v).
        filter_bandwidth: natural frequency of the critically damped command filter [rad/s].
        mu_nom: nominal wheel-ground friction coefficient, the initial mu_hat [-]; 0 with
            gamma_mu = 0 and f_roll_nom = 0 disables the Coulomb model (then a, b, g need not be
            given).
        f_roll_nom: nominal rolling-resistance coefficient for F_rx [-].
        v_eps: regularisation speed of the nominal Coulomb sign, tanh(v / v_eps) [m/s].
        k_r_omega: robust gain on the yaw channel [N m].
        k_r_v: robust gain on the forward channel [N].
        eps_omega: boundary layer of the yaw robust term [rad/s].
        eps_v: boundary layer of the forward robust term [m/s].
        gamma_omega: adaptation gain of the yaw offset d_hat_omega [N m / rad]; 0 disables.
        gamma_v: adaptation gain of the forward offset d_hat_v [N / m]; 0 disables. The slow pole
            of the adaptive loop is about gamma / (M (k + k_r / (M eps))) [1/s]: ~0.7 1/s with
            the defaults, ~2 1/s with k = 10 1/s.
        d_max_omega: projection bound |d_hat_omega| <= d_max_omega [N m].
        d_max_v: projection bound |d_hat_v| <= d_max_v [N].
        gamma_mu: adaptation gain of the friction coefficient mu_hat [1 / (N m rad)]; 0 keeps
            mu_hat = mu_nom. It follows the skid-turn moment through sign changes of omega,
            which a constant offset cannot.
        mu_min, mu_max: projection box mu_min <= mu_hat <= mu_max [-] (must contain mu_nom when
            gamma_mu > 0).
        anti_windup: freeze d_hat while the torques saturate (False only for comparisons).
        coulomb_at_reference: evaluate the nominal Coulomb terms (and the regressor Y) at the
            filtered command eta_ref (True, the default) or at the measured (omega, v_x)
            (False), the measured v_y either way. At the measurement the compensation's slope
            at omega = 0, mu_hat a m g a / v_eps (77 mu_hat N m s/rad on the MMS), exceeds what
            the contact resists with (~40 N m s/rad on the MuJoCo model), and the loop
            limit-cycles at low yaw rates for mu_hat > ~0.7; at the command the measured omega
            enters only through the damping terms (docs/torque_layer.md, "Chatter at low yaw
            rates"). False is kept for comparisons.
    """

    k_omega: float = 40.0
    k_v: float = 40.0
    filter_bandwidth: float = 150.0
    mu_nom: float = 0.7
    f_roll_nom: float = 0.0
    v_eps: float = 0.01
    k_r_omega: float = 0.5
    k_r_v: float = 3.0
    eps_omega: float = 0.2
    eps_v: float = 0.05
    gamma_omega: float = 6.0
    gamma_v: float = 400.0
    d_max_omega: float = 4.0
    d_max_v: float = 20.0
    gamma_mu: float = 0.05
    mu_min: float = 0.1
    mu_max: float = 1.5
    anti_windup: bool = True
    coulomb_at_reference: bool = True

    def __post_init__(self) -> None:
        for name in ("k_omega", "k_v", "filter_bandwidth", "v_eps", "eps_omega", "eps_v"):
            _positive(name, getattr(self, name))
        for name in (
            "mu_nom",
            "f_roll_nom",
            "k_r_omega",
            "k_r_v",
            "gamma_omega",
            "gamma_v",
            "d_max_omega",
            "d_max_v",
            "gamma_mu",
            "mu_min",
            "mu_max",
        ):
            _nonnegative(name, getattr(self, name))
        if self.mu_min > self.mu_max:
            raise ControllerError(f"mu_min must be <= mu_max, got {self.mu_min} > {self.mu_max}")
        if self.gamma_mu > 0.0 and not self.mu_min <= self.mu_nom <= self.mu_max:
            raise ControllerError(
                f"mu_nom must lie in [mu_min, mu_max] = [{self.mu_min}, {self.mu_max}], "
                f"got {self.mu_nom}"
            )
        for name in ("anti_windup", "coulomb_at_reference"):
            if not isinstance(getattr(self, name), bool):
                raise ControllerError(f"{name} must be a bool, got {getattr(self, name)!r}")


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


#: The gains the layer was first tuned with, on the reduced model (11)-(12) of the tests:
#: ``dataclasses.replace(BacksteppingParams(), **REDUCED_MODEL_GAINS)``.
REDUCED_MODEL_GAINS = {"k_omega": 10.0, "k_v": 10.0, "filter_bandwidth": 25.0}


# ------------------------------------------------------------------------------------------------
# The kernels
# ------------------------------------------------------------------------------------------------


@kernel
def _saturate(tau_l, tau_r, tau_side_max):  # type: ignore[no-untyped-def]
    """(tau_L, tau_R, saturated) of saturate_sides."""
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
    tl, tr, sat = _saturate(float(tau_l), float(tau_r), float(tau_side_max))
    return tl, tr, bool(sat)


@kernel
def _force_to_torques(u0, u1, r, c):  # type: ignore[no-untyped-def]
    """Side torques (tau_L, tau_R) [N m] producing u = (M [N m], F [N]) of (11)."""
    diff = r * u0 / c  # tau_R - tau_L
    total = r * u1  # tau_L + tau_R
    return 0.5 * (total - diff), 0.5 * (total + diff)


_F8 = np.float64
#: A robot's row of the batch's one work array, named: its state, its parameters (gains, then
#: the geometry) and the last step's diagnostics, every field float64 (one kernel argument
#: instead of three: each array argument costs ~75 ns of call overhead). The kernel reads the
#: (n,) record view of the (n, N_WS) float array; ``state``, ``prm`` and ``diag`` are its float
#: views. Units as :class:`BacksteppingParams`; vectors in the body frame, channels (omega, v_x).
ROW = np.dtype(
    [
        # state
        ("ref", _F8, (2,)),  # the command filter's output (omega [rad/s], v_x [m/s])
        ("ref_dot", _F8, (2,)),  # its rate [rad/s^2, m/s^2]
        ("d_hat", _F8, (2,)),  # adaptive offset (M [N m], F [N])
        ("mu_hat", _F8),  # friction estimate [-]
        ("started", _F8),  # 0: the filter starts at the next measured (omega, v_x)
        # parameters: gains
        ("k", _F8, (2,)),  # (k_omega, k_v) [1/s]
        ("w", _F8),  # filter bandwidth [rad/s]
        ("mu_nom", _F8),  # nominal friction coefficient [-]
        ("f_roll", _F8),  # nominal rolling-resistance coefficient [-]
        ("v_eps", _F8),  # regularisation speed of the Coulomb sign [m/s]
        ("k_r", _F8, (2,)),  # robust gains (k_r_omega [N m], k_r_v [N])
        ("eps", _F8, (2,)),  # their tanh widths (eps_omega [rad/s], eps_v [m/s])
        ("gamma", _F8, (2,)),  # adaptation gains of d_hat (gamma_omega, gamma_v)
        ("d_max", _F8, (2,)),  # bounds of d_hat (d_max_omega [N m], d_max_v [N])
        ("gamma_mu", _F8),  # adaptation gain of mu_hat
        ("mu_min", _F8),  # bounds of mu_hat [-]
        ("mu_max", _F8),
        ("freeze", _F8),  # 1: anti-windup, no adaptation on a saturated step
        ("nominal", _F8),  # 1: the nominal Coulomb model is on
        # parameters: the geometry
        ("mass", _F8),  # m [kg]
        ("inertia", _F8),  # I [kg m^2]
        ("c", _F8),  # half track [m]
        ("r", _F8),  # wheel radius [m]
        ("tau_side_max", _F8),  # one side's torque limit [N m]
        ("x", _F8, (4,)),  # wheel contact x_i [m], paper order
        ("y", _F8, (4,)),  # wheel contact y_i [m]
        ("normal", _F8, (4,)),  # static loads N_i [N]
        ("at_ref", _F8),  # 1: the Coulomb model at the filtered command, 0: at the measured eta
        # the last step's diagnostics, columns controllers.laws.DIAG
        ("diag", _F8, (N_DIAG,)),
    ]
)
#: The float columns of the state, the parameters and the diagnostics in a row of ``ROW``.
N_STATE = ROW.fields["k"][1] // 8
N_PRM = ROW.fields["diag"][1] // 8 - N_STATE
_WS_P, _WS_D = N_STATE, N_STATE + N_PRM
N_WS = N_STATE + N_PRM + N_DIAG
assert ROW.itemsize == 8 * N_WS


@kernel
def _q_nominal(omega, v_x, v_y, mu, p, omega_c, v_xc):  # type: ignore[no-untyped-def]
    """The law's nominal model: (M_r [N m], F_rx + m v_y omega [N], Y = dM_r/dmu [N m]), body
    frame, with mu [-] on every wheel. The Coriolis term m v_y omega takes the measured
    (omega [rad/s], v_y [m/s]); the Coulomb terms are evaluated at (omega_c [rad/s], v_xc [m/s])
    and the measured v_y (the law passes the filtered command or the measured (omega, v_x), see
    ``coulomb_at_reference``); zeros but the Coriolis term when the layer runs without the
    Coulomb model (``nominal`` = 0). ``p``: the robot's row (a record of ``ROW``)."""
    coriolis = p.mass * v_y * omega
    if p.nominal != 0.0:
        f = p.f_roll
        m_r, f_rx, _, y = coulomb_terms(
            omega_c, v_xc, v_y, p.x, p.y, p.normal, (mu, mu, mu, mu), (f, f, f, f), p.v_eps
        )
        return m_r, f_rx + coriolis, y
    return 0.0, coriolis, 0.0


@kernel
def _step_one(i, eta, cmd, cross, dt, tau, saturated, rows):  # type: ignore[no-untyped-def]
    """One physics step of robot i's layer: writes tau[i], saturated[i] and its row of ``rows``
    (records of ``ROW``: state, diagnostics)."""
    p = rows[i]
    ref, ref_dot, d_hat = p.ref, p.ref_dot, p.d_hat
    omega, v_x, v_y = eta[i, 0], eta[i, 1], eta[i, 2]
    od, vd = cmd[i, 0], cmd[i, 1]
    if p.started == 0.0:  # the filter starts at the first measured (omega, v_x)
        ref[0], ref[1] = omega, v_x
        ref_dot[0], ref_dot[1] = 0.0, 0.0
        p.started = 1.0
    # filter: reference and its derivative now, then advance under the held command by the exact
    # transition of x'' = w^2 (u - x) - 2 w x'
    r0, r1 = ref[0], ref[1]
    rd0, rd1 = ref_dot[0], ref_dot[1]
    w = p.w
    ex = math.exp(-w * dt)
    fa, fb, fc = 1.0 + w * dt, -(w * w) * dt, 1.0 - w * dt
    dx0, dx1 = r0 - od, r1 - vd
    n0 = od + ex * (fa * dx0 + dt * rd0)
    n1 = vd + ex * (fa * dx1 + dt * rd1)
    ref[0], ref[1] = n0, n1
    ref_dot[0] = ex * (fb * dx0 + fc * rd0)
    ref_dot[1] = ex * (fb * dx1 + fc * rd1)
    # feed-forward: the filter's exact mean derivative over the coming step (its secant under
    # the held command) = ref_dot + O(dt); it makes the sampled error recursion exact:
    # M (e_k+1 - e_k) / dt = -M K e_k - k_r tanh(e_k / eps) - d_hat - cross + (Q_mean - Q_nom)
    ff0, ff1 = (n0 - r0) / dt, (n1 - r1) / dt
    e0, e1 = omega - r0, v_x - r1
    m = p.mass
    mu = p.mu_hat
    if p.at_ref != 0.0:  # desired compensation: no feedback of omega through the Coulomb sign
        q0, q1, y_reg = _q_nominal(omega, v_x, v_y, mu, p, r0, r1)
    else:
        q0, q1, y_reg = _q_nominal(omega, v_x, v_y, mu, p, omega, v_x)
    k, k_r, eps = p.k, p.k_r, p.eps
    t0, t1 = math.tanh(e0 / eps[0]), math.tanh(e1 / eps[1])
    dh0, dh1 = d_hat[0], d_hat[1]
    u0 = p.inertia * (ff0 - k[0] * e0) - q0 - dh0 - cross[i, 0] - k_r[0] * t0
    u1 = m * (ff1 - k[1] * e1) - q1 - dh1 - cross[i, 1] - k_r[1] * t1
    tl_req, tr_req = _force_to_torques(u0, u1, p.r, p.c)
    tl, tr, sat = _saturate(tl_req, tr_req, p.tau_side_max)
    if not (sat and p.freeze != 0.0):
        d_max, gamma = p.d_max, p.gamma
        m0, m1 = d_max[0], d_max[1]
        d_hat[0] = py_min(py_max(dh0 + dt * gamma[0] * e0, -m0), m0)
        d_hat[1] = py_min(py_max(dh1 + dt * gamma[1] * e1, -m1), m1)
        if p.gamma_mu > 0.0:
            mu_new = mu + dt * p.gamma_mu * y_reg * e0
            p.mu_hat = py_min(py_max(mu_new, p.mu_min), p.mu_max)
    tau[i, 0], tau[i, 1] = tl, tr
    saturated[i] = sat
    d = p.diag
    d[0], d[1] = tl_req, tr_req
    d[2], d[3], d[4], d[5] = r0, r1, rd0, rd1
    d[6], d[7], d[8], d[9] = e0, e1, dh0, dh1
    d[10] = mu


@kernel
def _step_batch(eta, cmd, cross, dt, active, tau, saturated, rows):  # type: ignore[no-untyped-def]
    """_step_one for every active robot (``rows``: the (n,) records of ``ROW``)."""
    for i in range(eta.shape[0]):
        if active[i]:
            _step_one(i, eta, cmd, cross, dt, tau, saturated, rows)


@kernel
def _nominal_batch(eta, mu, rows, out):  # type: ignore[no-untyped-def]
    """Q_nom = (M_r, F_rx + m v_y omega) and Y at eta (N, 3) with mu (N,): out (N, 3)."""
    for i in range(eta.shape[0]):
        p = rows[i]
        w, vx, vy = eta[i, 0], eta[i, 1], eta[i, 2]
        out[i, 0], out[i, 1], out[i, 2] = _q_nominal(w, vx, vy, mu[i], p, w, vx)


def _ultimate_bound(M: float, k: float, k_r: float, eps: float, delta: float) -> float:
    """The root e* >= 0 of M k e + k_r tanh(e / eps) = |delta| (brentq on [0, |delta| / (M k)])."""
    d = abs(delta)
    hi = d / (M * k)
    if d == 0.0:
        return 0.0

    def f(e: float) -> float:
        return M * k * e + k_r * math.tanh(e / eps) - d

    from scipy.optimize import brentq  # here: scipy.optimize costs ~1 s of every CLI start

    return float(brentq(f, 0.0, hi, xtol=1e-300, rtol=4.0 * np.finfo(float).eps))


# ------------------------------------------------------------------------------------------------
# The batch and the single-robot facade
# ------------------------------------------------------------------------------------------------


def _geometry_args(geometry: object) -> tuple[tuple[float, ...], dict[str, float]]:
    """(m, I, c, r, tau_side_max), {a, b, g} of an object with attributes a, b, c, r, m, I, g,
    tau_max (per wheel [N m]): tau_side_max = 2 tau_max (two motors per side)."""
    try:
        gm: Any = geometry
        args = (gm.m, gm.I, gm.c, gm.r, 2.0 * gm.tau_max)
        return args, {"a": gm.a, "b": gm.b, "g": gm.g}
    except AttributeError as exc:
        raise ControllerError(f"geometry lacks an attribute: {exc}") from exc


class BacksteppingBatch(TorqueLayerBase):
    """Command-filtered backstepping torque layers for N robots on one model.

    Args:
        params: one :class:`BacksteppingParams` per robot.
        m: robot mass [kg].  I: yaw inertia about the COM [kg m^2].
        c: half track [m].  r: wheel radius [m].
        tau_side_max: torque limit of one side [N m] = 2 x the per-wheel actuator limit.
        a, b: COM to front / rear axle [m]; g: gravity [m/s^2]. Needed for the nominal Coulomb
            resistance when a robot has mu_nom > 0, f_roll_nom > 0 or gamma_mu > 0 (static loads
            N_i = gamma_i m g / 2, moment arms x_i). All values are the caller's, read from the
            MJCF; the geometry is shared by the batch (one model).

    Attributes:
        n: number of robots.
        needs_wheel_speed: False (the layer reads eta).
        diag: (n, N_DIAG) the last step's diagnostics, columns ``controllers.laws.DIAG``.
        prm: (n, N_PRM) gains and geometry (the parameter fields of ``ROW``).
        state: (n, N_STATE) filter output (omega, v_x) and its rate, d_hat (M [N m], F [N]),
            mu_hat, started (0: the filter starts at the next measured (omega, v_x)): the state
            fields of ``ROW``.
        (state, prm and diag are float views of one (n, N_WS) work array; the kernel reads it
        as n records of ``ROW``, by field name.)

    The command filter of a robot starts at its first measured (omega, v_x), so the first error
    is zero; :meth:`reset` restarts it.
    """

    needs_wheel_speed = False
    reads_cross = True

    def __init__(
        self,
        params: Sequence[BacksteppingParams],
        m: float,
        I: float,  # noqa: E741 - the paper's symbol
        c: float,
        r: float,
        tau_side_max: float,
        a: float | None = None,
        b: float | None = None,
        g: float | None = None,
    ) -> None:
        params = params_tuple(params, BacksteppingParams)
        self.params = params
        self.n = len(params)
        self.m = _positive("m", m)
        self.I = _positive("I", I)
        self.c = _positive("c", c)
        self.r = _positive("r", r)
        self.tau_side_max = _positive("tau_side_max", tau_side_max)
        nominal = [p.mu_nom > 0.0 or p.f_roll_nom > 0.0 or p.gamma_mu > 0.0 for p in params]
        xs = ys = ns = np.zeros(4)
        if any(nominal):
            missing = [k for k, v in (("a", a), ("b", b), ("g", g)) if v is None]
            if missing:
                raise ControllerError(
                    f"{', '.join(missing)} must be given (from the MJCF) for the nominal Coulomb "
                    f"resistance, or set mu_nom = f_roll_nom = gamma_mu = 0"
                )
            a_ = _positive("a", a)
            b_ = _positive("b", b)
            g_ = _positive("g", g)
            xs = np.array([a_, -b_, -b_, a_])
            ys = np.array([self.c, self.c, -self.c, -self.c])
            ns = static_loads(a_, b_, self.m, g_)
        self._work_array(_WS_P, _WS_D - _WS_P)
        self._rows = rows = self._ws.view(ROW).reshape(self.n)  # the same memory, named
        for i, p in enumerate(params):
            row = rows[i]
            row["k"] = p.k_omega, p.k_v
            row["w"], row["mu_nom"], row["f_roll"] = p.filter_bandwidth, p.mu_nom, p.f_roll_nom
            row["v_eps"] = p.v_eps
            row["k_r"], row["eps"] = (p.k_r_omega, p.k_r_v), (p.eps_omega, p.eps_v)
            row["gamma"], row["d_max"] = (p.gamma_omega, p.gamma_v), (p.d_max_omega, p.d_max_v)
            row["gamma_mu"], row["mu_min"], row["mu_max"] = p.gamma_mu, p.mu_min, p.mu_max
            row["freeze"], row["nominal"] = float(p.anti_windup), float(nominal[i])
            row["mass"], row["inertia"], row["c"], row["r"] = self.m, self.I, self.c, self.r
            row["tau_side_max"] = self.tau_side_max
            row["x"], row["y"], row["normal"] = xs, ys, ns
            row["at_ref"] = float(p.coulomb_at_reference)
        self.reset()

    @classmethod
    def from_geometry(
        cls, params: Sequence[BacksteppingParams], geometry: object
    ) -> BacksteppingBatch:
        """Build from any object with attributes a, b, c, r, m, I, g, tau_max (per wheel [N m]).

        ``ssmr_mj.plant_base.Geometry`` is such an object; tau_side_max = 2 tau_max.
        """
        args, kwargs = _geometry_args(geometry)
        return cls(params, *args, **kwargs)

    # -- state ---------------------------------------------------------------------------------

    def reset(self, eta_ref: np.ndarray | None = None) -> None:
        """Reset every robot's adaptive estimates (d_hat = 0, mu_hat = mu_nom) and filter.

        Args:
            eta_ref: (n, 2) filter start (omega [rad/s], v_x [m/s]), body frame, with zero
                derivative; None starts each filter at its robot's next measured (omega, v_x).
        """
        rows = self._rows
        self.state[:] = 0.0
        rows["mu_hat"] = rows["mu_nom"]
        if eta_ref is not None:
            e = np.asarray(eta_ref, dtype=float)
            if e.shape != (self.n, 2) or not np.all(np.isfinite(e)):
                raise ControllerError(
                    f"eta_ref must be {self.n} finite (omega, v_x) rows, got shape {e.shape}"
                )
            rows["ref"] = e
            rows["started"] = 1.0

    @property
    def mu_hat(self) -> np.ndarray:
        """(n,) friction estimate [-] (a read-only view of the state)."""
        return _readonly(self._rows["mu_hat"])

    @property
    def d_hat(self) -> np.ndarray:
        """(n, 2) adaptive offset (M [N m], F [N]), body frame (a read-only view)."""
        return _readonly(self._rows["d_hat"])

    @property
    def eta_ref(self) -> np.ndarray:
        """(n, 2) the command filter's output (omega [rad/s], v_x [m/s]): the velocity the next
        step tracks (a read-only view)."""
        return _readonly(self._rows["ref"])

    @property
    def eta_ref_dot(self) -> np.ndarray:
        """(n, 2) its time derivative [rad/s^2, m/s^2] (a read-only view)."""
        return _readonly(self._rows["ref_dot"])

    # -- the law -------------------------------------------------------------------------------

    _kernel = staticmethod(_step_batch)

    def _kernel_args(self, eta, wheel_speed, cmd, cross, dt, active, tau, saturated):  # type: ignore[no-untyped-def]
        """The batch kernel's arguments (see ``controllers.laws.TorqueLayerBase``)."""
        return (eta, cmd, cross, dt, active, tau, saturated, self._rows)

    # -- the model ------------------------------------------------------------------------------

    def nominal(self, eta: np.ndarray, mu: np.ndarray | None = None) -> np.ndarray:
        """(n, 3): Q_nom = (M_r,nom [N m], F_rx,nom + m v_y omega [N]) and the regressor
        Y = dM_r/dmu [N m] at eta (n, 3) (body frame), with mu (n,) on every wheel (default each
        robot's mu_nom; the law uses mu_hat). The law's own formula."""
        eta = batch_array("eta", np.ascontiguousarray(eta, dtype=float), (self.n, 3))
        mu_v = self._rows["mu_nom"] if mu is None else mu
        mu_v = batch_array("mu", np.ascontiguousarray(mu_v, dtype=float), (self.n,))
        out = np.empty((self.n, 3))
        _nominal_batch(eta, mu_v, self._rows, out)
        return out

    def ultimate_bound(self, delta: np.ndarray) -> np.ndarray:
        """(n, 2) per-channel ultimate bound on |e| [rad/s, m/s] under |d_i| <= delta (n, 2);
        see :meth:`BacksteppingTorque.ultimate_bound`."""
        d = np.asarray(delta, dtype=float)
        if d.shape != (self.n, 2) or not np.all(np.isfinite(d)):
            raise ControllerError(f"delta must be {self.n} finite rows of 2, got shape {d.shape}")
        M = (self.I, self.m)
        out = np.empty((self.n, 2))
        for i in range(self.n):
            p = self._rows[i]
            for ch in range(2):
                out[i, ch] = _ultimate_bound(
                    M[ch], p["k"][ch], p["k_r"][ch], p["eps"][ch], float(d[i, ch])
                )
        return out


@dataclass(frozen=True)
class _Bound:
    """The facade's pre-bound arrays (one robot)."""

    eta: np.ndarray
    cmd: np.ndarray
    cross: np.ndarray
    active: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray


class BacksteppingTorque:
    """Command-filtered backstepping torque layer for (11), one robot: the single-robot API over
    a :class:`BacksteppingBatch` of one (the same kernel, the same bits).

    Args:
        params: gains, see :class:`BacksteppingParams`.
        m: robot mass [kg].  I: yaw inertia about the COM [kg m^2].
        c: half track [m].  r: wheel radius [m].
        tau_side_max: torque limit of one side [N m] = 2 x the per-wheel actuator limit.
        a, b: COM to front / rear axle [m]; g: gravity [m/s^2]. Needed for the nominal Coulomb
            resistance when params.mu_nom > 0 or params.f_roll_nom > 0 (static loads
            N_i = gamma_i m g / 2, moment arms x_i). All values are the caller's, read from the
            MJCF.

    Call :meth:`torques` once per physics step. The command filter starts at the first measured
    (omega, v_x), so the first error is zero; :meth:`reset` restarts it.
    """

    def __init__(
        self,
        params: BacksteppingParams,
        m: float,
        I: float,  # noqa: E741 - the paper's symbol
        c: float,
        r: float,
        tau_side_max: float,
        *,
        a: float | None = None,
        b: float | None = None,
        g: float | None = None,
    ) -> None:
        # the batch checks params: one message for both APIs
        self.batch = BacksteppingBatch([params], m, I, c, r, tau_side_max, a, b, g)
        bt = self.batch
        self.params = params
        self.m, self.I, self.c, self.r = bt.m, bt.I, bt.c, bt.r
        self.tau_side_max = bt.tau_side_max
        self.M = np.array([self.I, self.m])
        self.K = np.array([params.k_omega, params.k_v])
        self.k_r = np.array([params.k_r_omega, params.k_r_v])
        self.eps = np.array([params.eps_omega, params.eps_v])
        self.gamma = np.array([params.gamma_omega, params.gamma_v])
        self.d_max = np.array([params.d_max_omega, params.d_max_v])
        self._b = _Bound(
            np.zeros((1, 3)), np.zeros((1, 2)), np.zeros((1, 2)), np.ones(1, dtype=bool),
            np.zeros((1, 2)), np.zeros(1, dtype=bool),
        )  # fmt: skip

    @classmethod
    def from_geometry(cls, params: BacksteppingParams, geometry: object) -> BacksteppingTorque:
        """Build from any object with attributes a, b, c, r, m, I, g, tau_max (per wheel [N m]).

        ``ssmr_mj.plant_base.Geometry`` is such an object; tau_side_max = 2 tau_max.
        """
        args, kwargs = _geometry_args(geometry)
        return cls(params, *args, **kwargs)

    # -- state ---------------------------------------------------------------------------------

    def reset(self, eta_ref: np.ndarray | None = None) -> None:
        """Reset the adaptive estimates (d_hat = 0, mu_hat = mu_nom) and restart the filter.

        Args:
            eta_ref: filter start (omega [rad/s], v_x [m/s]), body frame, with zero derivative;
                None starts it at the next call's measured (omega, v_x).
        """
        self.batch.reset(None if eta_ref is None else _vector("eta_ref", eta_ref, 2)[None, :])

    @property
    def d_hat(self) -> np.ndarray:
        """Adaptive offset estimate (M [N m], F [N]), body frame (a read-only copy)."""
        v = self.batch.d_hat[0].copy()
        v.flags.writeable = False
        return v

    @d_hat.setter
    def d_hat(self, value: np.ndarray) -> None:
        self.batch._rows["d_hat"][0] = _vector("d_hat", value, 2)

    @property
    def mu_hat(self) -> float:
        """The friction estimate [-]."""
        return float(self.batch._rows["mu_hat"][0])

    @property
    def eta_ref(self) -> np.ndarray:
        """The command filter's output (omega [rad/s], v_x [m/s]): what the next step tracks."""
        return self.batch.eta_ref[0].copy()

    @property
    def eta_ref_dot(self) -> np.ndarray:
        """Its time derivative [rad/s^2, m/s^2]."""
        return self.batch.eta_ref_dot[0].copy()

    # -- the model ------------------------------------------------------------------------------

    def friction_regressor(self, eta: np.ndarray) -> float:
        """Y(eta) = dM_r/dmu [N m]: the lateral Coulomb moment per unit friction coefficient."""
        return float(self.batch.nominal(_vector("eta", eta, 3)[None, :])[0, 2])

    def nominal_resistance(self, eta: np.ndarray, mu: float | None = None) -> np.ndarray:
        """Q_nom(eta) = (M_r,nom [N m], F_rx,nom + m v_y omega [N]), body frame.

        eta = (omega, v_x, v_y) measured, body frame; mu: friction coefficient on every wheel
        (default mu_nom; the law uses its estimate mu_hat). With uniform mu and the ICR between
        the axles (-b < p_Ix = -v_y/omega < a) the nominal moment is
        -mu (2ab/(a+b)) m g sgn(omega), independent of v_y (docs/torque_layer.md).
        """
        mu_v = None if mu is None else np.array([float(mu)])
        return self.batch.nominal(_vector("eta", eta, 3)[None, :], mu_v)[0, :2].copy()

    def force_to_torques(self, u: np.ndarray) -> tuple[float, float]:
        """Side torques (tau_L, tau_R) [N m] producing generalized force u = (M [N m], F [N])."""
        return _force_to_torques(float(u[0]), float(u[1]), self.r, self.c)

    def torques_to_force(self, tau_l: float, tau_r: float) -> np.ndarray:
        """Generalized force u = ((c/r)(tau_R - tau_L) [N m], (tau_L + tau_R)/r [N]) of (11)."""
        return np.array([self.c * (tau_r - tau_l) / self.r, (tau_l + tau_r) / self.r])

    # -- the law -------------------------------------------------------------------------------

    def torques(
        self,
        eta: np.ndarray,
        eta_d: np.ndarray,
        dt: float,
        cross: np.ndarray | None = None,
    ) -> TorqueOutput:
        """Side torques for one physics step.

        Args:
            eta: measured (omega [rad/s], v_x [m/s], v_y [m/s]), body frame, at the COM.
            eta_d: commanded (omega_d [rad/s], v_xd [m/s]), body frame, held between kinematic
                updates.
            dt: physics time step [s] (the filter and the adaptation advance by dt).
            cross: kinematic coupling (Sigma H)[:, :2]^T z in generalized-force units [N m, N];
                the law subtracts it so that V + 1/2 e^T M e decreases. None means zero.

        Raises:
            ControllerError: an argument is not finite, has the wrong shape, or dt <= 0.
        """
        b = self._b
        b.eta[0] = _vector("eta", eta, 3)
        b.cmd[0] = _vector("eta_d", eta_d, 2)
        dt = _positive("dt", dt)
        b.cross[0] = 0.0 if cross is None else _vector("cross", cross, 2)
        bt = self.batch
        _step_batch(b.eta, b.cmd, b.cross, dt, b.active, b.tau, b.saturated, bt._rows)
        return TorqueOutput.from_row(b.tau[0], b.saturated[0], bt.diag[0])

    def torques_unchecked(
        self,
        omega: float,
        v_x: float,
        v_y: float,
        omega_d: float,
        v_xd: float,
        dt: float,
        cross_omega: float = 0.0,
        cross_v: float = 0.0,
    ) -> tuple[float, float, bool]:
        """:meth:`torques` for trusted floats: (tau_L [N m], tau_R [N m], saturated) only.

        The same kernel as :meth:`torques`, without its input checks and without building a
        :class:`TorqueOutput`: for a loop that passes finite floats it already holds: the
        measured (omega [rad/s], v_x, v_y [m/s]) and the command (omega_d [rad/s], v_xd [m/s]),
        body frame, dt > 0 [s], and the cross term (cross_omega [N m], cross_v [N]). Bad values
        here are not caught. (A batch's ``bind`` is the fast path of the batch engine.)
        """
        b = self._b
        e, c, x = b.eta[0], b.cmd[0], b.cross[0]
        e[0], e[1], e[2] = omega, v_x, v_y
        c[0], c[1] = omega_d, v_xd
        x[0], x[1] = cross_omega, cross_v
        bt = self.batch
        _step_batch(b.eta, b.cmd, b.cross, dt, b.active, b.tau, b.saturated, bt._rows)
        tl, tr = b.tau[0].tolist()
        return tl, tr, bool(b.saturated[0])

    def ultimate_bound(self, delta: np.ndarray) -> np.ndarray:
        """Per-channel ultimate bound on |e| [rad/s, m/s] under a disturbance |d_i| <= delta_i.

        Each channel obeys M_i e_i' = -M_i k_i e_i - k_r,i tanh(e_i / eps_i) + d_i
        (adaptation off: gamma = gamma_mu = 0; no saturation; cross = 0). |e_i| settles below,
        and once below stays below, the root e* of M_i k_i e + k_r,i tanh(e / eps_i) = delta_i
        (found by ``scipy.optimize.brentq``). The same holds for the sampled loop (step dt) when
        1 - dt (k_i + k_r,i / (M_i eps_i)) > 0, with d_i the step's mean resistance minus the
        nominal at the sample. delta = (bound on |M_r - M_r,nom| [N m], bound on
        |F_rx + m v_y omega - nominal| [N]).
        """
        delta = _vector("delta", delta, 2)
        return self.batch.ultimate_bound(delta[None, :])[0]
