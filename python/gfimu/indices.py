"""Placement indices (the paper's Section 4): extended DOPs, condition number, and Hanson's.

For H (N x m, the unknown columns; m = 12 for a GF-IMU):

* ``covariance = pinv(H^T H)`` (Eq. 76): the covariance of the least-squares estimate of the
  unknown variables for unit accelerometer noise; multiply by ``accel_sd**2`` for noise of sd
  ``accel_sd``.
* ``wdot_dop = sqrt(var(wdot_x) + var(wdot_y) + var(wdot_z))`` (Eq. 77), and likewise
  ``sq1_dop`` (Eq. 78), ``sq2_dop`` (Eq. 79), ``f_dop`` (Eq. 80); with gyros only the unknown
  members count (Eqs. 82-84) and a group with none is ``None``.
* ``cond = s_max / s_min`` over the min(N, m) singular values of H, ``inf`` when
  ``s_min <= max(N, m) eps s_max`` (Eq. 81).
* A variable whose column of H is zero gets variance 0 and is not identifiable.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gfimu import _core, _display
from gfimu._arrays import as_float_array, as_layout, shown
from gfimu._core import GfimuError
from gfimu._deprecation import legacy_arguments
from gfimu._files import checked_path, writing
from gfimu.layout import Layout
from gfimu.model import GROUPS, VARIABLES, canonical_gyro_axes

__all__ = [
    "INDEX_NAMES",
    "HansonIndices",
    "Indices",
    "IndicesBatch",
    "hanson_indices",
    "indices",
    "indices_batch",
]


@dataclass(frozen=True)
class Indices:
    """Extended placement indices of one layout.

    Attributes
    ----------
    wdot_dop, sq1_dop, sq2_dop : float or None
        Group DOPs (rad/s^2 or rad^2/s^2 per m/s^2 of accelerometer noise); ``None`` when the
        gyros leave no variable of the group unknown.
    f_dop : float
        DOP of the specific force at the origin (dimensionless).
    cond : float
        Condition number of H over its unknown columns (``inf`` when rank deficient).
    rank : int
        Numerical rank of H over the unknown columns.
    variables : tuple of str
        The unknown variables, in :data:`gfimu.VARIABLES` order.
    covariance : (m, m) ndarray
        ``pinv(H^T H)`` over ``variables`` for unit noise.
    identifiable : (m,) ndarray of bool
        Whether the layout determines each variable of ``variables``.
    gyro_axes : str
        The gyro axes the indices were computed for.
    """

    wdot_dop: float | None
    sq1_dop: float | None
    sq2_dop: float | None
    f_dop: float
    cond: float
    rank: int
    variables: tuple[str, ...] = field(repr=False)
    covariance: np.ndarray = field(repr=False)
    identifiable: np.ndarray = field(repr=False)
    gyro_axes: str = ""

    @property
    def std(self) -> np.ndarray:
        """(m,) per-variable standard deviation for unit noise (the per-axis DOP)."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    def dop(self, group: str) -> float | None:
        """DOP of ``group`` ("wdot", "sq1", "sq2" or "f")."""
        if group not in GROUPS:
            raise GfimuError(f"group must be one of {', '.join(GROUPS)}, got {shown(group)}")
        return getattr(self, f"{group}_dop")

    def __str__(self) -> str:
        gyro = f"gyros on {self.gyro_axes}" if self.gyro_axes else "no gyros"
        lines = [
            f"extended placement indices ({gyro}): rank {self.rank} of {len(self.variables)}, "
            f"cond {_display.num(self.cond)}"
        ]
        rows = []
        for group in GROUPS:
            value = self.dop(group)
            shown = "-" if value is None or value == 0 else _display.num(value)
            why = (
                "gyro-measured"
                if value is None
                else "not sensed"
                if value == 0
                else _display.GROUP_UNITS[group]
            )
            rows.append([f"{group}_dop", shown, why])
        lines.append(_display.table(["group", "DOP", "unit (per m/s^2 of noise)"], rows, left=(0, -1)))
        cells = []
        for v, sd, ok in zip(self.variables, self.std, self.identifiable, strict=True):
            cells.append(f"{v} {_display.num(sd) if sd > 0 else '-'}{'' if ok or sd == 0 else '*'}")
        lines.append("per-variable std for unit noise (* not identifiable, - not sensed):")
        lines += ["  " + "  ".join(cells[i : i + 6]) for i in range(0, len(cells), 6)]
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (``inf`` becomes the string "inf")."""
        return {
            "gyro_axes": self.gyro_axes,
            "wdot_dop": self.wdot_dop,
            "sq1_dop": self.sq1_dop,
            "sq2_dop": self.sq2_dop,
            "f_dop": self.f_dop,
            "cond": _json_float(self.cond),
            "rank": self.rank,
            "variables": list(self.variables),
            "std": dict(zip(self.variables, (float(v) for v in self.std), strict=True)),
            "identifiable": [v for v, ok in zip(self.variables, self.identifiable, strict=True) if ok],
        }


@dataclass(frozen=True)
class HansonIndices:
    """Hanson's (2005) indices on J = [(r x d)^T, d^T] (the paper's Eqs. 71-72).

    They ignore the quadratic (centripetal) terms, which is what the paper's Section 5 criticises.
    """

    wdot_dop: float
    f_dop: float
    cond: float
    rank: int

    def __str__(self) -> str:
        return (
            f"Hanson's indices on J: rank {self.rank} of 6, cond {_display.num(self.cond)}\n"
            f"  wdot_dop {_display.num(self.wdot_dop)} rad/s^2, f_dop {_display.num(self.f_dop)} m/s^2 "
            "(per m/s^2 of noise)"
        )

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready summary."""
        return {
            "wdot_dop": self.wdot_dop,
            "f_dop": self.f_dop,
            "cond": _json_float(self.cond),
            "rank": self.rank,
        }


