"""The calibration folder: ``calibration.json``, ``diff_drive.yaml``, ``figures/*.png``; and
``read_multipliers``, which reads the multipliers back from either file (what a wheel-speed
layer or a scenario takes them from).

``calibration.json`` (every key: docs/calibration.md): ``robot``, ``scene``, ``geometry`` (the
nominal values from the model, each ``{value, unit}``), ``conditions`` (the manoeuvre set as it
ran, the base scenario, the fit's method), ``diff_drive`` (the flat parameter set of the yaml),
``fits`` (``pooled`` and ``per_mu``: the ICR and differential-drive parameters, each
``{value, unit, se, ci95}``, their residuals), ``manoeuvres`` (one row per run: the command,
the steady means, each point's own ICR and multiplier), ``heldout``, ``notes``,
``provenance``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..model import WHEEL_JOINT
from ..multipliers import MULTIPLIERS, read_multipliers
from ..plot_base import legend_beside, new_figure
from . import icr
from .run import OMEGA_MIN, Calibration, side_speeds

__all__ = ["FILES", "read_multipliers", "write_calibration"]

#: What ``write_calibration`` writes, relative to the folder.
FILES = ("calibration.json", "diff_drive.yaml", "figures/fit.png", "figures/multiplier.png",
         "figures/heldout.png")  # fmt: skip


def _num(x: float, unit: str) -> dict[str, Any]:
    return {"value": float(x), "unit": unit}


def _safe(x: Any) -> Any:
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_safe(v) for v in x]
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _fit_table(fits: dict[str, icr.Fit], separation: float) -> dict[str, Any]:
    f_icr, f_dd = fits["icr"], fits["diff_drive"]
    expansion = (f_icr["y_ICRl"] - f_icr["y_ICRr"]) / separation
    return {
        "n_points": f_icr.n,
        "icr": f_icr.table(),
        "icr_residual_rms": {
            "v_x": _num(f_icr.rms["v_x"], "m/s"),
            "v_y": _num(f_icr.rms["v_y"], "m/s"),
            "omega": _num(f_icr.rms["omega"], "rad/s"),
        },
        "expansion_factor": _num(expansion, "-"),
        "diff_drive": f_dd.table(),
        "diff_drive_residual_rms": {
            "v_x": _num(f_dd.rms["v_x"], "m/s"),
            "omega": _num(f_dd.rms["omega"], "rad/s"),
        },
    }


def _manoeuvre_rows(cal: Calibration) -> list[dict[str, Any]]:
    pts = cal.points
    cols = ("V_l", "V_r", "omega", "v_x", "v_y")
    arrays = [np.array([0.0 if p.diverged else getattr(p, k) for p in pts]) for k in cols]
    loc = icr.local_icr(icr.Samples(*arrays), cal.separation, OMEGA_MIN)
    rows = []
    for i, p in enumerate(pts):
        m = p.manoeuvre
        om = p.omega
        radius = abs(p.v_x / om) if not p.diverged and abs(om) >= OMEGA_MIN else None
        rows.append(
            {
                "run_id": p.run_id,
                "kind": m.kind,
                "label": m.label,
                "mu": p.mu,
                "omega_cmd_rad_s": m.omega,
                "v_x_cmd_m_s": m.v_x,
                "radius_cmd_m": m.radius if math.isfinite(m.radius) else None,
                "V_l_m_s": p.V_l,
                "V_r_m_s": p.V_r,
                "omega_rad_s": p.omega,
                "v_x_m_s": p.v_x,
                "v_y_m_s": p.v_y,
                "omega_std_rad_s": p.omega_std,
                "v_x_std_m_s": p.v_x_std,
                "radius_m": radius,
                **{
                    f"{k}{'_m' if k.startswith(('y_', 'x_')) else ''}": (
                        None if p.diverged else float(v[i])
                    )
                    for k, v in loc.items()
                },
                "diverged": p.diverged,
                "reason": p.reason,
            }
        )
    return rows


def _variation(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The turning manoeuvres' own multipliers and ICR, by friction, radius and speed (the two
    directions averaged)."""
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        m = r["wheel_separation_multiplier"]
        if r["kind"] == "straight" or r["diverged"] or m is None or not math.isfinite(m):
            continue
        key = (r["mu"], r["kind"], r["radius_cmd_m"], abs(r["v_x_cmd_m_s"]),
               abs(r["omega_cmd_rad_s"]))  # fmt: skip
        groups.setdefault(key, []).append(r)
    table = []
    for (mu, kind, radius, speed, rate), rs in groups.items():
        table.append(
            {
                "mu": mu,
                "kind": kind,
                "radius_cmd_m": radius,
                "v_x_cmd_m_s": speed,
                "omega_cmd_rad_s": rate,
                "wheel_separation_multiplier": float(
                    np.mean([r["wheel_separation_multiplier"] for r in rs])
                ),
                "y_ICRl_m": float(np.mean([r["y_ICRl_m"] for r in rs])),
                "y_ICRr_m": float(np.mean([r["y_ICRr_m"] for r in rs])),
                "x_ICRv_m": float(np.mean([r["x_ICRv_m"] for r in rs])),
            }
        )
    ms = [t["wheel_separation_multiplier"] for t in table]
    return {
        "wheel_separation_multiplier_range": [min(ms), max(ms)] if ms else None,
        "by_condition": table,
    }


