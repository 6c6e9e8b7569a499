"""Validation of user arguments with errors that name the argument, and the memory limit.

Every public function converts its arguments here (or in the Rust bindings), so that a bad value
raises :class:`gfimu.GfimuError` (a wrong Python type may raise ``TypeError``) and nothing else:
integers out of range, numbers that overflow a float, sizes that would not fit in memory.
Numbers in messages are printed with ``%g`` (:func:`shown`), never as 70-digit integers.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import re
import warnings
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING

import numpy as np

from gfimu import _core
from gfimu._core import GfimuError

if TYPE_CHECKING:
    from gfimu.layout import Layout

#: Largest count (samples, layouts, iterations, ...) any function accepts: what fits a signed
#: 64-bit integer.
MAX_COUNT = 2**63 - 1
#: Seeds are unsigned 64-bit integers.
MAX_SEED = 2**64 - 1

_GIB = 2**30
#: The memory limit when physical memory cannot be determined.
FALLBACK_MEMORY_LIMIT = 8 * _GIB


def shown(value: object, *, _depth: int = 0) -> str:
    """``value`` for an error message: numbers in ``%g`` form (in lists and tuples too), long
    text cut to 60 characters."""
    if isinstance(value, bool):
        return repr(value)
    if isinstance(value, int | np.integer):
        v = int(value)
        if abs(v) < 10**15:
            return str(v)
        digits = str(abs(v))
        mantissa = f"{digits[0]}.{digits[1:6]}".rstrip("0").rstrip(".")
        return f"{'-' if v < 0 else ''}{mantissa}e+{len(digits) - 1:02d}"
    if isinstance(value, float | np.floating):
        return f"{float(value):g}"
    if isinstance(value, list | tuple):
        # Each number as above (a 300-digit integer inside a pair is abbreviated too), the
        # first few items of a long or deep one.
        if _depth > 2:
            return "[...]" if isinstance(value, list) else "(...)"
        items = [shown(v, _depth=_depth + 1) for v in value[:6]] + (["..."] if len(value) > 6 else [])
        text = ", ".join(items) + ("," if isinstance(value, tuple) and len(value) == 1 else "")
        text = f"[{text}]" if isinstance(value, list) else f"({text})"
    else:
        try:
            text = repr(value)
        except Exception:  # a value too deep or too odd to print
            return f"a {type(value).__name__}"
    return text if len(text) <= 60 else text[:57] + "..."


def as_float_array(value: object, name: str, *, ndim: int | None = None) -> np.ndarray:
    """``value`` as a float64 ndarray (a copy only when needed; never written to).

    Raises
    ------
    GfimuError
        If ``value`` is not a rectangular array of real numbers, or has the wrong ``ndim``.
    """
    try:
        arr = np.asarray(value)
    except Exception as exc:  # whatever the object raises, the argument is bad
        raise GfimuError(f"{name} cannot be read as an array of numbers ({type(exc).__name__})") from exc
    if arr.dtype.kind not in "iuf":
        raise GfimuError(f"{name} must hold real numbers, got an array of dtype {arr.dtype}")
    if ndim is not None and arr.ndim != ndim:
        raise GfimuError(f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    if arr.dtype != np.float64:
        check_memory(name, arr.size * 8.0, f"a float64 copy of its {shown(arr.size)} values")
        arr = arr.astype(np.float64)
    return arr


def contiguous(arr: np.ndarray, name: str) -> np.ndarray:
    """``arr`` as a C-contiguous float64 array; the copy (of a strided or broadcast array) is
    checked against the memory limit first."""
    if arr.dtype == np.float64 and arr.flags.c_contiguous:
        return arr
    check_memory(name, arr.size * 8.0, f"a contiguous copy of its {shown(arr.size)} values")
    return np.ascontiguousarray(arr, dtype=np.float64)


def as_real(value: object, name: str, *, what: str = "a number") -> float:
    """``value`` as a float (any real number, inf and NaN included)."""
    if isinstance(value, str | bytes):
        raise GfimuError(f"{name} must be {what}, got {shown(value)}")
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 2**1023:
        raise GfimuError(f"{name} = {shown(value)} is beyond the range of a float")
    try:
        return float(value)  # type: ignore[arg-type]
    except Exception as exc:  # whatever the object raises, the argument is bad
        raise GfimuError(f"{name} must be {what}, got {shown(value)}") from exc


def as_finite(value: object, name: str) -> float:
    """``value`` as a finite float."""
    v = as_real(value, name)
    if not math.isfinite(v):
        raise GfimuError(f"{name} must be finite, got {shown(v)}")
    return v


def as_positive(value: object, name: str) -> float:
    """``value`` as a positive, finite float."""
    v = as_real(value, name, what="a positive number")
    if not (math.isfinite(v) and v > 0.0):
        raise GfimuError(f"{name} must be positive and finite, got {shown(v)}")
    return v


def as_int(value: object, name: str, *, minimum: int = 0, maximum: int = MAX_COUNT) -> int:
    """``value`` as an integer in ``[minimum, maximum]`` (a Python or numpy integer; no bool)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise GfimuError(f"{name} must be an integer, got {shown(value)}")
    v = int(value)
    if not minimum <= v <= maximum:
        hi = "2**63" if maximum == MAX_COUNT else "2**64" if maximum == MAX_SEED else shown(maximum + 1)
        raise GfimuError(f"{name} must be an integer in [{minimum}, {hi}), got {shown(v)}")
    return v


