"""The paper's plants for N robots: ``IdealBatchPlant`` (Coulomb) and ``UnicycleBatchPlant``."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Literal, Self

import numpy as np

from ssmr_mj.controllers._bind import bind_kernel
from ssmr_mj.controllers._checks import finite

from .. import model as _model
from ..errors import InputError
from ..friction.terrain import wheel_points_batch
from ..plant_base import (
    BoundMeasure,
    Geometry,
    MeasuredLog,
    active_mask,
    check_out,
    collect_failures,
    float_rows,
    friction_rows,
    rows,
)
from .kernels import (
    _COULOMB,
    _UNICYCLE,
    NONFINITE,
    PAR,
    _command,
    _measure,
    _velocity_step,
)

# --------------------------------------------------------------------------------------------
# Validation helpers: one-line typed errors naming what is wrong
# --------------------------------------------------------------------------------------------


def _finite_scalar(name: str, value: object) -> float:
    """``value`` as a finite float, else InputError naming ``name``."""
    return finite(name, value, InputError)


def _check_geometry(geometry: Geometry) -> Geometry:
    if not isinstance(geometry, Geometry):
        raise InputError(f"geometry must be a ssmr_mj.plant_base.Geometry, got {type(geometry)}")
    for name in ("a", "b", "c", "r", "m", "g"):
        val = getattr(geometry, name)
        if not (math.isfinite(val) and val > 0.0):
            raise InputError(f"geometry.{name} must be finite and > 0, got {val}")
    return geometry


def _model_defaults(
    geometry: Geometry | None, dt: float | None, mu: object | None
) -> tuple[Geometry, float, object]:
    """Fill geometry, dt and mu from the compiled default MJCF where not given (one compile)."""
    if geometry is None or dt is None or mu is None:
        mj_model, ids = _model.load_robot()
        if geometry is None:
            geometry = _model.read_geometry(mj_model, ids)
        if dt is None:
            dt = float(mj_model.opt.timestep)
        if mu is None:
            mu = _mjcf_mu(mj_model, ids)
    geometry = _check_geometry(geometry)
    dt = _finite_scalar("dt", dt)
    if dt <= 0.0:
        raise InputError(f"dt must be > 0 [s], got {dt}")
    return geometry, dt, mu


def _mjcf_mu(mj_model: object, ids: _model.RobotIds | None = None) -> np.ndarray:
    """The wheel geoms' sliding friction [-] of a compiled model, paper order."""
    ids = _model.RobotIds.resolve(mj_model) if ids is None else ids  # type: ignore[arg-type]
    return np.array(mj_model.geom_friction[ids.wheel_geoms, 0], dtype=float)  # type: ignore[attr-defined]


def _model_args(mj_model: object, mu: object | None) -> tuple[Geometry, float, object]:
    """A compiled model's (geometry, dt [s], mu [-]) for a plant's constructor (``from_model``):
    its Geometry, its time step and, unless ``mu`` is given, its wheel geoms' sliding friction;
    the model's names resolved once."""
    ids = _model.RobotIds.resolve(mj_model)  # type: ignore[arg-type]
    geometry = _model.read_geometry(mj_model, ids)  # type: ignore[arg-type]
    mu = _mjcf_mu(mj_model, ids) if mu is None else mu
    return geometry, float(mj_model.opt.timestep), mu  # type: ignore[attr-defined]


# --------------------------------------------------------------------------------------------
# The batch plants
# --------------------------------------------------------------------------------------------


