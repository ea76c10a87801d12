"""The model's stability boundary: where the ICR leaves the wheelbase on the MuJoCo plant.

Run: ``python studies/stability_boundary.py [--quick] [--out DIR] [--scene FILE]``.

The paper's Proposition 1 ((13)-(15)) says the x-coordinate of the ICR, p_Ix = -v_y / omega
(body frame), stays in [-a, b] while |v_x omega| is below a friction bound; corrected
(DESIGN.md, slip 4) that bound is sum(mu_i N_i) / m = mu g for uniform mu. MuJoCo's contact
friction is not the paper's ideal Coulomb law, so this script measures the boundary on the model:

1. For each uniform mu in ``mus`` the robot drives steady left circles of fixed radius
   ``radius`` = v_x / omega at rising levels L = |v_x omega| [m/s^2] (continuation: each level
   starts from the previous one's steady state). A local PI on the measured body velocities
   (omega, v_x) produces (tau_L, tau_R) inside the actuator limit; this is a measuring device
   only, not the project's torque layer.
2. Each level is held ``hold_s`` seconds; the last ``steady_frac`` of it is the steady window.
   Per level it records the steady p_Ix range, whether it left [-a, b] (a, b read from the
   compiled model), achieved |v_x omega| (mean over the window), max |v_y|, the fraction of
   physics steps (whole level) in which each wheel carries N_i > ``load_threshold`` N, and the
   fraction of steps in which the PI hit the torque limit.
3. Where a level leaves [-a, b], the boundary is bisected between the last level inside and the
   first outside (each probe a fresh run from rest); otherwise it is reported as not reached
   below the highest |v_x omega| the motors achieved.
4. A turn on the spot (v_x = 0, omega = ``spot_omega``) per mu.

Writes ``stability_boundary.md`` (markdown tables) and ``stability_boundary.json`` (all numbers)
to ``--out`` (default ``runs/stability_boundary``) and prints the tables.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

try:  # run as a script from a source checkout without installing the package
    import ssmr_mj  # noqa: F401
except ModuleNotFoundError:  # pragma: no cover
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ssmr_mj.errors import InputError, SsmrError
from ssmr_mj.plant import MujocoPlant
from ssmr_mj.plant_base import Geometry


@dataclass(frozen=True)
class PIGains:
    """Gains of the local velocity PI on side torques (each side's two wheels together).

    tau_L + tau_R = kp_v e_v + ki_v int e_v, tau_R - tau_L = kp_w e_w + ki_w int e_w, with
    e_v = v_xd - v_x [m/s] and e_w = omega_d - omega [rad/s] (body frame).

    Attributes:
        kp_v: [N m / (m/s)].
        ki_v: [N m / m].
        kp_w: [N m / (rad/s)].
        ki_w: [N m / rad].
    """

    kp_v: float = 60.0
    ki_v: float = 200.0
    kp_w: float = 16.0
    ki_w: float = 80.0


@dataclass(frozen=True)
class BoundaryParams:
    """What the experiment sweeps and how long it holds each level.

    Attributes:
        mus: uniform friction coefficients to test [-].
        radius: circle radius v_x / omega [m] (left turn, forward).
        levels: commanded |v_x omega| levels, rising [m/s^2].
        hold_s: time each level is held [s].
        steady_frac: trailing fraction of a level used as the steady window [-].
        reach_tol: a level counts as reached if achieved >= (1 - reach_tol) * commanded [-].
        bisect_iters: bisection steps where the boundary is crossed.
        spot_omega: yaw rate of the turn on the spot [rad/s].
        load_threshold: a wheel is load-bearing while N_i > load_threshold [N].
        gains: the PI gains.
    """

    mus: tuple[float, ...] = (0.4, 0.7, 1.0)
    radius: float = 0.25
    levels: tuple[float, ...] = (0.1, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0)
    hold_s: float = 6.0
    steady_frac: float = 0.5
    reach_tol: float = 0.05
    bisect_iters: int = 4
    spot_omega: float = 2.0
    load_threshold: float = 1.0
    gains: PIGains = field(default_factory=PIGains)

    def __post_init__(self) -> None:
        for name in ("radius", "hold_s", "spot_omega", "load_threshold"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"BoundaryParams.{name}: must be finite and > 0, got {v}")
        if not self.mus or any(not (math.isfinite(m) and m > 0) for m in self.mus):
            raise InputError(f"BoundaryParams.mus: must be finite and > 0, got {self.mus}")
        lv = self.levels
        if not lv or any(not (math.isfinite(x) and x > 0) for x in lv):
            raise InputError(f"BoundaryParams.levels: must be finite and > 0, got {lv}")
        if any(b <= a for a, b in itertools.pairwise(lv)):
            raise InputError(f"BoundaryParams.levels: must be strictly increasing, got {lv}")
        if not 0 < self.steady_frac <= 1:
            raise InputError(
                f"BoundaryParams.steady_frac: must be in (0, 1], got {self.steady_frac}"
            )

    @classmethod
    def quick(cls) -> BoundaryParams:
        """A short version for a smoke run (~1/4 of the work)."""
        return cls(levels=(0.25, 0.5, 1.0, 1.5), hold_s=3.0, bisect_iters=2)


class VelocityPI:
    """PI on measured (omega, v_x) -> side torques (tau_L, tau_R), limited with anti-windup.

    ``side_max`` is the side limit (2 wheels x the motor's tau_max, as ``MujocoPlant.set_torques``).

    The limit is explicit: the returned flag says when the raw command exceeded it (the integrators
    then hold), and the caller counts it.
    """

    def __init__(self, gains: PIGains, side_max: float, dt: float) -> None:
        self.g, self.side_max, self.dt = gains, float(side_max), float(dt)
        self.int_v = 0.0  # integral of e_v [m]
        self.int_w = 0.0  # integral of e_w [rad]

    def __call__(
        self, omega_d: float, v_xd: float, omega: float, v_x: float
    ) -> tuple[float, float, bool]:
        """Side torques (tau_L, tau_R) [N m] and whether they were limited."""
        e_v, e_w = v_xd - v_x, omega_d - omega
        g = self.g
        s = g.kp_v * e_v + g.ki_v * self.int_v
        d = g.kp_w * e_w + g.ki_w * self.int_w
        tau_l, tau_r = 0.5 * (s - d), 0.5 * (s + d)
        sat = max(abs(tau_l), abs(tau_r)) > self.side_max
        if not sat:
            self.int_v += e_v * self.dt
            self.int_w += e_w * self.dt
        lim = self.side_max
        return min(max(tau_l, -lim), lim), min(max(tau_r, -lim), lim), sat


@dataclass(frozen=True)
class LevelResult:
    """One held level (or the turn on the spot). Frames: body; units in brackets.

    Attributes:
        mu: uniform friction [-].
        omega_cmd, vx_cmd: commanded yaw rate [rad/s] and forward speed [m/s].
        level_cmd: commanded |v_x omega| [m/s^2].
        level_achieved: mean measured |v_x omega| over the steady window [m/s^2].
        omega_mean, vx_mean: steady means [rad/s], [m/s].
        p_ix_min, p_ix_max: steady range of p_Ix = -v_y / omega [m].
        left: whether the steady p_Ix left [-a, b].
        vy_max_abs: max |v_y| over the steady window [m/s].
        load_fraction: per wheel (paper order), fraction of steps with N_i > threshold [-].
        saturation_fraction: fraction of steps with the PI at the torque limit [-].
        reached: level_achieved >= (1 - reach_tol) level_cmd (always True on the spot).
    """

    mu: float
    omega_cmd: float
    vx_cmd: float
    level_cmd: float
    level_achieved: float
    omega_mean: float
    vx_mean: float
    p_ix_min: float
    p_ix_max: float
    left: bool
    vy_max_abs: float
    load_fraction: tuple[float, float, float, float]
    saturation_fraction: float
    reached: bool


def hold_level(
    plant: MujocoPlant,
    pi: VelocityPI,
    mu: float,
    omega_d: float,
    v_xd: float,
    params: BoundaryParams,
) -> LevelResult:
    """Hold the command (omega_d [rad/s], v_xd [m/s]) for ``params.hold_s`` and measure it."""
    geo: Geometry = plant.geometry
    n = max(1, round(params.hold_s / plant.dt))
    n_steady = max(1, round(params.steady_frac * n))
    omega = np.empty(n_steady)
    v_x = np.empty(n_steady)
    v_y = np.empty(n_steady)
    loaded = np.zeros(4)
    n_sat = 0
    m = plant.measure()
    for k in range(n):
        tau_l, tau_r, sat = pi(omega_d, v_xd, float(m.eta[0]), float(m.eta[1]))
        n_sat += sat
        plant.set_torques(tau_l, tau_r)
        plant.step()
        m = plant.measure()
        loaded += m.normal_force > params.load_threshold
        j = k - (n - n_steady)
        if j >= 0:
            omega[j], v_x[j], v_y[j] = m.eta
    if not np.all(np.isfinite(omega)):
        raise SsmrError(f"stability boundary: non-finite state at mu={mu}, level {v_xd * omega_d}")
    with np.errstate(divide="ignore", invalid="ignore"):
        p_ix = np.where(np.abs(omega) > 1e-3, -v_y / omega, np.nan)
    spot = v_xd == 0.0
    if np.all(np.isnan(p_ix)):
        p_lo = p_hi = float("nan")
    else:
        p_lo, p_hi = float(np.nanmin(p_ix)), float(np.nanmax(p_ix))
    level_cmd = abs(v_xd * omega_d)
    achieved = float(np.mean(np.abs(v_x * omega)))
    return LevelResult(
        mu=mu,
        omega_cmd=omega_d,
        vx_cmd=v_xd,
        level_cmd=level_cmd,
        level_achieved=achieved,
        omega_mean=float(np.mean(omega)),
        vx_mean=float(np.mean(v_x)),
        p_ix_min=p_lo,
        p_ix_max=p_hi,
        left=bool(p_lo < -geo.a or p_hi > geo.b),
        vy_max_abs=float(np.max(np.abs(v_y))),
        load_fraction=tuple(float(x) for x in loaded / n),  # type: ignore[arg-type]
        saturation_fraction=n_sat / n,
        reached=spot or achieved >= (1.0 - params.reach_tol) * level_cmd,
    )


def circle_command(level: float, radius: float) -> tuple[float, float]:
    """(omega [rad/s], v_x [m/s]) of a left circle of radius [m] with v_x omega = level [m/s^2]."""
    return math.sqrt(level / radius), math.sqrt(level * radius)


def fresh(plant: MujocoPlant, mu: float, params: BoundaryParams) -> VelocityPI:
    """Robot at rest at the origin with uniform mu; a new PI."""
    plant.reset(np.zeros(3))
    plant.set_friction(np.full(4, mu))
    return VelocityPI(params.gains, 2.0 * plant.geometry.tau_max, plant.dt)


def sweep(plant: MujocoPlant, mu: float, params: BoundaryParams) -> list[LevelResult]:
    """Rising levels at one mu until a level is not reached (the motors' limit) or all are done."""
    pi = fresh(plant, mu, params)
    out = []
    for level in params.levels:
        w, v = circle_command(level, params.radius)
        r = hold_level(plant, pi, mu, w, v, params)
        out.append(r)
        if not r.reached:
            break
    return out


def find_boundary(
    plant: MujocoPlant, mu: float, results: list[LevelResult], params: BoundaryParams
) -> dict[str, Any]:
    """The |v_x omega| where p_Ix leaves [-a, b]: bisected if a swept level left, else a bound."""
    reached = [r for r in results if r.reached]
    first_out = next((r for r in reached if r.left), None)
    max_ach = max((r.level_achieved for r in results), default=float("nan"))
    if first_out is None:
        return {
            "crossed": False,
            "boundary": None,
            "lower_bound": max_ach,
            "note": f"p_Ix stayed in [-a, b] up to the highest achieved v_x omega "
            f"= {max_ach:.3f} m/s^2 (motor limit)",
        }
    inside = [r for r in reached if r.level_cmd < first_out.level_cmd and not r.left]
    lo = inside[-1].level_cmd if inside else 0.0
    hi = first_out.level_cmd
    for _ in range(params.bisect_iters):
        mid = 0.5 * (lo + hi)
        pi = fresh(plant, mu, params)
        w, v = circle_command(mid, params.radius)
        r = hold_level(plant, pi, mu, w, v, params)
        if r.left:
            hi = mid
        else:
            lo = mid
    return {
        "crossed": True,
        "boundary": 0.5 * (lo + hi),
        "bracket": [lo, hi],
        "note": "bisection, each probe from rest",
    }


def run(plant: MujocoPlant, params: BoundaryParams) -> dict[str, Any]:
    """The whole experiment; returns the JSON-able result."""
    geo = plant.geometry
    per_mu = []
    for mu in params.mus:
        levels = sweep(plant, mu, params)
        boundary = find_boundary(plant, mu, levels, params)
        pi = fresh(plant, mu, params)
        spot = hold_level(plant, pi, mu, params.spot_omega, 0.0, params)
        # the corrected bound (13)-(14): sum(mu_i N_i) / m with the static loads N_i
        bound = float(np.sum(mu * geo.static_loads) / geo.m)
        per_mu.append(
            {
                "mu": mu,
                "friction_bound_mu_g": bound,
                "levels": [asdict(r) for r in levels],
                "boundary": boundary,
                "spot": asdict(spot),
            }
        )
    return {
        "a": geo.a,
        "b": geo.b,
        "g": geo.g,
        "dt": plant.dt,
        "params": asdict(params),
        "results": per_mu,
    }


def _f(x: float | None, nd: int = 3) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def markdown(res: dict[str, Any]) -> str:
    """The tables of one experiment."""
    p = res["params"]
    lines = [
        f"Circles of radius {p['radius']} m (left, forward), uniform mu, each level held "
        f"{p['hold_s']} s (steady window: last {p['steady_frac']:.0%}), physics dt {res['dt']} s; "
        f"bounds [-a, b] = [{-res['a']:.4f}, {res['b']:.4f}] m; load-bearing: N_i > "
        f"{p['load_threshold']} N.",
        "",
        "| mu | cmd vx*w [m/s^2] | achieved [m/s^2] | p_Ix min [m] | p_Ix max [m] | left [-a,b] "
        "| max abs v_y [m/s] | N_i > thr (fl, rl, rr, fr) | torque limited |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]

    def row(r: dict[str, Any], cmd: str) -> str:
        lf = ", ".join(f"{x:.3f}" for x in r["load_fraction"])
        return (
            f"| {r['mu']} | {cmd} | {_f(r['level_achieved'])} | {_f(r['p_ix_min'], 4)} "
            f"| {_f(r['p_ix_max'], 4)} | {'yes' if r['left'] else 'no'} | {_f(r['vy_max_abs'])} "
            f"| {lf} | {r['saturation_fraction']:.0%} |"
        )

    for pm in res["results"]:
        for r in pm["levels"]:
            lines.append(
                row(r, f"{r['level_cmd']:.3f}" + ("" if r["reached"] else " (not reached)"))
            )
        s = pm["spot"]
        lines.append(row(s, f"spot, w = {s['omega_cmd']} rad/s"))
    lines += [
        "",
        "| mu | measured boundary vx*w [m/s^2] | corrected bound mu g [m/s^2] | how |",
        "| --- | --- | --- | --- |",
    ]
    for pm in res["results"]:
        b = pm["boundary"]
        meas = _f(b["boundary"]) if b["crossed"] else f"> {_f(b['lower_bound'])} (not reached)"
        note = b["note"].replace("|", "\\|")  # a pipe would split the markdown cell
        lines.append(f"| {pm['mu']} | {meas} | {pm['friction_bound_mu_g']:.3f} | {note} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer, shorter levels")
    ap.add_argument("--out", type=Path, default=Path("runs/stability_boundary"))
    ap.add_argument("--scene", type=Path, default=None, help="scene MJCF (default: scene.xml)")
    ap.add_argument("--radius", type=float, default=None, help="circle radius [m]")
    args = ap.parse_args(argv)
    try:
        params = BoundaryParams.quick() if args.quick else BoundaryParams()
        if args.radius is not None:
            params = replace(params, radius=args.radius)
        plant = MujocoPlant(args.scene)
        res = run(plant, params)
    except SsmrError as e:
        print(f"stability_boundary: {e}", file=sys.stderr)
        return 2 if isinstance(e, InputError) else 1
    md = markdown(res)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "stability_boundary.md").write_text(md, encoding="utf-8")
    (args.out / "stability_boundary.json").write_text(json.dumps(res, indent=1), encoding="utf-8")
    print(md)
    print(f"wrote {args.out / 'stability_boundary.md'} and stability_boundary.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
