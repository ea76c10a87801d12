"""The MuJoCo plant's compiled kernels: the failure check, yaw unwrapping, body velocity, wheel
speeds, torque split and measurement of every robot of a batch, on ``mujoco.batch``'s arrays."""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import mujoco.batch
import numpy as np

from ssmr_mj.controllers._jit import kernel

from ..model import WHEEL_SENSOR
from ..plant_base import (
    icr_x,
    measured_ok,
    out_ok,
    rolling_speeds,
)

_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
_NONE = int(mujoco.mjtStage.mjSTAGE_NONE)
_PI = math.pi
_TWO_PI = 2.0 * math.pi

#: ``status`` codes: bit k (k < mjNWARNING) = MuJoCo warning k rose in the step; and these two.
NONFINITE = 1 << 16
MJ_ERROR = 1 << 17
BAD_TORQUE = 1 << 18  # a side torque given to the robot was not finite or beyond its limit

#: Contact-force sensor of each wheel (paper order): -z of its world net force is N_i [N]; the
#: naming contract's name (``ssmr_mj.model.WHEEL_SENSOR``).
CONTACT_SENSOR = WHEEL_SENSOR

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
    one costs its unboxing at every call): q (n, 3), eta (n, 3), wheel_speed (n, 4), t (n,),
    yaw (n,) of f (float64) and seen (n, nw), status (n,) of w (int32); the layout of
    ``_buffers``."""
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
        w_left, w_right = rolling_speeds(vx, omega, c, r)
        for k in range(4):
            state[i, qv + lay[_L_WDOF + k]] = w_left if k < 2 else w_right
        for k in range(nu):
            state[i, ct + k] = 0.0


@kernel
def _side_check(tl, tr, limit):
    """0 when side torques tl, tr [N m] are finite and within +-limit, 1 when one is not finite,
    2 when one is beyond the limit."""
    if not (math.isfinite(tl) and math.isfinite(tr)):
        return 1
    if abs(tl) > limit or abs(tr) > limit:
        return 2
    return 0


@kernel
def _write_split(state, lay, i, tl, tr):
    """Robot i's motor inputs from its side torques: tl / 2 to wheels 1, 2, tr / 2 to 3, 4."""
    ct = lay[_L_CTRL]
    half_l, half_r = 0.5 * tl, 0.5 * tr
    for k in range(4):
        state[i, ct + lay[_L_CTRLID + k]] = half_l if k < 2 else half_r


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
            bad = _side_check(tau[i, 0], tau[i, 1], limit)
            if bad:
                return 2 * i + bad - 1
    for i in range(n):
        if active[i]:
            _write_split(state, lay, i, tau[i, 0], tau[i, 1])
    return -1


@kernel
def _split_each(tau, active, state, lay, limit, status):
    """``_split_torques`` robot by robot, for a bound per-step call: an active robot whose side
    torques are not finite or beyond +-limit gets ``BAD_TORQUE`` in status and its motors keep
    their inputs (nothing clamped); the others are written. Returns the number refused."""
    bad = 0
    for i in range(state.shape[0]):
        if not active[i]:
            continue
        tl, tr = tau[i, 0], tau[i, 1]
        if _side_check(tl, tr, limit):
            status[i] |= BAD_TORQUE
            bad += 1
            continue
        _write_split(state, lay, i, tl, tr)
    return bad


@kernel
def _set_wheel_mu(friction, lay, mu):
    """Every robot's wheel geoms' sliding friction from mu (N, 4) [-], paper order, when every
    value is finite and > 0 (then -1); else nothing is written and it returns the flat index of
    the first that is not."""
    n = friction.shape[0]
    if mu.shape[0] != n or mu.shape[1] != 4:
        return 0
    for i in range(n):
        for k in range(4):
            v = mu[i, k]
            if not (math.isfinite(v) and v > 0.0):
                return 4 * i + k
    for i in range(n):
        for k in range(4):
            friction[i, lay[_L_WGEOM + k], 0] = mu[i, k]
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


