"""Monte-Carlo runs over seeds (and layouts): simulate, estimate, and summarise the errors.

Each run is one :func:`gfimu.simulate` with its own seed followed by an estimator (snapshot least
squares by default); the summary pools the errors of all samples of all runs per variable and sets
them beside the std the indices predict for the white noise (:func:`gfimu.ls_error_std`, i.e.
``sqrt(diag(pinv(H^T H)))`` times the noise sd): a ratio near 1 says the errors are what the DOPs
promise, above 1 that other errors (biases, scale factors, ...) add to them.

Runs go to a local process pool by default, or to a Dask cluster (``executor="dask"``, a
``LocalCluster`` when no ``address`` is given), with a tqdm progress bar.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gfimu import _core
from gfimu._arrays import as_bool, as_count, as_layout, as_positive, as_seed, check_memory, shown
from gfimu._core import GfimuError
from gfimu._deprecation import legacy_arguments
from gfimu._executors import check_executor, parallel_map
from gfimu.estimators import estimate_ls, ls_error_std
from gfimu.layout import Layout
from gfimu.model import VARIABLES, canonical_gyro_axes
from gfimu.noise import AccelNoise, GyroNoise
from gfimu.sim import Simulation, simulate
from gfimu.trajectories import Trajectory

__all__ = ["MonteCarloResult", "monte_carlo"]

Estimator = Callable[[Simulation], np.ndarray]


@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """Error statistics of :func:`monte_carlo`; arrays indexed [layout, (run,) variable].

    Attributes
    ----------
    labels : tuple of str
        The L layouts.
    seeds : (R,) ndarray of int
        The R run seeds.
    variables : tuple of str
        The 12 variables (:data:`gfimu.VARIABLES`).
    mean, std, rms : (L, 12) ndarray
        Mean, standard deviation and RMS of ``estimate - truth`` over all samples of all runs
        (NaN for a variable that is never estimated).
    predicted_std : (L, 12) ndarray
        The std the indices predict for the white accelerometer noise (NaN for gyro-known
        variables).
    ratio : (L, 12) ndarray
        ``std / predicted_std`` (NaN where the prediction is 0 or NaN).
    run_mean, run_std, run_rms : (L, R, 12) ndarray
        The same per run.
    samples_per_run : int
    """

    labels: tuple[str, ...]
    seeds: np.ndarray = field(repr=False)
    variables: tuple[str, ...] = field(repr=False)
    mean: np.ndarray = field(repr=False)
    std: np.ndarray = field(repr=False)
    rms: np.ndarray = field(repr=False)
    predicted_std: np.ndarray = field(repr=False)
    ratio: np.ndarray = field(repr=False)
    run_mean: np.ndarray = field(repr=False)
    run_std: np.ndarray = field(repr=False)
    run_rms: np.ndarray = field(repr=False)
    samples_per_run: int = 0

    @property
    def runs(self) -> int:
        """Number of runs per layout R."""
        return int(self.seeds.shape[0])

    def index(self, label: str) -> int:
        """Row of layout ``label``."""
        if label not in self.labels:
            raise GfimuError(f"no layout {shown(label)}; layouts are {', '.join(self.labels)}")
        return self.labels.index(label)

    def __str__(self) -> str:
        return "\n\n".join(self.table(label) for label in self.labels)

    def table(self, label: str | None = None, *, places: int = 7) -> str:
        """A plain-text table (one row per variable) of one layout's summary."""
        i = 0 if label is None else self.index(label)

        def f(v: float) -> str:
            return "-" if not math.isfinite(v) else f"{v:.{places}f}"

        head = f"{'variable':<8}  {'mean':>12}  {'std':>12}  {'rms':>12}  {'predicted':>12}  {'ratio':>6}"
        lines = [
            f"{self.labels[i]}: {self.runs} runs x {self.samples_per_run} samples",
            head,
            "-" * len(head),
        ]
        for j, v in enumerate(self.variables):
            r = self.ratio[i, j]
            lines.append(
                f"{v:<8}  {f(self.mean[i, j]):>12}  {f(self.std[i, j]):>12}  {f(self.rms[i, j]):>12}  "
                f"{f(self.predicted_std[i, j]):>12}  {'-' if not math.isfinite(r) else f'{r:.3f}':>6}"
            )
        return "\n".join(lines)


@dataclass(frozen=True)
class _Job:
    layout_index: int
    layout: Layout
    trajectory: Trajectory
    fs: float
    duration: float
    noise: AccelNoise | None
    seed: int
    gyro_axes: str
    gyro_noise: GyroNoise | None
    estimator: Any


