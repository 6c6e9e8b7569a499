"""Pictures: an accelerometer array in 3-D (like the paper's Figs. 1, 8 and 11) and estimation
errors against the index-predicted standard deviation.

matplotlib is an optional extra (``pip install 'gfimu[plot]'``), imported only when a function
here is called. Every function returns the matplotlib ``Figure`` and, given ``path``, saves it
(format from the suffix) and closes it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gfimu._arrays import as_layout
from gfimu._core import GfimuError
from gfimu._files import checked_path, writing
from gfimu.layout import Layout
from gfimu.model import GROUPS, VARIABLES

__all__ = ["plot_errors", "plot_layout", "plot_rates", "sensor_kinds"]

#: Colours of the sensor kinds (the paper draws the linear-motion triad in black).
KIND_COLORS = {"origin": "black", "tangential": "tab:blue", "centripetal": "tab:red", "mixed": "tab:green"}

#: The legend entry of each kind of sensor: what its direction is to its position, and what it sees.
KIND_LABELS = {
    "origin": "origin (at the reference point: f only)",
    "tangential": "tangential (d across r: wdot x r)",
    "centripetal": "centripetal (d along r: w x (w x r))",
    "mixed": "mixed (d oblique to r: both terms)",
}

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
        out = checked_path(path)
        with writing(out):
            fig.savefig(out, dpi=150, bbox_inches="tight")
        plt.close(fig)
    return fig


def _draw_names(
    ax: Any, layout: Layout, length: float, lines: Sequence[tuple[np.ndarray, np.ndarray]] = ()
) -> None:
    """Write the sensor names beside their points, where they cover no arrow, axis or other name.

    The sensors sharing a position get one label listing their names. Each label tries 16
    directions around its point (on screen) and takes the one whose text box covers the fewest
    drawn points (arrows, body axes, sensors) and no earlier label. Call it after the view and
    limits are set; the labels are placed for that view. ``lines`` are further segments (3-D end
    points) to keep clear.
    """
    from mpl_toolkits.mplot3d import proj3d  # type: ignore[import-untyped]

    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    proj = ax.get_proj()

    def to_2d(p: np.ndarray) -> tuple[float, float]:
        x, y, _ = proj3d.proj_transform(p[0], p[1], p[2], proj)
        return float(x), float(y)

    def screen(p: np.ndarray) -> np.ndarray:
        return np.asarray(ax.transData.transform(to_2d(p)), dtype=float)

    pos, dirs = layout.positions, layout.directions
    lim = float(ax.get_xlim()[1])
    # What the labels must not cover, sampled along every arrow and body axis.
    steps = np.linspace(0.0, 1.0, 12)[:, None]
    obstacles = [screen(r + t * d * length) for r, d in zip(pos, dirs, strict=True) for t in steps[:, 0]]
    for i in range(3):
        e = np.zeros(3)
        e[i] = lim
        obstacles += [screen(-0.2 * e + t * 1.2 * e) for t in steps[:, 0]]
    for a, b in lines:
        obstacles += [screen(a + t * (b - a)) for t in steps[:, 0]]
    obs = np.array(obstacles)
    kinds = sensor_kinds(layout)
    groups: dict[tuple[float, ...], list[int]] = {}
    for k, r in enumerate(pos):
        groups.setdefault(tuple(np.round(r, 9)), []).append(k)
    angles = np.radians(np.arange(0.0, 360.0, 22.5))
    placed: list[Any] = []
    for key, members in groups.items():
        r = np.array(key)
        at_origin = kinds[members[0]] == "origin"
        # The origin triad: one label per arrow, beyond its tip; elsewhere one label per point.
        items = [([k], dirs[k] * length * 1.05) for k in members] if at_origin else [(members, r)]
        for ks, anchor in items:
            ks_kinds = {kinds[k] for k in ks}
            color = KIND_COLORS[ks_kinds.pop()] if len(ks_kinds) == 1 else "0.2"
            ann = ax.annotate(
                ", ".join(layout.names[k] for k in ks),
                xy=to_2d(anchor),
                xytext=(0.0, 0.0),
                textcoords="offset points",
                fontsize=7,
                color=color,
                bbox={"fc": "white", "ec": "none", "alpha": 0.75, "pad": 0.3},
            )
            best, best_score = None, np.inf
            for a in angles:
                c, s_ = float(np.cos(a)), float(np.sin(a))
                ann.set_ha("left" if c > 0.38 else "right" if c < -0.38 else "center")
                ann.set_va("bottom" if s_ > 0.38 else "top" if s_ < -0.38 else "center")
                ann.xyann = (5.0 * c, 5.0 * s_)
                box = ann.get_window_extent(renderer).expanded(1.08, 1.15)
                inside = (
                    (obs[:, 0] >= box.x0)
                    & (obs[:, 0] <= box.x1)
                    & (obs[:, 1] >= box.y0)
                    & (obs[:, 1] <= box.y1)
                )
                score = float(np.sum(inside)) + 100.0 * sum(box.overlaps(p) for p in placed)
                if score < best_score:
                    best, best_score = (ann.get_ha(), ann.get_va(), ann.xyann), score
            assert best is not None
            ann.set_ha(best[0])
            ann.set_va(best[1])
            ann.xyann = best[2]
            placed.append(ann.get_window_extent(renderer))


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
    extent: float | None = None,
    legend: bool = True,
    path: str | Path | None = None,
) -> Any:
    """Draw ``layout`` in 3-D: each accelerometer as an arrow along its sensing direction,
    coloured by kind (:func:`sensor_kinds`; legend in the corner), with the lever arm ``l`` (the
    largest distance of a sensor from the origin) drawn as a dashed radius and named in the legend.

    Parameters
    ----------
    layout : Layout
    ax : matplotlib 3-D Axes, optional
        Draw into it (default: a new figure).
    title : str, optional
        Default: the layout's title.
    names : bool, default False
        Label the sensors with their names (sensors sharing a position share one label).
    arrow_length : float, optional
        Arrow length, m (default 0.35 of the largest lever arm).
    circles : bool, default True
        Draw the circles of radius l in the xy, yz and zx planes, on which the paper's Fig. 1
        places the rotation accelerometers.
    elev, azim : float
        View angles, deg.
    extent : float, optional
        Half-width of the drawn cube, m (default 1.35 l). Give the same value to several plots
        to draw them at the same scale.
    legend : bool, default True
        The legend of the arrow colours.
    path : str or Path, optional
        Save the figure there (e.g. ``layout.png``) and close it.

    Returns
    -------
    matplotlib.figure.Figure
    """
    layout = as_layout(layout)
    plt = _pyplot()
    if ax is None:
        fig = plt.figure(figsize=(6.4, 6.0))
        ax = fig.add_subplot(projection="3d")
    else:
        fig = ax.figure
    pos, dirs = layout.positions, layout.directions
    lever = float(np.max(np.linalg.norm(pos, axis=1))) if np.any(pos) else 1.0
    length = 0.35 * lever if arrow_length is None else float(arrow_length)
    lim = lever * 1.35 if extent is None else float(extent)
    if not (np.isfinite(lim) and lim > 0):
        raise GfimuError(f"extent must be positive and finite, got {extent}")
    # Body axes.
    for i, label in enumerate("xyz"):
        e = np.zeros(3)
        e[i] = lim * 0.95
        ax.plot(*zip(-e * 0.2, e, strict=True), color="0.55", lw=0.8)
        ax.text(*(e * 1.04), label, color="0.3", fontsize=11, ha="center", va="center")
    if circles:
        th = np.linspace(0.0, 2.0 * np.pi, 181)
        c, s = lever * np.cos(th), lever * np.sin(th)
        z = np.zeros_like(th)
        for xs, ys, zs in ((c, s, z), (z, c, s), (s, z, c)):
            ax.plot(xs, ys, zs, color="0.75", lw=0.6, ls=":")
    # The lever arm: a dashed radius in the xy plane, square to the line of sight, named in the legend.
    lever_line: list[tuple[np.ndarray, np.ndarray]] = []
    if np.any(pos):
        u = np.array([np.cos(np.radians(azim - 90.0)), np.sin(np.radians(azim - 90.0)), 0.0])
        lever_line.append((np.zeros(3), u * lever))
        ax.plot(
            *zip(np.zeros(3), u * lever, strict=True),
            color="tab:purple",
            lw=1.4,
            ls="--",
            label=f"largest lever arm {lever:.3g} m",
        )
    kinds = sensor_kinds(layout)
    seen: set[str] = set()
    for r, d, kind in zip(pos, dirs, kinds, strict=True):
        color = KIND_COLORS[kind]
        ax.quiver(
            *r,
            *(d * length),
            color=color,
            lw=2.0,
            arrow_length_ratio=0.3,
            label=None if kind in seen else KIND_LABELS[kind],
        )
        seen.add(kind)
        ax.scatter(*r, color=color, s=14, depthshade=False)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.pane.fill = False
        axis.pane.set_edgecolor("0.85")
    ax.set_xlim((-lim, lim))
    ax.set_ylim((-lim, lim))
    ax.set_zlim((-lim, lim))
    ax.set_box_aspect((1, 1, 1))
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(_tick_locator(plt))
    ax.tick_params(labelsize=8)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.zaxis.set_rotate_label(False)  # mplot3d would turn it to follow the axis
    ax.set_zlabel("z (m)", rotation=90)
    ax.view_init(elev=elev, azim=azim)
    ax.set_title(title if title is not None else (layout.title or f"{layout.n} accelerometers"), fontsize=10)
    if names:
        _draw_names(ax, layout, length, lever_line)
    if legend:
        ax.legend(loc="upper left", fontsize=8, frameon=False)
    return _finish(fig, path, plt)


def _tick_locator(plt: Any) -> Any:
    from matplotlib.ticker import MaxNLocator

    return MaxNLocator(nbins=4, symmetric=True)


def plot_errors(
    t: object,
    errors: object,
    *,
    predicted_std: object = None,
    predicted_mean: object = None,
    title: str | None = None,
    band_label: str | None = None,
    notes: Mapping[str, str] | None = None,
    max_points: int = 4000,
    bins: int = 60,
    path: str | Path | None = None,
) -> Any:
    """Estimation errors of the 12 variables: time series (left) and histograms (right) per group,
    against the predicted distribution.

    Parameters
    ----------
    t : (n,) array_like
        Times, s.
    errors : (n, 12) array_like
        ``estimate - truth`` (e.g. ``sim.errors(gfimu.estimate_ls(lay, sim.y))``).
    predicted_std : (12,) array_like, optional
        Predicted sd per variable (e.g. :func:`gfimu.ls_error_std`): dashed lines at
        ``predicted_mean +- predicted_std`` on the time series and the Gaussian density on the
        histograms. NaN for a variable without a prediction (e.g. one the layout does not
        determine): its legend entry says so.
    predicted_mean : (12,) array_like, optional
        Predicted mean error (default 0), e.g. the error a run's constant accelerometer bias
        causes: ``gfimu.estimate_ls(lay, sim.bias[None, :])[0]``.
    title : str, optional
    band_label : str, optional
        Legend text of the dashed lines (default "predicted +-1 sd").
    notes : mapping of str to str, optional
        A note per variable for its legend entry, e.g. ``{"wdot_x": "not identifiable"}``
        (default: "no prediction" for a variable whose ``predicted_std`` is NaN).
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
    mean = np.zeros(12) if predicted_mean is None else np.asarray(predicted_mean, dtype=np.float64)
    if mean.shape != (12,):
        raise GfimuError(f"predicted_mean must have shape (12,), got {mean.shape}")
    plt = _pyplot()
    fig, axes = plt.subplots(
        4, 2, figsize=(11, 10.5), gridspec_kw={"width_ratios": [2.4, 1]}, constrained_layout=True
    )
    step = max(1, err.shape[0] // max(1, max_points))
    colors = ["tab:blue", "tab:orange", "tab:green"]
    band = band_label or "predicted $\\pm$1 sd"
    for g, (group, members) in enumerate(GROUPS.items()):
        ts, hist = axes[g]
        idx = [VARIABLES.index(v) for v in members]
        finite = [i for i in idx if np.any(np.isfinite(err[:, i]))]
        active = [i for i in finite if np.nanmax(np.abs(err[:, i])) > 0]
        banded = False
        for c, i in zip(colors, idx, strict=True):
            if i not in active:
                continue
            no_pred = pred is not None and not (np.isfinite(pred[i]) and pred[i] > 0)
            note = (notes or {}).get(VARIABLES[i], "no prediction" if no_pred else "")
            label = VARIABLES[i] + (f" ({note})" if note else "")
            ts.plot(tt[::step], err[::step, i], lw=0.6, color=c, label=label)
            vals = err[:, i][np.isfinite(err[:, i])]
            hist.hist(vals, bins=bins, density=True, histtype="step", color=c)
            if pred is not None and np.isfinite(pred[i]) and pred[i] > 0 and np.isfinite(mean[i]):
                m = mean[i]
                # One black band when the predicted mean is 0; otherwise one per variable, in its colour.
                bc = "black" if predicted_mean is None else c
                for sgn in (1, -1):
                    ts.axhline(
                        m + sgn * pred[i],
                        color=bc,
                        ls="--",
                        lw=0.9,
                        label=band if not banded else None,
                    )
                    banded = True
                x = np.linspace(m - 4 * pred[i], m + 4 * pred[i], 200)
                pdf = np.exp(-0.5 * ((x - m) / pred[i]) ** 2) / (pred[i] * np.sqrt(2 * np.pi))
                hist.plot(x, pdf, color=bc, ls="--", lw=0.9)
        if not active:
            reason = (
                "not estimated (known or NaN)" if not finite else "error identically 0 (zero column of H)"
            )
            ts.text(0.5, 0.5, reason, transform=ts.transAxes, ha="center", va="center", color="0.4")
            hist.set_xticks([])
            hist.set_yticks([])
        else:
            hist.set_ylabel(f"density (1/({_UNITS[group]}))", fontsize=8)
        ts.set_title(_TITLES[group], fontsize=9, loc="left")
        ts.set_ylabel(f"error ({_UNITS[group]})", fontsize=8)
        if active:
            # Above the axes, right-aligned: off the traces; the variables first, then the band.
            handles, labels = ts.get_legend_handles_labels()
            order = sorted(range(len(labels)), key=lambda k: labels[k] == band)
            ts.legend(
                [handles[k] for k in order],
                [labels[k] for k in order],
                fontsize=7,
                ncol=4,
                loc="lower right",
                bbox_to_anchor=(1.0, 1.0),
                frameon=False,
                borderaxespad=0.1,
                handlelength=1.6,
            )
        hist.set_xlabel(f"error ({_UNITS[group]})", fontsize=8)
        hist.tick_params(labelsize=7)
        hist.locator_params(axis="x", nbins=5)
        ts.tick_params(labelsize=7)
    axes[-1][0].set_xlabel("t (s)")
    note = ""
    if pred is not None:
        note = "\n(dashed: the predicted error distribution"
        note += ", each variable in its colour)" if predicted_mean is not None else ")"
    fig.suptitle((title or "Estimation errors") + note, fontsize=10)
    return _finish(fig, path, plt)


#: Axis letters.
AXES = "xyz"

#: Colours and line styles of the estimates of :func:`plot_rates`, in order.
TRACE_COLORS = ("tab:blue", "tab:orange", "tab:red", "tab:green", "tab:purple")
TRACE_STYLES = ("-", "-", (0, (4, 1.5)), "-.", ":")


def plot_rates(
    t: object,
    reference: object,
    estimates: Mapping[str, object],
    *,
    reference_label: str = "gyro reference",
    shade: object = None,
    shade_label: str = "gyros saturated",
    window: slice | None = None,
    title: str | None = None,
    path: str | Path | None = None,
) -> Any:
    """The angular rate against a reference, one panel per axis.

    The reference is a wide grey band; the estimates follow in their order, each narrower than
    the one before and drawn over it (the last dashed), so every trace shows where they agree.

    Parameters
    ----------
    t : (n,) array_like
        Times, s.
    reference : (n, 3) array_like
        The reference rate, rad/s (drawn in black).
    estimates : mapping of str to (n, 3) array_like
        Estimated rates by label, rad/s.
    reference_label : str, default "gyro reference"
    shade : (n,) array_like of bool, optional
        Samples to shade (e.g. where a gyro saturated).
    shade_label : str, default "gyros saturated"
    window : slice, optional
        The samples to draw (default all).
    title : str, optional
    path : str or Path, optional
        Save the figure there and close it.

    Returns
    -------
    matplotlib.figure.Figure
    """
    tt = np.asarray(t, dtype=np.float64)
    n = tt.shape[0] if tt.ndim == 1 else -1
    ref = np.asarray(reference, dtype=np.float64)
    if tt.ndim != 1 or ref.shape != (n, 3):
        raise GfimuError(f"reference must be (n, 3) and t (n,); got {ref.shape} and {tt.shape}")
    est = {k: np.asarray(v, dtype=np.float64) for k, v in estimates.items()}
    for k, v in est.items():
        if v.shape != (n, 3):
            raise GfimuError(f"estimates[{k!r}] must have shape {(n, 3)}, got {v.shape}")
    mask = None if shade is None else np.asarray(shade, dtype=bool)
    if mask is not None and mask.shape != (n,):
        raise GfimuError(f"shade must have shape {(n,)}, got {mask.shape}")
    sl = window or slice(None)
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True, constrained_layout=True)
    ts = tt[sl]
    for a, ax in enumerate(axes):
        if mask is not None and mask[sl].any():
            ax.fill_between(
                ts,
                0,
                1,
                where=mask[sl],
                transform=ax.get_xaxis_transform(),
                color="0.88",
                lw=0,
                label=shade_label if a == 0 else None,
            )
        ax.plot(
            ts,
            ref[sl, a],
            color="black",
            lw=2.6,
            alpha=0.35,
            zorder=2,
            label=reference_label if a == 0 else None,
        )
        # Each later trace narrower and on top, so that none hides another where they agree.
        for j, (label, v) in enumerate(est.items()):
            ax.plot(
                ts,
                v[sl, a],
                color=TRACE_COLORS[j % len(TRACE_COLORS)],
                lw=max(0.6, 1.8 - 0.45 * j),
                ls=TRACE_STYLES[j % len(TRACE_STYLES)],
                alpha=0.9,
                zorder=3 + j,
                label=label if a == 0 else None,
            )
        ax.set_ylabel(f"$\\omega_{AXES[a]}$ (rad/s)")
        ax.tick_params(labelsize=8)
    axes[0].legend(fontsize=8, ncol=3, loc="lower right", bbox_to_anchor=(1.0, 1.0), frameon=False)
    axes[-1].set_xlabel("t (s)")
    if title:
        fig.suptitle(title, fontsize=10)
    return _finish(fig, path, plt)


