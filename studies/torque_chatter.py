"""The torque layer's limit cycle at low yaw rates (issue 19): which loop closes it, measured.

Run: ``python studies/torque_chatter.py [--out DIR] [--update-docs]`` (about 13 min on 2 busy
cores). Every experiment drives the backstepping layer (``controllers.backstepping``) with its
Coulomb compensation at the measured (omega, v_x) (``coulomb_at_reference = False``, the layer
before issue 19) and at the filtered command (``True``, the default now), each set explicitly,
the scenarios' gains
(k = 40 1/s, 150 rad/s), and reports the chatter figure ``ssmr_mj.metrics.torque_chatter`` (worst
1 s window of the mean |d tau| per 10 ms sample, the larger side) and the frequency of the
torque difference tau_R - tau_L in that window.

1. **The plant's resistive moment near omega = 0** (``moment``): the layer holds (omega_d, v_xd) =
   (w, 0.3 m/s) for 3 s on the MuJoCo plant at uniform mu 1 and 0.4; the mean of
   (c/r)(tau_R - tau_L) over the last second is the moment the plant resists with at that omega
   (steady, so I omega-dot = 0), against the layer's nominal mu a m g tanh(omega a / v_eps). Their
   slopes at omega = 0 decide the sign of the loop's damping there.
2. **The torque layer alone** (``alone``): a small sinusoidal yaw command omega_d = 0.1 sin(2 pi
   0.3 t) rad/s at v_xd = 0.3 m/s for 20 s (no kinematic law), at mu 1, 0.7 and 0.4, on the MuJoCo
   plant and on the layer's ideal plant (the Coulomb model (11) it compensates: its own nominal).
3. **The kinematic law frozen** (``frozen``): the commands (omega_d, v_xd) that the closed loops
   of ``varying-mu`` computed (with either layer), replayed open loop through either layer on the
   plant under the same friction steps, for 30 s: does the layer oscillate on a calm command?
4. **The contact model's parameters** (``contact``): experiment 2 at mu 1 with MuJoCo's
   ``impratio`` (the ratio of frictional to normal constraint impedance) at 1 (the MJCF's), 3 and
   10, and the slope of experiment 1 for each.
5. **The closed loops** (``closed``): ``figure-eight``, ``varying-mu``, ``friction-patch``,
   ``split-mu`` with both settings, and ``figure-eight-wheel-pi-uncalibrated`` (the wheel-speed
   PI as it was then): the chatter figure, where it is, err_pos_rms_steady, saturation, the p_Ix
   range, omega_track_rms.
6. **What is left: the law's reversals** (``maneuvers``; alone with ``--part maneuvers``, about
   4 min): every distinct window of ``figure-eight`` (the defaults) above 0.03 N m with the
   reversals of the yaw rate and of v_x in it, the yaw-rate reversal pairs of the same scenario on
   the ideal plant, the closed loop with the command rate limits (``[limits] accel_max``,
   ``alpha_max``) changed, on MuJoCo and on the ideal plant (what the reproduction would see:
   position and heading errors), and the other scenarios of the targets at the defaults and at
   the tightest limits.

Outputs in ``--out`` (default ``runs/torque_chatter``): ``torque_chatter.json`` (every number),
``maneuvers.json`` and ``maneuvers.md`` (experiment 6),
``torque_chatter.md`` (the tables), ``torque_chatter.png`` (the moment curves, the layer alone,
and varying-mu's torques before and after). ``--update-docs`` copies the figure to
``docs/torque_chatter.png`` (the tables in ``docs/torque_layer.md`` are written from the .md).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ssmr_mj.controllers.backstepping import BacksteppingParams, BacksteppingTorque  # noqa: E402
from ssmr_mj.metrics import chatter_windows, torque_chatter  # noqa: E402
from ssmr_mj.model import load_model  # noqa: E402
from ssmr_mj.plant.single import MujocoPlant  # noqa: E402
from ssmr_mj.runner import run_batch  # noqa: E402
from ssmr_mj.scenario import Scenario, load_scenario, with_overrides  # noqa: E402

#: The scenarios' gains of the layer (scenarios/*.toml).
GAINS = {"k_omega": 40.0, "k_v": 40.0, "filter_bandwidth": 150.0}
MODES = {"measured": False, "reference": True}
LOG_DT = 0.01  # [s] the figure's sample


def params(at_reference: bool, **kw: Any) -> BacksteppingParams:
    """The scenarios' layer with the Coulomb compensation at the command or the measurement."""
    return dataclasses.replace(
        BacksteppingParams(), **GAINS, coulomb_at_reference=at_reference, **kw
    )


