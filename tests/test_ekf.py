"""gfimu.DifferentialAlgebraicEkf against an independent numpy implementation, and its accuracy, consistency and
robustness on data generated from the measurement model written out here."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

import gfimu
from gfimu.ekf import FLAG_DROPPED, FLAG_HELD, FLAG_INPUT_HELD, FLAG_REINIT, FLAG_USED
from numpy_ekf import Equations, NumpyEkf, h_rows, quad

RBA500_SD_1K = 0.00734 / 60 * math.sqrt(1000.0)  # m/s^2 per sample at 1 kHz (Table 3's VRW)
GRAVITY_REST = np.array([0.0, 0.0, -9.80665])


# -- data from the measurement model (y = H x, H by the vector formula) ----------------------
def outputs(layout, w, wdot, f):
    """(n, N) outputs for (n, 3) rates, angular accelerations and specific force."""
    h = h_rows(layout.positions, layout.directions)
    x = np.column_stack(
        [wdot, *(w[:, a] * w[:, b] for a, b in [(1, 2), (0, 2), (0, 1), (0, 0), (1, 1), (2, 2)]), f]
    )
    return x @ h.T


def trajectory(kind, n, fs):
    """Exact (w, wdot, f) of simple motions (analytic derivatives)."""
    t = np.arange(n) / fs
    zeros = np.zeros((n, 3))
    if kind == "stationary":
        return zeros, zeros, np.tile(GRAVITY_REST, (n, 1))
    if kind == "spin":
        w = 10.0 * np.array([1.0, 2.0, 3.0]) / math.sqrt(14.0)
        return np.tile(w, (n, 1)), zeros, np.tile(GRAVITY_REST, (n, 1))
    if kind == "coning":
        # 1 Hz, 2 rad/s: angular acceleration 12.6 rad/s^2. (At 2 Hz the trapezoid's dt^3
        # truncation makes the filter ~20% overconfident at 1 kHz; consistent again at 2 kHz.)
        om, a = 2 * np.pi * 1.0, 2.0
        w = np.column_stack([a * np.cos(om * t), a * np.sin(om * t), np.full(n, 5.0)])
        wd = np.column_stack([-a * om * np.sin(om * t), a * om * np.cos(om * t), np.zeros(n)])
        return w, wd, np.tile([0.1, -0.2, -9.8], (n, 1))
    if kind == "projectile":
        roll = 2 * np.pi * 25.0
        w = np.column_stack([np.full(n, roll), 0.3 * np.sin(2 * np.pi * t), 0.3 * np.cos(2 * np.pi * t)])
        wd = np.column_stack(
            [np.zeros(n), 0.6 * np.pi * np.cos(2 * np.pi * t), -0.6 * np.pi * np.sin(2 * np.pi * t)]
        )
        return w, wd, np.zeros((n, 3))
    raise ValueError(kind)


def chi2_bounds(dof, z=2.5758):
    """Two-sided chi-square interval (Wilson-Hilferty), default 99%."""
    c = 2.0 / (9.0 * dof)
    return tuple(dof * (1 - c + s * z * math.sqrt(c)) ** 3 for s in (-1.0, 1.0))


# -- equality with the numpy reference -----------------------------------------------------------
def _compare(name, l, w, *, gyro="", gsig=None, spoil=None, n=300, seed=0, **options):
    rng = np.random.default_rng(seed)
    lay = gfimu.presets.get(name, l=l)
    w = np.asarray(w, float)
    sigma = np.full(lay.n, 4e-3)
    sigma[0] *= 1.5
    wt = np.tile(w, (n, 1))
    y = outputs(lay, wt, np.zeros((n, 3)), np.tile([0.1, 0.2, -9.8], (n, 1))) + sigma * rng.standard_normal(
        (n, lay.n)
    )
    if spoil is not None:
        spoil(y)
    g = None
    if gyro:
        cols = ["xyz".index(c) for c in gyro]
        g = wt[:, cols] + (0.0 if gsig is None else gsig * rng.standard_normal((n, len(gyro))))
    kw = dict(gyro_axes=gyro, gyro_sd=None if gsig is None else np.full(len(gyro), gsig), **options)
    w0 = w + 0.05
    ref = NumpyEkf(lay.positions, lay.directions, 1000.0, sigma, w0, np.eye(3) * 1e-2, **kw)
    r_omega, r_cov, r_nis, r_dof = ref.run(y, g)
    out = gfimu.DifferentialAlgebraicEkf(lay, 1000.0, sigma, w0, p0=1e-2, reinit_after=0, **kw).run(y, g)
    return out, (r_omega, r_cov, r_nis, r_dof)


def _drop(y):
    y[50:60, 4] = np.nan
    y[100, :] = np.nan
    y[120:125, 3] = np.inf
    y[200, 0] = np.nan
    y[201, 1] = -np.inf


CASES = [
    ("son2026_fig6", 1.0, [3.0, -4.0, 5.0], {}),
    ("son2026_fig6", 1.0, [3.0, -4.0, 5.0], {"integration": "euler", "second_order": False}),
    ("son2026_fig6", 1.0, [3.0, -4.0, 5.0], {"integration": "euler"}),
    ("son2026_fig6", 1.0, [3.0, -4.0, 5.0], {"second_order": False}),
    ("son2026_fig6", 1.0, [0.05, -0.02, 0.03], {}),  # near rest: second-order terms dominate
    ("edwan2011", 0.05, [20.0, -3.0, 5.0], {}),
    ("tan2001", 0.5, [2.0, -3.0, 1.0], {}),
    ("padgaonkar1975", 0.5, [2.0, -3.0, 1.0], {"q_scale": 3.0}),
    ("gr_fig10", 0.1, [8.0, 0.3, -0.5], {"gyro": "yz"}),
    ("gr_fig10", 0.1, [8.0, 0.3, -0.5], {"gyro": "yz", "gsig": 0.01}),
    ("gr_fig10", 0.1, [8.0, 0.3, -0.5], {"gyro": "yz", "gsig": 0.01, "integration": "euler"}),
    ("planar2d", 0.1, [0.0, 0.0, 6.0], {"gyro": "xy"}),
    ("edwan2011", 0.05, [20.0, -3.0, 5.0], {"spoil": _drop}),
    ("son2026_fig6", 1.0, [3.0, -4.0, 5.0], {"spoil": _drop}),
    ("gr_fig10", 0.1, [8.0, 0.3, -0.5], {"gyro": "yz", "gsig": 0.01, "spoil": _drop}),
]


@pytest.mark.parametrize(("name", "l", "w", "options"), CASES)
def test_matches_the_numpy_reference(name, l, w, options):
    out, (r_omega, r_cov, r_nis, r_dof) = _compare(name, l, w, **options)
    # The core drops the second-order covariance when it is below 1e-9 of the measurement
    # noise (SECOND_ORDER_NEGLIGIBLE): relative differences of that order are expected.
    np.testing.assert_allclose(out.omega, r_omega, rtol=0, atol=1e-9)
    scale = np.abs(r_cov).max(axis=(1, 2))[:, None, None]
    np.testing.assert_allclose(out.covariance / scale, r_cov / scale, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(out.dof, r_dof)
    np.testing.assert_array_equal(np.isnan(out.nis), np.isnan(r_nis))
    ok = ~np.isnan(r_nis)
    np.testing.assert_allclose(out.nis[ok], r_nis[ok], rtol=1e-7, atol=1e-7)
    np.testing.assert_array_equal(out.valid, ~np.isnan(r_nis))


def test_dropped_channels_equal_a_filter_without_them():
    """A channel missing throughout is the same as the layout without that sensor."""
    lay = gfimu.presets.get("edwan2011", l=0.05)
    rng = np.random.default_rng(3)
    n, w = 200, np.array([20.0, -3.0, 5.0])
    y = outputs(lay, np.tile(w, (n, 1)), np.zeros((n, 3)), np.tile(GRAVITY_REST, (n, 1)))
    y += 4e-3 * rng.standard_normal(y.shape)
    keep = [k for k in range(lay.n) if k != 7]
    y_missing = y.copy()
    y_missing[:, 7] = np.nan
    full = gfimu.DifferentialAlgebraicEkf(lay, 1000.0, 4e-3, w + 0.1, p0=1e-2).run(y_missing)
    part = gfimu.DifferentialAlgebraicEkf(lay.select(keep), 1000.0, 4e-3, w + 0.1, p0=1e-2).run(y[:, keep])
    np.testing.assert_allclose(full.omega, part.omega, rtol=0, atol=1e-9)
    np.testing.assert_allclose(full.nis, part.nis, rtol=1e-7, atol=1e-7)
    assert (full.flags & FLAG_DROPPED).all() and full.valid.all()
    assert (full.dof == lay.n - 1 - 6).all()


def _random_spin(seed: int, extra: int, n: int = 60):
    """Three channels at the origin along the axes and ``extra`` random ones within 0.1 m, a
    constant random rate, noise of 3e-3 and 3 % of the samples missing; the filter's start
    ``w0`` 0.3 rad/s off per axis; the layout, its positions and directions as drawn."""
    rng = np.random.default_rng(seed)
    pos = np.vstack([np.zeros((3, 3)), 0.1 * rng.uniform(-1, 1, (extra, 3))])
    dirs = np.vstack([np.eye(3), rng.uniform(-1, 1, (extra, 3)) + np.array([0.0, 0.0, 0.5])])
    lay = gfimu.Layout(pos, dirs)
    w = rng.uniform(-15, 15, 3)
    wt = np.tile(w, (n, 1))
    y = outputs(lay, wt, np.zeros((n, 3)), np.tile(GRAVITY_REST, (n, 1))) + 3e-3 * rng.standard_normal(
        (n, lay.n)
    )
    y[rng.random((n, lay.n)) < 0.03] = np.nan
    return lay, pos, dirs, wt, y, w + rng.normal(0, 0.3, 3)


@given(
    seed=st.integers(0, 2**32 - 1),
    extra=st.integers(6, 9),
    gyro=st.sampled_from(["", "z", "xy"]),
    integration=st.sampled_from(["trapezoid", "euler"]),
)
# A layout where nalgebra's SVD of A, then behind the process model, was 1e-5 off.
@example(seed=982, extra=9, gyro="", integration="trapezoid")
# Euler: white noise past the NIS gate where the prediction from the sample's own input fits
# (the last sample's input screened out, flagged GATED).
@example(seed=1032511, extra=6, gyro="", integration="euler")
def test_random_layouts_match_the_reference(seed, extra, gyro, integration):
    lay, pos, dirs, wt, y, w0 = _random_spin(seed, extra)
    try:
        gfimu.DifferentialAlgebraicEkf(
            lay, 500.0, 3e-3, [0.0, 0.0, 0.0], p0=0.5, gyro_axes=gyro, integration=integration
        )
    except gfimu.GfimuError:
        return  # a layout the filter cannot use (also refused by the reference's own checks below)
    n = len(y)
    cols = ["xyz".index(c) for c in gyro]
    g = wt[:, cols] if gyro else None
    ekf = gfimu.DifferentialAlgebraicEkf(
        lay, 500.0, 3e-3, w0, p0=0.5, gyro_axes=gyro, integration=integration, reinit_after=0
    )
    out = ekf.run(y, g)
    ref = NumpyEkf(
        pos, dirs, 500.0, np.full(lay.n, 3e-3), w0, 0.5 * np.eye(3), gyro_axes=gyro, integration=integration
    )
    r_omega, _, r_nis, _ = ref.run(y, g)
    scale = 1.0 + np.abs(r_omega).max()
    # The reference has no fault screening: the two agree exactly up to the first sample the
    # filter's NIS gate screens (white noise alone crosses the gate now and then), and after
    # it differ only by the reweighting of that sample.
    gated = np.flatnonzero(out.flags & gfimu.ekf.FLAG_GATED)
    first = gated[0] if gated.size else n
    np.testing.assert_allclose(out.omega[:first] / scale, r_omega[:first] / scale, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.omega[first:] / scale, r_omega[first:] / scale, rtol=0, atol=1e-4)
    np.testing.assert_array_equal(out.valid, ~np.isnan(r_nis))
    # Covariance: symmetric positive semi-definite at every step.
    c = out.covariance
    np.testing.assert_allclose(c, np.swapaxes(c, 1, 2), rtol=0, atol=1e-15 * np.abs(c).max())
    assert np.linalg.eigvalsh(c).min() >= -1e-12 * np.abs(c).max()


# -- the paper's equations ---------------------------------------------------------------------
def test_fig6_model_and_the_papers_eqs_34_to_39():
    """For Fig. 6 the filter's differential equations (``S`` = wdot rows of ``pinv(A)``) and the
    paper's Eqs. 34-36 both give the exact angular acceleration, but ``S`` is the
    minimum-variance one (it also uses the centripetal sensors, whose quadratic terms are known
    in the process model, to estimate f) and its noise is independent of the algebraic
    equations' (``S N = 0``); Eqs. 34-36 have more noise, correlated with Eqs. 37-39. The
    algebraic equations span exactly Eqs. 37-39."""
    l = 0.5
    lay = gfimu.presets.get("son2026_fig6", l=l)
    h = h_rows(lay.positions, lay.directions)
    eq = Equations(h)
    # Sensor order O1, O2, O3, +x:-x, +x:y (y2), +y:-y, +y:z (y4), +z:x (y6), +z:-z.
    s_paper = np.zeros((3, 9))
    s_paper[0, [6, 2]] = [1 / l, -1 / l]  # Eq. 34: wdot_x = (y4 - yO3)/l - wy wz
    s_paper[1, [7, 0]] = [1 / l, -1 / l]  # Eq. 35: wdot_y = (y6 - yO1)/l - wz wx
    s_paper[2, [4, 1]] = [1 / l, -1 / l]  # Eq. 36: wdot_z = (y2 - yO2)/l - wx wy
    rng = np.random.default_rng(0)
    for _ in range(5):
        w, wd, f = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        y = outputs(lay, w[None], wd[None], f[None])[0]
        np.testing.assert_allclose(eq.s @ (y - eq.c @ quad(w)), wd, atol=1e-12)
        cross = np.array([w[1] * w[2], w[2] * w[0], w[0] * w[1]])
        np.testing.assert_allclose(s_paper @ y - cross, wd, atol=1e-12)
    excess = s_paper @ s_paper.T - eq.s @ eq.s.T
    assert np.linalg.eigvalsh(excess).min() > 0.1 / l**2  # strictly more noise
    np.testing.assert_allclose(eq.s @ eq.null, 0, atol=1e-12)
    assert np.abs(s_paper @ eq.null).max() > 0.1
    # Algebraic equations (Eqs. 37-39) as rows over the outputs: 2 l w_i^2 = paper_i . y, with
    # the preset's centripetal sensors pointing inwards (sign flipped w.r.t. the paper's y1,
    # y3, y5 along +x, +y, +z).
    paper = np.array(
        [
            [-1, 1, 1, 1, 0, -1, 0, 0, -1],
            [1, -1, 1, -1, 0, 1, 0, 0, -1],
            [1, 1, -1, -1, 0, -1, 0, 0, 1],
        ],
        float,
    )
    paper[:, [3, 5, 8]] *= -1
    np.testing.assert_allclose(paper @ h[:, 6:9], 2 * l * np.eye(3), atol=1e-12)
    np.testing.assert_allclose(paper @ h[:, [0, 1, 2, 3, 4, 5, 9, 10, 11]], 0, atol=1e-12)
    np.testing.assert_allclose(eq.null @ eq.null.T @ paper.T, paper.T, atol=1e-12)
    assert eq.null.shape[1] == 3
    np.testing.assert_allclose(eq.d[:, :3], 0, atol=1e-12)  # squares only (Eqs. 37-39)


# -- accuracy ------------------------------------------------------------------------------------
def test_fig6_settles_to_about_1e4_rad_s():
    """The README's case: Fig. 6, l = 1 m, RBA-500 at 1 kHz, 10 rad/s spin, 0.5 rad/s initial error."""
    lay = gfimu.presets.get("son2026_fig6", l=1.0)
    fs, n = 1000.0, 5000
    rng = np.random.default_rng(11)
    for axis in (np.ones(3) / math.sqrt(3), np.array([1.0, 2.0, 3.0]) / math.sqrt(14)):
        w = 10.0 * axis
        y = outputs(lay, np.tile(w, (n, 1)), np.zeros((n, 3)), np.tile(GRAVITY_REST, (n, 1)))
        y += RBA500_SD_1K * rng.standard_normal(y.shape)
        e0 = 0.5 * np.array([1.0, -1.0, 1.0]) / math.sqrt(3)
        out = gfimu.DifferentialAlgebraicEkf(lay, fs, RBA500_SD_1K, w + e0, p0=0.25).run(y)
        err = out.omega - w
        rms = np.sqrt(np.mean(err[2000:] ** 2, axis=0))
        assert (rms < 1.5e-4).all() and (rms > 1e-5).all(), rms
        assert np.abs(err[0]).max() < 0.5 and np.abs(err[200:]).max() < 1e-3
        assert out.valid.all()


