"""What every plant shares: the robot's geometry, one measurement, and the plant interface.

Three plants stand behind this interface:

- ``ssmr_mj.plant.MujocoPlant`` (input: wheel torques), contact physics in MuJoCo;
- ``ssmr_mj.ideal.IdealPlant`` (input: body velocities (omega, v_x)), the paper's model:
  kinematics (1) with the lateral dynamics (12) and Coulomb friction (10);
- ``ssmr_mj.ideal.UnicyclePlant`` (input: (omega, v_x)), the same with v_y = 0.

Frames: ``q = (theta, X, Y)`` is the pose in the world frame (theta continuous, not wrapped);
``eta = (omega, v_x, v_y)`` is the body-frame velocity at the centre of mass (the body origin).
Wheel order everywhere is the paper's: 0 = 1 front-left, 1 = 2 rear-left, 2 = 3 rear-right,
3 = 4 front-right.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from controllers.reduced_dynamics import static_loads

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


def icr_x(omega: float, v_y: float) -> float:
    """p_Ix = -v_y / omega [m] from (5); NaN where |omega| < OMEGA_EPS."""
    return float(-v_y / omega) if abs(omega) >= OMEGA_EPS else float("nan")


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
