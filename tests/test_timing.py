"""The chips' sample-age model (gfimu.timing): exact sawtooth sampling of an analytic motion in
simulation, and the MIMU4444 recordings (exp_1 always; leave-one-out with ../shared)."""

from __future__ import annotations

import numpy as np
import pytest

import gfimu
from _mimu4444 import DATA, HAVE_SHARED, SHARED
from gfimu import timing
from gfimu.calibration import dynamic_phase
from gfimu.io.mimu4444 import IMU_POSITIONS

P = 1e-3
RATES = np.array([-2.546, -2.249, -0.333, -2.452, 0.828, -0.037, 1.120, -0.649])
PHASES = np.array([0.13, 0.35, 0.07, 0.56, 0.93, 0.76, 0.82, 0.63])


def _omega(t: np.ndarray) -> np.ndarray:
    w = np.zeros((t.size, 3))
    for i, (f, a) in enumerate([(0.7, 12.0), (2.3, 8.0), (5.1, 5.0), (11.0, 2.0), (23.0, 0.8)]):
        for ax in range(3):
            w[:, ax] += a * (1 + 0.3 * ax) * np.sin(2 * np.pi * f * t + 1.3 * i + 2.1 * ax)
    return w


def _force(t: np.ndarray) -> np.ndarray:
    """A specific force with content up to 57 Hz (folded at 62.5 Hz: its rate of change is far
    from what differencing the samples gives), m/s^2."""
    s = np.zeros((t.size, 3))
    s[:, 2] = 9.81
    for i, (f, a) in enumerate([(0.9, 6.0), (3.7, 4.0), (13.0, 2.0), (41.0, 1.5), (57.0, 1.0)]):
        for ax in range(3):
            s[:, ax] += a * np.cos(2 * np.pi * f * t + 0.7 * i + 1.9 * ax)
    return s


def _ages(t: np.ndarray) -> np.ndarray:
    return P * ((PHASES[None, :] + RATES[None, :] * t[:, None]) % 1.0)


def _recording(seconds: float = 40.0) -> gfimu.io.ArrayRecording:
    """Eight triads (accelerometer and gyro) sampled exactly at ``t - a_c(t)``."""
    t = np.arange(int(seconds * 62.5)) / 62.5
    ages = _ages(t)
    lay = gfimu.io.mimu4444_layout()
    gyro = np.empty((t.size, 24))
    accel = np.empty((t.size, 24))
    rng = np.random.default_rng(5)
    h = 1e-6
    for c in range(8):
        ts = t - ages[:, c]
        w = _omega(ts)
        wd = (_omega(ts + h) - _omega(ts - h)) / (2 * h)
        r = IMU_POSITIONS[c]
        s = _force(ts)
        f = s + np.cross(wd, r) + np.cross(w, np.cross(w, r))
        gyro[:, 3 * c : 3 * c + 3] = w + 0.01 * rng.standard_normal((t.size, 3))
        accel[:, 3 * c : 3 * c + 3] = f + 0.01 * rng.standard_normal((t.size, 3))
    clock = np.repeat(np.arange(8), 3)
    return gfimu.io.ArrayRecording(
        t=t, accel=accel, layout=lay, gyro=gyro, accel_clock=clock, gyro_clock=clock, fs=62.5
    )


def _age_rms(a: np.ndarray, b: np.ndarray) -> float:
    d = (a - b + P / 2) % P - P / 2
    return float(np.sqrt(np.mean(d**2)))


def test_the_model_is_the_sawtooth_equation():
    fit = timing.ClockFit(
        period=P,
        t0=1.0,
        rate=RATES,
        rate_std=np.zeros(8),
        phase=PHASES,
        phase_std=np.zeros(8),
        drift_t=np.array([0.0, 10.0]),
        drift=np.array([0.0, 0.2]),
        window_t=np.zeros(0),
        window_phase=np.zeros((0, 8)),
        residual=0.0,
        residual_without=1.0,
        records=0,
        source="gyros",
    )
    t = np.array([0.0, 2.5, 7.0, 30.0])
    drift = np.interp(t, [0.0, 10.0], [0.0, 0.2])
    want = P * ((PHASES[None] + RATES[None] * (t[:, None] - 1.0) + drift[:, None]) % 1.0)
    np.testing.assert_allclose(fit.ages(t), want, rtol=0, atol=1e-15)
    np.testing.assert_allclose(fit.rate_offset.sum(), 0.0, atol=1e-12)


def test_simulated_ages_are_recovered_from_the_gyros_and_from_the_accelerometers():
    rec = _recording()
    fit = timing.fit_gyro_clocks(rec)
    assert _age_rms(fit.ages(rec.t), _ages(rec.t)) < 0.05e-3
    np.testing.assert_allclose(fit.rate, RATES, atol=5e-3)
    # The accelerometers alone, with the rate offsets known and the common rate off by 0.04.
    off = RATES - RATES.mean()
    tracked = timing.track_clocks(rec, off, RATES.mean() + 0.04)
    assert tracked.source == "accelerometers"
    assert _age_rms(tracked.ages(rec.t), _ages(rec.t)) < 0.05e-3
    # With the ages the residuals drop; wrong phases and shuffled chips do not. (In this
    # simulation the accelerometers' residual is mostly the chips' ages times the rate of change
    # of W r, which the model leaves out; the real board's is the specific force's.)
    ages = tracked.ages(rec.t)
    rng = np.random.default_rng(1)
    for sensor, gain in (("accel", 0.97), ("gyro", 0.6)):
        with_, without = timing.residuals(rec, ages, sensor=sensor)
        wrong, _ = timing.residuals(rec, (ages + P * rng.random(8)) % P, sensor=sensor)
        shuffled, _ = timing.residuals(rec, ages[:, rng.permutation(8)], sensor=sensor)
        assert with_ < gain * min(wrong, shuffled), sensor
        if sensor == "gyro":
            assert with_ < gain * without and wrong > 0.9 * without and shuffled > 0.9 * without


