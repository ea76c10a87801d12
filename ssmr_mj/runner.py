"""The closed loop at its rates: reference -> kinematic law -> scaling -> torque layer -> plant.

One physics step of the loop (the plant's ``dt``, from the MJCF):

1. on a control tick (every ``rates.control_dt``, a whole number of physics steps): sample the
   reference at the scaled time tau, evaluate the kinematic law at the measured pose, find the
   scaling factor s in (0, 1] (Sec. III.D), hold the command eta*_d = s (omega, v_x) until the
   next tick (zero-order hold), advance the law's state (oscillator xi, filter z_s) by
   d tau = s * control_dt, and update each wheel's friction mu_i(t) from the schedules and the
   terrain patches under the wheels;
2. every physics step: the torque layer turns eta*_d and the measured eta into (tau_L, tau_R)
   (MuJoCo plant), or the velocity plant takes eta*_d directly (the paper's plants);
3. log (every ``rates.log_dt``), then step the plant; tau advances by s * dt.

Under scaling the whole closed loop runs on the scaled time tau (d tau/dt = s): the reference
clock, the oscillator and the filter; so the path is kept and the reference is slowed down.

A MuJoCo warning, a NaN, a law whose conditions fail, or an unstable state (``DIVERGENCE``) stops
the run at once: what was computed is kept, ``diverged`` is set and ``reason`` says why.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.backstepping import BacksteppingTorque
from controllers.errors import ControllerError
from controllers.kanayama import KanayamaController
from controllers.references import Circle, FigureEight, FixedPoint, Line
from controllers.scaling import RateLimits, VelocityLimits, rate_limited_factor, scale_factor
from controllers.se2 import wrap_angle
from controllers.transverse import TransverseController
from controllers.wheel_pi import WheelSpeedPI

from .errors import InputError, SimulationError, SsmrError
from .friction import Terrain, wheel_points
from .ideal import IdealPlant, UnicyclePlant
from .metrics import compute_metrics
from .model import RobotIds, load_model, measured_vx_omega_limit
from .plant import MujocoPlant
from .plant_base import Geometry, Measurement
from .runlog import RunLog
from .scenario import Scenario, resolve_scene

#: Thresholds of an unstable state: |v_x|, |v_y| [m/s], |omega| [rad/s], |q~ position| [m].
DIVERGENCE = {"speed": 10.0, "omega": 100.0, "position_error": 50.0}


@dataclass
class RunResult:
    """What one run produced.

    Attributes:
        scenario: the scenario that ran (after overrides).
        log: every logged signal (see ``ssmr_mj.runlog.SIGNALS``).
        metrics: the flat ``metrics.json`` content.
        diverged: the run stopped early (MuJoCo warning, NaN, unstable state, failed law).
        reason: one line saying why it stopped early, else None.
    """

    scenario: Scenario
    log: RunLog
    metrics: dict[str, Any]
    diverged: bool = False
    reason: str | None = None


@dataclass
class _Parts:
    plant: Any
    geometry: Geometry
    model: Any
    reference: Any
    law: Any
    layer: Any
    limits: VelocityLimits | None
    rates: RateLimits | None
    a_max: float
    terrain: Terrain | None
    extra_meta: dict[str, Any] = field(default_factory=dict)


_REFERENCES = (FigureEight, Circle, Line, FixedPoint)


def _steps_per(period: float, dt: float, name: str) -> int:
    """Physics steps in ``period``; refused unless a whole, positive number."""
    n = round(period / dt)
    if n < 1 or abs(n * dt - period) > 1e-9 * max(1.0, period):
        raise InputError(
            f"rates.{name}: {period} s must be a whole multiple of the physics step {dt} s"
        )
    return n


def build(scenario: Scenario) -> _Parts:
    """Build the plant, reference, kinematic law, torque layer, limits and terrain of a scenario.

    Geometry and the physics step come from the scenario's MJCF for every plant kind (the paper's
    plants read the same model), so all three describe the same robot.
    """
    scene = resolve_scene(scenario)
    kind = scenario.plant.kind
    if kind == "mujoco":
        plant: Any = MujocoPlant(scene)
        model = plant.model
    else:
        model = load_model(scene)
        plant = (IdealPlant if kind == "ideal" else UnicyclePlant).from_model(model)
    geometry = plant.geometry

    reference = scenario.reference
    if not isinstance(reference, _REFERENCES):
        raise InputError(f"reference: unsupported kind {type(reference).__name__}")

    if scenario.controller.kind == "transverse":
        law: Any = TransverseController(scenario.controller.transverse)
    else:
        law = KanayamaController(scenario.controller.kanayama)

    layer: Any = None
    if plant.input_kind == "torque":
        if scenario.torque_layer.kind == "backstepping":
            layer = BacksteppingTorque.from_geometry(scenario.torque_layer.backstepping, geometry)
        else:
            layer = WheelSpeedPI(
                scenario.torque_layer.wheel_pi, geometry.c, geometry.r, 2.0 * geometry.tau_max
            )

    mu_model = float(model.geom_friction[plant_wheel_geoms(plant, model)[0], 0])
    terrain = scenario.terrain_model(mu_model)
    mu_low = terrain.bounds[0] if terrain is not None else mu_model
    limits_section = scenario.limits
    measured = measured_vx_omega_limit(scene) if kind == "mujoco" else None
    if limits_section.a_max is None and measured is not None:
        # on contact physics the ICR leaves the wheelbase far below the friction bound (13):
        # scale to the model's measured boundary (models/mms/README.md, "Stability boundary")
        limits_section = dataclasses.replace(limits_section, a_max=limits_section.safety * measured)
    lim = limits_section.resolved(geometry, mu_low)
    limits = (
        VelocityLimits(
            v_max=lim["v_max"],
            omega_max=lim["omega_max"],
            wheel_speed_max=lim["wheel_speed_max"],
            a_max=lim["a_max"],
            c=geometry.c,
            r=geometry.r,
        )
        if scenario.limits.scaling
        else None
    )
    ls = scenario.limits
    rates = (
        RateLimits(ls.accel_max, ls.alpha_max)
        if ls.scaling and ls.accel_max is not None and ls.alpha_max is not None
        else None
    )
    return _Parts(
        plant, geometry, model, reference, law, layer, limits, rates, lim["a_max"], terrain
    )


def plant_wheel_geoms(plant: Any, model: Any) -> list[int]:
    """Geom ids of the four wheels (paper order), from the MuJoCo plant or the model by name."""
    ids = getattr(plant, "ids", None) or RobotIds.resolve(model)
    return [int(g) for g in ids.wheel_geoms]


class _Log:
    """Pre-allocated log arrays, filled sample by sample."""

    def __init__(self, n: int, n_bodies: int) -> None:
        self.k = 0
        self.a: dict[str, np.ndarray] = {}
        from .runlog import SIGNALS

        for name, (shape, _, _) in SIGNALS.items():
            self.a[name] = np.full((n, *shape), np.nan)
        if n_bodies:
            self.a["body_pos"] = np.full((n, n_bodies, 3), np.nan)
            self.a["body_quat"] = np.full((n, n_bodies, 4), np.nan)

    def trimmed(self) -> dict[str, np.ndarray]:
        return {k: v[: self.k] for k, v in self.a.items()}


class _Progress:
    """A one-line progress bar on a terminal (stderr); silent in CI and when not a TTY."""

    def __init__(self, total: float, enabled: bool) -> None:
        self.total = total
        self.enabled = enabled and sys.stderr.isatty()
        self.last = -1

    def update(self, t: float) -> None:
        if not self.enabled:
            return
        pct = int(100 * t / self.total)
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r  [{bar:<25}] {pct:3d}%  t = {t:6.1f} s")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def _check_state(m: Measurement, err_pos: float) -> str | None:
    if not (np.all(np.isfinite(m.q)) and np.all(np.isfinite(m.eta))):
        return f"non-finite state at t = {m.t:.3f} s: q = {m.q}, eta = {m.eta}"
    if max(abs(m.eta[1]), abs(m.eta[2])) > DIVERGENCE["speed"]:
        return (
            f"unstable: body speed {m.eta[1:]} m/s beyond {DIVERGENCE['speed']} at t = {m.t:.3f} s"
        )
    if abs(m.eta[0]) > DIVERGENCE["omega"]:
        lim = DIVERGENCE["omega"]
        return f"unstable: yaw rate {m.eta[0]:.1f} rad/s beyond {lim} at t = {m.t:.3f} s"
    if err_pos > DIVERGENCE["position_error"]:
        return f"unstable: position error {err_pos:.1f} m at t = {m.t:.3f} s"
    return None


def run(
    scenario: Scenario,
    *,
    progress: bool = False,
    on_sample: Callable[[int], None] | None = None,
) -> RunResult:
    """Run a scenario's closed loop and compute its metrics.

    Args:
        scenario: what to run (see ``ssmr_mj.scenario``).
        progress: show a progress bar on a terminal (never in CI or when stderr is not a TTY).
        on_sample: called with the sample index after each logged sample (for tests).

    Returns:
        The run's log and metrics; ``diverged``/``reason`` say whether and why it stopped early.

    Raises:
        SsmrError: bad input found while building the loop (scene, parameters, rates).
    """
    wall0 = time.perf_counter()
    parts = build(scenario)
    plant, geo, law, layer = parts.plant, parts.geometry, parts.law, parts.layer
    dt = float(plant.dt)
    n_steps = round(scenario.duration / dt)
    k_ctrl = _steps_per(scenario.rates.control_dt, dt, "control_dt")
    k_log = _steps_per(scenario.rates.log_dt, dt, "log_dt")
    torque_plant = plant.input_kind == "torque"
    wheel_pi = isinstance(layer, WheelSpeedPI)
    # fast path: between ticks and samples only eta is read, and the law runs on floats
    fast = isinstance(plant, MujocoPlant) and isinstance(layer, BacksteppingTorque)
    measure_every_step = torque_plant and not fast  # the wheel PI reads wheel speeds each step

    q0 = np.asarray(scenario.initial.q, dtype=float)
    eta0 = None if scenario.initial.eta is None else np.asarray(scenario.initial.eta, float)
    plant.reset(q0, eta0)
    law.reset()
    if layer is not None:
        layer.reset()

    bodies: list[str] = []
    if torque_plant:
        bodies = list(plant.body_poses()[0])
    log = _Log(n_steps // k_log + 1, len(bodies))
    a = log.a
    bar = _Progress(scenario.duration, progress and scenario.duration > 5.0)

    tau = 0.0
    s = 1.0
    eta_d = np.zeros(2)
    cmd: Any = None
    out: Any = None
    sat_steps = torque_steps = 0
    rate_misses = 0
    raw_prev: np.ndarray | None = None
    dtau_prev = 1.0
    ctrl_dt = k_ctrl * dt
    reason: str | None = None
    break_after_log = False
    tl = tr = math.nan
    k = 0
    try:
        for k in range(n_steps + 1):
            t = k * dt
            tick = k % k_ctrl == 0
            logged = k % k_log == 0
            if tick or logged or measure_every_step:
                m = plant.measure()  # no side effects: skipping it elsewhere changes nothing
                eta_now = m.eta.tolist()
            elif fast:
                eta_now = plant.body_velocity()  # the same floats as measure().eta
            if tick:
                if parts.terrain is not None:
                    plant.set_friction(parts.terrain.mu(t, plant.wheel_contact_xy()))
                ref = parts.reference.sample(tau)
                cmd = law.compute(m.q, ref)
                raw = np.array([cmd.omega, cmd.v_x])
                if not np.all(np.isfinite(raw)):
                    raise SimulationError(f"the kinematic law gave {raw} at t = {t:.3f} s")
                s = scale_factor(cmd.omega, cmd.v_x, parts.limits) if parts.limits else 1.0
                if parts.rates is not None:
                    # the law's rate in tau, by a backward difference over the last tick
                    du = None if raw_prev is None else (raw - raw_prev) / dtau_prev
                    s, met = rate_limited_factor(
                        s,
                        cmd.omega,
                        cmd.v_x,
                        (eta_d[0], eta_d[1]),
                        parts.rates,
                        ctrl_dt,
                        None if du is None else (float(du[0]), float(du[1])),
                    )
                    rate_misses += not met
                    raw_prev, dtau_prev = raw, s * ctrl_dt
                eta_d = s * raw
                law.advance(s * scenario.rates.control_dt)
                err_pos = math.hypot(m.q[1] - ref.q[1], m.q[2] - ref.q[2])
                reason = _check_state(m, err_pos)
                if reason:  # log this last sample, then stop
                    break_after_log = logged = True
                elif not torque_plant:
                    plant.set_velocity(float(eta_d[0]), float(eta_d[1]))
            if break_after_log:
                pass
            elif fast:
                if tick:  # the held command and cross term as floats, checked once per tick
                    cross = getattr(cmd, "cross", None)
                    cross_f = [0.0, 0.0] if cross is None else np.asarray(cross, float).tolist()
                    if len(cross_f) != 2 or not all(map(math.isfinite, cross_f)):
                        raise ControllerError(f"cross must be 2 finite numbers, got {cross_f}")
                    held = (*eta_d.tolist(), dt, *cross_f)
                tl, tr, sat = layer.torques_unchecked(*eta_now, *held)
                plant.set_torques(tl, tr)
                sat_steps += sat
                torque_steps += 1
            elif torque_plant:
                if wheel_pi:
                    out = layer.torques(m.eta, eta_d, dt, m.wheel_speed)
                else:
                    out = layer.torques(m.eta, eta_d, dt, getattr(cmd, "cross", None))
                plant.set_torques(out.tau_L, out.tau_R)
                tl, tr = out.tau_L, out.tau_R
                sat_steps += int(out.saturated)
                torque_steps += 1
            if logged:
                i = log.k
                a["t"][i] = t
                a["tau"][i] = tau
                a["s"][i] = s
                a["q"][i] = m.q
                a["q_r"][i] = ref.q
                a["err"][i] = (wrap_angle(m.q[0] - ref.q[0]), m.q[1] - ref.q[1], m.q[2] - ref.q[2])
                a["eta"][i] = m.eta
                a["eta_cmd"][i] = eta_d
                a["p_ix"][i] = m.p_ix
                a["wheel_speed"][i] = m.wheel_speed
                a["wheel_slip"][i] = m.slip
                a["wheel_vy"][i] = m.v_yi
                a["wheel_normal"][i] = m.normal_force
                a["mu"][i] = m.mu
                a["wheel_xy"][i] = (
                    plant.wheel_contact_xy() if torque_plant else wheel_points(m.q, geo)
                )
                _log_law(a, i, cmd)
                if torque_plant:
                    a["torque"][i] = (tl, tr)
                    # fraction of the physics steps since the last sample that saturated
                    a["saturated"][i] = sat_steps / torque_steps if torque_steps else np.nan
                    sat_steps = torque_steps = 0
                    _, pos, quat = plant.body_poses()
                    a["body_pos"][i] = pos
                    a["body_quat"][i] = quat
                log.k += 1
                if on_sample is not None:
                    on_sample(i)
                bar.update(t)
            if break_after_log or k == n_steps:
                break
            plant.step()
            tau += s * dt
    except SimulationError as exc:
        reason = str(exc)
    except (ControllerError, InputError) as exc:
        reason = f"stopped at t = {k * dt:.3f} s: {exc}"
    finally:
        bar.close()

    wall = time.perf_counter() - wall0
    meta = run_meta(scenario, parts, dt, bodies)
    rl = RunLog(log.trimmed(), meta)
    metrics = summarize(scenario, parts, rl, dt, k, wall, reason)
    metrics["rate_limit_misses"] = rate_misses if parts.rates is not None else None
    return RunResult(scenario, rl, metrics, diverged=reason is not None, reason=reason)


def _log_law(a: dict[str, np.ndarray], i: int, cmd: Any) -> None:
    """Log the kinematic law's outputs and diagnostics (held since the last control tick)."""
    a["Omega"][i] = getattr(cmd, "Omega", np.nan)
    for name in ("q_tilde", "z", "xi", "phi", "z_s"):
        v = getattr(cmd, name, None)
        if v is not None:
            a[name][i] = v


