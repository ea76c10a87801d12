"""Argument checks shared by the control laws: one message style, one typed error.

Each returns the checked value (a float, or a float array) and raises
``controllers.errors.ControllerError`` naming the argument otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from controllers.errors import ControllerError


def finite(name: str, value: object) -> float:
    """``value`` as a finite float."""
    if isinstance(value, bool):
        raise ControllerError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ControllerError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ControllerError(f"{name} must be finite, got {v!r}")
    return v


def positive(name: str, value: object) -> float:
    """``value`` as a finite float > 0."""
    v = finite(name, value)
    if v <= 0.0:
        raise ControllerError(f"{name} must be > 0, got {v!r}")
    return v


def nonnegative(name: str, value: object) -> float:
    """``value`` as a finite float >= 0."""
    v = finite(name, value)
    if v < 0.0:
        raise ControllerError(f"{name} must be >= 0, got {v!r}")
    return v


def vector(name: str, value: Sequence[float] | np.ndarray, n: int) -> np.ndarray:
    """``value`` as a finite float array of shape (n,)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ControllerError(f"{name} must be {n} numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise ControllerError(f"{name} must have shape ({n},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ControllerError(f"{name} must be finite, got {arr.tolist()}")
    return arr
