"""The one decorator for compiled kernels: ``kernel``, numba's ``njit`` with the project's settings.

Why compiled kernels (and numba): a law must be written once and give the same bits for one robot
and for N robots in a batch. Written over an array namespace, the N = 1 path would run on Python
floats (``math``) and the N > 1 path on numpy arrays; but numpy's SIMD ``tanh`` and ``exp`` differ
from libm's in the last bit for a fifth and a twentieth of their inputs on AVX-512 machines
(measured on numpy 2.4), and a closed loop on contact physics amplifies one ulp into a different
trajectory. A numba kernel is one compiled formulation: a robot's result is the same whether it
runs alone or in any lane of a batch, and the per-call overhead on one robot is far below numpy's
(~1 us against ~1 us per numpy operation).

Settings, and why:

- ``error_model="numpy"``: a division by zero gives inf/NaN instead of raising, so one robot's
  failure is a status code, not an exception that stops the batch;
- ``fastmath=False``: IEEE semantics, no reassociation or FMA contraction;
- ``cache=True``: compiled code is cached beside the module (or in numba's user cache), so only
  the first import after an install pays the compile;
- Intel SVML is disabled before numba is imported: vectorised math over a loop would make a
  robot's result depend on its position in the batch (lane vs. remainder).

``NUMBA_DISABLE_JIT=1`` runs every kernel as plain Python, for debugging.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")

import numba  # after the environment is set

__all__ = ["kernel"]


def kernel(fn=None, **options):
    """``numba.njit`` with cache, nogil, IEEE math and numpy's error model; as ``@kernel`` or
    ``@kernel(inline="always")``."""
    opts = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy", **options}
    if fn is None:
        return lambda f: numba.njit(**opts)(f)
    return numba.njit(**opts)(fn)
