"""The gains of the torque layer (:class:`BacksteppingParams`, checked). (:class:`TorqueOutput`,
what every torque layer returns for one robot and one step, is ``controllers.sides``'s.)"""

from __future__ import annotations

from dataclasses import dataclass

from .._checks import nonnegative as _nonnegative
from .._checks import positive as _positive
from ..errors import ControllerError
from ..sides import TorqueOutput

__all__ = ["REDUCED_MODEL_GAINS", "BacksteppingParams", "TorqueOutput"]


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


#: The gains the layer was first tuned with, on the reduced model (11)-(12) of the tests:
#: ``dataclasses.replace(BacksteppingParams(), **REDUCED_MODEL_GAINS)``.
REDUCED_MODEL_GAINS = {"k_omega": 10.0, "k_v": 10.0, "filter_bandwidth": 25.0}
