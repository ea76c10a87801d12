"""Synthetic run logs for the tests and benchmarks of recordings and figures (not physics).

Imported by the tests as ``from synthetic import circle_log`` (pytest puts ``tests/`` on the path)
and by ``benchmarks/bench_recording.py``, which puts this folder on ``sys.path`` itself.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ssmr_mj.friction import Patch
from ssmr_mj.plant_base import WHEELS
from ssmr_mj.runlog import RunLog

#: The friction patch beside the circle (world frame [m]); ``circle_log`` stores it in its meta as
#: the runner does, and the recording is given it (``write_recording(..., patches=PATCHES)``).
PATCHES = (Patch(x_min=0.5, x_max=1.5, y_min=1.0, y_max=2.5, mu=0.4),)


def circle_log(
    duration: float = 10.0,
    dt: float = 0.01,
    radius: float = 1.0,
    speed: float = 0.5,
    a: float = 0.075,
    b: float = 0.075,
    c: float = 0.125,
    r: float = 0.0625,
    with_bodies: bool = True,
) -> RunLog:
    """A synthetic run log: the robot drives a circle of ``radius`` [m] at ``speed`` [m/s] (CCW)
    while skidding with p_Ix = a/2, on a reference circle shifted by 0.05 m.

    Body poses (``chassis`` and the four ``<wheel>_wheel`` bodies spinning at
    (v_x -+ c omega) / r [rad/s]) are included when ``with_bodies``; positions in the world
    frame [m], quaternions w,x,y,z (MuJoCo's order).
    """
    n = round(duration / dt) + 1
    t = np.arange(n) * dt
    w = speed / radius
    th = w * t
    x, y = radius * np.sin(th), radius * (1.0 - np.cos(th))
    p_ix = np.full(n, a / 2)
    v_y = -p_ix * w
    eta = np.column_stack([np.full(n, w), np.full(n, speed), v_y])
    q = np.column_stack([th, x, y])
    q_r = q + np.array([0.0, 0.05, 0.0]) * np.cos(th)[:, None]
    err = q - q_r
    wx = np.array([a, -b, -b, a])
    wy = np.array([c, c, -c, -c])
    cth, sth = np.cos(th)[:, None], np.sin(th)[:, None]
    wheel_xy = np.stack([x[:, None] + cth * wx - sth * wy, y[:, None] + sth * wx + cth * wy], -1)
    signals: dict[str, np.ndarray] = {
        "t": t,
        "tau": t.copy(),
        "s": 0.8 + 0.2 * np.cos(0.5 * t),
        "q": q,
        "q_r": q_r,
        "err": err,
        "q_tilde": err.copy(),
        "eta": eta,
        "eta_cmd": eta[:, :2] * 1.02,
        "z": np.column_stack([np.exp(-t), 0.5 * np.exp(-0.5 * t), -0.3 * np.exp(-t)]),
        "z_s": 0.05 + 0.95 * np.exp(-0.3 * t),
        "Omega": np.full(n, 2.0),
        "xi": np.column_stack([np.cos(2 * t), np.sin(2 * t)]),
        "phi": np.ones((n, 4)),
        "p_ix": p_ix,
        "torque": np.column_stack([np.sin(t), np.cos(t)]),
        "saturated": np.zeros(n),
        "wheel_speed": np.tile((speed + np.array([-1, -1, 1, 1.0]) * c * w) / r, (n, 1)),
        "wheel_slip": np.zeros((n, 4)),
        "wheel_vy": v_y[:, None] + w * wx[None, :],
        "wheel_normal": 34.3 + np.sin(np.outer(t, [1.0, 1.5, 2.0, 2.5])),
        "mu": np.tile([0.7, 0.7, 0.4, 0.4], (n, 1)),
        "mu_hat": np.minimum(0.25 + 0.1 * t, 0.45),
        "mu_limit": np.minimum(0.25 + 0.1 * t, 0.45),
        "a_max": np.where(t < 1.5, 0.32, 0.49),
        "wheel_xy": wheel_xy,
    }
    meta: dict[str, Any] = {
        "scenario": "circle",
        "plant": "synthetic",
        "icr_low": -b,  # rear axle (body x = -b) .. front axle (x = +a)
        "icr_high": a,
        "patches": [dataclasses.asdict(pa) for pa in PATCHES],  # as the runner stores them
    }
    if with_bodies:
        names = ["chassis", *[f"{wh}_wheel" for wh in WHEELS]]
        z_c, z_w = 0.085, 0.065
        pos = np.zeros((n, 5, 3))
        quat = np.zeros((n, 5, 4))
        yaw = Rotation.from_euler("z", th[:, None])
        pos[:, 0] = np.column_stack([x, y, np.full(n, z_c)])
        quat[:, 0] = _wxyz(yaw)
        for i in range(4):
            pos[:, i + 1] = np.column_stack([wheel_xy[:, i], np.full(n, z_w)])
            spin = signals["wheel_speed"][:, i] * t  # rotation about the body y axis
            quat[:, i + 1] = _wxyz(yaw * Rotation.from_euler("y", spin[:, None]))
        signals["body_pos"] = pos
        signals["body_quat"] = quat
        meta["bodies"] = names
    return RunLog(signals, meta)


def _wxyz(rot: Rotation) -> np.ndarray:
    """Quaternions (w, x, y, z) of ``rot``, MuJoCo's order."""
    return rot.as_quat()[..., [3, 0, 1, 2]]
