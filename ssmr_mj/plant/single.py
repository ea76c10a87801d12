"""``MujocoPlant``: one MMS robot in MuJoCo, a facade over the batch plant of one."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import mujoco
import mujoco.batch
import numpy as np

from controllers._checks import vector

from ..errors import InputError, SimulationError
from ..model import RobotIds
from ..plant_base import (
    Geometry,
    Measurement,
    OneRobot,
    friction_rows,
)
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
        self._one_robot = OneRobot(bp, len(bp.body_names))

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
        return self._one_robot.measure(self.time)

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
