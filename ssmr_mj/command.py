"""The control tick's command shaping for N robots, one kernel: law output -> held command.

At every control tick, after the kinematic law, each active robot's command (omega, v_x) [rad/s,
m/s] (tau time) becomes the command held until the next tick:

1. it is refused if the law failed (``LAW``) or gave a non-finite command (``NONFINITE``);
2. velocity limits: s = the largest factor in (0, 1] that keeps s (omega, v_x) inside the limits
   (``controllers.scaling.scale_factor``), on robots with scaling;
3. rate limits: s is lowered further so the command ramps (``rate_limited_factor``, with the
   law's rate in tau by a backward difference over the last tick); a tick where no s meets them
   is counted; on robots whose limits follow friction the held command then moves towards the
   new one by at most the rate limits instead of stepping (``ssmr_mj.limits``);
4. the held command eta_d = s (omega, v_x) (body frame), the law's coupling ``cross`` for the
   torque layer, and the law's step d tau = s * control_dt;
5. the state is checked (``UNSTABLE_*``): a robot found unstable is logged once more, then stops.

Every formula is the per-robot function of ``controllers.scaling`` (the one formulation), in the
order the loop has always used, so a robot's bits do not depend on the batch.
"""

from __future__ import annotations

import math

from ssmr_mj.controllers._jit import kernel
from ssmr_mj.controllers._pymath import py_max, py_min
from ssmr_mj.controllers.laws import CMD
from ssmr_mj.controllers.scaling import rate_one, scale_one

__all__ = [
    "DIVERGENCE",
    "LAW",
    "NONFINITE",
    "UNSTABLE_NONFINITE",
    "UNSTABLE_OMEGA",
    "UNSTABLE_POSITION",
    "UNSTABLE_SPEED",
    "shape_commands",
]

#: Thresholds of an unstable state: |v_x|, |v_y| [m/s], |omega| [rad/s], |q~ position| [m].
DIVERGENCE = {"speed": 10.0, "omega": 100.0, "position_error": 50.0}

#: Per-robot codes of ``shape_commands`` (0: the command is held; the robot runs on).
LAW, NONFINITE = 1, 2
UNSTABLE_NONFINITE, UNSTABLE_SPEED, UNSTABLE_OMEGA, UNSTABLE_POSITION = 3, 4, 5, 6

_CROSS0 = CMD["cross"].start  # type: ignore[union-attr]
_SPEED, _OMEGA = DIVERGENCE["speed"], DIVERGENCE["omega"]
_POSITION = DIVERGENCE["position_error"]


@kernel
def _unstable(q, eta, ref_q, i):  # type: ignore[no-untyped-def]
    """Robot i's ``UNSTABLE_*`` code (0: stable) from its pose, velocity and reference."""
    finite = True
    for j in range(3):
        finite = finite and math.isfinite(q[i, j]) and math.isfinite(eta[i, j])
    if not finite:
        return UNSTABLE_NONFINITE
    if py_max(abs(eta[i, 1]), abs(eta[i, 2])) > _SPEED:
        return UNSTABLE_SPEED
    if abs(eta[i, 0]) > _OMEGA:
        return UNSTABLE_OMEGA
    if math.hypot(q[i, 1] - ref_q[i, 1], q[i, 2] - ref_q[i, 2]) > _POSITION:
        return UNSTABLE_POSITION
    return 0


@kernel
def shape_commands(
    cmd, status, active, scaled, limits, rated, rates, follows, ctrl_dt, control_dt,
    q, eta, ref_q, s_out, eta_d, cross, raw_prev, dtau_prev, has_prev, misses, dtau, code,
):  # type: ignore[no-untyped-def]  # fmt: skip
    """The tick of every active robot (module docstring); writes its s_out, eta_d, cross,
    raw_prev, dtau_prev, has_prev, misses, dtau and code (N,) int64; others untouched.

    cmd (N, N_CMD) the law's output and status (N,) its codes; scaled, rated, follows (N,) bool;
    limits (N, 6) (``controllers.scaling.LIMITS``), rates (N, 2) (alpha_max [rad/s^2],
    accel_max [m/s^2]); ctrl_dt the tick's length in physics steps [s], control_dt the
    scenario's [s]; q, eta (N, 3) the plant's state and ref_q (N, 3) the reference (world).
    """
    for i in range(cmd.shape[0]):
        if not active[i]:
            continue
        code[i] = 0
        if status[i] != 0:
            code[i] = LAW
            continue
        w, v = cmd[i, 0], cmd[i, 1]
        if not (math.isfinite(w) and math.isfinite(v)):
            code[i] = NONFINITE
            continue
        s = 1.0
        if scaled[i]:
            lim = limits[i]
            s = scale_one(w, v, lim[0], lim[1], lim[2], lim[3], lim[4], lim[5])
        p0, p1 = eta_d[i, 0], eta_d[i, 1]
        held = False
        if rated[i]:
            du0 = (w - raw_prev[i, 0]) / dtau_prev[i]
            du1 = (v - raw_prev[i, 1]) / dtau_prev[i]
            s, met = rate_one(
                s, w, v, p0, p1, rates[i, 0], rates[i, 1], ctrl_dt, du0, du1, has_prev[i]
            )
            if not met:
                misses[i] += 1
                held = follows[i]
            raw_prev[i, 0], raw_prev[i, 1] = w, v
            dtau_prev[i] = s * ctrl_dt
            has_prev[i] = True
        s_out[i] = s
        e0, e1 = s * w, s * v
        if held:  # towards the new command by at most the rate limits
            h0, h1 = rates[i, 0] * ctrl_dt, rates[i, 1] * ctrl_dt
            e0 = p0 + py_min(py_max(e0 - p0, -h0), h0)
            e1 = p1 + py_min(py_max(e1 - p1, -h1), h1)
        eta_d[i, 0], eta_d[i, 1] = e0, e1
        cross[i, 0], cross[i, 1] = cmd[i, _CROSS0], cmd[i, _CROSS0 + 1]
        dtau[i] = s * control_dt
        code[i] = _unstable(q, eta, ref_q, i)
