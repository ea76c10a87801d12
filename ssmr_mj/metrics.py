"""The metrics of a run (``metrics.json``), computed from its log alone, for one robot or N.

The key names are a contract (``docs/outputs.md``): scripts and CI checks read them.
Windows: ``*_steady`` keys use the samples with t >= steady_from_s; the ICR keys use the samples
with |omega| >= ``ICR_OMEGA_MIN`` (p_Ix = -v_y/omega is meaningless near omega = 0). A value that
does not exist for a plant (torques on a velocity-input plant) is ``null``, never 0.

``compute_metrics_batch`` works on the batch's log arrays, (N, n_max, ...), with robot i's samples
in 0 .. count[i] - 1: every statistic is a masked reduction along the sample axis, so robot i's
metrics are the same numbers whether it ran alone or in a batch. ``compute_metrics`` is the batch
of one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .runlog import RunLog

#: |omega| [rad/s] from which a sample counts for the ICR metrics.
ICR_OMEGA_MIN = 0.1

#: Length [s] of the window of the torque-chatter figure ``tau_chatter``.
CHATTER_WINDOW_S = 1.0


def is_turning(omega: np.ndarray) -> np.ndarray:
    """Where the robot turns enough for its ICR to be judged: |omega| >= ``ICR_OMEGA_MIN``
    (omega [rad/s], the body yaw rate; NaN is not turning). The metrics, Fig. 6 and the
    recording's ICR all use it."""
    return np.abs(omega) >= ICR_OMEGA_MIN


_NAMES = (
    "t",
    "err",
    "eta",
    "p_ix",
    "eta_cmd",
    "torque",
    "saturated",
    "z_s",
    "s",
    "a_max",
    "mu_hat",
)


def _max_abs(x: np.ndarray, mask: np.ndarray) -> list[float | None]:
    """Per row, max |x| over the finite entries where mask; None for a row with none."""
    ok = mask & np.isfinite(x)
    m = np.max(np.abs(x), axis=1, where=ok, initial=-np.inf)
    return [float(v) if c else None for v, c in zip(m, ok.any(axis=1), strict=True)]


def _rms(x: np.ndarray, mask: np.ndarray) -> list[float | None]:
    """Per row, sqrt(mean x^2) over the finite entries where mask; None for a row with none."""
    ok = mask & np.isfinite(x)
    n = np.count_nonzero(ok, axis=1)
    s = np.sum(np.square(x), axis=1, where=ok, initial=0.0)
    return [float(np.sqrt(v / c)) if c else None for v, c in zip(s, n, strict=True)]


def torque_chatter(t: np.ndarray, torque: np.ndarray) -> tuple[float, float] | None:
    """The torque-chatter figure of one run: the worst ``CHATTER_WINDOW_S`` window of the mean
    |tau(t_k+1) - tau(t_k)| between consecutive log samples, the larger side.

    Args:
        t: (n,) sample times [s] (uniform, the log's ``log_dt``; 10 ms by default).
        torque: (n, 2) side torques (tau_L, tau_R) [N m].

    Returns:
        (figure [N m per log sample], start [s] of the worst window), the window sliding sample by
        sample; a run shorter than the window is one window. None without two finite samples.
    """
    if len(t) < 2 or not np.all(np.isfinite(torque)):
        return None
    mean, _ = chatter_windows(t, torque)
    k = int(np.argmax(mean))
    return float(mean[k]), float(t[k])


def chatter_windows(t: np.ndarray, torque: np.ndarray) -> tuple[np.ndarray, int]:
    """The sliding figure behind :func:`torque_chatter`: for each window start t[k], the mean
    |tau(t_k+1) - tau(t_k)| over the window [N m per log sample], the larger side; and the
    window's length in samples. t (n,) uniform [s], torque (n, 2) [N m], n >= 2, finite."""
    d = np.abs(np.diff(torque, axis=0))  # (n - 1, 2)
    step = (t[-1] - t[0]) / (len(t) - 1)
    w = min(len(d), max(1, round(CHATTER_WINDOW_S / step)))
    c = np.concatenate([np.zeros((1, 2)), np.cumsum(d, axis=0)])
    return np.max(c[w:] - c[:-w], axis=1) / w, w  # (n - w,) per window start


def _extreme(x: np.ndarray, mask: np.ndarray, fn: Any, init: float) -> list[float | None]:
    m = fn(x, axis=1, where=mask, initial=init)
    return [float(v) if c else None for v, c in zip(m, mask.any(axis=1), strict=True)]


