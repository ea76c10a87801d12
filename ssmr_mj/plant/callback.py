"""The compiled ``mjcb_control`` of a native tick (``ssmr_mj.plant.native``) and what it reads of
MuJoCo.

The callback finds its arrays through a context (an int64 array of addresses and sizes, the
``C_*`` slots) whose address sits in one process-wide slot, a symbol the cached machine code
refers to by name (``llvmlite.binding.add_symbol``), so that the compiled callback is cached like
every kernel. It calls MuJoCo's ``mj_getState`` and ``mj_setState`` by name, from the library the
``mujoco`` package loaded, and reads three fields of ``mjData`` by their place in the struct
(the ``xmat`` and ``sensordata`` pointers, the ``warning`` counters), found for each model by
reading an MjData of it word by word and checked against a second one (:func:`data_offsets`).

In step j > 0 of a tick (j counts the callback's calls in the tick's ``Batch.step``), it runs the
plant's after-step kernel on the state step j - 1 made (``_after_step`` on the state read with
``mj_getState``, the step's ``xmat`` and warning counters), then the torque layer's batch kernel
(by kind, :data:`LAYER_KINDS`), the split into motor inputs (written with ``mj_setState``), the
friction estimate's measurement and the saturation count: the kernels the per-step path calls,
on the same arrays. Call 0 is the tick's first step, whose torques were set before the call.
When MuJoCo finds bad accelerations it resets the data and runs its forward pass inside the step,
which calls the callback once more: that call (the warning risen, the clock at 0) is left alone.
After the robot failed (``C_FAILED``), its state is no longer read: the scratch row keeps the
failing step's, and the torque work goes on as step by step (for a failed robot the loop drives
until the tick's end).
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import carray, types
from numba.extending import intrinsic

from ssmr_mj.controllers._jit import kernel, native_callback
from ssmr_mj.controllers.backstepping.kernels import ROW as _BS_ROW
from ssmr_mj.controllers.backstepping.kernels import _step_batch as _bs_step
from ssmr_mj.controllers.friction_estimate import ROW as _EST_ROW
from ssmr_mj.controllers.friction_estimate import _measure_batch as _est_measure
from ssmr_mj.controllers.sides import count_saturated
from ssmr_mj.controllers.velocity_pi import ROW as _VPI_ROW
from ssmr_mj.controllers.velocity_pi import _step_batch as _vpi_step
from ssmr_mj.controllers.wheel_pi import ROW as _WPI_ROW
from ssmr_mj.controllers.wheel_pi import _step_batch as _wpi_step

from ..errors import SimulationError
from .kernels import _L_CTRL, _after_step, _split_each

__all__ = [
    "HOOK",
    "LAYER_KINDS",
    "SLOT",
    "available",
    "compiled",
    "data_offsets",
    "unavailable_reason",
]

#: The torque layers' batch kernels the callback can call, by kind code.
LAYER_KINDS = {_bs_step: 1, _wpi_step: 2, _vpi_step: 3}

_SLOT_SYMBOL = "ssmr_mj_native_context"

# the context's slots (int64); addresses are of C-contiguous arrays of the dtype named
C_THREAD = 0  # the thread that armed it (pthread_self)
C_CALLS = 1  # callbacks so far in this tick's call
C_FAILED = 2  # the robot failed in this tick (its row frozen in the scratch row)
C_KIND = 3  # the torque layer (LAYER_KINDS)
C_EST = 4  # 1: a friction estimate measures every step
C_STATE = 5  # float64 (1, nstate): the scratch state row
C_NSTATE = 6
C_XMAT_W = 7  # mjData's word that holds the xmat pointer
C_NBODY = 8
C_WARN_B = 9  # the byte offset of mjData's warning counters
C_NW = 10
C_SENS_W = 11  # mjData's word that holds the sensordata pointer
C_NSENS = 12
C_SPEC = 13  # mjSTATE_INTEGRATION
C_SPEC_CTRL = 14  # mjSTATE_CTRL
C_NU = 15
C_STEPPED = 16  # bool (1,)
C_LAY = 17  # int64 layout
C_NLAY = 18
C_F = 19  # the plant's float64 buffer
C_NF = 20
C_W = 21  # the plant's int32 buffer
C_NWBUF = 22
C_ETA = 23  # float64 (1, 3), a view of the plant's buffer
C_WS = 24  # float64 (1, 4)
C_CMD = 25  # float64 (1, 2) the held command
C_CROSS = 26  # float64 (1, 2)
C_MOVING = 27  # bool (1,)
C_TAU = 28  # float64 (1, 2) side torques
C_SAT = 29  # bool (1,)
C_ROWS = 30  # the layer's records (1,)
C_EST_ROWS = 31  # the estimate's records (1,)
C_EST_COL = 32  # the gyro's first sensordata column
C_SAT_STEPS = 33  # int64 (1,)
C_FLOATS = 34  # float64 (3,): dt [s], the side torque limit [N m], a time read [s]
C_STATUS = 35  # int32 (1,), a view of the plant's int32 buffer
C_SIZE = 36


def _library() -> Path | None:
    """The MuJoCo shared library the ``mujoco`` package loaded."""
    found = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*"))
    return found[0] if found else None


def _setup() -> tuple[np.ndarray | None, ctypes.c_void_p | None, str | None]:
    """Register the C symbols the callback calls and the context slot; (slot, MuJoCo's
    ``mjcb_control`` variable, None), or (None, None, why not)."""
    if numba.config.DISABLE_JIT:
        return None, None, "numba's JIT is disabled (NUMBA_DISABLE_JIT)"
    lib_path = _library()
    if lib_path is None:
        return None, None, "the mujoco package's libmujoco.so was not found"
    try:
        lib = ctypes.CDLL(str(lib_path))  # the library the mujoco package loaded: its globals
        libc = ctypes.CDLL(None)
        for name, where in (("mj_getState", lib), ("mj_setState", lib), ("pthread_self", libc)):
            if not llvm.address_of_symbol(name):
                llvm.add_symbol(name, ctypes.cast(getattr(where, name), ctypes.c_void_p).value)
        hook = ctypes.c_void_p.in_dll(lib, "mjcb_control")
    except (OSError, AttributeError, ValueError) as exc:
        return None, None, f"MuJoCo's C functions could not be found: {exc}"
    addr = llvm.address_of_symbol(_SLOT_SYMBOL)
    if addr:  # another copy of this module registered it first: share its slot
        slot = np.ctypeslib.as_array((ctypes.c_int64 * 1).from_address(addr))
    else:
        slot = np.zeros(1, dtype=np.int64)
        llvm.add_symbol(_SLOT_SYMBOL, slot.ctypes.data)
    return slot, hook, None


SLOT, HOOK, _WHY_NOT = _setup()  # the context slot; MuJoCo's mjcb_control variable
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
_SPEC_TIME = int(mujoco.mjtState.mjSTATE_TIME)
_pthread_self = types.ExternalFunction("pthread_self", types.uint64())
_get_state = types.ExternalFunction(
    "mj_getState", types.void(types.uintp, types.uintp, types.uintp, types.int32)
)
_set_state = types.ExternalFunction(
    "mj_setState", types.void(types.uintp, types.uintp, types.uintp, types.int32)
)


def available() -> bool:
    """Whether native ticks can run in this process (see :func:`unavailable_reason`)."""
    return SLOT is not None


def unavailable_reason() -> str | None:
    """Why native ticks cannot run in this process, or None."""
    return _WHY_NOT


# ---------------------------------------------------------------------------- pointers


@intrinsic
def _slot_address(typingctx):  # type: ignore[no-untyped-def]
    """The address of the process's context slot (the registered symbol)."""
    sig = types.uintp()

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        mod = builder.module
        gv = mod.globals.get(_SLOT_SYMBOL)
        if gv is None:
            gv = ir.GlobalVariable(mod, ir.IntType(64), name=_SLOT_SYMBOL)
            gv.linkage = "external"
        return builder.ptrtoint(gv, ir.IntType(64))

    return sig, codegen


