"""Simulation of an accelerometer array (and optional gyros) on a trajectory.

:func:`simulate` runs the whole sample loop in the Rust core (without the GIL): exact motion from
the trajectory, the 12 true variables, each accelerometer's output at its own lever arm and
sensing direction through its error model (:class:`gfimu.AccelNoise`), and gyro outputs for a
GR-IMU. Results are numpy arrays in a frozen :class:`Simulation`; it saves to ``.npz`` or CSV.
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gfimu import _core, _display
from gfimu._arrays import (
    as_float_array,
    as_layout,
    as_path,
    as_positive,
    as_seed,
    as_text,
    check_memory,
    frozen,
    shown,
)
from gfimu._core import GfimuError
from gfimu._deprecation import legacy_arguments
from gfimu._files import checked_path, writing
from gfimu.layout import Layout
from gfimu.model import VARIABLES, canonical_gyro_axes
from gfimu.noise import AccelNoise, GyroNoise
from gfimu.trajectories import Sampled, Trajectory

__all__ = ["Simulation", "simulate"]

FILE_FORMAT = "gfimu-simulation"
FILE_VERSION = 1


@dataclass(frozen=True, eq=False)
class Simulation:
    """The result of :func:`simulate` (every array read-only).

    Attributes
    ----------
    t : (n,) ndarray
        Sample times, s.
    y : (n, N) ndarray
        Accelerometer outputs, m/s^2, one column per sensor of ``layout``.
    truth : (n, 12) ndarray
        The true 12 variables (:data:`gfimu.VARIABLES` order) at each sample.
    omega : (n, 3) ndarray
        True angular rate, rad/s.
    gyro : (n, 3) ndarray or None
        Gyro outputs, rad/s, on ``gyro_axes`` (NaN on the other axes); None without gyros.
    fs : float
        Sampling rate, Hz.
    seed : int
    gyro_axes : str
    layout : Layout
        The nominal layout (what an estimator assumes).
    accel_sd : (N,) ndarray
        White-noise sd per sample of each accelerometer, m/s^2 (``vrw * sqrt(fs)``).
    bias, scale_factor : (N,) ndarray
        Constant bias (m/s^2) and scale-factor error of each accelerometer in this run.
    positions, directions : (N, 3) ndarray
        Actual sensor positions (m) and unit directions in this run (nominal plus errors).
    gyro_bias : (3,) ndarray
        Constant gyro bias of each axis in this run, rad/s.
    trajectory, noise, gyro_noise
        What was simulated (None when read back from a file).
    sample_age : (n, K) ndarray or None
        How long before ``t`` each clock sampled, s (None: every channel at ``t``).
    clock : (N,) ndarray of int or None
        The clock of each accelerometer channel (with ``sample_age``).
    """

    t: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    truth: np.ndarray = field(repr=False)
    omega: np.ndarray = field(repr=False)
    gyro: np.ndarray | None = field(repr=False)
    fs: float
    seed: int
    gyro_axes: str
    layout: Layout
    accel_sd: np.ndarray = field(repr=False)
    bias: np.ndarray = field(repr=False)
    scale_factor: np.ndarray = field(repr=False)
    positions: np.ndarray = field(repr=False)
    directions: np.ndarray = field(repr=False)
    gyro_bias: np.ndarray = field(repr=False)
    trajectory: Trajectory | None = None
    noise: AccelNoise | None = field(default=None, repr=False)
    gyro_noise: GyroNoise | None = field(default=None, repr=False)
    sample_age: np.ndarray | None = field(default=None, repr=False)
    clock: np.ndarray | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """``n / fs``, s."""
        return self.n / self.fs

    def __str__(self) -> str:
        gyro = f"gyros on {self.gyro_axes}" if self.gyro_axes else "no gyros"
        what = self.layout.title or "layout"
        sd = np.asarray(self.accel_sd, dtype=float)
        noise = _display.num(sd.max()) if sd.size and np.ptp(sd) == 0 else _display.vec(sd)
        rate = np.linalg.norm(np.asarray(self.omega), axis=1) if self.n else np.zeros(1)
        motion = type(self.trajectory).__name__.lower() if self.trajectory is not None else "recorded"
        return "\n".join(
            [
                f"simulation of {what} ({self.layout.n} accelerometers, {gyro})",
                f"  {self.n} samples at {self.fs:g} Hz ({self.duration:g} s), {motion}, seed {self.seed}",
                f"  |omega| {_display.num(rate.min())}"
                + (
                    ""
                    if _display.num(rate.min()) == _display.num(rate.max())
                    else f" to {_display.num(rate.max())}"
                )
                + " rad/s; "
                f"accelerometer white noise {noise} m/s^2 per sample",
            ]
        )

    def errors(self, estimate: object) -> np.ndarray:
        """``estimate - truth``, (n, 12), for an (n, 12) estimate such as :func:`gfimu.estimate_ls`'s."""
        est = as_float_array(estimate, "estimate")
        if est.shape != self.truth.shape:
            raise GfimuError(f"estimate must have shape {self.truth.shape}, got {est.shape}")
        return est - self.truth

    # -- files --------------------------------------------------------------------------------
    def _meta(self) -> dict[str, Any]:
        return {
            "format": FILE_FORMAT,
            "version": FILE_VERSION,
            "fs": self.fs,
            "seed": self.seed,
            "gyro_axes": self.gyro_axes,
            "layout": self.layout.as_dict(),
            "trajectory": repr(self.trajectory) if self.trajectory is not None else None,
            "noise": repr(self.noise) if self.noise is not None else None,
        }

    def columns(self) -> list[str]:
        """Column names of the CSV form: t, one per sensor, the 12 variables, omega, gyro."""
        cols = ["t", *(f"y_{name}" for name in self.layout.names), *(f"true_{v}" for v in VARIABLES)]
        cols += ["omega_x", "omega_y", "omega_z"]
        if self.gyro is not None:
            cols += ["gyro_x", "gyro_y", "gyro_z"]
        return cols

    def to_file(self, path: str | Path) -> None:
        """Save as ``.npz`` (every array, with the layout) or ``.csv`` (one row per sample,
        the layout and settings in a ``#`` header line)."""
        p = checked_path(path)
        meta = self._meta()
        if p.suffix.lower() not in (".npz", ".csv"):
            raise GfimuError(f"path: simulations are saved as .npz or .csv, got {shown(p.name)}")
        if p.suffix.lower() == ".npz":
            arrays: dict[str, Any] = {
                "t": self.t,
                "y": self.y,
                "truth": self.truth,
                "omega": self.omega,
                "accel_sd": self.accel_sd,
                "bias": self.bias,
                "scale_factor": self.scale_factor,
                "positions": self.positions,
                "directions": self.directions,
                "gyro_bias": self.gyro_bias,
            }
            if self.gyro is not None:
                arrays["gyro"] = self.gyro
            with writing(p), p.open("wb") as fh:
                np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)
        else:
            parts = [self.t[:, None], self.y, self.truth, self.omega]
            if self.gyro is not None:
                parts.append(self.gyro)
            meta["accel_sd"] = self.accel_sd.tolist()
            header = f"{json.dumps(meta)}\n{','.join(self.columns())}"
            with writing(p), p.open("w", encoding="utf-8") as fh:
                np.savetxt(fh, np.hstack(parts), delimiter=",", header=header, comments="# ", fmt="%.17g")

    @classmethod
    def from_file(cls, path: str | Path) -> Simulation:
        """Read a simulation written by :meth:`to_file`.

        Raises
        ------
        GfimuError
            For a file that cannot be read, is not a gfimu simulation, or whose contents do not
            fit together (shapes, sampling rate, seed, layout).
        """
        p = Path(as_path(path, "path"))
        suffix = p.suffix.lower()
        if suffix not in (".npz", ".csv"):
            raise GfimuError(f"path: simulations are read from .npz or .csv, got {shown(p.name)}")
        try:
            if suffix == ".npz":
                if p.is_file() and not zipfile.is_zipfile(p):
                    raise GfimuError(f"{p.name}: not an .npz archive (not a zip file)")
                # Our own handle: np.load leaves its own open when the archive is corrupt.
                with p.open("rb") as raw, np.load(raw, allow_pickle=False) as z:
                    if "meta" not in z.files:
                        raise GfimuError(f"{p.name}: not a gfimu simulation file (no meta entry)")
                    meta = json.loads(str(z["meta"]))
                    data = {k: z[k] for k in z.files if k != "meta"}
            else:
                with p.open(encoding="utf-8") as fh:
                    first = fh.readline()
                if not first.startswith("# {"):
                    raise GfimuError(f"{p.name}: not a gfimu simulation CSV (no '# {{...}}' header line)")
                meta = json.loads(first[2:])
                if not isinstance(meta, dict):
                    raise GfimuError(f"{p.name}: the header line is not a table of settings")
                table = np.loadtxt(p, delimiter=",", comments="#", ndmin=2)
                data = _split_csv(table, meta)
        except GfimuError:
            raise
        except OSError as exc:
            raise GfimuError(f"path: cannot read {p} ({exc.strerror or exc})") from None
        except Exception as exc:  # BadZipFile, EOFError, JSON, number parsing ...
            raise GfimuError(
                f"{p.name}: not a readable gfimu simulation ({type(exc).__name__}: {exc})"
            ) from None
        return _from_parts(p.name, meta, data)


