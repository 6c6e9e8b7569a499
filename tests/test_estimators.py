"""Snapshot least squares, algebraic recovery of w and differential-only integration, against
independent numpy computations written here."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import gfimu
from gfimu import trajectories as tr

G = 9.80665
VAR = {v: i for i, v in enumerate(gfimu.VARIABLES)}


def h_direct(lay: gfimu.Layout) -> np.ndarray:
    """H column by column: the output of Eq. (2) for each unit variable (wdot, w_i w_j as a
    symmetric outer product, f), written from the vector formula."""
    h = np.zeros((lay.n, 12))
    pairs = {3: (1, 2), 4: (0, 2), 5: (0, 1), 6: (0, 0), 7: (1, 1), 8: (2, 2)}
    for k, (r, d) in enumerate(zip(lay.positions, lay.directions, strict=True)):
        for j in range(12):
            if j < 3:
                acc = np.cross(np.eye(3)[j], r)
            elif j < 9:
                m = np.zeros((3, 3))
                a, b = pairs[j]
                m[a, b] = m[b, a] = 1.0
                acc = m @ r - np.trace(m) * r  # w x (w x r) = (w.r) w - |w|^2 r, per monomial
            else:
                acc = np.eye(3)[j - 9]
            h[k, j] = d @ acc
    return h


def random_layout(rng: np.random.Generator, n: int, l: float = 0.3) -> gfimu.Layout:
    return gfimu.Layout(rng.uniform(-l, l, (n, 3)), rng.normal(size=(n, 3)) + np.array([0, 0, 0.1]))


@given(seed=st.integers(0, 2**32), n=st.integers(3, 20), samples=st.integers(1, 50))
def test_ls_is_numpy_pinv_of_h(seed: int, n: int, samples: int) -> None:
    rng = np.random.default_rng(seed)
    lay = random_layout(rng, n)
    y = rng.normal(size=(samples, n))
    got = gfimu.estimate_ls(lay, y)
    want = y @ np.linalg.pinv(h_direct(lay)).T
    np.testing.assert_allclose(got, want, atol=1e-8 * (1 + np.abs(want).max()))


@pytest.mark.parametrize("name", (*gfimu.presets.FIG11, "edwan2011", "tangential3"))
def test_ls_on_presets_is_the_minimum_norm_solution(name: str) -> None:
    lay = gfimu.presets.get(name, l=0.7)
    rng = np.random.default_rng(2)
    x = rng.normal(size=(40, 12))
    y = x @ h_direct(lay).T + 1e-3 * rng.normal(size=(40, lay.n))
    got = gfimu.estimate_ls(lay, y)
    np.testing.assert_allclose(got, y @ np.linalg.pinv(h_direct(lay)).T, atol=1e-10)
    if name == "edwan2011":  # full rank: noise-free data give the variables back
        np.testing.assert_allclose(gfimu.estimate_ls(lay, x @ h_direct(lay).T), x, atol=1e-10)


def test_weighted_ls_is_numpy_weighted_pinv() -> None:
    rng = np.random.default_rng(3)
    lay = random_layout(rng, 14)
    sig = rng.uniform(0.5, 3.0, 14)
    y = rng.normal(size=(20, 14))
    w = np.diag(1 / sig)
    want = y @ (np.linalg.pinv(w @ h_direct(lay)) @ w).T
    np.testing.assert_allclose(gfimu.estimate_ls(lay, y, weight_sd=sig), want, atol=1e-10)


def test_gyro_columns_move_to_the_measured_side() -> None:
    # A random layout with gyros on x, y, z would leave only f; take gyros on z only and keep the
    # mixed columns zero by putting every sensor in the xy plane with directions in the plane...
    # Instead: the Fig. 10 GR-IMU (gyros y, z) and a numpy reduced LS.
    lay = gfimu.presets.get("gr_fig10", l=0.4)
    traj = tr.spin(6.0, (0.5, 0.8, -0.3))
    sim = gfimu.simulate(lay, traj, 100.0, 0.5, noise=gfimu.AccelNoise(vrw=1e-4), seed=1, gyro_axes="yz")
    h = h_direct(lay)
    unknown = [VAR[v] for v in ("wdot_x", "wx2", "f_x", "f_y", "f_z")]
    g = sim.gyro
    known = {VAR["wy_wz"]: g[:, 1] * g[:, 2], VAR["wy2"]: g[:, 1] ** 2, VAR["wz2"]: g[:, 2] ** 2}
    rhs = np.asarray(sim.y).copy()
    for j, v in known.items():
        rhs -= np.outer(v, h[:, j])
    want = rhs @ np.linalg.pinv(h[:, unknown]).T
    got = gfimu.estimate_ls(lay, sim.y, gyro_axes="yz", gyro=sim.gyro)
    np.testing.assert_allclose(got[:, unknown], want, atol=1e-10)
    for j, v in known.items():
        np.testing.assert_allclose(got[:, j], v)
    # wdot of the gyro axes and the mixed products cannot come from a snapshot: NaN.
    assert np.all(np.isnan(got[:, [VAR["wdot_y"], VAR["wdot_z"], VAR["wx_wz"], VAR["wx_wy"]]]))
    with pytest.raises(gfimu.GfimuError, match="gyro"):
        gfimu.estimate_ls(lay, sim.y, gyro_axes="yz")
    with pytest.raises(gfimu.GfimuError, match="gyro_axes is empty"):
        gfimu.estimate_ls(lay, sim.y, gyro_axes="", gyro=sim.gyro)
    with pytest.raises(gfimu.GfimuError, match=r"gyro must have shape \(n, 3\)"):
        gfimu.estimate_ls(lay, sim.y, gyro_axes="yz", gyro=sim.gyro[:-1])


def test_mixed_gyro_columns_are_refused_with_advice() -> None:
    lay = gfimu.presets.get("padgaonkar1975")  # +x:y carries wx_wy
    y = np.zeros((2, lay.n))
    with pytest.raises(gfimu.GfimuError, match="EKF"):
        gfimu.estimate_ls(lay, y, gyro_axes="y", gyro=np.zeros((2, 3)))


def test_nan_in_y_gives_nan_for_that_sample_only() -> None:
    lay = gfimu.presets.get("son2026_fig6")
    y = np.random.default_rng(0).normal(size=(5, 9))
    y[2, 4] = np.nan
    y[3, 0] = np.inf
    est = gfimu.estimate_ls(lay, y)
    assert np.all(np.isnan(est[2])) and not np.any(np.isfinite(est[3]))  # NaN -> NaN; inf -> non-finite
    assert np.all(np.isfinite(est[[0, 1, 4]]))


def test_bad_y_is_refused_and_inputs_are_not_mutated() -> None:
    lay = gfimu.presets.get("son2026_fig6")
    with pytest.raises(gfimu.GfimuError, match="N = 9"):
        gfimu.estimate_ls(lay, np.zeros((10, 8)))
    with pytest.raises(gfimu.GfimuError, match="y must"):
        gfimu.estimate_ls(lay, np.zeros((2, 3, 9)))
    with pytest.raises(gfimu.GfimuError, match="real numbers"):
        gfimu.estimate_ls(lay, np.array([["a"] * 9]))
    y = np.asfortranarray(np.random.default_rng(1).normal(size=(30, 9)))
    before = y.copy()
    est = gfimu.estimate_ls(lay, y)
    np.testing.assert_array_equal(y, before)
    np.testing.assert_allclose(est, np.ascontiguousarray(y) @ np.linalg.pinv(h_direct(lay)).T, atol=1e-12)
    one = gfimu.estimate_ls(lay, y[0])
    assert one.shape == (12,)
    np.testing.assert_allclose(one, est[0], atol=1e-14)
    assert gfimu.estimate_ls(lay, np.zeros((0, 9))).shape == (0, 12)


def test_ls_error_std_is_the_dop_times_sigma() -> None:
    for name in gfimu.presets.FIG11:
        lay = gfimu.presets.get(name)
        np.testing.assert_allclose(
            gfimu.ls_error_std(lay, 2e-3), gfimu.indices(lay).std * 2e-3, rtol=1e-9, atol=1e-15
        )
    rng = np.random.default_rng(4)
    lay = random_layout(rng, 12)
    sd = rng.uniform(1e-3, 5e-3, 12)
    p = np.linalg.pinv(h_direct(lay))
    np.testing.assert_allclose(
        gfimu.ls_error_std(lay, sd), np.sqrt(np.diag(p @ np.diag(sd**2) @ p.T)), rtol=1e-9
    )
    g = gfimu.ls_error_std(gfimu.presets.get("gr_fig10"), 1e-3, gyro_axes="yz")
    assert np.isnan(g[VAR["wdot_y"]]) and np.isfinite(g[VAR["wdot_x"]])


def test_ls_errors_scale_with_the_dops_across_random_layouts() -> None:
    """Errors of random 12-sensor layouts on a moving body match sqrt(diag(pinv(H^T H))) sd."""
    rng = np.random.default_rng(5)
    noise = gfimu.AccelNoise(vrw=1e-3)
    fs, duration = 100.0, 40.0  # 4000 samples: the std of a std is 1.1 %
    ratios, predicted, measured = [], [], []
    for b in range(12):
        lay = random_layout(rng, 12, l=float(rng.uniform(0.05, 1.0)))
        if gfimu.indices(lay).rank < 12:
            continue
        sim = gfimu.simulate(lay, tr.coning(2.0, 0.2), fs, duration, noise=noise, seed=b)
        std = sim.errors(gfimu.estimate_ls(lay, sim.y)).std(axis=0)
        pred = gfimu.indices(lay).std * float(noise.white_sd(fs))
        ratios.append(std / pred)
        predicted.append(pred)
        measured.append(std)
    ratios = np.array(ratios)
    assert len(ratios) >= 10
    n = fs * duration
    assert np.abs(ratios - 1).max() < 5 / math.sqrt(2 * n)
    # Across layouts spanning two decades of DOP, log(error) follows log(DOP) with slope 1.
    slope = np.polyfit(np.log(np.ravel(predicted)), np.log(np.ravel(measured)), 1)[0]
    assert abs(slope - 1) < 0.01


def test_algebraic_recovery_of_a_spin_with_sign_from_the_prior() -> None:
    lay = gfimu.presets.get("edwan2011", l=0.5)  # rank 12: cross products give relative signs
    w = np.array([3.0, -1.5, 0.7])
    traj = tr.spin(float(np.linalg.norm(w)), w)
    sim = gfimu.simulate(lay, traj, 100.0, 1.0)
    got = gfimu.recover_omega_algebraic(lay, sim.y, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(got, np.tile(w, (100, 1)), atol=1e-9)
    flipped = gfimu.recover_omega_algebraic(lay, sim.y, [-1.0, 0.0, 0.0])
    np.testing.assert_allclose(flipped, np.tile(-w, (100, 1)), atol=1e-9)
    per_sample = np.tile([-1.0, 0, 0], (100, 1))
    per_sample[50:] *= -1
    mixed = gfimu.recover_omega_algebraic(lay, sim.y, per_sample)
    np.testing.assert_allclose(mixed[:50], -np.tile(w, (50, 1)), atol=1e-9)
    np.testing.assert_allclose(mixed[50:], np.tile(w, (50, 1)), atol=1e-9)


def test_algebraic_recovery_tracks_the_sign_and_survives_nan() -> None:
    # Edwan 2011 identifies the cross products: the relative signs follow every zero crossing of
    # the small pitch/yaw rates, and the fast roll keeps the tracked global sign.
    lay = gfimu.presets.get("edwan2011", l=0.5)
    traj = tr.projectile(roll_rate_hz=3.0, pitch_yaw_amplitude=0.1)
    sim = gfimu.simulate(lay, traj, 500.0, 2.0, noise=gfimu.AccelNoise(vrw=1e-5), seed=3)
    y = np.array(sim.y)
    y[100, 2] = np.nan
    got = gfimu.recover_omega_algebraic(lay, y, sim.omega[0])
    assert np.all(np.isnan(got[100]))
    ok = np.r_[0:100, 101 : sim.n]
    # sqrt of a noisy square near 0 is about sqrt(noise): 0.05 rad/s covers it.
    np.testing.assert_allclose(got[ok], sim.omega[ok], atol=0.05)
    assert np.any(np.diff(np.sign(sim.omega[:, 1])) != 0)  # w_y does cross zero
    # Fig. 6 identifies only the squares: each axis keeps the sign of its prior, fine for a
    # rate that does not cross zero.
    fig6 = gfimu.presets.get("son2026_fig6", l=0.5)
    w = np.array([2.0, -1.0, 0.5])
    spin = gfimu.simulate(fig6, tr.spin(float(np.linalg.norm(w)), w), 100.0, 1.0)
    np.testing.assert_allclose(
        gfimu.recover_omega_algebraic(fig6, spin.y, [0.1, -0.1, 0.1]), spin.omega, atol=1e-9
    )


def test_algebraic_recovery_needs_the_squares() -> None:
    for name in ("tan2001", "vaknin2016", "padgaonkar1975"):
        with pytest.raises(gfimu.GfimuError, match="squares"):
            gfimu.recover_omega_algebraic(gfimu.presets.get(name), np.zeros((2, 9)), [1.0, 0, 0])
    with pytest.raises(gfimu.GfimuError, match="omega_prior"):
        gfimu.recover_omega_algebraic(gfimu.presets.get("edwan2011"), np.zeros((2, 12)), [1.0, 0])


def test_gr_algebraic_recovery_uses_the_gyros() -> None:
    lay = gfimu.presets.get("gr_fig10b", l=0.3)  # centripetal: f_y - l wz^2 - l wx^2
    traj = tr.spin(8.0, (0.9, 0.2, 0.3))
    sim = gfimu.simulate(lay, traj, 100.0, 0.5, gyro_axes="yz")
    got = gfimu.recover_omega_algebraic(lay, sim.y, [1.0, 0, 0], gyro_axes="yz", gyro=sim.gyro)
    np.testing.assert_allclose(got, sim.omega, atol=1e-9)


def euler_reference(lay: gfimu.Layout, y: np.ndarray, fs: float, w0: np.ndarray) -> np.ndarray:
    """Forward Euler on wdot = S (y - C q(w)), S = wdot rows of pinv(A), from numpy."""
    h = h_direct(lay)
    a = h[:, [0, 1, 2, 9, 10, 11]]
    c = h[:, 3:9]
    s = np.linalg.pinv(a)[:3]
    w = np.array(w0, dtype=float)
    out = np.empty((y.shape[0], 3))
    for k in range(y.shape[0]):
        out[k] = w
        q = np.array([w[1] * w[2], w[0] * w[2], w[0] * w[1], w[0] ** 2, w[1] ** 2, w[2] ** 2])
        w = w + s @ (y[k] - c @ q) / fs
    return out


def test_differential_integration_is_forward_euler_on_the_differential_equations() -> None:
    lay = gfimu.presets.get("son2026_fig6", l=0.3)
    sim = gfimu.simulate(lay, tr.coning(3.0, 0.3), 200.0, 1.0, noise=gfimu.AccelNoise(vrw=1e-3), seed=2)
    got = gfimu.integrate_differential(lay, sim.y, 200.0, sim.omega[0])
    np.testing.assert_allclose(got, euler_reference(lay, np.asarray(sim.y), 200.0, sim.omega[0]), atol=1e-10)


def test_differential_integration_converges_at_first_order_without_noise() -> None:
    lay = gfimu.presets.get("son2026_fig6", l=0.3)
    traj = tr.coning(3.0, 0.3)

    def final_error(fs: float) -> float:
        sim = gfimu.simulate(lay, traj, fs, 1.0)
        w = gfimu.integrate_differential(lay, sim.y, fs, sim.omega[0])
        return float(np.abs(w[-1] - sim.omega[-1]).max())

    e1, e2, e3 = final_error(500.0), final_error(1000.0), final_error(2000.0)
    assert 1.8 < e1 / e2 < 2.2 and 1.8 < e2 / e3 < 2.2, (e1, e2, e3)


def test_differential_integration_drifts_away_with_noise() -> None:
    lay = gfimu.presets.get("son2026_fig6", l=1.0)
    fs = 1000.0
    sim = gfimu.simulate(
        lay, tr.spin(10.0), fs, 20.0, noise=gfimu.AccelNoise.rba500(include_bias=False), seed=4
    )
    w = gfimu.integrate_differential(lay, sim.y, fs, sim.omega[0])
    err = np.abs(w - sim.omega).max(axis=1)
    early, late = err[: int(fs)].max(), err[-int(fs) :].max()
    assert late > 10 * early  # random walk plus quadratic feedback: it grows without bound
    # A NaN sample is skipped (the rate is held), not propagated.
    y = np.array(sim.y[:100])
    y[10, 3] = np.nan
    held = gfimu.integrate_differential(lay, y, fs, sim.omega[0])
    assert np.all(np.isfinite(held)) and np.array_equal(held[11], held[10])


def test_differential_integration_refusals() -> None:
    lay = gfimu.presets.get("son2026_fig6")
    y = np.zeros((3, 9))
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(gfimu.GfimuError, match="fs"):
            gfimu.integrate_differential(lay, y, bad, [0, 0, 0])
    with pytest.raises(gfimu.GfimuError, match="omega0"):
        gfimu.integrate_differential(lay, y, 100.0, [0, 0])
    triad = gfimu.presets.get("gr_fig9").select([0, 1, 2])
    with pytest.raises(gfimu.GfimuError, match="differential-only"):
        gfimu.integrate_differential(triad, np.zeros((3, 3)), 100.0, [0, 0, 0])
