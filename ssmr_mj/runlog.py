"""The log of a run: named arrays on a common time vector, and the run's metadata.

This is the contract between the runner (which fills it), ``trajectory.npz`` (which stores it), the
metrics, the Rerun recording and the figures (which read it). Every signal has its shape, unit and
frame in ``SIGNALS``; a plant that lacks a signal (the paper's plants have no wheel torques) logs
NaN there, never zeros.

``BatchLog`` is the log of N robots run together, preallocated for the whole batch before the run
starts (``BatchLog.nbytes`` says how much, ``check_memory`` refuses a batch that would not fit);
``BatchLog.run_log(i)`` is robot i's ``RunLog``.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ssmr_mj.controllers._jit import kernel
from ssmr_mj.controllers._pymath import py_remainder

from .errors import InputError

#: name -> (trailing shape, unit, description with frame). Leading axis is the sample index.
SIGNALS: dict[str, tuple[tuple[int, ...], str, str]] = {
    "t": ((), "s", "simulation time"),
    "tau": ((), "s", "scaled time tau (reference clock), d tau/dt = s"),
    "s": ((), "-", "velocity scaling factor in (0, 1]"),
    "q": ((3,), "rad, m, m", "pose (theta, X, Y), world frame, theta continuous"),
    "q_r": ((3,), "rad, m, m", "reference pose (theta_r, X_r, Y_r), world frame"),
    "err": ((3,), "rad, m, m", "(theta - theta_r wrapped to (-pi, pi], X - X_r, Y - Y_r), world"),
    "q_tilde": ((3,), "rad, m, m", "transformed error q_r^-1 o q, reference frame"),
    "eta": ((3,), "rad/s, m/s, m/s", "measured (omega, v_x, v_y), body frame"),
    "eta_cmd": ((2,), "rad/s, m/s", "commanded (omega_d, v_xd) after scaling, body frame"),
    "z": ((3,), "rad, m, m", "auxiliary error z of (22)"),
    "z_s": ((), "m", "filtered error z_s of (45)"),
    "Omega": ((), "rad/s", "oscillator frequency Omega (tau time)"),
    "xi": ((2,), "-", "oscillator state xi"),
    "phi": ((4,), "-", "scaling functions (1phi11, 1phi22, 2phi12, 2phi22)"),
    "p_ix": ((), "m", "ICR x-coordinate -v_y/omega, body frame; NaN where |omega| ~ 0"),
    "torque": ((2,), "N m", "(tau_L, tau_R) per side; NaN on velocity-input plants"),
    "saturated": ((), "-", "fraction of the physics steps since the last sample that saturated"),
    "wheel_speed": ((4,), "rad/s", "wheel spin rates, paper order 1 FL, 2 RL, 3 RR, 4 FR"),
    "wheel_slip": ((4,), "m/s", "longitudinal slip r*w_i - v_xi"),
    "wheel_vy": ((4,), "m/s", "lateral contact velocity v_y + omega x_i, body frame"),
    "wheel_normal": ((4,), "N", "normal force N_i"),
    "mu": ((4,), "-", "friction coefficient in force at each wheel from t on"),
    "mu_hat": ((), "-", "online friction estimate at this tick; NaN where none runs"),
    "mu_limit": ((), "-", "friction the limits were read at this tick; NaN when they are fixed"),
    "a_max": ((), "m/s^2", "the scaling's limit on |v_x omega| at this tick; NaN, scaling off"),
    "wheel_xy": ((4, 2), "m", "wheel contact points (X, Y), world frame"),
}


@dataclass
class RunLog:
    """Signals of one run plus metadata (scenario name, plant, dt, a, b, ...).

    ``signals`` maps names of ``SIGNALS`` (and optionally extra ``body_pos``/``body_quat`` arrays
    for the 3D view: (N, n_bodies, 3) world positions [m] and (N, n_bodies, 4) w,x,y,z quaternions,
    with ``meta["bodies"]`` naming the bodies) to arrays whose first axis is the sample.
    """

    signals: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if "t" not in self.signals:
            raise InputError("run log: the time vector 't' is missing")
        n = len(self.signals["t"])
        for name, arr in self.signals.items():
            if len(arr) != n:
                raise InputError(f"run log: signal {name!r} has {len(arr)} samples, 't' has {n}")
            spec = SIGNALS.get(name)
            if spec is not None and arr.shape[1:] != spec[0]:
                raise InputError(
                    f"run log: signal {name!r} has shape {arr.shape[1:]}, expected {spec[0]}"
                )

    @property
    def n(self) -> int:
        """Number of samples."""
        return len(self.signals["t"])

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise InputError(f"run log: no signal {name!r}") from None

    def save(self, path: str | Path) -> None:
        """Write ``trajectory.npz``: the arrays plus ``meta`` as a JSON string."""
        np.savez_compressed(path, **self.signals, __meta__=np.array(json.dumps(self.meta)))

    @classmethod
    def load(cls, path: str | Path) -> RunLog:
        """Read a ``trajectory.npz`` written by ``save``.

        Raises:
            InputError: one line naming the file, when it is missing, is not an ``.npz`` of
                numbers (another file, pickled objects), is truncated or damaged, or does not
                hold a run's log (no ``t``, arrays of other lengths or shapes, bad metadata).
        """
        p = Path(path)
        if not p.is_file():
            raise InputError(f"run log: no such file {p}")
        try:
            with p.open("rb") as fh:
                magic = fh.read(4)
            if magic != b"PK\x03\x04":  # every .npz is a zip archive
                raise ValueError("not an .npz archive of arrays")
            with np.load(p, allow_pickle=False) as f:
                signals = {k: f[k] for k in f.files if k != "__meta__"}
                meta = json.loads(str(f["__meta__"])) if "__meta__" in f.files else {}
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
            why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise InputError(
                f"run log: {p}: not a run's trajectory.npz (truncated, damaged or another file: "
                f"{type(exc).__name__}: {why})"
            ) from None
        if not isinstance(meta, dict):
            raise InputError(f"run log: {p}: __meta__ is not a JSON object")
        try:
            return cls(signals, meta)
        except InputError as exc:
            raise InputError(f"{str(exc).replace('run log: ', f'run log: {p}: ', 1)}") from None


#: Fraction of the memory available when a batch starts that its log may take.
MEMORY_FRACTION = 0.8


def _floats_per_sample(n_bodies: int) -> int:
    """Float64 values per logged sample of one robot: every signal, plus the 3D body poses."""
    per = sum(int(np.prod(shape, dtype=int)) for shape, _, _ in SIGNALS.values())
    return per + 7 * n_bodies  # body_pos (3) and body_quat (4) per body


def available_memory() -> int:
    """Bytes of memory available to a new allocation now: MemAvailable of /proc/meminfo (Linux),
    else the physical memory (sysconf)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not a POSIX system
        return 1 << 62