@pytest.mark.xfail(
    strict=True,
    reason="the branch monitor's evidence for -w grows by about 1 per sample on white noise: the "
    "differential equations amplify the estimate's error on the true branch and damp it on the "
    "mirror (their Jacobian changes sign with w), so the mirror predicts the next sample better "
    "(the measurement likelihood ratio of the two predictions favours it too)",
)
def test_a_constant_spin_keeps_its_sign():
    """A clean constant spin (|w| 23 rad/s) on a random 9-channel layout: -w fits the dynamics of
    a constant spin as well as w, so nothing may flip the estimate to it (the filter does at
    sample 24, flagged REINIT, its start long converged)."""
    lay, _, _, wt, y, w0 = _random_spin(229, 6)
    out = gfimu.DifferentialAlgebraicEkf(lay, 500.0, 3e-3, w0, p0=0.5, reinit_after=0).run(y)
    assert (np.sum(out.omega * wt, axis=1) > 0).all()


@pytest.mark.xfail(
    strict=True,
    reason="screening at the prediction rejects, then isolates, two healthy channels while the "
    "start converges, and the filter on the seven left diverges with its consistency checks passing",
)
def test_no_absurd_rate_is_valid_on_a_clean_random_layout():
    """A clean constant spin (|w| 8.9 rad/s) on a random 9-channel layout, the start 0.7 rad/s
    off: the reference filter (no screening) converges; no sample may be flagged valid at more
    than 10x the true rate (the filter isolates channels 3 and 1 by sample 36, and sample 38 is
    valid at 690 rad/s)."""
    lay, _, _, wt, y, w0 = _random_spin(3235, 6)
    out = gfimu.DifferentialAlgebraicEkf(lay, 500.0, 3e-3, w0, p0=0.5, reinit_after=0).run(y)
    speed = np.linalg.norm(out.omega, axis=1)
    assert not (out.valid & (speed > 10 * np.linalg.norm(wt[0]))).any()
    assert not (out.flags & gfimu.ekf.FLAG_ISOLATED).any()


