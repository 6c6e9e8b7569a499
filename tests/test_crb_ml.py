"""Cramér-Rao bound against closed forms and a numpy Fisher information from finite differences
of the direct formula; the ML estimator against the bound by Monte Carlo (data generated here
from y = d.(f + wdot x r + w x (w x r)) with numpy noise), and least squares on the 12 variables
shown to fall short of it."""

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import gfimu
from gfimu import presets


def direct_y(lay: gfimu.Layout, w, wd, f) -> np.ndarray:
    r, d = lay.positions, lay.directions
    a = f + np.cross(wd, r) + np.cross(w, np.cross(w, r))
    return np.einsum("kj,kj->k", d, a)


def ring(l: float, m: int) -> gfimu.Layout:
    """Origin triad + m radial (inward) and m tangential sensors on a circle of radius l (xy)."""
    pos, dirs = [np.zeros(3)] * 3, list(np.eye(3))
    for k in range(m):
        a = 2 * np.pi * k / m
        c, s = np.cos(a), np.sin(a)
        pos += [np.array([l * c, l * s, 0.0])] * 2
        dirs += [np.array([-c, -s, 0.0]), np.array([-s, c, 0.0])]
    return gfimu.Layout(pos, dirs)


def numeric_fisher(lay, w, sigma, gyro_axes="", gyro_sd=None) -> np.ndarray:
    """J^T J / sigma^2 with J by central differences of the direct formula in (w, wdot, f)."""
    theta = np.concatenate([w, [0.1, -0.2, 0.3], [0.5, -9.8, 1.0]])
    h = 1e-3  # y is quadratic in theta: central differences are exact up to round-off
    jac = np.zeros((lay.n, 9))
    for i in range(9):
        tp, tm = theta.copy(), theta.copy()
        tp[i] += h
        tm[i] -= h
        jac[:, i] = (direct_y(lay, tp[:3], tp[3:6], tp[6:]) - direct_y(lay, tm[:3], tm[3:6], tm[6:])) / (
            2 * h
        )
    info = jac.T @ jac / sigma**2
    for axis in gyro_axes:
        i = "xyz".index(axis)
        info[i, i] += 1 / gyro_sd**2
    return info


def test_closed_form_spin_about_z():
    # Radial sensor at radius l: y = -d.f + l |w|^2 - (w.r)^2 / l, so dy/dw_z = 2 l W at w = W e_z
    # and sum d = 0 decouples f: sd(w_z) = sigma / (2 l W sqrt(M)). Tangential: dy/dwdot_z = l.
    l, w, sigma, m = 0.15, 6.0, 0.02, 8
    b = gfimu.crb(ring(l, m), [0, 0, w], sigma)
    assert b.omega_std[2] == pytest.approx(sigma / (2 * l * w * np.sqrt(m)), rel=1e-12)
    assert b.omega_dot_std[2] == pytest.approx(sigma / (l * np.sqrt(m)), rel=1e-12)
    assert b.f_std[0] == pytest.approx(sigma / np.sqrt(1 + m), rel=1e-12)
    assert b.f_std[2] == pytest.approx(sigma, rel=1e-12)
    assert np.isinf(b.omega_std[:2]).all() and np.isinf(b.omega_dot_std[:2]).all()
    assert not b.estimable[0] and np.isnan(b.covariance[0, 2])
    # With a z gyro of noise sg the informations add.
    sg = 0.01
    g = gfimu.crb(ring(l, m), [0, 0, w], sigma, gyro_axes="z", gyro_sd=sg)
    assert g.omega_std[2] == pytest.approx((4 * m * (l * w / sigma) ** 2 + 1 / sg**2) ** -0.5, rel=1e-12)


def test_rate_not_estimable_at_rest_without_gyros():
    b = gfimu.crb(presets.get("edwan2011", l=0.1), [0, 0, 0], 0.01)
    assert np.isinf(b.omega_std).all() and np.isfinite(b.f_std).all() and np.isfinite(b.omega_dot_std).all()
    g = gfimu.crb(presets.get("edwan2011", l=0.1), [0, 0, 0], 0.01, gyro_axes="xyz", gyro_sd=[0.1, 0.2, 0.3])
    np.testing.assert_allclose(g.omega_std, [0.1, 0.2, 0.3], rtol=1e-12)


