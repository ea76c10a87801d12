"""What every plant shares: the robot's geometry, one measurement, and the plant interfaces.

Three plants stand behind these interfaces, each for a batch of N robots (``BatchPlant``) and, as
a thin facade over the batch of one, for a single robot (``Plant``):

- ``ssmr_mj.plant.MujocoBatchPlant`` / ``MujocoPlant`` (input: wheel torques), contact physics in
  MuJoCo (``mujoco.batch``);
- ``ssmr_mj.ideal.IdealBatchPlant`` / ``IdealPlant`` (input: body velocities (omega, v_x)), the
  paper's model: kinematics (1) with the lateral dynamics (12) and Coulomb friction (10);
- ``ssmr_mj.ideal.UnicycleBatchPlant`` / ``UnicyclePlant`` (input: (omega, v_x)), the same with
  v_y = 0.

Frames: ``q = (theta, X, Y)`` is the pose in the world frame (theta continuous, not wrapped);
``eta = (omega, v_x, v_y)`` is the body-frame velocity at the centre of mass (the body origin).
Wheel order everywhere is the paper's: 0 = 1 front-left, 1 = 2 rear-left, 2 = 3 rear-right,
3 = 4 front-right.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Literal, NamedTuple, Protocol, TypeVar, runtime_checkable

import numpy as np

from ssmr_mj.controllers._bind import bind_kernel
from ssmr_mj.controllers._jit import kernel
from ssmr_mj.controllers.reduced_dynamics import static_loads

from .errors import InputError
from .runlog import SIGNALS

#: Wheel names in the paper's order (M_r): 1 FL, 2 RL, 3 RR, 4 FR.
WHEELS: tuple[str, ...] = ("fl", "rl", "rr", "fr")

#: Below this |omega| [rad/s] the ICR coordinate p_Ix = -v_y / omega is reported as NaN.
OMEGA_EPS = 1e-6


@dataclass(frozen=True)
class Geometry:
    """The robot's parameters, read from the compiled MJCF (never retyped).

    Attributes:
        a: COM to front axle [m] (wheels 1, 4 at x = +a, body frame).
        b: COM to rear axle [m] (wheels 2, 3 at x = -b).
        c: half track [m] (left wheels at y = +c).
        r: wheel radius [m].
        m: total mass [kg].
        I: yaw inertia of the whole robot about the COM [kg m^2].
        g: gravity magnitude [m/s^2].
        tau_max: per-wheel motor torque limit [N m] (actuator ctrlrange).
        wheel_speed_max: per-wheel speed limit [rad/s] (motor no-load speed).
    """

    a: float
    b: float
    c: float
    r: float
    m: float
    I: float  # noqa: E741 - the paper's symbol
    g: float
    tau_max: float
    wheel_speed_max: float

    @property
    def wheel_x(self) -> np.ndarray:
        """Body-frame x of each wheel's contact [m], paper order (+a, -b, -b, +a)."""
        return np.array([self.a, -self.b, -self.b, self.a])

    @property
    def wheel_y(self) -> np.ndarray:
        """Body-frame y of each wheel's contact [m], paper order (+c, +c, -c, -c)."""
        return np.array([self.c, self.c, -self.c, -self.c])

    @property
    def static_loads(self) -> np.ndarray:
        """Static normal loads N_i = gamma_i m g / 2 [N] (corrected (13)-(14))."""
        return static_loads(self.a, self.b, self.m, self.g)


@dataclass(frozen=True)
class Measurement:
    """One sample of what a plant measures.

    Attributes:
        t: simulation time [s].
        q: pose (theta [rad], X [m], Y [m]), world frame; theta continuous.
        eta: (omega [rad/s], v_x [m/s], v_y [m/s]), body frame, at the COM.
        p_ix: ICR x-coordinate -v_y / omega [m], body frame; NaN when |omega| < OMEGA_EPS.
        wheel_speed: spin rate of each wheel [rad/s], positive rolls the robot forward.
        slip: longitudinal slip velocity r * wheel_speed - v_xi [m/s] of each wheel.
        v_yi: lateral velocity of each wheel's contact point v_y + omega * x_i [m/s], body frame.
        normal_force: ground normal force on each wheel [N] (0 when not in contact).
        mu: friction coefficient in force on each wheel [-].
    """

    t: float
    q: np.ndarray
    eta: np.ndarray
    p_ix: float
    wheel_speed: np.ndarray = field(default_factory=lambda: np.zeros(4))
    slip: np.ndarray = field(default_factory=lambda: np.zeros(4))
    v_yi: np.ndarray = field(default_factory=lambda: np.zeros(4))
    normal_force: np.ndarray = field(default_factory=lambda: np.zeros(4))
    mu: np.ndarray = field(default_factory=lambda: np.zeros(4))