def _gib(n: float) -> str:
    return f"{n / 2**30:.3g} GiB"


def check_memory(n_robots: int, n_samples: float, n_bodies: int, what: str) -> float:
    """Refuse, before anything runs, a log of n_robots x n_samples that would not fit in memory.

    Args:
        n_robots: robots in the batch.
        n_samples: samples per robot (``ssmr_mj.batch.log_samples``); an absurd duration's
            count (1e300 s: some 1e302 samples) is measured as a float, and refused.
        n_bodies: bodies whose 3D poses are logged (0 on the paper's plants).
        what: the run's name for the message.

    Returns:
        The log's size [bytes].

    Raises:
        InputError: one line with the estimate, when it exceeds ``MEMORY_FRACTION`` of the memory
            available now.
    """
    need = float(n_robots) * float(n_samples) * _floats_per_sample(n_bodies) * 8.0
    avail = available_memory()
    if need > MEMORY_FRACTION * avail:
        per = _floats_per_sample(n_bodies) * 8
        raise InputError(
            f"{what}: the log would need {_gib(need)} ({n_robots} robot(s) x {n_samples:.4g} "
            f"samples x {per} bytes), more than {MEMORY_FRACTION:.0%} of the {_gib(avail)} "
            "available; shorten the duration, raise rates.log_dt or run fewer robots at once"
        )
    return need


