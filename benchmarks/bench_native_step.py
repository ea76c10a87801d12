"""What the physics steps of a control tick would cost in one native call: ``Batch.step`` of the
tick's ``k_ctrl`` steps with a compiled control callback, against one ``Batch.step`` a step (as
the loop steps today, so that its torque layer runs in Python between them) and ``mj_step``.

Run: ``python benchmarks/bench_native_step.py [--rounds R]`` (about 10 s).

The mechanism of ``ssmr_mj/plant/native.py`` (a single run's control tick in one native call,
docs/plants.md) measured alone, without the loop; it was the design probe for the single-run
speed goal (a 60 s run within 2.0x its exact replay). Step by step, the loop calls the torque
layer, the torque split, the friction estimate and the plant once per physics step from Python;
each call costs its dispatch and unboxing, and ``mujoco.batch`` costs a few microseconds a call
more than ``mj_step``. MuJoCo calls
``mjcb_control`` inside every step, after the position and velocity stages and before the
actuation (``mj_forward``'s order), which is where the loop's torque layer reads the measured
state and writes the motor inputs; ``mujoco.batch`` takes a C function there. Here the callback
is a numba ``cfunc``, a wheel-speed servo (each motor 0.3 - 0.01 w_i [N m]) standing in for the
torque layer's kernels, and the check that it ran is the servo's equilibrium (w_i = 15 rad/s).

What it does not show: the torque layer's own arithmetic in the callback (its kernels alone cost
about 1.5-3 us a step). ``ssmr_mj/plant/native.py`` adds that, failures inside a tick, the
per-process guard of ``mjcb_control`` and how the callback finds a run's arrays; the loop's
figures are ``bench_closed_loop.py``'s and, part by part, ``bench_step_parts.py``'s.
"""

from __future__ import annotations

import argparse
import ctypes
import sys
import time
from pathlib import Path

import mujoco
import mujoco.batch
import numba
import numpy as np
from numba import carray, types
from numba.extending import intrinsic

# this checkout's package, before an installed one
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ssmr_mj.model import load_robot

_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
K_CTRL = 10  # physics steps per control tick (1 ms steps, 10 ms ticks: the scenarios')


def _word_offset(d: mujoco.MjData, field: np.ndarray, words: int = 40_000) -> int:
    """The index of the first 8-byte word of MjData's struct that holds ``field``'s pointer (an
    empty field beside it may hold the same address: the arena's; either reads the same memory
    in every MjData of the model, and the servo's equilibrium checks the result)."""
    raw = (ctypes.c_uint64 * words).from_address(d._address)
    hits = [i for i in range(words) if raw[i] == field.ctypes.data]
    if not hits:
        raise RuntimeError("bench: no word of MjData holds the field's pointer")
    return hits[0]


@intrinsic
def _as_float_ptr(typingctx, address):  # type: ignore[no-untyped-def]
    """An integer address as a float64 pointer (for ``numba.carray``)."""
    sig = types.CPointer(types.float64)(address)

    def codegen(ctx, builder, sig, args):  # type: ignore[no-untyped-def]
        return builder.inttoptr(args[0], ctx.get_value_type(sig.return_type))

    return sig, codegen


def _servo(qv: int, ct: int, nv: int, nu: int, wheel_dofs: np.ndarray, ctrl_ids: np.ndarray):  # type: ignore[no-untyped-def]
    """The control callback: each wheel motor 0.3 - 0.01 w_i [N m] (the index arrays are frozen
    into it as constants)."""
    wd, wc = wheel_dofs, ctrl_ids

    @numba.cfunc(types.void(types.voidptr, types.CPointer(types.uint64)), nopython=True)
    def control(m, d):  # type: ignore[no-untyped-def]
        qvel = carray(_as_float_ptr(d[qv]), (nv,))
        ctrl = carray(_as_float_ptr(d[ct]), (nu,))
        for k in range(4):
            ctrl[wc[k]] = 0.3 - 0.01 * qvel[wd[k]]

    return control


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=15)
    a = ap.parse_args()
    m, ids = load_robot(None)
    probe = mujoco.MjData(m)
    qv, ct = _word_offset(probe, probe.qvel), _word_offset(probe, probe.ctrl)
    wd = np.asarray(ids.wheel_dofs, dtype=np.int64)
    wc = np.asarray(ids.ctrl, dtype=np.int64)
    control = _servo(qv, ct, m.nv, m.nu, wd, wc)
    callback = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(control.address)

    b = mujoco.batch.Batch(m, 1, 1, persistent=True)
    b.reset(keyframe=ids.home_key)
    for name in ("xpos", "xquat", "xmat", "sensordata"):  # the plant's outputs, copied each call
        b.bind(name)
    raw = b._b.step
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, ids.home_key)
    d.ctrl[:] = 0.15
    ticks = 200
    n = ticks * K_CTRL
    res: dict[str, list[float]] = {"tick": [], "per step": [], "mj_step": []}
    try:
        for _ in range(a.rounds):
            mujoco.set_mjcb_control(callback)
            t0 = time.perf_counter()
            for _ in range(ticks):
                raw(None, K_CTRL, _VEL)
            res["tick"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            for _ in range(n):
                raw(None, 1, _VEL)
            res["per step"].append(time.perf_counter() - t0)
            mujoco.set_mjcb_control(None)
            t0 = time.perf_counter()
            for _ in range(n):
                mujoco.mj_step(m, d)
            res["mj_step"].append(time.perf_counter() - t0)
    finally:
        mujoco.set_mjcb_control(None)
    w = b.bind("qvel")[0, wd]
    if not np.allclose(w, 15.0, atol=0.5):
        raise RuntimeError(f"bench: the callback did not servo the wheels (w = {w})")
    us = {k: min(v) / n * 1e6 for k, v in res.items()}
    print(f"one robot, {n} physics steps a round, best of {a.rounds} rounds [us per physics step]")
    print(f"   Batch.step of a whole tick ({K_CTRL} steps), callback  {us['tick']:6.2f}")
    print(f"   Batch.step a step, callback                     {us['per step']:6.2f}")
    print(f"   mj_step a step, no callback                     {us['mj_step']:6.2f}")
    print(
        f"   ratios: per step / whole tick {us['per step'] / us['tick']:.2f}, "
        f"whole tick / mj_step {us['tick'] / us['mj_step']:.2f}"
    )


if __name__ == "__main__":
    main()
