"""A control tick's physics steps in one native call, for one robot with a built-in torque layer.

The loop steps the plant once per physics step and calls the torque layer, the torque split, the
friction estimate's measurement and the saturation count between the steps, each a compiled
kernel called from Python. For one robot, those calls and ``mujoco.batch``'s cost per call are
most of a run's time beyond MuJoCo's own (``benchmarks/bench_native_step.py``). Here a whole
tick is one ``Batch.step`` of ``k_ctrl`` steps, and the per-step work runs inside it, in a
compiled MuJoCo control callback (``mjcb_control``): MuJoCo calls it in every step after the
position and velocity stages and before the actuation, which is the torque layer's place. The
callback calls the same kernels on the same arrays as the per-step path, so a run gives the same
bits either way (``tests/test_native.py``).

What the callback does in step j > 0 of a tick (step 0's torques were computed before the call,
with the tick's sample): the plant's after-step kernel on the state step j - 1 produced (its
checks, theta, eta, the wheel speeds: ``_after_step`` on the state read with ``mj_getState``, the
``xmat`` and warning counters of the step's MjData), then the torque layer, the split into motor
inputs (written with ``mj_setState``), the friction estimate's measurement and the saturation
count. A robot that fails inside a tick (a warning, a non-finite state, a refused torque, a
MuJoCo error) is stepped on by MuJoCo to the tick's end; the plant then restores its state row to
the one of its failing step, as the per-step path leaves it.

When it is used (``available`` and ``MujocoBatchPlant.bind_native``): one robot, a built-in torque
layer (backstepping, wheel-speed PI, velocity PI), no observer that runs every physics step, and
samples logged at tick starts only. Every other run takes the per-step path.

``mjcb_control`` is one per process. The callback is installed around the tick's call only,
under a lock (one native tick at a time in a process), and never over a callback of someone
else's: with one installed, the per-step path is taken. It acts only when armed, and only on the
thread that armed it, so a MuJoCo call of another thread meanwhile sees no control. If the
callback was not called once per step (another thread replaced it during the call), the tick
raises ``SimulationError`` instead of going on with torques that were never applied.

How the callback works, and what it reads of MuJoCo: ``ssmr_mj.plant.callback``.
"""

from __future__ import annotations

import threading
from typing import NamedTuple

import mujoco
import numpy as np

from ..errors import SimulationError
from . import callback as cb
from .callback import LAYER_KINDS, available, data_offsets, unavailable_reason

__all__ = [
    "LAYER_KINDS",
    "LayerArrays",
    "NativeTick",
    "PlantArrays",
    "available",
    "data_offsets",
    "layer_arrays",
    "unavailable_reason",
]

_LOCK = threading.Lock()  # one native tick at a time in a process


class PlantArrays(NamedTuple):
    """The MuJoCo plant's arrays a native tick reads and writes (``MujocoBatchPlant``'s own)."""

    model: mujoco.MjModel
    state: np.ndarray  # (1, nstate) float64: the batch's state row
    stepped: np.ndarray  # (1,) bool
    lay: np.ndarray  # int64: the kernels' layout
    f: np.ndarray  # float64: q, eta, wheel speeds, t, yaw
    w: np.ndarray  # int32: warnings seen, status
    status: np.ndarray  # (1,) int32, a view of w
    wheel_speed: np.ndarray  # (1, 4) float64, a view of f
    nw: int  # MuJoCo's warning kinds
    side_limit: float  # [N m]: each side's two motors, 2 tau_max
    offsets: tuple[int, int, int]  # mjData's fields for this model (``data_offsets``)


class LayerArrays(NamedTuple):
    """A built-in torque layer's kernel arguments, and the loop's saturation count."""

    kind: int  # LAYER_KINDS
    eta: np.ndarray  # (1, 3) the plant's eta
    cmd: np.ndarray  # (1, 2) the held command
    cross: np.ndarray  # (1, 2) the law's coupling (backstepping only; else cmd, unread)
    dt: float  # [s]
    moving: np.ndarray  # (1,) bool
    tau: np.ndarray  # (1, 2) side torques [N m]
    sat: np.ndarray  # (1,) bool
    rows: np.ndarray  # (1,) the layer's records
    sat_steps: np.ndarray  # (1,) int64


def layer_arrays(kind: int, args: tuple[object, ...]) -> tuple:  # type: ignore[type-arg]
    """(eta, wheel speeds or None, cmd, cross, dt, active, tau, saturated, rows) from a built-in
    layer's kernel arguments (``TorqueLayerBase.kernel_call``), by kind: backstepping (eta, cmd,
    cross, ...), wheel-speed PI (eta, wheel_speed, cmd, ...), velocity PI (eta, cmd, ...)."""
    a = list(args)
    dt, active, tau, sat, rows = a[-5:]
    if kind == 1:
        return a[0], None, a[1], a[2], dt, active, tau, sat, rows
    if kind == 2:
        return a[0], a[1], a[2], a[2], dt, active, tau, sat, rows
    return a[0], None, a[1], a[1], dt, active, tau, sat, rows