class BatchLog:
    """The preallocated log of N robots: ``signals[name]`` has shape (N, n_max, *shape).

    Every value starts as NaN; robot i fills its samples 0 .. ``count[i]`` - 1 in order, and a
    robot that stops early keeps NaN after its last sample. Names, units and frames: ``SIGNALS``;
    with bodies, also ``body_pos`` (N, n_max, n_bodies, 3) world [m] and ``body_quat``
    (N, n_max, n_bodies, 4) w, x, y, z.

    Args:
        n_robots: N >= 1.
        n_samples: n_max >= 1, samples per robot.
        n_bodies: bodies with 3D poses (0: no body arrays).
    """

    def __init__(self, n_robots: int, n_samples: int, n_bodies: int = 0) -> None:
        if n_robots < 1 or n_samples < 1 or n_bodies < 0:
            raise InputError(
                f"batch log: needs n_robots >= 1, n_samples >= 1, n_bodies >= 0, got "
                f"{n_robots}, {n_samples}, {n_bodies}"
            )
        self.n_robots = int(n_robots)
        self.n_samples = int(n_samples)
        self.n_bodies = int(n_bodies)
        shapes: dict[str, tuple[int, ...]] = {
            name: shape for name, (shape, _, _) in SIGNALS.items()
        }
        if n_bodies:
            shapes["body_pos"] = (n_bodies, 3)
            shapes["body_quat"] = (n_bodies, 4)
        self.signals: dict[str, np.ndarray] = {
            name: np.full((n_robots, n_samples, *shape), np.nan) for name, shape in shapes.items()
        }
        self.count = np.zeros(n_robots, dtype=np.int64)

    @staticmethod
    def nbytes(n_robots: int, n_samples: int, n_bodies: int = 0) -> int:
        """Size of the log's arrays [bytes], before allocating them."""
        return int(n_robots) * int(n_samples) * _floats_per_sample(n_bodies) * 8

    def run_log(self, i: int, meta: dict[str, Any] | None = None) -> RunLog:
        """Robot i's samples as a ``RunLog`` (copies, so the batch's arrays can be freed)."""
        n = int(self.count[i])
        return RunLog({k: v[i, :n].copy() for k, v in self.signals.items()}, dict(meta or {}))


# --------------------------------------------------------------------------------------------
# filling a batch's log: the loop's own signals of one sample (the plant writes its measurement)


@kernel
def _error_row(q, q_r, i, out):  # type: ignore[no-untyped-def]
    w = py_remainder(q[i, 0] - q_r[i, 0], 2.0 * math.pi)
    out[0] = math.pi if w == -math.pi else w
    out[1] = q[i, 1] - q_r[i, 1]
    out[2] = q[i, 2] - q_r[i, 2]


class SampleInputs(NamedTuple):
    """What :func:`fill_sample` reads at a sample (and the counters it moves on): the loop's
    arrays, bound once per run (``ssmr_mj.loop.ClosedLoop.reset``). Every array has the robot
    first (N robots).

    Attributes:
        dt: physics time step [s].
        tau: (N,) scaled time [s] (reference clock).
        s: (N,) scaling factor of the held command [-].
        ref_q: (N, 3) reference pose (theta_r [rad], X_r [m], Y_r [m]), world frame.
        q: (N, 3) measured pose (theta [rad], X [m], Y [m]), world frame.
        eta_d: (N, 2) held command (omega_d [rad/s], v_xd [m/s]), body frame, after scaling.
        cmd: (N,) the law's last output as records (``controllers.laws.CMD_DTYPE``), the loop's
            view of its (N, N_CMD) command array.
        mu_now: (N, 4) friction coefficient in force at each wheel [-], paper order.
        has_mu: whether ``mu_now`` is logged (a terrain is set).
        mu_hat: (N,) online friction estimate [-] (NaN where none runs).
        mu_used: (N,) friction the limits were read at [-] (NaN when they are fixed).
        scaled: (N,) bool, whether the robot's command is scaled.
        limits: (N, n_limits) the scaling's limits (``ssmr_mj.limits``), a_max [m/s^2] in
            column ``a_col``.
        a_col: the column of a_max in ``limits``.
        torque_plant: whether the plant takes side torques (else no torques are logged).
        tau_side: (N, 2) side torques (tau_L, tau_R) [N m] applied since t_k.
        moving: (N,) bool, the robot got torques in the last physics step.
        last_sample: (N,) int64, the physics step of each robot's last sample (-1: none);
            set to this sample's step.
        sat_steps: (N,) int64, saturated torque steps since the last sample; reset to 0.
        count: (N,) int64, samples logged per robot; counted up.
    """

    dt: float
    tau: np.ndarray
    s: np.ndarray
    ref_q: np.ndarray
    q: np.ndarray
    eta_d: np.ndarray
    cmd: np.ndarray
    mu_now: np.ndarray
    has_mu: bool
    mu_hat: np.ndarray
    mu_used: np.ndarray
    scaled: np.ndarray
    limits: np.ndarray
    a_col: int
    torque_plant: bool
    tau_side: np.ndarray
    moving: np.ndarray
    last_sample: np.ndarray
    sat_steps: np.ndarray
    count: np.ndarray