class MeasuredLog(NamedTuple):
    """The log arrays a plant's ``measure`` writes, every plant kind: ``out[name]`` of these
    names, each float64 (N, S, ...) with the sample second (units and frames as
    ``ssmr_mj.runlog.SIGNALS``); the measurement kernels take them as this record.

    Attributes:
        q: (N, S, 3) pose (theta [rad], X [m], Y [m]), world frame.
        eta: (N, S, 3) velocity (omega [rad/s], v_x [m/s], v_y [m/s]) at the COM, body frame.
        p_ix: (N, S) ICR x-coordinate -v_y / omega [m], body frame (NaN where |omega| ~ 0).
        wheel_speed: (N, S, 4) wheel spin rates [rad/s], paper order.
        wheel_slip: (N, S, 4) longitudinal slip r w_i - v_xi [m/s].
        wheel_vy: (N, S, 4) lateral contact velocity v_y + omega x_i [m/s], body frame.
        wheel_normal: (N, S, 4) normal force N_i [N].
        mu: (N, S, 4) friction coefficient in force [-].
        wheel_xy: (N, S, 4, 2) wheel contact points (X, Y) [m], world frame.
    """

    q: np.ndarray
    eta: np.ndarray
    p_ix: np.ndarray
    wheel_speed: np.ndarray
    wheel_slip: np.ndarray
    wheel_vy: np.ndarray
    wheel_normal: np.ndarray
    mu: np.ndarray
    wheel_xy: np.ndarray


class BodyLog(NamedTuple):
    """What torque plants write besides :class:`MeasuredLog`: the bodies' poses for the 3D view.

    Attributes:
        body_pos: (N, S, n_bodies, 3) body positions [m], world frame.
        body_quat: (N, S, n_bodies, 4) body orientations (w, x, y, z), world frame.
    """

    body_pos: np.ndarray
    body_quat: np.ndarray


#: The per-sample signals ``BatchPlant.measure`` writes (the log's names), every plant kind.
MEASURED: tuple[str, ...] = MeasuredLog._fields
#: What torque plants write besides ``MEASURED``: the bodies' poses for the 3D view.
MEASURED_BODIES: tuple[str, ...] = BodyLog._fields


@kernel
def icr_x(omega: float, v_y: float) -> float:
    """p_Ix = -v_y / omega [m] from (5), body frame; NaN where |omega| < OMEGA_EPS [rad/s].

    A compiled kernel: the plants' measurement kernels call it per robot, Python calls it as a
    function of two floats.
    """
    if abs(omega) >= OMEGA_EPS:
        return -v_y / omega
    return math.nan


def float_rows(name: str, value: object, n: int, k: int) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of shape (n, k) (not copied when it is one),
    else InputError; its finiteness is the caller's check (``rows`` makes it)."""
    try:
        arr = np.asarray(value, dtype=float, order="C")
    except (TypeError, ValueError):
        raise InputError(f"{name} must be {n} rows of {k} numbers, got {value!r}") from None
    if arr.shape != (n, k):
        raise InputError(f"{name} must have shape ({n}, {k}), got shape {arr.shape}")
    return arr


def rows(name: str, value: object, n: int, k: int) -> np.ndarray:
    """``value`` as a finite, C-contiguous float64 array of shape (n, k), else InputError."""
    arr = float_rows(name, value, n, k)
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argmax(bad.any(axis=1)))
        raise InputError(f"{name} must be finite, got {arr[i].tolist()} for robot {i}")
    return arr


def active_mask(active: object, n: int) -> np.ndarray:
    """``active`` as an (n,) bool array, else InputError."""
    arr = np.asarray(active)
    if arr.dtype != np.bool_ or arr.shape != (n,):
        raise InputError(
            f"active must be an ({n},) bool array, got {arr.dtype} array of shape {arr.shape}"
        )
    return arr


