"""The wheel-torque layer: kinematic commands (omega_d, v_xd) -> side torques (tau_L, tau_R).

Command-filtered backstepping on the fully actuated subsystem (11) of the paper,

    M eta*-dot = u + Q,   eta* = (omega, v_x),   M = diag(I, m),
    u = ((c/r)(tau_R - tau_L), (1/r)(tau_L + tau_R))   [N m, N]   (generalized input, body frame),
    Q = (M_r, F_rx + m v_y omega)                        [N m, N]   (resistive terms).

Per physics step, with the filtered command eta_f (a critically damped second-order filter of
the held kinematic command, advanced in closed form), eta_f-dot its exact mean derivative over the
coming step, and e = eta* - eta_f:

    u = M (eta_f-dot - K e) - Q_hat(eta) - d_hat - cross - k_r * tanh(e / eps)

Q_hat is the Coulomb model of :mod:`controllers.reduced_dynamics` with one friction coefficient
mu_hat on every wheel and the measured v_y: Q_hat = (mu_hat Y(eta) + M_roll, F_rx + m v_y omega),
linear in mu with the regressor Y = dM_r/dmu. With the true Q = (mu Y + M_roll + d_1, ... + d_2),
d constant, and V the kinematic Lyapunov function,

    d/dt [V + 1/2 e^T M e + 1/2 d~^T Gamma^-1 d~ + (mu_hat - mu)^2 / (2 gamma_mu)]
        = -z^T K_z z (kinematic part) - e^T M K e - e^T k_r tanh(e / eps) <= 0,

because the kinematic layer's V-dot carries + cross^T e (cross = (Sigma H)[:, :2]^T z), and the
adaptive laws d_hat-dot = Gamma e, mu_hat-dot = gamma_mu Y e_omega (box projections) cancel the
estimation errors. The robust term k_r tanh(e/eps) covers what is neither constant nor Coulomb.

Torques saturate at +-tau_side_max per side with yaw priority (the difference tau_R - tau_L is
kept first, the sum gets what is left); the adaptive estimates are frozen while saturated
(no wind-up). See docs/torque_layer.md for the derivation and the choices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.errors import ControllerError
from controllers.reduced_dynamics import (
    _nonnegative,
    _positive,
    _vector,
    coulomb_wrench,
    static_loads,
)


@dataclass(frozen=True)
class BacksteppingParams:
    """Gains of the torque layer (scenario values; the paper gives none, these suit a 14 kg robot).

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
            of the adaptive loop is about gamma / (M (k + k_r / (M eps))) [1/s], ~2 1/s here.
        d_max_omega: projection bound |d_hat_omega| <= d_max_omega [N m].
        d_max_v: projection bound |d_hat_v| <= d_max_v [N].
        gamma_mu: adaptation gain of the friction coefficient mu_hat [1 / (N m rad)]; 0 keeps
            mu_hat = mu_nom. It follows the skid-turn moment through sign changes of omega,
            which a constant offset cannot.
        mu_min, mu_max: projection box mu_min <= mu_hat <= mu_max [-] (must contain mu_nom when
            gamma_mu > 0).
        anti_windup: freeze d_hat while the torques saturate (False only for comparisons).
    """

    k_omega: float = 10.0
    k_v: float = 10.0
    filter_bandwidth: float = 25.0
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
        if not isinstance(self.anti_windup, bool):
            raise ControllerError(f"anti_windup must be a bool, got {self.anti_windup!r}")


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


def saturate_sides(tau_l: float, tau_r: float, tau_side_max: float) -> tuple[float, float, bool]:
    """Saturate side torques at +-tau_side_max [N m] with yaw priority.

    The difference D = tau_R - tau_L is clipped to +-2 tau_side_max first; the sum S is then
    clipped to +-(2 tau_side_max - |D|), the most that both sides can still carry. Inside the box
    the torques pass unchanged. Returns (tau_L, tau_R, saturated).
    """
    d_req = tau_r - tau_l
    s_req = tau_r + tau_l
    d = min(max(d_req, -2.0 * tau_side_max), 2.0 * tau_side_max)
    s_lim = 2.0 * tau_side_max - abs(d)
    s = min(max(s_req, -s_lim), s_lim)
    if d == d_req and s == s_req:
        return tau_l, tau_r, False
    return 0.5 * (s - d), 0.5 * (s + d), True


class CommandFilter:
    """Critically damped second-order filter x'' = w^2 (u - x) - 2 w x', per channel.

    The input u is held constant over each step (the kinematic command is zero-order held), so the
    filter is advanced by its exact transition e^{A dt}: the output x and its derivative x' are
    exact for a held input, and x' is the true derivative of x (no differencing).
    """

    def __init__(self, bandwidth: float, n: int = 2) -> None:
        self.w = _positive("filter_bandwidth", bandwidth)
        self.x = np.zeros(n)
        self.xd = np.zeros(n)

    def reset(self, x: np.ndarray, xd: np.ndarray | None = None) -> None:
        """Set the output x and its derivative xd (default 0)."""
        self.x = np.array(x, dtype=float)
        self.xd = np.zeros_like(self.x) if xd is None else np.array(xd, dtype=float)

    def advance(self, u: np.ndarray, dt: float) -> None:
        """Advance by dt [s] with input u held."""
        w = self.w
        ex = np.exp(-w * dt)
        dx = self.x - u
        x_new = u + ex * ((1.0 + w * dt) * dx + dt * self.xd)
        xd_new = ex * (-(w * w) * dt * dx + (1.0 - w * dt) * self.xd)
        self.x, self.xd = x_new, xd_new


class BacksteppingTorque:
    """Command-filtered backstepping torque layer for (11).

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
        if not isinstance(params, BacksteppingParams):
            raise ControllerError(f"params must be BacksteppingParams, got {type(params).__name__}")
        self.params = params
        self.m = _positive("m", m)
        self.I = _positive("I", I)
        self.c = _positive("c", c)
        self.r = _positive("r", r)
        self.tau_side_max = _positive("tau_side_max", tau_side_max)
        self.M = np.array([self.I, self.m])
        self.K = np.array([params.k_omega, params.k_v])
        self.k_r = np.array([params.k_r_omega, params.k_r_v])
        self.eps = np.array([params.eps_omega, params.eps_v])
        self.gamma = np.array([params.gamma_omega, params.gamma_v])
        self.d_max = np.array([params.d_max_omega, params.d_max_v])
        self._nominal = params.mu_nom > 0.0 or params.f_roll_nom > 0.0 or params.gamma_mu > 0.0
        if self._nominal:
            missing = [n for n, v in (("a", a), ("b", b), ("g", g)) if v is None]
            if missing:
                raise ControllerError(
                    f"{', '.join(missing)} must be given (from the MJCF) for the nominal Coulomb "
                    f"resistance, or set mu_nom = f_roll_nom = gamma_mu = 0"
                )
            a_ = _positive("a", a)
            b_ = _positive("b", b)
            g_ = _positive("g", g)
            self._x = np.array([a_, -b_, -b_, a_])
            self._y = np.array([self.c, self.c, -self.c, -self.c])
            self._normal = static_loads(a_, b_, self.m, g_)
            self._f = np.full(4, params.f_roll_nom)
        self.filter = CommandFilter(params.filter_bandwidth)
        self.d_hat = np.zeros(2)
        self.mu_hat = params.mu_nom
        self._started = False

    @classmethod
    def from_geometry(cls, params: BacksteppingParams, geometry: object) -> BacksteppingTorque:
        """Build from any object with attributes a, b, c, r, m, I, g, tau_max (per wheel [N m]).

        ``ssmr_mj.plant_base.Geometry`` is such an object; tau_side_max = 2 tau_max.
        """
        try:
            gm = geometry
            return cls(
                params,
                gm.m,  # type: ignore[attr-defined]
                gm.I,  # type: ignore[attr-defined]
                gm.c,  # type: ignore[attr-defined]
                gm.r,  # type: ignore[attr-defined]
                2.0 * gm.tau_max,  # type: ignore[attr-defined]
                a=gm.a,  # type: ignore[attr-defined]
                b=gm.b,  # type: ignore[attr-defined]
                g=gm.g,  # type: ignore[attr-defined]
            )
        except AttributeError as exc:
            raise ControllerError(f"geometry lacks an attribute: {exc}") from exc

    def reset(self, eta_ref: np.ndarray | None = None) -> None:
        """Reset the adaptive estimates (d_hat = 0, mu_hat = mu_nom) and restart the filter.

        Args:
            eta_ref: filter start (omega [rad/s], v_x [m/s]), body frame, with zero derivative;
                None starts it at the next call's measured (omega, v_x).
        """
        self.d_hat = np.zeros(2)
        self.mu_hat = self.params.mu_nom
        if eta_ref is None:
            self._started = False
        else:
            self.filter.reset(_vector("eta_ref", eta_ref, 2))
            self._started = True

    def friction_regressor(self, eta: np.ndarray) -> float:
        """Y(eta) = dM_r/dmu [N m]: the lateral Coulomb moment per unit friction coefficient."""
        if not self._nominal:
            return 0.0
        m_r, _, _ = coulomb_wrench(
            eta, self._x, self._y, self._normal, np.ones(4), np.zeros(4), self.params.v_eps
        )
        return m_r

    def nominal_resistance(self, eta: np.ndarray, mu: float | None = None) -> np.ndarray:
        """Q_nom(eta) = (M_r,nom [N m], F_rx,nom + m v_y omega [N]), body frame.

        eta = (omega, v_x, v_y) measured, body frame; mu: friction coefficient on every wheel
        (default mu_nom; the law uses its estimate mu_hat). With uniform mu and the ICR between
        the axles (-b < p_Ix = -v_y/omega < a) the nominal moment is
        -mu (2ab/(a+b)) m g sgn(omega), independent of v_y (docs/torque_layer.md).
        """
        coriolis = self.m * eta[2] * eta[0]
        if not self._nominal:
            return np.array([0.0, coriolis])
        mu_v = self.params.mu_nom if mu is None else float(mu)
        m_r, f_rx, _ = coulomb_wrench(
            eta, self._x, self._y, self._normal, np.full(4, mu_v), self._f, self.params.v_eps
        )
        return np.array([m_r, f_rx + coriolis])

    def force_to_torques(self, u: np.ndarray) -> tuple[float, float]:
        """Side torques (tau_L, tau_R) [N m] producing generalized force u = (M [N m], F [N])."""
        diff = self.r * u[0] / self.c  # tau_R - tau_L
        total = self.r * u[1]  # tau_L + tau_R
        return 0.5 * (total - diff), 0.5 * (total + diff)

    def torques_to_force(self, tau_l: float, tau_r: float) -> np.ndarray:
        """Generalized force u = ((c/r)(tau_R - tau_L) [N m], (tau_L + tau_R)/r [N]) of (11)."""
        return np.array([self.c * (tau_r - tau_l) / self.r, (tau_l + tau_r) / self.r])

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
        """
        eta = _vector("eta", eta, 3)
        eta_d = _vector("eta_d", eta_d, 2)
        dt = _positive("dt", dt)
        cross_v = np.zeros(2) if cross is None else _vector("cross", cross, 2)
        if not self._started:
            self.filter.reset(eta[:2])
            self._started = True
        ref = self.filter.x.copy()
        ref_dot = self.filter.xd.copy()
        self.filter.advance(eta_d, dt)
        # Feed-forward: the filter's exact mean derivative over the coming step (its secant under
        # the held command) = ref_dot + O(dt); it makes the sampled error recursion exact:
        # M (e_k+1 - e_k) / dt = -M K e_k - k_r tanh(e_k / eps) - d_hat - cross + (Q_mean - Q_nom).
        ff = (self.filter.x - ref) / dt
        e = eta[:2] - ref
        u = (
            self.M * (ff - self.K * e)
            - self.nominal_resistance(eta, self.mu_hat)
            - self.d_hat
            - cross_v
            - self.k_r * np.tanh(e / self.eps)
        )
        tl_req, tr_req = self.force_to_torques(u)
        tl, tr, sat = saturate_sides(tl_req, tr_req, self.tau_side_max)
        out = TorqueOutput(
            tau_L=float(tl),
            tau_R=float(tr),
            saturated=sat,
            tau_L_request=float(tl_req),
            tau_R_request=float(tr_req),
            eta_ref=ref,
            eta_ref_dot=ref_dot,
            error=e,
            estimate=self.d_hat.copy(),
            mu_hat=self.mu_hat,
        )
        if not (sat and self.params.anti_windup):
            self.d_hat = np.clip(self.d_hat + dt * self.gamma * e, -self.d_max, self.d_max)
            if self.params.gamma_mu > 0.0:
                y = self.friction_regressor(eta)
                mu_new = self.mu_hat + dt * self.params.gamma_mu * y * e[0]
                self.mu_hat = float(min(max(mu_new, self.params.mu_min), self.params.mu_max))
        return out

    def ultimate_bound(self, delta: np.ndarray) -> np.ndarray:
        """Per-channel ultimate bound on |e| [rad/s, m/s] under a disturbance |d_i| <= delta_i.

        Each channel obeys M_i e_i' = -M_i k_i e_i - k_r,i tanh(e_i / eps_i) + d_i
        (adaptation off: gamma = gamma_mu = 0; no saturation; cross = 0). |e_i| settles below,
        and once below stays below, the root e* of M_i k_i e + k_r,i tanh(e / eps_i) = delta_i.
        The same holds for the sampled loop (step dt) when 1 - dt (k_i + k_r,i / (M_i eps_i)) > 0,
        with d_i the step's mean resistance minus the nominal at the sample.
        delta = (bound on |M_r - M_r,nom| [N m], bound on |F_rx + m v_y omega - nominal| [N]).
        """
        delta = _vector("delta", delta, 2)
        out = np.zeros(2)
        for i in range(2):
            lo, hi = 0.0, abs(delta[i]) / (self.M[i] * self.K[i])
            for _ in range(80):
                mid = 0.5 * (lo + hi)
                f = self.M[i] * self.K[i] * mid + self.k_r[i] * np.tanh(mid / self.eps[i])
                lo, hi = (mid, hi) if f < abs(delta[i]) else (lo, mid)
            out[i] = hi
        return out
