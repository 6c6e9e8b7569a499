"""gfimu.estimate_rate against an independent numpy tracker, on simulated boards with a known
rate; the sign, the gyros, saturation, and bad input."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import gfimu
from gfimu.rate import FLAG_GYRO, FLAG_USED, MotionModel, estimate_rate
from numpy_tracker import NumpyTracker

FS = 100.0


def _board(h=(0.01, 0.01, 0.002)) -> tuple[np.ndarray, np.ndarray]:
    """Eight triads at the corners of a thin box (a MIMU4444-like board)."""
    pos, dirs = [], []
    for c in range(8):
        p = [h[i] * (1 if c >> i & 1 else -1) for i in range(3)]
        for d in np.eye(3):
            pos.append(p)
            dirs.append(d)
    return np.array(pos), np.array(dirs)


def _motion(t: np.ndarray):
    """A hand-like motion: w = (A sin(2 pi f t), B cos(2 pi f t), C sin(pi f t)) and wdot."""
    f = 1.2
    ph = 2 * np.pi * f * t
    w = np.c_[12 * np.sin(ph), 8 * np.cos(ph), 6 * np.sin(ph / 2)]
    wd = np.c_[
        12 * 2 * np.pi * f * np.cos(ph), -8 * 2 * np.pi * f * np.sin(ph), 6 * np.pi * f * np.cos(ph / 2)
    ]
    return w, wd


def _recording(n=400, sigma=0.02, seed=0, gyro_sd=0.01):
    pos, dirs = _board()
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    w, wd = _motion(t)
    s = np.tile([0.5, -0.3, -9.81], (n, 1))
    d = dirs / np.linalg.norm(dirs, axis=1)[:, None]
    wk, wdk = w[:, None, :], wd[:, None, :]
    a = s[:, None, :] + np.cross(wdk, pos) + np.cross(wk, np.cross(wk, pos))  # Eq. (1), (n, N, 3)
    acc = np.einsum("nkj,kj->nk", a, d)
    acc += sigma * rng.standard_normal(acc.shape)
    gyro = w @ dirs.T + gyro_sd * rng.standard_normal((n, len(dirs)))
    rec = SimpleNamespace(
        t=t,
        accel=acc,
        layout=gfimu.Layout(pos, dirs),
        gyro=gyro,
        gyro_directions=dirs,
        gyro_range=np.inf,
        accel_range=np.inf,
        fs=FS,
        meta={"accel_noise_sd": sigma, "gyro_noise_sd": gyro_sd},
    )
    return rec, w


MOTION = MotionModel(jerk_psd=1e5, rate_noise=0.05, wdot_noise=20.0, noise="static", iterations=6)


def _reference(rec, motion, *, gyro=False, gyro_range=np.inf, smooth=False):
    ref = NumpyTracker(
        rec.layout.positions,
        rec.layout.directions,
        rec.meta["accel_noise_sd"],
        rec.fs,
        jerk_psd=motion.jerk_psd,
        rate_noise=motion.rate_noise,
        wdot_noise=motion.wdot_noise,
        noise=motion.noise,
        noise_floor=motion.noise_floor,
        noise_per_rate=motion.noise_per_rate,
        noise_gain=motion.noise_gain,
        iterations=motion.iterations,
        gyro_directions=rec.gyro_directions if gyro else None,
        gyro_sd=np.full(len(rec.gyro_directions), rec.meta["gyro_noise_sd"]),
        gyro_range=gyro_range,
    )
    x0 = np.zeros(6)
    if gyro:
        ok = np.abs(rec.gyro[0]) < gyro_range
        x0[:3] = np.linalg.lstsq(rec.gyro_directions[ok], rec.gyro[0][ok], rcond=None)[0]
    p0 = np.diag([1.0] * 3 + [1e4] * 3)
    return ref.run(rec.accel, x0, p0, rec.gyro if gyro else None, smooth=smooth)


@pytest.mark.parametrize("method", ["tracker", "smoother"])
@pytest.mark.parametrize(
    "motion",
    [
        MOTION,
        MotionModel(
            jerk_psd=1e5,
            rate_noise=0.05,
            wdot_noise=20.0,
            noise="motion",
            noise_floor=0.05,
            noise_per_rate=0.002,
            iterations=6,
        ),
        MotionModel(
            jerk_psd=1e5, rate_noise=0.05, wdot_noise=20.0, noise="adaptive", noise_gain=0.2, iterations=6
        ),
    ],
)
def test_matches_the_numpy_tracker(method, motion):
    rec, _ = _recording(n=200)
    rec.accel[17, 3] = np.nan  # a missing channel
    # Both start from rest (omega0 = 0; the reference does too).
    # The tracker itself: its own image carried.
    out = estimate_rate(rec, method, use_gyro=False, omega0=np.zeros(3), motion=motion, choose_image=False)
    xs, ps = _reference(rec, motion, smooth=method == "smoother")
    np.testing.assert_allclose(out.omega, xs[:, :3], rtol=0, atol=1e-8 * (1 + np.abs(xs[:, :3]).max()))
    np.testing.assert_allclose(out.omega_dot, xs[:, 3:], rtol=0, atol=1e-6)
    np.testing.assert_allclose(out.covariance, ps[:, :3, :3], rtol=1e-6, atol=1e-14)


def test_fused_gyros_match_the_numpy_tracker_and_a_saturated_axis_rides_on_the_accelerometers():
    rec, w = _recording(n=300)
    out = estimate_rate(rec, "tracker", use_gyro=True, gyro_range=7.0, motion=MOTION, choose_image=False)
    xs, _ = _reference(rec, MOTION, gyro=True, gyro_range=7.0)
    # The gyros decide the image: choosing it changes nothing.
    chosen = estimate_rate(rec, "tracker", use_gyro=True, gyro_range=7.0, motion=MOTION, choose_image=True)
    np.testing.assert_array_equal(chosen.omega, out.omega)
    assert (chosen.image == 0).all() and (chosen.image_probability > 0.999).all()
    np.testing.assert_allclose(out.omega, xs[:, :3], rtol=0, atol=1e-8)
    assert (out.flags & FLAG_GYRO).all() and (out.flags & FLAG_USED).all()
    saturated = (np.abs(w) >= 7.0).any(axis=1)
    assert saturated.mean() > 0.3
    err = np.linalg.norm(out.omega - w, axis=1)
    assert err[saturated].max() < 0.5
    assert err[~saturated].max() < 0.05


def test_accelerometers_alone_follow_the_motion_from_rest_on_the_right_branch():
    rec, w = _recording(n=600, sigma=0.005)
    for method in ("tracker", "smoother", "ml"):
        out = estimate_rate(rec, method, use_gyro=False, omega0=w[0], motion=MOTION)
        err = np.linalg.norm(out.omega - w, axis=1)
        assert np.sqrt(np.mean(err[50:] ** 2)) < 0.1 * np.sqrt(np.mean(np.sum(w**2, axis=1))), method
        assert np.mean(np.sum(out.omega[50:] * w[50:], axis=1) > 0) > 0.99, method


def test_use_gyro_false_never_reads_the_gyros():
    rec, w = _recording(n=50)

    class NoGyro(SimpleNamespace):
        @property
        def gyro(self):  # pragma: no cover - reading it is the failure
            raise AssertionError("read the gyros")

    blind = NoGyro(**{k: v for k, v in vars(rec).items() if k != "gyro"})
    out = estimate_rate(blind, "tracker", use_gyro=False, omega0=w[0], motion=MOTION)
    assert not out.used_gyro and not (out.flags & FLAG_GYRO).any()


def test_bad_input_is_refused_with_the_argument_named():
    rec, _ = _recording(n=20)
    with pytest.raises(gfimu.GfimuError, match="method"):
        estimate_rate(rec, "kalman")
    with pytest.raises(gfimu.GfimuError, match="use_gyro"):
        estimate_rate(rec, "tracker", use_gyro="yes")
    with pytest.raises(gfimu.GfimuError, match="accel_sd"):
        estimate_rate(rec, "tracker", accel_sd=-1.0)
    with pytest.raises(gfimu.GfimuError, match="omega0"):
        estimate_rate(rec, "tracker", omega0=[1.0, np.nan, 0.0])
    with pytest.raises(gfimu.GfimuError, match="image_lag"):
        estimate_rate(rec, "tracker", image_lag=-0.1)
    with pytest.raises(gfimu.GfimuError, match="choose_image"):
        estimate_rate(rec, "tracker", choose_image="yes")
    with pytest.raises(gfimu.GfimuError, match="wdot_noise"):
        MotionModel(wdot_noise=0.0)
    with pytest.raises(gfimu.GfimuError, match="noise"):
        MotionModel(noise="loud")
    bare = SimpleNamespace(**{**vars(rec), "meta": {}})
    with pytest.raises(gfimu.GfimuError, match="accel_sd is needed"):
        estimate_rate(bare, "tracker", use_gyro=False)


def test_the_former_method_name_ekf_still_works_with_a_warning():
    rec, w = _recording(n=200, sigma=0.005)
    new = estimate_rate(rec, "tracker", use_gyro=False, omega0=w[0], motion=MOTION)
    with pytest.warns(DeprecationWarning, match="method 'ekf' is deprecated, use 'tracker'"):
        old = estimate_rate(rec, "ekf", use_gyro=False, omega0=w[0], motion=MOTION)
    assert old.method == new.method == "tracker"
    np.testing.assert_array_equal(old.omega, new.omega)


def test_a_recording_method_or_noise_of_the_wrong_kind_is_refused():
    rec, _ = _recording(n=20)
    for bad in (None, 3, "exp_1.bin"):
        with pytest.raises(gfimu.GfimuError, match=r"rec must be a gfimu\.io\.ArrayRecording"):
            estimate_rate(bad, "tracker")
    with pytest.raises(gfimu.GfimuError, match="method must be one of"):
        estimate_rate(rec, np.array(["ekf", "ml"]))  # type: ignore[arg-type]
    with pytest.raises(gfimu.GfimuError, match="noise must be one of"):
        MotionModel(noise=np.array(["motion", "static"]))  # type: ignore[arg-type]


@pytest.mark.parametrize("method", ["tracker", "smoother", "ml"])
def test_a_wrong_start_is_corrected_by_the_image_chosen_over_a_window(method):
    # Started at -w (the image one sample cannot tell), the carried estimate stays there; the
    # window's evidence (the dynamics) finds the true image and says it is sure.
    rec, w = _recording(n=400, sigma=0.01)
    carried = estimate_rate(rec, method, use_gyro=False, omega0=-w[0], motion=MOTION, choose_image=False)
    chosen = estimate_rate(rec, method, use_gyro=False, omega0=-w[0], motion=MOTION)
    scale = np.sqrt(np.mean(np.sum(w**2, axis=1)))

    def rms(x):
        return np.sqrt(np.mean(np.sum((x[50:] - w[50:]) ** 2, axis=1))) / scale

    assert rms(carried.omega) > 1.5
    assert rms(chosen.omega) < 0.1
    assert chosen.images.shape[1:] == (3, 3) and np.allclose(chosen.images[0], np.eye(3))
    minus = int(np.flatnonzero([np.allclose(m, -np.eye(3)) for m in chosen.images])[0])
    assert np.mean(chosen.image[50:] == minus) > 0.95
    assert np.median(chosen.image_probability[50:]) > 0.99
    np.testing.assert_allclose(chosen.image_posterior.sum(axis=1), 1.0, rtol=1e-12)
    k = np.arange(rec.accel.shape[0])
    np.testing.assert_array_equal(chosen.image_rates[k, chosen.image], chosen.omega)
    # The estimate under every image: the images of one another.
    np.testing.assert_allclose(chosen.image_rates[:, minus], -chosen.image_rates[:, 0], atol=1e-12)
    assert np.isnan(carried.image_probability).all() and carried.images.shape == (1, 3, 3)


def test_a_constant_spin_is_reported_as_undecided():
    # No angular acceleration: w and -w fit every sample and the dynamics alike.
    pos, dirs = _board((0.01, 0.01, 0.01))
    n, w = 300, np.array([3.0, -5.0, 8.0])
    rng = np.random.default_rng(1)
    a = np.array([0.5, -0.3, -9.81]) + np.cross(w, np.cross(w, pos))
    acc = np.sum(a * dirs, axis=1)[None, :] + 0.02 * rng.standard_normal((n, len(pos)))
    rec = SimpleNamespace(
        t=np.arange(n) / FS,
        accel=acc,
        layout=gfimu.Layout(pos, dirs),
        gyro=None,
        gyro_directions=None,
        gyro_range=np.inf,
        accel_range=np.inf,
        fs=FS,
        meta={"accel_noise_sd": 0.02},
    )
    for method in ("tracker", "smoother"):
        out = estimate_rate(rec, method, use_gyro=False, omega0=w, motion=MOTION)
        assert out.images.shape == (2, 3, 3)
        assert out.image_probability.max() < 0.75, method
        right = np.linalg.norm(out.omega - w, axis=1) < 0.1 * np.linalg.norm(w)
        assert np.all(right | (out.image_probability < 0.6)), method


@pytest.mark.parametrize("method", ["tracker", "smoother", "ml"])
@pytest.mark.parametrize("choose_image", [True, False])
def test_every_array_of_the_estimate_is_read_only_for_good(method: str, choose_image: bool) -> None:
    rec, _ = _recording(n=120)
    e = estimate_rate(rec, method, use_gyro=False, choose_image=choose_image, progress=False)
    for name in (
        "t",
        "omega",
        "std",
        "omega_dot",
        "covariance",
        "flags",
        "residual",
        "gamma",
        "images",
        "image",
        "image_probability",
        "image_posterior",
        "image_rates",
    ):
        arr = getattr(e, name)
        assert not arr.flags.writeable, name
        with pytest.raises(ValueError):
            arr.setflags(write=True)
    # The estimate under the chosen image is the estimate.
    np.testing.assert_array_equal(e.image_rates[np.arange(e.n), e.image], e.omega)
    np.testing.assert_array_equal(e.std, np.sqrt(np.diagonal(e.covariance, axis1=1, axis2=2)))