def diff_drive_params(cal: Calibration) -> dict[str, Any]:
    """The flat ``diff_drive_controller`` parameter set of the pooled fit (the yaml's)."""
    f = cal.pooled["diff_drive"]
    return {
        "wheel_separation": cal.separation,
        "wheel_radius": cal.geometry.r,
        "wheels_per_side": 2,
        **{k: f[k] for k in MULTIPLIERS},
        "left_wheel_names": [WHEEL_JOINT.format(w) for w in ("fl", "rl")],
        "right_wheel_names": [WHEEL_JOINT.format(w) for w in ("fr", "rr")],
    }


def calibration_json(cal: Calibration) -> dict[str, Any]:
    """The content of ``calibration.json``."""
    cfg = cal.config
    g = cal.geometry
    rows = _manoeuvre_rows(cal)
    return _safe(
        {
            "robot": cal.robot,
            "scene": str(cal.scene),
            "geometry": {
                "wheel_separation": _num(cal.separation, "m"),
                "wheel_radius": _num(g.r, "m"),
                "a": _num(g.a, "m"),
                "b": _num(g.b, "m"),
                "wheels_per_side": 2,
            },
            "conditions": {
                "mu": list(cfg.mu),
                "speeds_m_s": list(cal.speeds),
                "radii_m": list(cal.radii),
                "spin_rates_rad_s": list(cal.spin_rates),
                "duration_s": cfg.duration,
                "settle_s": cfg.settle,
                "base": cfg.base,
                "torque_layer": cal.base.torque_layer.kind,
                "law": "ssmr_mj.calibrate.held:HeldCommand",
                "runs": len(cal.points),
                "fitted": sum(not p.diverged for p in cal.points),
                "executor": cal.executor,
                "fit": (
                    "one point per manoeuvre (steady-state means); scipy least_squares on the "
                    "body-velocity residuals [v_x, v_y, ell*omega] (diff drive [v_x, ell*omega]),"
                    " ell = c; covariance s^2 (J^T J)^-1, 95 % intervals Student t"
                ),
                "ell_m": g.c,
            },
            "diff_drive": {**diff_drive_params(cal), "node": cfg.node},
            "fits": {
                "pooled": _fit_table(cal.pooled, cal.separation),
                "per_mu": [
                    {"mu": m, **_fit_table(f, cal.separation)} for m, f in cal.per_mu.items()
                ],
            },
            "manoeuvres": rows,
            "variation": _variation(rows),
            "heldout": cal.heldout,
            "notes": cal.notes,
            "provenance": cal.provenance,
        }
    )