def compute_metrics_batch(
    signals: Mapping[str, np.ndarray],
    count: np.ndarray | Sequence[int],
    *,
    steady_from_s: Sequence[float | None] | None = None,
    icr_bounds: tuple[float, float],
    vx_omega_limit: Sequence[float | None],
) -> list[dict[str, Any]]:
    """Tracking, skid, ICR, torque and scaling metrics of N robots' logs.

    Args:
        signals: the log arrays (``ssmr_mj.runlog.SIGNALS`` names), each (N, n_max, ...); robot
            i's samples are 0 .. count[i] - 1 (later entries are ignored).
        count: (N,) samples of each robot.
        steady_from_s: start of each robot's steady window [s]; None (for all or one robot) = the
            last third of that robot's logged run.
        icr_bounds: (-b, a) [m], read from the model: the wheelbase, rear to front axle, that
            p_Ix must stay in (body frame; the paper's (15) prints [-a, b], equal for a = b).
        vx_omega_limit: each robot's |v_x omega| limit [m/s^2] of the scaling (None: scaling off).

    Returns:
        One flat, JSON-serialisable dict per robot; see the module docstring for the windows.
    """
    t = signals["t"]
    n_rob, n_max = t.shape
    count = np.asarray(count, dtype=np.int64)
    valid = np.arange(n_max)[None, :] < count[:, None]
    last = np.maximum(count - 1, 0)
    rows = np.arange(n_rob)
    t_end = np.where(count > 0, t[rows, last], 0.0)
    sf = [None] * n_rob if steady_from_s is None else list(steady_from_s)
    steady_from = np.array(
        [2.0 * t_end[i] / 3.0 if sf[i] is None else float(sf[i]) for i in range(n_rob)]
    )
    steady = valid & (np.where(valid, t, np.inf) >= steady_from[:, None])
    err, eta = signals["err"], signals["eta"]
    omega, v_x, v_y = eta[..., 0], eta[..., 1], eta[..., 2]
    turning = valid & is_turning(np.where(valid, omega, 0.0))
    p_ix = signals["p_ix"]
    lo, hi = icr_bounds
    outside = turning & ((p_ix < lo) | (p_ix > hi))
    n_turn = np.count_nonzero(turning, axis=1)
    cmd, torque = signals["eta_cmd"], signals["torque"]
    pos_err = np.hypot(err[..., 1], err[..., 2])
    zs = signals["z_s"][rows, last]
    torque_ok = np.all(np.isfinite(torque) | ~valid[..., None], axis=(1, 2))
    sat = signals["saturated"]
    sat_sum = np.sum(sat, axis=1, where=valid, initial=0.0)
    # the limit in force and the friction estimate (NaN in a log written before they existed)
    a_max = signals["a_max"] if "a_max" in signals else np.full(t.shape, np.nan)
    mu_hat = signals["mu_hat"] if "mu_hat" in signals else np.full(t.shape, np.nan)

    cols = {
        "err_theta_max_steady": _max_abs(err[..., 0], steady),
        "err_x_max_steady": _max_abs(err[..., 1], steady),
        "err_y_max_steady": _max_abs(err[..., 2], steady),
        "err_pos_rms_steady": _rms(pos_err, steady),
        "vy_max_abs": _max_abs(v_y, valid),
        "vy_max_abs_steady": _max_abs(v_y, steady),
        "p_ix_min": _extreme(p_ix, turning, np.min, np.inf),
        "p_ix_max": _extreme(p_ix, turning, np.max, -np.inf),
        "vx_omega_max_abs": _max_abs(v_x * omega, valid),
        "omega_track_rms": _rms(cmd[..., 0] - omega, valid),
        "vx_track_rms": _rms(cmd[..., 1] - v_x, valid),
        "tau_max_abs": _max_abs(torque.reshape(n_rob, -1), np.repeat(valid, 2, axis=1)),
        "s_min": _extreme(signals["s"], valid, np.min, np.inf),
        "a_max_min": _extreme(a_max, valid & np.isfinite(a_max), np.min, np.inf),
    }
    out = []
    for i in range(n_rob):
        c = int(count[i])
        lim = vx_omega_limit[i]
        m: dict[str, Any] = {
            "steady_from_s": float(steady_from[i]),
            "samples": c,
            "samples_steady": int(np.count_nonzero(steady[i])),
        }
        for key in ("err_theta_max_steady", "err_x_max_steady", "err_y_max_steady"):
            m[key] = cols[key][i]
        for key in ("err_pos_rms_steady", "vy_max_abs", "vy_max_abs_steady"):
            m[key] = cols[key][i]
        m["p_ix_min"] = cols["p_ix_min"][i]
        m["p_ix_max"] = cols["p_ix_max"][i]
        m["icr_samples"] = int(n_turn[i])
        m["icr_violation_fraction"] = (
            float(np.count_nonzero(outside[i]) / n_turn[i]) if n_turn[i] else 0.0
        )
        m["icr_low"] = float(lo)
        m["icr_high"] = float(hi)
        m["vx_omega_max_abs"] = cols["vx_omega_max_abs"][i]
        m["vx_omega_limit"] = None if lim is None else float(lim)
        m["zs_final"] = float(zs[i]) if c and np.isfinite(zs[i]) else None
        m["omega_track_rms"] = cols["omega_track_rms"][i]
        m["vx_track_rms"] = cols["vx_track_rms"][i]
        m["tau_max_abs"] = cols["tau_max_abs"][i]
        m["saturation_fraction"] = float(sat_sum[i] / c) if c and torque_ok[i] else None
        m["s_min"] = cols["s_min"][i]
        m["a_max_min"] = cols["a_max_min"][i]
        mh = mu_hat[i, last[i]] if c else np.nan
        m["mu_hat_final"] = float(mh) if np.isfinite(mh) else None
        ch = torque_chatter(t[i, :c], torque[i, :c])
        m["tau_chatter"] = None if ch is None else ch[0]
        m["tau_chatter_t"] = None if ch is None else ch[1]
        out.append(m)
    return out


def compute_metrics(
    log: RunLog,
    *,
    steady_from_s: float | None = None,
    icr_bounds: tuple[float, float],
    vx_omega_limit: float | None,
) -> dict[str, Any]:
    """The metrics of one run log: ``compute_metrics_batch`` of a batch of one.

    Args:
        log: the run log (see ``ssmr_mj.runlog.SIGNALS``).
        steady_from_s: start of the steady window [s]; default the last third of the logged run.
        icr_bounds: (-b, a) [m], the wheelbase p_Ix must stay in (body frame).
        vx_omega_limit: the |v_x omega| limit [m/s^2] the scaling used (None if scaling was off).
    """
    signals = {name: log[name][None] for name in _NAMES if name in log.signals}
    return compute_metrics_batch(
        signals,
        [log.n],
        steady_from_s=[steady_from_s],
        icr_bounds=icr_bounds,
        vx_omega_limit=[vx_omega_limit],
    )[0]
