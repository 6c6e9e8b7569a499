"""Recordings of an accelerometer array (and its gyros): one container, files in .npz and CSV."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from gfimu._arrays import frozen
from gfimu._core import GfimuError
from gfimu.layout import Layout

FILE_FORMAT = "gfimu-recording"
FILE_VERSION = 1


def _freeze(value: Any, where: str) -> Any:
    """A read-only copy of JSON-like metadata (dicts become mappings, lists tuples)."""
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise GfimuError(f"{where}: keys must be strings, got {k!r}")
            out[k] = _freeze(v, f"{where}.{k}")
        return MappingProxyType(out)
    if isinstance(value, list | tuple):
        return tuple(_freeze(v, f"{where}[{i}]") for i, v in enumerate(value))
    if isinstance(value, np.ndarray):
        return _freeze(value.tolist(), where)
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise GfimuError(
        f"{where}: metadata must be numbers, strings, lists or tables, got {type(value).__name__}"
    )


def _thaw(value: Any) -> Any:
    """Plain dicts and lists from :func:`_freeze` output (for JSON)."""
    if isinstance(value, Mapping):
        return {k: _thaw(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [_thaw(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def _table(value: object, name: str, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise GfimuError(f"{name} cannot be read as an array of numbers ({exc})") from None
    if arr.ndim != 2:
        raise GfimuError(f"{name} must be 2-dimensional, got shape {arr.shape}")
    if rows is not None and arr.shape[0] != rows:
        raise GfimuError(f"{name} has {arr.shape[0]} rows but t has {rows} samples")
    if cols is not None and arr.shape[1] != cols:
        raise GfimuError(f"{name} must have {cols} columns, got shape {arr.shape}")
    return arr


def _positive(value: object, name: str) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise GfimuError(f"{name} must be a positive number, got {value!r}") from None
    if not v > 0.0:
        raise GfimuError(f"{name} must be positive (inf for no limit), got {v}")
    return v


@dataclass(frozen=True, eq=False)
class ArrayRecording:
    """A recording of an accelerometer array, with or without gyroscopes.

    Frozen: every array is a read-only copy; derive changed recordings with
    :func:`dataclasses.replace` (which validates again) or the methods below.

    Parameters
    ----------
    t : (n,) array_like
        Sample times, s, strictly increasing.
    accel : (n, N) array_like
        Accelerometer samples, m/s^2, one column per channel of ``layout``. NaN is a missing
        sample; ``|value| >= accel_range`` is saturated.
    layout : Layout
        The N accelerometer channels: position (m) and unit sensing direction in the array frame.
    gyro : (n, M) array_like, optional
        Gyro samples, rad/s (NaN missing, ``|value| >= gyro_range`` saturated).
    gyro_directions : (M, 3) array_like, optional
        Unit sensing direction of each gyro channel in the array frame. Default: x, y, z
        repeated (M must then be a multiple of 3).
    gyro_positions : (M, 3) array_like, optional
        Where each gyro sits (m; informational, a rigid body's rate is the same everywhere).
        Default: the origin.
    accel_range, gyro_range : float
        Full scale, m/s^2 and rad/s: a sample with ``|value| >= range`` is saturated (``inf``:
        no limit).
    fs : float, optional
        Nominal sample rate, Hz. Default (NaN or None): 1 / the median sample interval.
    meta : mapping, optional
        Read-only metadata (numbers, strings, lists, tables): the source file, what a reader
        skipped and why, saturation counts, ...
    gyro_names : sequence of str, optional (keyword)
        One distinct name per gyro channel; default ``"g0", "g1", ...``.
    accel_clock : (N,) array_like of int, optional (keyword)
        The clock that samples each accelerometer channel, ``0 .. K-1`` (channels of one chip
        share its clock). Default None: one common sampling instant (no timing model).
    gyro_clock : (M,) array_like of int, optional (keyword)
        The clock of each gyro channel (needs ``gyro`` and ``accel_clock``; the clocks are the
        same ``0 .. K-1`` as the accelerometers').
    sample_age : (n, K) array_like, optional (keyword)
        How long before the record time ``t`` each clock's sample was taken, s: channel ``i``
        of record ``k`` holds the signal at ``t[k] - sample_age[k, clock[i]]``. Needs
        ``accel_clock``; ``K`` is at least one more than the largest clock index. Default None:
        no timing information (every channel read at ``t``).

    Raises
    ------
    GfimuError
        For arrays whose shapes disagree (naming the field), a ``t`` that is not strictly
        increasing (naming the sample), a layout of another size, bad ranges or metadata,
        clock indices that are not integers in range, or non-finite sample ages.
    """

    t: np.ndarray
    accel: np.ndarray
    layout: Layout
    gyro: np.ndarray | None = None
    gyro_directions: np.ndarray | None = None
    gyro_positions: np.ndarray | None = None
    accel_range: float = math.inf
    gyro_range: float = math.inf
    fs: float = math.nan
    meta: Mapping[str, Any] = field(default_factory=dict)
    gyro_names: tuple[str, ...] | None = field(default=None, kw_only=True)
    accel_clock: np.ndarray | None = field(default=None, kw_only=True)
    gyro_clock: np.ndarray | None = field(default=None, kw_only=True)
    sample_age: np.ndarray | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        try:
            t = np.asarray(self.t, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise GfimuError(f"t cannot be read as an array of numbers ({exc})") from None
        if t.ndim != 1 or t.size == 0:
            raise GfimuError(f"t must be a non-empty 1-dimensional array, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            bad = int(np.flatnonzero(~np.isfinite(t))[0])
            raise GfimuError(f"t must be finite; t[{bad}] = {t[bad]}")
        dt = np.diff(t)
        if np.any(dt <= 0):
            k = int(np.flatnonzero(dt <= 0)[0])
            raise GfimuError(
                f"t must be strictly increasing; t[{k}] = {float(t[k])!r} and t[{k + 1}] = {float(t[k + 1])!r}"
            )
        n = t.size
        if not isinstance(self.layout, Layout):
            raise GfimuError(f"layout must be a gfimu.Layout, got {type(self.layout).__name__}")
        accel = _table(self.accel, "accel", rows=n)
        if accel.shape[1] != self.layout.n:
            raise GfimuError(
                f"accel has {accel.shape[1]} columns but the layout has {self.layout.n} channels"
            )
        set_(self, "t", frozen(t))
        set_(self, "accel", frozen(accel))
        if self.gyro is None:
            for name in ("gyro_directions", "gyro_positions", "gyro_names"):
                if getattr(self, name) is not None:
                    raise GfimuError(f"{name} is given but gyro is None")
        else:
            gyro = _table(self.gyro, "gyro", rows=n)
            m = gyro.shape[1]
            if m == 0:
                raise GfimuError("gyro must have at least one column (or be None)")
            if self.gyro_directions is None:
                if m % 3:
                    raise GfimuError(f"gyro_directions is needed for {m} gyro channels (not a multiple of 3)")
                dirs = np.tile(np.eye(3), (m // 3, 1))
            else:
                dirs = _table(self.gyro_directions, "gyro_directions", cols=3)
                if dirs.shape[0] != m:
                    raise GfimuError(f"gyro_directions has {dirs.shape[0]} rows but gyro has {m} channels")
            norms = np.linalg.norm(dirs, axis=1)
            if not np.all(np.isfinite(dirs)) or np.any(norms < 1e-9):
                raise GfimuError("gyro_directions must be finite, non-zero vectors")
            if self.gyro_positions is None:
                pos = np.zeros((m, 3))
            else:
                pos = _table(self.gyro_positions, "gyro_positions", cols=3)
                if pos.shape[0] != m or not np.all(np.isfinite(pos)):
                    raise GfimuError(f"gyro_positions must be a finite ({m}, 3) array, got shape {pos.shape}")
            names = tuple(f"g{k}" for k in range(m)) if self.gyro_names is None else tuple(self.gyro_names)
            if len(names) != m or not all(isinstance(x, str) and x for x in names):
                raise GfimuError(f"gyro_names must be {m} non-empty strings")
            if len(set(names)) != m:
                raise GfimuError("gyro_names must be distinct")
            set_(self, "gyro", frozen(gyro))
            # Rows already of unit length (to rounding) are kept bit for bit (files round-trip).
            unit = np.abs(norms - 1.0) <= 4e-16
            set_(self, "gyro_directions", frozen(np.where(unit[:, None], dirs, dirs / norms[:, None])))
            set_(self, "gyro_positions", frozen(pos))
            set_(self, "gyro_names", names)
        set_(self, "accel_range", _positive(self.accel_range, "accel_range"))
        set_(self, "gyro_range", _positive(self.gyro_range, "gyro_range"))
        if self.fs is None or (isinstance(self.fs, float) and math.isnan(self.fs)):
            fs = 1.0 / float(np.median(dt)) if n > 1 else 1.0
        else:
            fs = _positive(self.fs, "fs")
            if not math.isfinite(fs):
                raise GfimuError("fs must be finite")
        set_(self, "fs", fs)
        if not isinstance(self.meta, Mapping):
            raise GfimuError(f"meta must be a mapping, got {type(self.meta).__name__}")
        set_(self, "meta", _freeze(self.meta, "meta"))
        self._check_clocks(n)

    def _check_clocks(self, n: int) -> None:
        set_ = object.__setattr__
        if self.accel_clock is None:
            for name in ("gyro_clock", "sample_age"):
                if getattr(self, name) is not None:
                    raise GfimuError(
                        f"{name} is given but accel_clock is None (say which clock samples each channel)"
                    )
            return
        accel_clock = _clock_indices(self.accel_clock, "accel_clock", self.n_accel)
        k = int(accel_clock.max()) + 1
        gyro_clock = None
        if self.gyro_clock is not None:
            if self.gyro is None:
                raise GfimuError("gyro_clock is given but gyro is None")
            gyro_clock = _clock_indices(self.gyro_clock, "gyro_clock", self.n_gyro)
            k = max(k, int(gyro_clock.max()) + 1)
        set_(self, "accel_clock", frozen(accel_clock, None))
        set_(self, "gyro_clock", None if gyro_clock is None else frozen(gyro_clock, None))
        if self.sample_age is not None:
            age = _table(self.sample_age, "sample_age", rows=n)
            if age.shape[1] < k:
                raise GfimuError(
                    f"sample_age has {age.shape[1]} columns but the clock indices reach {k - 1} "
                    f"(one column per clock, at least {k})"
                )
            if not np.all(np.isfinite(age)):
                r, c = (int(x[0]) for x in np.nonzero(~np.isfinite(age)))
                raise GfimuError(f"sample_age must be finite; sample_age[{r}, {c}] = {age[r, c]}")
            set_(self, "sample_age", frozen(age))

    # -- shape ------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def n_accel(self) -> int:
        """Number of accelerometer channels N."""
        return int(self.accel.shape[1])

    @property
    def n_gyro(self) -> int:
        """Number of gyro channels M (0 without gyros)."""
        return 0 if self.gyro is None else int(self.gyro.shape[1])

    @property
    def n_clocks(self) -> int:
        """Number of sampling clocks K (0 without ``accel_clock``): the columns of
        ``sample_age``, else one more than the largest clock index."""
        if self.accel_clock is None:
            return 0
        if self.sample_age is not None:
            return int(self.sample_age.shape[1])
        k = int(np.max(self.accel_clock)) + 1
        if self.gyro_clock is not None:
            k = max(k, int(np.max(self.gyro_clock)) + 1)
        return k

    def __len__(self) -> int:
        return self.n

    def __repr__(self) -> str:
        src = self.meta.get("source", "")
        extra = f", source={src!r}" if src else ""
        return (
            f"ArrayRecording(n={self.n}, accel={self.n_accel}, gyro={self.n_gyro}, "
            f"fs={self.fs:g} Hz, duration={self.t[-1] - self.t[0]:.3f} s{extra})"
        )

    # -- flags ------------------------------------------------------------------------------
    def accel_saturated(self) -> np.ndarray:
        """(n, N) bool: ``|accel| >= accel_range`` (NaN is missing, not saturated)."""
        with np.errstate(invalid="ignore"):
            return np.abs(self.accel) >= self.accel_range

    def gyro_saturated(self) -> np.ndarray | None:
        """(n, M) bool: ``|gyro| >= gyro_range``, or None without gyros."""
        if self.gyro is None:
            return None
        with np.errstate(invalid="ignore"):
            return np.abs(self.gyro) >= self.gyro_range

    # -- derived recordings -------------------------------------------------------------------
    def select(self, start: int | None = None, stop: int | None = None) -> ArrayRecording:
        """The samples ``start:stop`` (Python slice semantics on sample indices)."""
        sl = slice(start, stop)
        a, b, _ = sl.indices(self.n)
        if b <= a:
            raise GfimuError(f"select({start}, {stop}) holds no sample of the {self.n}")
        meta = dict(self.meta)
        offset = int(self.meta.get("selected", (0, 0))[0])
        meta["selected"] = [offset + a, offset + b]
        return dataclasses.replace(
            self,
            t=self.t[a:b],
            accel=self.accel[a:b],
            gyro=None if self.gyro is None else self.gyro[a:b],
            sample_age=None if self.sample_age is None else self.sample_age[a:b],
            meta=meta,
        )

    def between(self, t0: float, t1: float) -> ArrayRecording:
        """The samples with ``t0 <= t < t1`` (s)."""
        a = int(np.searchsorted(self.t, t0, side="left"))
        b = int(np.searchsorted(self.t, t1, side="left"))
        return self.select(a, b)

    def static_phase(self) -> ArrayRecording:
        """The recording up to the start of its dynamic phase (see
        :func:`gfimu.calibration.dynamic_phase`)."""
        from gfimu.calibration import dynamic_phase

        a, _ = dynamic_phase(self)
        return self.select(0, a)

    def dynamic_phase(self) -> ArrayRecording:
        """The longest stretch of motion between intervals at rest (see
        :func:`gfimu.calibration.dynamic_phase`)."""
        from gfimu.calibration import dynamic_phase

        a, b = dynamic_phase(self)
        return self.select(a, b)

    def with_gyro_hidden(self, start: int | None = None, stop: int | None = None) -> ArrayRecording:
        """A copy whose gyro samples ``start:stop`` are NaN (missing), e.g. to evaluate an
        accelerometer-only estimate where the gyros are not seen."""
        if self.gyro is None:
            raise GfimuError("with_gyro_hidden: the recording has no gyros")
        g = np.array(self.gyro)
        g[slice(start, stop)] = np.nan
        meta = dict(self.meta)
        a, b, _ = slice(start, stop).indices(self.n)
        meta["gyro_hidden"] = [int(a), int(b)]
        return dataclasses.replace(self, gyro=g, meta=meta)

    # -- .npz -------------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the recording to a ``.npz`` file (loss-free; read it with :meth:`load`).

        Arrays ``t``, ``accel``, ``layout_json``, ``header_json`` (ranges, fs, metadata, gyro
        names); with gyros, ``gyro``, ``gyro_directions``, ``gyro_positions``; with clocks,
        ``accel_clock`` (N,) and, where given, ``gyro_clock`` (M,) (int64) and ``sample_age``
        (n, K) (s).
        """
        p = Path(path)
        if p.suffix.lower() != ".npz":
            raise GfimuError(f"path: recordings are saved as .npz, got {p.name!r}")
        header = {
            "format": FILE_FORMAT,
            "version": FILE_VERSION,
            "accel_range": _num(self.accel_range),
            "gyro_range": _num(self.gyro_range),
            "fs": self.fs,
            "meta": _thaw(self.meta),
            "gyro_names": None if self.gyro_names is None else list(self.gyro_names),
        }
        arrays: dict[str, np.ndarray] = {
            "t": self.t,
            "accel": self.accel,
            "layout_json": np.array(self.layout.as_json(indent=None)),
            "header_json": np.array(json.dumps(header)),
        }
        if self.gyro is not None:
            arrays["gyro"] = self.gyro
            arrays["gyro_directions"] = np.asarray(self.gyro_directions)
            arrays["gyro_positions"] = np.asarray(self.gyro_positions)
        for key in ("accel_clock", "gyro_clock", "sample_age"):
            value = getattr(self, key)
            if value is not None:
                arrays[key] = np.asarray(value)
        try:
            with p.open("wb") as fh:
                np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
        except OSError as exc:
            raise GfimuError(f"path: cannot write {p} ({exc.strerror})") from None

    @classmethod
    def load(cls, path: str | Path) -> ArrayRecording:
        """Read a recording written by :meth:`save`. Errors name the file and the field."""
        p = Path(path)
        try:
            z = np.load(p, allow_pickle=False)
        except OSError as exc:
            raise GfimuError(f"{p.name}: cannot read ({exc.strerror or exc})") from None
        except (ValueError, EOFError) as exc:
            raise GfimuError(f"{p.name}: not a .npz recording ({exc})") from None
        if not hasattr(z, "files"):
            raise GfimuError(f"{p.name}: not a .npz recording (a single array)")
        with z:
            for key in ("t", "accel", "layout_json", "header_json"):
                if key not in z.files:
                    raise GfimuError(f"{p.name}: not a gfimu recording (no field {key!r})")
            try:
                header = json.loads(str(z["header_json"]))
            except json.JSONDecodeError as exc:
                raise GfimuError(f"{p.name}: header_json is not valid JSON ({exc})") from None
            if not isinstance(header, dict) or header.get("format") != FILE_FORMAT:
                raise GfimuError(f"{p.name}: header_json.format must be {FILE_FORMAT!r}")
            if header.get("version") != FILE_VERSION:
                raise GfimuError(f"{p.name}: header_json.version {header.get('version')!r} is not supported")
            layout = Layout.from_json(str(z["layout_json"]), source=f"{p.name}: layout_json")
            gyro = z["gyro"] if "gyro" in z.files else None
            try:
                return cls(
                    t=z["t"],
                    accel=z["accel"],
                    layout=layout,
                    gyro=gyro,
                    gyro_directions=z["gyro_directions"] if gyro is not None else None,
                    gyro_positions=z["gyro_positions"] if gyro is not None else None,
                    accel_range=_unnum(header.get("accel_range", math.inf)),
                    gyro_range=_unnum(header.get("gyro_range", math.inf)),
                    fs=_unnum(header.get("fs", math.nan)),
                    meta=header.get("meta", {}),
                    gyro_names=header.get("gyro_names"),
                    **{k: z[k] for k in ("accel_clock", "gyro_clock", "sample_age") if k in z.files},
                )
            except GfimuError as exc:
                raise GfimuError(f"{p.name}: {exc}") from None
            except KeyError as exc:
                raise GfimuError(f"{p.name}: missing field {exc}") from None

    # -- CSV --------------------------------------------------------------------------------
    def to_csv(self, path: str | Path) -> None:
        """Write the recording as CSV, read back by :meth:`from_csv`.

        Layout: header lines starting with ``#`` (``# gfimu-recording 1``, then ``# key: JSON``
        for ``fs``, ``accel_range``, ``gyro_range``, ``layout``, ``gyro_directions``,
        ``gyro_positions``, ``accel_clock``, ``gyro_clock``, ``sample_age_columns``, ``meta``),
        one line of column names, then one row per sample: ``t`` (s), one column per
        accelerometer channel named as in the layout (m/s^2), one column per gyro channel named
        by ``gyro_names`` (rad/s), and with ``sample_age`` its K columns ``age.c0``,
        ``age.c1``, ... (s; ``sample_age_columns`` says how many). Missing samples are ``nan``.
        """
        p = Path(path)
        lines = [
            f"# {FILE_FORMAT} {FILE_VERSION}",
            f"# fs: {json.dumps(self.fs)}",
            f"# accel_range: {json.dumps(_num(self.accel_range))}",
            f"# gyro_range: {json.dumps(_num(self.gyro_range))}",
            f"# layout: {self.layout.as_json(indent=None)}",
        ]
        if self.gyro is not None:
            lines.append(f"# gyro_directions: {json.dumps(np.asarray(self.gyro_directions).tolist())}")
            lines.append(f"# gyro_positions: {json.dumps(np.asarray(self.gyro_positions).tolist())}")
        if self.accel_clock is not None:
            lines.append(f"# accel_clock: {json.dumps(np.asarray(self.accel_clock).tolist())}")
        if self.gyro_clock is not None:
            lines.append(f"# gyro_clock: {json.dumps(np.asarray(self.gyro_clock).tolist())}")
        if self.sample_age is not None:
            lines.append(f"# sample_age_columns: {self.sample_age.shape[1]}")
        lines.append(f"# meta: {json.dumps(_thaw(self.meta))}")
        lines.append(",".join(column_names(self)))
        blocks = [self.t, self.accel]
        blocks += [] if self.gyro is None else [self.gyro]
        blocks += [] if self.sample_age is None else [self.sample_age]
        data = np.column_stack(blocks)
        try:
            with p.open("w", encoding="utf-8", newline="\n") as fh:
                fh.write("\n".join(lines) + "\n")
                np.savetxt(fh, data, delimiter=",", fmt="%.17g")
        except OSError as exc:
            raise GfimuError(f"path: cannot write {p} ({exc.strerror})") from None

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        *,
        layout: Layout | None = None,
        gyro_directions: object = None,
        fs: float | None = None,
        accel_range: float | None = None,
        gyro_range: float | None = None,
    ) -> ArrayRecording:
        """Read a CSV recording (the layout of :meth:`to_csv`).

        A plain CSV without the ``#`` header works too when ``layout`` is given: columns ``t``,
        then the layout's channel names, then any gyro columns (which need
        ``gyro_directions`` unless they come in x, y, z triples). Keywords override the header.
        """
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise GfimuError(f"path: cannot read {p} ({exc.strerror})") from None
        except UnicodeDecodeError:
            raise GfimuError(f"{p.name}: not a CSV recording (not UTF-8 text)") from None
        header: dict[str, Any] = {}
        body_start = 0
        lines = text.splitlines()
        for i, line in enumerate(lines):
            if not line.startswith("#"):
                body_start = i
                break
            content = line[1:].strip()
            if i == 0 and content.startswith(FILE_FORMAT):
                continue
            key, sep, value = content.partition(":")
            if not sep:
                continue
            try:
                header[key.strip()] = json.loads(value)
            except json.JSONDecodeError as exc:
                raise GfimuError(
                    f"{p.name}: header line {i + 1} ({key.strip()}) is not valid JSON ({exc})"
                ) from None
        else:
            body_start = len(lines)
        if body_start >= len(lines):
            raise GfimuError(f"{p.name}: no column names and no data")
        cols = [c.strip() for c in lines[body_start].split(",")]
        if not cols or cols[0] != "t":
            raise GfimuError(f"{p.name}: line {body_start + 1}: the first column must be 't', got {cols[:1]}")
        if layout is None:
            if "layout" not in header:
                raise GfimuError(f"{p.name}: no '# layout:' header line; pass layout=")
            layout = Layout.from_dict(header["layout"], source=f"{p.name}: layout")
        names = list(layout.names)
        if cols[1 : 1 + len(names)] != names:
            raise GfimuError(
                f"{p.name}: columns 2-{1 + len(names)} must be the layout's channels "
                f"{', '.join(names[:3])}, ...; got {', '.join(cols[1:4])}, ..."
            )
        n_age = header.get("sample_age_columns", 0)
        if (
            not isinstance(n_age, int)
            or isinstance(n_age, bool)
            or not 0 <= n_age <= len(cols) - 1 - len(names)
        ):
            raise GfimuError(
                f"{p.name}: sample_age_columns must be a count of trailing columns, got {n_age!r}"
            )
        age_cols = cols[len(cols) - n_age :] if n_age else []
        if age_cols != [f"age.c{k}" for k in range(n_age)]:
            raise GfimuError(f"{p.name}: the last {n_age} columns must be age.c0 .. age.c{n_age - 1}")
        gyro_cols = cols[1 + len(names) : len(cols) - n_age]
        try:
            data = np.loadtxt(lines[body_start + 1 :], delimiter=",", ndmin=2, dtype=np.float64)
        except ValueError as exc:
            raise GfimuError(f"{p.name}: data rows are not numbers ({exc})") from None
        if data.size == 0:
            raise GfimuError(f"{p.name}: no data rows")
        if data.shape[1] != len(cols):
            raise GfimuError(f"{p.name}: {len(cols)} column names but rows of {data.shape[1]} values")
        gyro = data[:, 1 + len(names) : 1 + len(names) + len(gyro_cols)] if gyro_cols else None
        gd: Any = gyro_directions if gyro_directions is not None else header.get("gyro_directions")
        try:
            return cls(
                t=data[:, 0],
                accel=data[:, 1 : 1 + len(names)],
                layout=layout,
                gyro=gyro,
                gyro_directions=gd if gyro is not None else None,
                gyro_positions=header.get("gyro_positions") if gyro is not None else None,
                accel_range=accel_range
                if accel_range is not None
                else _unnum(header.get("accel_range", math.inf)),
                gyro_range=gyro_range
                if gyro_range is not None
                else _unnum(header.get("gyro_range", math.inf)),
                fs=fs if fs is not None else _unnum(header.get("fs", math.nan)),
                meta=header.get("meta", {}),
                gyro_names=tuple(gyro_cols) if gyro_cols else None,
                accel_clock=header.get("accel_clock"),
                gyro_clock=header.get("gyro_clock"),
                sample_age=data[:, len(cols) - n_age :] if n_age else None,
            )
        except GfimuError as exc:
            raise GfimuError(f"{p.name}: {exc}") from None


def _clock_indices(value: object, name: str, size: int) -> np.ndarray:
    """(size,) int64 clock indices >= 0 (a GfimuError naming ``name`` otherwise)."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise GfimuError(f"{name} cannot be read as an array of integers ({exc})") from None
    if arr.ndim != 1 or arr.size != size:
        raise GfimuError(
            f"{name} must be a 1-dimensional array of {size} clock indices, got shape {arr.shape}"
        )
    if arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise GfimuError(f"{name} must hold integer clock indices, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.floating) and not np.all(np.isfinite(arr) & (arr == np.round(arr))):
        raise GfimuError(f"{name} must hold integer clock indices")
    out = arr.astype(np.int64)
    if np.any(out < 0):
        raise GfimuError(f"{name} must be >= 0, got {int(out.min())}")
    return out


def _num(x: float) -> float | str:
    """JSON-safe number (inf as a string)."""
    return x if math.isfinite(x) else str(x)


def _unnum(x: object) -> float:
    if isinstance(x, str):
        try:
            return float(x)
        except ValueError:
            raise GfimuError(f"expected a number, got {x!r}") from None
    if not isinstance(x, int | float) or isinstance(x, bool):
        raise GfimuError(f"expected a number, got {x!r}")
    return float(x)


def column_names(rec: ArrayRecording) -> Sequence[str]:
    """The CSV column names of a recording: ``t``, accelerometer channels, gyro channels,
    sample ages (``age.c0``, ...)."""
    ages = [] if rec.sample_age is None else [f"age.c{k}" for k in range(rec.sample_age.shape[1])]
    return ["t", *rec.layout.names, *(rec.gyro_names or ()), *ages]
