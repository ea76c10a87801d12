"""The torque layer of N robots on one model: :class:`BacksteppingBatch`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._checks import batch_array, params_tuple
from .._checks import positive as _positive
from .._checks import readonly as _readonly
from ..errors import ControllerError
from ..laws import TorqueLayerBase
from ..reduced_dynamics import static_loads
from .kernels import _WS_D, _WS_P, ROW, _nominal_batch, _step_batch
from .params import BacksteppingParams

__all__ = ["BacksteppingBatch"]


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