@given(
    w=st.lists(st.floats(-20, 20), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.5),
    name=st.sampled_from(["edwan2011", "son2026_fig6", "tan2001", "padgaonkar1975"]),
    l=st.floats(0.02, 1.0),
)
def test_bound_is_the_inverse_of_a_numeric_fisher_information(w, name, l):
    lay = presets.get(name, l=l)
    sigma = 0.01
    info = numeric_fisher(lay, np.array(w), sigma)
    # Round-off of the finite differences (~1e-12) swamps columns of information below that.
    assume(np.diag(info).min() > 1e-10 * np.diag(info).max())
    b = gfimu.crb(lay, w, sigma)
    if not b.estimable.all():
        # Then the numeric information is singular too (relative to its scale).
        s = np.linalg.svd(info / np.sqrt(np.outer(np.diag(info), np.diag(info)) + 1e-300), compute_uv=False)
        assert s[-1] < 1e-6
        return
    # Compare in scaled coordinates (D cov info D^-1 = I), where the information is well enough
    # conditioned for the round-off of the finite differences to stay small.
    dscale = np.sqrt(np.diag(info))
    assume(np.linalg.cond(info / np.outer(dscale, dscale)) < 1e4)
    np.testing.assert_allclose(
        dscale[:, None] * (b.covariance @ info) / dscale[None, :], np.eye(9), atol=1e-6
    )


def test_batch_of_rates_matches_one_by_one():
    lay = presets.get("edwan2011", l=0.1)
    ws = np.array([[0, 0, 5.0], [1, 2, 3.0], [0, 0, 0.0]])
    b = gfimu.crb(lay, ws, 0.01)
    assert b.omega_std.shape == (3, 3) and b.covariance.shape == (3, 9, 9)
    for i, w in enumerate(ws):
        np.testing.assert_array_equal(gfimu.crb(lay, w, 0.01).omega_std, b.omega_std[i])


def least_squares_rates(lay, y, prior):
    """12-variable least squares, then rate magnitudes from the squares, signs from the prior."""
    xh = y @ np.linalg.pinv(lay.h_matrix()).T
    return np.sqrt(np.clip(xh[:, 6:9], 0, None)) * np.where(np.asarray(prior) < 0, -1.0, 1.0)


@pytest.mark.parametrize("w", [[0.0, 0.0, 3.0], [0.0, 0.0, 20.0], [2.0, -1.0, 5.0]])
def test_ml_reaches_the_bound_where_least_squares_does_not(w):
    lay = presets.get("edwan2011", l=0.1)
    rng = np.random.default_rng(7)
    sigma, n = 0.01, 3000
    w = np.array(w)
    wd, f = np.array([0.3, -0.2, 0.1]), np.array([0.1, 0.2, -9.8])
    y = direct_y(lay, w, wd, f) + sigma * rng.standard_normal((n, lay.n))
    b = gfimu.crb(lay, w, sigma)
    est = gfimu.estimate_ml(lay, y, w + 0.05, sigma)
    assert est.converged.all()
    # Standard deviations within 6% (the sampling error of an sd from 3000 samples is 1.3%).
    np.testing.assert_allclose(est.omega.std(axis=0), b.omega_std, rtol=0.06)
    np.testing.assert_allclose(est.omega_dot.std(axis=0), b.omega_dot_std, rtol=0.06)
    np.testing.assert_allclose(est.f.std(axis=0), b.f_std, rtol=0.06)
    np.testing.assert_allclose(est.omega.mean(axis=0), w, atol=4 * b.omega_std.max() / np.sqrt(n) + 1e-3)
    ls = least_squares_rates(lay, y, w).std(axis=0)
    assert (ls > 1.25 * b.omega_std).all(), (ls, b.omega_std)


