"""The MuJoCo plant: the MMS robot on contact physics, driven by wheel torques.

Frames: ``q = (theta, X, Y)`` world (theta continuous, unwrapped by accumulating yaw increments
every physics step); ``eta = (omega, v_x, v_y)`` at the COM (the chassis origin) in the body's
heading frame (x forward, y left, projected on the floor plane). Wheels in the paper's order
``WHEELS`` = (fl, rl, rr, fr).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

from controllers._checks import vector

from .errors import InputError, SimulationError
from .model import RobotIds, load_model, read_geometry
from .plant_base import Geometry, Measurement, icr_x

_TWO_PI = 2.0 * math.pi


def _wrap(angle: float) -> float:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (angle + math.pi) % _TWO_PI - math.pi


def _finite_vector(name: str, value: object, n: int) -> np.ndarray:
    """``value`` as n finite floats, else InputError naming ``name``."""
    return vector(name, value, n, InputError)  # type: ignore[arg-type]


class MujocoPlant:
    """The MMS robot in MuJoCo with one torque motor per wheel.

    Attributes:
        input_kind: ``"torque"``: the plant takes wheel torques [N m].
        model: the compiled mujoco.MjModel (write ``model.geom_friction`` via ``set_friction``).
        data: the mujoco.MjData.
        ids: RobotIds, the robot's element ids in paper order.
        geometry: Geometry read from the model.
        dt: physics time step [s] (model.opt.timestep).
    """

    input_kind: Literal["torque"] = "torque"

    def __init__(self, scene: str | Path | None = None) -> None:
        """Load ``scene`` (default ``paths.default_scene()``); reset to ``home`` at the origin."""
        self.model: mujoco.MjModel = load_model(scene)
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        self.ids: RobotIds = RobotIds.resolve(self.model)
        self.geometry: Geometry = read_geometry(self.model)
        self.dt: float = float(self.model.opt.timestep)
        g = self.geometry
        self._wheel_x = g.wheel_x
        self._wheel_y = g.wheel_y
        self._ctrl_lo = self.model.actuator_ctrlrange[self.ids.actuators, 0].copy()
        self._ctrl_hi = self.model.actuator_ctrlrange[self.ids.actuators, 1].copy()
        # geom id -> wheel index (or -1), for summing contact normal forces without a name lookup
        self._geom_wheel = np.full(self.model.ngeom, -1, dtype=np.intp)
        self._geom_wheel[self.ids.wheel_geoms] = np.arange(4)
        self._elliptic = self.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        self._force6 = np.zeros(6)
        self._qa = self.ids.root_qpos
        self._va = self.ids.root_dof
        self._theta = 0.0
        self._yaw = 0.0
        self._warnings = np.zeros(len(self.data.warning), dtype=np.int64)
        # views into MjData's fixed buffers, taken once (each attribute access builds a new view)
        d = self.data
        self._qpos = d.qpos
        self._qvel = d.qvel
        self._rot = d.xmat[self.ids.chassis]  # row-major 3x3, body -> world
        self._warn_view = d.warning.number
        self._warn_bytes = b""
        # per-wheel motor ranges as floats, and the ctrl slots the side torques go to
        self._lo4 = self._ctrl_lo.tolist()
        self._hi4 = self._ctrl_hi.tolist()
        self._ctrl_ids = [int(i) for i in self.ids.ctrl]
        self._ctrl = d.ctrl
        self.reset(np.zeros(3))

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        """Simulation time [s]."""
        return float(self.data.time)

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
        eta = np.zeros(3) if eta is None else _finite_vector("eta", eta, 3)
        m, d, ids, g = self.model, self.data, self.ids, self.geometry
        mujoco.mj_resetDataKeyframe(m, d, ids.home_key)
        theta, x, y = (float(v) for v in q)
        omega, vx, vy = (float(v) for v in eta)
        qa, va = self._qa, self._va
        d.qpos[qa] = x
        d.qpos[qa + 1] = y
        d.qpos[qa + 3 : qa + 7] = (math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2))
        ct, st = math.cos(theta), math.sin(theta)
        d.qvel[va : va + 3] = (ct * vx - st * vy, st * vx + ct * vy, 0.0)
        d.qvel[va + 3 : va + 6] = (0.0, 0.0, omega)
        w_left, w_right = (vx - g.c * omega) / g.r, (vx + g.c * omega) / g.r
        d.qvel[ids.wheel_dofs] = (w_left, w_left, w_right, w_right)
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        self._theta = theta
        self._yaw = _wrap(theta)
        self._warnings[:] = d.warning.number
        self._warn_bytes = self._warn_view.tobytes()

    # ------------------------------------------------------------------ inputs
    def set_torques(self, tau_L: float, tau_R: float) -> None:
        """Side torques [N m], split equally: tau_L / 2 to wheels 1, 2, tau_R / 2 to wheels 3, 4.

        Raises:
            InputError: a torque is not finite or |tau_side| / 2 exceeds a motor's ctrlrange.
        """
        if type(tau_L) is float and type(tau_R) is float:  # the runner's path: one scalar check
            tl, tr = tau_L, tau_R
            if not (math.isfinite(tl) and math.isfinite(tr)):
                raise InputError(f"(tau_L, tau_R) must be finite, got {[tl, tr]}")
        else:
            tl, tr = _finite_vector("(tau_L, tau_R)", (tau_L, tau_R), 2).tolist()
        lim = 2.0 * self.geometry.tau_max
        for name, v in (("tau_L", tl), ("tau_R", tr)):
            if abs(v) > lim:
                raise InputError(f"{name} = {v} N m is beyond the side limit +-{lim} N m")
        tau = (0.5 * tl, 0.5 * tl, 0.5 * tr, 0.5 * tr)
        lo, hi, ctrl = self._lo4, self._hi4, self._ctrl
        for i, v in enumerate(tau):  # set_wheel_torques' range check, on floats
            if v < lo[i] or v > hi[i]:
                raise InputError(
                    f"wheel torque {i + 1} = {v} N m is outside the motor range "
                    f"[{lo[i]}, {hi[i]}] N m"
                )
        for i, v in zip(self._ctrl_ids, tau, strict=True):
            ctrl[i] = v

    def set_wheel_torques(self, tau4: np.ndarray | tuple[float, ...]) -> None:
        """Torque command [N m] for each wheel's motor, paper order; held until changed.

        The delivered torque equals the command until the motor's voltage limit: above that it
        falls linearly to zero at ``geometry.wheel_speed_max`` (see ``wheel_torques()``).

        Raises:
            InputError: not 4 finite numbers, or outside a motor's ctrlrange (no clamping).
        """
        tau = _finite_vector("wheel torques", tau4, 4)
        bad = (tau < self._ctrl_lo) | (tau > self._ctrl_hi)
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(
                f"wheel torque {i + 1} = {tau[i]} N m is outside the motor range "
                f"[{self._ctrl_lo[i]}, {self._ctrl_hi[i]}] N m"
            )
        self.data.ctrl[self.ids.ctrl] = tau

    def set_friction(self, mu: np.ndarray | float) -> None:
        """Each wheel's friction coefficient mu_i [-] (a scalar sets all four); acts next step.

        Raises:
            InputError: mu is not finite or not > 0, or not 1 or 4 numbers.
        """
        arr = np.array(mu, dtype=float)
        if arr.ndim == 0:
            arr = np.full(4, float(arr))
        arr = _finite_vector("mu", arr, 4)
        if np.any(arr <= 0):
            raise InputError(f"mu must be > 0 for every wheel, got {arr.tolist()}")
        self.model.geom_friction[self.ids.wheel_geoms, 0] = arr

    def friction(self) -> np.ndarray:
        """(4,) friction coefficients mu_i [-] of the wheels' geoms (the ones in force)."""
        return self.model.geom_friction[self.ids.wheel_geoms, 0].copy()

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """Advance n physics steps holding the current torques.

        Raises:
            InputError: n is not a positive integer.
            SimulationError: MuJoCo raised a warning, or the state is not finite.
        """
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise InputError(f"step count n must be a positive integer, got {n!r}")
        m, d = self.model, self.data
        qpos = self._qpos
        qa = self._qa
        for _ in range(int(n)):
            mujoco.mj_step(m, d)
            w, x, y, z = qpos[qa + 3], qpos[qa + 4], qpos[qa + 5], qpos[qa + 6]
            # scale-free form: qpos's quaternion is not renormalised until the next step
            yaw = math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)
            self._theta += _wrap(yaw - self._yaw)
            self._yaw = yaw
        # mj_step leaves xpos/xmat at the start of its last step: bring the frames to qpos
        mujoco.mj_kinematics(m, d)
        self._check()

    def _check(self) -> None:
        d = self.data
        counts = self._warn_view
        if counts.tobytes() != self._warn_bytes:  # cheap test first: any counter changed
            new = counts > self._warnings
            self._warnings[:] = counts
            self._warn_bytes = counts.tobytes()  # MuJoCo's own dtype (int32), not _warnings'
            if new.any():
                names = [mujoco.mjtWarning(i).name for i in np.flatnonzero(new)]
                raise SimulationError(f"MuJoCo warning at t = {d.time:.4f} s: {', '.join(names)}")
        # a NaN or inf anywhere makes the sum non-finite
        add = np.add.reduce
        if not math.isfinite(float(add(self._qpos)) + float(add(self._qvel))):
            raise SimulationError(f"non-finite state at t = {d.time:.4f} s")

    # ------------------------------------------------------------------ outputs
    def body_velocity(self) -> tuple[float, float, float]:
        """(omega [rad/s], v_x [m/s], v_y [m/s]) at the COM, heading frame: ``measure().eta``.

        The same floats as ``measure().eta`` without building the rest of the Measurement (the
        runner's torque layer needs only these every physics step).
        """
        va = self._va
        qv = self._qvel.tolist()  # one conversion instead of six numpy scalar reads
        vw0, vw1 = qv[va], qv[va + 1]
        a0, a1, a2 = qv[va + 3], qv[va + 4], qv[va + 5]  # angular velocity, body frame
        rot = self._rot  # row-major 3x3, body -> world
        omega = float(rot[6] * a0 + rot[7] * a1 + rot[8] * a2)
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        return omega, c * vw0 + s * vw1, -s * vw0 + c * vw1

    def normal_forces(self) -> np.ndarray:
        """(4,) ground normal force on each wheel [N], summed over its geom's contacts.

        The forces are those of the last step's constraint solve (the ones that moved the robot to
        the present state); after ``reset`` they are those of the reset pose.
        """
        m, d = self.model, self.data
        out = np.zeros(4)
        nc = d.ncon
        if nc == 0:
            return out
        g = d.contact.geom[:nc]
        wheel = np.maximum(self._geom_wheel[g[:, 0]], self._geom_wheel[g[:, 1]])
        adr = d.contact.efc_address[:nc]
        sel = (wheel >= 0) & (adr >= 0)
        if not sel.any():
            return out
        if self._elliptic:
            out += np.bincount(wheel[sel], weights=d.efc_force[adr[sel]], minlength=4)
        else:
            for i in np.flatnonzero(sel):
                mujoco.mj_contactForce(m, d, int(i), self._force6)
                out[wheel[i]] += self._force6[0]
        return out

    def wheel_torques(self) -> np.ndarray:
        """(4,) torque [N m] each motor delivers now (after its back-EMF/voltage limit)."""
        return self.data.actuator_force[self.ids.actuators].copy()

    def measure(self) -> Measurement:
        """The current Measurement (see ssmr_mj.plant_base.Measurement for frames and units)."""
        d, g = self.data, self.geometry
        omega, vx, vy = self.body_velocity()
        qa = self._qa
        spin = d.qvel[self.ids.wheel_dofs].copy()
        v_xi = vx - omega * self._wheel_y
        return Measurement(
            t=float(d.time),
            q=np.array((self._theta, d.qpos[qa], d.qpos[qa + 1])),
            eta=np.array((omega, vx, vy)),
            p_ix=icr_x(omega, vy),
            wheel_speed=spin,
            slip=g.r * spin - v_xi,
            v_yi=vy + omega * self._wheel_x,
            normal_force=self.normal_forces(),
            mu=self.friction(),
        )

    def wheel_contact_xy(self) -> np.ndarray:
        """(4, 2) world (X, Y) [m] of each wheel's ground contact: centre projected on floor.

        The tyre is a sphere about the wheel centre, so on a flat floor the contact point is exactly
        below the centre.
        """
        return self.data.xpos[self.ids.wheel_bodies, :2].copy()

    def body_poses(self) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """The robot's bodies for 3D logging: (names, pos (nb, 3) world [m], quat (nb, 4) wxyz)."""
        if not hasattr(self, "_body_names"):
            self._body_names = self.ids.body_names(self.model)
        b = self.ids.bodies
        return self._body_names, self.data.xpos[b].copy(), self.data.xquat[b].copy()
