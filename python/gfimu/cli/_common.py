"""Helpers shared by the sub-commands: loading layouts, formatting numbers and tables."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from gfimu import presets
from gfimu._core import GfimuError
from gfimu.layout import Layout


def add_layout_arguments(parser: argparse.ArgumentParser) -> None:
    """``LAYOUT`` (preset name or file), ``--l`` and ``--gyro``."""
    parser.add_argument(
        "layout",
        metavar="PRESET_OR_FILE",
        help="a preset name (see `gfimu presets`) or a .toml/.json layout file",
    )
    parser.add_argument(
        "--l",
        type=float,
        default=None,
        metavar="M",
        help="lever arm of a preset in m (default 1.0)",
    )
    parser.add_argument(
        "--gyro",
        default=None,
        metavar="AXES",
        help="axes measured by gyroscopes, e.g. yz ('' for none; default: the layout's own hint)",
    )


def load_layout(spec: str, l: float | None) -> Layout:
    """A preset (with lever arm ``l``) or a layout file."""
    if spec in presets.names():
        return presets.get(spec, l=1.0 if l is None else l)
    path = Path(spec)
    if path.suffix.lower() in (".toml", ".json"):
        if l is not None:
            raise GfimuError("--l applies to presets only; a layout file gives its own positions")
        return Layout.from_file(path)
    raise GfimuError(
        f"{spec!r} is neither a preset ({', '.join(presets.names())}) nor a .toml/.json layout file"
    )


def resolve_gyro(gyro: str | None, layout: Layout) -> str:
    """The ``--gyro`` value, or the layout's hint when not given."""
    return layout.gyro_axes if gyro is None else gyro


def fmt(value: float | None, places: int = 4) -> str:
    """A number for a table: fixed decimals, "inf", or "-" for an absent value."""
    if value is None:
        return "-"
    if math.isinf(value):
        return "inf"
    if math.isnan(value):
        return "nan"
    return f"{value:.{places}f}"


def table(headers: Sequence[str], rows: Sequence[Sequence[str]], *, align_left: int = 1) -> str:
    """A plain-text table; the first ``align_left`` columns are left-aligned, the rest right."""
    widths = [max(len(str(c)) for c in col) for col in zip(headers, *rows, strict=True)]

    def line(cells: Sequence[str]) -> str:
        out = []
        for i, (c, w) in enumerate(zip(cells, widths, strict=True)):
            out.append(str(c).ljust(w) if i < align_left else str(c).rjust(w))
        return "  ".join(out).rstrip()

    rule = "  ".join("-" * w for w in widths)
    return "\n".join([line(headers), rule, *(line(r) for r in rows)])


def print_json(data: Any) -> None:
    """JSON to stdout (non-finite floats as strings)."""

    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        return v

    print(json.dumps(clean(data), indent=2))
