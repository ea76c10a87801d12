"""The protocols the loop drives, the column layouts of their outputs, and what every kinematic law
returns for one robot (:class:`KinematicCommand`, the single-robot :class:`KinematicLaw`).

A batch holds N robots; every per-robot array has the robot as its first axis (float64, C order).
``active`` (N,) bool: a batch skips inactive robots and leaves their state and outputs untouched.
A robot whose law fails gets a non-zero ``status`` (int32) and the batch's ``describe(code, i)``
is the one-line message the single-robot API raises for it; bad *arguments* (shapes, non-finite
inputs) raise ``controllers.errors.ControllerError`` at the Python boundary.

Kinematic laws (:class:`KinematicLawBatch`): ``TransverseBatch`` (``controllers.transverse``),
``KanayamaBatch`` (``controllers.kanayama``). Their command array (N, N_CMD) float64 has the
columns :data:`CMD`, the fields of the record :data:`CMD_DTYPE` (:func:`command_records` is its
record view); a row of it, for one robot, is a :class:`KinematicCommand`, what the single-robot
facades (:class:`KinematicLaw`) return; :func:`pose3` is their check of a pose.

Torque layers (:class:`TorqueLayerBatch`): ``BacksteppingBatch`` (``controllers.backstepping``),
``WheelPIBatch`` (``controllers.wheel_pi``), and the stability study's ``VelocityPIBatch``
(``controllers.velocity_pi``). Their diagnostics have the columns :data:`DIAG`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from ._bind import bind_kernel
from ._checks import batch_array, positive
from .errors import ControllerError
from .references import RefArrays, RefSample

__all__ = [
    "CMD",
    "CMD_DTYPE",
    "CMD_START",
    "DIAG",
    "N_CMD",
    "N_DIAG",
    "STATUS_NONFINITE_COMMAND",
    "STATUS_OK",
    "KinematicCommand",
    "KinematicLaw",
    "KinematicLawBatch",
    "TorqueLayerBase",
    "TorqueLayerBatch",
    "command_records",
    "pose3",
]

#: A kinematic law's command row, one record per robot (float64 fields, packed, tau time, NaN
#: where meaningless); the command array (N, N_CMD) is N of them as floats (:func:`command_records`
#: views one as the other):
#:
#: - ``omega`` [rad/s], ``v_x`` [m/s] (body x): the command (unscaled);
#: - ``Omega`` [rad/s]: oscillator frequency (0 without an oscillator);
#: - ``q_tilde`` (3,) (rad, m, m): Theta^T(theta_r)(q - q_r), q~_1 wrapped, reference frame;
#: - ``z`` (3,) (rad, m, m): the auxiliary error (22) (= q_tilde without a transverse function);
#: - ``x_d`` (3,) (rad, m, m): the transverse function (25);
#: - ``xi`` (2,) [-]: the oscillator state; ``z_s`` [m], ``z_s_dot`` [m/s]: the filter (45);
#: - ``phi`` (4,): (1phi11 [-], 1phi22 [-], 2phi12 [1/m], 2phi22 [1/m]);
#: - ``cross`` (2,): the torque-level coupling c (per [rad/s], [m/s] of e) with the law's V'
#:   gaining c^T e for eta = (omega, v_x) + e, body frame.
CMD_DTYPE = np.dtype(
    [
        ("omega", np.float64),
        ("v_x", np.float64),
        ("Omega", np.float64),
        ("q_tilde", np.float64, (3,)),
        ("z", np.float64, (3,)),
        ("x_d", np.float64, (3,)),
        ("xi", np.float64, (2,)),
        ("z_s", np.float64),
        ("z_s_dot", np.float64),
        ("phi", np.float64, (4,)),
        ("cross", np.float64, (2,)),
    ]
)


def _columns(dtype: np.dtype) -> dict[str, int | slice]:
    """A packed float64 record's fields as columns of its float view: an int per scalar field,
    a slice per vector field."""
    cols: dict[str, int | slice] = {}
    for name in dtype.names or ():
        sub, offset = dtype.fields[name][:2]  # type: ignore[index]
        c0 = offset // 8
        cols[name] = c0 if sub.shape == () else slice(c0, c0 + sub.shape[0])
    return cols


#: The columns of a command array (N, N_CMD): the fields of :data:`CMD_DTYPE` (an int per
#: scalar, a slice per vector; units and frames there).
CMD: dict[str, int | slice] = _columns(CMD_DTYPE)
#: The first column of each field of :data:`CMD` (a scalar's column): the constants with which a
#: kernel writes the float array by name (``out[i, CMD_START["z"] + 1]`` is z_2).
CMD_START: dict[str, int] = {k: c if isinstance(c, int) else c.start for k, c in CMD.items()}
#: Floats per command row (22).
N_CMD = CMD_DTYPE.itemsize // 8


def command_records(out: np.ndarray) -> np.ndarray:
    """The (N,) :data:`CMD_DTYPE` record view of a command array ``out`` (N, N_CMD) float64,
    C order: the same memory, a field by name (``command_records(out)["z"]`` is
    ``out[:, CMD["z"]]``). Build it once per array (the loop does, when it allocates its own).

    Raises:
        ControllerError: ``out`` is not a C-ordered float64 (N, N_CMD) array.
    """
    if not (
        isinstance(out, np.ndarray)
        and out.dtype == np.float64
        and out.ndim == 2
        and out.shape[1] == N_CMD
        and out.flags.c_contiguous
    ):
        got = f"{out.dtype} {out.shape}" if isinstance(out, np.ndarray) else type(out).__name__
        raise ControllerError(f"a command array is C-ordered float64 (N, {N_CMD}), got {got}")
    return out.view(CMD_DTYPE).reshape(out.shape[0])


#: Columns of a torque layer's diagnostics (N, N_DIAG) of the last physics step:
#:
#: - ``tau_L_request``, ``tau_R_request`` [N m]: the side torques before saturation;
#: - ``eta_ref`` (omega [rad/s], v_x [m/s]): the velocity tracked this step, body frame (the
#:   filtered command for backstepping, the raw command for the PI); ``eta_ref_dot`` its rate;
#: - ``error`` = eta* - eta_ref [rad/s, m/s];
#: - ``estimate``: d_hat (M [N m], F [N]) for backstepping, the integral torques (L, R) [N m] for
#:   the PI, as used this step; ``mu_hat`` [-]: the friction estimate used (NaN for the PI).
DIAG: dict[str, int | slice] = {
    "tau_L_request": 0,
    "tau_R_request": 1,
    "eta_ref": slice(2, 4),
    "eta_ref_dot": slice(4, 6),
    "error": slice(6, 8),
    "estimate": slice(8, 10),
    "mu_hat": 10,
}
N_DIAG = 11

#: The status every batch writes for a robot whose law succeeded.
STATUS_OK = 0
#: The status a kinematic law writes for a robot whose command is not finite (the single-robot
#: ``compute`` returns it anyway; the runner stops the robot). A law's other codes are its own.
STATUS_NONFINITE_COMMAND = 3


# ------------------------------------------------------------------------------------------------
# One robot's command, the single-robot protocol, the check of a pose
# ------------------------------------------------------------------------------------------------


_OMEGA, _V_X, _OMEGA_BIG, _Z_S, _Z_S_DOT = (
    CMD_START[name] for name in ("omega", "v_x", "Omega", "z_s", "z_s_dot")
)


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

    It is one row of a batch's command array (columns ``controllers.laws.CMD``); the array
    attributes are built on access (a fresh array each time).
    """

    __slots__ = ("_row",)

    def __init__(self, row: Sequence[float]) -> None:
        r = list(row)
        if len(r) != N_CMD:
            raise ControllerError(f"a command row has {N_CMD} values, got {len(r)}")
        self._row = r

    @classmethod
    def from_row(cls, row: np.ndarray) -> KinematicCommand:
        """The command of one row (N_CMD,) of a batch's command array."""
        return cls(row.tolist())

    def _get(self, name: str) -> np.ndarray:
        return np.array(self._row[CMD[name]])  # type: ignore[index]

    @property
    def omega(self) -> float:
        """Commanded yaw rate [rad/s] (tau time)."""
        return self._row[_OMEGA]

    @property
    def v_x(self) -> float:
        """Commanded forward speed [m/s], body x (tau time)."""
        return self._row[_V_X]

    @property
    def Omega(self) -> float:
        """Oscillator frequency [rad/s]."""
        return self._row[_OMEGA_BIG]

    @property
    def z_s(self) -> float:
        """Filtered error z_s [m] of (45)."""
        return self._row[_Z_S]

    @property
    def z_s_dot(self) -> float:
        """z_s' [m/s]."""
        return self._row[_Z_S_DOT]

    @property
    def phi(self) -> tuple[float, float, float, float]:
        """(1phi11, 1phi22, 2phi12, 2phi22)."""
        return tuple(self._row[CMD["phi"]])  # type: ignore[return-value]

    @property
    def q_tilde(self) -> np.ndarray:
        """q~ (rad, m, m), reference frame, (3,)."""
        return self._get("q_tilde")

    @property
    def z(self) -> np.ndarray:
        """z of (22) (rad, m, m), (3,)."""
        return self._get("z")

    @property
    def x_d(self) -> np.ndarray:
        """x_d of (25) (rad, m, m), (3,)."""
        return self._get("x_d")

    @property
    def xi(self) -> np.ndarray:
        """Oscillator state xi [-], (2,)."""
        return self._get("xi")

    @property
    def cross(self) -> np.ndarray:
        """Coupling (Sigma H)[:, :2]^T z, (2,): [rad, m] per [rad/s, m/s] of velocity error."""
        return self._get("cross")

    def __repr__(self) -> str:
        return (
            f"KinematicCommand(omega={self.omega!r}, v_x={self.v_x!r}, Omega={self.Omega!r}, "
            f"z={tuple(self._row[CMD['z']])!r}, z_s={self.z_s!r})"
        )


