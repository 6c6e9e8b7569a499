"""What the pictures show: legends, axis labels, the lever arm, name labels apart, one scale for
side-by-side layouts, the predicted error band where the errors are."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

import gfimu
from gfimu.cli import main
from gfimu.plots import plot_errors, plot_layout


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def test_layout_legend_lever_arm_and_upright_z_label() -> None:
    fig = plot_layout(gfimu.presets.get("son2026_fig6", l=0.05), names=True)
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0] == "largest lever arm 0.05 m"
    kinds = {label.split(" (")[0]: label for label in labels[1:]}
    assert set(kinds) == {"origin", "tangential", "centripetal"}
    assert kinds["centripetal"] == "centripetal (d along r: w x (w x r))"  # each kind explained
    assert ax.zaxis.label.get_rotation() == 90 and not ax.zaxis.get_rotate_label(ax.zaxis.label.get_text())


@pytest.mark.parametrize("name", ["tan2001", "son2026_fig6", "edwan2011", "gr_fig10", "planar2d"])
def test_sensor_names_do_not_overlap_each_other(name) -> None:
    fig = plot_layout(gfimu.presets.get(name), names=True)
    fig.canvas.draw()
    ax = fig.axes[0]
    renderer = fig.canvas.get_renderer()
    lay = gfimu.presets.get(name)
    boxes = [t.get_window_extent(renderer) for t in ax.texts if ":" in t.get_text()]
    assert boxes
    named = " ".join(t.get_text() for t in ax.texts)
    assert all(n in named for n in lay.names)
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b), name


def test_side_by_side_layouts_share_one_scale(tmp_path) -> None:
    import matplotlib.figure

    seen = []
    orig = matplotlib.figure.Figure.savefig

    def keep(self, *args, **kwargs):
        seen.append([ax.get_xlim() for ax in self.axes])
        return orig(self, *args, **kwargs)

    lays = [gfimu.presets.get("tan2001", l=1.0), gfimu.presets.get("son2026_fig6", l=0.5)]
    matplotlib.figure.Figure.savefig = keep
    try:
        gfimu.design.draw_layouts(lays, tmp_path / "two.png", titles=["a", "b"])
    finally:
        matplotlib.figure.Figure.savefig = orig
    (limits,) = seen
    assert limits[0] == limits[1] == pytest.approx((-1.35, 1.35))


def test_optimize_plot_titles_name_the_objective_and_unit(tmp_path, capsys, monkeypatch) -> None:
    titles = []
    import gfimu.plots as plots

    real = plots.plot_layout

    def spy(layout, **kwargs):
        titles.append(kwargs.get("title"))
        return real(layout, **kwargs)

    monkeypatch.setattr(plots, "plot_layout", spy)
    assert (
        main(
            [
                "optimize",
                "--n",
                "6",
                "--objective",
                "crb",
                "--budget",
                "300",
                "--plot",
                str(tmp_path / "o.png"),
            ]
        )
        == 0
    )
    assert len(titles) == 2
    assert titles[0].startswith("optimized\ncrb = ") and titles[0].endswith(" rad/s")
    assert titles[1].startswith("best preset: ") and "crb = " in titles[1]


def test_error_plot_labels_legends_and_band() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(500) / 100.0
    sd = np.full(12, 0.01)
    mean = np.linspace(-0.05, 0.05, 12)
    err = mean + sd * rng.normal(size=(500, 12))
    fig = plot_errors(
        t, err, predicted_std=sd, predicted_mean=mean, band_label="band", notes={"f_z": "from the gyros"}
    )
    ts_axes, hist_axes = fig.axes[0::2], fig.axes[1::2]
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in hist_axes:
        assert ax.get_ylabel().startswith("density (1/(")
    for g, ax in enumerate(ts_axes):
        legend = ax.get_legend()
        texts = [x.get_text() for x in legend.get_texts()]
        assert texts[-1] == "band" and len(texts) == 4
        # The legend sits above the axes, off the traces.
        assert legend.get_window_extent(renderer).y0 >= ax.get_window_extent(renderer).y1 - 1
        # The band is centred on the predicted mean.
        levels = sorted(line.get_ydata()[0] for line in ax.get_lines() if line.get_linestyle() == "--")
        want = sorted([m + s for m in mean[3 * g : 3 * g + 3] for s in (-0.01, 0.01)])
        assert np.allclose(levels, want)
    assert "f_z (from the gyros)" in [x.get_text() for x in ts_axes[3].get_legend().get_texts()]


def test_plot_errors_default_noise_matches_its_band(capsys, tmp_path, monkeypatch) -> None:
    # The default noise is what the band predicts: the errors' spread is the predicted std.
    import gfimu.plots as plots

    captured = {}

    def spy(t, errors, **kwargs):  # what the command would draw (drawing it is tested above)
        captured.update(errors=np.asarray(errors), **kwargs)

    monkeypatch.setattr(plots, "plot_errors", spy)
    assert main(["plot", "errors", "tan2001", "--duration", "20", "-o", str(tmp_path / "e.png")]) == 0
    err, pred = captured["errors"], captured["predicted_std"]
    assert captured["predicted_mean"] is None
    for j in range(12):
        if np.isfinite(pred[j]) and pred[j] > 0:
            assert abs(err[:, j].mean()) < 5 * pred[j] / np.sqrt(err.shape[0])
            assert err[:, j].std() == pytest.approx(pred[j], rel=0.06)


def test_plot_errors_with_the_bias_centres_the_band_on_its_effect(capsys, tmp_path, monkeypatch) -> None:
    import gfimu.plots as plots

    captured = {}

    def spy(t, errors, **kwargs):  # what the command would draw (drawing it is tested above)
        captured.update(errors=np.asarray(errors), **kwargs)

    monkeypatch.setattr(plots, "plot_errors", spy)
    argv = [
        "plot",
        "errors",
        "tan2001",
        "--duration",
        "20",
        "--noise",
        "rba500",
        "-o",
        str(tmp_path / "e.png"),
    ]
    assert main(argv) == 0
    err, pred, mean = captured["errors"], captured["predicted_std"], captured["predicted_mean"]
    n = err.shape[0]
    for j in range(12):
        if np.isfinite(pred[j]) and pred[j] > 0:
            # The mean error is the bias's effect (within 5 sd of a mean of n samples), far from 0.
            assert abs(err[:, j].mean() - mean[j]) < 5 * pred[j] / np.sqrt(n)
            assert err[:, j].std() == pytest.approx(pred[j], rel=0.06)


def test_rate_plot_draws_every_trace_visibly() -> None:
    from gfimu.plots import plot_rates

    t = np.arange(200) / 62.5
    ref = np.column_stack([np.sin(t), np.cos(t), t])
    est = {"a": ref + 0.01, "b": ref - 0.01, "c": ref}
    fig = plot_rates(t, ref, est, shade=t > 2.0)
    for ax in fig.axes:
        assert len(ax.get_lines()) == 4  # the reference and the three estimates on every axis
    ax = fig.axes[0]
    drawn = ax.get_lines()
    ref_line, a, b, c = drawn
    # Later estimates narrower and above the earlier ones, the reference a wide band beneath all.
    assert ref_line.get_zorder() < a.get_zorder() < b.get_zorder() < c.get_zorder()
    assert ref_line.get_linewidth() > a.get_linewidth() > b.get_linewidth() > c.get_linewidth()
    assert len({x.get_color() for x in (a, b, c)}) == 3
    labels = [x.get_text() for x in ax.get_legend().get_texts()]
    assert set(labels) == {"gyro reference", "gyros saturated", "a", "b", "c"}
