"""The transverse law for N robots: :class:`TransverseBatch`, a
``controllers.laws.KinematicLawBatch``.

Each robot has its own gains, tuning and state; one kernel call (``kernels.compute_batch``) computes
every active robot's command, one (``kernels.advance_batch``) integrates their states.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .._checks import batch_array, params_tuple
from .._checks import finite as _finite
from .._checks import positive as _positive
from ..errors import ControllerError
from ..laws import N_CMD, STATUS_NONFINITE_COMMAND, STATUS_OK
from ..references import RefArrays
from .kernels import (
    ADVANCE_BAD_DTAU,
    LAST,
    PHI,
    PRM,
    STATE,
    STATUS_H_SINGULAR,
    STATUS_PHI,
    TUNING_ADAPTIVE,
    TUNING_CONSTANT,
    TUNING_GIVEN,
    advance_batch,
    compute_batch,
    last_records,
    state_records,
)
from .params import TransverseParams
from .tuning import (
    ZS_CHECK_MAX,
    AdaptiveTuning,
    ConstantTuning,
    Tuning,
    check_phi,
    check_tuning,
    check_tuning_cached,
)

__all__ = ["TransverseBatch"]

_BOOL, _INT32 = np.dtype(np.bool_), np.dtype(np.int32)


def _tuning_kind(tuning: Tuning) -> int:
    if type(tuning) is AdaptiveTuning:
        return TUNING_ADAPTIVE
    if type(tuning) is ConstantTuning:
        return TUNING_CONSTANT
    return TUNING_GIVEN


class TransverseBatch:
    """Proposition 2 (corrected) for N robots, each with its own gains, tuning and state.

    Args:
        params: one :class:`TransverseParams` per robot.
        tunings: one tuning per robot (None: :class:`AdaptiveTuning` with that robot's c11a, c11b,
            c22, the paper's (47), (48)); None for all.

    Raises:
        ControllerError: a tuning violating (32), (33) or leaving H singular for some xi
            (:func:`check_tuning`) on z_s in [min(zs0, eps), max(100 m, 2 zs0)] (z_s stays
            >= min(zs0, eps) from z_s'(0) = 0: the filter's impulse response is non-negative and
            its input is >= eps); the message names the robot.

    Attributes:
        n: number of robots.
        prm: (n,) the robots' parameters, records of ``kernels.PRM`` (read by the kernel).
        phix: (n,) Phi of the tunings evaluated in Python before each call (records of
            ``kernels.PHI``; the other robots' are not read).
        state: (n, 4) xi1, xi2 [-], z_s [m], z_s' [m/s] (the kernels read it as records of
            ``kernels.STATE``).
        last: (n, 4) the last command held by :meth:`advance`: Omega [rad/s], the filter's
            input [m], whether there is one, its heading error q~_1 [rad] (the branch the next
            command keeps; records of ``kernels.LAST`` for the kernels).
        info: (n, 4) the values of a robot's last failure (for :meth:`describe`).
    """

    def __init__(
        self,
        params: Sequence[TransverseParams],
        tunings: Sequence[Tuning | None] | None = None,
    ) -> None:
        params = params_tuple(params, TransverseParams)
        n = len(params)
        tunings = (None,) * n if tunings is None else tuple(tunings)
        if len(tunings) != n:
            raise ControllerError(
                f"tunings must have {n} entries (one per robot), got {len(tunings)}"
            )
        self.n = n
        self.params = params
        tun: list[Tuning] = []
        kinds: list[int] = []
        for i, (p, t) in enumerate(zip(params, tunings, strict=True)):
            t = AdaptiveTuning(p.c11a, p.c11b, p.c22) if t is None else t
            if not isinstance(t, Tuning):
                raise ControllerError(
                    f"tunings[{i}] must have evaluate(z_s), got {type(t).__name__}"
                )
            z_lo, z_hi = min(p.zs0, p.eps), max(ZS_CHECK_MAX, 2.0 * p.zs0)
            kinds.append(_tuning_kind(t))
            try:
                if kinds[-1] == TUNING_GIVEN:
                    check_tuning(t, z_lo, z_hi)
                else:
                    check_tuning_cached(t, z_lo, z_hi)  # type: ignore[arg-type]
            except ControllerError as exc:
                raise ControllerError(str(exc) if n == 1 else f"robot {i}: {exc}") from None
            tun.append(t)
        self.tunings = tuple(tun)
        self.prm = np.zeros(n, PRM)
        for i, (p, t, kind) in enumerate(zip(params, self.tunings, kinds, strict=True)):
            row = self.prm[i]
            row["K"] = p.K_matrix
            row["inv_T"] = 1.0 / p.T
            row["rho"], row["eps_s"], row["eps2"] = p.rho, p.eps_s, p.eps * p.eps
            row["kind"] = kind
            row["heading_hysteresis"] = p.heading_hysteresis
            if kind == TUNING_ADAPTIVE:
                row["c11a"], row["c11b"], row["c22"] = t.c11a, t.c11b, t.c22  # type: ignore[attr-defined]
            elif kind == TUNING_CONSTANT:
                row["phi1"], row["phi2"] = t.phi1, t.phi2  # type: ignore[attr-defined]
        self._given = np.array([i for i, k in enumerate(kinds) if k == TUNING_GIVEN], dtype=int)
        self.phix = np.zeros(n, PHI)
        self._init = np.array([[*p.xi0, p.zs0, 0.0] for p in params])
        self.state = np.empty((n, len(STATE.names)))
        self.last = np.zeros((n, len(LAST.names)))
        self.info = np.full((n, 4), np.nan)
        # the kernels' record views of state and last (the same memory)
        self._state = state_records(self.state)
        self._last = last_records(self.last)
        self.reset()

    def __getstate__(self) -> dict:
        # the record views are not copied: a copy (pickle, deepcopy) makes its own of its arrays
        d = self.__dict__.copy()
        del d["_state"], d["_last"]
        return d

    def __setstate__(self, d: dict) -> None:
        self.__dict__.update(d)
        self._state = state_records(self.state)
        self._last = last_records(self.last)

    def reset(self) -> None:
        """xi = xi0, z_s = zs0, z_s' = 0 for every robot; forget the last commands."""
        self.state[:] = self._init
        self.last[:] = 0.0

    def set_state(self, xi: np.ndarray, z_s: np.ndarray, z_s_dot: np.ndarray) -> None:
        """Set (xi (n, 2) [-], z_s (n,) [m], z_s' (n,) [m/s]); each |xi| must be 1 (to 1e-9) and
        is renormalised, z_s > 0. Forgets the last commands."""
        x = np.asarray(xi, dtype=float)
        zs = np.asarray(z_s, dtype=float)
        zsd = np.asarray(z_s_dot, dtype=float)
        if x.shape != (self.n, 2) or zs.shape != (self.n,) or zsd.shape != (self.n,):
            raise ControllerError(
                f"set_state needs xi ({self.n}, 2), z_s ({self.n},), z_s_dot ({self.n},), got "
                f"{x.shape}, {zs.shape}, {zsd.shape}"
            )
        for i in range(self.n):
            self.set_state_row(i, x[i], float(zs[i]), float(zsd[i]))

    def set_state_row(
        self, i: int, xi: Sequence[float] | np.ndarray, z_s: float, z_s_dot: float
    ) -> None:
        """Set robot i's (xi, z_s, z_s'); |xi| must be 1 (to 1e-9), z_s > 0. Forgets its command."""
        x = np.asarray(xi, dtype=float)
        if x.shape != (2,) or not np.all(np.isfinite(x)):
            raise ControllerError(f"xi must be 2 finite numbers, got {xi!r}")
        nrm = math.hypot(float(x[0]), float(x[1]))
        if abs(nrm - 1.0) > 1e-9:
            raise ControllerError(f"xi must have unit norm, got |xi| = {nrm!r}")
        zs = _positive("z_s", z_s)
        zsd = _finite("z_s_dot", z_s_dot)
        self.state[i] = (float(x[0]) / nrm, float(x[1]) / nrm, zs, zsd)
        self.last[i] = 0.0

    def _evaluate_given(self, active: np.ndarray) -> None:
        """Phi of the tunings evaluated in Python, for the active robots that have one."""
        for i in self._given.tolist():
            if active[i]:
                ev = self.tunings[i].evaluate(float(self.state[i, 2]))
                self.phix[i] = (ev.phi1, ev.phi2, ev.dphi1, ev.dphi2)

    def compute(
        self,
        q: np.ndarray,
        ref: RefArrays,
        active: np.ndarray,
        out: np.ndarray,
        status: np.ndarray,
    ) -> None:
        """Commands of the active robots (see ``controllers.laws.KinematicLawBatch.compute``).

        q (n, 3) world poses (theta may be unwrapped); ref uses q and dq; out (n, N_CMD), columns
        ``controllers.laws.CMD``; status (n,) int32: STATUS_OK or STATUS_PHI, STATUS_H_SINGULAR,
        STATUS_NONFINITE_COMMAND (:meth:`describe`). Inactive robots' rows are untouched.

        Raises:
            ControllerError: an argument of the wrong shape or dtype, or a non-finite q, ref.q or
                ref.dq of an active robot (naming the robot; nothing is computed then).
        """
        n = self.n
        batch_array("q", q, (n, 3))
        RefArrays.check(ref, n)
        batch_array("active", active, (n,), _BOOL)
        batch_array("out", out, (n, N_CMD))
        batch_array("status", status, (n,), _INT32)
        if self._given.size:
            self._evaluate_given(active)
        bad = compute_batch(
            q, ref.q, ref.dq, active, out, status, self._state, self.prm, self.phix, self._last,
            self.info,
        )  # fmt: skip
        if bad >= 0:
            for name, v in (("q", q[bad]), ("ref.q", ref.q[bad]), ("ref.dq", ref.dq[bad])):
                if not np.all(np.isfinite(v)):
                    raise ControllerError(f"robot {bad}: {name} must be finite, got {v.tolist()}")
            raise ControllerError(f"robot {bad}: q, ref.q, ref.dq must be finite")

    def advance(self, dtau: np.ndarray, active: np.ndarray) -> None:
        """Integrate the active robots' (xi, z_s, z_s') over dtau (n,) [s] (tau time) with their
        last commands held (see ``kernels.advance_one``).

        Raises:
            ControllerError: dtau of the wrong shape, or an active robot whose dtau is not finite
                and >= 0 or that has no command computed since the last reset / set_state
                (nothing is advanced then).
        """
        batch_array("dtau", dtau, (self.n,))
        batch_array("active", active, (self.n,), _BOOL)
        i, code = advance_batch(dtau, active, self._state, self.prm, self._last)
        if i >= 0:
            who = "" if self.n == 1 else f"robot {i}: "
            if code == ADVANCE_BAD_DTAU:
                raise ControllerError(f"{who}dtau must be finite and >= 0, got {float(dtau[i])!r}")
            raise ControllerError(f"{who}advance: no command computed since reset/set_state")

    def describe(self, code: int, i: int) -> str:
        """The one-line message of status ``code`` of robot i (what TransverseController raises)."""
        if code == STATUS_OK:
            return "ok"
        info = self.info[i].tolist()
        if code == STATUS_PHI:
            zs = info[0]
            try:
                check_phi(self.tunings[i].evaluate(zs), zs)
            except ControllerError as exc:
                return str(exc)
            return f"tuning: (32)-(33) violated at z_s = {zs!r}"
        if code == STATUS_H_SINGULAR:
            det_h, zs, x1, x2 = info
            return f"H is singular: det H = {det_h!r} at z_s = {zs!r}, xi = {(x1, x2)}"
        if code == STATUS_NONFINITE_COMMAND:
            return f"the kinematic law gave {np.array(info[:2])}"
        return f"unknown status {code}"