def frequency(t: np.ndarray, tau: np.ndarray, t0: float) -> float | None:
    """Dominant frequency [Hz] of tau_R - tau_L in [t0 - 0.5, t0 + 2.5] s, its 1 s moving mean
    removed: the peak of the spectrum in 0.5 .. 10 Hz (None when the window is too short)."""
    sel = (t >= t0 - 0.5) & (t < t0 + 2.5)
    d = tau[sel, 1] - tau[sel, 0]
    if len(d) < 128:
        return None
    k = round(1.0 / LOG_DT)
    d = d - np.convolve(d, np.ones(k) / k, mode="same")
    n = 4096
    spec = np.abs(np.fft.rfft(d * np.hanning(len(d)), n))
    f = np.fft.rfftfreq(n, LOG_DT)
    band = (f >= 0.5) & (f <= 10.0)
    return float(f[band][np.argmax(spec[band])])


def figure(t: np.ndarray, tau: np.ndarray) -> dict[str, Any]:
    """The chatter figure, where, and the frequency there."""
    ch = torque_chatter(t, tau)
    assert ch is not None
    return {"tau_chatter": ch[0], "at_s": ch[1], "freq_hz": frequency(t, tau, ch[1])}


def drive(
    plant: Any,
    layer: BacksteppingTorque,
    command: Any,
    duration: float,
    mu: Any = None,
) -> dict[str, np.ndarray]:
    """Close the layer alone on a MuJoCo plant: command(t) -> (omega_d, v_xd), mu(t) (4,) or None;
    the log every 10 ms: t, torque (tau_L, tau_R), omega, omega_d."""
    dt = plant.dt
    every = round(LOG_DT / dt)
    rows = []
    for k in range(round(duration / dt)):
        t = k * dt
        if mu is not None and k % every == 0:
            plant.set_friction(mu(t))
        od, vd = command(t)
        w, v, vy = plant.body_velocity()
        tl, tr, _ = layer.torques_unchecked(w, v, vy, od, vd, dt)
        plant.set_torques(tl, tr)
        plant.step()
        if k % every == 0:
            rows.append((t, tl, tr, w, od))
    a = np.array(rows)
    return {"t": a[:, 0], "torque": a[:, 1:3], "omega": a[:, 3], "omega_d": a[:, 4]}


def drive_reduced(layer: BacksteppingTorque, geo: Any, mu: float, command: Any, T: float):
    """The same on the layer's own ideal plant: the Coulomb model (11) of the nominal, with the
    MuJoCo robot's geometry, mu on every wheel and v_y = 0 (a = b: every wheel's lateral speed is
    omega a), semi-implicit Euler at 1 ms: I omega' = u_0 - mu a m g tanh(omega a / v_eps),
    m v_x' = u_1 (``ssmr_mj.ideal.reduced`` integrates the same model with v_y, by RK4, 100x
    slower in Python)."""
    v_eps = BacksteppingParams().v_eps
    omega = v_x = 0.0
    dt = 0.001
    rows = []
    for k in range(round(T / dt)):
        t = k * dt
        od, vd = command(t)
        tl, tr, _ = layer.torques_unchecked(omega, v_x, 0.0, od, vd, dt)
        u0, u1 = geo.c / geo.r * (tr - tl), (tl + tr) / geo.r
        m_r = -mu * geo.a * geo.m * geo.g * np.tanh(omega * geo.a / v_eps)
        omega += dt * (u0 + m_r) / geo.I
        v_x += dt * u1 / geo.m
        if k % 10 == 0:
            rows.append((t, tl, tr, omega, od))
    a = np.array(rows)
    return {"t": a[:, 0], "torque": a[:, 1:3], "omega": a[:, 3], "omega_d": a[:, 4]}