def test_fig6_spinning_about_one_axis_is_not_observable_across():
    """About z alone the algebraic equations (squares only) give no first-order information on
    x and y, and the cross-coupled differential equations are unstable there: the KF index says
    so (inf), and the filter indeed cannot hold x and y."""
    lay = gfimu.presets.get("son2026_fig6", l=1.0)
    ix = gfimu.kf_index(lay, [0.0, 0.0, 10.0], 1000.0, RBA500_SD_1K)
    assert math.isinf(ix.std[0]) and math.isinf(ix.std[1]) and ix.std[2] < 1e-4
    assert not ix.converged


def test_projectile_at_25_rev_s_stays_locked():
    """Edwan et al.'s 12 accelerometers at l = 5 cm, 25 rev/s roll with slow coning."""
    lay = gfimu.presets.get("edwan2011", l=0.05)
    fs, n = 1000.0, 2000
    w, wd, f = trajectory("projectile", n, fs)
    rng = np.random.default_rng(5)
    y = outputs(lay, w, wd, f) + RBA500_SD_1K * rng.standard_normal((n, lay.n))
    out = gfimu.DifferentialAlgebraicEkf(lay, fs, RBA500_SD_1K, w[0] + [3.0, 0.5, -0.5], p0=10.0).run(y)
    err = out.omega - w
    assert np.abs(err[200:]).max() < 2e-3, np.abs(err[200:]).max(axis=0)
    assert (np.sqrt(np.mean(err[200:] ** 2, axis=0)) < 5e-4).all()
    lo, hi = chi2_bounds(lay.n - 6)
    assert lo < out.nis[200:].mean() < hi  # consistent innovations (a 1800-sample mean)
    assert not out.reinitialized.any()