def _identity(scenario: Scenario, parts: _Parts, dt: float) -> dict[str, Any]:
    """What ran: shared by the log's metadata and metrics.json."""
    return {
        "scenario": scenario.name,
        "plant": scenario.plant.kind,
        "controller": scenario.controller.kind,
        "torque_layer": scenario.torque_layer.kind if parts.layer is not None else None,
        "scaling": scenario.limits.scaling,
        "seed": scenario.seed,
        "physics_dt_s": dt,
        "control_dt_s": scenario.rates.control_dt,
    }


def run_meta(scenario: Scenario, parts: _Parts, dt: float, bodies: list[str]) -> dict[str, Any]:
    """Metadata stored with the log: what ran, the bounds, patches and the bodies' names."""
    g = parts.geometry
    return {
        **_identity(scenario, parts, dt),
        "log_dt_s": scenario.rates.log_dt,
        # the wheelbase in the body frame: rear axle x = -b, front axle x = +a (the paper's (15)
        # prints [-a, b]; the two agree for the MMS, a = b; see docs/derivation.md)
        "icr_low": -g.b,
        "icr_high": g.a,
        "a_max": parts.a_max,
        "rho": getattr(scenario.controller.params, "rho", None),
        "bodies": bodies,
        "scene": str(resolve_scene(scenario)),
        "patches": [
            {"x_min": p.x_min, "x_max": p.x_max, "y_min": p.y_min, "y_max": p.y_max, "mu": p.mu}
            for p in scenario.terrain
        ],
    }


def summarize(
    scenario: Scenario,
    parts: _Parts,
    log: RunLog,
    dt: float,
    steps: int,
    wall: float,
    reason: str | None,
) -> dict[str, Any]:
    """The ``metrics.json`` content of a run (DESIGN.md, "Outputs of one run")."""
    g = parts.geometry
    m: dict[str, Any] = {**_identity(scenario, parts, dt), "duration_s": steps * dt, "steps": steps}
    # also for an empty log (a run stopped at its first tick): every contract key, null values
    m.update(
        compute_metrics(
            log,
            steady_from_s=scenario.steady_from_s,
            icr_bounds=(-g.b, g.a),
            vx_omega_limit=parts.a_max if scenario.limits.scaling else None,
        )
    )
    m["diverged"] = reason is not None
    m["reason"] = reason
    m["wall_s"] = wall
    m["real_time_factor"] = (steps * dt) / wall if wall > 0 else None
    return m


__all__ = ["DIVERGENCE", "RunResult", "SsmrError", "build", "run"]
