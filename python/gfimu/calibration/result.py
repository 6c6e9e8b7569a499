"""The calibration of an array: :class:`ArrayCalibration`, applying it to a recording, and its
files (JSON, TOML)."""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from gfimu._arrays import as_each, as_real, frozen, reduced, shown
from gfimu._core import GfimuError
from gfimu._files import read_document, write_document
from gfimu.calibration.constants import FILE_FORMAT, FILE_VERSION, GRAVITY
from gfimu.calibration.report import report
from gfimu.io.phases import as_recording
from gfimu.io.recording import ArrayRecording
from gfimu.layout import Layout
from gfimu.timing import ClockFit, track_clocks

#: The gains a calibration accepts (outside them a gain is a typo or a corrupt file).
GAIN_BOUNDS = (1e-6, 1e6)

#: The fields of a channel in a calibration file: (field, constructor argument, a 3-vector,
#: optional (missing -> NaN), default when absent).
_ACCEL_FILE_FIELDS = (
    ("bias", "accel_bias", False, False, None),
    ("bias_std", "accel_bias_std", False, True, None),
    ("gain", "accel_gain", False, False, None),
    ("gain_std", "accel_gain_std", False, True, None),
    ("direction", "accel_directions", True, False, None),
    ("direction_std", "accel_directions_std", True, True, None),
    ("position", "accel_positions", True, False, None),
    ("position_std", "accel_positions_std", True, True, None),
    ("noise_sd", "accel_noise_sd", False, True, None),
    ("dynamic_sd", "accel_dynamic_sd", False, True, None),
    ("static_rms", "accel_static_rms", False, True, None),
)
_GYRO_FILE_FIELDS = (
    ("bias", "gyro_bias", False, False, None),
    ("bias_std", "gyro_bias_std", False, True, None),
    ("gain", "gyro_gain", False, False, None),
    ("gain_std", "gyro_gain_std", False, True, None),
    ("direction", "gyro_directions", True, False, None),
    ("direction_std", "gyro_directions_std", True, True, None),
    ("time_offset", "gyro_time_offset", False, False, 0.0),
    ("time_offset_std", "gyro_time_offset_std", False, True, None),
    ("noise_sd", "gyro_noise_sd", False, True, None),
    ("dynamic_sd", "gyro_dynamic_sd", False, True, None),
)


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
    clock_period : float, s, the chips' internal sample period (keyword; NaN without clocks)
    clock_rate, clock_rate_std : (K,) cycles/s, each chip clock's rate against the processor's
        (keyword; see :mod:`gfimu.timing`): the offsets between them are the board's, the
        common part moves a little between recordings
    clocks : gfimu.timing.ClockFit or None, the clocks fitted on the calibration's recording
        (phases and drift hold for that recording only; kept in memory, not in files)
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
    clock_period: float = field(default=math.nan, kw_only=True)
    clock_rate: np.ndarray = field(default_factory=lambda: np.zeros(0), kw_only=True)
    clock_rate_std: np.ndarray = field(default_factory=lambda: np.zeros(0), kw_only=True)
    clocks: ClockFit | None = field(default=None, kw_only=True, repr=False)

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
            set_(self, key, frozen(a))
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
        for key, count, of in (("accel_gain", n, "channel"), ("gyro_gain", m, "gyro channel")):
            if count:
                as_each(getattr(self, key), count, key, of=of, bounds=GAIN_BOUNDS, why="a scale factor")
        for key in ("accel_directions", "gyro_directions"):
            d = getattr(self, key)
            norms = np.linalg.norm(d, axis=1)
            if np.any(norms < 1e-9):
                k = int(np.flatnonzero(norms < 1e-9)[0])
                raise GfimuError(f"{key}[{k}] must be a non-zero vector, got {shown(d[k].tolist())}")
            if d.size and not np.allclose(norms, 1.0, atol=1e-9):
                set_(self, key, frozen(d / norms[:, None]))
        g = as_real(self.gravity, "gravity")
        if not (math.isfinite(g) and g > 0):
            raise GfimuError(f"gravity must be positive, got {shown(self.gravity)}")
        set_(self, "gravity", g)
        if not isinstance(self.status, Mapping):
            raise GfimuError(f"status must be a mapping, got {type(self.status).__name__}")
        status = {}
        for key, vals in self.status.items():
            want = m if str(key).startswith("gyro") else n
            if isinstance(vals, str) or not isinstance(vals, Sequence) or len(vals) != want:
                raise GfimuError(f"status.{key} must be {want} strings, one per channel, got {shown(vals)}")
            status[str(key)] = tuple(str(v) for v in vals)
        set_(self, "status", MappingProxyType(status))
        if not isinstance(self.summary, Mapping):
            raise GfimuError(f"summary must be a mapping, got {type(self.summary).__name__}")
        set_(self, "summary", MappingProxyType(dict(self.summary)))
        if self.covariance is not None:
            set_(self, "covariance", frozen(self.covariance))
        set_(self, "parameter_names", tuple(self.parameter_names))
        for key in ("clock_rate", "clock_rate_std"):
            try:
                a = np.asarray(getattr(self, key), dtype=np.float64).reshape(-1)
            except (TypeError, ValueError):
                raise GfimuError(f"{key} must be an array of numbers") from None
            set_(self, key, frozen(a))
        if self.clock_rate_std.shape != self.clock_rate.shape:
            raise GfimuError(
                f"clock_rate_std must have shape {self.clock_rate.shape}, got {self.clock_rate_std.shape}"
            )
        if not np.all(np.isfinite(self.clock_rate)):
            raise GfimuError("clock_rate must be finite")
        set_(self, "clock_period", float(self.clock_period))
        if self.clock_rate.size and not (math.isfinite(self.clock_period) and self.clock_period > 0):
            raise GfimuError(f"clock_period must be positive with clock rates, got {self.clock_period!r}")

    def __reduce__(self) -> tuple[object, tuple[type, dict[str, object]]]:
        # Pickling and copying rebuild the calibration from its fields (its tables are read-only).
        return reduced(self)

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
        rec = as_recording(rec)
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
    def apply(self, rec: ArrayRecording, *, timing: bool = True) -> ArrayRecording:
        """The recording with corrected channels and the calibrated layout.

        Accelerometers: ``(y - bias) / gain``, layout with the calibrated positions and
        directions. Gyros: ``(y - bias) / gain``, resampled at ``t + time_offset`` (linear
        interpolation; next to a saturated sample the nearer of the two samples as it is, so a
        saturated reading stays saturated and no value from the other side of a clip is mixed
        in), calibrated directions. NaN stays NaN (and a sample interpolated from a NaN is
        NaN). Saturation is carried over conservatively: the new range is the smallest
        corrected full scale over the channels, ``min_j (range - |bias_j|) / gain_j``, so every
        saturated sample is still ``|value| >= range`` (and a few samples within a bias of full
        scale count as saturated too).

        With ``timing`` (default) and clock rates in the calibration, a recording that says
        which clock samples each channel gets its ``sample_age``: from the clocks fitted on
        this very recording (the calibration's own), else tracked from its accelerometers
        in motion (:func:`gfimu.timing.track_clocks`, the board's rate offsets); a recording
        with too little motion for that gets a warning and no ages.

        A calibration without gyros leaves a recording's gyros as they are. The recording's
        ``meta`` carries the calibration's noise per channel, at rest (``accel_noise_sd``,
        ``gyro_noise_sd``) and in motion (``accel_dynamic_sd``, ``gyro_dynamic_sd``; None where
        not estimated), which :func:`gfimu.estimate_rate` reads when no noise is passed.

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
        layout = Layout(
            self.accel_positions,
            self.accel_directions,
            self.names,
            title=(rec.layout.title + " (calibrated)").strip(),
            gyro_axes=rec.layout.gyro_axes,
        )
        meta = dict(rec.meta)
        meta["calibration"] = {
            "source": str(self.summary.get("source", "")),
            "gravity": self.gravity,
            "gyro_time_offset_applied": bool("gyro" in kw and np.any(self.gyro_time_offset != 0)),
        }
        meta.update(self._noise_meta())
        out = dataclasses.replace(rec, accel=accel, layout=layout, accel_range=arange, meta=meta, **kw)
        if timing and self.clock_rate.size and rec.accel_clock is not None:
            return dataclasses.replace(out, sample_age=self._ages(out))
        return out

    def _ages(self, rec: ArrayRecording) -> np.ndarray | None:
        """The sample ages of a corrected recording (see :meth:`apply`), or None (warned)."""
        own = self.clocks
        if (
            own is not None
            and rec.n == self.summary.get("samples")
            and str(rec.meta.get("source", "")) == str(self.summary.get("source", ""))
        ):
            return own.ages(rec.t)
        from gfimu.io.phases import dynamic_phase

        try:
            span = dynamic_phase(rec)
        except GfimuError:
            span = None
        try:
            fit = track_clocks(
                rec,
                self.clock_rate - self.clock_rate.mean(),
                float(self.clock_rate.mean()),
                span=span,
                period=self.clock_period,
            )
        except GfimuError as exc:
            warnings.warn(f"apply: no sample ages for this recording: {exc}", stacklevel=3)
            return None
        return fit.ages(rec.t)

    def _noise_meta(self) -> dict[str, list[float | None]]:
        """The channels' noise as a corrected recording carries it in ``meta`` (what the
        estimators read when no noise is passed): at rest and in motion, NaN (not estimated)
        as None."""

        def vals(v: np.ndarray) -> list[float | None]:
            return [float(x) if math.isfinite(x) else None for x in v]

        out = {"accel_noise_sd": vals(self.accel_noise_sd), "accel_dynamic_sd": vals(self.accel_dynamic_sd)}
        if self.n_gyro:
            out["gyro_noise_sd"] = vals(self.gyro_noise_sd)
            out["gyro_dynamic_sd"] = vals(self.gyro_dynamic_sd)
        return out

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
        out: dict[str, Any] = {
            "format": FILE_FORMAT,
            "version": FILE_VERSION,
            "gravity": self.gravity,
            "summary": summary,
            "accel": accel,
            "gyro": gyro,
        }
        if self.clock_rate.size:
            out["clock"] = {
                "period": self.clock_period,
                "rate": vec(self.clock_rate),
                "rate_std": vec(self.clock_rate_std),
            }
        return out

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
        known = {"format", "version", "gravity", "summary", "accel", "gyro", "clock"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise GfimuError(f"{source}: unknown field(s) {', '.join(unknown)}")

        def number(v: object, where: str, *, optional: bool = False) -> float:
            if v is None or (isinstance(v, str) and v.lower() == "nan"):
                if optional:
                    return math.nan
                raise GfimuError(f"{where}: a number is required")
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise GfimuError(f"{where}: expected a number, got {shown(v)}")
            return as_real(v, where)

        def vector(v: object, where: str, *, optional: bool = False) -> list[float]:
            if not (isinstance(v, list) and len(v) == 3):
                raise GfimuError(f"{where}: expected a list of 3 numbers, got {shown(v)}")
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

        for kind, channels, names_key, spec in (
            ("accel", accel, "names", _ACCEL_FILE_FIELDS),
            ("gyro", gyro, "gyro_names", _GYRO_FILE_FIELDS),
        ):
            allowed = {"name", "status", *(entry[0] for entry in spec)}
            for j, ch in enumerate(channels):
                w = f"{source}: {kind}[{j}]"
                if not isinstance(ch, dict):
                    raise GfimuError(f"{w} must be a table")
                extra = sorted(set(ch) - allowed)
                if extra:
                    raise GfimuError(f"{w}: unknown field(s) {', '.join(extra)}")
                name = ch.get("name")
                if not isinstance(name, str) or not name:
                    raise GfimuError(f"{w}.name: expected a non-empty string")
                put(names_key, name)
                for in_file, key, is_vector, optional, default in spec:
                    v = ch.get(in_file, [default] * 3 if is_vector and optional else default)
                    read = vector if is_vector else number
                    put(key, read(v, f"{w}.{in_file}", optional=optional))
                st = ch.get("status", {})
                if not isinstance(st, dict) or not all(isinstance(v, str) for v in st.values()):
                    raise GfimuError(f"{w}.status: expected a table of strings, got {shown(st)}")
                for k, v in st.items():
                    status.setdefault(k if kind == "accel" else "gyro_" + k, []).append(v)
        if len(set(cols["names"])) != len(cols["names"]):
            raise GfimuError(f"{source}: accelerometer channel names must be distinct")
        summary = data.get("summary", {})
        if not isinstance(summary, dict):
            raise GfimuError(f"{source}: summary must be a table")
        kwargs: dict[str, Any] = {k: v for k, v in cols.items()}
        kwargs.setdefault("gyro_names", [])
        for _, key, is_vector, _, _ in _GYRO_FILE_FIELDS:
            kwargs.setdefault(key, np.zeros((0, 3) if is_vector else 0))
        clock = data.get("clock", {})
        if not isinstance(clock, dict) or sorted(set(clock) - {"period", "rate", "rate_std"}):
            raise GfimuError(f"{source}: clock must be a table of period, rate and rate_std")
        if clock:
            for key in ("rate", "rate_std"):
                if not isinstance(clock.get(key), list):
                    raise GfimuError(f"{source}: clock.{key}: expected a list of numbers")
            kwargs["clock_period"] = number(clock.get("period"), f"{source}: clock.period")
            kwargs["clock_rate"] = [
                number(x, f"{source}: clock.rate[{i}]") for i, x in enumerate(clock["rate"])
            ]
            kwargs["clock_rate_std"] = [
                number(x, f"{source}: clock.rate_std[{i}]", optional=True)
                for i, x in enumerate(clock["rate_std"])
            ]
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
        if "clock" in d:
            lines += ["", "[clock]"] + [f"{k} = {val(v)}" for k, v in d["clock"].items()]
        for section in ("accel", "gyro"):
            for ch in d[section]:
                lines += ["", f"[[{section}]]"]
                lines += [f"{k} = {val(v)}" for k, v in ch.items()]
        return "\n".join(lines) + "\n"

    def to_file(self, path: str | Path) -> None:
        """Write the calibration; the format follows the suffix (``.toml`` or ``.json``)."""
        write_document(path, "calibration", {".toml": self.as_toml, ".json": self.as_json})

    @classmethod
    def from_file(cls, path: str | Path) -> ArrayCalibration:
        """Read a ``.toml`` or ``.json`` calibration file."""
        data, name = read_document(path, "calibration")
        return cls.from_dict(data, source=name)


def _corrected_range(full: float, bias: np.ndarray, gain: np.ndarray) -> float:
    if not math.isfinite(full) or bias.size == 0:
        return full
    r = float(np.min((full - np.abs(bias)) / gain))
    return r if r > 0 else full


def _shift(t: np.ndarray, y: np.ndarray, sat: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Each column resampled at ``t + offset``: linear interpolation between the two samples
    around the instant, or, where one of them is saturated, the nearer of the two as it is (a
    saturated value stays saturated; a value from the other side of a clip is never mixed in);
    outside the recording NaN."""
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
        nearer = np.where(alpha < 0.5, col[lo], col[hi])
        v = np.where(sat[lo, c] | sat[hi, c], nearer, v)
        v[~inside] = np.nan
        out[:, c] = v
    return out
