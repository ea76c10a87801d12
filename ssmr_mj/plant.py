"""The MuJoCo plant: N MMS robots on contact physics (``mujoco.batch``), driven by wheel torques.

``MujocoBatchPlant`` steps N simulations of one compiled scene with ``mujoco.batch.Batch`` (one
MjData per robot, on a thread pool); each robot has its own wheel friction, pose and torques, and
its results are bit-identical to ``mujoco.mj_step`` on one MjData, whatever N, its position in the
batch or the thread count. ``MujocoPlant`` is the single-robot API of before, a thin facade over
the batch of one.

Frames: ``q = (theta, X, Y)`` world (theta continuous, unwrapped by accumulating yaw increments
every physics step); ``eta = (omega, v_x, v_y)`` at the COM (the chassis origin) in the body's
heading frame (x forward, y left, projected on the floor plane). Wheels in the paper's order
``WHEELS`` = (fl, rl, rr, fr).

Per physics step the batch plant costs ``Batch.step`` plus one compiled kernel (the failure check,
the yaw unwrapping, the body velocity and the wheel speeds of every stepped robot); per sample
``measure`` is one kernel over the batch. Normal forces come from the MJCF's contact sensors
(``fl_contact`` .. ``fr_contact``), since ``mujoco.batch`` does not expose the contact list.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Literal

import mujoco
import mujoco.batch
import numpy as np

from controllers._checks import vector
from controllers._jit import kernel

from .errors import InputError, ModelError, SimulationError
from .model import RobotIds, load_model, read_geometry
from .plant_base import (
    MEASURED,
    MEASURED_BODIES,
    WHEELS,
    Geometry,
    Measurement,
    active_mask,
    check_out,
    friction_rows,
    icr_x,
    log_arrays,
    measurement_buffers,
    out_ok,
    rows,
)

__all__ = ["MujocoBatchPlant", "MujocoPlant", "RobotData"]

_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
_NONE = int(mujoco.mjtStage.mjSTAGE_NONE)
_PI = math.pi
_TWO_PI = 2.0 * math.pi

#: ``status`` codes: bit k (k < mjNWARNING) = MuJoCo warning k rose in the step; and these two.
NONFINITE = 1 << 16
MJ_ERROR = 1 << 17

#: Contact-force sensor of each wheel (paper order): -z of its world net force is N_i [N].
CONTACT_SENSOR = "{}_contact"

# Integer layout handed to the kernels (one array): state offsets and addresses, see _layout().
_L_QPOS, _L_QVEL, _L_CTRL, _L_TIME, _L_NQ, _L_NV, _L_QA, _L_VA, _L_CHASSIS = range(9)
_L_WDOF = 9  # 4 wheel dofs (qvel addresses)
_L_CTRLID = 13  # 4 motor inputs (ctrl addresses)
_L_SENSOR = 17  # 4 contact sensors (sensordata addresses of their x component)
_L_WBODY = 21  # 4 wheel bodies
_L_WGEOM = 25  # 4 wheel geoms
_L_SIZE = 29


@kernel
def yaw_increment(yaw: float, prev: float) -> float:
    """The heading change yaw - prev [rad] brought into (-pi, pi], for two angles in [-pi, pi].

    On that domain it equals ``controllers.se2.wrap_angle(yaw - prev)`` bit for bit (the exact IEEE
    remainder by 2 pi): the difference lies in [-2 pi, 2 pi], where one exact (Sterbenz) addition
    of 2 pi is the remainder.
    """
    d = yaw - prev
    if d > _PI:
        return d - _TWO_PI
    if d <= -_PI:
        return d + _TWO_PI
    return d


@kernel
def _quat_yaw(state, i, qa):
    """Yaw [rad] of the free joint's quaternion (w, x, y, z) at state[i, qa:qa+4], in [-pi, pi].

    Scale-free form: qpos's quaternion is not renormalised until the next step.
    """
    w, x, y, z = state[i, qa], state[i, qa + 1], state[i, qa + 2], state[i, qa + 3]
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


@kernel
def _read(state, xmat, lay, i, yaw, q, eta, wheel_speed, t):
    """Robot i's eta (body velocity at the COM, in the heading frame of yaw [rad]), wheel speeds,
    X, Y and time from its MuJoCo state and chassis frame; q[i, 0] (theta) is the caller's."""
    qp, qv = lay[_L_QPOS], lay[_L_QVEL]
    qa, va = qp + lay[_L_QA], qv + lay[_L_VA]
    vw0, vw1 = state[i, va], state[i, va + 1]  # linear velocity, world frame
    a0, a1, a2 = state[i, va + 3], state[i, va + 4], state[i, va + 5]  # angular, body frame
    rot = xmat[i, lay[_L_CHASSIS]]  # row-major 3x3, body -> world
    eta[i, 0] = rot[6] * a0 + rot[7] * a1 + rot[8] * a2  # world z of the angular velocity
    c, s = math.cos(yaw), math.sin(yaw)
    eta[i, 1] = c * vw0 + s * vw1
    eta[i, 2] = -s * vw0 + c * vw1
    q[i, 1] = state[i, qa]
    q[i, 2] = state[i, qa + 1]
    for k in range(4):
        wheel_speed[i, k] = state[i, qv + lay[_L_WDOF + k]]
    t[i] = state[i, lay[_L_TIME]]