def test_stable_where_differential_only_integration_diverges():
    """Integrating the differential equations alone (Euler, written out here) random-walks and
    the quadratic feedback amplifies it; the EKF stays on the rate."""
    lay = gfimu.presets.get("son2026_fig6", l=1.0)
    fs, n = 1000.0, 5000
    w = 10.0 * np.array([1.0, 2.0, 3.0]) / math.sqrt(14)
    rng = np.random.default_rng(2)
    y = outputs(lay, np.tile(w, (n, 1)), np.zeros((n, 3)), np.tile(GRAVITY_REST, (n, 1)))
    y += RBA500_SD_1K * rng.standard_normal(y.shape)
    eq = Equations(h_rows(lay.positions, lay.directions))
    diff = np.empty((n, 3))
    wk = w.copy()
    for k in range(n):
        diff[k] = wk
        wk = wk + (eq.s @ y[k] - eq.s @ eq.c @ quad(wk)) / fs
    ekf = gfimu.DifferentialAlgebraicEkf(lay, fs, RBA500_SD_1K, w).run(y)
    diff_err = np.abs(diff - w).max(axis=1)
    ekf_err = np.abs(ekf.omega - w).max(axis=1)
    assert diff_err[-500:].mean() > 20 * ekf_err[-500:].mean()
    assert diff_err[-1] > diff_err[500]  # it grows
    assert ekf_err[-500:].max() < 5e-4


# -- consistency -------------------------------------------------------------------------------
def _monte_carlo(kind, runs, n, *, layout="son2026_fig6", l=1.0, p0=0.01, seed=7, **options):
    lay = gfimu.presets.get(layout, l=l)
    fs = 1000.0
    w, wd, f = trajectory(kind, n, fs)
    clean = outputs(lay, w, wd, f)
    rng = np.random.default_rng(seed)
    nees = np.zeros((runs, n))
    nis = np.zeros((runs, n))
    for r in range(runs):
        y = clean + RBA500_SD_1K * rng.standard_normal(clean.shape)
        w0 = w[0] + rng.normal(0.0, math.sqrt(p0), 3)
        out = gfimu.DifferentialAlgebraicEkf(lay, fs, RBA500_SD_1K, w0, p0=p0, **options).run(y)
        e = out.omega - w
        nees[r] = np.einsum("ki,kij,kj->k", e, np.linalg.inv(out.covariance), e)
        nis[r] = out.nis
    return nees.mean(axis=0), nis.mean(axis=0), lay.n - 6