def _from_parts(source: str, meta: object, data: dict[str, np.ndarray]) -> Simulation:
    """A :class:`Simulation` from a file's settings and arrays, every field checked."""
    if not isinstance(meta, dict) or meta.get("format") != FILE_FORMAT:
        raise GfimuError(f"{source}: not a gfimu simulation file")
    if meta.get("version", FILE_VERSION) != FILE_VERSION:
        raise GfimuError(f"{source}: version {shown(meta.get('version'))} is not supported")
    layout = Layout.from_dict(meta.get("layout"), source=source)
    fs = as_positive(meta.get("fs"), f"{source}: fs")
    seed = as_seed(meta.get("seed"), f"{source}: seed")
    try:
        gyro_axes = canonical_gyro_axes(as_text(meta.get("gyro_axes", ""), "gyro_axes"))
    except GfimuError as exc:
        raise GfimuError(f"{source}: {exc}") from None
    arrays: dict[str, np.ndarray] = {}
    for key, arr in data.items():
        a = np.asarray(arr)
        if a.dtype.kind not in "iuf":
            raise GfimuError(f"{source}: {key} must hold numbers, got dtype {a.dtype}")
        arrays[key] = a.astype(np.float64, copy=False)
    for key in ("t", "y", "truth", "omega", "accel_sd"):
        if key not in arrays:
            raise GfimuError(f"{source}: the array {key} is missing")
    n, n_sensors = arrays["t"].shape[0] if arrays["t"].ndim == 1 else -1, layout.n
    shapes = {
        "t": (n,),
        "y": (n, n_sensors),
        "truth": (n, 12),
        "omega": (n, 3),
        "gyro": (n, 3),
        "accel_sd": (n_sensors,),
        "bias": (n_sensors,),
        "scale_factor": (n_sensors,),
        "positions": (n_sensors, 3),
        "directions": (n_sensors, 3),
        "gyro_bias": (3,),
    }
    for key, want in shapes.items():
        if key in arrays and arrays[key].shape != want:
            raise GfimuError(f"{source}: {key} must have shape {want}, got {arrays[key].shape}")
    if n < 1:
        raise GfimuError(f"{source}: t must be a non-empty 1-D array of sample times")
    if "gyro" in arrays and not gyro_axes:
        raise GfimuError(f"{source}: gyro outputs are stored but gyro_axes is empty")
    return Simulation(
        t=frozen(arrays["t"]),
        y=frozen(arrays["y"]),
        truth=frozen(arrays["truth"]),
        omega=frozen(arrays["omega"]),
        gyro=frozen(arrays["gyro"]) if "gyro" in arrays else None,
        fs=fs,
        seed=seed,
        gyro_axes=gyro_axes,
        layout=layout,
        accel_sd=frozen(arrays["accel_sd"]),
        bias=frozen(arrays.get("bias", np.full(n_sensors, np.nan))),
        scale_factor=frozen(arrays.get("scale_factor", np.full(n_sensors, np.nan))),
        positions=frozen(arrays.get("positions", layout.positions)),
        directions=frozen(arrays.get("directions", layout.directions)),
        gyro_bias=frozen(arrays.get("gyro_bias", np.full(3, np.nan))),
    )


