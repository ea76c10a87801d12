"""The log of one run: named arrays on a common time vector, and the run's metadata.

This is the contract between the runner (which fills it), ``trajectory.npz`` (which stores it), the
metrics, the Rerun recording and the figures (which read it). Every signal has its shape, unit and
frame in ``SIGNALS``; a plant that lacks a signal (the paper's plants have no wheel torques) logs
NaN there, never zeros.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError

#: name -> (trailing shape, unit, description with frame). Leading axis is the sample index.
SIGNALS: dict[str, tuple[tuple[int, ...], str, str]] = {
    "t": ((), "s", "simulation time"),
    "tau": ((), "s", "scaled time tau (reference clock), d tau/dt = s"),
    "s": ((), "-", "velocity scaling factor in (0, 1]"),
    "q": ((3,), "rad, m, m", "pose (theta, X, Y), world frame, theta continuous"),
    "q_r": ((3,), "rad, m, m", "reference pose (theta_r, X_r, Y_r), world frame"),
    "err": ((3,), "rad, m, m", "(theta - theta_r wrapped to [-pi, pi), X - X_r, Y - Y_r), world"),
    "q_tilde": ((3,), "rad, m, m", "transformed error q_r^-1 o q, reference frame"),
    "eta": ((3,), "rad/s, m/s, m/s", "measured (omega, v_x, v_y), body frame"),
    "eta_cmd": ((2,), "rad/s, m/s", "commanded (omega_d, v_xd) after scaling, body frame"),
    "z": ((3,), "rad, m, m", "auxiliary error z of (22)"),
    "z_s": ((), "m", "filtered error z_s of (45)"),
    "Omega": ((), "rad/s", "oscillator frequency Omega (tau time)"),
    "xi": ((2,), "-", "oscillator state xi"),
    "phi": ((4,), "-", "scaling functions (1phi11, 1phi22, 2phi12, 2phi22)"),
    "p_ix": ((), "m", "ICR x-coordinate -v_y/omega, body frame; NaN where |omega| ~ 0"),
    "torque": ((2,), "N m", "(tau_L, tau_R) per side; NaN on velocity-input plants"),
    "saturated": ((), "-", "fraction of the physics steps since the last sample that saturated"),
    "wheel_speed": ((4,), "rad/s", "wheel spin rates, paper order 1 FL, 2 RL, 3 RR, 4 FR"),
    "wheel_slip": ((4,), "m/s", "longitudinal slip r*w_i - v_xi"),
    "wheel_vy": ((4,), "m/s", "lateral contact velocity v_y + omega x_i, body frame"),
    "wheel_normal": ((4,), "N", "normal force N_i"),
    "mu": ((4,), "-", "friction coefficient in force at each wheel"),
    "wheel_xy": ((4, 2), "m", "wheel contact points (X, Y), world frame"),
}


@dataclass
class RunLog:
    """Signals of one run plus metadata (scenario name, plant, dt, a, b, ...).

    ``signals`` maps names of ``SIGNALS`` (and optionally extra ``body_pos``/``body_quat`` arrays
    for the 3D view: (N, n_bodies, 3) world positions [m] and (N, n_bodies, 4) w,x,y,z quaternions,
    with ``meta["bodies"]`` naming the bodies) to arrays whose first axis is the sample.
    """

    signals: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if "t" not in self.signals:
            raise InputError("run log: the time vector 't' is missing")
        n = len(self.signals["t"])
        for name, arr in self.signals.items():
            if len(arr) != n:
                raise InputError(f"run log: signal {name!r} has {len(arr)} samples, 't' has {n}")
            spec = SIGNALS.get(name)
            if spec is not None and arr.shape[1:] != spec[0]:
                raise InputError(
                    f"run log: signal {name!r} has shape {arr.shape[1:]}, expected {spec[0]}"
                )

    @property
    def n(self) -> int:
        """Number of samples."""
        return len(self.signals["t"])

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise InputError(f"run log: no signal {name!r}") from None

    def save(self, path: str | Path) -> None:
        """Write ``trajectory.npz``: the arrays plus ``meta`` as a JSON string."""
        np.savez_compressed(path, **self.signals, __meta__=np.array(json.dumps(self.meta)))

    @classmethod
    def load(cls, path: str | Path) -> RunLog:
        """Read a ``trajectory.npz`` written by ``save``."""
        p = Path(path)
        if not p.is_file():
            raise InputError(f"run log: no such file {p}")
        with np.load(p, allow_pickle=False) as f:
            signals = {k: f[k] for k in f.files if k != "__meta__"}
            meta = json.loads(str(f["__meta__"])) if "__meta__" in f.files else {}
        return cls(signals, meta)