def _pointer_to(dtype: types.Type):  # type: ignore[no-untyped-def]
    """An intrinsic: an integer address as a pointer to ``dtype`` (for ``numba.carray``)."""

    @intrinsic
    def cast(typingctx, address):  # type: ignore[no-untyped-def]
        sig = types.CPointer(dtype)(address)

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

        return sig, codegen

    return cast


_f8 = _pointer_to(types.float64)
_i8 = _pointer_to(types.int64)
_i4 = _pointer_to(types.int32)
_b1 = _pointer_to(types.boolean)
_u8 = _pointer_to(types.uint64)
_bs_rows = _pointer_to(numba.from_dtype(_BS_ROW))
_wpi_rows = _pointer_to(numba.from_dtype(_WPI_ROW))
_vpi_rows = _pointer_to(numba.from_dtype(_VPI_ROW))
_est_rows = _pointer_to(numba.from_dtype(_EST_ROW))


# ---------------------------------------------------------------------------- the callback


@kernel
def _control(m, d, c):  # type: ignore[no-untyped-def]
    """One physics step's work inside MuJoCo's step (``m``, ``d``: the step's mjModel, mjData
    addresses; ``c``: the context). See the module docstring."""
    w = carray(_i4(c[C_W]), (c[C_NWBUF],))
    warning = carray(_i4(d + c[C_WARN_B]), (1, c[C_NW], 2))
    floats = carray(_f8(c[C_FLOATS]), (3,))
    if warning[0, _BADQACC, 1] > w[_BADQACC]:  # bad accelerations (seen[0, k] is w[k]) ...
        _get_state(m, d, c[C_FLOATS] + 16, _SPEC_TIME)
        if floats[2] == 0.0:  # ... and the data reset: MuJoCo's mj_forward after its reset,
            return  # inside the step: the step's end is the next call's (or the tick's end)
    j = c[C_CALLS]
    c[C_CALLS] = j + 1
    if j == 0:  # step 0 of the tick: its torques were computed before the call
        return
    nstate = c[C_NSTATE]
    state = carray(_f8(c[C_STATE]), (1, nstate))
    lay = carray(_i8(c[C_LAY]), (c[C_NLAY],))
    f = carray(_f8(c[C_F]), (c[C_NF],))
    status = carray(_i4(c[C_STATUS]), (1,))
    stepped = carray(_b1(c[C_STEPPED]), (1,))
    if c[C_FAILED] == 0:
        _get_state(m, d, c[C_STATE], c[C_SPEC])
        words = carray(_u8(d), (c[C_XMAT_W] + 1,))
        xmat = carray(_f8(words[c[C_XMAT_W]]), (1, c[C_NBODY], 9))
        if _after_step(state, xmat, warning, stepped, lay, f, w) > 0:
            c[C_FAILED] = 1  # the state row now stays the failing step's
    dt = floats[0]
    eta = carray(_f8(c[C_ETA]), (1, 3))
    cmd = carray(_f8(c[C_CMD]), (1, 2))
    moving = carray(_b1(c[C_MOVING]), (1,))
    tau = carray(_f8(c[C_TAU]), (1, 2))
    sat = carray(_b1(c[C_SAT]), (1,))
    kind = c[C_KIND]
    if kind == 1:
        cross = carray(_f8(c[C_CROSS]), (1, 2))
        _bs_step(eta, cmd, cross, dt, moving, tau, sat, carray(_bs_rows(c[C_ROWS]), (1,)))
    elif kind == 2:
        ws = carray(_f8(c[C_WS]), (1, 4))
        _wpi_step(eta, ws, cmd, dt, moving, tau, sat, carray(_wpi_rows(c[C_ROWS]), (1,)))
    else:
        _vpi_step(eta, cmd, dt, moving, tau, sat, carray(_vpi_rows(c[C_ROWS]), (1,)))
    if _split_each(tau, moving, state, lay, floats[1], status) > 0:
        c[C_FAILED] = 1  # a refused torque: the plant steps it no more
    elif c[C_FAILED] == 0:
        _set_state(m, d, c[C_STATE] + 8 * lay[_L_CTRL], c[C_SPEC_CTRL])
    if c[C_EST] != 0:
        words = carray(_u8(d), (c[C_SENS_W] + 1,))
        imu = carray(_f8(words[c[C_SENS_W]]), (1, c[C_NSENS]))
        ws = carray(_f8(c[C_WS]), (1, 4))
        rows = carray(_est_rows(c[C_EST_ROWS]), (1,))
        _est_measure(imu, c[C_EST_COL], ws, tau, dt, moving, rows)
    count_saturated(carray(_i8(c[C_SAT_STEPS]), (1,)), sat)


