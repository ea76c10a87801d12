"""The scenario's sections (one frozen dataclass per TOML table) but ``[limits]``."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any, Literal

from controllers._checks import positive
from controllers.backstepping import BacksteppingParams
from controllers.kanayama import KanayamaParams
from controllers.references import Circle, FigureEight, FixedPoint, Line
from controllers.transverse import TransverseParams
from controllers.wheel_pi import WheelPIParams

from ..errors import InputError
from ..plant_base import WHEELS


def _positive_fields(obj: Any, *names: str) -> None:
    """Each named field of ``obj`` that is set (not None) is > 0 (the controllers' one check)."""
    for name in names:
        v = getattr(obj, name)
        if v is not None:
            positive(name, v, InputError)


#: [reference] kind -> class (its fields are the table's other keys).
REFERENCE_KINDS: dict[str, type] = {
    "figure-eight": FigureEight,
    "circle": Circle,
    "line": Line,
    "point": FixedPoint,
}


# --------------------------------------------------------------------------------------------
# The scenario's sections
# --------------------------------------------------------------------------------------------


def _finite3(v: tuple[float, ...] | None, name: str) -> None:
    if v is not None and not all(math.isfinite(x) for x in v):
        raise InputError(f"{name}: must be finite, got {v}")


@dataclass(frozen=True)
class InitialSection:
    """``[initial]``: the robot's state at t = 0.

    Attributes:
        q: pose (theta [rad], X [m], Y [m]), world frame.
        eta: body velocity (omega [rad/s], v_x [m/s], v_y [m/s]), body frame; None = at rest.
    """

    q: tuple[float, float, float] = (0.0, 1.0, -1.0)
    eta: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        _finite3(self.q, "q")
        _finite3(self.eta, "eta")


@dataclass(frozen=True)
class PlantSection:
    """``[plant]``: which plant and which scene.

    Attributes:
        kind: "mujoco" (contact physics), "ideal" (the paper's model (1), (12)) or "unicycle".
        scene: MJCF scene, relative to the scenario file's folder or to the models dir (absolute
            allowed). The paper's plants read the robot's geometry from it too.
    """

    kind: Literal["mujoco", "ideal", "unicycle"] = "mujoco"
    scene: str = "mms/scene.xml"


@dataclass(frozen=True)
class ControllerSection:
    """``[controller]``: the kinematic law; the sub-table of the chosen kind is used.

    Attributes:
        kind: "transverse" (the paper's Proposition 2) or "kanayama" (the baseline).
        transverse: ``controllers.transverse.TransverseParams``.
        kanayama: ``controllers.kanayama.KanayamaParams``.
    """

    kind: Literal["transverse", "kanayama"] = "transverse"
    transverse: TransverseParams = field(default_factory=TransverseParams)
    kanayama: KanayamaParams = field(default_factory=KanayamaParams)

    @property
    def params(self) -> Any:
        """The parameters of the chosen kind."""
        return getattr(self, self.kind)


@dataclass(frozen=True)
class TorqueLayerSection:
    """``[torque_layer]``: (omega, v_x) commands -> wheel torques (MuJoCo plant only).

    Attributes:
        kind: "backstepping" (Sec. III.E on the measured body velocities) or "wheel-pi" (a PI per
            wheel on the speeds (v_x +- c omega) / r).
        backstepping: ``controllers.backstepping.BacksteppingParams``.
        wheel_pi: ``controllers.wheel_pi.WheelPIParams``.
    """

    kind: Literal["backstepping", "wheel-pi"] = "backstepping"
    backstepping: BacksteppingParams = field(default_factory=BacksteppingParams)
    wheel_pi: WheelPIParams = field(default_factory=WheelPIParams)

    @property
    def params(self) -> Any:
        """The parameters of the chosen kind."""
        return getattr(self, self.kind.replace("-", "_"))


@dataclass(frozen=True)
class FrictionSection:
    """``[friction]``: per-wheel friction schedules mu_i(t) in ``ssmr_mj.friction``'s dict schema.

    A ``kind = "random"`` schedule without ``seed`` takes the scenario's ``seed`` (so ``--seed``
    re-draws it); with an explicit ``seed`` it is fixed.

    Attributes:
        all: schedule of every wheel not named below; None = keep the MJCF's friction.
        fl, rl, rr, fr: schedule of one wheel (paper's wheels 1..4); overrides ``all``. Without
            ``all``, either none or all four must be given.
        independent: a random ``all`` schedule is drawn independently per wheel (else one signal
            shared by the four wheels).
    """

    all: dict[str, Any] | None = None
    fl: dict[str, Any] | None = None
    rl: dict[str, Any] | None = None
    rr: dict[str, Any] | None = None
    fr: dict[str, Any] | None = None
    independent: bool = True

    __hash__ = None  # type: ignore[assignment]  # holds dicts

    @property
    def given(self) -> bool:
        """Whether any schedule is given (else the MJCF's friction holds)."""
        return any(getattr(self, k) is not None for k in ("all", *WHEELS))

    def table(self, seed: int) -> dict[str, Any] | None:
        """The table for ``ssmr_mj.friction.wheel_friction_from_dict``; None if none is given.

        Args:
            seed: the scenario's seed, given to random schedules that have no ``seed`` of their own.
        """
        if not self.given:
            return None
        out: dict[str, Any] = {}
        for key in ("all", *WHEELS):
            d = getattr(self, key)
            if d is not None:
                d = copy.deepcopy(d)
                if isinstance(d, dict) and d.get("kind") == "random" and "seed" not in d:
                    d["seed"] = seed
                out[key] = d
        out["independent"] = self.independent
        return out


@dataclass(frozen=True)
class RatesSection:
    """``[rates]``.

    Attributes:
        control_dt: period of the kinematic law (zero-order hold between ticks) [s]; the torque
            layer runs every physics step.
        log_dt: period of the logged samples [s].
    """

    control_dt: float = 0.01
    log_dt: float = 0.01

    def __post_init__(self) -> None:
        _positive_fields(self, "control_dt", "log_dt")


@dataclass(frozen=True)
class MetricsSection:
    """``[metrics]``.

    Attributes:
        steady_from: start of the steady-state window [s]; None = the last third of the run.
    """

    steady_from: float | None = None

    def __post_init__(self) -> None:
        if self.steady_from is not None and self.steady_from < 0:
            raise InputError(f"steady_from: must be >= 0, got {self.steady_from}")


@dataclass(frozen=True)
class RecordingSection:
    """``[recording]``.

    Attributes:
        enabled: write ``recording.rrd``.
        rate_3d: rate of the 3D body poses in the recording [Hz].
    """

    enabled: bool = True
    rate_3d: float = 30.0

    def __post_init__(self) -> None:
        _positive_fields(self, "rate_3d")
