"""The gains of Proposition 2 and of the tuning (45), (47), (48), checked:
:class:`TransverseParams`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._checks import nonnegative as _nonnegative
from .._checks import positive as _positive
from ..errors import ControllerError

__all__ = ["TransverseParams", "gain_matrix"]


def gain_matrix(K: Sequence[float] | np.ndarray) -> np.ndarray:
    """The 3x3 gain matrix from 3 numbers (its diagonal) or 9 (row-major) or a 3x3 array."""
    a = np.asarray(K, dtype=float)
    if a.shape == (3,):
        return np.diag(a)
    if a.shape in ((9,), (3, 3)):
        return a.reshape(3, 3).copy()
    raise ControllerError(f"K must have 3 (diagonal) or 9 (row-major 3x3) entries, got {a.shape}")


@dataclass(frozen=True)
class TransverseParams:
    """Gains of Proposition 2 and of the tuning (45), (47), (48); defaults are the paper's Sec. IV.

    Attributes:
        K: gain K [1/s]: 3 numbers (its diagonal) or 9 (row-major 3x3). -K must be Hurwitz and
            K + K^T positive definite (the proof's (40) uses z^T K z >= lambda |z|^2).
        eps_s: smoothing of sgn in f_s (36) [m^2/s] (> 0).
        rho: robust gain rho of (34), (35), an upper bound of |v_y| [m/s] (>= 0).
        T: time constant of the z_s filter (45) [s] (> 0).
        zs0: z_s(0) [m] (> 0); z_s'(0) = 0.
        eps: epsilon of (45) [m] (> 0), the floor of the filter's input.
        c11a: tuning (47) [1/m] (> 0).
        c11b: tuning (47) [1/m^2] (> 0).
        c22: tuning (47) [-] (> 0).
        xi0: oscillator initial state xi(0) [-], |xi0| = 1.
        heading_hysteresis: hysteresis of the heading error's wrap at +-pi [rad], in [0, pi):
            q~_1 keeps the branch of the last command until |q~_1| = pi + heading_hysteresis
            (``kernels.heading_branch``). 0 is the plain wrap to (-pi, pi], a switching surface
            where a robot facing away from its reference can wag in place. The default pi/2
            bounds |x_d1| (by (32)), so a jump of the wrap never raises |z|: the bounds of
            Sec. 6 of docs/derivation.md hold across it. Not in the paper (its analysis takes
            q~_1 in R); a run whose heading error never crosses +-pi is the same, bit for bit,
            whatever the value.
    """

    K: tuple[float, ...] = (1.0, 1.0, 1.0)
    eps_s: float = 0.05
    rho: float = 0.2
    T: float = 1.5
    zs0: float = 1.0
    eps: float = 0.08
    c11a: float = 0.75
    c11b: float = 6.0
    c22: float = 1.0
    xi0: tuple[float, float] = (-1.0, 0.0)
    heading_hysteresis: float = 0.5 * math.pi

    def __post_init__(self) -> None:
        k = gain_matrix(self.K)
        if not np.all(np.isfinite(k)):
            raise ControllerError(f"K must be finite, got {list(self.K)}")
        object.__setattr__(self, "K", tuple(float(x) for x in np.asarray(self.K).ravel()))
        eig = np.linalg.eigvals(-k)
        if not np.all(eig.real < 0.0):
            raise ControllerError(f"K: -K must be Hurwitz, eigenvalues of -K are {eig.tolist()}")
        lam = float(np.linalg.eigvalsh(0.5 * (k + k.T)).min())
        if lam <= 0.0:
            raise ControllerError(
                f"K: (K + K^T)/2 must be positive definite (the bound (40)), min eigenvalue {lam}"
            )
        for name in ("eps_s", "T", "zs0", "eps", "c11a", "c11b", "c22"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        object.__setattr__(self, "rho", _nonnegative("rho", self.rho))
        h = _nonnegative("heading_hysteresis", self.heading_hysteresis)
        if not h < math.pi:
            raise ControllerError(f"heading_hysteresis must be < pi [rad], got {h!r}")
        object.__setattr__(self, "heading_hysteresis", h)
        xi = np.asarray(self.xi0, dtype=float)
        if xi.shape != (2,) or not np.all(np.isfinite(xi)):
            raise ControllerError(f"xi0 must be 2 finite numbers, got {self.xi0!r}")
        if abs(math.hypot(*xi) - 1.0) > 1e-9:
            raise ControllerError(f"xi0 must have unit norm, got |xi0| = {math.hypot(*xi)!r}")
        object.__setattr__(self, "xi0", (float(xi[0]), float(xi[1])))

    @property
    def K_matrix(self) -> np.ndarray:
        """K as a 3x3 array [1/s]."""
        return gain_matrix(self.K)

    @property
    def lam(self) -> float:
        """lambda of (40): the smallest eigenvalue of (K + K^T)/2 [1/s]."""
        k = self.K_matrix
        return float(np.linalg.eigvalsh(0.5 * (k + k.T)).min())

    @property
    def eps2(self) -> float:
        """Steady-state bound on |z| [-]: sqrt(eps_s / lambda).

        From V = |z|^2 / 2 and (40), V' <= -2 lambda V + eps_s, so |z|^2 -> <= eps_s / lambda. (The
        paper's (42) prints sqrt(eps_s / (2 lambda)), the bound on sqrt(V), not on |z|.)
        """
        return math.sqrt(self.eps_s / self.lam)
