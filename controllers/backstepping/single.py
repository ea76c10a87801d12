"""The torque layer of one robot: :class:`BacksteppingTorque`, a :class:`BacksteppingBatch` of
one (the same kernel, the same bits)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import positive as _positive
from .._checks import vector as _vector
from .batch import BacksteppingBatch, _geometry_args
from .kernels import _force_to_torques, _step_batch
from .params import BacksteppingParams, TorqueOutput

__all__ = ["BacksteppingTorque"]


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