def plot_clock_ages(
    fit: Any,
    t: object,
    *,
    span: float = 2.0,
    title: str | None = None,
    path: str | Path | None = None,
) -> Any:
    """The fitted sample ages of each chip (a :class:`gfimu.timing.ClockFit`).

    Top: each clock's sawtooth age (ms) over ``span`` seconds from the middle of ``t``, at the
    record times (points) and between them (lines). Bottom: each clock's phase per window less
    the line through it (cycles, thin) and the common drift (thick).

    Parameters
    ----------
    fit : gfimu.timing.ClockFit
    t : (n,) array_like
        Record times of the recording the fit is for, s.
    span : float
        Seconds drawn in the top panel.
    title : str, optional
    path : str or Path, optional
        Save the figure there and close it.
    """
    plt = _pyplot()
    tt = np.asarray(t, dtype=np.float64)
    if tt.ndim != 1 or tt.size < 2:
        raise GfimuError("t must be a 1-dimensional array of at least 2 times")
    mid = tt[tt.size // 2]
    sel = tt[(tt >= mid) & (tt < mid + span)]
    fine = np.linspace(sel[0], sel[-1], 2000)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 7), gridspec_kw={"height_ratios": [3, 2]})
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    ages_fine = fit.ages(fine) * 1e3
    ages_rec = fit.ages(sel) * 1e3
    for c in range(fit.n_clocks):
        col = colors[c % len(colors)]
        line = ages_fine[:, c].copy()
        line[1:][np.abs(np.diff(line)) > 0.5 * fit.period * 1e3] = np.nan  # no line across a wrap
        top.plot(fine - sel[0], line, color=col, lw=0.8, alpha=0.6)
        top.plot(
            sel - sel[0], ages_rec[:, c], ".", color=col, ms=4, label=f"chip {c + 1}: {fit.rate[c]:+.3f} c/s"
        )
    top.set_xlabel(f"time from {sel[0] - tt[0]:.1f} s, s")
    top.set_ylabel("sample age at the read, ms")
    top.set_ylim(-0.05, fit.period * 1e3 + 0.05)
    top.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.15))
    wt = np.asarray(fit.window_t) - tt[0]
    wp = np.asarray(fit.window_phase)
    if wt.size:
        for c in range(fit.n_clocks):
            bottom.plot(wt, wp[:, c] - np.nanmean(wp[:, c]), color=colors[c % len(colors)], lw=0.7, alpha=0.6)
        drift = (
            np.interp(np.asarray(fit.window_t), fit.drift_t, fit.drift)
            if fit.drift.size
            else np.zeros(wt.size)
        )
        bottom.plot(wt, drift, color="black", lw=2, label="common drift")
        bottom.legend(fontsize=8)
    bottom.set_xlabel("time in the recording, s")
    bottom.set_ylabel("phase per window, cycles")
    fig.suptitle(title or f"chip sample ages from the {fit.source}")
    fig.tight_layout()
    return _finish(fig, path, plt)