@kernel
def _unpack(f, w, n, nw):
    """The plant's per-robot arrays, views of its two flat buffers (fewer kernel arguments: each
    costs ~0.1 us per call): q (n, 3), eta (n, 3), wheel_speed (n, 4), t (n,), yaw (n,) of f
    (float64) and seen (n, nw), status (n,) of w (int32); the layout of ``_buffers``."""
    q = f[0 : 3 * n].reshape((n, 3))
    eta = f[3 * n : 6 * n].reshape((n, 3))
    wheel_speed = f[6 * n : 10 * n].reshape((n, 4))
    t = f[10 * n : 11 * n]
    yaw = f[11 * n : 12 * n]
    seen = w[0 : nw * n].reshape((n, nw))
    status = w[nw * n : (nw + 1) * n]
    return q, eta, wheel_speed, t, yaw, seen, status


def _buffers(n: int, nw: int) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The two flat buffers of ``_unpack`` (zeroed) and their named views (C-contiguous)."""
    f, w = np.zeros(12 * n), np.zeros((nw + 1) * n, dtype=np.int32)
    names = ("q", "eta", "wheel_speed", "t", "yaw", "seen", "status")
    return f, w, dict(zip(names, _unpack(f, w, n, nw), strict=True))


@kernel
def _after_step(state, xmat, warning, stepped, lay, f, w):
    """After ``Batch.step``: check, unwrap theta and read eta and the wheel speeds of each robot
    stepped. Returns the number of robots that failed in this step.

    A robot fails when a MuJoCo warning counter rose (status bit k for warning k; MuJoCo may have
    reset its data) or its qpos, qvel are not finite (``NONFINITE``); a failed robot's q, eta,
    wheel_speed, t and yaw keep their values from before the step.
    """
    n, nw = stepped.shape[0], warning.shape[1]
    q, eta, wheel_speed, t, yaw, seen, status = _unpack(f, w, n, nw)
    nfail = 0
    qp, qv, nq, nv = lay[_L_QPOS], lay[_L_QVEL], lay[_L_NQ], lay[_L_NV]
    qa = qp + lay[_L_QA]
    for i in range(n):
        if not stepped[i]:
            continue
        code = 0
        for k in range(nw):
            num = warning[i, k, 1]
            if num > seen[i, k]:
                code |= 1 << k
            seen[i, k] = num
        total = 0.0  # a NaN or inf anywhere makes the sum non-finite
        for j in range(nq):
            total += state[i, qp + j]
        for j in range(nv):
            total += state[i, qv + j]
        if code == 0 and not math.isfinite(total):
            code = NONFINITE
        if code != 0:
            status[i] = code
            nfail += 1
            continue
        new_yaw = _quat_yaw(state, i, qa + 3)
        q[i, 0] += yaw_increment(new_yaw, yaw[i])
        yaw[i] = new_yaw
        _read(state, xmat, lay, i, new_yaw, q, eta, wheel_speed, t)
    return nfail


@kernel
def _after_reset(state, xmat, warning, lay, theta, f, w):
    """After a reset: theta from the caller, the rest read from the state as after a step."""
    n, nw = theta.shape[0], warning.shape[1]
    q, eta, wheel_speed, t, yaw, seen, status = _unpack(f, w, n, nw)
    for i in range(n):
        q[i, 0] = theta[i]
        yaw[i] = _quat_yaw(state, i, lay[_L_QPOS] + lay[_L_QA] + 3)
        _read(state, xmat, lay, i, yaw[i], q, eta, wheel_speed, t)
        for k in range(nw):
            seen[i, k] = warning[i, k, 1]
        status[i] = 0


@kernel
def _place(state, lay, nu, q, eta, c, r):
    """Write pose q (N, 3) and body velocity eta (N, 3) into the MuJoCo state of every robot: the
    free joint at (X, Y) with yaw theta (height and tilt as the keyframe's), its world linear and
    body angular velocity, the wheels rolling at (v_x -+ c omega) / r; every control zero."""
    qp, qv, ct = lay[_L_QPOS], lay[_L_QVEL], lay[_L_CTRL]
    qa, va = qp + lay[_L_QA], qv + lay[_L_VA]
    for i in range(q.shape[0]):
        theta, x, y = q[i, 0], q[i, 1], q[i, 2]
        omega, vx, vy = eta[i, 0], eta[i, 1], eta[i, 2]
        state[i, qa] = x
        state[i, qa + 1] = y
        state[i, qa + 3] = math.cos(theta / 2)
        state[i, qa + 4] = 0.0
        state[i, qa + 5] = 0.0
        state[i, qa + 6] = math.sin(theta / 2)
        cth, sth = math.cos(theta), math.sin(theta)
        state[i, va] = cth * vx - sth * vy
        state[i, va + 1] = sth * vx + cth * vy
        state[i, va + 2] = 0.0
        state[i, va + 3] = 0.0
        state[i, va + 4] = 0.0
        state[i, va + 5] = omega
        w_left, w_right = (vx - c * omega) / r, (vx + c * omega) / r
        for k in range(4):
            state[i, qv + lay[_L_WDOF + k]] = w_left if k < 2 else w_right
        for k in range(nu):
            state[i, ct + k] = 0.0


@kernel
def _split_torques(tau, active, state, lay, limit):
    """Side torques (tau_L, tau_R) (N, 2) [N m] -> each wheel's motor input, split equally
    (tau_L / 2 to wheels 1, 2, tau_R / 2 to wheels 3, 4), for the active robots.

    Every active row is checked before any is written. Returns -1 when all were finite and within
    +-limit (and are written); else nothing is written and it returns -2 (tau is not (N, 2)),
    -3 (active is not (N,)), 2 i (robot i's torques are not finite) or 2 i + 1 (beyond the limit).
    """
    n = state.shape[0]
    if tau.ndim != 2 or tau.shape[0] != n or tau.shape[1] != 2:
        return -2
    if active.ndim != 1 or active.shape[0] != n:
        return -3
    for i in range(n):
        if active[i]:
            tl, tr = tau[i, 0], tau[i, 1]
            if not (math.isfinite(tl) and math.isfinite(tr)):
                return 2 * i
            if abs(tl) > limit or abs(tr) > limit:
                return 2 * i + 1
    ct = lay[_L_CTRL]
    for i in range(n):
        if active[i]:
            half_l, half_r = 0.5 * tau[i, 0], 0.5 * tau[i, 1]
            for k in range(4):
                state[i, ct + lay[_L_CTRLID + k]] = half_l if k < 2 else half_r
    return -1


@kernel
def _wheel_xy(xpos, lay, i, out):
    """Robot i's wheel contacts (4, 2) world (X, Y) [m]: the wheel centres (the tyre is a sphere
    about its centre, so on a flat floor the contact is right below it)."""
    for k in range(4):
        b = lay[_L_WBODY + k]
        out[k, 0] = xpos[i, b, 0]
        out[k, 1] = xpos[i, b, 1]


@kernel
def _contact_xy(xpos, lay, out):
    """(N, 4, 2) wheel contacts of every robot (``_wheel_xy``)."""
    for i in range(out.shape[0]):
        _wheel_xy(xpos, lay, i, out[i])


@kernel
def _measure(
    q,
    eta,
    wheel_speed,
    sensordata,
    friction,
    xpos,
    xquat,
    active,
    lay,
    bodies,
    wheel_x,
    wheel_y,
    r,
    row,
    o_q,
    o_eta,
    o_pix,
    o_ws,
    o_slip,
    o_vy,
    o_normal,
    o_mu,
    o_xy,
    o_bpos,
    o_bquat,
):
    """Sample ``row`` of every active robot (see ``MujocoBatchPlant.measure`` for the signals).

    Returns False, writing nothing, unless every log array is (N, S, ...) with row < S and
    active is (N,).
    """
    n, nb = q.shape[0], bodies.shape[0]
    ok = (
        active.shape[0] == n
        and out_ok(o_q, n, row, (3,))
        and out_ok(o_eta, n, row, (3,))
        and out_ok(o_pix, n, row, ())
        and out_ok(o_ws, n, row, (4,))
        and out_ok(o_slip, n, row, (4,))
        and out_ok(o_vy, n, row, (4,))
        and out_ok(o_normal, n, row, (4,))
        and out_ok(o_mu, n, row, (4,))
        and out_ok(o_xy, n, row, (4, 2))
        and out_ok(o_bpos, n, row, (nb, 3))
        and out_ok(o_bquat, n, row, (nb, 4))
    )
    if not ok:
        return False
    for i in range(n):
        if not active[i]:
            continue
        omega, vx, vy = eta[i, 0], eta[i, 1], eta[i, 2]
        for j in range(3):
            o_q[i, row, j] = q[i, j]
            o_eta[i, row, j] = eta[i, j]
        o_pix[i, row] = icr_x(omega, vy)
        for k in range(4):
            spin = wheel_speed[i, k]
            o_ws[i, row, k] = spin
            o_slip[i, row, k] = r * spin - (vx - omega * wheel_y[k])
            o_vy[i, row, k] = vy + omega * wheel_x[k]
            o_normal[i, row, k] = -sensordata[i, lay[_L_SENSOR + k] + 2]
            o_mu[i, row, k] = friction[i, lay[_L_WGEOM + k], 0]
        _wheel_xy(xpos, lay, i, o_xy[i, row])
        for j in range(bodies.shape[0]):
            b = bodies[j]
            for c in range(3):
                o_bpos[i, row, j, c] = xpos[i, b, c]
            for c in range(4):
                o_bquat[i, row, j, c] = xquat[i, b, c]
    return True


def _contact_sensors(model: mujoco.MjModel, ids: RobotIds) -> list[int]:
    """sensordata address of each wheel's contact-force sensor (paper order), checked."""
    adr = []
    for w, geom in zip(WHEELS, ids.wheel_geoms, strict=True):
        name = CONTACT_SENSOR.format(w)
        s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        if s < 0:
            raise ModelError(
                f"the scene has no sensor named {name!r}: the MuJoCo plant reads each wheel's "
                f"normal force from a contact sensor on its tyre (see models/mms/mms.xml)"
            )
        ok = (
            model.sensor_type[s] == mujoco.mjtSensor.mjSENS_CONTACT
            and model.sensor_objtype[s] == mujoco.mjtObj.mjOBJ_GEOM
            and model.sensor_objid[s] == geom
            and model.sensor_dim[s] == 3
        )
        if not ok:
            raise ModelError(
                f"sensor {name!r} must be a contact sensor on geom {f'{w}_tyre'!r} with "
                f'data="force" reduce="netforce" num="1" (3 values)'
            )
        adr.append(int(model.sensor_adr[s]))
    return adr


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
        self.model: mujoco.MjModel = (
            scene if isinstance(scene, mujoco.MjModel) else load_model(scene)
        )
        model = self.model
        self.ids: RobotIds = RobotIds.resolve(model)
        self.geometry: Geometry = read_geometry(model)
        self.dt: float = float(model.opt.timestep)
        self.body_names: tuple[str, ...] = self.ids.body_names(model)
        self.batch = mujoco.batch.Batch(model, self.n, int(nthread), persistent=True)
        b = self.batch
        self._state = b.state
        # outputs copied after every call: only the ones read (each costs a copy per step)
        self._xpos = b.bind("xpos")
        self._xquat = b.bind("xquat")
        self._xmat = b.bind("xmat")
        self._sensordata = b.bind("sensordata")
        self._warning = b.warning
        self._friction = b.expand("geom_friction")
        self._lay = self._layout(_contact_sensors(model, self.ids))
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
        self._n_bodies = len(self.body_names)
        self._out_names = (*MEASURED, *MEASURED_BODIES)
        self._active_key = b""
        self._active = self._all.copy()
        self._stepped = self._all.copy()
        self._ids: np.ndarray | None = None
        self._n_stepped = n_
        # the arguments of the per-step kernel: fixed arrays, updated in place
        self._step_args = (
            self._state,
            self._xmat,
            self._warning,
            self._stepped,
            self._lay,
            self._f,
            self._w,
        )
        self.reset(np.zeros((n_, 3)))

    def _layout(self, sensors: list[int]) -> np.ndarray:
        """The kernels' integer layout: offsets of qpos, qvel, ctrl, time in a state row, sizes and
        the robot's addresses (see the _L_* constants)."""
        b, m, ids = self.batch, self.model, self.ids
        base = self._state.ctypes.data

        def offset(field: str) -> int:
            return (b.bind(field).ctypes.data - base) // self._state.itemsize

        lay = np.zeros(_L_SIZE, dtype=np.int64)
        lay[_L_QPOS], lay[_L_QVEL] = offset("qpos"), offset("qvel")
        lay[_L_CTRL], lay[_L_TIME] = offset("ctrl"), offset("time")
        lay[_L_NQ], lay[_L_NV] = m.nq, m.nv
        lay[_L_QA], lay[_L_VA], lay[_L_CHASSIS] = ids.root_qpos, ids.root_dof, ids.chassis
        lay[_L_WDOF : _L_WDOF + 4] = ids.wheel_dofs
        lay[_L_CTRLID : _L_CTRLID + 4] = ids.ctrl
        lay[_L_SENSOR : _L_SENSOR + 4] = sensors
        lay[_L_WBODY : _L_WBODY + 4] = ids.wheel_bodies
        lay[_L_WGEOM : _L_WGEOM + 4] = ids.wheel_geoms
        return lay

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
            tau = _float_rows("(tau_L, tau_R)", tau, self.n, 2)
        if type(active) is not np.ndarray:
            active = active_mask(active, self.n)
        code = _split_torques(tau, active, self._state, self._lay, self._side_limit)
        if code != -1:
            raise InputError(self._torque_error(tau, active, code))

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
        self._friction[:, self.ids.wheel_geoms, 0] = friction_rows(mu, self.n)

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
        try:
            self.batch.step(self._ids, 1, _VEL)
        except mujoco.batch.SimulationError as exc:  # those kept their state; the others ran
            for i in exc.ids.tolist():
                self._stepped[i] = False
                self.status[i] = MJ_ERROR
                self._errors[i] = " ".join(self.batch.error(i).split())  # one line
            self._collect(active)
        if _after_step(*self._step_args):
            self._collect(active)

    def _collect(self, active: np.ndarray) -> None:
        """Mark the robots with a new status code failed, with their reasons; re-select."""
        for i in np.flatnonzero((self.status != 0) & ~self.failed).tolist():
            self.failed[i] = True
            self.reasons[i] = self.describe(int(self.status[i]), i)
        self.n_failed = int(self.failed.sum())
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
        arrays = log_arrays(out, self._out_names)
        if type(active) is not np.ndarray:
            active = active_mask(active, self.n)
        if self.failed.any() and active.shape == self.failed.shape:
            active = active & ~self.failed  # a failed robot's last good sample is logged already
        if not (
            arrays
            and _measure(
                self.q,
                self.eta,
                self.wheel_speed,
                self._sensordata,
                self._friction,
                self._xpos,
                self._xquat,
                active,
                self._lay,
                self._bodies,
                self._wheel_x,
                self._wheel_y,
                self.geometry.r,
                int(row),
                *arrays,
            )
        ):
            active_mask(active, self.n)
            check_out(out, row, self.n, self._n_bodies)  # raises the error

    def normal_forces(self) -> np.ndarray:
        """(N, 4) ground normal force on each wheel [N]: -z of its contact sensor (the world net
        force of its tyre's contacts in the last step's constraint solve; after ``reset``, the
        reset pose's)."""
        return -self._sensordata[:, self._lay[_L_SENSOR : _L_SENSOR + 4] + 2]


class RobotData:
    """Live views of one robot's MuJoCo data in a ``MujocoBatchPlant`` (not an MjData).

    ``qpos``, ``qvel``, ``ctrl`` are views of the robot's state row: a write is its state at the
    next step. ``xpos``, ``xquat``, ``xmat``, ``sensordata`` are the outputs of the robot's last
    step (read-only), ``warning`` its (mjNWARNING, 2) (lastinfo, number) counters. For anything
    else, ``MujocoPlant.mjdata()`` materialises a full MjData copy.
    """

    def __init__(self, plant: MujocoBatchPlant, i: int) -> None:
        b = plant.batch
        self._plant, self._i = plant, i
        self.qpos: np.ndarray = b.bind("qpos")[i]
        self.qvel: np.ndarray = b.bind("qvel")[i]
        self.ctrl: np.ndarray = b.bind("ctrl")[i]
        self.xpos: np.ndarray = plant._xpos[i]
        self.xquat: np.ndarray = plant._xquat[i]
        self.xmat: np.ndarray = plant._xmat[i]
        self.sensordata: np.ndarray = plant._sensordata[i]
        self.warning: np.ndarray = plant._warning[i]

    @property
    def time(self) -> float:
        """The robot's MuJoCo time [s]."""
        return float(self._plant.batch.bind("time")[self._i])


class MujocoPlant:
    """One MMS robot in MuJoCo with one torque motor per wheel: the batch plant of one.

    Attributes:
        input_kind: ``"torque"``: the plant takes wheel torques [N m].
        model: the compiled mujoco.MjModel (the simulation runs a copy: set friction via
            ``set_friction``).
        batch_plant: the ``MujocoBatchPlant`` of one robot behind this facade.
        data: ``RobotData``, live views of the robot's qpos, qvel, ctrl and outputs.
        ids: RobotIds, the robot's element ids in paper order.
        geometry: Geometry read from the model.
        dt: physics time step [s] (model.opt.timestep).
    """

    input_kind: Literal["torque"] = "torque"

    def __init__(self, scene: str | Path | mujoco.MjModel | None = None) -> None:
        """Load ``scene`` (default ``paths.default_scene()``, or a compiled MjModel); reset to
        ``home`` at the origin."""
        self.batch_plant = MujocoBatchPlant(scene, n=1, nthread=1)
        bp = self.batch_plant
        self.model: mujoco.MjModel = bp.model
        self.ids: RobotIds = bp.ids
        self.geometry: Geometry = bp.geometry
        self.dt: float = bp.dt
        self.data = RobotData(bp, 0)
        self._one = np.ones(1, dtype=bool)
        self._tau = np.zeros((1, 2))
        self._eta = bp.eta[0]
        self._snapshot: mujoco.MjData | None = None
        self._out = measurement_buffers(1, 1, len(bp.body_names))
        self._sample = {name: a[0, 0] for name, a in self._out.items() if a.ndim > 2}  # views

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        """Simulation time [s] (of the last good step)."""
        return float(self.batch_plant.t[0])

    def reset(self, q: np.ndarray, eta: np.ndarray | None = None) -> None:
        """Reset to the keyframe ``home`` placed at pose q with body velocity eta.

        Args:
            q: pose (theta [rad], X [m], Y [m]), world frame; the height is the keyframe's.
            eta: (omega [rad/s], v_x [m/s], v_y [m/s]) at the COM, body frame; default zero. The
                wheels spin at (v_x - c omega) / r on the left and (v_x + c omega) / r on the right.
        Raises:
            InputError: q or eta is not 3 finite numbers.
        """
        q = _finite_vector("q", q, 3)
        eta = None if eta is None else _finite_vector("eta", eta, 3)[None]
        self.batch_plant.reset(q[None], eta)

    # ------------------------------------------------------------------ inputs
    def set_torques(self, tau_L: float, tau_R: float) -> None:
        """Side torques [N m], split equally: tau_L / 2 to wheels 1, 2, tau_R / 2 to wheels 3, 4.

        Raises:
            InputError: a torque is not a finite number or |tau_side| exceeds 2 tau_max.
        """
        buf = self._tau
        try:
            buf[0, 0] = tau_L
            buf[0, 1] = tau_R
        except (TypeError, ValueError):
            raise InputError(f"(tau_L, tau_R) must be 2 numbers, got {(tau_L, tau_R)!r}") from None
        self.batch_plant.set_side_torques(buf, self._one)

    def set_wheel_torques(self, tau4: np.ndarray | tuple[float, ...]) -> None:
        """Torque command [N m] for each wheel's motor, paper order; held until changed.

        The delivered torque equals the command until the motor's voltage limit: above that it
        falls linearly to zero at ``geometry.wheel_speed_max`` (see ``wheel_torques()``).

        Raises:
            InputError: not 4 finite numbers, or outside a motor's ctrlrange (no clamping).
        """
        tau = _finite_vector("wheel torques", tau4, 4)
        lo = self.model.actuator_ctrlrange[self.ids.actuators, 0]
        hi = self.model.actuator_ctrlrange[self.ids.actuators, 1]
        bad = (tau < lo) | (tau > hi)
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(
                f"wheel torque {i + 1} = {tau[i]} N m is outside the motor range "
                f"[{lo[i]}, {hi[i]}] N m"
            )
        self.data.ctrl[self.ids.ctrl] = tau

    def set_friction(self, mu: np.ndarray | float) -> None:
        """Each wheel's friction coefficient mu_i [-] (a scalar sets all four); acts next step.

        Raises:
            InputError: mu is not finite or not > 0, or not 1 or 4 numbers.
        """
        self.batch_plant.set_friction(friction_rows(mu, 1))

    def friction(self) -> np.ndarray:
        """(4,) friction coefficients mu_i [-] of the wheels' geoms (the ones in force)."""
        return self.batch_plant.friction()[0]

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """Advance n physics steps holding the current torques.

        Raises:
            InputError: n is not a positive integer.
            SimulationError: MuJoCo raised a warning or an error, or the state is not finite (the
                step that failed; the plant's q, eta are those before it).
        """
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise InputError(f"step count n must be a positive integer, got {n!r}")
        bp, one = self.batch_plant, self._one
        for _ in range(int(n)):
            bp.step(one)
            if bp.failed[0]:
                raise SimulationError(bp.reasons[0])

    # ------------------------------------------------------------------ outputs
    def body_velocity(self) -> tuple[float, float, float]:
        """(omega [rad/s], v_x [m/s], v_y [m/s]) at the COM, heading frame: ``measure().eta``,
        without building the rest of the Measurement (computed once per step by ``step``)."""
        return tuple(self._eta.tolist())  # type: ignore[return-value]

    def normal_forces(self) -> np.ndarray:
        """(4,) ground normal force on each wheel [N] (``MujocoBatchPlant.normal_forces``)."""
        return self.batch_plant.normal_forces()[0]

    def mjdata(self) -> mujoco.MjData:
        """A full MjData copy of the robot's data (contacts, cvel, ...), as of its last step.

        The same MjData object is refreshed and returned on every call.
        """
        if self._snapshot is None:
            self._snapshot = mujoco.MjData(self.model)
        return self.batch_plant.batch.get_data(0, self._snapshot)

    def wheel_torques(self) -> np.ndarray:
        """(4,) torque [N m] each motor delivers now (after its back-EMF/voltage limit)."""
        return self.mjdata().actuator_force[self.ids.actuators].copy()

    def measure(self) -> Measurement:
        """The current Measurement (see ssmr_mj.plant_base.Measurement for frames and units)."""
        bp = self.batch_plant
        if bp.failed[0]:
            raise SimulationError(f"no measurement after the failure: {bp.reasons[0]}")
        bp.measure(self._out, 0, self._one)
        r = self._sample
        return Measurement(
            t=self.time,
            q=r["q"].copy(),
            eta=r["eta"].copy(),
            p_ix=float(self._out["p_ix"][0, 0]),  # a scalar: not a view in _sample
            wheel_speed=r["wheel_speed"].copy(),
            slip=r["wheel_slip"].copy(),
            v_yi=r["wheel_vy"].copy(),
            normal_force=r["wheel_normal"].copy(),
            mu=r["mu"].copy(),
        )

    def wheel_contact_xy(self) -> np.ndarray:
        """(4, 2) world (X, Y) [m] of each wheel's ground contact: centre projected on floor."""
        return self.batch_plant.wheel_contact_xy()[0]

    def body_poses(self) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """The robot's bodies for 3D logging: (names, pos (nb, 3) world [m], quat (nb, 4) wxyz)."""
        b = self.ids.bodies
        return self.batch_plant.body_names, self.data.xpos[b].copy(), self.data.xquat[b].copy()


def _finite_vector(name: str, value: object, n: int) -> np.ndarray:
    """``value`` as n finite floats, else InputError naming ``name``."""
    return vector(name, value, n, InputError)  # type: ignore[arg-type]


def _float_rows(name: str, value: object, n: int, k: int) -> np.ndarray:
    """``value`` as a C-contiguous float64 (n, k) array (finiteness is the caller's check)."""
    try:
        arr = np.ascontiguousarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be {n} rows of {k} numbers, got {value!r}") from None
    if arr.shape != (n, k):
        raise InputError(f"{name} must have shape ({n}, {k}), got shape {arr.shape}")
    return arr
