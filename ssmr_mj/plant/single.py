"""``MujocoPlant``: one MMS robot in MuJoCo, a facade over the batch plant of one."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import mujoco
import mujoco.batch
import numpy as np

from ..errors import InputError
from ..model import RobotIds
from ..one_robot import OneRobot, finite_vector
from ..plant_base import Geometry
from .batch import MujocoBatchPlant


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


class MujocoPlant(OneRobot):
    """One MMS robot in MuJoCo with one torque motor per wheel: the batch plant of one
    (``step``, ``measure`` and ``wheel_contact_xy`` are ``OneRobot``'s, the batch's own calls).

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
    batch_plant: MujocoBatchPlant

    def __init__(self, scene: str | Path | mujoco.MjModel | None = None) -> None:
        """Load ``scene`` (default ``paths.default_scene()``, or a compiled MjModel); reset to
        ``home`` at the origin."""
        bp = MujocoBatchPlant(scene, n=1, nthread=1)
        super().__init__(bp, len(bp.body_names))
        self.model: mujoco.MjModel = bp.model
        self.ids: RobotIds = bp.ids
        self.geometry: Geometry = bp.geometry
        self.dt: float = bp.dt
        self.data = RobotData(bp, 0)
        self._tau = np.zeros((1, 2))
        self._eta = bp.eta[0]
        self._snapshot: mujoco.MjData | None = None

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
        self._reset(q, eta, "q", "eta")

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
        tau = finite_vector("wheel torques", tau4, 4)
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
        self.batch_plant.set_friction(mu)  # the batch of one checks it (the same messages)

    def friction(self) -> np.ndarray:
        """(4,) friction coefficients mu_i [-] of the wheels' geoms (the ones in force)."""
        return self.batch_plant.friction()[0]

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

    def body_poses(self) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """The robot's bodies for 3D logging: (names, pos (nb, 3) world [m], quat (nb, 4) wxyz)."""
        b = self.ids.bodies
        return self.batch_plant.body_names, self.data.xpos[b].copy(), self.data.xquat[b].copy()