def as_bool(value: object, name: str) -> bool:
    """``value`` as a bool: True, False (or a numpy bool); nothing else."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    raise GfimuError(f"{name} must be True or False, got {shown(value)}")


def as_text(value: object, name: str) -> str:
    """``value`` as a string."""
    if not isinstance(value, str):
        raise GfimuError(f"{name} must be a string, got {shown(value)}")
    return value


def as_choice(value: object, name: str, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of the strings ``choices``."""
    if not (isinstance(value, str) and value in choices):
        raise GfimuError(f"{name} must be one of {', '.join(map(repr, choices))}, got {shown(value)}")
    return value


def as_path(value: object, name: str) -> str | os.PathLike[str]:
    """``value`` as a file path (a non-empty string or a path-like object, without NUL bytes)."""
    text = value if isinstance(value, str) else None
    if isinstance(value, os.PathLike):
        fs = os.fspath(value)
        text = fs if isinstance(fs, str) else None
    if not text:
        raise GfimuError(f"{name} must be a file path, got {shown(value)}")
    if "\0" in text:
        raise GfimuError(f"{name} must be a file path without NUL bytes, got {shown(text)}")
    return value  # type: ignore[return-value]


def as_count(value: object, name: str) -> int:
    """A positive count (samples, layouts, ...), below 2**63."""
    return as_int(value, name, minimum=1)


def as_seed(value: object, name: str = "seed") -> int:
    """A seed: an integer in [0, 2**64)."""
    return as_int(value, name, minimum=0, maximum=MAX_SEED)


def frozen(arr: object, dtype: type | None = np.float64) -> np.ndarray:
    """A read-only copy of ``arr`` (as ``dtype``; ``None`` keeps its own): a view of a read-only
    array, so that ``setflags`` cannot make it writeable again."""
    base = np.array(arr, dtype=dtype, copy=True)
    base.setflags(write=False)
    return base.view()


