"""Pictures: an accelerometer array in 3-D (like the paper's Figs. 1, 8 and 11) and estimation
errors against the index-predicted standard deviation.

matplotlib is an optional extra (``pip install 'gfimu[plot]'``), imported only when a function
here is called. Every function returns the matplotlib ``Figure`` and, given ``path``, saves it
(format from the suffix) and closes it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gfimu._core import GfimuError
from gfimu.layout import Layout
from gfimu.model import GROUPS, VARIABLES

__all__ = ["plot_errors", "plot_layout", "sensor_kinds"]

#: Colours of the sensor kinds (the paper draws the linear-motion triad in black).
KIND_COLORS = {"origin": "black", "tangential": "tab:blue", "centripetal": "tab:red", "mixed": "tab:green"}

_UNITS = {"wdot": "rad/s$^2$", "sq1": "rad$^2$/s$^2$", "sq2": "rad$^2$/s$^2$", "f": "m/s$^2$"}
_TITLES = {
    "wdot": r"angular acceleration $\dot\omega$",
    "sq1": r"cross products $\omega_{SQ1}$",
    "sq2": r"squares $\omega_{SQ2}$",
    "f": "specific force $f$",
}


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        raise GfimuError("plots need matplotlib: pip install 'gfimu[plot]'") from None
    return plt


def sensor_kinds(layout: Layout, *, tol: float = 1e-9) -> list[str]:
    """Kind of each sensor: "origin" (at r = 0), "tangential" (d perpendicular to r: it sees
    angular acceleration), "centripetal" (d along r: only the quadratic terms) or "mixed"."""
    kinds = []
    for r, d in zip(layout.positions, layout.directions, strict=True):
        nr = float(np.linalg.norm(r))
        if nr <= tol:
            kinds.append("origin")
            continue
        c = abs(float(r @ d)) / nr
        kinds.append("tangential" if c <= 1e-6 else "centripetal" if c >= 1 - 1e-6 else "mixed")
    return kinds


def _finish(fig: Any, path: str | Path | None, plt: Any) -> Any:
    if path is not None:
        fig.savefig(Path(path), dpi=150, bbox_inches="tight")
        plt.close(fig)
    return fig


def plot_layout(
    layout: Layout,
    *,
    ax: Any = None,
    title: str | None = None,
    names: bool = False,
    arrow_length: float | None = None,
    circles: bool = True,
    elev: float = 22.0,
    azim: float = 35.0,
    path: str | Path | None = None,
) -> Any:
    """Draw ``layout`` in 3-D: each accelerometer as an arrow along its sensing direction.

    Parameters
    ----------
    layout : Layout
    ax : matplotlib 3-D Axes, optional
        Draw into it (default: a new figure).
    title : str, optional
        Default: the layout's title.
    names : bool, default False
        Label every sensor with its name.
    arrow_length : float, optional
        Arrow length, m (default 0.35 of the largest lever arm).
    circles : bool, default True
        Draw the circles of radius l (the largest lever arm) in the xy, yz and zx planes, on which
        the paper's Fig. 1 places the rotation accelerometers.
    elev, azim : float
        View angles, deg.
    path : str or Path, optional
        Save the figure there (e.g. ``layout.png``) and close it.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(layout, Layout):
        raise GfimuError(f"layout must be a gfimu.Layout, got {type(layout).__name__}")
    plt = _pyplot()
    if ax is None:
        fig = plt.figure(figsize=(6.4, 6.0))
        ax = fig.add_subplot(projection="3d")
    else:
        fig = ax.figure
    pos, dirs = layout.positions, layout.directions
    lever = float(np.max(np.linalg.norm(pos, axis=1))) if np.any(pos) else 1.0
    length = 0.35 * lever if arrow_length is None else float(arrow_length)
    extent = lever * 1.35
    # Body axes.
    for i, label in enumerate("xyz"):
        e = np.zeros(3)
        e[i] = extent
        ax.plot(*zip(-e * 0.2, e, strict=True), color="0.55", lw=0.8)
        ax.text(*(e * 1.05), label, color="0.3", fontsize=11)
    if circles:
        th = np.linspace(0.0, 2.0 * np.pi, 181)
        c, s = lever * np.cos(th), lever * np.sin(th)
        z = np.zeros_like(th)
        for xs, ys, zs in ((c, s, z), (z, c, s), (s, z, c)):
            ax.plot(xs, ys, zs, color="0.75", lw=0.6, ls=":")
    kinds = sensor_kinds(layout)
    seen: set[str] = set()
    for r, d, kind, name in zip(pos, dirs, kinds, layout.names, strict=True):
        color = KIND_COLORS[kind]
        ax.quiver(
            *r,
            *(d * length),
            color=color,
            lw=2.0,
            arrow_length_ratio=0.3,
            label=None if kind in seen else kind,
        )
        seen.add(kind)
        ax.scatter(*r, color=color, s=14, depthshade=False)
        if names:
            ax.text(*(r + d * length * 1.1), name, fontsize=7, color=color)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.pane.fill = False
        axis.pane.set_edgecolor("0.85")
    lim = (-extent, extent)
    ax.set_xlim(lim)
    ax.set_ylim(lim)
    ax.set_zlim(lim)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.view_init(elev=elev, azim=azim)
    ax.set_title(title if title is not None else (layout.title or f"{layout.n} accelerometers"), fontsize=10)
    ax.legend(loc="upper left", fontsize=8, frameon=False)
    return _finish(fig, path, plt)


