"""Accelerometer layouts: positions and sensing directions, with TOML/JSON files."""

from __future__ import annotations

import json
import textwrap
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gfimu import _core, _display
from gfimu._arrays import as_finite, as_float_array, as_positive, as_text, frozen, shown
from gfimu._core import GfimuError
from gfimu._files import parse_document, read_document, write_document
from gfimu.model import canonical_gyro_axes

#: Length units accepted in layout files, in metres.
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}

FILE_FORMAT = "gfimu-layout"
FILE_VERSION = 1


class Layout:
    """An array of single-axis accelerometers (a GF-IMU or the accelerometers of a GR-IMU).

    Parameters
    ----------
    positions : (N, 3) array_like
        Sensor positions in the body frame, m, origin at the reference point.
    directions : (N, 3) array_like
        Sensitive directions; normalised (a norm below 1e-9 is an error).
    names : sequence of str, optional
        One distinct name per sensor; default ``"a0", "a1", ...``.
    title : str, optional
        A short description (kept in files).
    gyro_axes : str, optional
        The axes this array is meant to be used with gyroscopes on (a hint kept in files and
        used as the command line's default; the API functions take ``gyro_axes`` explicitly).

    Raises
    ------
    GfimuError
        For wrong shapes, NaN/inf values, zero directions, an empty layout, bad names.

    Examples
    --------
    >>> import gfimu
    >>> lay = gfimu.Layout([[0, 0, 0], [0.05, 0, 0]], [[1, 0, 0], [0, 2, 0]])
    >>> lay.n, lay.directions[1].tolist()
    (2, [0.0, 1.0, 0.0])
    """

    __slots__ = ("_directions", "_gyro_axes", "_names", "_positions", "_title")

    def __init__(
        self,
        positions: object,
        directions: object,
        names: Sequence[str] | None = None,
        *,
        title: str = "",
        gyro_axes: str = "",
    ) -> None:
        p = as_float_array(positions, "positions")
        d = as_float_array(directions, "directions")
        unit = _core.normalized_directions(p, d)  # validates shapes and values
        n = unit.shape[0]
        if names is None:
            names = [f"a{k}" for k in range(n)]
        if isinstance(names, str) or not isinstance(names, Iterable):
            raise GfimuError("names must be a sequence of strings, one per sensor")
        names = list(names)
        if len(names) != n:
            raise GfimuError(f"names must have one entry per sensor: {n} sensors, {len(names)} names")
        for k, name in enumerate(names):
            if not isinstance(name, str) or not name:
                raise GfimuError(f"names[{k}] must be a non-empty string, got {shown(name)}")
        if len(set(names)) != n:
            dup = sorted({x for x in names if names.count(x) > 1})
            raise GfimuError(f"names must be distinct; repeated: {', '.join(dup)}")
        if not isinstance(title, str):
            raise GfimuError("title must be a string")
        self._positions = frozen(p)
        self._directions = frozen(unit)
        self._names = tuple(names)
        self._title = title
        self._gyro_axes = canonical_gyro_axes(gyro_axes)

    # -- data -------------------------------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        """(N, 3) read-only array, sensor positions in m."""
        return self._positions

    @property
    def directions(self) -> np.ndarray:
        """(N, 3) read-only array, unit sensitive directions."""
        return self._directions

    @property
    def names(self) -> tuple[str, ...]:
        """Sensor names, one per row."""
        return self._names

    @property
    def n(self) -> int:
        """Number of accelerometers N."""
        return self._positions.shape[0]

    @property
    def title(self) -> str:
        """Short description."""
        return self._title

    @property
    def gyro_axes(self) -> str:
        """Axes the array is meant to be used with gyros on (a hint; "" for a GF-IMU)."""
        return self._gyro_axes

    def __len__(self) -> int:
        return self.n

    def __repr__(self) -> str:
        extra = f", title={self._title!r}" if self._title else ""
        extra += f", gyro_axes={self._gyro_axes!r}" if self._gyro_axes else ""
        return f"Layout(n={self.n}{extra})"

    def __str__(self) -> str:
        head = self._title or "layout"
        gyros = f", meant for gyros on {self._gyro_axes}" if self._gyro_axes else ""
        count = f"{self.n} accelerometer{'s' if self.n != 1 else ''}{gyros}"
        lines = textwrap.wrap(f"{head} ({count})", 100, subsequent_indent="    ")
        return "\n".join([*lines, _display.sensor_table(self._positions, self._directions, self._names)])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Layout):
            return NotImplemented
        return (
            self._names == other._names
            and np.array_equal(self._positions, other._positions)
            and np.array_equal(self._directions, other._directions)
            and self._title == other._title
            and self._gyro_axes == other._gyro_axes
        )

    __hash__ = None  # type: ignore[assignment]

    # -- copies and pickles: the same read-only arrays ----------------------------------------
    def __copy__(self) -> Layout:
        new = Layout.__new__(Layout)
        for slot in Layout.__slots__:
            object.__setattr__(new, slot, getattr(self, slot))  # the same read-only arrays
        return new

    def __deepcopy__(self, memo: dict[int, object]) -> Layout:
        new = Layout.__new__(Layout)
        new.__setstate__(self.__getstate__())
        memo[id(self)] = new
        return new

    def __getstate__(self) -> dict[str, object]:
        return {
            "positions": np.array(self._positions),
            "directions": np.array(self._directions),
            "names": self._names,
            "title": self._title,
            "gyro_axes": self._gyro_axes,
        }

    def __setstate__(self, state: dict[str, object]) -> None:
        # The arrays as written (already validated and normalised: no second normalisation that
        # could move a bit), read-only again.
        positions = as_float_array(state["positions"], "positions", ndim=2)
        directions = as_float_array(state["directions"], "directions", ndim=2)
        raw_names = state["names"]
        if not isinstance(raw_names, tuple | list) or not all(isinstance(n, str) for n in raw_names):
            raise GfimuError("a pickled Layout with inconsistent fields")
        names: tuple[str, ...] = tuple(raw_names)
        if (
            positions.shape != directions.shape
            or positions.shape[1:] != (3,)
            or len(names) != positions.shape[0]
        ):
            raise GfimuError("a pickled Layout with inconsistent fields")
        self._positions = frozen(positions)
        self._directions = frozen(directions)
        self._names = names
        self._title = str(state["title"])
        self._gyro_axes = str(state["gyro_axes"])

    # -- measurement matrices -----------------------------------------------------------------
    def h_matrix(self) -> np.ndarray:
        """H, (N, 12): ``y = H x`` with x the 12 :data:`gfimu.VARIABLES` (the paper's Eq. 73)."""
        return _core.h_matrix(self._positions, self._directions)

    def j_matrix(self) -> np.ndarray:
        """Hanson's J, (N, 6): columns ``wdot_x..z, f_x..z`` (the paper's Eq. 71)."""
        return _core.j_matrix(self._positions, self._directions)

    # -- derived layouts ------------------------------------------------------------------------
    def _with(self, positions: np.ndarray, directions: np.ndarray, names: Sequence[str]) -> Layout:
        return Layout(positions, directions, names, title=self._title, gyro_axes=self._gyro_axes)

    def rotated(self, rotation: object) -> Layout:
        """The layout after a rigid rotation of the body: ``r -> R r``, ``d -> R d``.

        Parameters
        ----------
        rotation : (3, 3) array_like
            A proper rotation matrix (orthogonal, determinant +1, to 1e-9).
        """
        r = as_float_array(rotation, "rotation")
        if r.shape != (3, 3) or not np.all(np.isfinite(r)):
            raise GfimuError(f"rotation must be a finite (3, 3) matrix, got shape {r.shape}")
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
            raise GfimuError("rotation must be a proper rotation matrix (R R^T = I, det R = +1)")
        return self._with(self._positions @ r.T, self._directions @ r.T, self._names)

    def scaled(self, factor: float) -> Layout:
        """The layout with every position multiplied by ``factor`` (> 0)."""
        f = as_positive(factor, "factor")
        try:
            return self._with(self._positions * f, self._directions, self._names)
        except GfimuError as exc:
            raise GfimuError(f"factor = {shown(f)}: {exc}") from None

    def select(self, sensors: Sequence[int] | Sequence[str]) -> Layout:
        """The sub-layout of the given sensors (indices or names), in the given order."""
        idx = []
        for s in sensors:
            if isinstance(s, str):
                if s not in self._names:
                    raise GfimuError(
                        f"sensors: no sensor named {shown(s)}; names are {', '.join(self._names)}"
                    )
                idx.append(self._names.index(s))
            elif isinstance(s, int | np.integer) and -self.n <= int(s) < self.n:
                idx.append(int(s) % self.n)
            else:
                raise GfimuError(f"sensors: {shown(s)} is not a sensor index in [0, {self.n}) or a name")
        if not idx:
            raise GfimuError("sensors: select at least one sensor")
        if len(set(idx)) != len(idx):
            raise GfimuError("sensors: each sensor may be selected once")
        return self._with(self._positions[idx], self._directions[idx], [self._names[i] for i in idx])

    def concat(self, other: Layout) -> Layout:
        """This layout followed by the sensors of ``other`` (names must stay distinct)."""
        if not isinstance(other, Layout):
            raise GfimuError("other must be a Layout")
        return self._with(
            np.vstack([self._positions, other._positions]),
            np.vstack([self._directions, other._directions]),
            self._names + other._names,
        )

    # -- files ------------------------------------------------------------------------------------
    def as_dict(self) -> dict[str, Any]:
        """A JSON/TOML-ready description (positions in m)."""
        out: dict[str, Any] = {"format": FILE_FORMAT, "version": FILE_VERSION, "length_unit": "m"}
        if self._title:
            out["title"] = self._title
        if self._gyro_axes:
            out["gyro_axes"] = self._gyro_axes
        out["sensors"] = [
            {"name": n, "position": [float(v) for v in p], "direction": [float(v) for v in d]}
            for n, p, d in zip(self._names, self._positions, self._directions, strict=True)
        ]
        return out

    @classmethod
    def from_dict(cls, data: object, *, source: str = "layout") -> Layout:
        """Read :meth:`as_dict` output (or a hand-written file). Errors name the field."""
        if not isinstance(data, dict):
            raise GfimuError(f"{source}: expected a table of layout fields, got {type(data).__name__}")
        known = {"format", "version", "length_unit", "title", "gyro_axes", "sensors"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise GfimuError(
                f"{source}: unknown field(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
            )
        fmt = data.get("format", FILE_FORMAT)
        if fmt != FILE_FORMAT:
            raise GfimuError(f"{source}: format must be {shown(FILE_FORMAT)}, got {shown(fmt)}")
        version = data.get("version", FILE_VERSION)
        if version != FILE_VERSION:
            raise GfimuError(
                f"{source}: version {shown(version)} is not supported (this gfimu reads version {FILE_VERSION})"
            )
        unit = data.get("length_unit", "m")
        if not isinstance(unit, str) or unit not in LENGTH_UNITS:
            raise GfimuError(
                f"{source}: length_unit must be one of {', '.join(LENGTH_UNITS)}, got {shown(unit)}"
            )
        title = data.get("title", "")
        if not isinstance(title, str):
            raise GfimuError(f"{source}: title must be a string")
        gyro = data.get("gyro_axes", "")
        if not isinstance(gyro, str):
            raise GfimuError(f"{source}: gyro_axes must be a string such as 'yz'")
        sensors = data.get("sensors")
        if not isinstance(sensors, list) or not sensors:
            raise GfimuError(f"{source}: sensors must be a non-empty list of sensor tables")
        names, pos, dirs = [], [], []
        for k, s in enumerate(sensors):
            where = f"{source}: sensors[{k}]"
            if not isinstance(s, dict):
                raise GfimuError(f"{where} must be a table with position and direction")
            extra = sorted(set(s) - {"name", "position", "direction"})
            if extra:
                raise GfimuError(f"{where}: unknown field(s) {', '.join(extra)}")
            for field in ("position", "direction"):
                v = s.get(field)
                if not (
                    isinstance(v, list)
                    and len(v) == 3
                    and all(isinstance(c, int | float) and not isinstance(c, bool) for c in v)
                ):
                    raise GfimuError(f"{where}.{field}: expected a list of 3 numbers, got {shown(v)}")
                for c in v:
                    as_finite(c, f"{where}.{field}")
            name = s.get("name", f"a{k}")
            if not isinstance(name, str) or not name:
                raise GfimuError(f"{where}.name: expected a non-empty string, got {shown(name)}")
            names.append(name)
            pos.append([float(c) * LENGTH_UNITS[unit] for c in s["position"]])
            dirs.append([float(c) for c in s["direction"]])
        try:
            return cls(pos, dirs, names, title=title, gyro_axes=gyro)
        except GfimuError as exc:
            raise GfimuError(f"{source}: {exc}") from None

    def as_json(self, *, indent: int | None = 2) -> str:
        """The layout as JSON text."""
        return json.dumps(self.as_dict(), indent=indent)

    @classmethod
    def from_json(cls, text: str, *, source: str = "layout JSON") -> Layout:
        """A layout from JSON text."""
        data = parse_document(as_text(text, "text"), "JSON", source, "layout")
        return cls.from_dict(data, source=source)

    def as_toml(self) -> str:
        """The layout as TOML text."""
        d = self.as_dict()
        lines = ["# gfimu accelerometer layout: positions in m (body frame), unit sensing directions"]
        for key in ("format", "version", "length_unit", "title", "gyro_axes"):
            if key in d:
                lines.append(f"{key} = {json.dumps(d[key])}")
        for s in d["sensors"]:
            lines += [
                "",
                "[[sensors]]",
                f"name = {json.dumps(s['name'])}",
                f"position = [{', '.join(repr(v) for v in s['position'])}]",
                f"direction = [{', '.join(repr(v) for v in s['direction'])}]",
            ]
        return "\n".join(lines) + "\n"

    @classmethod
    def from_toml(cls, text: str, *, source: str = "layout TOML") -> Layout:
        """A layout from TOML text."""
        data = parse_document(as_text(text, "text"), "TOML", source, "layout")
        return cls.from_dict(data, source=source)

    def to_file(self, path: str | Path) -> None:
        """Write the layout; the format follows the suffix (``.toml`` or ``.json``)."""
        write_document(path, "layout", {".toml": self.as_toml, ".json": self.as_json})

    @classmethod
    def from_file(cls, path: str | Path) -> Layout:
        """Read a ``.toml`` or ``.json`` layout file."""
        data, name = read_document(path, "layout")
        return cls.from_dict(data, source=name)
