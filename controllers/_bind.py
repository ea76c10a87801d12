"""``bind_kernel``: a kernel call with its arguments bound, for a call made every physics step.

A numba dispatcher resolves the types of its arguments on every call (about 40 ns per argument,
0.3 us of a torque layer's 0.9 us at N = 1, measured in ``benchmarks/bench_law.py``).
``Dispatcher.compile(signature)`` returns the compiled entry point for one signature (compiling
it, or loading it from the cache, if needed); binding that entry point to arrays whose types were
checked once skips the per-call resolution. The arrays must keep their shape and dtype (the
callers bind arrays they checked and own for the run).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

from ._jit import numba

__all__ = ["bind_kernel"]


def bind_kernel(
    fn: Callable[..., object], *args: object, given: tuple[object, ...] = ()
) -> Callable[..., object]:
    """``fn(*args)`` as a call without arguments, through the entry point compiled for the types
    of ``args`` (plain ``functools.partial`` when JIT is disabled). Nothing is run.

    With ``given`` (example values), the call takes that many more arguments after ``args``, of
    the example values' types (an int64 counter, a bool array of the bound arrays' length): the
    caller passes values of exactly those types, as it would bind them."""
    compile_sig = getattr(fn, "compile", None)
    if compile_sig is None:  # NUMBA_DISABLE_JIT=1: a plain Python function
        return functools.partial(fn, *args)
    sig = tuple(numba.typeof(a) for a in (*args, *given))
    return functools.partial(compile_sig(sig), *args)