@pytest.mark.parametrize("kind", ["spin", "coning"])
def test_nees_and_nis_within_chi_square_bounds(kind):
    runs = 40
    nees, nis, dof = _monte_carlo(kind, runs, 1500)
    lo, hi = (b / runs for b in chi2_bounds(3 * runs))
    inside = (nees[50:] > lo) & (nees[50:] < hi)
    assert inside.mean() > 0.95, (inside.mean(), nees[50:].mean())
    lo, hi = (b / runs for b in chi2_bounds(dof * runs))
    inside = (nis[50:] > lo) & (nis[50:] < hi)
    assert inside.mean() > 0.95, (inside.mean(), nis[50:].mean())


def test_euler_integration_lags_on_coning():
    """Why the trapezoid is the default: the first-order Euler step of the paper's Eq. 40 lags on
    time-varying rates and the filter is grossly overconfident there."""
    nees, _, _ = _monte_carlo("coning", 5, 1500, integration="euler")
    assert nees[50:].mean() > 100


def test_at_rest_the_filter_is_not_overconfident():
    """w = 0: a quadratic measurement carries no first-order information, the true posterior is
    not Gaussian, and no Gaussian filter is exactly consistent. The second-order update never
    claims more than it knows (NEES below the upper bound, conservative); the first-order EKF
    of the paper's Eqs. 40-45 is overconfident by an order of magnitude or more."""
    runs = 40
    nees, nis, dof = _monte_carlo("stationary", runs, 1500)
    _, hi = (b / runs for b in chi2_bounds(3 * runs))
    assert (nees < hi).mean() > 0.97, nees.max()
    _, hi_n = (b / runs for b in chi2_bounds(dof * runs))
    assert (nis[50:] < hi_n).mean() > 0.97
    first, _, _ = _monte_carlo("stationary", 10, 1500, second_order=False)
    assert first[500:].mean() > 10 * hi, first[500:].mean()


# -- KF index ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("layout", "l", "w"),
    [("son2026_fig6", 1.0, [3.0, -4.0, 5.0]), ("edwan2011", 0.05, [20.0, -3.0, 5.0])],
)
def test_kf_index_matches_monte_carlo(layout, l, w):
    lay = gfimu.presets.get(layout, l=l)
    fs, n, runs = 1000.0, 4000, 16
    w = np.asarray(w)
    ix = gfimu.kf_index(lay, w, fs, RBA500_SD_1K)
    assert ix.converged
    clean = outputs(lay, np.tile(w, (n, 1)), np.zeros((n, 3)), np.tile(GRAVITY_REST, (n, 1)))
    rng = np.random.default_rng(1)
    errs = []
    for _ in range(runs):
        y = clean + RBA500_SD_1K * rng.standard_normal(clean.shape)
        out = gfimu.DifferentialAlgebraicEkf(
            lay, fs, RBA500_SD_1K, w + rng.normal(0, 0.05, 3), p0=0.0025
        ).run(y)
        errs.append(out.omega[1000:] - w)
        # The filter's own covariance settles to the index.
        np.testing.assert_allclose(np.sqrt(np.diag(out.covariance[-1])), ix.std, rtol=1e-3)
    rms = np.sqrt(np.mean(np.concatenate(errs) ** 2, axis=0))
    np.testing.assert_allclose(rms, ix.std, rtol=0.15)


def test_kf_index_without_a_steady_state_is_infinite():
    lay = gfimu.presets.get("son2026_fig6", l=1.0)
    ix = gfimu.kf_index(lay, [0.0, 0.0, 0.0], 1000.0, RBA500_SD_1K, max_iterations=20_000)
    assert np.isinf(ix.std).all() and not ix.converged
    assert ix.as_dict()["std"] == ["inf"] * 3


def test_kf_index_improves_with_rate_and_lever_arm():
    lay1 = gfimu.presets.get("son2026_fig6", l=1.0)
    a = gfimu.kf_index(lay1, [3.0, -4.0, 5.0], 1000.0, RBA500_SD_1K).value
    b = gfimu.kf_index(lay1, [6.0, -8.0, 10.0], 1000.0, RBA500_SD_1K).value
    c = gfimu.kf_index(gfimu.presets.get("son2026_fig6", l=0.1), [3.0, -4.0, 5.0], 1000.0, RBA500_SD_1K).value
    assert b < a < c


# -- GR-IMU, planar ------------------------------------------------------------------------------
def test_gr_imu_estimates_the_axis_without_gyro():
    """Fig. 10a-b (Eqs. 67-70): gyros on y and z, the x rate from two accelerometers."""
    lay = gfimu.presets.get("gr_fig10", l=0.1)
    fs, n = 1000.0, 3000
    t = np.arange(n) / fs
    w = np.column_stack([8.0 + np.sin(t), 0.3 * np.cos(2 * t), -0.5 + 0.1 * t])
    wd = np.column_stack([np.cos(t), -0.6 * np.sin(2 * t), np.full(n, 0.1)])
    rng = np.random.default_rng(4)
    y = outputs(lay, w, wd, np.tile(GRAVITY_REST, (n, 1))) + 2e-3 * rng.standard_normal((n, lay.n))
    gyro3 = w + 1e-3 * rng.standard_normal((n, 3))
    gyro3[:, 0] = np.nan  # as gfimu.Simulation gives it: NaN on the axes without gyro
    ekf = gfimu.DifferentialAlgebraicEkf(lay, fs, 2e-3, [7.5, 0.0, 0.0], gyro_axes="yz", gyro_sd=1e-3)
    out = ekf.run(y, gyro3)
    err = out.omega[500:, 0] - w[500:, 0]
    assert np.sqrt(np.mean(err**2)) < 3 * np.sqrt(np.mean(out.covariance[500:, 0, 0]))
    assert np.abs(err).max() < 0.05
    np.testing.assert_allclose(out.omega[:, 1:], gyro3[:, 1:], atol=5e-3)
    same = gfimu.DifferentialAlgebraicEkf(lay, fs, 2e-3, [7.5, 0.0, 0.0], gyro_axes="yz", gyro_sd=1e-3).run(
        y, gyro3[:, 1:]
    )
    np.testing.assert_array_equal(same.omega, out.omega)
    stream = gfimu.DifferentialAlgebraicEkf(lay, fs, 2e-3, [7.5, 0.0, 0.0], gyro_axes="yz", gyro_sd=1e-3)
    for k in range(5):
        np.testing.assert_array_equal(stream.step(y[k], gyro3[k]).omega, out.omega[k])