def _split_csv(table: np.ndarray, meta: dict[str, Any]) -> dict[str, np.ndarray]:
    layout = meta.get("layout")
    sensors = layout.get("sensors") if isinstance(layout, dict) else None
    if not isinstance(sensors, list):
        raise GfimuError("the header line has no layout with a list of sensors")
    n_sensors = len(sensors)
    width = 1 + n_sensors + 12 + 3
    has_gyro = table.shape[1] == width + 3
    if table.shape[1] not in (width, width + 3):
        raise ValueError(f"expected {width} or {width + 3} columns, got {table.shape[1]}")
    out = {
        "t": table[:, 0],
        "y": table[:, 1 : 1 + n_sensors],
        "truth": table[:, 1 + n_sensors : 13 + n_sensors],
        "omega": table[:, 13 + n_sensors : 16 + n_sensors],
        "accel_sd": np.asarray(meta.get("accel_sd", [np.nan] * n_sensors), dtype=float),
    }
    if has_gyro:
        out["gyro"] = table[:, width:]
    return out


def _readonly(arr: np.ndarray) -> np.ndarray:
    """Mark a freshly made array read-only (no copy: nobody else holds it)."""
    arr.setflags(write=False)
    return arr


@legacy_arguments(old_order=("layout", "trajectory", "fs", "duration", "noise", "seed"))
def simulate(
    layout: Layout,
    trajectory: Trajectory,
    fs: float | None = None,
    duration: float | None = None,
    *,
    noise: AccelNoise | None = None,
    seed: int = 0,
    gyro_axes: str = "",
    gyro_noise: GyroNoise | None = None,
    sample_age: object = None,
    clock: object = None,
) -> Simulation:
    """Simulate ``layout`` on ``trajectory``: n = round(duration * fs) samples at t_0 + i / fs.

    Parameters
    ----------
    layout : Layout
        The nominal accelerometer array.
    trajectory : Trajectory
        From :mod:`gfimu.trajectories`.
    fs : float
        Sampling rate, Hz. Optional for a uniformly sampled :func:`~gfimu.trajectories.from_arrays`
        trajectory (its own rate).
    duration : float
        Length, s. Optional for a :func:`~gfimu.trajectories.from_arrays` trajectory (all of it).
    noise : AccelNoise, optional
        Accelerometer errors; None gives exact outputs (Eq. 2).
    seed : int, default 0
        The same seed gives the same samples, always.
    gyro_axes : str, default ""
        Axes with gyroscopes (GR-IMU), e.g. "yz": their outputs come back in ``gyro``.
    gyro_noise : GyroNoise, optional
        Gyro errors (needs ``gyro_axes``).
    sample_age : (n, K) array_like or callable, optional
        Channels sampled before the record time, s: accelerometer channel ``i`` of sample ``k``
        is the exact output (Eq. 2) at ``t[k] - sample_age[k, clock[i]]``, its errors (gain,
        bias, noise) those of sample ``k``. A callable takes the (n,) sample times and returns
        the (n, K) ages (a sawtooth per chip, say). The gyros read at ``t``. Needs a trajectory
        defined at ``t - age``.
    clock : (N,) array_like of int, optional
        The clock of each accelerometer channel, ``0 .. K-1``. Default with ``K == N``: a clock
        per channel; otherwise required.

    Returns
    -------
    Simulation

    Raises
    ------
    GfimuError
        For a non-positive or non-finite ``fs`` or ``duration``, negative noise parameters,
        noise given per sensor for another number of sensors, ``gyro_noise`` without
        ``gyro_axes``, or a ``from_arrays`` trajectory shorter than the simulation.

    Examples
    --------
    >>> import gfimu
    >>> lay = gfimu.presets.get("son2026_fig6", l=0.05)
    >>> sim = gfimu.simulate(lay, gfimu.trajectories.coning(), fs=100.0, duration=1.0,
    ...                      noise=gfimu.AccelNoise.rba500(), seed=7)
    >>> sim.y.shape, sim.truth.shape
    ((100, 9), (100, 12))
    """
    layout = as_layout(layout)
    if not isinstance(trajectory, Trajectory):
        raise GfimuError(
            f"trajectory must come from gfimu.trajectories (e.g. gfimu.trajectories.coning()), got {type(trajectory).__name__}"
        )
    if fs is None:
        if not isinstance(trajectory, Sampled) or trajectory.fs is None:
            raise GfimuError(
                "fs (Hz) is required (only a uniformly sampled from_arrays trajectory supplies its own)"
            )
        fs = trajectory.fs
    rate = as_positive(fs, "fs")
    if duration is None:
        if not isinstance(trajectory, Sampled):
            raise GfimuError("duration (s) is required for an analytic trajectory")
        span = (trajectory.end_time - trajectory.start_time) * rate
    else:
        span = as_positive(duration, "duration") * rate
    if not math.isfinite(span) or span > 2.0**62:
        raise GfimuError(
            f"duration * fs = {span:g} samples is more than any machine holds; simulate shorter runs"
        )
    n = round(span) + (1 if duration is None else 0)
    if n < 1:
        raise GfimuError(f"duration * fs must give at least one sample, got {duration} s * {rate} Hz")
    if noise is not None and not isinstance(noise, AccelNoise):
        raise GfimuError(f"noise must be a gfimu.AccelNoise or None, got {type(noise).__name__}")
    if gyro_noise is not None and not isinstance(gyro_noise, GyroNoise):
        raise GfimuError(f"gyro_noise must be a gfimu.GyroNoise or None, got {type(gyro_noise).__name__}")
    g = canonical_gyro_axes(gyro_axes)
    if gyro_noise is not None and not g:
        raise GfimuError(
            "gyro_noise is given but gyro_axes is empty: name the axes with gyros, e.g. gyro_axes='yz'"
        )
    s = as_seed(seed)
    width = 1 + layout.n + 12 + 3 + (3 if g else 0)
    check_memory("duration", n * width * 8.0, f"duration * fs = {shown(n)} samples of {width} values")
    accel = None if noise is None or noise.is_exact() else noise.table(layout.n)
    kind, params, samples = trajectory._core_args()
    r = _core.simulate(
        layout.positions,
        layout.directions,
        kind,
        params,
        samples,
        rate,
        n,
        s,
        accel,
        g,
        gyro_noise.table() if gyro_noise is not None else None,
    )
    y = np.asarray(r.y)
    ages, clocks = _timing(sample_age, clock, np.asarray(r.t), layout.n)
    if ages is not None and clocks is not None:
        y = y + _age_shift(trajectory, np.asarray(r.t), ages[:, clocks], r)
    return Simulation(
        t=_readonly(r.t),
        y=_readonly(y),
        truth=_readonly(r.truth),
        omega=_readonly(r.omega),
        gyro=_readonly(r.gyro) if r.gyro is not None else None,
        fs=rate,
        seed=s,
        gyro_axes=g,
        layout=layout,
        accel_sd=_readonly(r.white_sd),
        bias=_readonly(r.bias),
        scale_factor=_readonly(r.scale_factor),
        positions=_readonly(r.positions),
        directions=_readonly(r.directions),
        gyro_bias=_readonly(r.gyro_bias),
        trajectory=trajectory,
        noise=noise,
        gyro_noise=gyro_noise,
        sample_age=None if ages is None else _readonly(ages),
        clock=None if clocks is None else _readonly(clocks),
    )