def friction_rows(mu: object, n: int) -> np.ndarray:
    """Wheel friction mu_i [-] as an (n, 4) array: a number sets every wheel of every robot, 4
    numbers every robot's four wheels (paper order), an (n, 4) array each robot's own. A valid
    (n, 4) float64 array is returned as it is (checked by one kernel call), anything else as a new
    array.

    Raises:
        InputError: another shape, or a value that is not finite and > 0, named by wheel (and by
            robot when n > 1).
    """
    if type(mu) is np.ndarray and mu.dtype == np.float64:
        if n == 1 and mu.shape == (4,):
            mu = mu.reshape(1, 4)
        if mu.shape == (n, 4) and _first_bad_mu(mu) < 0:  # the per-tick path: no copy
            return mu
    try:
        arr = np.array(mu, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"friction mu must be a number or 4 numbers, got {mu!r}") from None
    if arr.ndim == 0:
        arr = np.full(4, float(arr))
    if arr.shape == (4,):
        arr = np.broadcast_to(arr, (n, 4))
    if arr.shape != (n, 4):
        want = "a number or 4 numbers" + (f" or ({n}, 4)" if n > 1 else "")
        raise InputError(f"friction mu must be {want}, got shape {arr.shape}")
    bad = ~(np.isfinite(arr) & (arr > 0.0))
    if bad.any():
        i, k = (int(v) for v in np.argwhere(bad)[0])
        robot = f" of robot {i}" if n > 1 else ""
        raise InputError(
            f"friction mu[{k}] (wheel {k + 1}){robot} must be finite and > 0, got {arr[i, k]}"
        )
    return np.array(arr, order="C")  # a writable copy (arr may be a broadcast view)


@kernel
def _first_bad_mu(mu):
    """Flat index of the first mu that is not finite and > 0, or -1."""
    flat = mu.ravel()
    for j in range(flat.shape[0]):
        if not (math.isfinite(flat[j]) and flat[j] > 0.0):
            return j
    return -1


@kernel
def rolling_speeds(v_x: float, omega: float, c: float, r: float) -> tuple[float, float]:
    """The wheel speeds [rad/s] of rolling without slip at body velocity (omega [rad/s], v_x
    [m/s]): (left, right) = ((v_x - c omega) / r, (v_x + c omega) / r), c the half track [m], r
    the wheel radius [m]; the one formulation of the plants and the reduced model."""
    return (v_x - c * omega) / r, (v_x + c * omega) / r


def collect_failures(
    status: np.ndarray,
    failed: np.ndarray,
    reasons: list[str | None],
    describe: Callable[[int, int], str],
) -> int:
    """Mark the robots with a status code (``status[i] != 0``) not yet ``failed`` as failed, with
    their reasons ``describe(code, i)``; returns the number failed now (a batch's ``n_failed``)."""
    for i in np.flatnonzero((status != 0) & ~failed).tolist():
        failed[i] = True
        reasons[i] = describe(int(status[i]), i)
    return int(failed.sum())


@kernel
def out_ok(a, n, row, tail):
    """Whether log array a is (n, S, *tail) with 0 <= row < S (the measurement kernels' own
    bounds check: they write a[i, row, ...] for i < n)."""
    return a.shape[0] == n and 0 <= row < a.shape[1] and a.shape[2:] == tail


@kernel
def measured_ok(out, n, row):
    """Whether every array of ``out`` (a :class:`MeasuredLog`) is (n, S, ...) with its signal's
    trailing shape and 0 <= row < S: the measurement kernels' bounds check, before they write."""
    return (
        out_ok(out.q, n, row, (3,))
        and out_ok(out.eta, n, row, (3,))
        and out_ok(out.p_ix, n, row, ())
        and out_ok(out.wheel_speed, n, row, (4,))
        and out_ok(out.wheel_slip, n, row, (4,))
        and out_ok(out.wheel_vy, n, row, (4,))
        and out_ok(out.wheel_normal, n, row, (4,))
        and out_ok(out.mu, n, row, (4,))
        and out_ok(out.wheel_xy, n, row, (4, 2))
    )


@runtime_checkable
class Plant(Protocol):
    """The interface the runner drives. ``input_kind`` says which command a plant takes."""

    input_kind: Literal["torque", "velocity"]
    geometry: Geometry
    dt: float  # physics time step [s]

    @property
    def time(self) -> float:
        """Simulation time [s]."""
        ...

    def reset(self, q: np.ndarray, eta: np.ndarray | None = None) -> None:
        """Place the robot at pose q (world) with body velocity eta (default zero)."""
        ...

    def set_friction(self, mu: np.ndarray) -> None:
        """Set each wheel's friction coefficient mu_i (> 0, finite); acts on the next step."""
        ...

    def step(self, n: int = 1) -> None:
        """Advance n physics steps holding the current command."""
        ...

    def measure(self) -> Measurement:
        """What the plant measures now."""
        ...