def test_ml_with_gyros_and_sign_from_the_prior():
    lay = presets.get("son2026_fig6", l=0.2)
    w, wd, f = np.array([4.0, -3.0, 6.0]), np.zeros(3), np.array([0.0, 0.0, -9.8])
    y = direct_y(lay, w, wd, f)
    e = gfimu.estimate_ml(lay, y, [1, -1, 1], 0.01)
    np.testing.assert_allclose(e.omega[0], w, atol=1e-8)
    # Fig. 6 sees only the squares: each axis takes its own sign from the prior.
    e = gfimu.estimate_ml(lay, y, [-1, -1, 1], 0.01)
    np.testing.assert_allclose(e.omega[0], [-4, -3, 6], atol=1e-8)
    # A y gyro fixes the y sign whatever the prior says; gyro columns follow gyro_axes order.
    lay2 = presets.get("edwan2011", l=0.2)
    y2 = direct_y(lay2, w, wd, f)
    e = gfimu.estimate_ml(lay2, y2, [-4, 3, -6], 0.01, gyro_axes="zy", gyro=[6.0, -3.0], gyro_sd=[1e-3, 1e-3])
    np.testing.assert_allclose(e.omega[0], w, atol=1e-6)


def test_bad_input():
    lay = presets.get("edwan2011", l=0.1)
    y = np.zeros((2, lay.n))
    with pytest.raises(gfimu.GfimuError, match="omega"):
        gfimu.crb(lay, [0, np.nan, 1], 0.01)
    with pytest.raises(gfimu.GfimuError, match="accel_sd"):
        gfimu.crb(lay, [0, 0, 1], -1)
    with pytest.raises(gfimu.GfimuError, match="gyro_sd"):
        gfimu.crb(lay, [0, 0, 1], 0.01, gyro_axes="x")
    with pytest.raises(gfimu.GfimuError, match="shape"):
        gfimu.crb(lay, [0, 0], 0.01)
    bad = y.copy()
    bad[1, 3] = np.inf
    with pytest.raises(gfimu.GfimuError, match=r"y is not finite \(row 1, sensor 3: inf\)"):
        gfimu.estimate_ml(lay, bad, [0, 0, 1], 0.01)
    with pytest.raises(gfimu.GfimuError, match=r"y must have one column per accelerometer \(N = 12\)"):
        gfimu.estimate_ml(lay, y[:, :5], [0, 0, 1], 0.01)
    with pytest.raises(gfimu.GfimuError, match="gyro"):
        gfimu.estimate_ml(lay, y, [0, 0, 1], 0.01, gyro_axes="x")
    with pytest.raises(gfimu.GfimuError, match="rank"):
        gfimu.estimate_ml(presets.get("tangential3"), np.zeros(6), [0, 0, 1], 0.01)
    before = y.copy()
    gfimu.estimate_ml(lay, y, [0, 0, 1], 0.01)
    np.testing.assert_array_equal(y, before)


def test_a_saturated_gyro_leaves_the_bound_as_without_it():
    """Each rate's bound is the inverse of the numeric Fisher information of the gyros that read
    there (|w_i| < gyro_range), and the bound with those gyros alone."""
    lay = presets.get("edwan2011", l=0.1)
    ws = np.array([[1.0, -2.0, 20.0], [1.0, -2.0, 40.0], [30.5, 1.0, -30.0]])
    b = gfimu.crb(lay, ws, 0.01, gyro_axes="xz", gyro_sd=0.02, gyro_range=30.0)
    for i, reading in enumerate(["xz", "x", ""]):
        sd = 0.02 if reading else None
        info = numeric_fisher(lay, ws[i], 0.01, reading, sd)
        dscale = np.sqrt(np.diag(info))
        scaled = dscale[:, None] * (b.covariance[i] @ info) / dscale[None, :]
        np.testing.assert_allclose(scaled, np.eye(9), atol=1e-6)
        alone = gfimu.crb(lay, ws[i], 0.01, gyro_axes=reading, gyro_sd=sd)
        np.testing.assert_array_equal(b.covariance[i], alone.covariance)
    with pytest.raises(gfimu.GfimuError, match="gyro_range must be positive"):
        gfimu.crb(lay, ws, 0.01, gyro_axes="z", gyro_sd=0.02, gyro_range=0.0)
    with pytest.raises(gfimu.GfimuError, match="gyro_range"):
        gfimu.crb(lay, ws, 0.01, gyro_range=float("nan"))


