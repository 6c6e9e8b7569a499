"""Conversion of user array-likes with errors that name the argument."""

from __future__ import annotations

import numpy as np

from gfimu._core import GfimuError


def as_float_array(value: object, name: str, *, ndim: int | None = None) -> np.ndarray:
    """``value`` as a float64 ndarray (a copy only when needed; never written to).

    Raises
    ------
    GfimuError
        If ``value`` is not a rectangular array of real numbers, or has the wrong ``ndim``.
    """
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError) as exc:
        raise GfimuError(f"{name} cannot be read as an array of numbers ({exc})") from None
    if arr.dtype.kind not in "iuf":
        raise GfimuError(f"{name} must hold real numbers, got an array of dtype {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)
    if ndim is not None and arr.ndim != ndim:
        raise GfimuError(f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    return arr


def as_positive(value: object, name: str) -> float:
    """``value`` as a positive, finite float."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise GfimuError(f"{name} must be a positive number, got {value!r}") from None
    if not (np.isfinite(v) and v > 0.0):
        raise GfimuError(f"{name} must be positive and finite, got {v}")
    return v


def frozen(arr: np.ndarray) -> np.ndarray:
    """A read-only copy of ``arr``."""
    out = np.array(arr, dtype=np.float64, copy=True)
    out.setflags(write=False)
    return out
