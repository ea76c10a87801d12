"""The tracking law of Kanayama, Kimura, Miyazaki and Noguchi (1990) on the kinematic-law interface.

With the error in the robot's body frame
e = (e_x, e_y) = R^T(theta) (p_r - p) [m] and e_theta = theta_r - theta (wrapped) [rad]:

    v_x   = v_r cos e_theta + kx e_x,
    omega = omega_r + v_r (ky e_y + ktheta sin e_theta).

With V = (e_x^2 + e_y^2)/2 + (1 - cos e_theta)/ky the closed loop of the unicycle has
V' = -kx e_x^2 - (ktheta/ky) v_r sin^2 e_theta <= 0 (for v_r >= 0): it tracks a moving reference
(v_r > 0) but cannot stabilise a fixed point (v_r = 0). No oscillator: Omega = 0, advance is a
no-op, and the transverse diagnostics are NaN.

One formulation: the compiled per-robot ``_compute_one`` looped by :class:`KanayamaBatch`;
:class:`KanayamaController` is the single-robot API over a batch of one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._bind import bind_kernel
from ._checks import batch_array, params_tuple
from ._checks import positive as _positive
from ._jit import kernel
from ._pymath import py_remainder
from .errors import ControllerError
from .laws import CMD_START, N_CMD, STATUS_NONFINITE_COMMAND, STATUS_OK, KinematicCommand, pose3
from .references import RefArrays, RefSample

__all__ = ["STATUS_NONFINITE_COMMAND", "KanayamaBatch", "KanayamaController", "KanayamaParams"]

_NAN = math.nan
# the command row's columns (``controllers.laws.CMD``), compile-time constants of the kernel
_OMEGA, _V_X, _OMEGA_BIG = CMD_START["omega"], CMD_START["v_x"], CMD_START["Omega"]
_QT, _Z, _XD, _CROSS = CMD_START["q_tilde"], CMD_START["z"], CMD_START["x_d"], CMD_START["cross"]
_BOOL, _INT32 = np.dtype(np.bool_), np.dtype(np.int32)

#: A robot's gains, a record (the batch's ``prm`` is an (n,) array of it; the kernel reads
#: ``prm[i].kx``): units as :class:`KanayamaParams`.
PRM = np.dtype([("kx", np.float64), ("ky", np.float64), ("ktheta", np.float64)])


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
            object.__setattr__(self, name, _positive(name, getattr(self, name)))


@kernel
def _compute_one(i, q, rq, rv, romega, prm, out, info):  # type: ignore[no-untyped-def]
    """Kanayama's law for robot i: writes out[i] (columns CMD); returns the status."""
    th, X, Y = q[i, 0], q[i, 1], q[i, 2]
    thr, Xr, Yr = rq[i, 0], rq[i, 1], rq[i, 2]
    p = prm[i]
    kx, ky, ktheta = p.kx, p.ky, p.ktheta
    et = py_remainder(thr - th, 2.0 * math.pi)
    c, s = math.cos(th), math.sin(th)
    dx, dy = Xr - X, Yr - Y
    ex = c * dx + s * dy
    ey = -s * dx + c * dy
    vr, wr = rv[i], romega[i]
    set_ = math.sin(et)
    v_x = vr * math.cos(et) + kx * ex
    omega = wr + vr * (ky * ey + ktheta * set_)
    cr, sr = math.cos(thr), math.sin(thr)
    o = out[i]
    o[_OMEGA], o[_V_X], o[_OMEGA_BIG] = omega, v_x, 0.0
    e2, e3 = cr * (X - Xr) + sr * (Y - Yr), -sr * (X - Xr) + cr * (Y - Yr)
    o[_QT], o[_QT + 1], o[_QT + 2] = -et, e2, e3
    o[_Z], o[_Z + 1], o[_Z + 2] = -et, e2, e3  # z = q~ (no transverse function)
    for k in range(_XD, _CROSS):  # x_d, xi, z_s, z_s', phi: meaningless here
        o[k] = _NAN
    o[_CROSS], o[_CROSS + 1] = -set_ / ky, -ex
    if not math.isfinite(omega + v_x):
        info[i, 0], info[i, 1] = omega, v_x
        return STATUS_NONFINITE_COMMAND
    return STATUS_OK


@kernel
def _compute_batch(q, rq, rv, romega, active, out, status, prm, info):  # type: ignore[no-untyped-def]
    """_compute_one for every active robot; returns (-1, 0), or (robot, 1) for a non-finite q,
    (robot, 2) for a non-finite ref.q, (robot, 3) for non-finite ref.v, ref.omega (nothing is
    computed then)."""
    n = q.shape[0]
    for i in range(n):
        if active[i]:
            if not math.isfinite(q[i, 0] + q[i, 1] + q[i, 2]):
                return i, 1
            if not math.isfinite(rq[i, 0] + rq[i, 1] + rq[i, 2]):
                return i, 2
            if not math.isfinite(rv[i] + romega[i]):
                return i, 3
    for i in range(n):
        if active[i]:
            status[i] = _compute_one(i, q, rq, rv, romega, prm, out, info)
    return -1, 0


