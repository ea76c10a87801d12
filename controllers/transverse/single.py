"""The transverse law for one robot: :class:`TransverseController`, a :class:`TransverseBatch` of
one (the same kernel, the same bits)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .._bind import bind_kernel
from ..errors import ControllerError
from ..laws import N_CMD, STATUS_NONFINITE_COMMAND, STATUS_OK, KinematicCommand, pose3
from ..references import RefArrays, RefSample
from .batch import TransverseBatch
from .kernels import compute_batch
from .params import TransverseParams
from .tuning import Tuning

__all__ = ["TransverseController"]


class TransverseController:
    """Proposition 2 (corrected) for one robot: the single-robot API over a
    :class:`TransverseBatch` of one (the same kernel, the same bits).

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
        params = TransverseParams() if params is None else params
        if not isinstance(params, TransverseParams):
            raise ControllerError(f"params must be TransverseParams, got {type(params).__name__}")
        if tuning is not None and not isinstance(tuning, Tuning):
            raise ControllerError(f"tuning must have evaluate(z_s), got {type(tuning).__name__}")
        self.batch = TransverseBatch([params], [tuning])
        self.params = params
        self.tuning: Tuning = self.batch.tunings[0]
        b = self.batch
        self._q = np.zeros((1, 3))
        self._ref = RefArrays.empty(1)
        self._active = np.ones(1, dtype=bool)
        self._out = np.zeros((1, N_CMD))
        self._status = np.zeros(1, dtype=np.int32)
        self._dtau = np.zeros(1)
        # the batch's kernel bound once to these one-row buffers
        self._compute = bind_kernel(
            compute_batch, self._q, self._ref.q, self._ref.dq, self._active, self._out,
            self._status, b._state, b.prm, b.phix, b._last, b.info,
        )  # fmt: skip

    # -- state ---------------------------------------------------------------------------------

    def reset(self) -> None:
        """xi = xi0, z_s = zs0, z_s' = 0; forget the last command."""
        self.batch.reset()

    @property
    def state(self) -> tuple[np.ndarray, float, float]:
        """(xi [-] (2,), z_s [m], z_s' [m/s])."""
        s = self.batch.state[0].tolist()
        return np.array(s[:2]), s[2], s[3]

    def set_state(self, xi: Sequence[float] | np.ndarray, z_s: float, z_s_dot: float) -> None:
        """Set (xi, z_s, z_s'); |xi| must be 1 (to 1e-9), z_s > 0. Forgets the last command."""
        self.batch.set_state_row(0, xi, z_s, z_s_dot)

    # -- the law -------------------------------------------------------------------------------

    def compute(self, q: np.ndarray, ref: RefSample) -> KinematicCommand:
        """The command of the corrected (34) for pose q and reference sample ref.

        Args:
            q: pose (theta [rad], X [m], Y [m]), world frame; theta may be unwrapped.
            ref: reference sample; uses ref.q and ref.dq (world frame).

        Returns:
            The command (omega, v_x, Omega) and the diagnostics (see :class:`KinematicCommand`).
            The internal state (xi, z_s, z_s') is not changed; the command is remembered for
            :meth:`advance`. A non-finite command is returned as it is (the caller stops).

        Raises:
            ControllerError: non-finite input, Phi(z_s) violating (32)-(33), or H singular.
        """
        try:
            th, X, Y = q.tolist() if type(q) is np.ndarray else q  # type: ignore[attr-defined]
            rq = ref.q.tolist()
            rdq = ref.dq.tolist()
            ok = math.isfinite(th + X + Y + rq[0] + rq[1] + rq[2] + rdq[0] + rdq[1] + rdq[2])
            ok = ok and len(rq) == 3 and len(rdq) == 3
        except (TypeError, ValueError, AttributeError, IndexError):
            ok = False
        if not ok:  # name the culprit
            pose3(q, "q")
            pose3(getattr(ref, "q", None), "ref.q")
            pose3(getattr(ref, "dq", None), "ref.dq")
            raise ControllerError("q, ref.q, ref.dq must be finite (3,) vectors")
        self._q[0] = (th, X, Y)
        self._ref.q[0] = rq
        self._ref.dq[0] = rdq
        b = self.batch
        if b._given.size:
            b._evaluate_given(self._active)
        self._compute()
        code = int(self._status[0])
        if code != STATUS_OK and code != STATUS_NONFINITE_COMMAND:
            raise ControllerError(b.describe(code, 0))
        return KinematicCommand.from_row(self._out[0])

    def advance(self, dtau: float) -> None:
        """Integrate (xi, z_s, z_s') over dtau [s] (tau time) with the last command held.

        xi is rotated exactly by Omega dtau (|xi| = 1 kept); the filter (45) is integrated exactly
        for its input sqrt(z_2^2 + z_3^2 + eps^2) held constant.

        Raises:
            ControllerError: if dtau is not finite and >= 0, or no command was computed since the
                last reset / set_state.
        """
        try:
            self._dtau[0] = dtau
        except (TypeError, ValueError):
            raise ControllerError(f"dtau must be finite and >= 0, got {dtau!r}") from None
        self.batch.advance(self._dtau, self._active)
