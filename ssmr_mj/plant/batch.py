"""``MujocoBatchPlant``: N MMS robots on contact physics, stepped by ``mujoco.batch.Batch``."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Literal

import mujoco
import mujoco.batch
import numpy as np

from ssmr_mj.controllers._bind import bind_kernel
from ssmr_mj.controllers._checks import batch_array

from ..errors import InputError, SimulationError
from ..model import RobotIds, load_robot, read_geometry
from ..plant_base import (
    BodyLog,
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
    _L_SENSOR,
    _NONE,
    _VEL,
    BAD_TORQUE,
    MJ_ERROR,
    NONFINITE,
    MeasureSource,
    _after_reset,
    _after_step,
    _buffers,
    _contact_xy,
    _measure,
    _place,
    _set_wheel_mu,
    _split_each,
    _split_torques,
)
from .layout import contact_sensors, raw_batch_step, state_layout
from .native import LAYER_KINDS, LayerArrays, NativeTick, PlantArrays, data_offsets, layer_arrays
from .native import available as native_available


class MujocoBatchPlant:
    """N MMS robots in MuJoCo, one torque motor per wheel, stepped by ``mujoco.batch.Batch``.

    Each robot is its own simulation of the same compiled scene (``persistent=True``: one MjData
    per robot) with its own wheel friction (``set_friction``), pose and torques. Robot i's
    trajectory is bit-identical to ``mujoco.mj_step`` on one MjData, whatever N, i or nthread.

    Attributes:
        n: number of robots N.
        input_kind: ``"torque"``: the plant takes side torques [N m].
        model: the compiled scene (the batch runs a copy of it: a write to it does not reach the
            simulations; use ``set_friction`` and ``batch``).
        batch: the ``mujoco.batch.Batch``.
        ids: RobotIds, the robot's element ids in paper order.
        geometry: Geometry read from the model.
        dt: physics time step [s] (model.opt.timestep).
        body_names: the robot's bodies (chassis first), the order of ``body_pos``/``body_quat``.
        q: (N, 3) pose (theta [rad], X [m], Y [m]) now, world frame; theta continuous.
        eta: (N, 3) (omega [rad/s], v_x [m/s], v_y [m/s]) now, at the COM, heading frame.
        wheel_speed: (N, 4) wheel spin rates [rad/s] now, positive rolls the robot forward.
        t: (N,) simulation time [s] of each robot's last good step.
        failed: (N,) bool, robots stopped by a failure.
        n_failed: how many (an int: a loop can test it after every step for free).
        status: (N,) int32 failure code of each robot (0: none), see ``describe``.
        reasons: one line per failed robot (None for the others).
    """

    input_kind: Literal["torque"] = "torque"

    def __init__(
        self, scene: str | Path | mujoco.MjModel | None = None, n: int = 1, nthread: int = 0
    ) -> None:
        """Compile ``scene`` (default ``paths.default_scene()``; an MjModel is used as given) into
        a batch of ``n`` robots on ``nthread`` threads (0: all CPUs), every robot at rest at home
        at the origin.

        Raises:
            InputError: n < 1 or nthread < 0.
            ModelError: the scene is missing, malformed, or lacks a named element or sensor.
        """
        for name, v, lo in (("n", n, 1), ("nthread", nthread, 0)):
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
                raise InputError(f"{name} must be an integer >= {lo}, got {v!r}")
        self.n = int(n)
        model, ids = (
            (scene, RobotIds.resolve(scene))
            if isinstance(scene, mujoco.MjModel)
            else load_robot(scene)
        )
        self.model: mujoco.MjModel = model
        self.ids: RobotIds = ids
        self.geometry: Geometry = read_geometry(model, ids)
        self.dt: float = float(model.opt.timestep)
        self.body_names: tuple[str, ...] = self.ids.body_names(model)
        self.batch = mujoco.batch.Batch(model, self.n, int(nthread), persistent=True)
        b = self.batch
        self._raw_step = raw_batch_step(b)
        self._state = b.state
        # outputs copied after every call: only the ones read (each costs a copy per step)
        self._xpos = b.bind("xpos")
        self._xquat = b.bind("xquat")
        self._xmat = b.bind("xmat")
        self._sensordata = b.bind("sensordata")
        self._warning = b.warning
        self._friction = b.expand("geom_friction")
        self._lay = state_layout(b, model, self.ids, contact_sensors(model, self.ids))
        self._bodies = np.ascontiguousarray(self.ids.bodies, dtype=np.int64)
        g = self.geometry
        self._wheel_x = np.ascontiguousarray(g.wheel_x)
        self._wheel_y = np.ascontiguousarray(g.wheel_y)
        self._side_limit = 2.0 * g.tau_max  # each side drives two motors of +-tau_max
        n_ = self.n
        self._f, self._w, v = _buffers(n_, self._warning.shape[1])
        self.q: np.ndarray = v["q"]
        self.eta: np.ndarray = v["eta"]
        self.wheel_speed: np.ndarray = v["wheel_speed"]
        self.t: np.ndarray = v["t"]
        self._yaw = v["yaw"]
        self._seen = v["seen"]
        self.status: np.ndarray = v["status"]
        self.failed = np.zeros(n_, dtype=bool)
        self.n_failed = 0
        self.reasons: list[str | None] = [None] * n_
        self._errors: dict[int, str] = {}
        self._all = np.ones(n_, dtype=bool)
        # what the measurement kernel reads: fixed arrays, updated in place
        self._source = MeasureSource(
            q=self.q, eta=self.eta, wheel_speed=self.wheel_speed, status=self.status,
            sensordata=self._sensordata, friction=self._friction, xpos=self._xpos,
            xquat=self._xquat, lay=self._lay, bodies=self._bodies, wheel_x=self._wheel_x,
            wheel_y=self._wheel_y, r=float(g.r),
        )  # fmt: skip
        self._measure = BoundMeasure(_measure, (self._source,), (MeasuredLog, BodyLog))
        self._active_key = b""
        self._active = self._all.copy()
        self._stepped = self._all.copy()
        self._ids: np.ndarray | None = None
        self._offsets: tuple[int, int, int] | None = None  # mjData's fields (bind_native)
        self._n_stepped = n_
        # the per-step kernel bound to its arguments: fixed arrays, updated in place
        self._after_step = bind_kernel(
            _after_step, self._state, self._xmat, self._warning, self._stepped, self._lay,
            self._f, self._w,
        )  # fmt: skip
        self.reset(np.zeros((n_, 3)))

    # ------------------------------------------------------------------ state
    def reset(self, q: np.ndarray, eta: np.ndarray | None = None) -> None:
        """Every robot to the keyframe ``home`` placed at pose q with body velocity eta.

        Failures are cleared. The MuJoCo data is reset to ``home``, the pose and velocities written,
        every control zeroed, then ``mj_forward`` (so the normal forces are the reset pose's).

        Args:
            q: (N, 3) poses (theta [rad], X [m], Y [m]), world frame; the height is the keyframe's.
            eta: (N, 3) (omega [rad/s], v_x [m/s], v_y [m/s]) at the COM, body frame; default zero.
                The wheels spin at (v_x - c omega) / r on the left and (v_x + c omega) / r on the
                right.
        Raises:
            InputError: q or eta is not (N, 3) finite numbers.
            SimulationError: MuJoCo raised an error in the forward computation of a robot.
        """
        q = rows("q", q, self.n, 3)
        eta = np.zeros((self.n, 3)) if eta is None else rows("eta", eta, self.n, 3)
        b, g = self.batch, self.geometry
        b.reset(keyframe=self.ids.home_key, stage=_NONE)
        _place(self._state, self._lay, self.model.nu, q, eta, g.c, g.r)
        try:
            b.forward()
        except mujoco.batch.SimulationError as exc:
            i = int(exc.ids[0])
            text = " ".join(b.error(i).split())
            raise SimulationError(f"MuJoCo error at the reset of robot {i}: {text}") from None
        _after_reset(
            self._state,
            self._xmat,
            self._warning,
            self._lay,
            np.ascontiguousarray(q[:, 0]),
            self._f,
            self._w,
        )
        self.failed[:] = False
        self.n_failed = 0
        self.reasons = [None] * self.n
        self._errors.clear()
        self._select(self._all)

    def _select(self, active: np.ndarray) -> None:
        """Cache the robots to step: active and not failed (``ids=None`` when that is all)."""
        active = active_mask(active, self.n)
        self._active_key = active.tobytes()
        self._active = active.copy()
        np.logical_and(active, ~self.failed, out=self._stepped)
        self._n_stepped = int(self._stepped.sum())
        self._ids = (
            None if self._n_stepped == self.n else np.flatnonzero(self._stepped).astype(np.int32)
        )

    # ------------------------------------------------------------------ inputs
    def set_side_torques(self, tau: np.ndarray, active: np.ndarray) -> None:
        """Side torques (tau_L, tau_R) (N, 2) [N m] of the active robots, split equally: tau_L / 2
        to wheels 1, 2 and tau_R / 2 to wheels 3, 4; held until changed. One kernel call.

        The delivered torque equals the command until the motor's voltage limit: above that it
        falls linearly to zero at ``geometry.wheel_speed_max`` (a DC motor with back-EMF).

        Raises:
            InputError: tau is not (N, 2), or an active robot's torque is not finite or beyond the
                side limit +-2 tau_max; then no robot's torque is changed (nothing is clamped).
        """
        if type(tau) is not np.ndarray:
            tau = float_rows("(tau_L, tau_R)", tau, self.n, 2)
        if type(active) is not np.ndarray:
            active = active_mask(active, self.n)
        code = _split_torques(tau, active, self._state, self._lay, self._side_limit)
        if code != -1:
            raise InputError(self._torque_error(tau, active, code))

    def bind_side_torques(self, tau: np.ndarray, active: np.ndarray) -> Callable[[], None]:
        """``set_side_torques`` for a loop's call every physics step, its arrays checked once and
        bound (the loop updates them in place): a robot whose torques are not finite or beyond
        the side limit fails alone (``failed``, ``reasons``; nothing clamped, its motors keep
        their inputs) instead of raising for the batch.

        Args:
            tau: (N, 2) float64 side torques [N m], C-contiguous (the caller's, bound).
            active: (N,) bool, the robots to drive (bound).
        """
        tau = batch_array("(tau_L, tau_R)", tau, (self.n, 2), error=InputError)
        active = batch_array("active", active, (self.n,), np.bool_, error=InputError)
        split = bind_kernel(
            _split_each, tau, active, self._state, self._lay, self._side_limit, self.status
        )

        def call() -> None:
            if split():
                self._collect(self._active)

        return call

    def _torque_error(self, tau: np.ndarray, active: np.ndarray, code: int) -> str:
        if code == -2:
            return f"(tau_L, tau_R) must have shape ({self.n}, 2), got shape {tau.shape}"
        if code == -3:
            return str(active_mask(active, self.n))  # raises its own message
        i, beyond = divmod(code, 2)
        who = f"robot {i}: " if self.n > 1 else ""
        tl, tr = (float(v) for v in tau[i])
        if not beyond:
            return f"{who}(tau_L, tau_R) must be finite, got {[tl, tr]}"
        name, v = ("tau_L", tl) if abs(tl) > self._side_limit else ("tau_R", tr)
        return f"{who}{name} = {v} N m is beyond the side limit +-{self._side_limit} N m"

    def set_friction(self, mu: np.ndarray) -> None:
        """Each robot's wheel friction coefficients mu_i [-]: (N, 4), or 4 numbers or one number
        for every robot; each finite and > 0. Acts from the next step (the wheel geoms' sliding
        friction; the wheels' priority makes it the contact's).

        Raises:
            InputError: a wrong shape, or a value not finite and > 0 (named by wheel and robot).
        """
        if type(mu) is np.ndarray and mu.dtype == np.float64 and mu.shape == (self.n, 4):
            if _set_wheel_mu(self._friction, self._lay, mu) < 0:  # the per-tick path: one kernel
                return
        self._friction[:, self.ids.wheel_geoms, 0] = friction_rows(mu, self.n)  # or its error

    def friction(self) -> np.ndarray:
        """(N, 4) friction coefficients mu_i [-] of the wheel geoms (the ones in force), a copy."""
        return self._friction[:, self.ids.wheel_geoms, 0].copy()

    # ------------------------------------------------------------------ stepping
    def step(self, active: np.ndarray) -> None:
        """One physics step of the active, not failed robots: ``Batch.step`` (with the positions
        and velocities brought current, ``mjSTAGE_VEL``) then one kernel (check, theta, eta, wheel
        speeds). A robot whose MuJoCo warnings rise, whose state is not finite or for which MuJoCo
        raised an error is failed (``failed``, ``reasons``) and not stepped again; the others are
        not affected.

        Args:
            active: (N,) bool; the robots to step (the set of robots stepped is cached until
                active's values or the failures change).
        """
        if type(active) is not np.ndarray or active.tobytes() != self._active_key:
            self._select(active)
        if self._n_stepped == 0:
            return
        if self._raw_step(self._ids, 1, _VEL):  # those kept their state; the others ran
            ids = np.arange(self.n) if self._ids is None else self._ids
            for i in ids[self.batch.status[ids] != 0].tolist():
                self._stepped[i] = False
                self.status[i] = MJ_ERROR
                self._errors[i] = " ".join(self.batch.error(i).split())  # one line
            self._collect(active)
        if self._after_step():
            self._collect(active)

    def bind_native(
        self,
        layer_kernel: Callable[..., object],
        layer_args: tuple[object, ...],
        moving: np.ndarray,
        sat_steps: np.ndarray,
        estimate: tuple[np.ndarray, int] | None = None,
    ) -> NativeTick | None:
        """A loop's ticks in one native call each (``ssmr_mj.plant.native``), for a run of one
        robot whose torque layer is a built-in one; None where they cannot be used (n > 1, a
        layer kernel the callback does not know, arguments that are not this plant's arrays,
        native ticks unavailable in this process). Use with :meth:`step_native`.

        Args:
            layer_kernel: the torque layer's batch kernel (``TorqueLayerBase.kernel_call``).
            layer_args: its arguments, checked (``TorqueLayerBase.kernel_call``),
                whose eta (and wheel speeds) must be this plant's and whose torques the ones
                :meth:`bind_side_torques` was bound to.
            moving: (1,) bool, the robots the loop drives (the layer's and the split's mask).
            sat_steps: (1,) int64, the loop's count of saturated steps.
            estimate: (records, gyro column) of the friction estimate's measurement, or None.

        Raises:
            SimulationError: mjData's fields were not found (``native.data_offsets``).
        """
        kind = LAYER_KINDS.get(layer_kernel)  # type: ignore[call-overload]
        if self.n != 1 or kind is None or not native_available():
            return None
        eta, ws, cmd, cross, dt, active, tau, sat, rows = layer_arrays(kind, layer_args)
        if eta is not self.eta or (ws is not None and ws is not self.wheel_speed):
            return None
        if active is not moving:
            return None
        if self._offsets is None:  # once per plant (a few ms: two MjData read word by word)
            self._offsets = data_offsets(self.model)
        plant = PlantArrays(
            model=self.model, state=self._state, stepped=self._stepped, lay=self._lay,
            f=self._f, w=self._w, status=self.status, wheel_speed=self.wheel_speed,
            nw=self._warning.shape[1], side_limit=self._side_limit, offsets=self._offsets,
        )  # fmt: skip
        layer = LayerArrays(kind, eta, cmd, cross, float(dt), moving, tau, sat, rows, sat_steps)
        return NativeTick.build(plant, layer, estimate)

    def step_native(self, native: NativeTick, nstep: int, active: np.ndarray) -> int | None:
        """``nstep`` physics steps of the robot in one call, its torque layer run by the callback
        of ``native`` in steps 1 .. nstep - 1 (step 0's inputs are set); a failure inside the
        call fails the robot at its failing step with the per-step path's state and reason.

        Returns:
            None (nothing done) when the robot is not to be stepped or another control callback
            is installed: the caller then steps one step at a time (:meth:`step`). Else how many
            of the last steps' torque layers the callback did not run because MuJoCo raised and
            stopped the robot: the caller runs those (the plant steps the robot no more), as
            step by step; 0 otherwise.
        """
        if type(active) is not np.ndarray or active.tobytes() != self._active_key:
            self._select(active)
        if self._n_stepped == 0:
            return None
        ran = native.run(self._raw_step, nstep, _VEL)
        if ran is None:
            return None
        nerr, failed, calls = ran
        row = self._state
        if nerr:  # MuJoCo raised: the row it kept is the call's first; the failing step's is
            if calls > 1 or failed:  # the scratch row, read in this call (else: the kept one)
                row[...] = native.state
            if not failed:
                self._stepped[0] = False
                self.status[0] = MJ_ERROR
                self._errors[0] = " ".join(self.batch.error(0).split())
            self._collect(active)
            return nstep - max(calls, 1)  # step 0's torques were set before the call
        if failed:
            row[...] = native.state  # MuJoCo stepped on: the state of the failing step
            self._collect(active)
        elif self._after_step():
            self._collect(active)
        return 0

    def _collect(self, active: np.ndarray) -> None:
        """Mark the robots with a new status code failed, with their reasons; re-select."""
        self.n_failed = collect_failures(self.status, self.failed, self.reasons, self.describe)
        self._select(active)

    def describe(self, code: int, i: int) -> str:
        """The one-line reason for failure ``code`` of robot i, at the time of its failing step."""
        t = self.t[i] + self.dt  # the failing step's end (MuJoCo may have reset its data's time)
        warned = [mujoco.mjtWarning(k).name for k in range(self._seen.shape[1]) if code >> k & 1]
        if warned:
            return f"MuJoCo warning at t = {t:.4f} s: {', '.join(warned)}"
        if code & NONFINITE:
            return f"non-finite state at t = {t:.4f} s"
        if code & MJ_ERROR:
            return f"MuJoCo error at t = {t:.4f} s: {self._errors.get(i, '?')}"
        if code & BAD_TORQUE:
            lim = self._side_limit
            return f"side torques not finite or beyond +-{lim} N m at t = {self.t[i]:.4f} s"
        return f"unknown failure code {code} at t = {t:.4f} s"

    # ------------------------------------------------------------------ outputs
    def wheel_contact_xy(self) -> np.ndarray:
        """(N, 4, 2) world (X, Y) [m] of each wheel's ground contact: its centre (the tyre is a
        sphere about it, so on a flat floor the contact is exactly below the centre)."""
        out = np.empty((self.n, 4, 2))
        _contact_xy(self._xpos, self._lay, out)
        return out

    def measure(self, out: Mapping[str, np.ndarray], row: int, active: np.ndarray) -> None:
        """Write sample ``row`` of the active, not failed robots into ``out[name][:, row, ...]``
        (a failed robot's MuJoCo data may have been reset by MuJoCo); one kernel.

        Signals (frames and units as ``ssmr_mj.runlog.SIGNALS``): ``q`` (N, S, 3) world;
        ``eta`` (N, S, 3) body; ``p_ix`` (N, S) ICR -v_y / omega [m] (NaN where |omega| is ~0);
        ``wheel_speed`` (N, S, 4) [rad/s]; ``wheel_slip`` r w_i - v_xi [m/s] with
        v_xi = v_x - omega y_i; ``wheel_vy`` v_y + omega x_i [m/s], body frame; ``wheel_normal``
        N_i [N] (-z of the contact sensor's world net force: the forces of the last step's
        constraint solve); ``mu`` (N, S, 4) in force; ``wheel_xy`` (N, S, 4, 2) world [m];
        ``body_pos`` (N, S, n_bodies, 3) world [m] and ``body_quat`` (N, S, n_bodies, 4) (w, x, y,
        z), bodies as ``body_names``. Every array float64 and C-contiguous.
        """
        if type(active) is not np.ndarray:
            active = active_mask(active, self.n)
        # the kernel skips the failed robots (status != 0): their last good sample is logged
        if not self._measure(out, active, int(row)):
            active_mask(active, self.n)
            check_out(out, row, self.n, len(self.body_names))  # raises the error

    def normal_forces(self) -> np.ndarray:
        """(N, 4) ground normal force on each wheel [N]: -z of its contact sensor (the world net
        force of its tyre's contacts in the last step's constraint solve; after ``reset``, the
        reset pose's)."""
        return -self._sensordata[:, self._lay[_L_SENSOR : _L_SENSOR + 4] + 2]
