"""Drawings of layouts (matplotlib, imported lazily: ``pip install 'gfimu[plot]'``)."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gfimu._core import GfimuError
from gfimu._files import checked_path, writing
from gfimu.layout import Layout

__all__ = ["draw_layouts"]


def draw_layouts(
    layouts: Sequence[Layout],
    path: str | Path,
    *,
    titles: Sequence[str] | None = None,
    names: bool = False,
) -> Path:
    """Draw layouts side by side in 3-D into ``path``, all at the same scale: each sensor as an
    arrow along its sensing direction, coloured by kind (origin, tangential, centripetal, mixed;
    see :func:`gfimu.plots.sensor_kinds`) with a legend, and the lever arm drawn.

    Parameters
    ----------
    layouts : sequence of Layout
    path : str or Path
        Output image (the format follows the suffix, e.g. ``.png``, ``.svg``, ``.pdf``).
    titles : sequence of str, optional
        One per layout (default: their titles).
    names : bool, default False
        Label the sensors.

    Returns
    -------
    Path
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise GfimuError("drawing needs matplotlib: pip install 'gfimu[plot]'") from None
    from gfimu.plots import plot_layout

    if not layouts or not all(isinstance(x, Layout) for x in layouts):
        raise GfimuError("layouts must be a non-empty sequence of gfimu.Layout")
    titles = list(titles) if titles is not None else [x.title for x in layouts]
    if len(titles) != len(layouts):
        raise GfimuError("titles: give one per layout")
    levers = [float(np.max(np.linalg.norm(x.positions, axis=1))) for x in layouts]
    extent = 1.35 * (max(levers) or 1.0)
    arrow = 0.35 * (max(levers) or 1.0)
    fig = plt.figure(figsize=(5.6 * len(layouts), 6.0))
    for i, (lay, title) in enumerate(zip(layouts, titles, strict=True)):
        ax = fig.add_subplot(1, len(layouts), i + 1, projection="3d")
        wrapped = "\n".join(textwrap.fill(t, 60) for t in str(title).split("\n"))
        plot_layout(lay, ax=ax, title=wrapped, extent=extent, arrow_length=arrow, names=names)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.04, top=0.9, wspace=0.08)
    out = checked_path(path)
    with writing(out):
        fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out