@runtime_checkable
class KinematicLaw(Protocol):
    """The single-robot interface: compute at the reference time, advance by d tau."""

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


# ------------------------------------------------------------------------------------------------
# The batch protocols
# ------------------------------------------------------------------------------------------------


@runtime_checkable
class KinematicLawBatch(Protocol):
    """N kinematic laws on the reference's time tau (one per robot)."""

    n: int

    def reset(self) -> None:
        """Every robot to its initial state."""
        ...

    def compute(
        self,
        q: np.ndarray,
        ref: RefArrays,
        active: np.ndarray,
        out: np.ndarray,
        status: np.ndarray,
    ) -> None:
        """Commands for poses q (N, 3) (theta [rad], X [m], Y [m], world) and the references.

        Writes ``out`` (N, N_CMD) float64 (columns :data:`CMD`, the fields of :data:`CMD_DTYPE`:
        a law that writes by name keeps ``command_records(out)``, made once for the array the
        loop passes at every tick) and ``status`` (N,) int32 of the active robots; the state is
        not changed; the command is remembered for :meth:`advance`.
        """
        ...

    def advance(self, dtau: np.ndarray, active: np.ndarray) -> None:
        """Integrate the active robots' states over dtau (N,) [s] >= 0 with the last command."""
        ...

    def describe(self, code: int, i: int) -> str:
        """The one-line message of status ``code`` of robot i (as the single-robot API raises)."""
        ...