def plot_errors(
    t: object,
    errors: object,
    *,
    predicted_std: object = None,
    title: str | None = None,
    max_points: int = 4000,
    bins: int = 60,
    path: str | Path | None = None,
) -> Any:
    """Estimation errors of the 12 variables: time series (left) and histograms (right) per group,
    against the predicted standard deviation.

    Parameters
    ----------
    t : (n,) array_like
        Times, s.
    errors : (n, 12) array_like
        ``estimate - truth`` (e.g. ``sim.errors(gfimu.estimate_ls(lay, sim.y))``).
    predicted_std : (12,) array_like, optional
        Predicted sd per variable (e.g. :func:`gfimu.ls_error_std`): dashed +-1 sd lines on the
        time series and the Gaussian density on the histograms.
    title : str, optional
    max_points : int, default 4000
        The time series are thinned to at most this many points (the histograms use every sample).
    bins : int, default 60
    path : str or Path, optional
        Save the figure there and close it.

    Returns
    -------
    matplotlib.figure.Figure
    """
    tt = np.asarray(t, dtype=np.float64)
    err = np.asarray(errors, dtype=np.float64)
    if err.ndim != 2 or err.shape[1] != 12 or tt.shape != (err.shape[0],):
        raise GfimuError(f"errors must be (n, 12) and t (n,); got {err.shape} and {tt.shape}")
    pred = None if predicted_std is None else np.asarray(predicted_std, dtype=np.float64)
    if pred is not None and pred.shape != (12,):
        raise GfimuError(f"predicted_std must have shape (12,), got {pred.shape}")
    plt = _pyplot()
    fig, axes = plt.subplots(4, 2, figsize=(11, 10), gridspec_kw={"width_ratios": [2.4, 1]})
    step = max(1, err.shape[0] // max(1, max_points))
    colors = ["tab:blue", "tab:orange", "tab:green"]
    for g, (group, members) in enumerate(GROUPS.items()):
        ts, hist = axes[g]
        idx = [VARIABLES.index(v) for v in members]
        finite = [i for i in idx if np.any(np.isfinite(err[:, i]))]
        active = [i for i in finite if np.nanmax(np.abs(err[:, i])) > 0]
        for c, i in zip(colors, idx, strict=True):
            if i not in active:
                continue
            ts.plot(tt[::step], err[::step, i], lw=0.6, color=c, label=VARIABLES[i])
            vals = err[:, i][np.isfinite(err[:, i])]
            hist.hist(vals, bins=bins, density=True, histtype="step", color=c)
            if pred is not None and np.isfinite(pred[i]) and pred[i] > 0:
                for sgn in (-1, 1):
                    ts.axhline(sgn * pred[i], color="black", ls="--", lw=0.8)
                x = np.linspace(-4 * pred[i], 4 * pred[i], 200)
                pdf = np.exp(-0.5 * (x / pred[i]) ** 2) / (pred[i] * np.sqrt(2 * np.pi))
                hist.plot(x, pdf, color="black", ls="--", lw=0.9)
        if not active:
            reason = (
                "not estimated (known or NaN)" if not finite else "error identically 0 (zero column of H)"
            )
            ts.text(0.5, 0.5, reason, transform=ts.transAxes, ha="center", va="center", color="0.4")
            hist.set_yticks([])
        ts.set_title(_TITLES[group], fontsize=9, loc="left")
        ts.set_ylabel(f"error ({_UNITS[group]})", fontsize=8)
        if active:
            ts.legend(fontsize=7, ncol=3, loc="upper right", frameon=False)
        hist.set_xlabel(f"error ({_UNITS[group]})", fontsize=8)
        hist.tick_params(labelsize=7)
        hist.locator_params(axis="x", nbins=5)
        ts.tick_params(labelsize=7)
    axes[-1][0].set_xlabel("t (s)")
    note = " (dashed: predicted +-1 sd and its Gaussian density)" if pred is not None else ""
    fig.suptitle((title or "Estimation errors") + note, fontsize=10)
    fig.tight_layout()
    return _finish(fig, path, plt)
