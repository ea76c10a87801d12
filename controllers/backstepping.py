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

from controllers._checks import nonnegative as _nonnegative
from controllers._checks import positive as _positive
from controllers._checks import vector as _vector
from controllers.errors import ControllerError
from controllers.reduced_dynamics import coulomb_wrench, static_loads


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


def _frozen(values: list[float]) -> np.ndarray:
    """A read-only float array of ``values``: in-place writes raise instead of being lost."""
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


class CommandFilter:
    """Critically damped second-order filter x'' = w^2 (u - x) - 2 w x', per channel.

    The input u is held constant over each step (the kinematic command is zero-order held), so the
    filter is advanced by its exact transition e^{A dt}: the output x and its derivative x' are
    exact for a held input, and x' is the true derivative of x (no differencing).

    The state is kept as Python floats (the torque layer advances it every physics step, where
    numpy's per-call overhead on 2-element arrays dominated); ``x`` and ``xd`` return read-only
    array copies (writing into one raises instead of being lost), and assigning them sets the state.
    """

    def __init__(self, bandwidth: float, n: int = 2) -> None:
        self.w = _positive("filter_bandwidth", bandwidth)
        self._x = [0.0] * n
        self._xd = [0.0] * n
        self._ex_dt = float("nan")  # dt of the cached transition factor e^{-w dt}
        self._ex = float("nan")

    @property
    def x(self) -> np.ndarray:
        """Filter output, one value per channel (a read-only copy)."""
        return _frozen(self._x)

    @x.setter
    def x(self, value: np.ndarray) -> None:
        self._x = np.array(value, dtype=float).tolist()

    @property
    def xd(self) -> np.ndarray:
        """Derivative of the output [unit of x / s], one value per channel (a read-only copy)."""
        return _frozen(self._xd)

    @xd.setter
    def xd(self, value: np.ndarray) -> None:
        self._xd = np.array(value, dtype=float).tolist()

    def reset(self, x: np.ndarray, xd: np.ndarray | None = None) -> None:
        """Set the output x and its derivative xd (default 0)."""
        self._x = np.array(x, dtype=float).tolist()
        self._xd = [0.0] * len(self._x) if xd is None else np.array(xd, dtype=float).tolist()

    def _decay(self, dt: float) -> float:
        """e^{-w dt} [-], cached for the last dt (the physics step does not change)."""
        if dt != self._ex_dt:
            self._ex = float(np.exp(-self.w * dt))
            self._ex_dt = dt
        return self._ex

    def advance(self, u: np.ndarray, dt: float) -> None:
        """Advance by dt [s] with input u held."""
        uu = np.asarray(u, dtype=float).tolist()
        if len(uu) != len(self._x):
            raise ControllerError(f"u must have {len(self._x)} values, got {len(uu)}")
        w = self.w
        ex = self._decay(dt)
        a, b, c = 1.0 + w * dt, -(w * w) * dt, 1.0 - w * dt
        xs, xds = self._x, self._xd
        for i, ui in enumerate(uu):
            dx = xs[i] - ui
            xd = xds[i]
            xs[i] = ui + ex * (a * dx + dt * xd)
            xds[i] = ex * (b * dx + c * xd)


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
            # the per-step law works on Python floats (see _step); same values as the arrays
            self._xs = self._x.tolist()
            self._ys = self._y.tolist()
            self._ns = self._normal.tolist()
            self._fs = self._f.tolist()
        self._k = (float(params.k_omega), float(params.k_v))
        self._kr = (float(params.k_r_omega), float(params.k_r_v))
        self._eps = (float(params.eps_omega), float(params.eps_v))
        self._gam = (float(params.gamma_omega), float(params.gamma_v))
        self._dmax = (float(params.d_max_omega), float(params.d_max_v))
        self._v_eps = float(params.v_eps)
        self._gamma_mu = float(params.gamma_mu)
        self._mu_box = (float(params.mu_min), float(params.mu_max))
        self._freeze = bool(params.anti_windup)
        self.filter = CommandFilter(params.filter_bandwidth)
        self._dh = [0.0, 0.0]
        self.mu_hat = float(params.mu_nom)
        self._started = False

    @property
    def d_hat(self) -> np.ndarray:
        """Adaptive offset estimate (M [N m], F [N]), body frame (a read-only copy)."""
        return _frozen(self._dh)

    @d_hat.setter
    def d_hat(self, value: np.ndarray) -> None:
        self._dh = _vector("d_hat", value, 2).tolist()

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
        self._dh = [0.0, 0.0]
        self.mu_hat = float(self.params.mu_nom)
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

        Raises:
            ControllerError: an argument is not finite, has the wrong shape, or dt <= 0.
        """
        omega, v_x, v_y = _vector("eta", eta, 3).tolist()
        od, vd = _vector("eta_d", eta_d, 2).tolist()
        dt = _positive("dt", dt)
        c0, c1 = (0.0, 0.0) if cross is None else _vector("cross", cross, 2).tolist()
        tl, tr, sat, tl_req, tr_req, ref, ref_dot, e, est, mu = self._step(
            omega, v_x, v_y, od, vd, dt, c0, c1
        )
        return TorqueOutput(
            tau_L=tl,
            tau_R=tr,
            saturated=sat,
            tau_L_request=tl_req,
            tau_R_request=tr_req,
            eta_ref=np.array(ref),
            eta_ref_dot=np.array(ref_dot),
            error=np.array(e),
            estimate=np.array(est),
            mu_hat=mu,
        )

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

        The same law, state update and arithmetic as :meth:`torques` (bit-identical results),
        without its input checks and without building a :class:`TorqueOutput`: for an internal
        loop (``ssmr_mj.runner``) that passes finite Python floats it already holds: the measured
        (omega [rad/s], v_x, v_y [m/s]) and the command (omega_d [rad/s], v_xd [m/s]), body frame,
        dt > 0 [s], and the cross term (cross_omega [N m], cross_v [N]). Bad values here are not
        caught; call :meth:`torques` for anything else.
        """
        out = self._step(omega, v_x, v_y, omega_d, v_xd, dt, cross_omega, cross_v)
        return out[0], out[1], out[2]

    def _step(
        self,
        omega: float,
        v_x: float,
        v_y: float,
        od: float,
        vd: float,
        dt: float,
        c0: float,
        c1: float,
    ) -> tuple:
        """One step of the law on floats; returns every TorqueOutput field as floats/tuples.

        Written channel by channel in plain float arithmetic, in the same operation order as the
        array formulation (tests/test_backstepping.py keeps that reference and checks the two
        agree bit for bit): numpy's per-call overhead on 2- and 4-element arrays was most of the
        closed loop's cost. The one transcendental, tanh, is evaluated by numpy in one call, as
        before, so that its values (numpy's, not libm's) are unchanged.
        """
        flt = self.filter
        if not self._started:
            flt._x = [omega, v_x]
            flt._xd = [0.0, 0.0]
            self._started = True
        # filter: reference and its derivative now, then advance under the held command
        (r0, r1), (rd0, rd1) = flt._x, flt._xd
        w = flt.w
        ex = flt._decay(dt)
        fa, fb, fc = 1.0 + w * dt, -(w * w) * dt, 1.0 - w * dt
        dx0, dx1 = r0 - od, r1 - vd
        n0 = od + ex * (fa * dx0 + dt * rd0)
        n1 = vd + ex * (fa * dx1 + dt * rd1)
        flt._x = [n0, n1]
        flt._xd = [ex * (fb * dx0 + fc * rd0), ex * (fb * dx1 + fc * rd1)]
        # feed-forward: the filter's exact mean derivative over the coming step (its secant under
        # the held command) = ref_dot + O(dt); it makes the sampled error recursion exact:
        # M (e_k+1 - e_k) / dt = -M K e_k - k_r tanh(e_k / eps) - d_hat - cross + (Q_mean - Q_nom)
        ff0, ff1 = (n0 - r0) / dt, (n1 - r1) / dt
        e0, e1 = omega - r0, v_x - r1
        eps0, eps1 = self._eps
        coriolis = self.m * v_y * omega
        if self._nominal:
            xs, ys, ns, fs = self._xs, self._ys, self._ns, self._fs
            ve = self._v_eps
            th = np.tanh(
                [
                    (v_x - omega * ys[0]) / ve,
                    (v_x - omega * ys[1]) / ve,
                    (v_x - omega * ys[2]) / ve,
                    (v_x - omega * ys[3]) / ve,
                    (v_y + omega * xs[0]) / ve,
                    (v_y + omega * xs[1]) / ve,
                    (v_y + omega * xs[2]) / ve,
                    (v_y + omega * xs[3]) / ve,
                    e0 / eps0,
                    e1 / eps1,
                ]
            ).tolist()
            mu = self.mu_hat
            m_r = 0.0
            f_rx = 0.0
            for i in range(4):  # coulomb_wrench with mu_i = mu_hat, f_i = f_roll_nom
                f_x = -fs[i] * ns[i] * th[i]
                f_y = -mu * ns[i] * th[4 + i]
                m_r += xs[i] * f_y - ys[i] * f_x
                f_rx += f_x
            q0, q1 = m_r, f_rx + coriolis
            t0, t1 = th[8], th[9]
        else:
            q0, q1 = 0.0, coriolis
            t0, t1 = np.tanh([e0 / eps0, e1 / eps1]).tolist()
        k0, k1 = self._k
        kr0, kr1 = self._kr
        dh0, dh1 = self._dh
        u0 = self.I * (ff0 - k0 * e0) - q0 - dh0 - c0 - kr0 * t0
        u1 = self.m * (ff1 - k1 * e1) - q1 - dh1 - c1 - kr1 * t1
        diff = self.r * u0 / self.c  # tau_R - tau_L
        total = self.r * u1  # tau_L + tau_R
        tl_req, tr_req = 0.5 * (total - diff), 0.5 * (total + diff)
        tl, tr, sat = saturate_sides(tl_req, tr_req, self.tau_side_max)
        mu_used = self.mu_hat
        if not (sat and self._freeze):
            g0, g1 = self._gam
            m0, m1 = self._dmax
            self._dh = [
                min(max(dh0 + dt * g0 * e0, -m0), m0),
                min(max(dh1 + dt * g1 * e1, -m1), m1),
            ]
            if self._gamma_mu > 0.0:
                y = 0.0  # friction_regressor: coulomb_wrench with mu_i = 1, f_i = 0
                for i in range(4):
                    y += xs[i] * (-1.0 * ns[i] * th[4 + i])
                mu_new = self.mu_hat + dt * self._gamma_mu * y * e0
                lo, hi = self._mu_box
                self.mu_hat = float(min(max(mu_new, lo), hi))
        return (
            float(tl),
            float(tr),
            sat,
            float(tl_req),
            float(tr_req),
            (r0, r1),
            (rd0, rd1),
            (e0, e1),
            (dh0, dh1),
            mu_used,
        )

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
