"""The metrics of one run (``metrics.json``), computed from its run log alone.

The key names are a contract (DESIGN.md, "Outputs of one run"): scripts and CI checks read them.
Windows: ``*_steady`` keys use the samples with t >= steady_from_s; the ICR keys use the samples
with |omega| >= ``ICR_OMEGA_MIN`` (p_Ix = -v_y/omega is meaningless near omega = 0). A value that
does not exist for a plant (torques on a velocity-input plant) is ``null``, never 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .runlog import RunLog

#: |omega| [rad/s] from which a sample counts for the ICR metrics.
ICR_OMEGA_MIN = 0.1


def _max_abs(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.max(np.abs(x))) if x.size else None


def _rms(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else None


def compute_metrics(
    log: RunLog,
    *,
    steady_from_s: float | None = None,
    icr_bounds: tuple[float, float],
    vx_omega_limit: float | None,
) -> dict[str, Any]:
    """Tracking, skid, ICR, torque and timing metrics of a run.

    Args:
        log: the run log (see ``ssmr_mj.runlog.SIGNALS``).
        steady_from_s: start of the steady window [s]; default the last third of the logged run.
        icr_bounds: (-b, a) [m], read from the model: the wheelbase, rear to front axle, that
            p_Ix must stay in (body frame; the paper's (15) prints [-a, b], equal for a = b).
        vx_omega_limit: the |v_x omega| limit [m/s^2] the scaling used (None if scaling was off).

    Returns:
        A flat dict (JSON-serialisable); see the module docstring for the windows.
    """
    t = log["t"]
    t_end = float(t[-1]) if len(t) else 0.0
    if steady_from_s is None:
        steady_from_s = 2.0 * t_end / 3.0
    steady = t >= steady_from_s
    err = log["err"]
    eta = log["eta"]
    omega, v_x, v_y = eta[:, 0], eta[:, 1], eta[:, 2]
    turning = np.abs(omega) >= ICR_OMEGA_MIN
    p_ix = log["p_ix"][turning]
    lo, hi = icr_bounds
    outside = (p_ix < lo) | (p_ix > hi)
    cmd = log["eta_cmd"]
    torque = log["torque"]
    pos_err = np.hypot(err[:, 1], err[:, 2])

    def steady_max(x: np.ndarray) -> float | None:
        return _max_abs(x[steady])

    return {
        "steady_from_s": float(steady_from_s),
        "samples": len(t),
        "samples_steady": int(np.count_nonzero(steady)),
        "err_theta_max_steady": steady_max(err[:, 0]),
        "err_x_max_steady": steady_max(err[:, 1]),
        "err_y_max_steady": steady_max(err[:, 2]),
        "err_pos_rms_steady": _rms(pos_err[steady]),
        "vy_max_abs": _max_abs(v_y),
        "vy_max_abs_steady": steady_max(v_y),
        "p_ix_min": float(np.min(p_ix)) if p_ix.size else None,
        "p_ix_max": float(np.max(p_ix)) if p_ix.size else None,
        "icr_samples": int(p_ix.size),
        "icr_violation_fraction": float(np.mean(outside)) if p_ix.size else 0.0,
        "icr_low": float(lo),
        "icr_high": float(hi),
        "vx_omega_max_abs": _max_abs(v_x * omega),
        "vx_omega_limit": None if vx_omega_limit is None else float(vx_omega_limit),
        "zs_final": float(log["z_s"][-1]) if len(t) and np.isfinite(log["z_s"][-1]) else None,
        "omega_track_rms": _rms(cmd[:, 0] - omega),
        "vx_track_rms": _rms(cmd[:, 1] - v_x),
        "tau_max_abs": _max_abs(torque),
        "saturation_fraction": (
            float(np.mean(log["saturated"])) if np.all(np.isfinite(torque)) and len(t) else None
        ),
        "s_min": float(np.min(log["s"])) if len(t) else None,
    }