class SampleLog(NamedTuple):
    """The log arrays :func:`fill_sample` writes: ``BatchLog.signals`` of these names (each
    (N, n_max, *shape); shapes, units and frames as ``SIGNALS``). The plant writes the others
    (its measurement, ``ssmr_mj.plant_base.MeasuredLog``)."""

    t: np.ndarray
    tau: np.ndarray
    s: np.ndarray
    q_r: np.ndarray
    err: np.ndarray
    eta_cmd: np.ndarray
    Omega: np.ndarray
    q_tilde: np.ndarray
    z: np.ndarray
    xi: np.ndarray
    phi: np.ndarray
    z_s: np.ndarray
    mu: np.ndarray
    mu_hat: np.ndarray
    mu_limit: np.ndarray
    a_max: np.ndarray
    torque: np.ndarray
    saturated: np.ndarray

    @classmethod
    def of(cls, signals: dict[str, np.ndarray]) -> SampleLog:
        """The record of a batch log's ``signals`` (views, not copies)."""
        return cls(*(signals[name] for name in cls._fields))


@kernel
def fill_sample(inp, out, which, row, k):  # type: ignore[no-untyped-def]
    """Sample ``row`` of the robots in ``which`` (N,) bool at physics step k: the loop's signals
    (``out``, a :class:`SampleLog`) from its arrays (``inp``, a :class:`SampleInputs`): the
    tick's command and law outputs (``cmd``, records ``controllers.laws.CMD_DTYPE``, read by
    name), the clock, the reference, the error, the friction in force where ``has_mu``, the
    estimate and the limit, the torques and the fraction of saturated torque steps since the
    last sample; then the robot's sample is counted (``count``). The plant writes its own
    measurement (q, eta, wheels, loads) into the same row."""
    for i in range(which.shape[0]):
        if not which[i]:
            continue
        c = inp.cmd[i]
        qt, z, phi = c.q_tilde, c.z, c.phi  # the record's fields, once
        out.t[i, row] = k * inp.dt
        out.tau[i, row] = inp.tau[i]
        out.s[i, row] = inp.s[i]
        for j in range(3):
            out.q_r[i, row, j] = inp.ref_q[i, j]
            out.q_tilde[i, row, j] = qt[j]
            out.z[i, row, j] = z[j]
        _error_row(inp.q, inp.ref_q, i, out.err[i, row])
        out.eta_cmd[i, row, 0], out.eta_cmd[i, row, 1] = inp.eta_d[i, 0], inp.eta_d[i, 1]
        out.Omega[i, row] = c.Omega
        out.xi[i, row, 0], out.xi[i, row, 1] = c.xi[0], c.xi[1]
        out.z_s[i, row] = c.z_s
        for j in range(4):
            out.phi[i, row, j] = phi[j]
            if inp.has_mu:
                out.mu[i, row, j] = inp.mu_now[i, j]
        out.mu_hat[i, row] = inp.mu_hat[i]
        out.mu_limit[i, row] = inp.mu_used[i]
        out.a_max[i, row] = inp.limits[i, inp.a_col] if inp.scaled[i] else math.nan
        if inp.torque_plant:
            out.torque[i, row, 0] = inp.tau_side[i, 0]
            out.torque[i, row, 1] = inp.tau_side[i, 1]
            # torque steps since the last sample: one per physics step the robot moved, the step
            # of that sample included (the torque layer runs before the sample), this one's only
            # when it moved
            steps = k - inp.last_sample[i] - 1 + (1 if inp.moving[i] else 0)
            out.saturated[i, row] = inp.sat_steps[i] / steps if steps > 0 else math.nan
            inp.sat_steps[i] = 0
        inp.last_sample[i] = k
        inp.count[i] += 1