def thawed(value: object) -> object:
    """Plain dicts for the read-only mappings of a frozen object's fields (tables in tuples
    too), so that it can be pickled; everything else as it is."""
    if isinstance(value, Mapping):
        return {k: thawed(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return tuple(thawed(v) for v in value)
    return value


def rebuilt(cls: type, fields: dict[str, object]) -> object:
    """``cls(**fields)``: how a pickled frozen dataclass is made again (validated anew)."""
    return cls(**fields)


def reduced(obj: object) -> tuple[object, tuple[type, dict[str, object]]]:
    """The ``__reduce__`` of a frozen dataclass whose fields are its constructor's arguments:
    pickling and copying rebuild it through the constructor."""
    fields = {f.name: thawed(getattr(obj, f.name)) for f in dataclasses.fields(obj)}  # type: ignore[arg-type]
    return rebuilt, (type(obj), fields)


@contextlib.contextmanager
def named_as_passed(**names: str) -> Iterator[None]:
    """Errors of the core calls inside name the arguments as the public function calls them:
    ``names`` maps the core's name of an argument to the public one (``accel_sigma="accel_sd"``)."""
    try:
        yield
    except GfimuError as exc:
        text = str(exc)
        for core, public in names.items():
            text = re.sub(rf"\b{core}\b", public, text)
        if text == str(exc):
            raise
        raise GfimuError(text) from None


# -- arguments shared by many functions ------------------------------------------------------


def as_layout(value: object, name: str = "layout") -> Layout:
    """``value`` if it is a :class:`gfimu.Layout`."""
    from gfimu.layout import Layout

    if not isinstance(value, Layout):
        raise GfimuError(f"{name} must be a gfimu.Layout, got {type(value).__name__}")
    return value


def as_vector3(value: object, name: str, *, unit: str = "") -> np.ndarray:
    """``value`` as 3 finite numbers, a (3,) float64 array."""
    arr = as_float_array(value, name)
    if arr.shape != (3,):
        raise GfimuError(f"{name} must be 3 numbers{f' ({unit})' if unit else ''}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GfimuError(f"{name} must be finite, got {shown(arr.tolist())}")
    return np.ascontiguousarray(arr)


def as_samples(value: object, n: int, name: str = "y", *, one_sample: bool = True) -> tuple[np.ndarray, bool]:
    """Samples of ``n`` channels as a C-contiguous (samples, n) float64 array, and whether
    ``value`` was a single sample (an (n,) array, accepted when ``one_sample``)."""
    arr = as_float_array(value, name)
    if not one_sample and arr.ndim != 2:
        raise GfimuError(f"{name} must be 2-dimensional, (n, {n}) samples, got shape {arr.shape}")
    single = arr.ndim == 1
    rows = arr[None, :] if single else arr
    if rows.ndim != 2 or rows.shape[1] != n:
        alt = f" (or ({n},) for one sample)" if one_sample else ""
        raise GfimuError(
            f"{name} must have one column per accelerometer (N = {n}): shape (n, {n}){alt}, got {arr.shape}"
        )
    return contiguous(rows, name), single


def as_each(
    value: object,
    n: int,
    name: str,
    *,
    of: str = "sensor",
    unit: str = "",
    zero: bool = False,
    inf: bool = False,
    bounds: tuple[float, float] | None = None,
    why: str = "",
) -> np.ndarray:
    """A number for all or one per ``of`` (sensor, gyro axis), as an (n,) float64 array.

    Each value must be positive (``zero``: or 0) and finite (``inf``: or ``inf``), and within
    ``bounds`` when given (``why`` says why, in the message). Noise sds, ranges and weights of
    every estimator and bound go through here.
    """
    arr = as_float_array(value, name)
    if arr.ndim == 0 or arr.shape == (1,):
        arr = np.full(n, float(arr.reshape(-1)[0]))
    if arr.shape != (n,):
        raise GfimuError(f"{name} must be a number or one value per {of} ({n}), got shape {arr.shape}")
    ok = (arr >= 0 if zero else arr > 0) & (np.isfinite(arr) | (inf & (arr > 0)))
    units = f" ({unit})" if unit else ""
    if not np.all(ok):
        k = int(np.flatnonzero(~ok)[0])
        want = ("non-negative" if zero else "positive") + ("" if inf else " and finite")
        raise GfimuError(f"{name} must be {want}{units}, got {shown(arr[k])} for {of} {k}")
    if bounds is not None:
        lo, hi = bounds
        out = (arr < lo) | (arr > hi)
        if np.any(out):
            k = int(np.flatnonzero(out)[0])
            reason = f" ({why})" if why else ""
            raise GfimuError(
                f"{name} must be between {lo:g} and {hi:g}{units}{reason}, got {shown(arr[k])} for {of} {k}"
            )
    return np.ascontiguousarray(arr)


# -- the memory limit ------------------------------------------------------------------------


def _physical_memory() -> int | None:
    try:
        pages, size = os.sysconf("SC_PHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None
    return int(pages * size) if pages > 0 and size > 0 else None


def default_memory_limit() -> int:
    """Half of the physical memory (8 GiB where it cannot be determined).

    One call that needs more than half of the machine's memory, on top of its inputs and of
    everything else running, would most likely end in swapping or in the out-of-memory killer;
    asking for that much is far more often a typo (``10**12`` samples) than an intent. Raise the
    limit with :func:`set_memory_limit` or ``GFIMU_MEMORY_LIMIT`` when it is one.
    """
    mem = _physical_memory()
    return FALLBACK_MEMORY_LIMIT if mem is None else max(mem // 2, 1)


_UNITS = {"": 1, "b": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40, "p": 2**50}


def parse_bytes(text: str) -> int:
    """``"8G"``, ``"512 MiB"``, ``"1e9"`` or ``"4096"`` as bytes (binary prefixes)."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtTpP]?)(?:i?[bB])?\s*", text)
    if m is None:
        raise GfimuError(f"a memory size must be a number of bytes such as 8G or 512M, got {text!r}")
    value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not (math.isfinite(value) and 1 <= value <= MAX_COUNT):
        raise GfimuError(f"a memory size must be between 1 byte and 2**63 bytes, got {text!r}")
    return int(value)


def set_memory_limit(limit: int | str | None) -> None:
    """Set how much memory one call may allocate for what its arguments ask for.

    A call whose arguments would need more (for its copies, work arrays and results) raises
    :class:`GfimuError` naming the argument and the memory it would need, before allocating.

    Parameters
    ----------
    limit : int, str or None
        Bytes (an integer, or text such as ``"16G"``), or None for the default
        (:func:`default_memory_limit`: half of the physical memory). The environment variable
        ``GFIMU_MEMORY_LIMIT`` sets it at import.
    """
    if limit is None:
        value = default_memory_limit()
    elif isinstance(limit, str):
        try:
            value = parse_bytes(limit)
        except GfimuError as exc:
            raise GfimuError(f"limit: {exc}") from None
    else:
        value = as_int(limit, "limit", minimum=1)
    _core.set_memory_limit(value)


def memory_limit() -> int:
    """The memory limit in bytes (see :func:`set_memory_limit`)."""
    return int(_core.memory_limit())


def check_memory(argument: str, nbytes: float, what: str) -> None:
    """:class:`GfimuError` naming ``argument`` when ``nbytes`` (for ``what``) is above the limit."""
    limit = memory_limit()
    if not nbytes <= limit:
        raise GfimuError(
            f"{argument}: {what} would need {_bytes_text(nbytes)} of memory, more than the limit of "
            f"{_bytes_text(limit)} (raise it with gfimu.set_memory_limit or the GFIMU_MEMORY_LIMIT "
            "environment variable)"
        )


def _bytes_text(nbytes: float) -> str:
    v, unit = float(nbytes), 0
    names = ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB")
    while v >= 1024 and unit + 1 < len(names):
        v /= 1024
        unit += 1
    return f"{nbytes:g} bytes" if unit == 0 else f"{v:.1f} {names[unit]} ({float(nbytes):g} bytes)"


def _init_memory_limit() -> None:
    text = os.environ.get("GFIMU_MEMORY_LIMIT")
    if text:
        try:
            _core.set_memory_limit(parse_bytes(text))
            return
        except GfimuError as exc:
            warnings.warn(f"GFIMU_MEMORY_LIMIT ignored: {exc}", RuntimeWarning, stacklevel=2)
    _core.set_memory_limit(default_memory_limit())


_init_memory_limit()
