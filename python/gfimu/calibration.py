"""Calibration of an accelerometer array (and its gyros) from a recording.

Model and method
----------------
Per accelerometer channel ``j`` a bias ``b_j`` (m/s^2), a gain ``g_j`` and a unit sensing
direction ``d_j`` (misalignment included), and a position ``r_j`` (m, shared by channels at the
same nominal position, e.g. the three axes of one IMU); per gyro channel a bias, gain and
direction, and the delay ``tau`` of the gyro stream behind the accelerometers (s):

* at rest in orientation ``m``: ``y = g_j d_j . f_m + b_j`` with ``|f_m| = gravity`` (the
  multi-position calibration) and ``y_gyro = b_i``;
* in motion: ``y = g_j d_j . (s + wdot x r_j + w x (w x r_j)) + b_j`` and
  ``y_gyro = g_i d_i . (w(t - tau)) + b_i``, with the motion ``w, wdot, s`` of every sample
  unknown.

:func:`calibrate` estimates everything jointly by maximum likelihood (Carlsson, Skog & Jaldén,
"Self-Calibration of Inertial Sensor Arrays", IEEE Sensors J. 21(6):8451-8463, 2021), with the
noise of every channel at rest and in motion estimated too, and reports each parameter's
standard deviation from the Fisher information (the motion marginalised). NaN and saturated
samples are missing data (a saturated gyro gives the sign of its rate, no value).

Gauges (what no recording can determine, fixed by convention):

* rotation: the array frame is that of the reference directions (the nominal layout, or the
  prior's): the calibrated sensing vectors are not rotated against them as a whole,
  ``sum_j g_j d_j x d_ref_j = 0`` (orthogonal Procrustes);
* origin: the mean of the calibrated positions equals the reference's (with one position per
  channel of a triad array: the mean of each axis's channels, see :func:`calibrate`);
* scale of positions against gyro gains: the mean gyro gain equals the reference's (1 for a
  nominal start), as in Carlsson et al., or (``scale_gauge="positions"``) the RMS spread of the
  positions equals the reference's.

Example
-------
>>> import gfimu  # doctest: +SKIP
>>> rec = gfimu.io.read_mimu4444("data/mimu4444/exp_1.bin")  # doctest: +SKIP
>>> cal = gfimu.calibration.calibrate(rec)  # doctest: +SKIP
>>> print(cal)  # doctest: +SKIP
>>> rec_c = cal.apply(rec)  # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from gfimu import _core
from gfimu._core import GfimuError
from gfimu.io.recording import ArrayRecording
from gfimu.layout import Layout

#: Default magnitude of gravity, m/s^2 (pass your local value for the best gains: the gains
#: scale with it).
GRAVITY = 9.81

#: With ``dynamic="auto"`` the samples in motion are used only when at least this many of them
#: turn fast enough: centripetal acceleration at the RMS radius of the array above 10 times
#: the accelerometer noise at rest (slow turns between static orientations barely determine
#: positions, and a prior then gives better ones).
MIN_RICH_SAMPLES = 200

FILE_FORMAT = "gfimu-calibration"
FILE_VERSION = 1

ESTIMATED = "estimated"
FROM_PRIOR = "from prior"
NOMINAL = "nominal"
_STATUS = {0: ESTIMATED, 1: None, 2: None}


def _recording(rec: object) -> ArrayRecording:
    if not isinstance(rec, ArrayRecording):
        raise GfimuError(f"rec must be a gfimu.io.ArrayRecording, got {type(rec).__name__}")
    return rec


def static_intervals(
    rec: ArrayRecording,
    *,
    window: float = 0.5,
    threshold: float = 3.0,
    min_duration: float = 2.0,
    margin: float = 0.25,
    floor_quantile: float = 0.1,
    use_gyro: bool = True,
) -> list[tuple[int, int]]:
    """The intervals at rest of a recording, detected automatically.

    A sample is at rest when over a centred window every channel's standard deviation is below
    ``threshold`` times its noise floor (the ``floor_quantile`` quantile of its windowed
    standard deviations over the recording) and every gyro's windowed mean is within
    ``threshold`` noise floors of its level at rest (so a slow steady turn is not rest). Runs
    of at least ``min_duration`` are kept, shortened by ``margin`` at both ends.

    Parameters
    ----------
    rec : ArrayRecording
    window : float
        Window of the statistics, s (default 0.5).
    threshold : float
        Multiple of the noise floor (> 1, default 3).
    min_duration : float
        Shortest interval kept, s (default 2).
    margin : float
        Cut at both ends of each interval, s (default 0.25).
    floor_quantile : float
        Quantile taken as the noise floor, in (0, 1) (default 0.1: at least 10 % of the
        recording must be at rest).
    use_gyro : bool
        Use the gyros too (default True; ignored without gyros).

    Returns
    -------
    list of (int, int)
        Half-open sample ranges ``(start, stop)`` in increasing order.
    """
    rec = _recording(rec)
    fs = float(rec.fs)
    for name, v in (("window", window), ("min_duration", min_duration), ("margin", margin)):
        if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
            raise GfimuError(f"{name} must be a non-negative number of seconds, got {v!r}")
    iv = _core.static_intervals(
        np.ascontiguousarray(rec.accel),
        rec.accel_range,
        np.ascontiguousarray(rec.gyro) if (use_gyro and rec.gyro is not None) else None,
        rec.gyro_range,
        window=max(3, round(window * fs) | 1),
        threshold=float(threshold),
        floor_quantile=float(floor_quantile),
        min_length=round(min_duration * fs),
        margin=round(margin * fs),
    )
    return [(int(a), int(b)) for a, b in iv]


def dynamic_phase(rec: ArrayRecording, intervals: Sequence[tuple[int, int]] | None = None) -> tuple[int, int]:
    """The longest stretch of samples between intervals at rest (or before the first / after
    the last), as ``(start, stop)``: the dynamic phase of a calibration recording."""
    rec = _recording(rec)
    iv = static_intervals(rec) if intervals is None else _check_intervals(intervals, rec.n)
    edges = [0] + [x for a, b in iv for x in (a, b)] + [rec.n]
    gaps = [(edges[2 * k], edges[2 * k + 1]) for k in range(len(edges) // 2)]
    start, stop = max(gaps, key=lambda g: g[1] - g[0])
    if stop <= start:
        raise GfimuError("the recording has no samples outside its intervals at rest")
    return int(start), int(stop)


def _check_intervals(intervals: object, n: int) -> list[tuple[int, int]]:
    try:
        iv = [(int(a), int(b)) for a, b in intervals]  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise GfimuError("intervals must be a sequence of (start, stop) sample indices") from None
    for a, b in iv:
        if not 0 <= a < b <= n:
            raise GfimuError(f"intervals: ({a}, {b}) is not a non-empty range of the {n} samples")
    return sorted(iv)


def _ro(x: object) -> np.ndarray:
    a = np.array(x, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class ArrayCalibration:
    """The calibration of one board: per-channel parameters with standard deviations.

    Accelerometer arrays are (N,) or (N, 3), gyro arrays (M,) or (M, 3), in the array frame of
    the layout the calibration was made with (see the module's gauges). Standard deviations
    come from the Fisher information; they are NaN where a value was not estimated from the
    recording (``status`` says why: ``"estimated"``, ``"from prior"`` (not identifiable here;
    value and std from the prior), ``"nominal"`` (not identifiable, no prior: nominal value)).

    Attributes
    ----------
    names, gyro_names : tuple of str
        Channel names (as in the recording's layout and gyro names).
    accel_bias, accel_bias_std : (N,) m/s^2
    accel_gain, accel_gain_std : (N,)
    accel_directions, accel_directions_std : (N, 3) unit vector and per-component std
    accel_positions, accel_positions_std : (N, 3) m
    accel_noise_sd : (N,) m/s^2, white noise at rest (per sample)
    accel_dynamic_sd : (N,) m/s^2, residual sd in motion (model error included; NaN without
        a dynamic phase)
    accel_static_rms : (N,) m/s^2, RMS of the channel's residuals over the intervals at rest
        (keyword; a channel far above the others drifts or is not linear)
    gyro_bias, gyro_bias_std : (M,) rad/s
    gyro_gain, gyro_gain_std : (M,)
    gyro_directions, gyro_directions_std : (M, 3)
    gyro_time_offset, gyro_time_offset_std : (M,) s, delay of each gyro behind the
        accelerometers (a gyro sample at t shows the rate at t - offset)
    gyro_noise_sd, gyro_dynamic_sd : (M,) rad/s
    gravity : float, m/s^2 used
    status : mapping of parameter kind -> tuple of per-channel status strings
    summary : mapping of fit statistics (residuals, counts, gauges, source, ...)
    covariance : (p, p) ndarray or None, of the estimated parameters in the order of
        ``parameter_names`` (kept in memory only, not in files)
    """

    names: tuple[str, ...]
    accel_bias: np.ndarray
    accel_bias_std: np.ndarray
    accel_gain: np.ndarray
    accel_gain_std: np.ndarray
    accel_directions: np.ndarray
    accel_directions_std: np.ndarray
    accel_positions: np.ndarray
    accel_positions_std: np.ndarray
    accel_noise_sd: np.ndarray
    accel_dynamic_sd: np.ndarray
    gyro_names: tuple[str, ...] = ()
    gyro_bias: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gyro_bias_std: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gyro_gain: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gyro_gain_std: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gyro_directions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    gyro_directions_std: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    gyro_time_offset: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gyro_time_offset_std: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gyro_noise_sd: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gyro_dynamic_sd: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gravity: float = GRAVITY
    status: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    summary: Mapping[str, Any] = field(default_factory=dict)
    accel_static_rms: np.ndarray | None = field(default=None, kw_only=True)
    covariance: np.ndarray | None = field(default=None, kw_only=True)
    parameter_names: tuple[str, ...] = field(default=(), kw_only=True)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        names = tuple(self.names)
        n = len(names)
        if n == 0:
            raise GfimuError("names: a calibration needs at least one accelerometer channel")
        set_(self, "names", names)
        gnames = tuple(self.gyro_names)
        m = len(gnames)
        set_(self, "gyro_names", gnames)
        if self.accel_static_rms is None:
            set_(self, "accel_static_rms", np.full(n, np.nan))
        shapes = {
            "accel_static_rms": (n,),
            "accel_bias": (n,),
            "accel_bias_std": (n,),
            "accel_gain": (n,),
            "accel_gain_std": (n,),
            "accel_directions": (n, 3),
            "accel_directions_std": (n, 3),
            "accel_positions": (n, 3),
            "accel_positions_std": (n, 3),
            "accel_noise_sd": (n,),
            "accel_dynamic_sd": (n,),
            "gyro_bias": (m,),
            "gyro_bias_std": (m,),
            "gyro_gain": (m,),
            "gyro_gain_std": (m,),
            "gyro_directions": (m, 3),
            "gyro_directions_std": (m, 3),
            "gyro_time_offset": (m,),
            "gyro_time_offset_std": (m,),
            "gyro_noise_sd": (m,),
            "gyro_dynamic_sd": (m,),
        }
        for key, shape in shapes.items():
            try:
                a = np.asarray(getattr(self, key), dtype=np.float64)
            except (TypeError, ValueError):
                raise GfimuError(f"{key} must be an array of numbers") from None
            if a.shape != shape:
                raise GfimuError(f"{key} must have shape {shape}, got {a.shape}")
            set_(self, key, _ro(a))
        for key in (
            "accel_bias",
            "accel_gain",
            "accel_directions",
            "accel_positions",
            "gyro_bias",
            "gyro_gain",
            "gyro_directions",
            "gyro_time_offset",
        ):
            if not np.all(np.isfinite(getattr(self, key))):
                raise GfimuError(f"{key} must be finite")
        if np.any(self.accel_gain <= 0) or np.any(self.gyro_gain <= 0):
            raise GfimuError("gains must be positive")
        for key in ("accel_directions", "gyro_directions"):
            d = getattr(self, key)
            if d.size and not np.allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-9):
                set_(self, key, _ro(d / np.linalg.norm(d, axis=1, keepdims=True)))
        g = float(self.gravity)
        if not (math.isfinite(g) and g > 0):
            raise GfimuError(f"gravity must be positive, got {self.gravity!r}")
        set_(self, "gravity", g)
        status = {}
        for key, vals in dict(self.status).items():
            status[str(key)] = tuple(str(v) for v in vals)
        set_(self, "status", MappingProxyType(status))
        set_(self, "summary", MappingProxyType(dict(self.summary)))
        if self.covariance is not None:
            set_(self, "covariance", _ro(self.covariance))
        set_(self, "parameter_names", tuple(self.parameter_names))

    # -- shape ------------------------------------------------------------------------------
    @property
    def n_accel(self) -> int:
        """Number of accelerometer channels N."""
        return len(self.names)

    @property
    def n_gyro(self) -> int:
        """Number of gyro channels M."""
        return len(self.gyro_names)

    @property
    def layout(self) -> Layout:
        """The calibrated layout: calibrated positions and unit directions."""
        return Layout(self.accel_positions, self.accel_directions, self.names, title="calibrated")

    def check_recording(self, rec: ArrayRecording) -> None:
        """Raise :class:`GfimuError` unless ``rec`` has this calibration's channels."""
        rec = _recording(rec)
        src = rec.meta.get("source", "the recording")
        if rec.n_accel != self.n_accel:
            raise GfimuError(
                f"calibration for another layout: it has {self.n_accel} accelerometer channels, "
                f"{src} has {rec.n_accel}"
            )
        if tuple(rec.layout.names) != self.names:
            diff = next(
                i for i, (a, b) in enumerate(zip(rec.layout.names, self.names, strict=True)) if a != b
            )
            raise GfimuError(
                f"calibration for another layout: accelerometer channel {diff} is {self.names[diff]!r} "
                f"in the calibration, {rec.layout.names[diff]!r} in {src}"
            )
        if rec.gyro is not None and self.n_gyro and rec.n_gyro != self.n_gyro:
            raise GfimuError(
                f"calibration for another layout: it has {self.n_gyro} gyro channels, {src} has {rec.n_gyro}"
            )
        if rec.gyro is not None and self.n_gyro and tuple(rec.gyro_names or ()) != self.gyro_names:
            raise GfimuError(f"calibration for another layout: the gyro channel names of {src} differ")

    # -- applying ---------------------------------------------------------------------------
    def apply(self, rec: ArrayRecording) -> ArrayRecording:
        """The recording with corrected channels and the calibrated layout.

        Accelerometers: ``(y - bias) / gain``, layout with the calibrated positions and
        directions. Gyros: ``(y - bias) / gain``, resampled at ``t + time_offset`` (linear
        interpolation; an interpolated sample next to a saturated one takes the saturated
        value), calibrated directions. NaN stays NaN (and a sample interpolated from a NaN is
        NaN). Saturation is carried over conservatively: the new range is the smallest
        corrected full scale over the channels, ``min_j (range - |bias_j|) / gain_j``, so every
        saturated sample is still ``|value| >= range`` (and a few samples within a bias of full
        scale count as saturated too).

        A calibration without gyros leaves a recording's gyros as they are.

        Raises
        ------
        GfimuError
            For a recording with other channels (count or names).
        """
        self.check_recording(rec)
        with np.errstate(invalid="ignore"):
            accel = (rec.accel - self.accel_bias) / self.accel_gain
        arange = _corrected_range(rec.accel_range, self.accel_bias, self.accel_gain)
        kw: dict[str, Any] = {}
        if rec.gyro is not None and self.n_gyro:
            with np.errstate(invalid="ignore"):
                g = (rec.gyro - self.gyro_bias) / self.gyro_gain
                sat = np.abs(rec.gyro) >= rec.gyro_range
            g = _shift(rec.t, g, sat, self.gyro_time_offset)
            kw.update(
                gyro=g,
                gyro_directions=self.gyro_directions,
                gyro_range=_corrected_range(rec.gyro_range, self.gyro_bias, self.gyro_gain),
            )
        meta = dict(rec.meta)
        meta["calibration"] = {
            "source": str(self.summary.get("source", "")),
            "gravity": self.gravity,
            "gyro_time_offset_applied": bool("gyro" in kw and np.any(self.gyro_time_offset != 0)),
        }
        layout = Layout(
            self.accel_positions,
            self.accel_directions,
            self.names,
            title=(rec.layout.title + " (calibrated)").strip(),
            gyro_axes=rec.layout.gyro_axes,
        )
        return dataclasses.replace(rec, accel=accel, layout=layout, accel_range=arange, meta=meta, **kw)

    # -- report -----------------------------------------------------------------------------
    def __str__(self) -> str:
        return report(self)

    def __repr__(self) -> str:
        src = self.summary.get("source", "")
        return f"ArrayCalibration(accel={self.n_accel}, gyro={self.n_gyro}, source={src!r})"

    # -- files ------------------------------------------------------------------------------
    def as_dict(self) -> dict[str, Any]:
        """A JSON/TOML-ready description (NaN standard deviations as None)."""

        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        def vec(v: np.ndarray) -> list[float | None]:
            return [num(x) for x in v]

        st = self.status
        accel = []
        for j, name in enumerate(self.names):
            accel.append(
                {
                    "name": name,
                    "bias": float(self.accel_bias[j]),
                    "bias_std": num(self.accel_bias_std[j]),
                    "gain": float(self.accel_gain[j]),
                    "gain_std": num(self.accel_gain_std[j]),
                    "direction": vec(self.accel_directions[j]),
                    "direction_std": vec(self.accel_directions_std[j]),
                    "position": vec(self.accel_positions[j]),
                    "position_std": vec(self.accel_positions_std[j]),
                    "noise_sd": num(self.accel_noise_sd[j]),
                    "dynamic_sd": num(self.accel_dynamic_sd[j]),
                    "static_rms": num(np.asarray(self.accel_static_rms)[j]),
                    "status": {k: st[k][j] for k in ("bias", "vector", "position") if k in st},
                }
            )
        gyro = []
        for i, name in enumerate(self.gyro_names):
            gyro.append(
                {
                    "name": name,
                    "bias": float(self.gyro_bias[i]),
                    "bias_std": num(self.gyro_bias_std[i]),
                    "gain": float(self.gyro_gain[i]),
                    "gain_std": num(self.gyro_gain_std[i]),
                    "direction": vec(self.gyro_directions[i]),
                    "direction_std": vec(self.gyro_directions_std[i]),
                    "time_offset": float(self.gyro_time_offset[i]),
                    "time_offset_std": num(self.gyro_time_offset_std[i]),
                    "noise_sd": num(self.gyro_noise_sd[i]),
                    "dynamic_sd": num(self.gyro_dynamic_sd[i]),
                    "status": {
                        k: st["gyro_" + k][i] for k in ("bias", "vector", "time_offset") if "gyro_" + k in st
                    },
                }
            )
        summary: dict[str, Any] = {
            k: v for k, v in self.summary.items() if isinstance(v, str | int | float | bool)
        }
        summary = {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in summary.items()
        }
        return {
            "format": FILE_FORMAT,
            "version": FILE_VERSION,
            "gravity": self.gravity,
            "summary": summary,
            "accel": accel,
            "gyro": gyro,
        }

    @classmethod
    def from_dict(cls, data: object, *, source: str = "calibration") -> ArrayCalibration:
        """Read :meth:`as_dict` output. Errors name the field."""
        if not isinstance(data, dict):
            raise GfimuError(f"{source}: expected a table of calibration fields, got {type(data).__name__}")
        if data.get("format") != FILE_FORMAT:
            raise GfimuError(f"{source}: format must be {FILE_FORMAT!r}, got {data.get('format')!r}")
        if data.get("version") != FILE_VERSION:
            raise GfimuError(
                f"{source}: version {data.get('version')!r} is not supported (this gfimu reads {FILE_VERSION})"
            )
        known = {"format", "version", "gravity", "summary", "accel", "gyro"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise GfimuError(f"{source}: unknown field(s) {', '.join(unknown)}")

        def number(v: object, where: str, *, optional: bool = False) -> float:
            if v is None or (isinstance(v, str) and v.lower() == "nan"):
                if optional:
                    return math.nan
                raise GfimuError(f"{where}: a number is required")
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise GfimuError(f"{where}: expected a number, got {v!r}")
            return float(v)

        def vector(v: object, where: str, *, optional: bool = False) -> list[float]:
            if not (isinstance(v, list) and len(v) == 3):
                raise GfimuError(f"{where}: expected a list of 3 numbers, got {v!r}")
            return [number(x, f"{where}[{k}]", optional=optional) for k, x in enumerate(v)]

        accel = data.get("accel")
        if not isinstance(accel, list) or not accel:
            raise GfimuError(f"{source}: accel must be a non-empty list of channel tables")
        gyro = data.get("gyro", [])
        if not isinstance(gyro, list):
            raise GfimuError(f"{source}: gyro must be a list of channel tables")
        cols: dict[str, list[Any]] = {}
        status: dict[str, list[str]] = {}

        def put(key: str, value: Any) -> None:
            cols.setdefault(key, []).append(value)

        a_fields = {
            "name",
            "bias",
            "bias_std",
            "gain",
            "gain_std",
            "direction",
            "direction_std",
            "position",
            "position_std",
            "noise_sd",
            "dynamic_sd",
            "static_rms",
            "status",
        }
        for j, ch in enumerate(accel):
            w = f"{source}: accel[{j}]"
            if not isinstance(ch, dict):
                raise GfimuError(f"{w} must be a table")
            extra = sorted(set(ch) - a_fields)
            if extra:
                raise GfimuError(f"{w}: unknown field(s) {', '.join(extra)}")
            name = ch.get("name")
            if not isinstance(name, str) or not name:
                raise GfimuError(f"{w}.name: expected a non-empty string")
            put("names", name)
            put("accel_bias", number(ch.get("bias"), f"{w}.bias"))
            put("accel_bias_std", number(ch.get("bias_std"), f"{w}.bias_std", optional=True))
            put("accel_gain", number(ch.get("gain"), f"{w}.gain"))
            put("accel_gain_std", number(ch.get("gain_std"), f"{w}.gain_std", optional=True))
            put("accel_directions", vector(ch.get("direction"), f"{w}.direction"))
            put(
                "accel_directions_std",
                vector(ch.get("direction_std", [None] * 3), f"{w}.direction_std", optional=True),
            )
            put("accel_positions", vector(ch.get("position"), f"{w}.position"))
            put(
                "accel_positions_std",
                vector(ch.get("position_std", [None] * 3), f"{w}.position_std", optional=True),
            )
            put("accel_noise_sd", number(ch.get("noise_sd"), f"{w}.noise_sd", optional=True))
            put("accel_dynamic_sd", number(ch.get("dynamic_sd"), f"{w}.dynamic_sd", optional=True))
            put("accel_static_rms", number(ch.get("static_rms"), f"{w}.static_rms", optional=True))
            for k, v in dict(ch.get("status", {})).items():
                status.setdefault(k, []).append(str(v))
        g_fields = {
            "name",
            "bias",
            "bias_std",
            "gain",
            "gain_std",
            "direction",
            "direction_std",
            "time_offset",
            "time_offset_std",
            "noise_sd",
            "dynamic_sd",
            "status",
        }
        for i, ch in enumerate(gyro):
            w = f"{source}: gyro[{i}]"
            if not isinstance(ch, dict):
                raise GfimuError(f"{w} must be a table")
            extra = sorted(set(ch) - g_fields)
            if extra:
                raise GfimuError(f"{w}: unknown field(s) {', '.join(extra)}")
            name = ch.get("name")
            if not isinstance(name, str) or not name:
                raise GfimuError(f"{w}.name: expected a non-empty string")
            put("gyro_names", name)
            put("gyro_bias", number(ch.get("bias"), f"{w}.bias"))
            put("gyro_bias_std", number(ch.get("bias_std"), f"{w}.bias_std", optional=True))
            put("gyro_gain", number(ch.get("gain"), f"{w}.gain"))
            put("gyro_gain_std", number(ch.get("gain_std"), f"{w}.gain_std", optional=True))
            put("gyro_directions", vector(ch.get("direction"), f"{w}.direction"))
            put(
                "gyro_directions_std",
                vector(ch.get("direction_std", [None] * 3), f"{w}.direction_std", optional=True),
            )
            put("gyro_time_offset", number(ch.get("time_offset", 0.0), f"{w}.time_offset"))
            put(
                "gyro_time_offset_std",
                number(ch.get("time_offset_std"), f"{w}.time_offset_std", optional=True),
            )
            put("gyro_noise_sd", number(ch.get("noise_sd"), f"{w}.noise_sd", optional=True))
            put("gyro_dynamic_sd", number(ch.get("dynamic_sd"), f"{w}.dynamic_sd", optional=True))
            for k, v in dict(ch.get("status", {})).items():
                status.setdefault("gyro_" + k, []).append(str(v))
        if len(set(cols["names"])) != len(cols["names"]):
            raise GfimuError(f"{source}: accelerometer channel names must be distinct")
        summary = data.get("summary", {})
        if not isinstance(summary, dict):
            raise GfimuError(f"{source}: summary must be a table")
        kwargs: dict[str, Any] = {k: v for k, v in cols.items()}
        kwargs.setdefault("gyro_names", [])
        for key in (
            "gyro_bias",
            "gyro_bias_std",
            "gyro_gain",
            "gyro_gain_std",
            "gyro_time_offset",
            "gyro_time_offset_std",
            "gyro_noise_sd",
            "gyro_dynamic_sd",
        ):
            kwargs.setdefault(key, np.zeros(0))
        for key in ("gyro_directions", "gyro_directions_std"):
            kwargs.setdefault(key, np.zeros((0, 3)))
        try:
            return cls(
                gravity=number(data.get("gravity", GRAVITY), f"{source}: gravity"),
                status={k: tuple(v) for k, v in status.items()},
                summary={k: (math.nan if v is None else v) for k, v in summary.items()},
                **kwargs,
            )
        except GfimuError as exc:
            raise GfimuError(f"{source}: {exc}") from None

    def as_json(self, *, indent: int | None = 2) -> str:
        """The calibration as JSON text (standard deviations that do not exist are null)."""
        return json.dumps(self.as_dict(), indent=indent)

    def as_toml(self) -> str:
        """The calibration as TOML text (standard deviations that do not exist are nan)."""
        d = self.as_dict()

        def val(v: Any) -> str:
            if v is None:
                return "nan"
            if isinstance(v, bool):
                return "true" if v else "false"
            if isinstance(v, float):
                return repr(v) if math.isfinite(v) else "nan"
            if isinstance(v, int):
                return str(v)
            if isinstance(v, str):
                return json.dumps(v)
            if isinstance(v, list):
                return "[" + ", ".join(val(x) for x in v) + "]"
            if isinstance(v, dict):
                return "{ " + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + " }"
            raise TypeError(type(v))

        lines = [
            "# gfimu array calibration: SI units (m/s^2, rad/s, m, s), array frame;",
            "# y_corrected = (y - bias) / gain senses along `direction` at `position`.",
            f"format = {val(d['format'])}",
            f"version = {d['version']}",
            f"gravity = {val(d['gravity'])}",
            "",
            "[summary]",
        ]
        lines += [f"{k} = {val(v)}" for k, v in d["summary"].items()]
        for section in ("accel", "gyro"):
            for ch in d[section]:
                lines += ["", f"[[{section}]]"]
                lines += [f"{k} = {val(v)}" for k, v in ch.items()]
        return "\n".join(lines) + "\n"

    def to_file(self, path: str | Path) -> None:
        """Write the calibration; the format follows the suffix (``.toml`` or ``.json``)."""
        p = Path(path)
        text = {".toml": self.as_toml, ".json": self.as_json}.get(p.suffix.lower())
        if text is None:
            raise GfimuError(f"path: calibration files end in .toml or .json, got {p.name!r}")
        try:
            p.write_text(text(), encoding="utf-8")
        except OSError as exc:
            raise GfimuError(f"path: cannot write {p} ({exc.strerror})") from None

    @classmethod
    def from_file(cls, path: str | Path) -> ArrayCalibration:
        """Read a ``.toml`` or ``.json`` calibration file."""
        p = Path(path)
        suffix = p.suffix.lower()
        if suffix not in (".toml", ".json"):
            raise GfimuError(f"path: calibration files end in .toml or .json, got {p.name!r}")
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise GfimuError(f"path: cannot read {p} ({exc.strerror})") from None
        except UnicodeDecodeError:
            raise GfimuError(f"{p.name}: not a calibration file (not UTF-8 text)") from None
        try:
            data = tomllib.loads(text) if suffix == ".toml" else json.loads(text)
        except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
            kind = "TOML" if suffix == ".toml" else "JSON"
            raise GfimuError(f"{p.name}: not valid {kind} ({exc})") from None
        return cls.from_dict(data, source=p.name)


def _corrected_range(full: float, bias: np.ndarray, gain: np.ndarray) -> float:
    if not math.isfinite(full) or bias.size == 0:
        return full
    r = float(np.min((full - np.abs(bias)) / gain))
    return r if r > 0 else full


def _shift(t: np.ndarray, y: np.ndarray, sat: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Each column resampled at ``t + offset`` by linear interpolation; next to a saturated
    sample the saturated value, outside the recording NaN."""
    out = np.array(y)
    n = t.size
    for c in np.flatnonzero(offset != 0):
        tq = t + offset[c]
        k = np.searchsorted(t, tq, side="right")  # t[k-1] <= tq < t[k]
        lo = np.clip(k - 1, 0, n - 1)
        hi = np.clip(k, 0, n - 1)
        inside = (tq >= t[0]) & (tq <= t[-1])
        span = t[hi] - t[lo]
        with np.errstate(invalid="ignore", divide="ignore"):
            alpha = np.where(span > 0, (tq - t[lo]) / span, 0.0)
        col = y[:, c]
        v = (1 - alpha) * col[lo] + alpha * col[hi]
        s_lo, s_hi = sat[lo, c], sat[hi, c]
        v = np.where(s_lo & ((alpha < 0.5) | ~s_hi), col[lo], v)
        v = np.where(s_hi & ((alpha >= 0.5) | ~s_lo), col[hi], v)
        v[~inside] = np.nan
        out[:, c] = v
    return out


def _groups(positions: np.ndarray) -> np.ndarray:
    """Group index of each channel: channels at identical positions share one, in order of
    first appearance."""
    seen: dict[tuple[float, ...], int] = {}
    out = np.empty(positions.shape[0], dtype=np.int64)
    for j, p in enumerate(positions):
        key = tuple(float(x) for x in p)
        out[j] = seen.setdefault(key, len(seen))
    return out


def _position_classes(directions: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Class of each position group for the origin condition.

    When every position group holds one channel and the channels fall into mutually
    orthogonal direction classes (e.g. the x, y and z channels of a triad array, each with its
    own position), a common shift of one class's positions only changes the specific force
    along that class's direction: the data barely determine it, so each class gets its own
    origin condition. Otherwise one condition on all groups.
    """
    n_groups = int(groups.max()) + 1
    sizes = np.bincount(groups, minlength=n_groups)
    if np.any(sizes > 1):
        return np.zeros(n_groups, dtype=np.int64)
    keys: dict[tuple[float, ...], int] = {}
    cls = np.empty(n_groups, dtype=np.int64)
    for j, d in enumerate(directions):
        cls[groups[j]] = keys.setdefault(tuple(np.round(d, 6)), len(keys))
    uniq = np.array([list(k) for k in keys])
    counts = np.bincount(cls, minlength=len(keys))
    orthogonal = len(keys) <= 3 and np.allclose(uniq @ uniq.T, np.eye(len(keys)), atol=1e-6)
    if len(keys) < 2 or not orthogonal or np.any(counts < 2):
        return np.zeros(n_groups, dtype=np.int64)
    return cls


def calibrate(
    rec: ArrayRecording,
    prior: ArrayCalibration | None = None,
    *,
    intervals: Sequence[tuple[int, int]] | None = None,
    gravity: float = GRAVITY,
    dynamic: str = "auto",
    positions: str = "channel",
    gyro_time_offset: str = "common",
    scale_gauge: str = "gyro",
    max_iterations: int = 100,
    tolerance: float = 1e-10,
    variance_rounds: int = 6,
) -> ArrayCalibration:
    """Calibrate an array from a recording (multi-position static + dynamic self-calibration).

    Parameters
    ----------
    rec : ArrayRecording
        A recording with intervals at rest in several orientations (for gains, directions and
        biases) and, for positions and gyro gains, directions and time offset, a dynamic phase
        with gyros.
    prior : ArrayCalibration, optional
        A calibration of the same board from another recording. It gives the starting point,
        the frame (the gauges are fixed against its directions and positions), and every value
        this recording cannot determine (e.g. positions and gyro gains when the dynamic phase
        is absent or its gyros are hidden), with its standard deviation. Biases are always
        re-estimated (turn-on biases change).
    intervals : sequence of (start, stop), optional
        The intervals at rest; default :func:`static_intervals`.
    gravity : float
        Magnitude of gravity, m/s^2 (default 9.81; use the local value, gains scale with it).
    dynamic : {"auto", "on", "off"}
        Use the samples outside the intervals at rest whose gyros (valid or saturated) see
        every axis: "auto" when there are at least 100 of them and :data:`MIN_RICH_SAMPLES`
        turn fast (see there), "on" whenever there are 100 (an error otherwise), "off" (static
        calibration only).
    positions : {"channel", "group", "fixed"}
        One position per channel (default: the three axes of a MEMS accelerometer sense at
        points a fraction of a millimetre apart, which shows at high rates), one per group of
        channels at the same nominal position (e.g. per IMU), or none estimated (nominal or
        prior). With one position per channel of a triad array the mean position of each
        axis's channels is fixed like the origin (a common shift of them is, to the order of
        the misalignments, a specific force along that axis).
    gyro_time_offset : {"common", "group", "none"}
        One delay of the gyro stream behind the accelerometers (default), one per gyro group
        (gyros at the same nominal position, e.g. per IMU), or none.
    scale_gauge : {"gyro", "positions"}
        What fixes the scale of positions against gyro gains (see the module docs).
    max_iterations, tolerance, variance_rounds
        Levenberg-Marquardt iterations per fit, relative decrease of the cost at convergence,
        and the largest number of fits with re-estimated noise variances.

    Returns
    -------
    ArrayCalibration

    Raises
    ------
    GfimuError
        For a prior of another layout, bad options, or a recording without intervals at rest
        and without a usable dynamic phase.
    """
    rec = _recording(rec)
    if prior is not None:
        if not isinstance(prior, ArrayCalibration):
            raise GfimuError(f"prior must be an ArrayCalibration, got {type(prior).__name__}")
        prior.check_recording(rec)
        if rec.gyro is not None and prior.n_gyro == 0:
            raise GfimuError("prior: calibration for another layout: it has no gyro channels")
    for name, v, ok in (
        ("dynamic", dynamic, ("auto", "on", "off")),
        ("positions", positions, ("group", "channel", "fixed")),
        ("gyro_time_offset", gyro_time_offset, ("common", "group", "none")),
        ("scale_gauge", scale_gauge, ("gyro", "positions")),
    ):
        if v not in ok:
            raise GfimuError(f"{name} must be one of {', '.join(map(repr, ok))}, got {v!r}")
    g = float(gravity)
    if not (math.isfinite(g) and g > 0):
        raise GfimuError(f"gravity must be a positive number of m/s^2, got {gravity!r}")
    iv = static_intervals(rec) if intervals is None else _check_intervals(intervals, rec.n)
    lay = rec.layout
    n = rec.n_accel
    m = rec.n_gyro
    groups = np.arange(n) if positions == "channel" else _groups(lay.positions)
    n_groups = int(groups.max()) + 1
    if m:
        gyro_dirs = np.asarray(rec.gyro_directions)
        if gyro_time_offset == "group":
            dgroups = _groups(np.asarray(rec.gyro_positions))
        else:
            dgroups = np.zeros(m, dtype=np.int64)
    else:
        gyro_dirs = np.zeros((0, 3))
        dgroups = np.zeros(0, dtype=np.int64)
    n_delay = int(dgroups.max()) + 1 if m else 0
    if prior is None:
        k0 = lay.directions.copy()
        b0 = np.zeros(n)
        r_ch = lay.positions
        kg0 = gyro_dirs.copy()
        bg0 = np.zeros(m)
        tau_ch = np.zeros(m)
        ref_d, ref_r, ref_kg = lay.directions, lay.positions, gyro_dirs
    else:
        k0 = prior.accel_directions * prior.accel_gain[:, None]
        b0 = prior.accel_bias.copy()
        r_ch = prior.accel_positions
        kg0 = prior.gyro_directions * prior.gyro_gain[:, None] if m else np.zeros((0, 3))
        bg0 = prior.gyro_bias.copy() if m else np.zeros(0)
        tau_ch = prior.gyro_time_offset.copy() if m else np.zeros(0)
        ref_d, ref_r, ref_kg = prior.accel_directions, prior.accel_positions, kg0
    r0 = np.array([r_ch[groups == q].mean(axis=0) for q in range(n_groups)])
    ref_rg = np.array([np.asarray(ref_r)[groups == q].mean(axis=0) for q in range(n_groups)])
    tau0 = np.array([tau_ch[dgroups == q].mean() for q in range(n_delay)]) if m else np.zeros(0)
    classes = _position_classes(lay.directions, groups)
    res = _core.self_calibrate(
        np.ascontiguousarray(rec.accel),
        rec.accel_range,
        np.ascontiguousarray(rec.gyro) if m else None,
        rec.gyro_range,
        np.asarray(iv, dtype=np.int64).reshape(-1, 2),
        groups.astype(np.int64),
        dgroups.astype(np.int64),
        np.ascontiguousarray(k0, dtype=np.float64),
        np.ascontiguousarray(b0, dtype=np.float64),
        np.ascontiguousarray(r0, dtype=np.float64),
        np.ascontiguousarray(kg0, dtype=np.float64).reshape(m, 3),
        np.ascontiguousarray(bg0, dtype=np.float64),
        np.ascontiguousarray(tau0, dtype=np.float64),
        np.ascontiguousarray(ref_d, dtype=np.float64),
        np.ascontiguousarray(ref_rg, dtype=np.float64),
        np.ascontiguousarray(ref_kg, dtype=np.float64).reshape(m, 3),
        classes,
        estimate_accel_vector=True,
        estimate_position=positions != "fixed",
        estimate_gyro_vector=True,
        estimate_gyro_delay=gyro_time_offset != "none",
        dynamic=dynamic != "off" and m > 0,
        min_rich_samples=0 if dynamic == "on" else MIN_RICH_SAMPLES,
        scale_gauge=scale_gauge,
        gravity=g,
        max_iterations=int(max_iterations),
        tolerance=float(tolerance),
        variance_rounds=int(variance_rounds),
    )
    if dynamic == "on" and res.dynamic_samples.size == 0:
        raise GfimuError(
            "dynamic='on' but the recording has no usable dynamic phase (at least 100 samples outside "
            "the intervals at rest whose gyros see every axis)"
        )
    return _build(rec, prior, res, groups, dgroups, g, iv, int(classes.max()) + 1)


def _status(codes: np.ndarray, prior: ArrayCalibration | None) -> tuple[str, ...]:
    other = FROM_PRIOR if prior is not None else NOMINAL
    return tuple(ESTIMATED if c == 0 else other for c in codes)


def _build(
    rec: ArrayRecording,
    prior: ArrayCalibration | None,
    res: _core.SelfCalibration,
    groups: np.ndarray,
    dgroups: np.ndarray,
    gravity: float,
    iv: list[tuple[int, int]],
    classes: int,
) -> ArrayCalibration:
    m = rec.n_gyro
    st_vec = _status(res.accel_vector_status, prior)
    st_b = _status(res.accel_bias_status, prior)
    st_r = _status(res.position_status[groups], prior)
    gst_vec = _status(res.gyro_vector_status, prior)
    gst_b = _status(res.gyro_bias_status, prior)
    gst_tau = _status(res.gyro_delay_status[dgroups], prior) if m else ()

    def keep(est: np.ndarray, status: tuple[str, ...], prior_std: np.ndarray | None) -> np.ndarray:
        out = np.array(est, dtype=np.float64)
        for j, s in enumerate(status):
            if s == FROM_PRIOR and prior_std is not None:
                out[j] = prior_std[j]
        return out

    p = prior
    accel_gain_std = keep(res.accel_gain_std, st_vec, None if p is None else p.accel_gain_std)
    accel_dir_std = keep(res.accel_direction_std, st_vec, None if p is None else p.accel_directions_std)
    accel_bias_std = keep(res.accel_bias_std, st_b, None if p is None else p.accel_bias_std)
    pos = res.position[groups]
    pos_std = keep(res.position_std[groups], st_r, None if p is None else p.accel_positions_std)
    noise = np.array(res.accel_static_sd)
    if p is not None:
        noise = np.where(np.isfinite(noise), noise, p.accel_noise_sd)
    gyro_kw: dict[str, Any] = {}
    if m:
        gnoise = np.array(res.gyro_static_sd)
        if p is not None:
            gnoise = np.where(np.isfinite(gnoise), gnoise, p.gyro_noise_sd)
        gyro_kw = dict(
            gyro_names=rec.gyro_names,
            gyro_bias=res.gyro_bias,
            gyro_bias_std=keep(res.gyro_bias_std, gst_b, None if p is None else p.gyro_bias_std),
            gyro_gain=res.gyro_gain,
            gyro_gain_std=keep(res.gyro_gain_std, gst_vec, None if p is None else p.gyro_gain_std),
            gyro_directions=res.gyro_direction,
            gyro_directions_std=keep(
                res.gyro_direction_std, gst_vec, None if p is None else p.gyro_directions_std
            ),
            gyro_time_offset=res.gyro_delay[dgroups],
            gyro_time_offset_std=keep(
                res.gyro_delay_std[dgroups], gst_tau, None if p is None else p.gyro_time_offset_std
            ),
            gyro_noise_sd=gnoise,
            gyro_dynamic_sd=res.gyro_dynamic_sd,
        )
    status = {
        "bias": st_b,
        "vector": st_vec,
        "position": st_r,
        "gyro_bias": gst_b,
        "gyro_vector": gst_vec,
        "gyro_time_offset": gst_tau,
    }
    if not m:
        status = {k: v for k, v in status.items() if not k.startswith("gyro")}
    gauges = []
    if res.gauge_rotation:
        gauges.append("rotation")
    if res.gauge_translation:
        gauges.append("origin" if classes == 1 else f"origin (per axis, {classes} classes of channels)")
    if res.gauge_scale:
        gauges.append(f"scale ({res.gauge_scale})")
    summary = {
        "source": str(rec.meta.get("source", "")),
        "prior": "" if p is None else str(p.summary.get("source", "")) or "given",
        "samples": rec.n,
        "intervals": len(iv),
        "static_samples": int(sum(b - a for a, b in iv)),
        "dynamic_samples": int(res.dynamic_samples.size),
        "static_rms": float(res.static_rms),
        "static_gyro_rms": float(res.static_gyro_rms),
        "static_variance_factor": float(res.static_variance_factor),
        "dynamic_rms": float(res.dynamic_rms),
        "dynamic_gyro_rms": float(res.dynamic_gyro_rms),
        "iterations": int(res.iterations),
        "converged": bool(res.converged),
        "null_directions": int(res.null_directions),
        "gauges": ", ".join(gauges) if gauges else "none",
        "reference": "prior" if p is not None else "nominal layout",
    }
    names = _parameter_names(rec, res)
    return ArrayCalibration(
        names=rec.layout.names,
        accel_bias=res.accel_bias,
        accel_bias_std=accel_bias_std,
        accel_gain=res.accel_gain,
        accel_gain_std=accel_gain_std,
        accel_directions=res.accel_direction,
        accel_directions_std=accel_dir_std,
        accel_positions=pos,
        accel_positions_std=pos_std,
        accel_noise_sd=noise,
        accel_dynamic_sd=res.accel_dynamic_sd,
        accel_static_rms=res.accel_static_rms,
        gravity=gravity,
        status=status,
        summary=summary,
        covariance=res.covariance,
        parameter_names=names,
        **gyro_kw,
    )


def _parameter_names(rec: ArrayRecording, res: _core.SelfCalibration) -> tuple[str, ...]:
    size = int(res.covariance.shape[0])
    names = [""] * size
    for j, i in enumerate(res.index_accel_vector):
        if i >= 0:
            for a, ax in enumerate("xyz"):
                names[i + a] = f"{rec.layout.names[j]}.k{ax}"
    for j, i in enumerate(res.index_accel_bias):
        if i >= 0:
            names[i] = f"{rec.layout.names[j]}.bias"
    for q, i in enumerate(res.index_position):
        if i >= 0:
            for a, ax in enumerate("xyz"):
                names[i + a] = f"position[{q}].{ax}"
    gn = rec.gyro_names or ()
    for j, i in enumerate(res.index_gyro_vector):
        if i >= 0:
            for a, ax in enumerate("xyz"):
                names[i + a] = f"{gn[j]}.k{ax}"
    for j, i in enumerate(res.index_gyro_bias):
        if i >= 0:
            names[i] = f"{gn[j]}.bias"
    for q, i in enumerate(res.index_gyro_delay):
        if i >= 0:
            names[i] = f"gyro_time_offset[{q}]"
    return tuple(names)


def _pm(v: float, s: float, fmt: str) -> str:
    if math.isfinite(s):
        return f"{v:{fmt}} ± {s:.2g}"
    return f"{v:{fmt}}"


def report(cal: ArrayCalibration) -> str:
    """The printed report of a calibration: every parameter with its standard deviation, and
    what the recording could not determine."""
    s = cal.summary
    out = [
        f"Array calibration: {cal.n_accel} accelerometer and {cal.n_gyro} gyro channels, gravity {cal.gravity:g} m/s^2",
    ]
    if s:
        out.append(
            f"source {s.get('source') or '?'}"
            + (f", prior {s.get('prior')}" if s.get("prior") else "")
            + f": {s.get('intervals', 0)} intervals at rest, {s.get('dynamic_samples', 0)} dynamic samples;"
            + f" {s.get('iterations', 0)} iterations, {'converged' if s.get('converged') else 'NOT converged'}"
        )
        out.append(f"gauges fixed against the {s.get('reference', 'reference')}: {s.get('gauges', 'none')}")
        out.append(
            f"residuals: static {1e3 * float(s.get('static_rms', math.nan)):.2f} mm/s^2 RMS "
            f"(variance factor {float(s.get('static_variance_factor', math.nan)):.2f}, median of the channels, "
            "against the noise of the means), "
            f"gyro at rest {1e3 * float(s.get('static_gyro_rms', math.nan)):.2f} mrad/s; "
            f"dynamic {float(s.get('dynamic_rms', math.nan)):.3f} m/s^2 (accel), "
            f"{float(s.get('dynamic_gyro_rms', math.nan)):.4f} rad/s (gyro)"
        )
    out.append("")
    out.append(
        f"{'accelerometer':<14} {'bias m/s^2':>22} {'gain':>22} {'direction (x, y, z)':>62} "
        f"{'position mm (x, y, z)':>54} {'noise sd':>9} {'in motion':>9} {'static res':>10}"
    )
    for j, name in enumerate(cal.names):
        d = cal.accel_directions[j]
        ds = cal.accel_directions_std[j]
        r = 1e3 * cal.accel_positions[j]
        rs = 1e3 * cal.accel_positions_std[j]
        out.append(
            f"{name:<14} {_pm(cal.accel_bias[j], cal.accel_bias_std[j], '.4f'):>22} "
            f"{_pm(cal.accel_gain[j], cal.accel_gain_std[j], '.5f'):>22} "
            f"{', '.join(_pm(d[a], ds[a], '.5f') for a in range(3)):>62} "
            f"{', '.join(_pm(r[a], rs[a], '.3f') for a in range(3)):>54} "
            f"{cal.accel_noise_sd[j]:>9.4f} {cal.accel_dynamic_sd[j]:>9.3f} "
            f"{1e3 * np.asarray(cal.accel_static_rms)[j]:>8.2f}mm"
        )
    if cal.n_gyro:
        out.append("")
        out.append(
            f"{'gyro':<14} {'bias rad/s':>22} {'gain':>22} {'direction (x, y, z)':>62} "
            f"{'time offset ms':>20} {'noise sd':>9} {'in motion':>9}"
        )
        for i, name in enumerate(cal.gyro_names):
            d = cal.gyro_directions[i]
            ds = cal.gyro_directions_std[i]
            out.append(
                f"{name:<14} {_pm(cal.gyro_bias[i], cal.gyro_bias_std[i], '.5f'):>22} "
                f"{_pm(cal.gyro_gain[i], cal.gyro_gain_std[i], '.5f'):>22} "
                f"{', '.join(_pm(d[a], ds[a], '.5f') for a in range(3)):>62} "
                f"{_pm(1e3 * cal.gyro_time_offset[i], 1e3 * cal.gyro_time_offset_std[i], '.4f'):>20} "
                f"{cal.gyro_noise_sd[i]:>9.5f} {cal.gyro_dynamic_sd[i]:>9.4f}"
            )
    notes = []
    labels = {
        "bias": "accelerometer biases",
        "vector": "accelerometer gains and directions",
        "position": "positions",
        "gyro_bias": "gyro biases",
        "gyro_vector": "gyro gains and directions",
        "gyro_time_offset": "gyro time offsets",
    }
    for key, label in labels.items():
        vals = cal.status.get(key, ())
        bad = [i for i, v in enumerate(vals) if v != ESTIMATED]
        if bad:
            chans = cal.names if not key.startswith("gyro") else cal.gyro_names
            which = "all channels" if len(bad) == len(vals) else ", ".join(chans[i] for i in bad)
            src = {FROM_PRIOR: "taken from the prior", NOMINAL: "nominal values kept"}.get(
                vals[bad[0]], vals[bad[0]]
            )
            notes.append(f"  {label}: {which} ({src})")
    out.append("")
    if notes:
        out.append("not identifiable from this recording:")
        out += notes
    else:
        out.append("every parameter was identifiable from this recording")
    return "\n".join(out)