def sine(t: float) -> tuple[float, float]:
    """Experiment 2's command: (0.1 sin(2 pi 0.3 t) [rad/s], 0.3 m/s ramped over 1 s)."""
    return 0.1 * np.sin(2 * np.pi * 0.3 * t), 0.3 * min(1.0, t)


def after(log: dict[str, np.ndarray], t0: float) -> dict[str, Any]:
    """The figure over t >= t0 (the launch left out) and the yaw-rate tracking there."""
    sel = log["t"] >= t0
    out = figure(log["t"][sel], log["torque"][sel])
    out["omega_err_rms"] = float(np.sqrt(np.mean((log["omega"] - log["omega_d"])[sel] ** 2)))
    return out


def moment_curve(model: Any, mu: float, at_reference: bool = True) -> list[dict[str, float]]:
    """Experiment 1: the plant's steady resistive moment at held yaw rates."""
    plant = MujocoPlant(model)
    g = plant.geometry
    out = []
    for w in (0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0):
        plant.reset([0.0, 0.0, 0.0])
        plant.set_friction(mu)
        layer = BacksteppingTorque.from_geometry(params(at_reference), g)
        log = drive(plant, layer, lambda t, w=w: (w * min(1.0, t), 0.3 * min(1.0, t)), 3.0)
        last = log["t"] >= 2.0
        tau = log["torque"][last]
        m = float(np.mean(g.c / g.r * (tau[:, 1] - tau[:, 0])))
        out.append({"omega_d": w, "omega": float(np.mean(log["omega"][last])), "moment": m})
    return out


