"""``[limits]``: the velocity limits of the scaling, filled in from the model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.scaling import a_max_from_friction

from ..errors import InputError
from ..plant_base import Geometry
from .sections import _positive_fields


@dataclass(frozen=True)
class LimitsSection:
    """``[limits]``: velocity limitation by scaling of signals and time (Sec. III.D).

    Attributes:
        scaling: scale the commands (and the closed loop's time) into the limits; False passes
            the law's commands through unscaled.
        v_max: forward-speed limit [m/s], body x; None = r * wheel_speed_max (from the model).
        omega_max: yaw-rate limit [rad/s]; None = r * wheel_speed_max / c (from the model).
        wheel_speed_max: wheel spin limit [rad/s]; None = (1 - motor_headroom) times the
            model's motor no-load speed.
        motor_headroom: fraction of the stall torque a DC motor keeps at the default wheel-speed
            limit [-], in [0, 1): its torque falls linearly to zero at the no-load speed, so a
            wheel at the no-load speed cannot accelerate, brake less hard, or turn the robot.
        a_max: limit on |v_x omega| [m/s^2]; None = on the MuJoCo plant, safety times the
            model's measured ICR boundary at mu = 0.4 (``ssmr_mj.model.measured_vx_omega_limit``:
            the table models/mms/icr_boundary.csv, see models/mms/README.md); on the paper's
            plants (or a scene whose robot has no table),
            safety * (g/2) sum(gamma_i mu_i), the corrected (13) at the lowest mu_i of the
            friction schedules.
        safety: factor in (0, 1] on the friction bound when a_max is None [-].
        accel_max: limit on the rate of the scaled forward-speed command [m/s^2]; with
            alpha_max, the scaling also slows the clock so that the command ramps instead of
            stepping (``controllers.scaling.rate_limited_factor``). None = no rate limit.
        alpha_max: limit on the rate of the scaled yaw-rate command [rad/s^2]; given together
            with accel_max.
    """

    scaling: bool = True
    v_max: float | None = None
    omega_max: float | None = None
    wheel_speed_max: float | None = None
    motor_headroom: float = 0.4
    a_max: float | None = None
    safety: float = 0.8
    accel_max: float | None = None
    alpha_max: float | None = None

    def __post_init__(self) -> None:
        _positive_fields(
            self,
            "v_max",
            "omega_max",
            "wheel_speed_max",
            "a_max",
            "safety",
            "accel_max",
            "alpha_max",
        )
        if not (0.0 <= self.motor_headroom < 1.0):
            raise InputError(f"motor_headroom: must be in [0, 1), got {self.motor_headroom}")
        if (self.accel_max is None) != (self.alpha_max is None):
            raise InputError("accel_max, alpha_max: give both or neither")
        if self.safety > 1.0:
            raise InputError(f"safety: must be in (0, 1], got {self.safety}")

    def resolved(
        self, geometry: Geometry, mu_low: float | np.ndarray, a_max: float | None = None
    ) -> dict[str, float]:
        """The limits with every None filled in from the model and the friction bound.

        Args:
            geometry: the robot read from the compiled model.
            mu_low: the lowest friction coefficient each wheel will see (scalar or 4 values in
                the order fl, rl, rr, fr) [-].
            a_max: the plant's default |v_x omega| bound [m/s^2] when the section gives none
                (the MuJoCo plant's measured ICR boundary times ``safety``); None = the
                friction bound (13).

        Returns:
            {"v_max" [m/s], "omega_max" [rad/s], "wheel_speed_max" [rad/s], "a_max" [m/s^2]}.
        """
        mu = np.broadcast_to(np.asarray(mu_low, dtype=float), (4,))
        if not np.all(np.isfinite(mu)) or np.any(mu <= 0):
            raise InputError(f"limits: mu_low must be finite and > 0, got {mu_low}")
        w = (
            self.wheel_speed_max
            if self.wheel_speed_max is not None
            else (1.0 - self.motor_headroom) * geometry.wheel_speed_max
        )
        v = self.v_max if self.v_max is not None else geometry.r * w
        om = self.omega_max if self.omega_max is not None else geometry.r * w / geometry.c
        if self.a_max is not None:
            a = self.a_max
        elif a_max is not None:
            a = a_max
        else:
            a = a_max_from_friction(mu.tolist(), geometry.g, geometry.a, geometry.b, self.safety)
        return {"v_max": float(v), "omega_max": float(om), "wheel_speed_max": float(w), "a_max": a}
