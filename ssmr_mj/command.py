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
order written once here, so a robot's bits do not depend on the batch.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ssmr_mj.controllers._jit import kernel
from ssmr_mj.controllers._pymath import py_max, py_min
from ssmr_mj.controllers.scaling import rate_one, scale_one

__all__ = [
    "DIVERGENCE",
    "LAW",
    "NONFINITE",
    "UNSTABLE_NONFINITE",
    "UNSTABLE_OMEGA",
    "UNSTABLE_POSITION",
    "UNSTABLE_SPEED",
    "CommandLimits",
    "CommandState",
    "shape_commands",
]

#: Thresholds of an unstable state: |v_x|, |v_y| [m/s], |omega| [rad/s], |q~ position| [m].
DIVERGENCE = {"speed": 10.0, "omega": 100.0, "position_error": 50.0}

#: Per-robot codes of ``shape_commands`` (0: the command is held; the robot runs on).
LAW, NONFINITE = 1, 2
UNSTABLE_NONFINITE, UNSTABLE_SPEED, UNSTABLE_OMEGA, UNSTABLE_POSITION = 3, 4, 5, 6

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


class CommandLimits(NamedTuple):
    """What the command shaping reads of the robots' limits (the batch's arrays, N robots, the
    robot first; ``limits`` and ``rates`` are rewritten in place by limits that follow friction).

    Attributes:
        scaled: (N,) bool, the robot's command is scaled (velocity limits).
        limits: (N, 6) velocity limits, columns ``controllers.scaling.LIMITS``.
        rated: (N,) bool, the robot has rate limits.
        rates: (N, 2) rate limits (alpha_max [rad/s^2], accel_max [m/s^2]).
        follows: (N,) bool, the robot's limits follow friction (a missed rate limit holds the
            command, see the module docstring).
        ctrl_dt: the tick's length in physics steps [s].
        control_dt: the scenario's control period [s].
    """

    scaled: np.ndarray
    limits: np.ndarray
    rated: np.ndarray
    rates: np.ndarray
    follows: np.ndarray
    ctrl_dt: float
    control_dt: float


class CommandState(NamedTuple):
    """What the command shaping writes per active robot (the loop's arrays, N robots).

    Attributes:
        s: (N,) scaling factor of the held command [-].
        eta_d: (N, 2) held command (omega_d [rad/s], v_xd [m/s]), body frame; read as the
            previous held command.
        cross: (N, 2) the law's coupling for the torque layer [N m, N].
        raw_prev: (N, 2) the last unscaled command (omega [rad/s], v_x [m/s]) (rate limit).
        dtau_prev: (N,) d tau of the last tick [s].
        has_prev: (N,) bool, a previous tick exists (rate limit).
        misses: (N,) int64, ticks whose rate limit could not be met.
        dtau: (N,) the law's step d tau = s control_dt [s].
        code: (N,) int64, this tick's code (0: held; ``LAW``, ``NONFINITE``, ``UNSTABLE_*``).
    """

    s: np.ndarray
    eta_d: np.ndarray
    cross: np.ndarray
    raw_prev: np.ndarray
    dtau_prev: np.ndarray
    has_prev: np.ndarray
    misses: np.ndarray
    dtau: np.ndarray
    code: np.ndarray


@kernel
def shape_commands(lim, out, cmd, status, active, q, eta, ref_q):  # type: ignore[no-untyped-def]
    """The tick of every active robot (module docstring): writes its fields of ``out`` (a
    :class:`CommandState`); the others' are untouched.

    ``lim``: a :class:`CommandLimits`; cmd (N,) the law's output as records
    (``controllers.laws.CMD_DTYPE``, read by name) and status (N,) its codes; active (N,) bool;
    q (N, 3) the pose (world), eta (N, 3) the velocity (body frame) and ref_q (N, 3) the
    reference pose (world).

    Returns the number of active robots whose code is not 0 (the loop's test for the rare path).
    """
    coded = 0
    for i in range(cmd.shape[0]):
        if not active[i]:
            continue
        out.code[i] = 0
        if status[i] != 0:
            out.code[i] = LAW
            coded += 1
            continue
        c = cmd[i]
        w, v = c.omega, c.v_x
        if not (math.isfinite(w) and math.isfinite(v)):
            out.code[i] = NONFINITE
            coded += 1
            continue
        s = 1.0
        if lim.scaled[i]:
            vl = lim.limits[i]
            s = scale_one(w, v, vl[0], vl[1], vl[2], vl[3], vl[4], vl[5])
        p0, p1 = out.eta_d[i, 0], out.eta_d[i, 1]
        held = False
        rates, ctrl_dt = lim.rates, lim.ctrl_dt
        if lim.rated[i]:
            raw_prev, dtau_prev = out.raw_prev, out.dtau_prev
            du0 = (w - raw_prev[i, 0]) / dtau_prev[i]
            du1 = (v - raw_prev[i, 1]) / dtau_prev[i]
            s, met = rate_one(
                s, w, v, p0, p1, rates[i, 0], rates[i, 1], ctrl_dt, du0, du1, out.has_prev[i]
            )
            if not met:
                out.misses[i] += 1
                held = lim.follows[i]
            raw_prev[i, 0], raw_prev[i, 1] = w, v
            dtau_prev[i] = s * ctrl_dt
            out.has_prev[i] = True
        out.s[i] = s
        e0, e1 = s * w, s * v
        if held:  # towards the new command by at most the rate limits
            h0, h1 = rates[i, 0] * ctrl_dt, rates[i, 1] * ctrl_dt
            e0 = p0 + py_min(py_max(e0 - p0, -h0), h0)
            e1 = p1 + py_min(py_max(e1 - p1, -h1), h1)
        out.eta_d[i, 0], out.eta_d[i, 1] = e0, e1
        out.cross[i, 0], out.cross[i, 1] = c.cross[0], c.cross[1]
        out.dtau[i] = s * lim.control_dt
        code = _unstable(q, eta, ref_q, i)
        out.code[i] = code
        if code != 0:
            coded += 1
    return coded
