"""A run's velocity limits from the model and the scenario, and the limits that follow friction.

**One typed path.** :func:`resolve_limits` turns a scenario's ``[limits]`` section, on its model
(the robot's geometry, its ICR boundary table, its plant kind), into :class:`RobotLimits`: the
``controllers.scaling.VelocityLimits`` and ``RateLimits`` the scaling keeps, and how they follow
friction. Every default is filled in here and nowhere else:

- ``wheel_speed_max`` = (1 - ``motor_headroom``) x the motors' no-load speed; ``v_max`` =
  r x that; ``omega_max`` = r x that / c;
- ``a_max`` from ``a_max_from`` (``A_MAX_MODES``):

  - ``"fixed"``: one number for the run: ``[limits] a_max`` if given; else on the MuJoCo plant
    ``safety`` x the model's measured ICR boundary at the paper's lowest friction 0.4
    (``ssmr_mj.model.measured_vx_omega_limit``); on the paper's plants (or a robot without a
    table) ``safety`` x the corrected friction bound (13) at the lowest mu_i of the schedules;
  - ``"estimate"`` (the default on the MuJoCo plant when the robot has a table and a_max is not
    given): the limits follow the online friction estimate mu_hat
    (``controllers.friction_estimate``: gyro, wheel speeds, commanded torques; never the true mu);
  - ``"oracle"``, for comparison only: they follow the wheels' true friction, the lowest of the
    four (MuJoCo plant), or on the paper's plants a_max = ``safety`` x (13) at the wheels' true
    mu_i(t) (Proposition 1 with the friction in force; v_max and the rates stay fixed there, a
    missed tick is held as below).

  The paper's velocity plants take velocities and have no torques to estimate from: there
  ``"fixed"`` is the default and ``"estimate"`` is refused.

**Following friction** (MuJoCo plant), at every control tick with mu the estimate (or the lowest
true mu_i) and f = min(1, mu / ``MU_REF``), ``MU_REF`` = 0.4 the friction the fixed limits are
read at:

- a_max = ``safety`` x the table's conservative boundary a_max(mu) (``IcrBoundary.a_max``),
  falling with it at once; a higher step of the table is climbed gradually, at most
  ``safety`` x the table's steepest slope x the estimate's ``rise_rate`` per second (0.18 m/s^2
  per s for the MMS): the estimate rises slowly, and so does the limit, though the table is a
  staircase;
- v_max and the rate limits (accel_max, alpha_max) = their fixed values x f;
- at a tick where no scaling can hold the rate limits (the law's command jumps: its heading
  error wrapping at pi reverses it), the command moves from the last one towards the scaled one
  by at most the rate limits (``ssmr_mj.loop``; in fixed mode that tick is let through, as it
  always was). Each tick of that kind still counts in ``rate_limit_misses``.

At and above ``MU_REF`` every limit equals the fixed one (the table is flat there). Why each
piece is needed, measured: docs/friction_estimate.md.

**Below the table.** The table starts at its lowest measured friction (0.1 for the MMS); a
friction below it gets the table's lowest a_max, the boundary measured at 0.1 (it holds the ICR
only down to mu = 0.1). The ticks it happens are counted (``FrictionLimit.clamped``,
``metrics.json`` ``a_max_clamped_ticks``) and the values are in the log (``mu_limit``,
``a_max``). Stopping the robot instead would end runs on the estimate's downward noise (it errs
low by design), and v_max and the rates keep shrinking with mu below 0.1.

``VelocityLimits`` of a robot whose limits follow friction hold the ceilings: its fixed v_max
and rates, and a_max = ``safety`` x the table's highest boundary; the limits in force never
exceed them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

import mujoco
import numpy as np

from ssmr_mj.controllers._bind import bind_kernel
from ssmr_mj.controllers._jit import kernel
from ssmr_mj.controllers.friction_estimate import FrictionEstimateParams, FrictionEstimatorBatch
from ssmr_mj.controllers.scaling import LIMITS, RateLimits, VelocityLimits, a_max_from_friction

from .errors import InputError
from .icr_boundary import PAPER_MU_LOW, IcrBoundary
from .model import RobotIds, wheel_spin_inertia
from .plant_base import Geometry

if TYPE_CHECKING:  # the scenario's section (scenario.py does not import this module)
    from .scenario import LimitsSection

__all__ = [
    "A_MAX_MODES",
    "GYRO_SENSOR",
    "FrictionLimit",
    "RobotLimits",
    "resolve_limits",
]

#: The ways the scaling's bound on |v_x omega| is chosen (``[limits] a_max_from``).
A_MAX_MODES: tuple[str, ...] = ("estimate", "oracle", "fixed")
AMaxFrom = Literal["estimate", "oracle", "fixed"]
#: The gyro the estimate reads (its z: the yaw rate), by name in the MJCF.
GYRO_SENSOR = "imu_gyro"
#: The friction at and above which a limit that follows friction equals the fixed one [-]: the
#: fixed a_max is read there (the paper's lowest mu), and the rate limits shrink below it.
MU_REF = PAPER_MU_LOW
#: Columns of a_max and v_max in the packed limits (``controllers.scaling.LIMITS``).
A_MAX_COL = LIMITS.index("a_max")
_A_COL, _V_COL = A_MAX_COL, LIMITS.index("v_max")
# per-robot mode codes of the per-tick kernel
_FIXED, _ESTIMATE, _ORACLE_TABLE, _ORACLE_BOUND = 0, 1, 2, 3
_NO_ROBOTS = np.empty(0, dtype=np.intp)  # what tick returns when every estimate is finite
_NO_ROBOTS.setflags(write=False)


@dataclass(frozen=True)
class RobotLimits:
    """One robot's limits, resolved on its model (module docstring).

    Attributes:
        velocity: what the scaling keeps, or None with scaling off; its ``a_max`` is the fixed
            bound, or the ceiling of a bound that follows friction.
        rates: the command rate limits, or None (off, or scaling off).
        a_max_from: ``"estimate"``, ``"oracle"`` or ``"fixed"``, as it runs.
        a_max: ``velocity.a_max`` [m/s^2], also when scaling is off (reported).
        safety: the factor on the boundary [-].
        estimate: the estimate's settings.
        boundary: the robot's ICR boundary table, or None.
    """

    velocity: VelocityLimits | None
    rates: RateLimits | None
    a_max_from: AMaxFrom
    a_max: float
    safety: float
    estimate: FrictionEstimateParams
    boundary: IcrBoundary | None


def resolve_limits(
    section: LimitsSection,
    *,
    plant_kind: str,
    scene: Path,
    geometry: Geometry,
    mu_bounds: tuple[np.ndarray, np.ndarray],
    boundary: IcrBoundary | None,
    gyro: bool,
) -> RobotLimits:
    """The one path from the model and the scenario's ``[limits]`` to the scaling's limits.

    Args:
        section: the scenario's ``LimitsSection``.
        plant_kind: ``"mujoco"``, ``"ideal"`` or ``"unicycle"``.
        scene: the MJCF scene (named in the messages).
        geometry: the robot read from the compiled model.
        mu_bounds: the lowest and highest friction (4,) each wheel will see [-] (the schedules'
            and patches' bounds, or the MJCF's mu).
        boundary: the robot's ICR boundary table (on the MuJoCo plant; ``icr_boundary_path``),
            or None. The scene's table, gyro and geometry are read once for all the robots of a
            batch (``ssmr_mj.batch.ResolvedScene``).
        gyro: the model has the estimate's gyro ``GYRO_SENSOR``.

    Raises:
        InputError: a mode that cannot run here (one line: why, and what to use), or the
            friction bounds not finite and > 0.
    """
    lo, hi = (np.broadcast_to(np.asarray(b, dtype=float), (4,)) for b in mu_bounds)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo > 0)):
        raise InputError(f"limits: mu bounds must be finite and > 0, got {lo}, {hi}")
    g = geometry
    w = (
        section.wheel_speed_max
        if section.wheel_speed_max is not None
        else (1.0 - section.motor_headroom) * g.wheel_speed_max
    )
    v = section.v_max if section.v_max is not None else g.r * w
    om = section.omega_max if section.omega_max is not None else g.r * w / g.c
    torque = plant_kind == "mujoco"
    mode = section.a_max_from  # a known mode, not beside a given a_max: LimitsSection checks
    if mode is None:
        mode = "estimate" if boundary is not None and gyro and section.a_max is None else "fixed"
    if mode == "estimate" and not torque:
        raise InputError(
            f"limits.a_max_from = 'estimate': the {plant_kind} plant takes velocities and has no "
            "torques to estimate friction from; use 'fixed' or 'oracle'"
        )
    if mode != "fixed" and torque and boundary is None:
        raise InputError(
            f"limits.a_max_from = {mode!r} needs the robot's ICR boundary table (icr_boundary.csv "
            f"beside its MJCF, docs/robots.md); the scene {scene} has none: use 'fixed'"
        )
    if mode == "estimate" and not gyro:
        raise InputError(
            f"limits.a_max_from = 'estimate' reads the gyro {GYRO_SENSOR!r}; the scene {scene} "
            "has none: use 'fixed'"
        )
    safety = section.safety
    if mode == "fixed":
        if section.a_max is not None:
            a = section.a_max
        elif boundary is not None:
            a = section.safety * boundary.a_max(PAPER_MU_LOW)
        else:
            a = a_max_from_friction(lo.tolist(), g.g, g.a, g.b, safety)
    elif boundary is not None:
        a = safety * float(boundary.limit[-1])
    else:  # the oracle on a paper plant: (13) at the highest friction the wheels will see
        a = a_max_from_friction(hi.tolist(), g.g, g.a, g.b, safety)
    a = float(a)
    vel = VelocityLimits(float(v), float(om), float(w), a, g.c, g.r) if section.scaling else None
    rates = (
        RateLimits(section.accel_max, section.alpha_max)
        if section.scaling and section.accel_max is not None and section.alpha_max is not None
        else None
    )
    return RobotLimits(vel, rates, mode, a, float(safety), section.friction_estimate, boundary)


class FollowTable(NamedTuple):
    """What the limits that follow friction read of each robot (fixed for a batch's life; N
    robots, the robot first).

    Attributes:
        mode: (N,) int64, how a_max is read (fixed, estimate, oracle on the table, oracle (13)).
        safety: (N,) the factor on a_max [-].
        loads: (4,) static loads N_i [N], paper order.
        mass: the robot's mass m [kg].
        tmu: (K,) the ICR boundary table's friction column [-], increasing.
        tlim: (K,) its a_max column [m/s^2].
        v0: (N,) the fixed v_max [m/s], scaled by f = min(1, mu_used / mu_ref).
        rated: (N,) bool, the robot has rate limits.
        rates0: (N, 2) the fixed rate limits (alpha_max [rad/s^2], accel_max [m/s^2]).
        mu_ref: the friction at and above which f = 1 [-] (``MU_REF``).
        a_rise: (N,) the fastest rise of a_max to a higher step of the table [m/s^3].
    """

    mode: np.ndarray
    safety: np.ndarray
    loads: np.ndarray
    mass: float
    tmu: np.ndarray
    tlim: np.ndarray
    v0: np.ndarray
    rated: np.ndarray
    rates0: np.ndarray
    mu_ref: float
    a_rise: np.ndarray


class FollowState(NamedTuple):
    """What the limits that follow friction read and keep per robot between ticks (N robots).

    Attributes:
        mu_hat: (N,) the friction estimate [-] (read; NaN where none runs).
        mu_used: (N,) the friction the last a_max was read at [-] (written).
        clamped: (N,) int64 ticks whose friction lay below the table's lowest mu (counted).
        a_prev: (N,) the last a_max on the table [m/s^2] (NaN: none yet).
    """

    mu_hat: np.ndarray
    mu_used: np.ndarray
    clamped: np.ndarray
    a_prev: np.ndarray


@kernel
def _follow_batch(tab, st, mu_true, active, limits, rates, tick):  # type: ignore[no-untyped-def]
    """Per active robot that follows friction (``tab``: a :class:`FollowTable`, ``st``: a
    :class:`FollowState`): mu_used, from mu_hat or the lowest of the four in force
    ``mu_true`` (N, 4); on the table, a_max = safety * a_max(mu_used), v_max = v0 * f and
    (rated robots) rates = rates0 * f, f = min(1, mu_used / mu_ref); on a paper plant a_max =
    safety * (13) at its mu_i; into ``limits`` (N, 6) and ``rates`` (N, 2); ``tick`` [s] the
    time since the last tick. Returns the number of active estimate robots whose mu_hat is not
    finite (left untouched)."""
    mode, mu_hat, mu_used, safety = tab.mode, st.mu_hat, st.mu_used, tab.safety
    tmu, tlim, a_prev = tab.tmu, tab.tlim, st.a_prev
    bad = 0
    for i in range(mode.shape[0]):
        md = mode[i]
        if not active[i] or md == _FIXED:
            continue
        if md == _ESTIMATE:
            mu = mu_hat[i]
            if not math.isfinite(mu):
                bad += 1
                continue
        else:
            mu = mu_true[i, 0]
            for k in range(1, 4):
                mu = min(mu, mu_true[i, k])
        mu_used[i] = mu
        if md == _ORACLE_BOUND:  # (13): sum(mu_k N_k) / m at the wheels' own mu
            s = 0.0
            for k in range(4):
                s += mu_true[i, k] * tab.loads[k]
            limits[i, _A_COL] = safety[i] * s / tab.mass
            continue
        f = min(1.0, mu / tab.mu_ref)
        limits[i, _V_COL] = tab.v0[i] * f
        if tab.rated[i]:
            rates[i, 0] = tab.rates0[i, 0] * f
            rates[i, 1] = tab.rates0[i, 1] * f
        if mu < tmu[0]:
            st.clamped[i] += 1
            mu = tmu[0]
        j = 0
        while j + 1 < tmu.shape[0] and tmu[j + 1] <= mu:
            j += 1
        a = safety[i] * tlim[j]
        prev = a_prev[i]
        if prev == prev and a > prev:  # a higher step of the table is taken gradually
            a = min(a, prev + tab.a_rise[i] * tick)
        a_prev[i] = a
        limits[i, _A_COL] = a
    return bad


class FrictionLimit:
    """The per-tick a_max of a batch's robots, and the friction estimate of a torque plant.

    Args:
        robots: each robot's :class:`RobotLimits` (from :func:`resolve_limits`).
        geometry: the robot (shared by the batch).
        model: the compiled scene on a torque plant (the estimate's wheel inertia and gyro), else
            None: then no estimate runs.
        mu_model: the MJCF's wheel friction [-] (the true friction when there are no schedules).

    Attributes:
        estimator: the ``FrictionEstimatorBatch`` (torque plants; it runs in every mode, so a
            fixed run logs what the estimate would have said), or None.
        follows: (N,) bool, the robots whose a_max follows friction.
        rated: (N,) bool, the robots with rate limits.
        rates0: (N, 2) their fixed (alpha_max [rad/s^2], accel_max [m/s^2]) (1 where none): the
            rates in force start there and are scaled from them.
        mu_used: (N,) the friction the last tick's a_max was read at [-] (NaN: fixed).
        clamped: (N,) ticks whose friction lay below the table's lowest mu (module docstring).
    """

    def __init__(
        self,
        robots: Sequence[RobotLimits],
        geometry: Geometry,
        model: mujoco.MjModel | None,
        mu_model: float,
    ) -> None:
        n = len(robots)
        boundary = next((r.boundary for r in robots if r.boundary is not None), None)
        self._tmu = np.ascontiguousarray(boundary.mu if boundary is not None else [1.0])
        self._tlim = np.ascontiguousarray(boundary.limit if boundary is not None else [1.0])
        bound = model is None
        self.mode = np.array(
            [
                _FIXED
                if r.a_max_from == "fixed" or r.velocity is None
                else _ESTIMATE
                if r.a_max_from == "estimate"
                else (_ORACLE_BOUND if bound else _ORACLE_TABLE)
                for r in robots
            ],
            dtype=np.int64,
        )
        self.follows = self.mode != _FIXED  # the modes never change
        self.safety = np.array([r.safety for r in robots], dtype=float)
        self._loads = np.ascontiguousarray(geometry.static_loads, dtype=float)
        self._mass = float(geometry.m)
        self._mu_model = np.full((n, 4), float(mu_model))
        self.mu_used = np.full(n, np.nan)
        self.clamped = np.zeros(n, dtype=np.int64)
        self.estimator: FrictionEstimatorBatch | None = None
        self._gyro_col = -1
        if model is not None:
            ids = RobotIds.resolve(model)
            spin = [
                wheel_spin_inertia(model, int(b), int(d))
                for b, d in zip(ids.wheel_bodies, ids.wheel_dofs, strict=True)
            ]
            sensor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, GYRO_SENSOR)
            if sensor >= 0:  # without a gyro no robot is in estimate mode (resolve_limits)
                self._gyro_col = int(model.sensor_adr[sensor]) + 2  # body z: the yaw rate
                g = geometry
                self.estimator = FrictionEstimatorBatch(
                    [r.estimate for r in robots],
                    I=g.I, wheel_x=g.wheel_x, wheel_y=g.wheel_y, r=g.r,
                    wheel_inertia=spin, loads=g.static_loads, tau_max=g.tau_max,
                    no_load_speed=g.wheel_speed_max,
                )  # fmt: skip
        self._nan = np.full(n, np.nan)
        self._v0 = np.array([r.velocity.v_max if r.velocity else 1.0 for r in robots])
        # a higher step of the table is climbed no faster than the estimate's rise would climb
        # the table's steepest part: a_max rises at most safety x that slope x rise_rate
        slope = float(np.max(np.diff(self._tlim) / np.diff(self._tmu))) if self._tmu.size > 1 else 0
        self._a_rise = np.array([r.safety * slope * r.estimate.rise_rate for r in robots])
        self._a_prev = np.full(n, np.nan)
        self.rated = np.array([r.rates is not None for r in robots])
        self.rates0 = np.array(
            [(r.rates.alpha_max, r.rates.accel_max) if r.rates else (1.0, 1.0) for r in robots]
        )
        self._table = FollowTable(
            mode=self.mode, safety=self.safety, loads=self._loads, mass=self._mass,
            tmu=self._tmu, tlim=self._tlim, v0=self._v0, rated=self.rated, rates0=self.rates0,
            mu_ref=MU_REF, a_rise=self._a_rise,
        )  # fmt: skip
        self._state = FollowState(self.mu_hat, self.mu_used, self.clamped, self._a_prev)
        # _follow_batch bound to the arrays of the last tick (an array keeps its type for life)
        self._follow: Callable[..., int] | None = None
        self._follow_on: tuple[np.ndarray, ...] = (self._nan,) * 4

    @property
    def mu_hat(self) -> np.ndarray:
        """(N,) the friction estimate [-] (NaN where none runs)."""
        return self.estimator.mu_hat if self.estimator is not None else self._nan

    def reset(self) -> None:
        """Every robot's estimate and counters back to the start."""
        if self.estimator is not None:
            self.estimator.reset()
        self.mu_used[:] = np.nan
        self.clamped[:] = 0
        self._a_prev[:] = np.nan

    def bind(
        self, plant: Any, tau_side: np.ndarray, dt: float, moving: np.ndarray
    ) -> Callable[[], object] | None:
        """The per-physics-step measurement of the estimate, bound to the plant's gyro (its
        sensordata), wheel speeds and the loop's side torques; None without an estimate."""
        if self.estimator is None:
            return None
        imu = plant.batch.bind("sensordata")
        return self.estimator.bind(imu, self._gyro_col, plant.wheel_speed, tau_side, dt, moving)

    def measurement(self) -> tuple[np.ndarray, int] | None:
        """(the estimate's records, the sensordata column of the gyro's yaw rate) that its
        per-step measurement reads (for a native tick, ``ssmr_mj.plant.native``); None without
        an estimate."""
        if self.estimator is None:
            return None
        return self.estimator.records, self._gyro_col

    def tick(
        self,
        mu_true: np.ndarray | None,
        active: np.ndarray,
        limits: np.ndarray,
        rates: np.ndarray,
        tick: float,
    ) -> np.ndarray:
        """The control tick: update the estimate, then write a_max of every active robot that
        follows friction into ``limits`` (N, 6) (column ``A_MAX_COL``).

        Args:
            mu_true: (N, 4) the friction in force [-] (None: the MJCF's, no schedules).
            active: (N,) bool.
            limits: the packed limits the scaling reads.
            rates: (N, 2) the rate limits in force (``rates0`` x f for the rated robots).
            tick: the time since the last tick [s].

        Returns:
            The indices of the active robots whose mu_hat is not finite (the caller stops them;
            their a_max is left as it was).
        """
        if self.estimator is not None:
            self.estimator.update(tick, active)
        mu = self._mu_model if mu_true is None else mu_true
        old = self._follow_on
        if (
            self._follow is None
            or mu is not old[0]
            or active is not old[1]
            or limits is not old[2]
            or rates is not old[3]
        ):
            on = (mu, active, limits, rates)
            self._follow = bind_kernel(  # type: ignore[assignment]
                _follow_batch, self._table, self._state, *on, given=(float(tick),)
            )
            self._follow_on = on
        bad = self._follow(float(tick))  # type: ignore[misc]
        if bad == 0:
            return _NO_ROBOTS
        return np.flatnonzero(active & (self.mode == _ESTIMATE) & ~np.isfinite(self.mu_hat))
