"""The tracking law of Kanayama, Kimura, Miyazaki and Noguchi (1990) on the kinematic-law interface.

With the error in the robot's body frame
e = (e_x, e_y) = R^T(theta) (p_r - p) [m] and e_theta = theta_r - theta (wrapped) [rad]:

    v_x   = v_r cos e_theta + kx e_x,
    omega = omega_r + v_r (ky e_y + ktheta sin e_theta).

With V = (e_x^2 + e_y^2)/2 + (1 - cos e_theta)/ky the closed loop of the unicycle has
V' = -kx e_x^2 - (ktheta/ky) v_r sin^2 e_theta <= 0 (for v_r >= 0): it tracks a moving reference
(v_r > 0) but cannot stabilise a fixed point (v_r = 0). No oscillator: Omega = 0, advance is a
no-op, and the transverse diagnostics are NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.errors import ControllerError
from controllers.references import RefSample
from controllers.transverse import KinematicCommand, pose3

__all__ = ["KanayamaController", "KanayamaParams"]

_NAN = math.nan


@dataclass(frozen=True)
class KanayamaParams:
    """Gains of Kanayama's law (all finite and > 0).

    Attributes:
        kx: along-track gain [1/s].
        ky: cross-track gain [1/m^2].
        ktheta: heading gain [1/m]. The linearised cross-track error has damping ratio
            ktheta / (2 sqrt(ky)) (0.5 with the defaults) and natural frequency v_r sqrt(ky).
    """

    kx: float = 1.0
    ky: float = 4.0
    ktheta: float = 2.0

    def __post_init__(self) -> None:
        for name in ("kx", "ky", "ktheta"):
            v = getattr(self, name)
            try:
                f = float(v)
            except (TypeError, ValueError):
                raise ControllerError(f"{name} must be a number, got {v!r}") from None
            if not (math.isfinite(f) and f > 0.0):
                raise ControllerError(f"{name} must be finite and > 0, got {f!r}")
            object.__setattr__(self, name, f)


class KanayamaController:
    """Kanayama's law with the interface of :class:`controllers.transverse.TransverseController`."""

    def __init__(self, params: KanayamaParams | None = None) -> None:
        self.params = KanayamaParams() if params is None else params
        if not isinstance(self.params, KanayamaParams):
            raise ControllerError(f"params must be KanayamaParams, got {type(params).__name__}")

    def reset(self) -> None:
        """Nothing to reset (the law has no internal state)."""

    def advance(self, dtau: float) -> None:
        """No internal state to integrate; dtau [s] is still checked (finite, >= 0)."""
        if not (dtau >= 0.0 and dtau < math.inf):
            raise ControllerError(f"dtau must be finite and >= 0, got {dtau!r}")

    @property
    def state(self) -> tuple[np.ndarray, float, float]:
        """(xi, z_s, z_s') are meaningless here: NaN."""
        return np.array([_NAN, _NAN]), _NAN, _NAN

    def compute(self, q: np.ndarray, ref: RefSample) -> KinematicCommand:
        """The command for pose q (theta [rad], X [m], Y [m]) (world) and reference sample ref.

        ``z`` and ``q_tilde`` are q~ = Theta^T(theta_r)(q - q_r) (reference frame, q~_1 wrapped);
        ``cross`` is the coupling of Kanayama's V: (-sin(e_theta)/ky, -e_x).
        """
        th, X, Y = pose3(q, "q")
        thr, Xr, Yr = pose3(ref.q, "ref.q")
        if not math.isfinite(ref.v + ref.omega):
            raise ControllerError(f"ref.v = {ref.v!r}, ref.omega = {ref.omega!r} must be finite")
        p = self.params
        et = math.remainder(thr - th, 2.0 * math.pi)
        c, s = math.cos(th), math.sin(th)
        dx, dy = Xr - X, Yr - Y
        ex = c * dx + s * dy
        ey = -s * dx + c * dy
        vr, wr = ref.v, ref.omega
        set_ = math.sin(et)
        v_x = vr * math.cos(et) + p.kx * ex
        omega = wr + vr * (p.ky * ey + p.ktheta * set_)
        cr, sr = math.cos(thr), math.sin(thr)
        qt = (-et, cr * (X - Xr) + sr * (Y - Yr), -sr * (X - Xr) + cr * (Y - Yr))
        return KinematicCommand(
            omega=omega,
            v_x=v_x,
            Omega=0.0,
            q_tilde=qt,
            z=qt,
            x_d=(_NAN, _NAN, _NAN),
            xi=(_NAN, _NAN),
            z_s=_NAN,
            z_s_dot=_NAN,
            phi=(_NAN, _NAN, _NAN, _NAN),
            cross=(-set_ / p.ky, -ex),
        )