def test_planar_case_of_section_3_1():
    """Fig. 3: rotation about z only; Eq. (11) is the process, Eq. (13) the measurement."""
    lay = gfimu.presets.get("planar2d", l=0.2)
    fs, n = 500.0, 2000
    t = np.arange(n) / fs
    w = np.column_stack([np.zeros(n), np.zeros(n), 4.0 + np.sin(t)])
    wd = np.column_stack([np.zeros(n), np.zeros(n), np.cos(t)])
    f = np.column_stack([0.3 * np.sin(t), 0.1 * np.ones(n), np.zeros(n)])
    rng = np.random.default_rng(8)
    y = outputs(lay, w, wd, f) + 2e-3 * rng.standard_normal((n, lay.n))
    out = gfimu.DifferentialAlgebraicEkf(lay, fs, 2e-3, [0.0, 0.0, 3.0], gyro_axes="xy").run(y, 0.0)
    assert np.abs(out.omega[200:, 2] - w[200:, 2]).max() < 5e-3
    assert (out.omega[:, :2] == 0).all() and (out.dof == 1).all()
    stream = gfimu.DifferentialAlgebraicEkf(lay, fs, 2e-3, [0.0, 0.0, 3.0], gyro_axes="xy")
    np.testing.assert_array_equal(stream.step(y[0], 0.0).omega, out.omega[0])


# -- robustness ----------------------------------------------------------------------------------
def _fig6_data(n=400, seed=0):
    lay = gfimu.presets.get("son2026_fig6", l=1.0)
    w = np.array([3.0, -4.0, 5.0])
    rng = np.random.default_rng(seed)
    y = outputs(lay, np.tile(w, (n, 1)), np.zeros((n, 3)), np.tile(GRAVITY_REST, (n, 1)))
    return lay, w, y + 1e-3 * rng.standard_normal(y.shape)


def test_bad_samples_are_skipped_and_flagged():
    lay, w, y = _fig6_data()
    y[100] = np.nan  # nothing usable
    y[150:160, 4] = np.inf  # a tangential channel: no differential equation for z, the
    # algebraic equations of the rest still update
    y[200, 3] = np.nan  # a centripetal channel: one algebraic equation fewer
    y[250, 5] = 1e6  # past the range
    ekf = gfimu.DifferentialAlgebraicEkf(lay, 1000.0, 1e-3, w + 0.1, p0=0.1, accel_range=200.0)
    out = ekf.run(y)
    assert not out.valid[100] and out.flags[100] & FLAG_HELD and math.isnan(out.nis[100])
    assert out.valid[150:160].all() and (out.flags[150:160] & FLAG_INPUT_HELD).all()
    assert out.dof[150:160].tolist() == [3] * 10
    assert out.valid[200] and out.dof[200] == 2 and out.flags[200] & FLAG_DROPPED
    assert out.valid[250] and out.dof[250] == 2
    assert out.dof[300] == 3 and out.flags[300] == FLAG_USED
    # The held samples inflate the covariance; the estimate stays on the rate.
    assert out.covariance[100, 0, 0] > out.covariance[99, 0, 0]
    assert np.abs(out.omega - w)[300:].max() < 1e-3


def test_all_nan_data_neither_crashes_nor_moves():
    lay, w, y = _fig6_data(50)
    out = gfimu.DifferentialAlgebraicEkf(lay, 1000.0, 1e-3, w).run(np.full_like(y, np.nan))
    assert not out.valid.any() and np.isnan(out.nis).all()
    np.testing.assert_array_equal(out.omega, np.tile(w, (50, 1)))
    assert np.isfinite(out.covariance).all()


@given(
    data=st.lists(
        st.sampled_from([0.0, 1.0, -3.0, 1e300, -1e308, np.nan, np.inf, 1e-300]),
        min_size=9 * 8,
        max_size=9 * 8,
    )
)
def test_garbage_never_crashes(data):
    lay = gfimu.presets.get("son2026_fig6", l=1.0)
    y = np.array(data).reshape(8, 9)
    out = gfimu.DifferentialAlgebraicEkf(lay, 100.0, 1e-3, [1.0, 2.0, 3.0]).run(y)
    assert np.isfinite(out.omega).all() and np.isfinite(out.covariance).all()


def test_divergence_is_detected_and_the_rate_reinitialised():
    lay = gfimu.presets.get("edwan2011", l=0.05)
    n, w = 400, np.array([20.0, -3.0, 5.0])
    rng = np.random.default_rng(9)
    y = outputs(lay, np.tile(w, (n, 1)), np.zeros((n, 3)), np.tile(GRAVITY_REST, (n, 1)))
    y += RBA500_SD_1K * rng.standard_normal(y.shape)
    out = gfimu.DifferentialAlgebraicEkf(lay, 1000.0, RBA500_SD_1K, [35.0, 4.0, -1.0], p0=1e-8).run(y)
    k = int(np.flatnonzero(out.reinitialized)[0])
    assert 20 <= k < 100
    assert np.abs(out.omega[k + 50 :] - w).max() < 2e-3
    off = gfimu.DifferentialAlgebraicEkf(
        lay, 1000.0, RBA500_SD_1K, [35.0, 4.0, -1.0], p0=1e-8, reinit_after=0
    ).run(y)
    assert not (off.flags & FLAG_REINIT).any()
    assert np.abs(off.omega[k + 50] - w).max() > 1e-2