@runtime_checkable
class TorqueLayerBatch(Protocol):
    """N torque layers: held kinematic commands -> side torques, every physics step."""

    n: int
    needs_wheel_speed: bool
    diag: np.ndarray

    def reset(self) -> None:
        """Every robot to its initial state."""
        ...

    def step(
        self,
        eta: np.ndarray,
        wheel_speed: np.ndarray | None,
        cmd: np.ndarray,
        cross: np.ndarray,
        dt: float,
        active: np.ndarray,
        tau: np.ndarray,
        saturated: np.ndarray,
    ) -> None:
        """One physics step of the active robots (checked arguments, one kernel call).

        eta (N, 3) measured body velocity (omega [rad/s], v_x, v_y [m/s]); wheel_speed (N, 4)
        [rad/s] or None; cmd (N, 2) the held (omega_d [rad/s], v_xd [m/s]); cross (N, 2)
        [N m, N]; dt [s]; writes tau (N, 2) applied (tau_L, tau_R) [N m], saturated (N,) bool and
        ``diag``.
        """
        ...

    def bind(
        self,
        eta: np.ndarray,
        wheel_speed: np.ndarray | None,
        cmd: np.ndarray,
        cross: np.ndarray,
        dt: float,
        active: np.ndarray,
        tau: np.ndarray,
        saturated: np.ndarray,
    ) -> Callable[[], None]:
        """:meth:`step` with its arguments checked once and bound: the returned callable runs one
        physics step on whatever those arrays hold when it is called (the runner updates them in
        place), with no per-call checks."""
        ...


