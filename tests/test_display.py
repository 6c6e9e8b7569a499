"""The results print as a person would read them: numbers with units, within 100 columns, no
numpy reprs; the compact reprs do not dump arrays."""

from __future__ import annotations

import re

import numpy as np
import pytest

import gfimu
from gfimu import _display


def check(text: str, *must: str) -> None:
    assert "np.float64" not in text and "array(" not in text, text
    assert max(len(line) for line in text.splitlines()) <= 100, text
    for m in must:
        assert m in text, (m, text)


@pytest.fixture(scope="module")
def fig6() -> gfimu.Layout:
    return gfimu.presets.get("son2026_fig6", l=0.05)


@pytest.fixture(scope="module")
def sim(fig6):
    return gfimu.simulate(
        fig6,
        gfimu.trajectories.spin(10.0, (1, 2, 3)),
        1000.0,
        1.0,
        noise=gfimu.AccelNoise.rba500(include_bias=False),
        seed=1,
    )


def test_indices(fig6) -> None:
    ix = gfimu.indices(fig6)
    text = str(ix)
    check(text, "rank 9 of 12", "rad/s^2", "rad^2/s^2", "m/s^2", "per m/s^2 of noise")
    # The numbers are the indices', to 4 digits, and the non-identifiable variables are starred.
    assert f"wdot_dop  {ix.wdot_dop:.4g}" in text and f"wx2 {ix.std[6]:.4g}" in text
    assert text.count("*") == 6 + 1  # 6 variables + the legend
    gr = str(gfimu.indices(gfimu.presets.get("gr_fig10"), gyro_axes="yz"))
    check(gr, "gyros on yz", "gyro-measured")
    pad = str(gfimu.indices(gfimu.presets.get("padgaonkar1975")))
    assert re.search(r"sq2_dop\s+-\s+not sensed", pad) and "wx2 -" in pad
    check(str(gfimu.hanson_indices(fig6)), "Hanson", "rad/s^2", "m/s^2", "cond")


def test_indices_batch() -> None:
    rng = np.random.default_rng(0)
    batch = gfimu.indices_batch(rng.uniform(-1, 1, (200, 12, 3)), rng.normal(size=(200, 12, 3)))
    check(str(batch), "200 layouts", "p50", "rad/s^2", "rank counts")
    assert repr(batch) == "IndicesBatch(200 layouts, gyro_axes='')"


def test_simulation_and_ekf(fig6, sim) -> None:
    check(str(sim), "1000 samples at 1000 Hz (1 s)", "spin", "seed 1", "|omega| 10 rad/s", "m/s^2 per sample")
    ekf = gfimu.DifferentialAlgebraicEkf(
        fig6, fs=1000.0, accel_sd=sim.accel_sd, omega0=sim.omega[0] + 0.3, p0=0.25
    )
    run = ekf.run(sim.y)
    text = str(run)
    check(text, "EKF run of 1000 samples", "rad/s", "mean NIS")
    m = re.search(r"final omega \(([-0-9.e]+), ([-0-9.e]+), ([-0-9.e]+)\) rad/s", text)
    assert m and np.allclose([float(v) for v in m.groups()], run.omega[-1], rtol=1e-3)
    assert repr(run) == f"EkfResult(n=1000, updated={int(run.valid.sum())})"
    # A dropped channel shows up among the flagged samples.
    y = np.array(sim.y)
    y[10:20, 4] = np.nan
    check(str(ekf.run(y)), "samples flagged: dropped 10")


def test_kf_index_crb_ml_nav(fig6, sim) -> None:
    kf = gfimu.kf_index(fig6, [3, -4, 5], 1000.0, 0.004)
    check(str(kf), "omega = (3, -4, 5) rad/s", "1000 Hz", "steady-state std", "rad/s")
    bound = gfimu.crb(fig6, [3, -4, 5], 0.004)
    check(str(bound), "rad/s", "rad/s^2", "m/s^2", f"{bound.omega_std[0]:.3g}")
    check(repr(bound))
    many = gfimu.crb(fig6, np.tile([3.0, -4.0, 5.0], (7, 1)), 0.004)
    check(str(many), "and 2 more rates")
    ml = gfimu.estimate_ml(fig6, sim.y[:20], sim.omega[0], sim.accel_sd)
    check(str(ml), "20 samples", "rad/s")
    assert repr(ml).startswith("MLEstimate(n=20")
    nav = gfimu.nav.strapdown(sim.t, sim.omega, sim.truth[:, 9:12])
    check(str(nav), "1000 samples", "m/s", "(NED)")
    assert repr(nav) == "Navigation(n=1000)"


def test_design_results(fig6) -> None:
    best = gfimu.design.optimize(3, l=0.05, objective="crb", seed=0, budget=500)
    text = str(best)
    check(text, "crb = ", "rad/s", "x (m)", "O:x", "s2", "requirement: full_rank")
    assert f"{best.value:.4g}" in text
    sw = gfimu.design.sweep(
        "son2026_fig6", {"l": list(np.linspace(0.01, 0.1, 20))}, executor="serial", progress=False
    )
    check(str(sw), "20 grid points", "...")
    tol = gfimu.design.tolerance(fig6, 1e-4, 1e-3, n_samples=50, executor="serial", progress=False)
    check(str(tol), "50 mountings", "p95/nominal")
    rs = gfimu.design.random_sweep(3, 0.05, n_layouts=100, executor="serial", progress=False)
    check(str(rs), "100 layouts", "rank counts")
    assert repr(rs) == "IndicesBatch(100 layouts, gyro_axes='')"


def test_number_helpers() -> None:
    assert _display.num(None) == "-" and _display.num(float("inf")) == "inf" and _display.num(np.nan) == "nan"
    assert _display.num(np.float64(1.23456789)) == "1.235"
    assert _display.vec([1, -2.5, 3e-7], "rad/s") == "(1, -2.5, 3e-07) rad/s"