class MeasureSource(NamedTuple):
    """What the MuJoCo plant's measurement reads (its own arrays, fixed for its life; bound in
    ``MujocoBatchPlant.__init__``). N robots, the robot first.

    Attributes:
        q: (N, 3) pose (theta [rad], X [m], Y [m]), world frame.
        eta: (N, 3) velocity (omega [rad/s], v_x [m/s], v_y [m/s]) at the COM, body frame.
        wheel_speed: (N, 4) wheel spin rates [rad/s], paper order.
        status: (N,) int32 failure code of the last step (0: none).
        sensordata: (N, nsensordata) ``mujoco.batch``'s sensor readings; the contact sensors'
            world net force [N] at the addresses of ``lay``.
        friction: (N, ngeom, 3) geom friction (sliding, torsional, rolling) [-].
        xpos: (N, nbody, 3) body positions [m], world frame.
        xquat: (N, nbody, 4) body orientations (w, x, y, z), world frame.
        lay: the integer layout of ``_layout`` (state offsets, wheel and sensor addresses).
        bodies: (n_bodies,) int64 ids of the bodies whose poses are logged.
        wheel_x: (4,) wheel contact x_i [m], body frame, paper order.
        wheel_y: (4,) wheel contact y_i [m], body frame.
        r: wheel radius [m].
    """

    q: np.ndarray
    eta: np.ndarray
    wheel_speed: np.ndarray
    status: np.ndarray
    sensordata: np.ndarray
    friction: np.ndarray
    xpos: np.ndarray
    xquat: np.ndarray
    lay: np.ndarray
    bodies: np.ndarray
    wheel_x: np.ndarray
    wheel_y: np.ndarray
    r: float


@kernel
def _measure(src, out, body, active, row):
    """Sample ``row`` of every active robot that has not failed (status 0; a failed robot's
    MuJoCo data may have been reset): the plant's arrays ``src`` (a :class:`MeasureSource`)
    into the log arrays ``out`` (``ssmr_mj.plant_base.MeasuredLog``) and ``body``
    (``BodyLog``); see ``MujocoBatchPlant.measure`` for the signals.

    Returns False, writing nothing, unless every log array is (N, S, ...) with row < S and
    active is (N,).
    """
    q, eta, lay, bodies = src.q, src.eta, src.lay, src.bodies
    n, nb = q.shape[0], bodies.shape[0]
    ok = (
        active.shape[0] == n
        and measured_ok(out, n, row)
        and out_ok(body.body_pos, n, row, (nb, 3))
        and out_ok(body.body_quat, n, row, (nb, 4))
    )
    if not ok:
        return False
    r, wheel_x, wheel_y, xpos, xquat = src.r, src.wheel_x, src.wheel_y, src.xpos, src.xquat
    for i in range(n):
        if not active[i] or src.status[i] != 0:
            continue
        omega, vx, vy = eta[i, 0], eta[i, 1], eta[i, 2]
        for j in range(3):
            out.q[i, row, j] = q[i, j]
            out.eta[i, row, j] = eta[i, j]
        out.p_ix[i, row] = icr_x(omega, vy)
        for k in range(4):
            spin = src.wheel_speed[i, k]
            out.wheel_speed[i, row, k] = spin
            out.wheel_slip[i, row, k] = r * spin - (vx - omega * wheel_y[k])
            out.wheel_vy[i, row, k] = vy + omega * wheel_x[k]
            out.wheel_normal[i, row, k] = -src.sensordata[i, lay[_L_SENSOR + k] + 2]
            out.mu[i, row, k] = src.friction[i, lay[_L_WGEOM + k], 0]
        _wheel_xy(xpos, lay, i, out.wheel_xy[i, row])
        for j in range(nb):
            b = bodies[j]
            for c in range(3):
                body.body_pos[i, row, j, c] = xpos[i, b, c]
            for c in range(4):
                body.body_quat[i, row, j, c] = xquat[i, b, c]
    return True
