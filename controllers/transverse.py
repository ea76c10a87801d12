"""Proposition 2 of the paper with its corrections: transverse-function tracking with a tunable
oscillator and the adaptive tuning (45), (47), (48).

The law (derived in ``docs/derivation.md``), with every vector below of the form
(heading [rad], x [m], y [m]):

- error (corrected (18)): q~ = Theta^T(theta_r) (q - q_r), q~_1 wrapped to (-pi, pi];
- transverse function (25): x_d = (Phi1 xi, 1/2 xi^T Phi2 xi), oscillator (26) xi' = J xi Omega;
- auxiliary error (22): z = q~ o x_d^-1 = q~ - Theta(q~_1 - x_d1) x_d;
- dynamics (28): z' = Sigma H (eta*, Omega) + f_Phi + f_r + d, with the complete (31);
- control (corrected (34)):
  (eta*, Omega) = (Sigma H)^-1 (-K z - f_Phi - f_r - rho dbar f_s(dbar^T z)),
  so that z' = -K z + d - rho dbar f_s(dbar^T z) in closed loop;
- z_s filter (45): T^2 z_s'' + 2 T z_s' + z_s = sqrt(z_2^2 + z_3^2 + eps^2), and Phi_i = Phi_i(z_s),
  so Phi_i' = dPhi_i/dz_s z_s' is analytic.

Time: the law lives in the reference's time tau. The runner calls
``cmd = compute(q, ref.sample(tau))``, applies ``s * (cmd.omega, cmd.v_x)`` for a scale factor s
in (0, 1], then ``advance(s * dt)`` and ``tau += s * dt``; in tau the closed loop is the paper's.

``compute`` is written in plain float arithmetic for speed (a call costs microseconds); the same
law written with numpy matrices, equation by equation, is the reference implementation in
``tests/test_transverse.py`` and the two are compared there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from controllers._checks import finite as _finite
from controllers._checks import positive as _positive
from controllers.errors import ControllerError
from controllers.references import RefSample

__all__ = [
    "AdaptiveTuning",
    "ConstantTuning",
    "KinematicCommand",
    "KinematicLaw",
    "PhiEval",
    "TransverseController",
    "TransverseParams",
    "Tuning",
    "check_phi",
    "check_tuning",
    "det_h_on_circle",
]

_HALF_PI = 0.5 * math.pi
_TWO_PI = 2.0 * math.pi
_QUARTER_PI2 = _HALF_PI * _HALF_PI
#: |det H| below this is treated as singular (H is O(1) for admissible Phi).
DET_H_MIN = 1e-9
#: Upper end [m] of the z_s range over which a tuning is checked at construction.
ZS_CHECK_MAX = 100.0


# ------------------------------------------------------------------------------------------------
# Parameters
# ------------------------------------------------------------------------------------------------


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
        rho = _finite("rho", self.rho)
        if rho < 0.0:
            raise ControllerError(f"rho must be >= 0, got {rho!r}")
        object.__setattr__(self, "rho", rho)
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


# ------------------------------------------------------------------------------------------------
# Tunings Phi1(z_s), Phi2(z_s)
# ------------------------------------------------------------------------------------------------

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
        arg = self.c11a * z_s + self.c11b * z_s * z_s
        th = math.tanh(arg)
        p11 = _HALF_PI * th
        dp11 = _HALF_PI * (1.0 - th * th) * (self.c11a + 2.0 * self.c11b * z_s)
        p22 = self.c22 * z_s
        dp22 = self.c22
        q12 = 0.5 * p11 * p22
        dq12 = 0.5 * (dp11 * p22 + p11 * dp22)
        return PhiEval(
            (p11, 0.0, 0.0, p22),
            (0.0, q12, q12, 0.0),
            (dp11, 0.0, 0.0, dp22),
            (0.0, dq12, dq12, 0.0),
        )


@dataclass(frozen=True)
class ConstantTuning:
    """Constant Phi1, Phi2 (the classic transverse function with fixed size); derivatives zero.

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
    directly on det H at every call of ``compute``.

    Raises:
        ControllerError: naming the violated condition and the values.
    """
    p11, p12, p21, p22 = ev.phi1
    q11, q12, q21, q22 = ev.phi2
    if not math.isfinite(sum(ev.phi1) + sum(ev.phi2) + sum(ev.dphi1) + sum(ev.dphi2)):
        raise ControllerError(f"tuning: Phi or dPhi/dz_s not finite at z_s = {z_s!r}: {ev}")
    where = f"at z_s = {z_s:.6g} m"
    if math.hypot(p11, p12) > _HALF_PI:
        raise ControllerError(
            f"tuning (32): |(1phi11, 1phi12)| = {math.hypot(p11, p12)} > pi/2 {where}"
        )
    if not p21 >= 0.0:
        raise ControllerError(f"tuning (32): 1phi21 = {p21} must be >= 0 {where}")
    if not p22 > 0.0:
        raise ControllerError(f"tuning (32): 1phi22 = {p22} must be > 0 {where}")
    if q11 != 0.0:
        raise ControllerError(f"tuning (33): 2phi11 = {q11} must be 0 {where}")
    if q12 != q21:
        raise ControllerError(f"tuning (33): 2phi12 = {q12} must equal 2phi21 = {q21} {where}")
    if not q12 < p11 * p22:
        raise ControllerError(
            f"tuning (33): 2phi12 = {q12} must be < 1phi11 1phi22 = {p11 * p22} {where}"
        )
    if not q22 >= 0.0:
        raise ControllerError(f"tuning (33): 2phi22 = {q22} must be >= 0 {where}")


def det_h_on_circle(ev: PhiEval, n: int = 720) -> np.ndarray:
    """det H (30) for xi = (cos a, sin a) at n angles a in [0, 2 pi), shape (n,).

    det H = n_2 sin(x_d1) - n_3 cos(x_d1) with (n_1, n_2) = Phi1 J xi, n_3 = xi^T Phi2 J xi.
    """
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    x1, x2 = np.cos(a), np.sin(a)
    p11, p12, p21, p22 = ev.phi1
    q11, q12, q21, q22 = ev.phi2
    xd1 = p11 * x1 + p12 * x2
    n2 = -p21 * x2 + p22 * x1
    n3 = x1 * (-q11 * x2 + q12 * x1) + x2 * (-q21 * x2 + q22 * x1)
    return n2 * np.sin(xd1) - n3 * np.cos(xd1)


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


# ------------------------------------------------------------------------------------------------
# The command and the law
# ------------------------------------------------------------------------------------------------


class KinematicCommand:
    """What a kinematic law returns for one pose and reference sample (read-only).

    Attributes:
        omega: commanded yaw rate omega [rad/s] (tau time; the runner scales it).
        v_x: commanded forward speed v_x [m/s], body x (tau time).
        Omega: oscillator frequency [rad/s] (0 for laws without an oscillator).
        q_tilde: q~ = Theta^T(theta_r)(q - q_r), q~_1 wrapped (rad, m, m), reference frame, (3,).
        z: auxiliary error z of (22) (rad, m, m), (3,); equals q_tilde for laws without x_d.
        x_d: transverse function x_d (25) (rad, m, m), (3,); NaN where meaningless.
        xi: oscillator state xi [-], (2,); NaN where meaningless.
        z_s: filtered error z_s [m] of (45); NaN where meaningless.
        z_s_dot: z_s' [m/s]; NaN where meaningless.
        phi: (1phi11, 1phi22, 2phi12, 2phi22); NaN where meaningless.
        cross: the coupling c (2,) such that, with eta = (omega, v_x) + e, the law's Lyapunov
            function V gains c^T e in V'; for the transverse law c = (Sigma H)[:, :2]^T z.

    The array attributes are built on access (a fresh array each time) from stored floats, so a
    call of ``compute`` does not pay for diagnostics nobody reads.
    """

    __slots__ = (
        "Omega",
        "_cross",
        "_qt",
        "_xd",
        "_xi",
        "_z",
        "omega",
        "phi",
        "v_x",
        "z_s",
        "z_s_dot",
    )

    def __init__(
        self,
        omega: float,
        v_x: float,
        Omega: float,
        q_tilde: tuple[float, float, float],
        z: tuple[float, float, float],
        x_d: tuple[float, float, float],
        xi: tuple[float, float],
        z_s: float,
        z_s_dot: float,
        phi: tuple[float, float, float, float],
        cross: tuple[float, float],
    ) -> None:
        self.omega = omega
        self.v_x = v_x
        self.Omega = Omega
        self._qt = q_tilde
        self._z = z
        self._xd = x_d
        self._xi = xi
        self.z_s = z_s
        self.z_s_dot = z_s_dot
        self.phi = phi
        self._cross = cross

    @property
    def q_tilde(self) -> np.ndarray:
        """q~ (rad, m, m), reference frame, (3,)."""
        return np.array(self._qt)

    @property
    def z(self) -> np.ndarray:
        """z of (22) (rad, m, m), (3,)."""
        return np.array(self._z)

    @property
    def x_d(self) -> np.ndarray:
        """x_d of (25) (rad, m, m), (3,)."""
        return np.array(self._xd)

    @property
    def xi(self) -> np.ndarray:
        """Oscillator state xi [-], (2,)."""
        return np.array(self._xi)

    @property
    def cross(self) -> np.ndarray:
        """Coupling (Sigma H)[:, :2]^T z, (2,): [rad, m] per [rad/s, m/s] of velocity error."""
        return np.array(self._cross)

    def __repr__(self) -> str:
        return (
            f"KinematicCommand(omega={self.omega!r}, v_x={self.v_x!r}, Omega={self.Omega!r}, "
            f"z={self._z!r}, z_s={self.z_s!r})"
        )


@runtime_checkable
class KinematicLaw(Protocol):
    """The interface the runner drives: compute at the reference time, advance by d tau."""

    def reset(self) -> None:
        """Return to the initial internal state."""
        ...

    def compute(self, q: np.ndarray, ref: RefSample) -> KinematicCommand:
        """The command for pose q (theta [rad], X [m], Y [m]) (world) and one reference sample."""
        ...

    def advance(self, dtau: float) -> None:
        """Integrate the internal state over d tau [s] with the last computed command."""
        ...


def pose3(q: object, name: str = "q") -> tuple[float, float, float]:
    """Three finite floats from a (3,) pose; ControllerError naming ``name`` otherwise."""
    try:
        a, b, c = q.tolist() if isinstance(q, np.ndarray) else q  # type: ignore[attr-defined]
        ok = math.isfinite(a + b + c)
    except (TypeError, ValueError):
        raise ControllerError(f"{name} must be 3 numbers, got {q!r}") from None
    if not ok:
        raise ControllerError(f"{name} must be finite, got {q!r}")
    return a, b, c


class TransverseController:
    """Proposition 2 (corrected) with a tuning Phi(z_s) and the z_s filter (45).

    Args:
        params: gains and initial oscillator/filter state.
        tuning: Phi1, Phi2 as functions of z_s; default :class:`AdaptiveTuning` with the
            params' c11a, c11b, c22 (the paper's (47), (48)).

    Raises:
        ControllerError: if the tuning violates (32), (33) or leaves H singular for some xi
            (:func:`check_tuning`) on z_s in [min(zs0, eps), 100 m]
            (z_s stays >= min(zs0, eps) from z_s'(0) = 0: the filter's impulse response is
            non-negative and its input is >= eps).
    """

    def __init__(self, params: TransverseParams | None = None, tuning: Tuning | None = None):
        self.params = TransverseParams() if params is None else params
        if not isinstance(self.params, TransverseParams):
            raise ControllerError(f"params must be TransverseParams, got {type(params).__name__}")
        p = self.params
        self.tuning: Tuning = AdaptiveTuning(p.c11a, p.c11b, p.c22) if tuning is None else tuning
        if not isinstance(self.tuning, Tuning):
            raise ControllerError(f"tuning must have evaluate(z_s), got {type(tuning).__name__}")
        check_tuning(self.tuning, min(p.zs0, p.eps), max(ZS_CHECK_MAX, 2.0 * p.zs0))
        self._k = tuple(float(x) for x in p.K_matrix.ravel())
        self._inv_T = 1.0 / p.T
        self._rho, self._eps_s, self._eps2 = p.rho, p.eps_s, p.eps * p.eps
        self._adaptive = (
            (self.tuning.c11a, self.tuning.c11b, self.tuning.c22)
            if type(self.tuning) is AdaptiveTuning
            else None
        )
        self.reset()

    # -- state ---------------------------------------------------------------------------------

    def reset(self) -> None:
        """xi = xi0, z_s = zs0, z_s' = 0; forget the last command."""
        p = self.params
        self._xi1, self._xi2 = p.xi0
        self._zs = p.zs0
        self._zsd = 0.0
        self._last: tuple[float, float] | None = None  # (Omega, filter input) of the last compute

    @property
    def state(self) -> tuple[np.ndarray, float, float]:
        """(xi [-] (2,), z_s [m], z_s' [m/s])."""
        return np.array([self._xi1, self._xi2]), self._zs, self._zsd

    def set_state(self, xi: Sequence[float] | np.ndarray, z_s: float, z_s_dot: float) -> None:
        """Set (xi, z_s, z_s'); |xi| must be 1 (to 1e-9), z_s > 0. Forgets the last command."""
        x = np.asarray(xi, dtype=float)
        if x.shape != (2,) or not np.all(np.isfinite(x)):
            raise ControllerError(f"xi must be 2 finite numbers, got {xi!r}")
        n = math.hypot(float(x[0]), float(x[1]))
        if abs(n - 1.0) > 1e-9:
            raise ControllerError(f"xi must have unit norm, got |xi| = {n!r}")
        zs = _positive("z_s", z_s)
        zsd = _finite("z_s_dot", z_s_dot)
        self._xi1, self._xi2 = float(x[0]) / n, float(x[1]) / n
        self._zs, self._zsd = zs, zsd
        self._last = None

    # -- the law -------------------------------------------------------------------------------

    def compute(self, q: np.ndarray, ref: RefSample) -> KinematicCommand:
        """The command of the corrected (34) for pose q and reference sample ref.

        Args:
            q: pose (theta [rad], X [m], Y [m]), world frame; theta may be unwrapped.
            ref: reference sample; uses ref.q and ref.dq (world frame).

        Returns:
            The command (omega, v_x, Omega) and the diagnostics (see :class:`KinematicCommand`).
            The internal state (xi, z_s, z_s') is not changed; the command is remembered for
            :meth:`advance`.

        Raises:
            ControllerError: non-finite input, Phi(z_s) violating (32)-(33), or H singular.
        """
        try:
            th, X, Y = q.tolist() if type(q) is np.ndarray else q  # type: ignore[attr-defined]
            thr, Xr, Yr = ref.q.tolist()
            wr, Xrd, Yrd = ref.dq.tolist()
            ok = math.isfinite(th + X + Y + thr + Xr + Yr + wr + Xrd + Yrd)
        except (TypeError, ValueError, AttributeError):
            ok = False
        if not ok:  # name the culprit
            pose3(q, "q")
            pose3(getattr(ref, "q", None), "ref.q")
            pose3(getattr(ref, "dq", None), "ref.dq")
            raise ControllerError("q, ref.q, ref.dq must be finite (3,) vectors")
        x1, x2 = self._xi1, self._xi2
        zs, zsd = self._zs, self._zsd
        ad = self._adaptive
        if ad is not None:  # (47), (48) inline (same values as AdaptiveTuning.evaluate)
            c11a, c11b, c22 = ad
            tz = math.tanh(c11a * zs + c11b * zs * zs)
            p11 = _HALF_PI * tz
            p22 = c22 * zs
            dp11 = _HALF_PI * (1.0 - tz * tz) * (c11a + 2.0 * c11b * zs)
            dp22 = c22
            q12 = q21 = 0.5 * p11 * p22
            dq12 = dq21 = 0.5 * (dp11 * p22 + p11 * dp22)
            p12 = p21 = q11 = q22 = dp12 = dp21 = dq11 = dq22 = 0.0
            if not zs > 0.0:  # (32)-(33) hold for (47)-(48) exactly when z_s > 0
                check_phi(self.tuning.evaluate(zs), zs)
        else:
            ev = self.tuning.evaluate(zs)
            p11, p12, p21, p22 = ev.phi1
            q11, q12, q21, q22 = ev.phi2
            dp11, dp12, dp21, dp22 = ev.dphi1
            dq11, dq12, dq21, dq22 = ev.dphi2
            # (32), (33) fast; check_phi names the failure
            if not (
                p11 * p11 + p12 * p12 <= _QUARTER_PI2
                and p21 >= 0.0
                and p22 > 0.0
                and q11 == 0.0
                and q12 == q21
                and q12 < p11 * p22
                and q22 >= 0.0
                and math.isfinite(dp11 + dp12 + dp21 + dp22 + dq11 + dq12 + dq21 + dq22)
            ):
                check_phi(ev, zs)

        # q~ (corrected (18)), q~_1 wrapped
        e1 = math.remainder(th - thr, _TWO_PI)  # (-pi, pi] up to the sign at exactly +-pi
        if e1 == -math.pi:
            e1 = math.pi
        cr, sr = math.cos(thr), math.sin(thr)
        dx, dy = X - Xr, Y - Yr
        e2 = cr * dx + sr * dy
        e3 = -sr * dx + cr * dy

        # x_d (25)
        xd1 = p11 * x1 + p12 * x2
        xd2 = p21 * x1 + p22 * x2
        xd3 = 0.5 * (x1 * (q11 * x1 + q12 * x2) + x2 * (q21 * x1 + q22 * x2))

        # z (22)
        z1 = e1 - xd1
        cz, sz = math.cos(z1), math.sin(z1)
        z2 = e2 - (cz * xd2 - sz * xd3)
        z3 = e3 - (sz * xd2 + cz * xd3)

        # R(z1) J (xd2, xd3) = (g2, g3); Sigma = [[1, 0], [-(g2, g3), R(z1)]] (29)
        g2 = -cz * xd3 - sz * xd2
        g3 = -sz * xd3 + cz * xd2
        # H = [S(x_d), -N], N = (Phi1 J xi, xi^T Phi2 J xi) (30), Phi2 symmetric by (33)
        jx1, jx2 = -x2, x1
        n1 = p11 * jx1 + p12 * jx2
        n2 = p21 * jx1 + p22 * jx2
        n3 = x1 * (q11 * jx1 + q12 * jx2) + x2 * (q21 * jx1 + q22 * jx2)
        ca, sa = math.cos(xd1), math.sin(xd1)
        det_h = n2 * sa - ca * n3
        if not abs(det_h) >= DET_H_MIN:
            raise ControllerError(
                f"H is singular: det H = {det_h!r} at z_s = {zs!r}, xi = {(x1, x2)}"
            )

        # f_Phi (31, corrected): x_d's rate from Phi' = dPhi/dz_s z_s'
        a1 = (dp11 * x1 + dp12 * x2) * zsd
        a2 = (dp21 * x1 + dp22 * x2) * zsd
        a3 = 0.5 * (x1 * (dq11 * x1 + dq12 * x2) + x2 * (dq21 * x1 + dq22 * x2)) * zsd
        i2 = -xd3 * a1 - a2
        i3 = xd2 * a1 - a3
        fp1 = -a1
        fp2 = cz * i2 - sz * i3
        fp3 = sz * i2 + cz * i3

        # f_r = f_d + dTheta(z1) x_d omega_r (20), (23)
        vr2 = cr * Xrd + sr * Yrd
        vr3 = -sr * Xrd + cr * Yrd
        fr1 = -wr
        fr2 = e3 * wr - vr2 + g2 * wr
        fr3 = -e2 * wr - vr3 + g3 * wr

        # robust term rho dbar f_s(dbar^T z) (36), dbar = (0, -sin q~1, cos q~1)
        c1, s1 = math.cos(e1), math.sin(e1)
        y = -s1 * z2 + c1 * z3
        rho = self._rho
        fs = rho * y / (rho * abs(y) + self._eps_s)
        rb2 = -rho * s1 * fs
        rb3 = rho * c1 * fs

        k = self._k
        r1 = -(k[0] * z1 + k[1] * z2 + k[2] * z3) - fp1 - fr1
        r2 = -(k[3] * z1 + k[4] * z2 + k[5] * z3) - fp2 - fr2 - rb2
        r3 = -(k[6] * z1 + k[7] * z2 + k[8] * z3) - fp3 - fr3 - rb3

        # Sigma^-1: w1 = r1, (w2, w3) = R^T(z1) ((r2, r3) + (g2, g3) r1)
        t2 = r2 + g2 * r1
        t3 = r3 + g3 * r1
        w2 = cz * t2 + sz * t3
        w3 = -sz * t2 + cz * t3
        # H^-1: [[ca, -n2], [sa, -n3]] (v, Omega) = (w2, w3); omega = w1 + n1 Omega
        v_x = (-n3 * w2 + n2 * w3) / det_h
        Om = (ca * w3 - sa * w2) / det_h
        omega = r1 + n1 * Om

        us = math.sqrt(z2 * z2 + z3 * z3 + self._eps2)
        self._last = (Om, us)
        return KinematicCommand(  # positional: omega, v_x, Omega, q_tilde, z, x_d, xi, ...
            omega,
            v_x,
            Om,
            (e1, e2, e3),
            (z1, z2, z3),
            (xd1, xd2, xd3),
            (x1, x2),
            zs,
            zsd,
            (p11, p22, q12, q22),
            (z1 - g2 * z2 - g3 * z3, c1 * z2 + s1 * z3),
        )

    def advance(self, dtau: float) -> None:
        """Integrate (xi, z_s, z_s') over dtau [s] (tau time) with the last command held.

        xi is rotated exactly by Omega dtau (|xi| = 1 kept); the filter (45) is integrated exactly
        for its input sqrt(z_2^2 + z_3^2 + eps^2) held constant.

        Raises:
            ControllerError: if dtau is not finite and >= 0, or no command was computed since the
                last reset / set_state.
        """
        if not (dtau >= 0.0 and dtau < math.inf):
            raise ControllerError(f"dtau must be finite and >= 0, got {dtau!r}")
        if self._last is None:
            raise ControllerError("advance: no command computed since reset/set_state")
        Om, us = self._last
        ang = Om * dtau
        c, s = math.cos(ang), math.sin(ang)
        x1, x2 = self._xi1, self._xi2
        x1, x2 = c * x1 - s * x2, s * x1 + c * x2
        n = math.hypot(x1, x2)
        self._xi1, self._xi2 = x1 / n, x2 / n
        # critically damped filter, e = z_s - u: e(t) = (e0 + (e0' + e0/T) t) exp(-t/T)
        it = self._inv_T
        e0 = self._zs - us
        b = self._zsd + e0 * it
        ex = math.exp(-dtau * it)
        self._zs = us + (e0 + b * dtau) * ex
        self._zsd = (self._zsd - b * dtau * it) * ex