@runtime_checkable
class BatchPlant(Protocol):
    """N robots of one plant kind, stepped together; the interface the batch loop drives.

    Every per-robot array has the robot as its first axis (float64, C-contiguous unless said). A
    robot that fails (a MuJoCo warning or error, a non-finite state) gets ``failed[i] = True`` and
    a one-line ``reasons[i]``, keeps the state it had before the failing step, and is never
    stepped again until ``reset``; the others step on unaffected. ``active`` (an (N,) bool array)
    selects the robots a call acts on; inactive robots are left untouched.

    Attributes:
        n: number of robots N.
        input_kind: ``"torque"`` (``set_side_torques``) or ``"velocity"`` (``set_velocity``).
        geometry: the robot's parameters (one model for the batch).
        dt: physics step [s].
        t: (N,) each robot's simulated time [s] (stops at a robot's failure).
        q: (N, 3) pose (theta [rad], X [m], Y [m]) now, world frame; theta continuous.
        eta: (N, 3) body velocity (omega [rad/s], v_x [m/s], v_y [m/s]) now, body frame, at the COM.
        wheel_speed: (N, 4) wheel spin rates [rad/s] now, paper order (kinematic rolling speeds on
            the velocity plants).
        failed: (N,) bool, robots stopped by a failure.
        n_failed: the number of failed robots (an int, cheap to test after every step).
        reasons: one line per failed robot (None for the others).
    """

    n: int
    input_kind: Literal["torque", "velocity"]
    geometry: Geometry
    dt: float
    t: np.ndarray
    q: np.ndarray
    eta: np.ndarray
    wheel_speed: np.ndarray
    failed: np.ndarray
    n_failed: int
    reasons: list[str | None]

    def reset(self, q: np.ndarray, eta: np.ndarray | None = None) -> None:
        """Every robot to pose q (N, 3) (world) with body velocity eta (N, 3) (default zero)."""
        ...

    def set_friction(self, mu: np.ndarray) -> None:
        """(N, 4) friction coefficients mu_i [-], each finite and > 0; act from the next step."""
        ...

    def wheel_contact_xy(self) -> np.ndarray:
        """(N, 4, 2) world (X, Y) [m] of each wheel's ground contact, paper order."""
        ...

    def step(self, active: np.ndarray) -> None:
        """One physics step of the active, not failed robots; then q, eta, wheel_speed are
        current."""
        ...

    def measure(self, out: Mapping[str, np.ndarray], row: int, active: np.ndarray) -> None:
        """Write sample ``row`` of the active, not failed robots into ``out[name][:, row, ...]``
        for the names of ``MEASURED`` (and ``MEASURED_BODIES`` on torque plants)."""
        ...


class TorqueBatchPlant(BatchPlant, Protocol):
    """A :class:`BatchPlant` driven by side torques (``input_kind == "torque"``: the MuJoCo
    plant), as the loop drives it: one bound call per physics step.

    Attributes:
        body_names: the robot's bodies (chassis first), the order of ``body_pos``/``body_quat``.
    """

    body_names: tuple[str, ...]

    def set_side_torques(self, tau: np.ndarray, active: np.ndarray) -> None:
        """(N, 2) side torques (tau_L, tau_R) [N m] of the active robots, from the next step on;
        each finite and within the side limit, else ``InputError`` (nothing applied)."""
        ...

    def bind_side_torques(self, tau: np.ndarray, active: np.ndarray) -> Callable[[], None]:
        """``set_side_torques`` bound to the caller's arrays (updated in place), checked once: the
        callable applies whatever they hold; a robot whose torques are bad fails alone."""
        ...


class VelocityBatchPlant(BatchPlant, Protocol):
    """A :class:`BatchPlant` driven by body velocities (``input_kind == "velocity"``: the paper's
    Coulomb plant and the unicycle)."""

    def set_velocity(self, cmd: np.ndarray, active: np.ndarray) -> None:
        """Hold (omega [rad/s], v_x [m/s]) (N, 2), body frame, of the active robots from the next
        step on; ``InputError`` for a non-finite command (nothing changed)."""
        ...


_F64 = np.dtype(np.float64)


_Log = TypeVar("_Log", MeasuredLog, BodyLog)


def log_record(out: Mapping[str, np.ndarray], record: type[_Log]) -> _Log | None:
    """The ``record`` (:class:`MeasuredLog` or :class:`BodyLog`) of ``out``'s arrays of its field
    names, if each is a float64 ndarray, else None (then ``check_out`` says what is wrong); the
    shapes are the measurement kernel's own check."""
    arrays = [out.get(name) for name in record._fields]
    for a in arrays:
        if type(a) is not np.ndarray or a.dtype is not _F64:
            return None
    return record(*arrays)


