"""Drawings of layouts (matplotlib, imported lazily: ``pip install 'gfimu[plot]'``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gfimu._core import GfimuError
from gfimu.layout import Layout

__all__ = ["draw_layouts"]


def draw_layouts(layouts: Sequence[Layout], path: str | Path, *, titles: Sequence[str] | None = None) -> Path:
    """Draw layouts side by side in 3-D (sensors as arrows along their directions) into ``path``.

    Parameters
    ----------
    layouts : sequence of Layout
    path : str or Path
        Output image (the format follows the suffix, e.g. ``.png``, ``.svg``, ``.pdf``).
    titles : sequence of str, optional
        One per layout (default: their titles).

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
    if not layouts or not all(isinstance(x, Layout) for x in layouts):
        raise GfimuError("layouts must be a non-empty sequence of gfimu.Layout")
    titles = list(titles) if titles is not None else [x.title for x in layouts]
    if len(titles) != len(layouts):
        raise GfimuError("titles: give one per layout")
    fig = plt.figure(figsize=(5.5 * len(layouts), 5.5))
    for i, (lay, title) in enumerate(zip(layouts, titles, strict=True)):
        ax = fig.add_subplot(1, len(layouts), i + 1, projection="3d")
        p, d = lay.positions, lay.directions
        span = float(np.max(np.abs(p))) or 1.0
        arrow = 0.35 * span
        origin = np.linalg.norm(p, axis=1) < 1e-12
        ax.quiver(*p[~origin].T, *(d[~origin] * arrow).T, color="tab:red", label="off-origin")
        ax.quiver(*p[origin].T, *(d[origin] * arrow).T, color="black", label="origin")
        ax.scatter(*p.T, color="tab:blue", s=12)
        t = np.linspace(0, 2 * np.pi, 100)
        c, s, z = span * np.cos(t), span * np.sin(t), np.zeros_like(t)
        for xs, ys, zs in ((c, s, z), (z, c, s), (s, z, c)):
            ax.plot(xs, ys, zs, color="0.8", lw=0.8)
        lim = 1.3 * span
        ax.set(
            xlim=(-lim, lim),
            ylim=(-lim, lim),
            zlim=(-lim, lim),
            xlabel="x (m)",
            ylabel="y (m)",
            zlabel="z (m)",
        )
        ax.set_title(title, fontsize=9, wrap=True)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