#: The indices of every batch of layouts (:class:`IndicesBatch`), in column order.
INDEX_NAMES: tuple[str, ...] = ("wdot_dop", "sq1_dop", "sq2_dop", "f_dop", "gdop", "cond", "rank")


@dataclass(frozen=True)
class IndicesBatch:
    """Indices of B layouts (:func:`indices_batch`, and the sweeps of :mod:`gfimu.design`).

    Attributes
    ----------
    wdot_dop, sq1_dop, sq2_dop, f_dop : (B,) ndarray
        Group DOPs per m/s^2 of accelerometer noise, as in :class:`Indices`; NaN where the gyros
        leave no variable of the group unknown.
    gdop : (B,) ndarray
        ``sqrt(trace pinv(H^T H))`` over the unknown variables.
    cond : (B,) ndarray
    rank : (B,) ndarray of int
    variances : (B, m) ndarray or None
        Diagonal of ``pinv(H^T H)`` over ``variables`` (from :func:`indices_batch`; None from
        the sweeps, which score in the core without it).
    identifiable : (B, m) ndarray of bool or None
        Whether each layout determines each variable (as ``variances``).
    variables : tuple of str or None
        The unknown variables, in :data:`gfimu.VARIABLES` order (as ``variances``).
    gyro_axes : str or None
        The gyro axes of every layout; None for a sweep that used each layout's own.
    """

    wdot_dop: np.ndarray
    sq1_dop: np.ndarray
    sq2_dop: np.ndarray
    f_dop: np.ndarray
    gdop: np.ndarray
    cond: np.ndarray
    rank: np.ndarray
    variances: np.ndarray | None = field(default=None, repr=False)
    identifiable: np.ndarray | None = field(default=None, repr=False)
    variables: tuple[str, ...] | None = field(default=None, repr=False)
    gyro_axes: str | None = ""

    def __len__(self) -> int:
        return int(self.cond.shape[0])

    def __repr__(self) -> str:
        return f"IndicesBatch({len(self)} layouts, gyro_axes={self.gyro_axes!r})"

    def __str__(self) -> str:
        rows = []
        for group in GROUPS:
            rows.append([f"{group}_dop", *_display.percentiles(self.dop(group)), _display.GROUP_UNITS[group]])
        rows.append(["gdop", *_display.percentiles(self.gdop), "(mixed)"])
        rows.append(["cond", *_display.percentiles(self.cond), ""])
        ranks = np.bincount(np.asarray(self.rank, dtype=np.int64))
        gyro = (
            "each layout's gyro axes"
            if self.gyro_axes is None
            else f"gyros on {self.gyro_axes}"
            if self.gyro_axes
            else "no gyros"
        )
        return "\n".join(
            [
                f"indices of {len(self)} layouts ({gyro}):",
                _display.table(
                    ["index", "p5", "p50", "p95", "unit (per m/s^2 of noise)"], rows, left=(0, -1)
                ),
                "  rank counts: " + ", ".join(f"{r}: {c}" for r, c in enumerate(ranks) if c),
            ]
        )

    def dop(self, group: str) -> np.ndarray:
        """(B,) DOPs of ``group`` ("wdot", "sq1", "sq2" or "f")."""
        if group not in GROUPS:
            raise GfimuError(f"group must be one of {', '.join(GROUPS)}, got {shown(group)}")
        return getattr(self, f"{group}_dop")

    def as_arrays(self) -> dict[str, np.ndarray]:
        """Name of :data:`INDEX_NAMES` -> (B,) array."""
        return {n: getattr(self, n) for n in INDEX_NAMES}

    def percentiles(self, q: Sequence[float] = (5, 50, 95)) -> dict[str, np.ndarray]:
        """Per index of :data:`INDEX_NAMES`, the given percentiles over the finite values (NaN
        where there are none). ``q`` in [0, 100]."""
        qs = as_float_array(q, "q")
        if qs.ndim > 1 or qs.size == 0 or not np.all((qs >= 0) & (qs <= 100)):
            raise GfimuError(f"q must be percentiles in [0, 100], got {shown(qs.tolist())}")
        out = {}
        for n in INDEX_NAMES:
            v = np.asarray(getattr(self, n), dtype=float)
            v = v[np.isfinite(v)]
            out[n] = np.percentile(v, qs) if v.size else np.full(qs.shape, np.nan)
        return out

    def to_csv(self, path: str | Path) -> None:
        """Write one row per layout, the columns of :data:`INDEX_NAMES`."""
        _write_csv(path, self.as_arrays())