class _VelocityBatch:
    """N robots of a velocity-input plant: state, command, stepping, measurement (see subclasses).

    Attributes:
        n: number of robots N.
        input_kind: ``"velocity"``.
        geometry: robot parameters (one model for the batch).
        dt: step [s].
        q: (N, 3) pose (theta [rad], X [m], Y [m]) now, world frame; theta continuous.
        eta: (N, 3) (omega [rad/s], v_x [m/s], v_y [m/s]) now, body frame: the held command and the
            integrated v_y.
        wheel_speed: (N, 4) rolling speeds (v_x -+ c omega) / r [rad/s] of the command (kinematic:
            no wheel dynamics in this model).
        lateral_force: (N, 4) lateral force F_ryi on each wheel over the last step [N], body +y.
        mu: (N, 4) friction coefficient of each wheel [-].
        steps: (N,) steps taken since the reset (the time is steps * dt, no round-off).
        failed: (N,) bool, robots stopped by a non-finite state.
        n_failed: how many (an int: a loop can test it after every step for free).
        status: (N,) int32 failure code (0: none, NONFINITE), see ``describe``.
        reasons: one line per failed robot (None for the others).
    """

    input_kind: Literal["torque", "velocity"] = "velocity"
    _lateral: int = _COULOMB  # the lateral model of the batch kernel

    def __init__(
        self,
        geometry: Geometry | None = None,
        dt: float | None = None,
        mu: object | None = None,
        n: int = 1,
    ) -> None:
        """N robots of the given geometry, step dt [s] and wheel friction mu [-] (a number, 4
        numbers for every robot, or (N, 4)); defaults from the default MJCF. All at rest at the
        origin."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise InputError(f"n must be an integer >= 1, got {n!r}")
        self.n = int(n)
        self.geometry, self.dt, mu = _model_defaults(geometry, dt, mu)
        self.mu: np.ndarray = np.array(friction_rows(mu, self.n))  # its own copy
        g = self.geometry
        loads = g.static_loads
        par = np.zeros(1, PAR)  # the kernels' constants, by name
        p = par[0]
        p["m"], p["h"], p["c"], p["r"] = g.m, self.dt, g.c, g.r
        p["loads_sum"] = loads.sum()
        p["wheel_x"], p["wheel_y"], p["loads"] = g.wheel_x, g.wheel_y, loads
        self._par = par
        self._wheel_x = par["wheel_x"][0]  # views
        self._wheel_y = par["wheel_y"][0]
        n_ = self.n
        self.q = np.zeros((n_, 3))
        self.eta = np.zeros((n_, 3))
        self.wheel_speed = np.zeros((n_, 4))
        self.lateral_force = np.zeros((n_, 4))
        self.steps = np.zeros(n_, dtype=np.int64)
        self.status = np.zeros(n_, dtype=np.int32)
        own = (self._par, self.q, self.eta, self.wheel_speed, self.mu, self.status)
        self._measure = BoundMeasure(_measure, own, (MeasuredLog,))
        self.failed = np.zeros(n_, dtype=bool)
        self.n_failed = 0
        self.reasons: list[str | None] = [None] * n_
        self._bad = np.zeros((n_, 4))
        self._all = np.ones(n_, dtype=bool)
        # the step kernel bound once to the plant's own arrays (a call every physics step, without
        # the dispatcher's per-call typing of its ten arguments); ``active`` is given per call
        self._step = bind_kernel(
            _velocity_step, self._lateral, self._par, self.q, self.eta, self.lateral_force,
            self.mu, self.steps, self.status, self._bad, given=(self._all,),
        )  # fmt: skip
        self.reset(np.zeros((n_, 3)))

    @classmethod
    def from_model(cls, mj_model: object, mu: object | None = None, n: int = 1) -> Self:
        """The plant for an already compiled ``mujoco.MjModel``: its geometry, time step and (unless
        ``mu`` is given) its wheel geoms' sliding friction, without compiling the MJCF again."""
        return cls(*_model_args(mj_model, mu), n=n)

    @property
    def t(self) -> np.ndarray:
        """(N,) time since the reset [s]: steps * dt."""
        return self.steps * self.dt

    def reset(self, q: np.ndarray, eta: np.ndarray | None = None) -> None:
        """Every robot to pose q (N, 3) with body velocity eta (N, 3) (default zero); time 0.

        Args:
            q: (theta [rad], X [m], Y [m]) per robot, world frame.
            eta: (omega [rad/s], v_x [m/s], v_y [m/s]) per robot, body frame. Its (omega, v_x) also
                becomes the held command until :meth:`set_velocity` is called.
        """
        q = rows("pose q", q, self.n, 3)
        eta = np.zeros((self.n, 3)) if eta is None else rows("velocity eta", eta, self.n, 3)
        self._check_initial_vy(eta[:, 2])
        self.q[:] = q
        self.eta[:] = eta
        self.lateral_force[:] = 0.0
        self.steps[:] = 0
        self.status[:] = 0
        self.failed[:] = False
        self.n_failed = 0
        self.reasons = [None] * self.n
        _command(eta[:, :2].copy(), self._all, self._par, self.eta, self.wheel_speed)

    def _check_initial_vy(self, v_y: np.ndarray) -> None:  # overridden by the unicycle
        pass

    def set_velocity(self, cmd: np.ndarray, active: np.ndarray) -> None:
        """Hold the command (omega [rad/s], v_x [m/s]) (N, 2), body frame, of the active robots
        from the next step on; one kernel call.

        Raises:
            InputError: cmd is not (N, 2) or an active robot's command is not finite (then no
                command is changed).
        """
        if type(cmd) is not np.ndarray:
            cmd = float_rows("velocity command", cmd, self.n, 2)
        if type(active) is not np.ndarray:
            active = active_mask(active, self.n)
        code = _command(cmd, active, self._par, self.eta, self.wheel_speed)
        if code == -2:
            raise InputError(
                f"velocity command must have shape ({self.n}, 2), got shape {cmd.shape}"
            )
        if code == -3:
            active_mask(active, self.n)
        if code >= 0:
            who = f" of robot {code}" if self.n > 1 else ""
            got = [float(v) for v in cmd[code]]
            raise InputError(f"velocity command (omega, v_x){who} must be finite, got {got}")

    def set_friction(self, mu: np.ndarray) -> None:
        """Set mu_i [-] of every robot's four wheels: (N, 4), 4 numbers or one for all; each finite
        and > 0. Acts from the next step."""
        self.mu[:] = friction_rows(mu, self.n)

    def step(self, active: np.ndarray) -> None:
        """One step of dt of the active, not failed robots, holding their commands (one kernel)."""
        if (
            type(active) is not np.ndarray
            or active.shape != (self.n,)
            or active.dtype != bool
            or not active.flags.c_contiguous
        ):
            active = np.ascontiguousarray(active_mask(active, self.n))
        nfail = self._step(active)
        if nfail:
            self.n_failed = collect_failures(self.status, self.failed, self.reasons, self.describe)

    def describe(self, code: int, i: int) -> str:
        """The one-line reason for failure ``code`` of robot i."""
        if code == NONFINITE:
            t = (int(self.steps[i]) + 1) * self.dt
            v_y, *q = (float(v) for v in self._bad[i])
            return f"state became non-finite at t = {t:.6g} s (v_y = {v_y}, q = {q})"
        return f"unknown failure code {code}"

    def wheel_contact_xy(self) -> np.ndarray:
        """(N, 4, 2) world (X, Y) [m] of each wheel's contact point, paper order."""
        out = np.empty((self.n, 4, 2))
        wheel_points_batch(self.q, self._wheel_x, self._wheel_y, out)
        return out

    def measure(self, out: Mapping[str, np.ndarray], row: int, active: np.ndarray) -> None:
        """Write sample ``row`` of the active, not failed robots into ``out[name][:, row, ...]``;
        one kernel.

        The kinematic values of the paper's model: ``q``, ``eta`` (commanded omega, commanded v_x,
        integrated v_y); ``p_ix`` = -v_y / omega; ``wheel_speed`` the rolling speeds; ``wheel_slip``
        zero (no longitudinal wheel dynamics in this model); ``wheel_vy`` v_y + omega x_i;
        ``wheel_normal`` the static loads gamma_i m g / 2; ``mu``; ``wheel_xy`` the contact points
        (world). Shapes as ``MujocoBatchPlant.measure``; no ``body_pos``/``body_quat``.
        """
        if type(active) is not np.ndarray:
            active = active_mask(active, self.n)
        # the kernel skips the failed robots (status != 0): their last good sample is logged
        if not self._measure(out, active, int(row)):
            active_mask(active, self.n)
            check_out(out, row, self.n)  # raises the error