class NativeTick:
    """One robot's ticks in one native call each: the context of a run, and the call.

    Built by ``MujocoBatchPlant.bind_native``; the arrays are the run's own, bound once (the
    loop and the plant update them in place), and kept alive here while the context points at
    them.
    """

    @classmethod
    def build(
        cls, plant: PlantArrays, layer: LayerArrays, estimate: tuple[np.ndarray, int] | None
    ) -> NativeTick | None:
        """The context of a run (None where an array is not C-contiguous, or a gyro column is
        out of range); ``estimate``: (records, gyro column) of the friction estimate, or None."""
        m = plant.model
        xmat_w, sens_w, warn_b = plant.offsets
        scratch = np.zeros_like(plant.state)
        floats = np.array([layer.dt, plant.side_limit, 0.0])
        fields: dict[int, object] = {
            cb.C_KIND: layer.kind, cb.C_STATE: scratch, cb.C_NSTATE: scratch.shape[1],
            cb.C_XMAT_W: xmat_w, cb.C_NBODY: m.nbody, cb.C_WARN_B: warn_b, cb.C_NW: plant.nw,
            cb.C_SENS_W: sens_w, cb.C_NSENS: m.nsensordata,
            cb.C_SPEC: int(mujoco.mjtState.mjSTATE_INTEGRATION),
            cb.C_SPEC_CTRL: int(mujoco.mjtState.mjSTATE_CTRL), cb.C_NU: m.nu,
            cb.C_STEPPED: plant.stepped, cb.C_LAY: plant.lay, cb.C_NLAY: plant.lay.size,
            cb.C_F: plant.f, cb.C_NF: plant.f.size, cb.C_W: plant.w, cb.C_NWBUF: plant.w.size,
            cb.C_ETA: layer.eta, cb.C_WS: plant.wheel_speed, cb.C_CMD: layer.cmd,
            cb.C_CROSS: layer.cross, cb.C_MOVING: layer.moving, cb.C_TAU: layer.tau,
            cb.C_SAT: layer.sat, cb.C_ROWS: layer.rows, cb.C_SAT_STEPS: layer.sat_steps,
            cb.C_FLOATS: floats, cb.C_STATUS: plant.status,
        }  # fmt: skip
        if estimate is not None:
            rows, col = estimate
            if not 0 <= col < m.nsensordata:
                return None
            fields |= {cb.C_EST: 1, cb.C_EST_ROWS: rows, cb.C_EST_COL: col}
        c = np.zeros(cb.C_SIZE, dtype=np.int64)
        keep = []
        for slot, v in fields.items():
            if isinstance(v, np.ndarray):
                if not v.flags.c_contiguous:
                    return None
                keep.append(v)
                c[slot] = v.ctypes.data
            else:
                c[slot] = int(v)  # type: ignore[call-overload]
        return cls(c, tuple(keep), scratch)

    def __init__(self, ctx: np.ndarray, keep: tuple[object, ...], state: np.ndarray) -> None:
        self.ctx = ctx
        self._keep = keep
        self.state = state  # the scratch row (1, nstate)
        self._address = int(ctx.ctypes.data)
        self._callback = cb.compiled()[1]  # compiled or loaded now, not in the first tick

    def run(self, raw_step: object, nstep: int, stage: int) -> tuple[int, bool, int] | None:
        """``nstep`` physics steps in one ``Batch.step`` with the callback installed; returns
        (how many robots MuJoCo raised for, whether the robot failed inside the call, the
        callback's calls: ``nstep`` unless MuJoCo raised), or None without stepping when a
        callback of someone else's is installed (the caller takes the per-step path).

        MuJoCo's ``mjcb_control`` variable is written directly (``mujoco.set_mjcb_control``
        costs about 10 us a call, a tick's physics about 150 us) and restored to empty after.

        Raises:
            SimulationError: the callback was not called once per step.
        """
        c, hook = self.ctx, cb.HOOK
        assert hook is not None and cb.SLOT is not None  # available() (bind_native checks it)
        with _LOCK:
            if hook.value:
                return None
            c[cb.C_CALLS] = 0
            c[cb.C_FAILED] = 0
            c[cb.C_THREAD] = threading.get_ident()  # pthread_self where libmujoco.so runs
            cb.SLOT[0] = self._address
            hook.value = self._callback
            try:
                nerr = raw_step(None, nstep, stage)  # type: ignore[operator]
            finally:
                hook.value = None
                cb.SLOT[0] = 0
        calls, failed = int(c[cb.C_CALLS]), bool(c[cb.C_FAILED])
        if calls != nstep and not nerr and not failed:
            raise SimulationError(
                f"native tick: the control callback ran {calls} times in {nstep} steps "
                "(another thread replaced mjcb_control during the call); the torques of the "
                "missing steps were not applied"
            )
        return int(nerr), failed, calls
