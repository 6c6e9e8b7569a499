"""Index sweeps over many candidate layouts, and mounting-tolerance analysis.

Jobs run through :func:`gfimu._executors.parallel_map`: a local process pool by default, the
calling process with ``executor="serial"``, or a Dask cluster with ``executor="dask"`` (a
``LocalCluster`` unless ``address`` names a scheduler). Random draws are split into fixed-size
chunks, each with its own seeded stream, so results do not depend on the executor or the number
of workers.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gfimu import _core, _display, presets
from gfimu._arrays import as_bool, as_count, as_layout, as_positive, as_real, as_seed, check_memory, shown
from gfimu._core import GfimuError
from gfimu._deprecation import legacy_arguments, module_getattr
from gfimu._executors import check_executor, parallel_map
from gfimu.design._spec import parse_constraint
from gfimu.indices import INDEX_NAMES, IndicesBatch, indices
from gfimu.indices import _batch_from_columns as batch_from_columns
from gfimu.indices import _batch_from_core as batch_from_core
from gfimu.indices import _concat_batches as concat_batches
from gfimu.indices import _write_csv as write_csv
from gfimu.layout import Layout
from gfimu.model import canonical_gyro_axes

__all__ = [
    "INDEX_NAMES",
    "IndicesBatch",
    "SweepResult",
    "ToleranceResult",
    "random_sweep",
    "sweep",
    "tolerance",
]

__getattr__ = module_getattr(__name__, {"IndexSamples": ("gfimu.IndicesBatch", IndicesBatch)})


def _fixed3(v: float) -> str:
    return "-" if not np.isfinite(v) else f"{v:.3f}"


#: Bytes per sample of the index columns and their concatenation.
_BYTES_PER_SAMPLE = 2 * len(INDEX_NAMES) * 8
#: Bytes per job of a job list.
_BYTES_PER_JOB = 512
#: Bytes per grid point of a parametric sweep (the parameter dict and its row of indices).
_BYTES_PER_GRID_POINT = 512


def _check_samples(argument: str, total: int, chunk: int) -> None:
    """The memory of ``total`` samples in jobs of ``chunk``: results and the job list."""
    jobs = -(-total // chunk)
    check_memory(
        argument, total * float(_BYTES_PER_SAMPLE) + jobs * float(_BYTES_PER_JOB), f"{shown(total)} samples"
    )


# -- parametric sweeps -------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepResult:
    """Indices over a grid of layout parameters.

    Attributes
    ----------
    params : dict of str to ndarray
        One (P,) array per parameter (the Cartesian grid, row-major in the given order).
    n : (P,) ndarray of int
        Sensors of each layout.
    indices : IndicesBatch
        (P,) arrays of every index.
    """

    params: dict[str, np.ndarray]
    n: np.ndarray
    indices: IndicesBatch = field(repr=False)

    def __len__(self) -> int:
        return int(self.n.shape[0])

    def __str__(self) -> str:
        names = [n for n in INDEX_NAMES if n != "rank"]
        keys = list(self.params)
        rows = [
            [
                *(_display.num(self.params[k][i]) for k in keys),
                str(self.n[i]),
                *(_display.num(getattr(self.indices, n)[i]) for n in names),
                _display.num(self.indices.rank[i]),
            ]
            for i in range(len(self))
        ]
        shown = rows if len(rows) <= 12 else [*rows[:6], ["..."] * len(rows[0]), *rows[-5:]]
        return "\n".join(
            [
                f"indices over {len(self)} grid points (DOPs per m/s^2 of accelerometer noise):",
                _display.table([*keys, "n", *names, "rank"], shown),
            ]
        )

    def as_arrays(self) -> dict[str, np.ndarray]:
        """Parameters, ``n`` and indices as name -> (P,) array."""
        return {**self.params, "n": self.n, **self.indices.as_arrays()}

    def to_csv(self, path: str | Path) -> None:
        """Write one row per grid point."""
        write_csv(path, self.as_arrays())


def _make_layout(layout: object, params: dict[str, Any]) -> Layout:
    if isinstance(layout, str):
        return presets.get(layout, **params)
    lay = layout(**params)  # type: ignore[operator]
    if not isinstance(lay, Layout):
        raise GfimuError(f"layout(**{params}) must return a gfimu.Layout, got {type(lay).__name__}")
    return lay


def _sweep_job(job: tuple[object, list[dict[str, Any]], str | None]) -> list[tuple[int, list[float]]]:
    layout, points, gyro = job
    rows = []
    for p in points:
        lay = _make_layout(layout, p)
        ix = indices(lay, gyro_axes=lay.gyro_axes if gyro is None else gyro)
        gdop = float(np.sqrt(np.clip(np.diag(ix.covariance), 0, None).sum()))
        vals = [ix.wdot_dop, ix.sq1_dop, ix.sq2_dop, ix.f_dop, gdop, ix.cond, ix.rank]
        rows.append((lay.n, [np.nan if v is None else float(v) for v in vals]))
    return rows


def sweep(
    layout: str | Callable[..., Layout],
    grid: Mapping[str, Sequence[Any]],
    *,
    gyro_axes: str | None = None,
    executor: str = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    chunk_size: int = 256,
) -> SweepResult:
    """Indices of a family of layouts over a grid of parameters (lever arm, count, seed, ...).

    Parameters
    ----------
    layout : str or callable
        A preset name (grid keys then go to :func:`gfimu.presets.get`, i.e. ``l``), or a
        picklable top-level function ``f(**params) -> Layout`` such as
        :func:`gfimu.design.rule_based`.
    grid : mapping of str to sequence
        Parameter values; every combination is evaluated (Cartesian product).
    gyro_axes : str, optional
        Gyro axes for the indices (default: each layout's own hint).
    executor : {"process", "serial", "dask"}, default "process"
    workers : int, optional
    address : str, optional
        Dask scheduler address (``executor="dask"``).
    progress : bool, default True
        Progress bar (tqdm).
    chunk_size : int, default 256
        Grid points per job.

    Returns
    -------
    SweepResult

    Examples
    --------
    >>> import numpy as np, gfimu
    >>> r = gfimu.design.sweep("son2026_fig6", {"l": [0.05, 0.1]}, executor="serial", progress=False)
    >>> np.round(r.indices.wdot_dop / r.indices.wdot_dop[0], 3).tolist()
    [1.0, 0.5]
    """
    if not (isinstance(layout, str) or callable(layout)):
        raise GfimuError("layout must be a preset name or a function returning a Layout")
    if isinstance(layout, str) and layout not in presets.names():
        raise GfimuError(f"layout: unknown preset {shown(layout)}; presets are: {', '.join(presets.names())}")
    if not isinstance(grid, Mapping) or not grid:
        raise GfimuError("grid must be a non-empty mapping of parameter names to sequences of values")
    keys = list(grid)
    sequences = []
    for k in keys:
        v = grid[k]
        if isinstance(v, str) or not isinstance(v, Sequence | np.ndarray) or len(v) == 0:
            raise GfimuError(f"grid[{shown(k)}] must be a non-empty sequence of values")
        sequences.append(v)
    g = None if gyro_axes is None else canonical_gyro_axes(gyro_axes)
    check_executor(executor)
    size = as_count(chunk_size, "chunk_size")
    total = math.prod(len(v) for v in sequences)
    check_memory("grid", total * float(_BYTES_PER_GRID_POINT + 64 * len(keys)), f"{shown(total)} grid points")
    values = [list(v) for v in sequences]
    points = [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*values)]
    jobs = [(layout, points[i : i + size], g) for i in range(0, len(points), size)]
    results = parallel_map(
        _sweep_job, jobs, executor=executor, workers=workers, address=address, progress=progress, desc="sweep"
    )
    rows = [r for chunk in results for r in chunk]
    cols = np.array([r[1] for r in rows], dtype=float)
    ix = batch_from_columns({n: cols[:, i] for i, n in enumerate(INDEX_NAMES)}, gyro_axes=g)
    params = {k: np.array([p[k] for p in points]) for k in keys}
    return SweepResult(params=params, n=np.array([r[0] for r in rows], dtype=np.int64), indices=ix)


# -- random layouts ----------------------------------------------------------------------------


def _random_job(job: tuple[int, float, str, bool, int, int, int, str]) -> IndicesBatch:
    n_accel, l, surface, triad, seed, stream, count, gyro = job
    return batch_from_core(_core.random_indices(n_accel, l, surface, triad, seed, stream, count, gyro))


@legacy_arguments(old_order=("n_accel", "l", "constraint", "n_layouts"))
def random_sweep(
    n_accel: int,
    l: float,
    *,
    constraint: str = "sphere",
    n_layouts: int = 100_000,
    include_origin_triad: bool = True,
    gyro_axes: str = "",
    seed: int = 0,
    executor: str = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    chunk_size: int = 50_000,
) -> IndicesBatch:
    """Indices of ``n_layouts`` uniformly random layouts (generated and scored in the Rust core).

    Positions are uniform on the ``constraint`` surface (see :func:`gfimu.design.optimize`),
    directions uniform on the unit sphere. The same ``seed`` gives the same samples whatever the
    executor or worker count (chunk k uses stream k).

    Parameters
    ----------
    n_accel, l, constraint, include_origin_triad, gyro_axes, seed
        As in :func:`gfimu.design.optimize`.
    n_layouts : int, default 100000
    executor, workers, address, progress
        As in :func:`sweep`.
    chunk_size : int, default 50000
        Layouts per job.

    Returns
    -------
    IndicesBatch
        (n_layouts,) arrays (no per-variable variances).
    """
    n = as_count(n_accel, "n_accel")
    arm = as_positive(l, "l")
    surface = parse_constraint(constraint)
    total = as_count(n_layouts, "n_layouts")
    size = as_count(chunk_size, "chunk_size")
    g = canonical_gyro_axes(gyro_axes)
    sd = as_seed(seed)
    triad = as_bool(include_origin_triad, "include_origin_triad")
    check_executor(executor)
    _check_samples("n_layouts", total, size)
    jobs = [
        (n, arm, surface, triad, sd, k, min(size, total - start), g)
        for k, start in enumerate(range(0, total, size))
    ]
    parts = parallel_map(
        _random_job,
        jobs,
        executor=executor,
        workers=workers,
        address=address,
        progress=progress,
        desc="layouts",
    )
    return concat_batches(parts, g)


# -- tolerance analysis ------------------------------------------------------------------------


@dataclass(frozen=True)
class ToleranceResult:
    """How the indices of a layout spread under mounting errors.

    Attributes
    ----------
    nominal : dict of str to float
        The indices of the layout as designed (NaN for an absent DOP).
    samples : IndicesBatch
        The indices of every mis-mounted copy.
    position_sd : float
        Position error std per axis, m.
    direction_sd : float
        Direction tilt std per axis normal to the sensing direction, rad.
    """

    nominal: dict[str, float]
    samples: IndicesBatch = field(repr=False)
    position_sd: float
    direction_sd: float

    def __str__(self) -> str:
        rows = [
            [
                str(r["index"]),
                _display.num(r["nominal"]),
                _display.num(r["p50"]),
                _display.num(r["p95"]),
                _fixed3(r["p95_over_nominal"]),
            ]
            for r in self.summary()
        ]
        return "\n".join(
            [
                f"{len(self.samples)} mountings with position sd {self.position_sd:g} m, direction sd "
                f"{self.direction_sd:g} rad:",
                _display.table(["index", "nominal", "median", "p95", "p95/nominal"], rows),
            ]
        )

    def degradation(self, q: float = 95.0) -> dict[str, float]:
        """Per index, the ``q``-th percentile over the nominal value (1 = no degradation)."""
        pct = self.samples.percentiles([q])
        return {
            n: float(pct[n][0] / self.nominal[n]) for n in INDEX_NAMES if n != "rank" and self.nominal[n] > 0
        }

    def summary(self) -> list[dict[str, Any]]:
        """Rows of index, nominal, mean, 5th/50th/95th percentile, 95th / nominal."""
        pct = self.samples.percentiles([5, 50, 95])
        rows = []
        for n in INDEX_NAMES:
            if n == "rank":
                continue
            v = getattr(self.samples, n)
            v = v[np.isfinite(v)]
            nom = self.nominal[n]
            rows.append(
                {
                    "index": n,
                    "nominal": nom,
                    "mean": float(v.mean()) if v.size else float("nan"),
                    "p5": float(pct[n][0]),
                    "p50": float(pct[n][1]),
                    "p95": float(pct[n][2]),
                    "p95_over_nominal": float(pct[n][2] / nom) if nom and np.isfinite(nom) else float("nan"),
                }
            )
        return rows

    def to_csv(self, path: str | Path) -> None:
        """Write one row per mis-mounted sample."""
        self.samples.to_csv(path)


#: Largest position error sd (m): draws stay far inside the positions a layout accepts (1e9 m).
_MAX_POSITION_SD = 1e6
#: Largest tilt sd (rad): beyond a full turn the tilt only wraps around.
_MAX_DIRECTION_SD = 2.0 * math.pi


def _tolerance_job(
    job: tuple[np.ndarray, np.ndarray, float, float, int, int, int, str],
) -> IndicesBatch:
    p, d, ps, ds, seed, stream, count, gyro = job
    return batch_from_core(_core.tolerance_indices(p, d, ps, ds, seed, stream, count, gyro))


@legacy_arguments(old_order=("layout", "position_sd", "direction_sd", "n_samples"))
def tolerance(
    layout: Layout,
    position_sd: float,
    direction_sd: float,
    *,
    n_samples: int = 10_000,
    gyro_axes: str | None = None,
    seed: int = 0,
    executor: str = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    chunk_size: int = 50_000,
) -> ToleranceResult:
    """Monte-Carlo tolerance analysis: the distribution of each index when every sensor is
    mounted with a random error.

    Every position moves by ``N(0, position_sd^2 I)`` (m) and every sensing direction tilts by
    two independent ``N(0, direction_sd^2)`` angles (rad) about axes normal to it.

    Parameters
    ----------
    layout : Layout
    position_sd : float
        Position error std per axis, m (0 to 1e6).
    direction_sd : float
        Tilt std per axis, rad (0 to 2 pi).
    n_samples : int, default 10000
    gyro_axes : str, optional
        Default: the layout's hint.
    seed, executor, workers, address, progress, chunk_size
        As in :func:`random_sweep`.

    Returns
    -------
    ToleranceResult
    """
    layout = as_layout(layout)
    for name, v, top, unit in (
        ("position_sd", position_sd, _MAX_POSITION_SD, "m"),
        ("direction_sd", direction_sd, _MAX_DIRECTION_SD, "rad"),
    ):
        fv = as_real(v, name)
        if not (np.isfinite(fv) and 0 <= fv <= top):
            raise GfimuError(f"{name} must be between 0 and {top:g} {unit}, got {shown(fv)}")
    g = layout.gyro_axes if gyro_axes is None else canonical_gyro_axes(gyro_axes)
    total = as_count(n_samples, "n_samples")
    size = as_count(chunk_size, "chunk_size")
    sd = as_seed(seed)
    check_executor(executor)
    _check_samples("n_samples", total, size)
    p, d = layout.positions, layout.directions
    nom = batch_from_core(_core.tolerance_indices(p, d, 0.0, 0.0, sd, 0, 1, g))
    nominal = {n: float(v[0]) for n, v in nom.as_arrays().items()}
    jobs = [
        (p, d, float(position_sd), float(direction_sd), sd, k, min(size, total - start), g)
        for k, start in enumerate(range(0, total, size))
    ]
    parts = parallel_map(
        _tolerance_job,
        jobs,
        executor=executor,
        workers=workers,
        address=address,
        progress=progress,
        desc="tolerance",
    )
    return ToleranceResult(
        nominal=nominal,
        samples=concat_batches(parts, g),
        position_sd=float(position_sd),
        direction_sd=float(direction_sd),
    )
