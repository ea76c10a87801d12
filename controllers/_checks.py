"""Argument checks shared by the control laws: one message style, one typed error.

Each returns the checked value (a float, or a float array) and raises ``error`` (default
``controllers.errors.ControllerError``) naming the argument otherwise; ``ssmr_mj`` passes its own
``InputError`` so that the plants share these checks without a second copy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from controllers.errors import ControllerError


def finite(name: str, value: object, error: type[Exception] = ControllerError) -> float:
    """``value`` as a finite float."""
    if isinstance(value, bool):
        raise error(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise error(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise error(f"{name} must be finite, got {v!r}")
    return v


def positive(name: str, value: object, error: type[Exception] = ControllerError) -> float:
    """``value`` as a finite float > 0."""
    v = finite(name, value, error)
    if v <= 0.0:
        raise error(f"{name} must be > 0, got {v!r}")
    return v


def nonnegative(name: str, value: object, error: type[Exception] = ControllerError) -> float:
    """``value`` as a finite float >= 0."""
    v = finite(name, value, error)
    if v < 0.0:
        raise error(f"{name} must be >= 0, got {v!r}")
    return v


def vector(
    name: str,
    value: Sequence[float] | np.ndarray,
    n: int,
    error: type[Exception] = ControllerError,
) -> np.ndarray:
    """``value`` as a finite float array of shape (n,)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} must be {n} numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise error(f"{name} must have shape ({n},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} must be finite, got {arr.tolist()}")
    return arr