def diff_drive_yaml(cal: Calibration) -> str:
    """``diff_drive.yaml``: the ROS 2 parameter file (``<node>: ros__parameters: ...``)."""
    p = diff_drive_params(cal)
    mus = ", ".join(f"{m:g}" for m in cal.config.mu)
    lines = [
        f"# ssmr-mj calibrate {cal.robot}: diff_drive_controller parameters of the MuJoCo model",
        f"# {cal.scene.name} ({cal.provenance.get('model_sha256', '?')[:12]}), fitted over mu "
        f"{mus} (pooled);",
        "# wheel_separation and wheel_radius are the model's nominal values; calibration.json",
        "# has the intervals, the residuals, the fits per friction and the held-out check.",
        f"{cal.config.node}:",
        "  ros__parameters:",
        f"    left_wheel_names: {json.dumps(p['left_wheel_names'])}",
        f"    right_wheel_names: {json.dumps(p['right_wheel_names'])}",
        f"    wheels_per_side: {p['wheels_per_side']}",
        f"    wheel_separation: {p['wheel_separation']:.6g}",
        f"    wheel_radius: {p['wheel_radius']:.6g}",
        *(f"    {k}: {p[k]:.6f}" for k in MULTIPLIERS),
    ]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------------


def _fit_figure(cal: Calibration, path: Path) -> None:
    data = cal.samples()
    w = cal.separation
    f_dd, f_icr = cal.pooled["diff_drive"], cal.pooled["icr"]
    fig = new_figure((10.5, 4.2), left=0.08, right=0.82, wspace=0.3)
    ax1, ax2 = fig.subplots(1, 2)
    for label, p, mk in (
        ("diff drive, multipliers 1", (1.0, 1.0, 1.0), "x"),
        ("diff drive, calibrated", tuple(f_dd.values), "o"),
    ):
        om, vx = icr.diff_drive_velocity(p, data.V_l, data.V_r, w)
        ax1.plot(data.omega, om, mk, ms=4, mfc="none", label=label)
        ax2.plot(data.v_x, vx, mk, ms=4, mfc="none", label=label)
    om, vx, _ = icr.icr_velocity(tuple(f_icr.values), data.V_l, data.V_r)
    ax1.plot(data.omega, om, "+", ms=6, label="ICR model")
    ax2.plot(data.v_x, vx, "+", ms=6, label="ICR model")
    for ax, what, unit in ((ax1, "omega", "rad/s"), (ax2, "v_x", "m/s")):
        lo, hi = ax.get_xlim()
        ax.plot([lo, hi], [lo, hi], "k-", lw=0.6, label="exact")
        ax.set_xlabel(f"measured {what} [{unit}] (ground truth)")
        ax.set_ylabel(f"from the wheel speeds [{unit}]")
        ax.grid(alpha=0.3)
    ax1.set_title("yaw rate, one point per manoeuvre", fontsize="medium")
    ax2.set_title("forward speed", fontsize="medium")
    legend_beside(ax2)
    fig.savefig(path)