def _write_csv(path: str | Path, columns: Mapping[str, np.ndarray]) -> None:
    """A CSV file of equal-length columns, a header of their names, numbers in full precision."""
    p = checked_path(path)
    with writing(p), p.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(list(columns))
        for row in zip(*columns.values(), strict=True):
            w.writerow([repr(v.item()) if isinstance(v, np.generic) else v for v in row])


def _batch_from_core(r: _core.BatchIndices, **extra: Any) -> IndicesBatch:
    """An :class:`IndicesBatch` from the core's scores of many layouts (``dops`` (4, B),
    ``gdop``, ``cond``, ``rank``); ``extra`` are its other fields."""
    groups = {f"{g}_dop": r.dops[i] for i, g in enumerate(GROUPS)}
    return _batch_from_columns({**groups, "gdop": r.gdop, "cond": r.cond, "rank": r.rank}, **extra)


def _batch_from_columns(columns: Mapping[str, np.ndarray], **extra: Any) -> IndicesBatch:
    """An :class:`IndicesBatch` of the :data:`INDEX_NAMES` columns (rank as integers); ``extra``
    are its other fields."""
    c = columns
    return IndicesBatch(
        wdot_dop=c["wdot_dop"],
        sq1_dop=c["sq1_dop"],
        sq2_dop=c["sq2_dop"],
        f_dop=c["f_dop"],
        gdop=c["gdop"],
        cond=c["cond"],
        rank=np.asarray(c["rank"]).astype(np.int64),
        **extra,
    )


def _concat_batches(parts: Sequence[IndicesBatch], gyro_axes: str | None) -> IndicesBatch:
    """The batches of ``parts`` one after another (their :data:`INDEX_NAMES` columns)."""
    columns = {n: np.concatenate([getattr(p, n) for p in parts]) for n in INDEX_NAMES}
    return _batch_from_columns(columns, gyro_axes=gyro_axes)


def _json_float(v: float) -> float | str:
    return v if math.isfinite(v) else ("inf" if v > 0 else "nan")


@legacy_arguments(old_order=("layout", "gyro_axes"))
def indices(layout: Layout, *, gyro_axes: str = "") -> Indices:
    """Extended placement indices of ``layout`` with gyros on ``gyro_axes``.

    Parameters
    ----------
    layout : Layout
    gyro_axes : str, default ""
        Axes measured by gyroscopes (GR-IMU), e.g. ``"yz"``; ``""`` for a GF-IMU.

    Returns
    -------
    Indices

    Examples
    --------
    >>> import gfimu
    >>> ix = gfimu.indices(gfimu.presets.get("tan2001"))
    >>> round(ix.sq1_dop, 4), ix.rank
    (2.1213, 9)
    """
    lay = as_layout(layout)
    g = canonical_gyro_axes(gyro_axes)
    d = _core.layout_indices(lay.positions, lay.directions, g)
    return Indices(
        wdot_dop=d.wdot_dop,
        sq1_dop=d.sq1_dop,
        sq2_dop=d.sq2_dop,
        f_dop=d.f_dop,
        cond=d.cond,
        rank=d.rank,
        variables=tuple(VARIABLES[i] for i in d.unknowns),
        covariance=d.covariance,
        identifiable=d.identifiable,
        gyro_axes=g,
    )


def hanson_indices(layout: Layout) -> HansonIndices:
    """Hanson's indices of ``layout`` (wdot_dop, f_dop, cond, rank of J)."""
    lay = as_layout(layout)
    d = _core.layout_hanson_indices(lay.positions, lay.directions)
    return HansonIndices(wdot_dop=d.wdot_dop, f_dop=d.f_dop, cond=d.cond, rank=d.rank)


@legacy_arguments(old_order=("positions", "directions", "gyro_axes"))
def indices_batch(positions: object, directions: object, *, gyro_axes: str = "") -> IndicesBatch:
    """Indices of many layouts at once, evaluated in the Rust core without the GIL.

    Parameters
    ----------
    positions : (B, N, 3) array_like
        Sensor positions of B layouts of N sensors each, m.
    directions : (B, N, 3) or (N, 3) array_like
        Sensing directions (normalised); an (N, 3) array is shared by every layout.
    gyro_axes : str, default ""

    Returns
    -------
    IndicesBatch
        With ``variances``, ``identifiable`` and ``variables``.

    Raises
    ------
    GfimuError
        For wrong shapes or dtypes, and for invalid sensors (the message names the layout and
        sensor).
    """
    p = as_float_array(positions, "positions", ndim=3)
    d = as_float_array(directions, "directions")
    if d.ndim == 2 and p.shape[1:] == d.shape:
        d = np.broadcast_to(d, p.shape)
    g = canonical_gyro_axes(gyro_axes)
    r = _core.batch_indices(p, d, g)
    return _batch_from_core(
        r,
        variances=r.variances,
        identifiable=r.identifiable,
        variables=tuple(VARIABLES[i] for i in r.unknowns),
        gyro_axes=g,
    )