def test_too_little_motion_is_a_clear_error():
    rec = _recording(4.0)
    with pytest.raises(gfimu.GfimuError, match="too little motion"):
        timing.fit_gyro_clocks(rec)
    still = gfimu.io.ArrayRecording(
        t=np.arange(2000) / 62.5,
        accel=np.tile(np.r_[0.0, 0.0, 9.81] @ np.eye(3), (2000, 8)),
        layout=gfimu.io.mimu4444_layout(),
        gyro=np.zeros((2000, 24)),
        accel_clock=np.repeat(np.arange(8), 3),
        gyro_clock=np.repeat(np.arange(8), 3),
    )
    with pytest.raises(gfimu.GfimuError, match="too little motion"):
        timing.fit_gyro_clocks(still)
    with pytest.raises(gfimu.GfimuError, match="rate_offset"):
        timing.track_clocks(_recording(), np.zeros(3), 0.0)
    no_clock = gfimu.io.ArrayRecording(t=rec.t, accel=rec.accel, layout=rec.layout)
    with pytest.raises(gfimu.GfimuError, match="accel_clock is None"):
        timing.track_clocks(no_clock, np.zeros(8), 0.0)


@pytest.fixture(scope="module")
def exp1(mimu4444_calibrated):
    rec, cal = mimu4444_calibrated(DATA / "exp_1.bin")
    return rec, cal, cal.apply(rec)


def test_exp_1_gyro_clocks_explain_the_disagreement(exp1, tmp_path):
    rec, cal, rc = exp1
    fit = cal.clocks
    assert fit is not None and fit.source == "gyros"
    # Rate offsets of a few tenths of a percent of the 1 ms period, to a few 1e-4 cycles/s.
    assert -3.0 < fit.rate.min() < -2.0 and 0.9 < fit.rate.max() < 1.5
    assert np.all(fit.rate_std < 1e-3)
    cal.to_file(tmp_path / "board.toml")
    back = gfimu.calibration.ArrayCalibration.from_file(tmp_path / "board.toml")
    np.testing.assert_array_equal(back.clock_rate, cal.clock_rate)
    assert back.clock_period == P and back.clocks is None
    span = dynamic_phase(rec)
    ages = rc.sample_age
    assert ages is not None and ages.shape == (rec.n, 8) and np.all((ages >= 0) & (ages < P))
    rng = np.random.default_rng(0)
    g_with, g_without = timing.residuals(rc, ages, sensor="gyro", span=span)
    a_with, a_without = timing.residuals(rc, ages, sensor="accel", span=span)
    assert 0.13 < g_without < 0.2 and g_with < 0.07  # rad/s per channel
    assert 1.1 < a_without < 1.5 and a_with < 0.76  # m/s^2 per channel
    for bad in ((ages + P * rng.random(8)) % P, ages[:, rng.permutation(8)]):
        assert timing.residuals(rc, bad, sensor="gyro", span=span)[0] > 0.9 * g_without
        assert timing.residuals(rc, bad, sensor="accel", span=span)[0] > 0.95 * a_without


@pytest.mark.skipif(not HAVE_SHARED, reason="../shared/data/mimu4444 not present")
def test_rate_offsets_are_the_boards_and_track_another_recording(exp1, mimu4444_calibrated):
    _, cal, _ = exp1
    rec, own = mimu4444_calibrated(SHARED / "exp_4.bin")
    assert own.clocks is not None
    # The offsets between the clocks agree to 0.005 cycles/s; the common rate moves more.
    off1 = cal.clock_rate - cal.clock_rate.mean()
    off4 = own.clock_rate - own.clock_rate.mean()
    assert np.abs(off1 - off4).max() < 5e-3
    # The phases of exp_4 from its accelerometers alone, the offsets from exp_1.
    a, b = dynamic_phase(rec)
    rc = own.apply(rec, timing=False)
    tracked = timing.track_clocks(rc, off1, float(cal.clock_rate.mean()), span=(a, b))
    assert _age_rms(tracked.ages(rec.t)[a:b], own.clocks.ages(rec.t)[a:b]) < 0.15e-3
    with_, without = timing.residuals(rc, tracked.ages(rec.t), sensor="accel", span=(a, b))
    assert with_ < 0.8 * without


def test_the_plot_of_the_fitted_ages(exp1, tmp_path):
    pytest.importorskip("matplotlib")
    from gfimu.plots import plot_clock_ages

    rec, cal, _ = exp1
    out = tmp_path / "ages.png"
    plot_clock_ages(cal.clocks, rec.t[dynamic_phase(rec)[0] :], path=out)
    assert out.stat().st_size > 10_000