@functools.cache
def compiled() -> tuple[object, int]:
    """The compiled callback and its address (compiled, or loaded from the cache, at the first
    native tick of the process; kept alive here)."""

    @native_callback(types.void(types.uintp, types.uintp))
    def control(m, d):  # type: ignore[no-untyped-def]
        slot = carray(_i8(_slot_address()), (1,))
        if slot[0] == 0:
            return
        c = carray(_i8(slot[0]), (C_SIZE,))
        if _pthread_self() != np.uint64(c[C_THREAD]):
            return
        _control(m, d, c)

    return control, int(control.address)


# ---------------------------------------------------------------------------- mjData's fields


def _warning_offset(d: mujoco.MjData) -> int:
    """The byte offset in ``mjData`` of its warning counters ((lastinfo, number) int pairs)."""
    return d.warning.number.ctypes.data - d._address - 4


def _pointer_words(d: mujoco.MjData, names: tuple[str, ...], limit: int = 4096) -> list[int]:
    """The words of ``mjData`` (8 bytes each) that hold the pointers of the fields ``names``,
    found by reading the struct word by word from its warning counters on (its array pointers
    come after them, in the order MuJoCo allocates the arrays), until every field was passed:
    nothing past the struct is read. Of a run of words at one address (empty fields before a
    field share its address) the last is the field itself. -1 where a field was not found."""
    want = {int(getattr(d, n).ctypes.data): n for n in names}
    found = dict.fromkeys(names, -1)
    w = _warning_offset(d) // 8
    left = set(want)
    last = -1
    for k in range(w, w + limit):
        v = ctypes.c_uint64.from_address(d._address + 8 * k).value
        if v in want:
            found[want[v]] = k
            left.discard(v)
        elif last in want and not left:
            break  # past the last field's run of words
        last = v
    return [found[n] for n in names]


def data_offsets(model: mujoco.MjModel) -> tuple[int, int, int]:
    """(xmat word, sensordata word, warning byte offset) of ``mjData`` for this model, found the
    same way in two MjData of the model.

    Raises:
        SimulationError: a field was not found the same way in both (a MuJoCo whose mjData this
            module does not know), or the model has no sensor.
    """
    if model.nsensordata == 0:
        raise SimulationError("native ticks: the model has no sensor")
    a, b = mujoco.MjData(model), mujoco.MjData(model)
    names = ("xmat", "sensordata")
    wa, wb = _pointer_words(a, names), _pointer_words(b, names)
    for name, ka, kb in zip(names, wa, wb, strict=True):
        if ka < 0 or ka != kb:
            raise SimulationError(f"native ticks: mjData's {name} pointer was not found")
    if _warning_offset(a) != _warning_offset(b) or _warning_offset(a) % 4:
        raise SimulationError("native ticks: mjData's warning counters were not found")
    return wa[0], wa[1], _warning_offset(a)