def rate_turning(n: int) -> np.ndarray:
    """A rate that turns through the x-y plane at 10 rad/s with 3 rad/s on z, never through 0."""
    a = 0.1 * np.arange(n)
    return np.column_stack([10 * np.cos(a), 10 * np.sin(a), np.full(n, 3.0)])


def test_ml_estimator_is_estimate_ml_and_carries_the_sign():
    lay = presets.get("edwan2011", l=0.1)
    rng = np.random.default_rng(4)
    ws = rate_turning(60)
    y = np.array([direct_y(lay, w, [0.5, -0.2, 0.1], [0.1, 0.2, -9.8]) for w in ws])
    y += rng.normal(0.0, 0.01, y.shape)
    est = gfimu.MlEstimator(lay, 0.01)
    # With one prior per sample: the true rates to within the noise (the bound here is a few
    # mrad/s), and the one-call form gives the same.
    priors = ws + 0.5
    a = est.estimate(y, priors)
    assert np.abs(a.omega - ws).max() < 0.05
    assert a.determined.all() and not a.gyros_used.any()
    np.testing.assert_array_equal(gfimu.estimate_ml(lay, y, priors, 0.01).omega, a.omega)
    # Carried: each sample starts from the previous estimate, so the sign follows the motion.
    carried = est.estimate(y, ws[0] * 0.9, carry_sign=True)
    prior = ws[0] * 0.9
    for i in range(len(ws)):
        one = est.estimate(y[i], prior)
        np.testing.assert_array_equal(one.omega[0], carried.omega[i])
        prior = one.omega[0]
    assert np.abs(carried.omega - ws).max() < 0.1
    # A fixed prior picks the sign by agreement with it, and loses the rate as it turns away.
    fixed = est.estimate(y, ws[0] * 0.9)
    assert np.abs(fixed.omega - ws).max(axis=1).max() > 5
    # The same magnitudes, to the Gauss-Newton stopping rule (from other starts).
    np.testing.assert_allclose(np.abs(fixed.omega), np.abs(carried.omega), rtol=1e-6)


def test_a_missing_or_saturated_gyro_gives_no_information():
    lay = presets.get("edwan2011", l=0.1)
    w = np.array([3.0, -2.0, 35.0])
    y = direct_y(lay, w, [1.0, 2.0, -3.0], [0.1, 0.2, -9.8]) + np.random.default_rng(7).normal(0, 0.05, lay.n)
    free = gfimu.MlEstimator(lay, 0.05).estimate(y, w * 0.9)
    with_gyro = gfimu.MlEstimator(lay, 0.05, gyro_axes="z", gyro_sd=0.02, gyro_range=30.0)
    for reading in (np.nan, 30.0, -31.0):
        e = with_gyro.estimate(y, w * 0.9, gyro=[reading])
        assert not e.gyros_used.any() and e.determined.all()
        np.testing.assert_array_equal(e.omega, free.omega)
    e = with_gyro.estimate(y, w * 0.9, gyro=[29.0])
    assert e.gyros_used[0].tolist() == [False, False, True]
    assert abs(e.omega[0, 2] - 29.0) < abs(free.omega[0, 2] - 29.0)
    with pytest.raises(gfimu.GfimuError, match="gyro must be finite or NaN"):
        with_gyro.estimate(y, w, gyro=[np.inf])