class IdealBatchPlant(_VelocityBatch):
    """N robots of the paper's SSMR model: kinematics (1), lateral dynamics (12), Coulomb (10).

    Input: the body velocities (omega [rad/s], v_x [m/s]) (N, 2) via :meth:`set_velocity`, held
    over each step; v_y [m/s] (body frame) follows (12) with F_ryi = -mu_i N_i sgn(v_yi), N_i the
    static loads, integrated by Moreau time-stepping (:func:`lateral_step`); the pose by the exact
    SE(2) exponential (:func:`se2_step`). One kernel per step for the whole batch.

    Args:
        geometry: robot parameters; default: read from the default MJCF scene.
        dt: step [s]; default: the MJCF's physics time step.
        mu: friction coefficient of each wheel [-]: a number, 4 numbers (every robot) or (N, 4);
            finite, > 0; default: the MJCF wheel geoms' sliding friction (0.7 in the shipped model).
        n: number of robots N.
    """

    _lateral = _COULOMB


class UnicycleBatchPlant(_VelocityBatch):
    """N robots of the unicycle model (16): kinematics (1) with v_y = 0 (p_Ix = 0), Figs. 7, 8.

    Same interface as :class:`IdealBatchPlant`; ``mu`` is only reported by :meth:`measure` (the
    lateral constraint is ideal). ``lateral_force`` is the constraint force that holds v_y = 0,
    m v_x omega in total, shared in proportion to the static loads [N], body frame. A nonzero v_y
    in :meth:`reset` is an InputError.
    """

    _lateral = _UNICYCLE

    def _check_initial_vy(self, v_y: np.ndarray) -> None:
        bad = np.flatnonzero(v_y != 0.0)
        if bad.size:
            i = int(bad[0])
            who = f" of robot {i}" if self.n > 1 else ""
            raise InputError(f"the unicycle plant has v_y = 0; reset got eta[2] = {v_y[i]}{who}")
