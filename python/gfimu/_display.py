"""Plain-text rendering shared by the ``__str__`` of the result classes: numbers with four
significant digits, vectors with units, small aligned tables (at most 100 columns)."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Iterable, Sequence

import numpy as np

#: Units of the groups of the 12 variables; a group DOP is the group's std in this unit per
#: m/s^2 of accelerometer noise.
GROUP_UNITS = {"wdot": "rad/s^2", "sq1": "rad^2/s^2", "sq2": "rad^2/s^2", "f": "m/s^2"}


def num(value: object, digits: int = 4) -> str:
    """``value`` with ``digits`` significant digits ("-" for None, "inf", "nan")."""
    if value is None:
        return "-"
    v = float(value)  # type: ignore[arg-type]
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.{digits}g}"


def vec(values: Iterable[object], unit: str = "", digits: int = 4) -> str:
    """``(1.2, -3.4, 5) rad/s``."""
    text = "(" + ", ".join(num(v, digits) for v in values) + ")"
    return f"{text} {unit}" if unit else text


def table(
    headers: Sequence[str], rows: Sequence[Sequence[str]], indent: str = "  ", left: Sequence[int] = (0,)
) -> str:
    """An aligned table: the columns in ``left`` (default the first) left-aligned, the others right."""
    cols = list(zip(headers, *rows, strict=True))
    widths = [max(len(str(c)) for c in col) for col in cols]
    first = {i % len(widths) for i in left}

    def line(cells: Sequence[str]) -> str:
        parts = [
            str(c).ljust(w) if i in first else str(c).rjust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        ]
        return (indent + "  ".join(parts)).rstrip()

    return "\n".join([line(headers), *(line(r) for r in rows)])


def wrapped(text: str, width: int = 100) -> str:
    """A one-line ``text`` (a repr) wrapped at ``width`` columns, continuation lines indented."""
    return textwrap.fill(
        text, width, subsequent_indent="    ", break_long_words=False, break_on_hyphens=False
    )


def percentiles(values: np.ndarray, q: Sequence[float] = (5, 50, 95)) -> list[str]:
    """The ``q`` percentiles of the finite ``values`` ("-" when there are none)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return ["-"] * len(q)
    return [num(x) for x in np.percentile(v, q)]


def sensor_table(positions: np.ndarray, directions: np.ndarray, names: Sequence[str], unit: str = "") -> str:
    """The sensors as a table: name, position (in ``unit``, "m" or "mm"; by default mm when every
    coordinate is below 1 m) and unit direction."""
    p = np.asarray(positions, dtype=float)
    if not unit:
        unit = "mm" if p.size == 0 or float(np.max(np.abs(p))) < 1.0 else "m"
    scale, digits = {"m": (1.0, 4), "mm": (1e3, 3)}[unit]
    rows = [
        [name, *(f"{scale * v:.{digits}f}" for v in r), *(f"{v:.4f}" for v in d)]
        for name, r, d in zip(names, p, np.asarray(directions, dtype=float), strict=True)
    ]
    headers = ["sensor", *(f"{a} ({unit})" for a in "xyz"), "d_x", "d_y", "d_z"]
    return table(headers, rows)