def slope(curve: list[dict[str, float]]) -> float:
    """The moment's slope at omega = 0 [N m s/rad], from the two smallest holds."""
    return float(np.mean([c["moment"] / c["omega"] for c in curve[:2]]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "torque_chatter")
    ap.add_argument("--update-docs", action="store_true")
    ap.add_argument("--part", choices=["all", "maneuvers"], default="all")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    man = maneuvers()
    (args.out / "maneuvers.json").write_text(json.dumps(man, indent=1) + "\n")
    (args.out / "maneuvers.md").write_text(maneuver_tables(man))
    print(maneuver_tables(man))
    if args.part == "maneuvers":
        return 0
    t_start = time.perf_counter()
    res: dict[str, Any] = {}
    model = load_model()
    geo = MujocoPlant(model).geometry
    amg = geo.a * geo.m * geo.g

    # 1. the plant's moment and the nominal's slope
    nominal_slope = amg * geo.a / BacksteppingParams().v_eps
    res["moment"] = {
        "a_m_g": amg,
        "a": geo.a,  # [m], from the model
        "v_eps": BacksteppingParams().v_eps,  # [m/s]
        "nominal_slope_per_mu": nominal_slope,
        "feedback_damping": geo.I * GAINS["k_omega"]
        + BacksteppingParams().k_r_omega / BacksteppingParams().eps_omega,
        "curves": {str(mu): moment_curve(model, mu) for mu in (1.0, 0.4)},
    }
    res["moment"]["plant_slope"] = {k: slope(v) for k, v in res["moment"]["curves"].items()}
    print("moment:", json.dumps(res["moment"]["plant_slope"]), flush=True)

    # 2. the layer alone, MuJoCo and the reduced Coulomb model
    res["alone"] = []
    logs_alone = {}
    for mu in (1.0, 0.7, 0.4):
        for mode, at_ref in MODES.items():
            plant = MujocoPlant(model)
            plant.reset([0.0, 0.0, 0.0])
            plant.set_friction(mu)
            log = drive(plant, BacksteppingTorque.from_geometry(params(at_ref), geo), sine, 20.0)
            red = drive_reduced(
                BacksteppingTorque.from_geometry(params(at_ref), geo), geo, mu, sine, 20.0
            )
            logs_alone[(mu, mode)] = log
            row = {"mu": mu, "mode": mode, "mujoco": after(log, 3.0), "reduced": after(red, 3.0)}
            res["alone"].append(row)
            print("alone:", json.dumps(row), flush=True)

    # 5 first (3 needs its commands). The closed loops, both settings, and the wheel-speed PI
    names = ["figure-eight", "varying-mu", "friction-patch", "split-mu"]
    res["closed"] = []
    closed_logs = {}
    for mode, at_ref in MODES.items():
        scs = []
        for n in names:
            sc = load_scenario(n)
            bs = dataclasses.replace(sc.torque_layer.backstepping, coulomb_at_reference=at_ref)
            scs.append(
                dataclasses.replace(
                    sc, torque_layer=dataclasses.replace(sc.torque_layer, backstepping=bs)
                )
            )
        for n, r in zip(names, run_batch(scs), strict=True):
            closed_logs[(n, mode)] = r.log
            res["closed"].append(closed_row(n, mode, r))
            print("closed:", json.dumps(res["closed"][-1]), flush=True)
    r = run_batch([load_scenario("figure-eight-wheel-pi-uncalibrated")])[0]
    res["closed"].append(closed_row("figure-eight-wheel-pi-uncalibrated", "wheel-pi", r))
    print("closed:", json.dumps(res["closed"][-1]), flush=True)

    # 3. the kinematic law frozen: varying-mu's commands replayed through both layers
    res["frozen"] = frozen(model, geo, closed_logs)

    # 4. the contact model: impratio
    res["contact"] = []
    for imp in (1.0, 3.0, 10.0):
        mdl = load_model()
        mdl.opt.impratio = imp
        row: dict[str, Any] = {"impratio": imp, "plant_slope": slope(moment_curve(mdl, 1.0))}
        for mode, at_ref in MODES.items():
            plant = MujocoPlant(mdl)
            plant.reset([0.0, 0.0, 0.0])
            plant.set_friction(1.0)
            log = drive(plant, BacksteppingTorque.from_geometry(params(at_ref), geo), sine, 20.0)
            row[mode] = after(log, 3.0)
        res["contact"].append(row)
        print("contact:", json.dumps(row), flush=True)

    res["wall_s"] = time.perf_counter() - t_start
    (args.out / "torque_chatter.json").write_text(json.dumps(res, indent=1) + "\n")
    (args.out / "torque_chatter.md").write_text(tables(res))
    png = args.out / "torque_chatter.png"
    plot(res, logs_alone, closed_logs, png)
    if args.update_docs:
        shutil.copy(png, ROOT / "docs" / "torque_chatter.png")
    print(tables(res))
    return 0


#: (accel_max [m/s^2], alpha_max [rad/s^2]) of experiment 6; None = no limit. (1, 4) is the
#: scenarios' default.
RATE_LIMITS = [
    (None, None), (2.0, 8.0), (1.0, 4.0), (1.0, 2.0), (1.0, 1.5), (1.0, 1.0), (1.0, 0.5),
    (0.5, 2.0), (0.5, 1.0), (0.5, 0.5), (0.25, 1.0), (0.25, 0.5), (0.25, 0.25),
]  # fmt: skip
#: The other scenarios of the issue's targets, run at the defaults and at the tightest limits.
OTHERS = ["varying-mu", "friction-patch", "split-mu"]
#: What experiment 6 keeps of each run's ``metrics.json`` (None where a plant has no torque).
RATE_METRICS = [
    "tau_chatter", "tau_chatter_t", "err_pos_rms_steady", "err_theta_max_steady",
    "omega_track_rms", "icr_violation_fraction", "saturation_fraction",
]  # fmt: skip


def reversals(x: np.ndarray) -> int:
    """How many times the finite samples of x change sign (a zero in between counts once)."""
    s = np.sign(x[np.isfinite(x)])
    s = s[s != 0]
    return int(np.count_nonzero(np.diff(s)))


def peaks(log: dict[str, np.ndarray], bound: float, apart_s: float = 2.0) -> list[dict[str, Any]]:
    """The distinct windows of a run above ``bound`` [N m]: the sliding figure of
    ``torque_chatter`` (1 s windows), its largest values at least ``apart_s`` apart, each with the
    reversals of the measured yaw rate and v_x (``eta`` [rad/s, m/s], body frame) inside it."""
    t = log["t"]
    fig, w = chatter_windows(t, log["torque"])
    apart = round(apart_s / ((t[-1] - t[0]) / (len(t) - 1)))
    out: list[int] = []
    for k in np.argsort(-fig):
        if fig[k] <= bound:
            break
        if all(abs(int(k) - j) > apart for j in out):
            out.append(int(k))
    rows = []
    for k in sorted(out):
        sl = slice(k, k + w + 1)
        rows.append({
            "t0": float(t[k]),
            "figure": float(fig[k]),
            "omega_reversals": reversals(log["eta"][sl, 0]),
            "vx_reversals": reversals(log["eta"][sl, 1]),
            "s_min": float(np.nanmin(log["s"][sl])),
            "Omega_min": float(np.nanmin(log["Omega"][sl])),
            "Omega_max": float(np.nanmax(log["Omega"][sl])),
        })  # fmt: skip
    return rows


def _limited(sc: Scenario, acc: float | None, alpha: float | None) -> Scenario:
    """``sc`` with ``[limits] accel_max`` [m/s^2] and ``alpha_max`` [rad/s^2] replaced."""
    return dataclasses.replace(
        sc, limits=dataclasses.replace(sc.limits, accel_max=acc, alpha_max=alpha)
    )


def _kept(acc: float | None, alpha: float | None, m: dict[str, Any]) -> dict[str, Any]:
    return {"accel_max": acc, "alpha_max": alpha, **{k: m.get(k) for k in RATE_METRICS}}


def maneuvers() -> dict[str, Any]:
    """Experiment 6: where figure-eight's windows above 0.03 N m are and what the law does there;
    the same scenario's yaw-rate reversals on the ideal plant; the rate limits varied, on MuJoCo
    and on the ideal plant (what the reproduction would see), and the other scenarios at the
    defaults and at the tightest limits."""
    base = load_scenario("figure-eight")
    lims = _rate_limits(base)
    runs = run_batch([_limited(base, a, b) for a, b in RATE_LIMITS])
    out: dict[str, Any] = {"rate_limits": [], "ideal_rate_limits": [], "others": []}
    for (acc, alpha), r in zip(RATE_LIMITS, runs, strict=True):
        out["rate_limits"].append(_kept(acc, alpha, r.metrics))
        if (acc, alpha) == lims:
            out["peaks"] = peaks(r.log, 0.03)
    ideal = with_overrides(base, plant="ideal")
    iruns = run_batch([_limited(ideal, a, b) for a, b in RATE_LIMITS])
    for (acc, alpha), r in zip(RATE_LIMITS, iruns, strict=True):
        out["ideal_rate_limits"].append(_kept(acc, alpha, r.metrics))
    log = iruns[RATE_LIMITS.index(lims)].log
    om = log["eta"][:, 0]
    k = np.flatnonzero(np.diff(np.sign(om)) != 0)
    t = log["t"]
    pairs = [(float(t[a]), float(t[b])) for a, b in itertools.pairwise(k) if t[b] - t[a] < 1.0]
    out["ideal_reversal_pairs"] = pairs
    out["ideal_s_min"] = float(np.nanmin(log["s"]))
    tight = RATE_LIMITS[-1]
    scs = [_limited(load_scenario(n), *v) for n in OTHERS for v in (lims, tight)]
    for sc, r in zip(scs, run_batch(scs), strict=True):
        out["others"].append({"scenario": sc.name, **_kept(*_rate_limits(sc), r.metrics)})
    return out


def _rate_limits(sc: Scenario) -> tuple[float | None, float | None]:
    """A scenario's (accel_max [m/s^2], alpha_max [rad/s^2])."""
    return sc.limits.accel_max, sc.limits.alpha_max


def _lim(r: dict[str, Any]) -> str:
    return ", ".join("none" if v is None else f"{v:g}" for v in (r["accel_max"], r["alpha_max"]))


def maneuver_tables(man: dict[str, Any]) -> str:
    """The markdown tables of experiment 6."""
    out = ["### 6. What is left: the law's reversals (figure-eight, defaults)", ""]
    out.append(
        "| window [s] | figure [N m] | yaw-rate reversals | v_x reversals | min s | Omega [rad/s] |"
    )
    out.append("| --- | --- | --- | --- | --- | --- |")
    for p in man.get("peaks", []):
        out.append(
            f"| {p['t0']:.2f}-{p['t0'] + 1:.2f} | {p['figure']:.3f} | {p['omega_reversals']} | "
            f"{p['vx_reversals']} | {p['s_min']:.3f} | "
            f"{p['Omega_min']:.1f} .. {p['Omega_max']:.1f} |"
        )
    pairs = ", ".join(f"{a:.1f}/{b:.1f}" for a, b in man["ideal_reversal_pairs"])
    out += ["", f"On the ideal plant, yaw-rate reversals less than 1 s apart at {pairs} s.", ""]
    out.append(
        "| accel_max [m/s^2], alpha_max [rad/s^2] | tau_chatter [N m] (at) | "
        "err_pos_rms_steady [m] | err_theta_max_steady [rad] | omega_track_rms [rad/s] | "
        "ICR left (fraction) | saturation | ideal plant: err_pos_rms_steady [m] | "
        "ideal plant: err_theta_max_steady [rad] |"
    )
    out.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r, i in zip(man["rate_limits"], man["ideal_rate_limits"], strict=True):
        out.append(
            f"| {_lim(r)} | {r['tau_chatter']:.3f} ({r['tau_chatter_t']:.1f} s) | "
            f"{r['err_pos_rms_steady']:.4f} | {r['err_theta_max_steady']:.3f} | "
            f"{r['omega_track_rms']:.3f} | {r['icr_violation_fraction']:.4f} | "
            f"{r['saturation_fraction']:.4f} | {i['err_pos_rms_steady']:.4f} | "
            f"{i['err_theta_max_steady']:.3f} |"
        )
    out += ["", "The other scenarios, at the defaults and at the tightest limits (MuJoCo):", ""]
    out.append(
        "| scenario | accel_max, alpha_max | tau_chatter [N m] (at) | err_pos_rms_steady [m] | "
        "err_theta_max_steady [rad] | omega_track_rms [rad/s] | ICR left | saturation |"
    )
    out.append("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in man["others"]:
        out.append(
            f"| `{r['scenario']}` | {_lim(r)} | {r['tau_chatter']:.3f} "
            f"({r['tau_chatter_t']:.1f} s) | {r['err_pos_rms_steady']:.4f} | "
            f"{r['err_theta_max_steady']:.3f} | {r['omega_track_rms']:.3f} | "
            f"{r['icr_violation_fraction']:.4f} | {r['saturation_fraction']:.4f} |"
        )
    return "\n".join(out) + "\n"


def frozen(model: Any, geo: Any, closed_logs: dict) -> list[dict[str, Any]]:
    """Experiment 3: the commands (omega_d, v_xd) of varying-mu's closed loops (each layer's own,
    10 ms, held) replayed open loop through each layer on the plant under the same friction steps
    (1 until 20 s, then 0.4), for 30 s; the figure over t >= 6 s (after the launch)."""

    def mu_of(t: float) -> np.ndarray:
        return np.full(4, 1.0 if t < 20.0 else 0.4 if t < 40.0 else 0.7)

    rows = []
    for source in MODES:
        lg = closed_logs[("varying-mu", source)]
        cmd = np.asarray(lg["eta_cmd"])
        n = len(cmd)

        def replay(t: float, cmd: np.ndarray = cmd, n: int = n) -> tuple[float, float]:
            k = min(int(t / LOG_DT + 1e-9), n - 1)
            return float(cmd[k, 0]), float(cmd[k, 1])

        for mode, at_ref in MODES.items():
            plant = MujocoPlant(model)
            plant.reset([0.0, 1.0, -1.0])
            layer = BacksteppingTorque.from_geometry(params(at_ref), geo)
            log = drive(plant, layer, replay, 30.0, mu_of)
            row = {"commands_of": source, "mode": mode, **after(log, 6.0)}
            rows.append(row)
            print("frozen:", json.dumps(row), flush=True)
    return rows


def closed_row(name: str, mode: str, r: Any) -> dict[str, Any]:
    """One closed-loop run's row of experiment 5."""
    m = r.metrics
    log = r.log
    return {
        "scenario": name,
        "mode": mode,
        "tau_chatter": m["tau_chatter"],
        "at_s": m["tau_chatter_t"],
        "freq_hz": frequency(log["t"], log["torque"], m["tau_chatter_t"]),
        "err_pos_rms_steady": m["err_pos_rms_steady"],
        "saturation_fraction": m["saturation_fraction"],
        "p_ix_min": m["p_ix_min"],
        "p_ix_max": m["p_ix_max"],
        "omega_track_rms": m["omega_track_rms"],
        "diverged": r.diverged,
    }


def _f(x: Any, fmt: str = ".3f") -> str:
    return "-" if x is None else format(x, fmt)


def tables(res: dict[str, Any]) -> str:
    """The markdown tables of every experiment."""
    mo = res["moment"]
    out = ["### 1. The resistive moment near omega = 0", ""]
    out.append(
        f"Nominal slope mu a m g a / v_eps = {mo['nominal_slope_per_mu']:.1f} mu N m s/rad; "
        f"the loop's own damping I k_omega + k_r/eps = {mo['feedback_damping']:.1f} N m s/rad; "
        "the plant's slope (MuJoCo, from the two smallest holds): "
        + ", ".join(f"{v:.1f} at mu {k}" for k, v in mo["plant_slope"].items())
        + " N m s/rad."
    )
    out += ["", "| mu | " + " | ".join(f"{c['omega']:.3f}" for c in mo["curves"]["1.0"]) + " |"]
    out.append("| --- |" + " --- |" * len(mo["curves"]["1.0"]))
    for mu, cur in mo["curves"].items():
        out.append(
            f"| {mu} (M / mu a m g at omega) | "
            + " | ".join(
                f"{c['moment'] / (float(mu) * mo['a_m_g']):.2f} @ {c['omega']:.3f}" for c in cur
            )
            + " |"
        )
    out += ["", "### 2. The layer alone (omega_d = 0.1 sin(2 pi 0.3 t), v_xd = 0.3, t >= 3 s)", ""]
    out.append(
        "| mu | compensation at | MuJoCo: figure [N m] | Hz | omega err rms [rad/s] "
        "| ideal Coulomb plant: figure | omega err rms |"
    )
    out.append("| --- | --- | --- | --- | --- | --- | --- |")
    for r in res["alone"]:
        j, d = r["mujoco"], r["reduced"]
        out.append(
            f"| {r['mu']} | {r['mode']} | {j['tau_chatter']:.4f} | {_f(j['freq_hz'], '.1f')} | "
            f"{j['omega_err_rms']:.3f} | {d['tau_chatter']:.4f} | {d['omega_err_rms']:.3f} |"
        )
    out += [
        "",
        "### 3. The kinematic law frozen (varying-mu's commands replayed, t in [6, 30] s)",
        "",
    ]
    out.append(
        "| commands of the closed loop with the compensation at | replayed through the layer "
        "with it at | figure [N m] | at [s] | Hz | omega err rms [rad/s] |"
    )
    out.append("| --- | --- | --- | --- | --- | --- |")
    for r in res["frozen"]:
        out.append(
            f"| {r['commands_of']} | {r['mode']} | {r['tau_chatter']:.4f} | {r['at_s']:.2f} | "
            f"{_f(r['freq_hz'], '.1f')} | {r['omega_err_rms']:.3f} |"
        )
    out += ["", "### 4. The contact model: impratio (experiment 2 at mu 1)", ""]
    out.append("| impratio | plant slope [N m s/rad] | figure, at measured | at reference |")
    out.append("| --- | --- | --- | --- |")
    for r in res["contact"]:
        out.append(
            f"| {r['impratio']:g} | {r['plant_slope']:.1f} | {r['measured']['tau_chatter']:.4f} | "
            f"{r['reference']['tau_chatter']:.4f} |"
        )
    out += ["", "### 5. The closed loops (60 s)", ""]
    out.append(
        "| scenario | layer | tau_chatter [N m] | at [s] | Hz | err_pos_rms_steady [m] | "
        "saturation | p_Ix [m] | omega_track_rms [rad/s] |"
    )
    out.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in res["closed"]:
        out.append(
            f"| `{r['scenario']}` | {r['mode']} | {r['tau_chatter']:.4f} | {r['at_s']:.2f} | "
            f"{_f(r['freq_hz'], '.1f')} | {r['err_pos_rms_steady']:.4f} | "
            f"{r['saturation_fraction']:.4f} | [{r['p_ix_min']:.3f}, {r['p_ix_max']:.3f}] | "
            f"{r['omega_track_rms']:.4f} |"
        )
    return "\n".join(out) + "\n"


def plot(res: dict[str, Any], alone: dict, closed: dict, path: Path) -> None:
    """Three panels: the moment curves, the layer alone at mu 1, varying-mu's torques."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 10), dpi=100)
    ax = fig.subplots(3, 1)
    mo = res["moment"]
    w = np.linspace(-0.4, 0.4, 401)
    for mu, cur in mo["curves"].items():
        om = np.array([c["omega"] for c in cur])
        mm = np.array([c["moment"] for c in cur])
        (ln,) = ax[0].plot(
            np.r_[-om[::-1], om], np.r_[-mm[::-1], mm], "o-", label=f"MuJoCo, mu {mu}"
        )
        a = mo["a_m_g"] * float(mu)
        ax[0].plot(
            w,
            a * np.tanh(w * mo.get("a", 0.075) / mo.get("v_eps", 0.01)),  # old JSONs: the MMS's
            "--",
            color=ln.get_color(),
            label=f"nominal, mu {mu}",
        )
    ax[0].set_xlim(-0.4, 0.4)
    ax[0].set_xlabel("omega [rad/s]")
    ax[0].set_ylabel("resistive moment [N m]")
    ax[0].set_title("1. The yaw moment the plant resists with, and the layer's nominal model")
    for mode, st in (("measured", "-"), ("reference", "-")):
        lg = alone[(1.0, mode)]
        ax[1].plot(
            lg["t"], lg["torque"][:, 1] - lg["torque"][:, 0], st, label=f"compensation at {mode}"
        )
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("tau_R - tau_L [N m]")
    ax[1].set_title("2. The layer alone on MuJoCo, mu 1, omega_d = 0.1 sin(2 pi 0.3 t)")
    for mode in ("measured", "reference"):
        lg = closed[("varying-mu", mode)]
        ax[2].plot(
            lg["t"], lg["torque"][:, 0], label=f"tau_L, compensation at {mode}", linewidth=0.8
        )
    ax[2].set_xlim(8, 24)
    ax[2].set_xlabel("t [s]")
    ax[2].set_ylabel("tau_L [N m]")
    ax[2].set_title("5. varying-mu closed loop (mu 1 until 20 s, then 0.4)")
    for a_ in ax:
        a_.grid(True, alpha=0.3)
        a_.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


if __name__ == "__main__":
    raise SystemExit(main())