@kernel
def _check_dtau(dtau, active):  # type: ignore[no-untyped-def]
    """The first active robot whose dtau is not finite and >= 0, -1 if none."""
    for i in range(dtau.shape[0]):
        if active[i] and not (dtau[i] >= 0.0 and dtau[i] < math.inf):
            return i
    return -1


class KanayamaBatch:
    """Kanayama's law for N robots, each with its own gains (no internal state).

    Attributes:
        n: number of robots.
        prm: (n,) the robots' gains, records of ``PRM`` (kx [1/s], ky [1/m^2], ktheta [1/m]).
        info: (n, 2) the command of a robot whose command was not finite (for :meth:`describe`).
    """

    def __init__(self, params: Sequence[KanayamaParams]) -> None:
        params = params_tuple(params, KanayamaParams)
        self.n = len(params)
        self.params = params
        self.prm = np.array([(p.kx, p.ky, p.ktheta) for p in params], dtype=PRM)
        self.info = np.full((self.n, 2), np.nan)

    def reset(self) -> None:
        """Nothing to reset (the law has no internal state)."""

    def compute(
        self,
        q: np.ndarray,
        ref: RefArrays,
        active: np.ndarray,
        out: np.ndarray,
        status: np.ndarray,
    ) -> None:
        """Commands of the active robots (see ``controllers.laws.KinematicLawBatch.compute``).

        q (n, 3) world poses; ref uses q, v and omega; out (n, N_CMD): ``z`` and ``q_tilde`` are
        q~ = Theta^T(theta_r)(q - q_r) (reference frame, q~_1 wrapped), ``cross`` the coupling
        of Kanayama's V, (-sin(e_theta)/ky, -e_x); the transverse columns are NaN. status (n,)
        int32: STATUS_OK or STATUS_NONFINITE_COMMAND.

        Raises:
            ControllerError: an argument of the wrong shape or dtype, or non-finite inputs of an
                active robot (naming the robot; nothing is computed then).
        """
        n = self.n
        batch_array("q", q, (n, 3))
        RefArrays.check(ref, n)
        batch_array("active", active, (n,), _BOOL)
        batch_array("out", out, (n, N_CMD))
        batch_array("status", status, (n,), _INT32)
        i, code = _compute_batch(
            q, ref.q, ref.v, ref.omega, active, out, status, self.prm, self.info
        )
        if i >= 0:
            if code == 1:
                raise ControllerError(f"robot {i}: q must be finite, got {q[i].tolist()}")
            if code == 2:
                raise ControllerError(f"robot {i}: ref.q must be finite, got {ref.q[i].tolist()}")
            raise ControllerError(
                f"robot {i}: ref.v = {float(ref.v[i])!r}, ref.omega = {float(ref.omega[i])!r} "
                "must be finite"
            )

    def advance(self, dtau: np.ndarray, active: np.ndarray) -> None:
        """No internal state to integrate; dtau (n,) [s] is still checked (finite, >= 0)."""
        batch_array("dtau", dtau, (self.n,))
        batch_array("active", active, (self.n,), _BOOL)
        i = _check_dtau(dtau, active)
        if i >= 0:
            who = "" if self.n == 1 else f"robot {i}: "
            raise ControllerError(f"{who}dtau must be finite and >= 0, got {float(dtau[i])!r}")

    def describe(self, code: int, i: int) -> str:
        """The one-line message of status ``code`` of robot i."""
        if code == STATUS_OK:
            return "ok"
        if code == STATUS_NONFINITE_COMMAND:
            return f"the kinematic law gave {np.array(self.info[i])}"
        return f"unknown status {code}"


class KanayamaController:
    """Kanayama's law for one robot, with the interface of
    :class:`controllers.transverse.TransverseController` (a :class:`KanayamaBatch` of one)."""

    def __init__(self, params: KanayamaParams | None = None) -> None:
        self.params = KanayamaParams() if params is None else params
        self.batch = KanayamaBatch([self.params])  # checks params: one message for both APIs
        self._q = np.zeros((1, 3))
        self._ref = RefArrays.empty(1)
        self._active = np.ones(1, dtype=bool)
        self._out = np.zeros((1, N_CMD))
        self._status = np.zeros(1, dtype=np.int32)
        r = self._ref
        # the batch's kernel bound once to these one-row buffers
        self._compute = bind_kernel(
            _compute_batch, self._q, r.q, r.v, r.omega, self._active, self._out, self._status,
            self.batch.prm, self.batch.info,
        )  # fmt: skip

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
        self._q[0] = pose3(q, "q")
        self._ref.q[0] = pose3(ref.q, "ref.q")
        if not math.isfinite(ref.v + ref.omega):
            raise ControllerError(f"ref.v = {ref.v!r}, ref.omega = {ref.omega!r} must be finite")
        self._ref.v[0] = ref.v
        self._ref.omega[0] = ref.omega
        self._compute()
        return KinematicCommand.from_row(self._out[0])
