"""Argument checks shared by the control laws: one message style, one typed error.

Each returns the checked value (a float, or a float array) and raises ``error`` (default
``controllers.errors.ControllerError``) naming the argument otherwise; ``ssmr_mj`` passes its own
``InputError`` so that the plants share these checks without a second copy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeVar

import numpy as np

from .errors import ControllerError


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


_F64 = np.dtype(np.float64)
T = TypeVar("T")


def batch_array(
    name: str,
    a: object,
    shape: tuple[int, ...],
    dtype: np.dtype | type = _F64,
    error: type[Exception] = ControllerError,
) -> np.ndarray:
    """``a`` if it is a C-contiguous numpy array of ``shape`` and ``dtype`` (a batch's argument,
    checked once per call: the fast path is four attribute tests)."""
    if type(a) is np.ndarray and a.shape == shape and a.dtype is dtype and a.flags.c_contiguous:
        return a
    dt = np.dtype(dtype)
    if not isinstance(a, np.ndarray):
        raise error(f"{name} must be a numpy array of shape {shape}, got {type(a).__name__}")
    if a.shape != shape:
        raise error(f"{name} must have shape {shape}, got {a.shape}")
    if a.dtype != dt:
        raise error(f"{name} must have dtype {dt}, got {a.dtype}")
    if not a.flags.c_contiguous:
        raise error(f"{name} must be C-contiguous")
    return a


def params_tuple(params: Sequence[T], cls: type[T], name: str = "params") -> tuple[T, ...]:
    """``params`` as a non-empty tuple of ``cls`` instances (a batch's per-robot parameters).

    Raises:
        ControllerError: empty, or an element of another type; the message names the element
            (``params[i]``) when there is more than one.
    """
    items = tuple(params)
    if not items:
        raise ControllerError(f"{name} must hold at least one {cls.__name__}")
    for i, p in enumerate(items):
        if not isinstance(p, cls):
            where = f"{name}[{i}]" if len(items) > 1 else name
            raise ControllerError(f"{where} must be {cls.__name__}, got {type(p).__name__}")
    return items


def readonly(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a`` (a batch's state shown to its callers)."""
    v = a.view()
    v.flags.writeable = False
    return v


def row_columns(row: np.dtype, *names: str) -> tuple[int, ...]:
    """The float64 column where each named field of the record ``row`` starts, then the row's
    width in columns: what a batch's (n, width) work array and its float views (state,
    parameters, diagnostics) are sliced by. The record must be packed float64 (every field
    float64 or an array of them, no gap), so that the float view and the record share columns.

    Raises:
        ControllerError: a field is not float64, the record has a gap, or a name is not a field.
    """
    width = 0
    for name in row.names or ():
        sub, offset = row.fields[name][:2]  # type: ignore[index]
        if sub.base != np.float64 or offset != 8 * width:
            raise ControllerError(f"record field {name!r} is not packed float64 at column {width}")
        width += sub.itemsize // 8
    if row.itemsize != 8 * width:
        raise ControllerError(f"record of {row.itemsize} bytes is not {width} float64 columns")
    missing = [n for n in names if n not in (row.names or ())]
    if missing:
        raise ControllerError(f"record has no field {missing[0]!r}")
    return (*(row.fields[n][1] // 8 for n in names), width)  # type: ignore[index]