def test_a_gyro_reduced_layout_without_its_gyros_is_not_determined():
    # A triad and one tangential accelerometer per axis: no algebraic equation, the gyros give w.
    eye = np.eye(3)
    lay = gfimu.Layout([np.zeros(3)] * 3 + list(0.1 * eye), [*eye, eye[1], eye[2], eye[0]])
    w = np.array([1.0, 2.0, 3.0])
    y = direct_y(lay, w, [0.0, 0.0, 0.0], [0.0, 0.0, -9.8])
    est = gfimu.MlEstimator(lay, 0.01, gyro_axes="xyz", gyro_sd=0.01)
    read = est.estimate(y, w, gyro=w)
    assert read.determined.all() and read.gyros_used.all()
    np.testing.assert_allclose(read.omega[0], w, atol=1e-9)
    partly = est.estimate(y, w, gyro=[1.0, np.nan, 3.0])
    assert partly.gyros_used[0].tolist() == [True, False, True]
    lost = est.estimate(y, w, gyro=[np.nan] * 3)
    assert not lost.determined.any() and not lost.gyros_used.any()
    assert "not determined" in str(lost)


def test_ml_estimator_bad_options_are_named():
    lay = presets.get("edwan2011", l=0.1)
    for kwargs, name in [
        ({"max_iterations": 0}, "max_iterations"),
        ({"max_iterations": 1.5}, "max_iterations"),
        ({"tol": -1.0}, "tol"),
        ({"gyro_range": -3.0}, "gyro_range"),
        ({"gyro_axes": "q"}, "gyro_axes"),
    ]:
        with pytest.raises(gfimu.GfimuError, match=name):
            gfimu.MlEstimator(lay, 0.01, **kwargs)
    est = gfimu.MlEstimator(lay, 0.01)
    with pytest.raises(gfimu.GfimuError, match="carry_sign"):
        est.estimate(np.zeros((2, lay.n)), np.ones((2, 3)), carry_sign=True)
    with pytest.raises(gfimu.GfimuError, match="gyro was given"):
        est.estimate(np.zeros(lay.n), [0, 0, 1], gyro=[1.0])
    y = np.zeros((3, lay.n))
    y[2, 5] = np.nan
    with pytest.raises(gfimu.GfimuError, match=r"row 2, sensor 5"):
        est.estimate(y, [0, 0, 1], carry_sign=True)
    assert repr(est) == "MlEstimator(12 sensors)"


@given(
    w=st.lists(st.floats(-30, 30), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 1.0),
    wd=st.lists(st.floats(-50, 50), min_size=3, max_size=3),
    name=st.sampled_from(["edwan2011", "son2026_fig6", "tan2001"]),
)
def test_ml_estimator_recovers_noise_free_rates_up_to_their_images(w, wd, name):
    """Without noise the estimate fits Eq. (1) exactly; where every component is away from 0 it
    is the rate up to the signs the layout cannot see (-w, or a pattern of unseen products).
    Near w_i = 0 a layout that sees only w_i^2 determines w_i to the square root of round-off,
    so there only the fit is checked."""
    lay = presets.get(name, l=0.1)
    w = np.array(w)
    y = direct_y(lay, w, np.array(wd), np.array([0.3, -0.1, -9.8]))
    e = gfimu.MlEstimator(lay, 0.01).estimate(y, w + 0.01)
    fitted = direct_y(lay, e.omega[0], e.omega_dot[0], e.f[0])
    np.testing.assert_allclose(fitted, y, atol=1e-8 * (1 + np.abs(y).max()))
    if np.abs(w).min() > 0.5:
        np.testing.assert_allclose(np.abs(e.omega[0]), np.abs(w), rtol=1e-6)


def test_the_ml_estimator_pickles_and_copies():
    import copy
    import pickle

    lay = presets.get("edwan2011", l=0.1)
    est = gfimu.MlEstimator(lay, accel_sd=0.01, gyro_axes="zx", gyro_sd=[0.1, 0.2], gyro_range=30.0)
    y = np.random.default_rng(0).normal(size=(20, 12))
    g = np.ones((20, 2))
    want = est.estimate(y, [0.0, 0.0, 1.0], g)
    for other in (pickle.loads(pickle.dumps(est)), copy.deepcopy(est), copy.copy(est)):
        assert repr(other) == repr(est) and other.gyro_axes == est.gyro_axes
        got = other.estimate(y, [0.0, 0.0, 1.0], g)
        np.testing.assert_array_equal(got.omega, want.omega)
        np.testing.assert_array_equal(got.f, want.f)