def _timing(
    sample_age: object, clock: object, t: np.ndarray, n_channels: int
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The (n, K) ages and (N,) clocks of :func:`simulate`, checked."""
    if sample_age is None:
        if clock is not None:
            raise GfimuError("clock is given but sample_age is None")
        return None, None
    raw = sample_age(t.copy()) if callable(sample_age) else sample_age
    try:
        ages = np.array(raw, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise GfimuError(f"sample_age cannot be read as an array of numbers ({exc})") from None
    if ages.ndim != 2 or ages.shape[0] != t.size or ages.shape[1] == 0:
        raise GfimuError(
            f"sample_age must be ({t.size}, K): one age (s) per sample and clock, got shape {ages.shape}"
        )
    if not np.all(np.isfinite(ages)):
        raise GfimuError("sample_age must be finite (s)")
    k = ages.shape[1]
    if clock is None:
        if k != n_channels:
            raise GfimuError(f"clock is needed: sample_age has {k} clocks for {n_channels} channels")
        clocks = np.arange(n_channels)
    else:
        c = np.asarray(clock)
        if c.shape != (n_channels,) or not np.issubdtype(c.dtype, np.integer):
            raise GfimuError(
                f"clock must be {n_channels} integer clock indices, got {c.dtype} shape {c.shape}"
            )
        if np.any(c < 0) or np.any(c >= k):
            raise GfimuError(f"clock indices must be in [0, {k}) (the columns of sample_age)")
        clocks = c.astype(np.int64)
    return ages, clocks


def _age_shift(trajectory: Trajectory, t: np.ndarray, age: np.ndarray, r: Any) -> np.ndarray:
    """``gain_i (y_i(t - age_i) - y_i(t))`` of the exact outputs (Eq. 2), (n, N)."""
    h = _core.h_matrix(np.ascontiguousarray(r.positions), np.ascontiguousarray(r.directions))
    gain = 1.0 + np.asarray(r.scale_factor)
    now = _variables(trajectory.evaluate(t)) @ h.T
    out = np.empty_like(now)
    for i in range(h.shape[0]):
        out[:, i] = _variables(trajectory.evaluate(t - age[:, i])) @ h[i]
    return gain * (out - now)


def _variables(m: Any) -> np.ndarray:
    """The 12 variables (:data:`gfimu.VARIABLES` order) of a motion, (n, 12)."""
    w = np.asarray(m.omega)
    q = np.column_stack([w[:, 1] * w[:, 2], w[:, 0] * w[:, 2], w[:, 0] * w[:, 1], w**2])
    return np.column_stack([np.asarray(m.omega_dot), q, np.asarray(m.f)])