def test_sensor_bias_is_not_taken_for_divergence():
    """A 1 mg bias (RBA-500, 2.5 sigma at 1 kHz) keeps the NIS in its gate: no
    re-initialisation. A bias ten times the noise does push the NIS out; the algebraic solution
    then fits the biased data better, but re-initialising does not help, so the filter backs off
    (each ineffective re-initialisation doubles the count needed for the next)."""
    lay = gfimu.presets.get("son2026_fig6", l=1.0)
    n, w = 4000, np.array([3.0, -4.0, 5.0])
    rng = np.random.default_rng(1)
    clean = outputs(lay, np.tile(w, (n, 1)), np.zeros((n, 3)), np.tile(GRAVITY_REST, (n, 1)))
    bias = 0.00980665 * rng.choice([-1.0, 1.0], lay.n)
    y = clean + bias + RBA500_SD_1K * rng.standard_normal(clean.shape)
    out = gfimu.DifferentialAlgebraicEkf(lay, 1000.0, RBA500_SD_1K, w).run(y)
    assert not out.reinitialized.any()
    sigma = bias.__abs__().max() / 10
    y = clean + bias + sigma * rng.standard_normal(clean.shape)
    out = gfimu.DifferentialAlgebraicEkf(lay, 1000.0, sigma, w).run(y)
    count = int(out.reinitialized.sum())
    assert count <= math.log2(n / 20) + 1, count
    assert np.abs(out.omega[-1000:] - w).max() < 0.05


# -- API -------------------------------------------------------------------------------------------
def test_step_run_state_and_reset():
    lay, w, y = _fig6_data(100)
    a = gfimu.DifferentialAlgebraicEkf(lay, 1000.0, 1e-3, w + 0.2)
    whole = a.run(y)
    b = gfimu.DifferentialAlgebraicEkf(lay, 1000.0, 1e-3, w + 0.2)
    first, second = b.run(y[:40]), b.run(y[40:])
    np.testing.assert_array_equal(np.vstack([first.omega, second.omega]), whole.omega)
    c = gfimu.DifferentialAlgebraicEkf(lay, 1000.0, 1e-3, w + 0.2)
    steps = [c.step(row) for row in y]
    np.testing.assert_array_equal(np.array([s.omega for s in steps]), whole.omega)
    assert all(s.valid for s in steps) and steps[-1].dof == 3
    np.testing.assert_array_equal(c.omega, whole.omega[-1])
    np.testing.assert_array_equal(c.covariance, whole.covariance[-1])
    c.reset()
    np.testing.assert_array_equal(c.run(y).omega, whole.omega)
    c.set_state(w, 1e-6)
    np.testing.assert_array_equal(c.omega, w)
    assert c.covariance[0, 0] == 1e-6
    assert repr(c) == "DifferentialAlgebraicEkf(N=9, fs=1000 Hz, dof=3)"
    assert not whole.omega.flags.writeable
    y_copy = y.copy()
    gfimu.DifferentialAlgebraicEkf(lay, 1000.0, 1e-3, w).run(y)
    np.testing.assert_array_equal(y, y_copy)  # inputs are not modified


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"fs": 0.0}, "fs must be positive"),
        ({"fs": float("nan")}, "fs must be positive"),
        ({"accel_sd": -1.0}, "accel_sd must be positive"),
        ({"accel_sd": [1e-3] * 4}, "one value per sensor"),
        ({"accel_sd": float("inf")}, "accel_sd must be positive and finite"),
        ({"accel_sd": 1e-300}, "accel_sd must be between 1e-100 and 1e100"),
        ({"accel_sd": 1e300}, "accel_sd must be between 1e-100 and 1e100"),
        ({"p0": 0.0}, "p0 must be positive"),
        ({"p0": float("nan")}, "p0 must be positive"),
        ({"p0": [[1, 2, 0], [2, 1, 0], [0, 0, 1]]}, "p0"),
        ({"omega0": [1.0, float("nan"), 0.0]}, "omega0 must be finite"),
        ({"omega0": [1.0, 2.0]}, "omega0 must be 3 numbers"),
        ({"gyro_axes": "xx"}, "repeated"),
        ({"gyro_axes": "xyz"}, "all three axes have gyroscopes"),
        ({"gyro_sd": 1e-3}, "gyro_sd is given but gyro_axes is empty"),
        ({"q_scale": 0.0}, "q_scale must be positive"),
        ({"integration": "rk4"}, "integration must be one of"),
        ({"hold_q_factor": 0.5}, "hold_q_factor"),
        ({"hold_q_factor": "a lot"}, "hold_q_factor must be a positive number"),
        ({"nis_gate_z": None}, "nis_gate_z must be a positive number"),
        ({"reinit_after": -1}, "reinit_after"),
        ({"accel_range": 0.0}, "accel_range must be positive"),
    ],
)
def test_bad_arguments_raise_gfimu_error(kwargs, match):
    lay = gfimu.presets.get("son2026_fig6", l=1.0)
    args = {"fs": 100.0, "accel_sd": 1e-3, "omega0": [0.0, 0.0, 1.0], **kwargs}
    with pytest.raises(gfimu.GfimuError, match=match):
        gfimu.DifferentialAlgebraicEkf(lay, **args)


def test_layouts_the_filter_cannot_use_are_refused_with_the_reason():
    with pytest.raises(gfimu.GfimuError, match=r"no algebraic equations.*centripetal"):
        gfimu.DifferentialAlgebraicEkf(gfimu.presets.get("tangential3"), 100.0, 1e-3, [0, 0, 1])
    with pytest.raises(gfimu.GfimuError, match="no differential equation for w_x"):
        gfimu.DifferentialAlgebraicEkf(gfimu.presets.get("gr_fig10b"), 100.0, 1e-3, [0, 0, 1], gyro_axes="yz")
    with pytest.raises(gfimu.GfimuError, match="no algebraic equations"):
        gfimu.DifferentialAlgebraicEkf(gfimu.presets.get("gr_fig10a"), 100.0, 1e-3, [0, 0, 1], gyro_axes="yz")
    # Tangential pairs: every quadratic term comes with an angular acceleration (numerically
    # N^T C is rounding noise, which must not count as equations).
    with pytest.raises(gfimu.GfimuError, match="no algebraic equations"):
        gfimu.DifferentialAlgebraicEkf(gfimu.presets.get("vaknin2016"), 100.0, 1e-3, [0, 0, 1])
    with pytest.raises(gfimu.GfimuError, match=r"layout must be a gfimu\.Layout"):
        gfimu.DifferentialAlgebraicEkf("son2026_fig6", 100.0, 1e-3, [0, 0, 1])