def _multiplier_figure(cal: Calibration, path: Path) -> None:
    rows = [p for p in cal.points if not p.diverged and abs(p.omega) >= OMEGA_MIN]
    fig = new_figure((10.5, 4.2), left=0.08, right=0.82, wspace=0.3)
    ax1, ax2 = fig.subplots(1, 2)
    for m in cal.config.mu:
        pts = sorted((abs(p.v_x / p.omega), (p.V_r - p.V_l) / (cal.separation * p.omega))
                     for p in rows if p.mu == m)  # fmt: skip
        if pts:
            x, y = np.array(pts).T
            ax1.plot(x, y, "o", ms=4, label=f"mu = {m:g}")
    f = cal.pooled["diff_drive"]
    pooled = f["wheel_separation_multiplier"]
    k = 0.5 * (f["left_wheel_radius_multiplier"] + f["right_wheel_radius_multiplier"])
    # the fit's yaw rate is k (V_r - V_l) / (m W): its multiplier at k = 1 is m / k
    ax1.axhline(pooled / k, color="k", lw=0.8, ls="--", label=f"pooled fit m/k {pooled / k:.4f}")
    ax1.set_xlabel("measured turning radius |v_x / omega| [m] (0: spins)")
    ax1.set_ylabel("(V_r - V_l) / (W omega) [-]")
    ax1.set_title("each manoeuvre's own multiplier", fontsize="medium")
    ax1.grid(alpha=0.3)
    mus = list(cal.per_mu)
    vals = np.array([cal.per_mu[m]["diff_drive"]["wheel_separation_multiplier"] for m in mus])
    j = icr.DIFF_DRIVE_NAMES.index(("wheel_separation_multiplier", "-"))
    ci = np.array([cal.per_mu[m]["diff_drive"].ci95[j] for m in mus])
    # yerr as one (2, n) array: matplotlib 3.11 reads a list of arrays element by element,
    # which numpy >= 1.25 deprecates for one friction (arrays of one value)
    yerr = np.vstack([vals - ci[:, 0], ci[:, 1] - vals])
    ax2.errorbar(mus, vals, yerr=yerr, fmt="o", capsize=3, label="fit per mu (95 %)")
    ax2.axhline(pooled, color="k", lw=0.8, ls="--", label="pooled")
    ax2.set_xlabel("friction coefficient mu [-]")
    ax2.set_ylabel("wheel_separation_multiplier [-]")
    ax2.set_title("fitted multiplier over friction", fontsize="medium")
    ax2.grid(alpha=0.3)
    ax1.legend(loc="best", fontsize="small")
    legend_beside(ax2)
    fig.savefig(path)


def _heldout_figure(cal: Calibration, path: Path) -> None:
    log = cal.heldout_log
    assert log is not None
    t, q = log["t"], log["q"]
    vl, vr = side_speeds(log["wheel_speed"], cal.geometry.r)
    fig = new_figure((10.5, 4.2), left=0.07, right=0.82, wspace=0.3)
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot(q[:, 1], q[:, 2], "k-", lw=1.2, label="ground truth")
    for label, p in (
        ("multipliers 1", (1.0, 1.0, 1.0)),
        ("calibrated", tuple(cal.pooled["diff_drive"].values)),
    ):
        om, vx = icr.diff_drive_velocity(p, vl, vr, cal.separation)
        odo = icr.odometry(t, om, vx, np.zeros_like(vx), q[0])
        ax1.plot(odo[:, 1], odo[:, 2], "-", lw=1.0, label=f"odometry, {label}")
        ax2.plot(t, np.degrees(odo[:, 0] - q[:, 0]), "-", lw=1.0, label=label)
    ax1.set_aspect("equal", adjustable="datalim")
    ax1.set_xlabel("X [m]")
    ax1.set_ylabel("Y [m]")
    ax1.set_title(f"held-out run: {cal.heldout['scenario']}", fontsize="medium")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("heading error of the odometry [deg]")
    ax2.grid(alpha=0.3)
    legend_beside(ax2)
    fig.savefig(path)


def write_calibration(cal: Calibration, out: Path, *, figures: bool = True) -> list[str]:
    """Write the calibration folder ``out`` (created).

    Returns:
        The problems met while writing the figures (one line each; empty when all were).

    Raises:
        OSError: the folder, calibration.json or diff_drive.yaml cannot be written.
    """
    out.mkdir(parents=True, exist_ok=True)
    problems: list[str] = []
    (out / "diff_drive.yaml").write_text(diff_drive_yaml(cal))
    if figures:
        (out / "figures").mkdir(exist_ok=True)
        builders = [("fit", _fit_figure), ("multiplier", _multiplier_figure)]
        if cal.heldout_log is not None:
            builders.append(("heldout", _heldout_figure))
        for name, build in builders:
            try:
                build(cal, out / "figures" / f"{name}.png")
            except Exception as exc:  # a figure must not lose the numbers
                problems.append(f"figures/{name}.png: {type(exc).__name__}: {exc}")
    data = calibration_json(cal)
    data["output_problems"] = problems
    (out / "calibration.json").write_text(json.dumps(data, indent=2) + "\n")
    return problems
