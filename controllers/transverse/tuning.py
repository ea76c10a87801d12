"""The tunings Phi1(z_s), Phi2(z_s) of the transverse function and their checks: (32)-(33) and an
invertible H (30) on a range of z_s.

:class:`AdaptiveTuning` (the paper's (47), (48)) and :class:`ConstantTuning` run inside the law's
kernel; any other :class:`Tuning` is evaluated in Python per robot and its Phi fed to the same
kernel. The conditions and det H are the kernel's own (``kernels.phi_violation``,
``kernels.h_terms``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from .._checks import positive as _positive
from ..errors import ControllerError
from .kernels import (
    DET_H_MIN,
    PHI2_11,
    PHI2_12,
    PHI2_22,
    PHI2_SYM,
    PHI_21,
    PHI_22,
    PHI_NONFINITE,
    PHI_NORM,
    adaptive_phi,
    det_h_circle,
    phi_violation,
)

__all__ = [
    "ZS_CHECK_MAX",
    "AdaptiveTuning",
    "ConstantTuning",
    "PhiEval",
    "Tuning",
    "check_phi",
    "check_tuning",
    "det_h_on_circle",
]

#: Upper end [m] of the z_s range over which a tuning is checked at construction.
ZS_CHECK_MAX = 100.0

Quad = tuple[float, float, float, float]


class PhiEval(NamedTuple):
    """Phi1, Phi2 and their derivatives w.r.t. z_s at one z_s; each row-major (11, 12, 21, 22).

    Attributes:
        phi1: (1phi11, 1phi12, 1phi21, 1phi22) [-].
        phi2: (2phi11, 2phi12, 2phi21, 2phi22) [1/m].
        dphi1: d phi1 / d z_s [1/m].
        dphi2: d phi2 / d z_s [1/m^2].
    """

    phi1: Quad
    phi2: Quad
    dphi1: Quad
    dphi2: Quad


@runtime_checkable
class Tuning(Protocol):
    """A map z_s [m] -> Phi1, Phi2 and their z_s-derivatives (a :class:`PhiEval`)."""

    def evaluate(self, z_s: float) -> PhiEval:
        """Phi1, Phi2, dPhi1/dz_s, dPhi2/dz_s at z_s [m]."""
        ...


@dataclass(frozen=True)
class AdaptiveTuning:
    """The paper's tuning (47), (48):

    1phi11 = pi/2 tanh(c11a z_s + c11b z_s^2), 1phi22 = c22 z_s, 1phi12 = 1phi21 = 0,
    2phi12 = 2phi21 = 1phi11 1phi22 / 2, 2phi11 = 2phi22 = 0.

    It runs inside the law's kernel (the same compiled function as :meth:`evaluate`).

    Attributes: c11a [1/m], c11b [1/m^2], c22 [-], all > 0.
    """

    c11a: float = 0.75
    c11b: float = 6.0
    c22: float = 1.0

    def __post_init__(self) -> None:
        for name in ("c11a", "c11b", "c22"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))

    def evaluate(self, z_s: float) -> PhiEval:
        """Phi1, Phi2 and their derivatives at z_s [m]."""
        p11, p22, dp11, dp22, q12, dq12 = adaptive_phi(self.c11a, self.c11b, self.c22, float(z_s))
        return PhiEval(
            (p11, 0.0, 0.0, p22),
            (0.0, q12, q12, 0.0),
            (dp11, 0.0, 0.0, dp22),
            (0.0, dq12, dq12, 0.0),
        )


@dataclass(frozen=True)
class ConstantTuning:
    """Constant Phi1, Phi2 (the classic transverse function with fixed size); derivatives zero.

    It runs inside the law's kernel.

    Attributes:
        phi1: (1phi11, 1phi12, 1phi21, 1phi22) [-], row-major.
        phi2: (2phi11, 2phi12, 2phi21, 2phi22) [1/m], row-major.
    """

    phi1: Quad = (1.0, 0.0, 0.0, 0.2)
    phi2: Quad = (0.0, 0.1, 0.1, 0.0)

    def __post_init__(self) -> None:
        for name in ("phi1", "phi2"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != (4,) or not np.all(np.isfinite(a)):
                raise ControllerError(f"{name} must be 4 finite numbers, got {getattr(self, name)}")
            object.__setattr__(self, name, tuple(float(x) for x in a))

    def evaluate(self, z_s: float) -> PhiEval:
        """Phi1, Phi2 (constant) and zero derivatives."""
        zero = (0.0, 0.0, 0.0, 0.0)
        return PhiEval(self.phi1, self.phi2, zero, zero)


def check_phi(ev: PhiEval, z_s: float) -> None:
    """Check the conditions (32), (33) on Phi1, Phi2 at one z_s [m].

    The strict bound |(1phi11, 1phi12)| < pi/2 is checked as <= pi/2: tanh in (47) rounds to
    exactly 1 for c11a z_s + c11b z_s^2 > 18.4 (z_s > 1.7 m with the paper's gains), although
    analytically it stays below 1; the invertibility of H, which (32)-(33) are for, is then checked
    directly on det H at every call of ``compute``. The conditions are the law kernel's own, written
    once (``kernels.phi_violation``).

    Raises:
        ControllerError: naming the violated condition and the values.
    """
    p11, p12, p21, p22 = ev.phi1
    q11, q12, q21, q22 = ev.phi2
    try:
        total = sum(ev.phi1) + sum(ev.phi2) + sum(ev.dphi1) + sum(ev.dphi2)
        code = phi_violation(*(float(x) for x in (p11, p12, p21, p22, q11, q12, q21, q22, total)))
    except (TypeError, ValueError):
        code = PHI_NONFINITE
    if code == 0:
        return
    if code == PHI_NONFINITE:
        raise ControllerError(f"tuning: Phi or dPhi/dz_s not finite at z_s = {z_s!r}: {ev}")
    where = f"at z_s = {z_s:.6g} m"
    msg = {
        PHI_NORM: f"tuning (32): |(1phi11, 1phi12)| = {math.hypot(p11, p12)} > pi/2 {where}",
        PHI_21: f"tuning (32): 1phi21 = {p21} must be >= 0 {where}",
        PHI_22: f"tuning (32): 1phi22 = {p22} must be > 0 {where}",
        PHI2_11: f"tuning (33): 2phi11 = {q11} must be 0 {where}",
        PHI2_SYM: f"tuning (33): 2phi12 = {q12} must equal 2phi21 = {q21} {where}",
        PHI2_12: f"tuning (33): 2phi12 = {q12} must be < 1phi11 1phi22 = {p11 * p22} {where}",
        PHI2_22: f"tuning (33): 2phi22 = {q22} must be >= 0 {where}",
    }[code]
    raise ControllerError(msg)


def det_h_on_circle(ev: PhiEval, n: int = 720) -> np.ndarray:
    """det H (30) for xi = (cos a, sin a) at n angles a in [0, 2 pi), shape (n,).

    det H = n_2 sin(x_d1) - n_3 cos(x_d1) with (n_1, n_2) = Phi1 J xi, n_3 = xi^T Phi2 J xi (the
    law kernel's own formula).
    """
    return det_h_circle(np.array([*ev.phi1, *ev.phi2], dtype=float), int(n))


def check_tuning(tuning: Tuning, z_lo: float, z_hi: float, n: int = 400) -> None:
    """Check (32), (33) and that det H keeps one sign (|det H| >= DET_H_MIN) for every xi on the
    unit circle, at n log-spaced z_s in [z_lo, z_hi] [m].

    The printed (32)-(33) are not sufficient for an invertible H: e.g. 1phi12, 1phi21 or 2phi22
    non-zero, or 2phi12 <= 0, admit xi where det H = 0 (see docs/derivation.md). det H > 0 is
    proven for Phi1 = diag(1phi11, 1phi22), 0 < 1phi11 < pi/2, 1phi22 > 0,
    Phi2 = [[0, 2phi12], [2phi12, 0]], 0 < 2phi12 < 1phi11 1phi22, which contains (47)-(48).

    Raises:
        ControllerError: naming the condition and the z_s where it fails.
    """
    for zs in np.geomspace(z_lo, z_hi, n).tolist():
        ev = tuning.evaluate(zs)
        check_phi(ev, zs)
        d = det_h_on_circle(ev)
        lo, hi = float(d.min()), float(d.max())
        if not (lo >= DET_H_MIN or hi <= -DET_H_MIN):
            raise ControllerError(
                f"tuning: H singular for some xi at z_s = {zs:.6g} m (det H ranges over "
                f"[{lo:.3g}, {hi:.3g}] on |xi| = 1); (32)-(33) alone do not make H invertible"
            )


@functools.lru_cache(maxsize=256)
def check_tuning_cached(tuning: AdaptiveTuning | ConstantTuning, z_lo: float, z_hi: float) -> None:
    """:func:`check_tuning` once per (frozen, hashable) built-in tuning and z_s range."""
    check_tuning(tuning, z_lo, z_hi)