def _least_squares(sim: Simulation) -> np.ndarray:
    """The default estimator: snapshot LS (with a gyro derivative when the layout needs one)."""
    # One thread: the runs themselves are spread over processes.
    if not sim.gyro_axes:
        return estimate_ls(sim.layout, sim.y, threads=1)
    lay = sim.layout
    needs = _core.ls_info(lay.positions, lay.directions, sim.gyro_axes).needs_gyro_dot
    assert sim.gyro is not None  # a simulation with gyro axes has their readings
    gyro = np.where(np.isnan(sim.gyro), 0.0, sim.gyro)
    gyro_dot = np.gradient(gyro, 1.0 / sim.fs, axis=0) if needs and sim.n > 1 else None
    return estimate_ls(lay, sim.y, gyro, gyro_dot, gyro_axes=sim.gyro_axes, threads=1)


def _run(job: _Job) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, int]:
    """One run: (layout index, count, mean, M2 per variable, samples)."""
    sim = simulate(
        job.layout,
        job.trajectory,
        job.fs,
        job.duration,
        noise=job.noise,
        seed=job.seed,
        gyro_axes=job.gyro_axes,
        gyro_noise=job.gyro_noise,
    )
    est = _least_squares(sim) if job.estimator == "ls" else np.asarray(job.estimator(sim), dtype=np.float64)
    if est.shape != sim.truth.shape:
        raise GfimuError(f"the estimator returned shape {est.shape}, expected {sim.truth.shape}")
    err = est - sim.truth
    ok = np.isfinite(err)
    count = ok.sum(axis=0)
    safe = np.where(ok, err, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = safe.sum(axis=0) / count
        m2 = (np.where(ok, err - mean, 0.0) ** 2).sum(axis=0)
    return job.layout_index, count, mean, m2, sim.n


def _labels(layouts: object) -> tuple[list[str], list[Layout]]:
    if isinstance(layouts, Layout):
        return [layouts.title or "layout"], [layouts]
    if isinstance(layouts, Mapping):
        items = list(layouts.items())
    elif isinstance(layouts, Iterable) and not isinstance(layouts, str):
        items = [(None, v) for v in layouts]
    else:
        raise GfimuError("layouts must be a Layout, a sequence of Layouts, or a mapping name -> Layout")
    if not items:
        raise GfimuError("layouts is empty")
    labels, lays = [], []
    for i, (k, v) in enumerate(items):
        as_layout(v, f"layouts[{k if k is not None else i}]")
        labels.append(str(k) if k is not None else (v.title or f"layout{i}"))
        lays.append(v)
    if len(set(labels)) != len(labels):
        labels = [f"{lab} [{i}]" for i, lab in enumerate(labels)]
    return labels, lays


#: Bytes per run of the job list and the per-run statistics.
_BYTES_PER_RUN = 1024


def _seeds(seeds: object, n_layouts: int) -> np.ndarray:
    if isinstance(seeds, bool):
        raise GfimuError("seeds must be a run count or a sequence of integer seeds")
    if isinstance(seeds, int | np.integer):
        count = as_count(seeds, "seeds")
        check_memory("seeds", count * n_layouts * float(_BYTES_PER_RUN), f"{shown(count)} runs per layout")
        return np.arange(count, dtype=np.uint64)
    if isinstance(seeds, str | bytes) or not isinstance(seeds, Iterable):
        raise GfimuError(f"seeds must be a run count or a sequence of integer seeds, got {shown(seeds)}")
    vals = [as_seed(s, "seeds[]") for s in seeds]
    if not vals:
        raise GfimuError("seeds must be a non-empty sequence of integers in [0, 2**64)")
    return np.array(vals, dtype=np.uint64)


@legacy_arguments(old_order=("layouts", "trajectory", "fs", "duration", "noise"))
def monte_carlo(
    layouts: Layout | Sequence[Layout] | Mapping[str, Layout],
    trajectory: Trajectory,
    fs: float,
    duration: float,
    *,
    noise: AccelNoise | None = None,
    seeds: int | Sequence[int] = 10,
    gyro_axes: str = "",
    gyro_noise: GyroNoise | None = None,
    estimator: str | Estimator = "ls",
    executor: str = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
) -> MonteCarloResult:
    """Simulate and estimate over many seeds (and layouts), then summarise the errors.

    Parameters
    ----------
    layouts : Layout, sequence of Layout, or mapping name -> Layout
    trajectory : Trajectory
    fs : float
        Sampling rate, Hz.
    duration : float
        Length of each run, s.
    noise : AccelNoise, optional
        The accelerometer errors (default none: exact outputs).
    seeds : int or sequence of int, default 10
        A run count (seeds 0 .. R-1) or the seeds themselves; the same seeds on every layout
        (common random numbers: layouts are compared on the same sensor noise).
    gyro_axes : str, default ""
    gyro_noise : GyroNoise, optional
    estimator : "ls" or callable, default "ls"
        Snapshot least squares, or a picklable top-level function ``f(Simulation) -> (n, 12)``.
    executor : {"process", "serial", "dask"}
        A local process pool (default), this process, or a Dask cluster (a ``LocalCluster`` when
        ``address`` is None; needs ``gfimu[dask]``). Pool workers are started with "spawn", so
        a script must call this under ``if __name__ == "__main__":``.
    workers : int, optional
        Pool size (default: the CPU count; 2 for a Dask ``LocalCluster``).
    address : str, optional
        Scheduler address of an existing Dask cluster.
    progress : bool, default True
        Show a tqdm progress bar.

    Returns
    -------
    MonteCarloResult

    Examples
    --------
    >>> import gfimu
    >>> lays = {n: gfimu.presets.get(n) for n in gfimu.presets.FIG11}
    >>> mc = gfimu.monte_carlo(lays, gfimu.trajectories.stationary(), 100.0, 10.0,
    ...                        noise=gfimu.AccelNoise.rba500(include_bias=False), seeds=2,
    ...                        executor="serial", progress=False)
    >>> bool(abs(mc.ratio[mc.index("tan2001"), 0] - 1) < 0.05)
    True
    """
    labels, lays = _labels(layouts)
    seed_arr = _seeds(seeds, len(lays))
    check_executor(executor)
    g = canonical_gyro_axes(gyro_axes)
    if not ((isinstance(estimator, str) and estimator == "ls") or callable(estimator)):
        raise GfimuError(f"estimator must be 'ls' or a function of a Simulation, got {shown(estimator)}")
    as_bool(progress, "progress")
    fs_f = as_positive(fs, "fs")
    duration_f = as_positive(duration, "duration")
    # Validate every layout's set-up in this process before dispatching.
    for lay in lays:
        simulate(lay, trajectory, fs_f, duration_f, noise=noise, seed=0, gyro_axes=g, gyro_noise=gyro_noise)
    jobs = [
        _Job(i, lay, trajectory, fs_f, duration_f, noise, int(s), g, gyro_noise, estimator)
        for i, lay in enumerate(lays)
        for s in seed_arr
    ]
    try:
        results = parallel_map(
            _run,
            jobs,
            executor=executor,
            workers=workers,
            address=address,
            progress=progress,
            desc="monte carlo",
        )
    except BrokenProcessPool as exc:
        raise GfimuError(
            "a Monte-Carlo worker process died. Worker processes are started with 'spawn', which "
            "re-imports your script: put the call under `if __name__ == '__main__':`, or use "
            "executor='serial'"
        ) from exc
    n_l, n_r = len(lays), len(seed_arr)
    count = np.zeros((n_l, n_r, 12))
    mean = np.full((n_l, n_r, 12), np.nan)
    m2 = np.full((n_l, n_r, 12), np.nan)
    samples = 0
    run_of: dict[int, int] = {}
    for li, c, mu, sq, n in results:
        r = run_of.setdefault(li, 0)
        run_of[li] = r + 1
        count[li, r], mean[li, r], m2[li, r] = c, mu, sq
        samples = n
    with np.errstate(invalid="ignore", divide="ignore"):
        run_var = m2 / count
        run_rms = np.sqrt(run_var + mean**2)
        total = count.sum(axis=1)
        pooled_mean = np.nansum(mean * count, axis=1) / total
        # Chan et al.: pooled M2 = sum of M2 + sum of count * (run mean - pooled mean)^2.
        pooled_m2 = np.nansum(m2, axis=1) + np.nansum(count * (mean - pooled_mean[:, None, :]) ** 2, axis=1)
        pooled_std = np.sqrt(pooled_m2 / total)
        pooled_rms = np.sqrt(pooled_std**2 + pooled_mean**2)
    predicted = np.full((n_l, 12), np.nan)
    for i, lay in enumerate(lays):
        sd = 0.0 if noise is None else np.asarray(noise.white_sd(fs_f), dtype=float)
        predicted[i] = ls_error_std(lay, sd, gyro_axes=g)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(predicted > 0, pooled_std / predicted, np.nan)
    return MonteCarloResult(
        labels=tuple(labels),
        seeds=seed_arr,
        variables=VARIABLES,
        mean=pooled_mean,
        std=pooled_std,
        rms=pooled_rms,
        predicted_std=predicted,
        ratio=ratio,
        run_mean=mean,
        run_std=np.sqrt(run_var),
        run_rms=run_rms,
        samples_per_run=samples,
    )