class BoundMeasure:
    """A plant's measurement kernel, bound to the log arrays of its last call.

    The kernel is called as ``kernel(*own, *logs, active, row)``: ``own`` the plant's arrays
    (fixed for its life), ``logs`` the records (``records``: :class:`MeasuredLog`, and
    :class:`BodyLog` on torque plants) of the log's arrays of their names. numba's dispatcher
    would type every field of every record at each call (about 0.25 us a field); bound to the
    entry point compiled for the arrays' types (``controllers._bind.bind_kernel``), a call costs
    their unboxing only. It is bound afresh (the arrays checked by :func:`log_record`) whenever
    a log array or ``active`` is another object than the last call's: the types an object had
    stay right (its dtype and number of dimensions are not changed in place; its shape is the
    kernel's own check at every call). It holds the last call's arrays until others are given.
    """

    def __init__(
        self, kernel: Callable[..., bool], own: tuple[object, ...], records: tuple[type, ...]
    ) -> None:
        self._kernel = kernel
        self._own = own
        self._records = records
        self._get = operator.itemgetter(*(name for r in records for name in r._fields))
        self._seen: tuple[object, ...] = ()
        self._call: Callable[[int], bool] | None = None

    def __call__(self, out: Mapping[str, np.ndarray], active: np.ndarray, row: int) -> bool:
        """The kernel on ``out``'s arrays, ``active`` (N,) bool and ``row``; False (nothing
        written) where an array is missing, not float64, or not of the kernel's shapes."""
        try:
            seen = (*self._get(out), active)
        except (KeyError, TypeError):
            return False
        if self._call is None or not all(map(operator.is_, seen, self._seen)):
            logs = [log_record(out, r) for r in self._records]
            if any(log is None for log in logs):
                return False
            self._call = bind_kernel(self._kernel, *self._own, *logs, active, given=(row,))
            self._seen = seen
        return self._call(row)


def check_out(out: Mapping[str, np.ndarray], row: int, n: int, n_bodies: int | None = None) -> int:
    """Check the log arrays a plant's ``measure`` writes into; returns ``row`` as an int.

    Each ``out[name]`` of ``MEASURED`` (and of ``MEASURED_BODIES`` when ``n_bodies`` is given)
    must be a float64 array of shape (n, S, *trailing) with 0 <= row < S, the trailing shape the
    log's (``ssmr_mj.runlog.SIGNALS``; per body (3,) and (4,)). The measurement kernels do not
    check bounds: a wrong shape would write outside the arrays, so it is refused here.

    Raises:
        InputError: a missing array, a wrong dtype or shape, or row out of range.
    """
    shapes = {name: SIGNALS[name][0] for name in MEASURED}
    if n_bodies is not None:
        shapes["body_pos"], shapes["body_quat"] = (n_bodies, 3), (n_bodies, 4)
    if isinstance(row, bool) or not isinstance(row, int | np.integer):
        raise InputError(f"measure: row must be an integer, got {row!r}")
    for name, tail in shapes.items():
        a = out.get(name)
        if a is None:
            raise InputError(f"measure: out has no array {name!r}")
        if (
            not isinstance(a, np.ndarray)
            or a.dtype != np.float64
            or a.shape[:1] != (n,)
            or a.shape[2:] != tail
            or a.ndim != 2 + len(tail)
            or not 0 <= row < a.shape[1]
        ):
            want = ", ".join(map(str, (n, "S", *tail)))
            raise InputError(
                f"measure: out[{name!r}] must be a float64 array of shape ({want}) with "
                f"row {row} < S, got {getattr(a, 'dtype', type(a).__name__)} of shape "
                f"{getattr(a, 'shape', None)}"
            )
    return int(row)


def measurement_buffers(n: int, samples: int, n_bodies: int | None = None) -> dict[str, np.ndarray]:
    """Zeroed (n, samples, ...) float64 arrays for the signals of ``MEASURED`` (and of
    ``MEASURED_BODIES`` when ``n_bodies`` is given): what a plant's ``measure`` writes into."""
    out = {name: np.zeros((n, samples, *SIGNALS[name][0])) for name in MEASURED}
    if n_bodies is not None:
        out["body_pos"] = np.zeros((n, samples, n_bodies, 3))
        out["body_quat"] = np.zeros((n, samples, n_bodies, 4))
    return out