def test_bad_data_raise_gfimu_error():
    lay, w, y = _fig6_data(10)
    ekf = gfimu.DifferentialAlgebraicEkf(lay, 1000.0, 1e-3, w)
    with pytest.raises(gfimu.GfimuError, match=r"one column per accelerometer.*\(n, 9\)"):
        ekf.run(y[:, :8])
    with pytest.raises(gfimu.GfimuError, match="must be 2-dimensional"):
        ekf.run(y[0])
    with pytest.raises(gfimu.GfimuError, match="real numbers"):
        ekf.run(np.array([["a"] * 9]))
    with pytest.raises(gfimu.GfimuError, match="no gyro axes"):
        ekf.run(y, np.zeros((10, 1)))
    with pytest.raises(gfimu.GfimuError, match="one value per accelerometer"):
        ekf.step(y[0, :5])
    empty = ekf.run(np.zeros((0, 9)))
    assert empty.omega.shape == (0, 3) and empty.covariance.shape == (0, 3, 3) and empty.n == 0
    gr = gfimu.DifferentialAlgebraicEkf(
        gfimu.presets.get("gr_fig10"), 1000.0, 1e-3, [1, 0, 0], gyro_axes="yz"
    )
    yg = np.zeros((10, 5))
    with pytest.raises(gfimu.GfimuError, match="gyro data is required"):
        gr.run(yg)
    with pytest.raises(gfimu.GfimuError, match="gyro must have shape"):
        gr.run(yg, np.zeros((9, 2)))
    with pytest.raises(gfimu.GfimuError, match="gyro data is required"):
        gr.step(yg[0])
    with pytest.raises(gfimu.GfimuError, match="max_iterations"):
        gfimu.kf_index(lay, w, 100.0, 1e-3, max_iterations=0)
    with pytest.raises(gfimu.GfimuError, match="omega must be finite"):
        gfimu.kf_index(lay, [np.nan, 0, 0], 100.0, 1e-3)


@pytest.mark.parametrize("name", gfimu.presets.names())
def test_the_filter_accepts_exactly_the_layouts_analyze_says_it_can(name):
    """gfimu.analyze (Section 2.3 in words) and gfimu.DifferentialAlgebraicEkf agree on every preset."""
    lay = gfimu.presets.get(name, l=0.1)
    gyro = lay.gyro_axes
    possible = gfimu.analyze(lay, gyro_axes=gyro).kalman_filter
    try:
        gfimu.DifferentialAlgebraicEkf(lay, 1000.0, 1e-3, [0.3, 0.2, 0.1], gyro_axes=gyro)
        built = True
    except gfimu.GfimuError:
        built = False
    assert built == possible


@given(
    name=st.sampled_from(["son2026_fig6", "edwan2011", "gr_fig10", "planar2d"]),
    fs=st.sampled_from([1e-300, 1e-3, 1e3, 1e300]),
    sigma=st.sampled_from([1e-300, 1e-100, 1e-3, 1e100, 1e300]),
    w0=st.sampled_from([0.0, -1e-300, 1e300]),
    p0=st.sampled_from([1e-300, 1.0, 1e300]),
    l=st.sampled_from([1e-9, 1.0, 1e9]),
)
def test_extreme_parameters_give_an_error_or_finite_numbers(name, fs, sigma, w0, p0, l):
    lay = gfimu.presets.get(name, l=l)
    g = lay.gyro_axes
    rng = np.random.default_rng(0)
    try:
        ekf = gfimu.DifferentialAlgebraicEkf(
            lay, fs, sigma, [w0, 1.0, 2.0], p0=p0, gyro_axes=g, gyro_sd=1e-3 if g else None
        )
    except gfimu.GfimuError:
        return
    a = ekf.run(rng.normal(size=(20, lay.n)) * 10, rng.normal(size=(20, len(g))) if g else None)
    b = ekf.run(np.full((3, lay.n), 1e308), np.full((3, len(g)), 1e308) if g else None)
    assert np.isfinite(a.omega).all() and np.isfinite(b.omega).all()
    assert np.isfinite(a.covariance).all() and np.isfinite(b.covariance).all()
    gfimu.kf_index(lay, [1.0, 1.0, 2.0], fs, sigma, gyro_axes=g, max_iterations=200)


def test_one_filter_shared_by_threads_takes_turns():
    import threading

    lay = gfimu.presets.get("son2026_fig6", l=0.1)
    ekf = gfimu.DifferentialAlgebraicEkf(lay, fs=1000.0, accel_sd=1e-3, omega0=[1.0, 2.0, 3.0])
    twin = gfimu.DifferentialAlgebraicEkf(lay, fs=1000.0, accel_sd=1e-3, omega0=[1.0, 2.0, 3.0])
    y = np.tile(lay.h_matrix() @ np.r_[0, 0, 0, 6.0, 3.0, 2.0, 1.0, 4.0, 9.0, 0, 0, -9.8], (20_000, 1))
    errors: list[BaseException] = []
    start = threading.Barrier(3)

    def work(call) -> None:
        start.wait()
        try:
            call()
        except BaseException as exc:  # whatever a call raises is the failure
            errors.append(exc)

    calls = [lambda: ekf.run(y), lambda: ekf.run(y), lambda: [ekf.step(y[0]) for _ in range(200)]]
    threads = [threading.Thread(target=work, args=(c,)) for c in calls]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    # The calls took turns: the filter saw every sample once, as one thread running them all.
    twin.run(y)
    twin.run(y)
    for _ in range(200):
        twin.step(y[0])
    np.testing.assert_allclose(ekf.omega, twin.omega, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ekf.covariance, twin.covariance, rtol=1e-9, atol=1e-15)