class TorqueLayerBase:
    """``step`` and ``bind`` of a :class:`TorqueLayerBatch`, written once: a layer gives its
    batch kernel (``_kernel``) and the kernel's arguments from the protocol's (``_kernel_args``),
    and says which optional inputs it reads (``needs_wheel_speed``, ``reads_cross``).

    Every argument is checked at the boundary (shape, dtype, C order; dt finite and > 0) and the
    kernel runs once over the active robots: ``step`` per call, ``bind`` once for a callable that
    runs it on the arrays' contents at each call (``controllers._bind.bind_kernel``).
    """

    n: int
    needs_wheel_speed: bool = False
    reads_cross: bool = False
    _kernel: Callable[..., object]

    def _work_array(self, n_state: int, n_prm: int) -> None:
        """Allocate the kernel's (n, n_state + n_prm + N_DIAG) work array ``_ws`` and its views
        ``state``, ``prm`` and ``diag`` (NaN until the first step)."""
        self._ws = np.zeros((self.n, n_state + n_prm + N_DIAG))
        self.state = self._ws[:, :n_state]
        self.prm = self._ws[:, n_state : n_state + n_prm]
        self.diag = self._ws[:, n_state + n_prm :]
        self.diag[:] = np.nan

    def _kernel_args(
        self, eta: np.ndarray, wheel_speed: np.ndarray | None, cmd: np.ndarray,
        cross: np.ndarray, dt: float, active: np.ndarray, tau: np.ndarray,
        saturated: np.ndarray,
    ) -> tuple[object, ...]:  # fmt: skip
        raise NotImplementedError

    def _checked(
        self, eta: np.ndarray, wheel_speed: np.ndarray | None, cmd: np.ndarray,
        cross: np.ndarray, dt: float, active: np.ndarray, tau: np.ndarray,
        saturated: np.ndarray,
    ) -> tuple[object, ...]:  # fmt: skip
        n = self.n
        batch_array("eta", eta, (n, 3))
        if self.needs_wheel_speed:
            if wheel_speed is None:
                raise ControllerError(f"wheel_speed is needed by {type(self).__name__}")
            batch_array("wheel_speed", wheel_speed, (n, 4))
        batch_array("cmd", cmd, (n, 2))
        if self.reads_cross:
            batch_array("cross", cross, (n, 2))
        batch_array("active", active, (n,), np.bool_)
        batch_array("tau", tau, (n, 2))
        batch_array("saturated", saturated, (n,), np.bool_)
        dt = positive("dt", dt)
        return self._kernel_args(eta, wheel_speed, cmd, cross, dt, active, tau, saturated)

    def step(
        self, eta: np.ndarray, wheel_speed: np.ndarray | None, cmd: np.ndarray,
        cross: np.ndarray, dt: float, active: np.ndarray, tau: np.ndarray,
        saturated: np.ndarray,
    ) -> None:  # fmt: skip
        """One physics step of the active robots (see :class:`TorqueLayerBatch`): eta (n, 3)
        measured (omega [rad/s], v_x, v_y [m/s]), body frame at the COM; wheel_speed (n, 4)
        [rad/s], paper order, or None where the layer does not read it; cmd (n, 2) the held
        (omega_d [rad/s], v_xd [m/s]); cross (n, 2) the kinematic coupling [N m, N]; dt [s] > 0.
        Writes tau (n, 2) applied (tau_L, tau_R) [N m], saturated (n,) and ``diag``.

        Raises:
            ControllerError: an array of the wrong shape or dtype, or dt not finite and > 0.
        """
        type(self)._kernel(*self._checked(eta, wheel_speed, cmd, cross, dt, active, tau, saturated))

    def bind(
        self, eta: np.ndarray, wheel_speed: np.ndarray | None, cmd: np.ndarray,
        cross: np.ndarray, dt: float, active: np.ndarray, tau: np.ndarray,
        saturated: np.ndarray,
    ) -> Callable[[], None]:  # fmt: skip
        """:meth:`step` with its arguments checked once: the returned callable runs one physics
        step on the arrays' contents at call time (one kernel call, no checks)."""
        fn, args = self.kernel_call(eta, wheel_speed, cmd, cross, dt, active, tau, saturated)
        return bind_kernel(fn, *args)  # type: ignore[return-value]

    def kernel_call(
        self, eta: np.ndarray, wheel_speed: np.ndarray | None, cmd: np.ndarray,
        cross: np.ndarray, dt: float, active: np.ndarray, tau: np.ndarray,
        saturated: np.ndarray,
    ) -> tuple[Callable[..., object], tuple[object, ...]]:  # fmt: skip
        """(the batch kernel, its arguments checked): what :meth:`bind` binds, for a caller
        that calls the kernel from compiled code (``ssmr_mj.plant.native``)."""
        args = self._checked(eta, wheel_speed, cmd, cross, dt, active, tau, saturated)
        return type(self)._kernel, args
