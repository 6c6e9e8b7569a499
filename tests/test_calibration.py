"""gfimu.calibration: static intervals, multi-position and dynamic self-calibration, priors,
applying a calibration, files, bad input. Simulated recordings with a known calibration
(tests/_simrec.py) are the reference."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import gfimu
from _simrec import G, in_gauge, simulate, truth
from gfimu.calibration import ArrayCalibration, calibrate, dynamic_phase, static_intervals
from gfimu.io.mimu4444 import IMU_POSITIONS, mimu4444_layout

NOMINAL_DIRS = np.tile(np.eye(3), (8, 1))


@pytest.fixture(scope="module")
def full():
    tr = truth(1)
    rec, iv = simulate(tr, 11)
    cal = calibrate(rec, intervals=iv)
    return tr, rec, iv, cal


@pytest.fixture(scope="module")
def per_imu(full):
    _, rec, iv, _ = full
    return calibrate(rec, intervals=iv, positions="group")


def _z(est: np.ndarray, want: np.ndarray, std: np.ndarray) -> np.ndarray:
    assert np.all(np.isfinite(std)) and np.all(std > 0)
    return np.abs(est - want) / std


@pytest.mark.parametrize("mode", ["channel", "group"])
def test_full_calibration_recovers_the_truth_within_fisher_std(full, per_imu, mode):
    tr = full[0]
    cal = full[3] if mode == "channel" else per_imu
    assert cal.summary["converged"]
    origin = "origin (per axis, 3 classes of channels)" if mode == "channel" else "origin"
    assert cal.summary["gauges"] == f"rotation, {origin}, scale (gyro)"
    g = in_gauge(tr, NOMINAL_DIRS, IMU_POSITIONS, NOMINAL_DIRS, per_axis=mode == "channel")
    pos = g.r if mode == "channel" else np.repeat(g.r, 3, axis=0)
    zs = {
        "accel bias": _z(cal.accel_bias, g.b, cal.accel_bias_std),
        "accel gain": _z(cal.accel_gain, g.gain, cal.accel_gain_std),
        "gyro bias": _z(cal.gyro_bias, g.bg, cal.gyro_bias_std),
        "gyro gain": _z(cal.gyro_gain, g.gyro_gain, cal.gyro_gain_std),
        "positions": _z(cal.accel_positions, pos, cal.accel_positions_std),
        "time offset": _z(cal.gyro_time_offset, np.full(24, g.tau), cal.gyro_time_offset_std),
    }
    dirs = g.k / g.gain[:, None]
    off = ~np.eye(3, dtype=bool)[np.arange(24) % 3]  # the misalignment components
    zs["accel directions"] = _z(cal.accel_directions[off], dirs[off], cal.accel_directions_std[off])
    gd = g.kg / g.gyro_gain[:, None]
    zs["gyro directions"] = _z(cal.gyro_directions[off], gd[off], cal.gyro_directions_std[off])
    for what, z in zs.items():
        assert z.max() < 5.0, f"{what}: largest error {z.max():.1f} std"
    # As a whole the normalised errors look standard normal (the Fisher std is not inflated).
    allz = np.concatenate([z.ravel() for z in zs.values()])
    assert 0.6 < np.sqrt(np.mean(allz**2)) < 1.4
    # Noise: static per-sample sd and the residual sd in motion.
    assert_allclose(cal.accel_noise_sd, 0.04, rtol=0.15)
    assert_allclose(cal.accel_dynamic_sd, 0.05, rtol=0.1)
    assert_allclose(cal.gyro_dynamic_sd, 0.005, rtol=0.1)
    assert all(v == "estimated" for vals in cal.status.values() for v in vals)


def _tangent(f: np.ndarray) -> np.ndarray:
    u = f / np.linalg.norm(f)
    e1 = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.6 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(u, e1)])


def test_static_only_matches_an_independent_multi_position_fit():
    """Static intervals only: the ML multi-position calibration, against a dense Gauss-Newton
    written here (all sensing vectors, biases and gravity directions at once, minimum-norm
    steps across the rotation gauge), with the same weights (samples / sd^2: the noise
    variances are not re-estimated here)."""
    tr = truth(2)
    rec, iv = simulate(tr, 12, n_dynamic=0, orientations=10)
    cal = calibrate(rec, intervals=iv, variance_rounds=1)
    assert cal.summary["dynamic_samples"] == 0
    assert cal.status["position"] == ("nominal",) * 24
    assert cal.status["gyro_vector"] == ("nominal",) * 24
    assert cal.status["bias"] == ("estimated",) * 24
    means = np.array([rec.accel[a:b].mean(axis=0) for a, b in iv])
    sd = np.sqrt(
        sum(((rec.accel[a:b] - rec.accel[a:b].mean(axis=0)) ** 2).sum(axis=0) for a, b in iv)
        / sum(b - a - 1 for a, b in iv)
    )
    sw = np.sqrt(150) / sd  # sqrt of the weight of each interval mean
    n, m = 24, len(iv)
    k = NOMINAL_DIRS.copy()
    b = np.zeros(n)
    f = np.array([np.linalg.lstsq(k, y, rcond=None)[0] for y in means])
    f *= G / np.linalg.norm(f, axis=1, keepdims=True)
    for _ in range(100):
        jac = np.zeros((m * n, 4 * n + 2 * m))
        res = np.zeros(m * n)
        bases = [_tangent(fm) for fm in f]
        for mi in range(m):
            for j in range(n):
                r = mi * n + j
                res[r] = sw[j] * (means[mi, j] - k[j] @ f[mi] - b[j])
                jac[r, 4 * j : 4 * j + 3] = sw[j] * f[mi]
                jac[r, 4 * j + 3] = sw[j]
                jac[r, 4 * n + 2 * mi : 4 * n + 2 * mi + 2] = sw[j] * (k[j] @ bases[mi])
        step = np.linalg.lstsq(jac, res, rcond=None)[0]
        k += step[: 4 * n].reshape(n, 4)[:, :3]
        b += step[: 4 * n].reshape(n, 4)[:, 3]
        for mi in range(m):
            fm = f[mi] + bases[mi] @ step[4 * n + 2 * mi : 4 * n + 2 * mi + 2]
            f[mi] = G * fm / np.linalg.norm(fm)
        if np.abs(step).max() < 1e-13:
            break
    assert_allclose(cal.accel_bias, b, atol=1e-9)
    assert_allclose(cal.accel_gain, np.linalg.norm(k, axis=1), atol=1e-10)
    # Directions agree up to the common rotation: compare the Gram matrix.
    kc = cal.accel_directions * cal.accel_gain[:, None]
    assert_allclose(kc @ kc.T, k @ k.T, atol=1e-9)
    # The gyro bias at rest is the weighted mean over the intervals.
    assert_allclose(cal.gyro_bias, np.mean([rec.gyro[a:b].mean(axis=0) for a, b in iv], axis=0), atol=1e-12)


def test_prior_supplies_what_a_static_recording_cannot_determine(full):
    tr, _, _, cal_a = full
    tr_b = dataclasses.replace(tr, b=tr.b + 0.05 * np.random.default_rng(5).standard_normal(24))
    rec_b, iv_b = simulate(tr_b, 13)
    hidden = rec_b.with_gyro_hidden(iv_b[-1][1], None)
    cal_b = calibrate(hidden, prior=cal_a, intervals=iv_b)
    assert cal_b.summary["dynamic_samples"] == 0
    assert cal_b.status["position"] == ("from prior",) * 24
    assert cal_b.status["gyro_vector"] == ("from prior",) * 24
    assert cal_b.status["gyro_time_offset"] == ("from prior",) * 24
    assert_allclose(cal_b.accel_positions, cal_a.accel_positions)
    assert_allclose(cal_b.accel_positions_std, cal_a.accel_positions_std)
    assert_allclose(cal_b.gyro_gain, cal_a.gyro_gain)
    assert_allclose(cal_b.gyro_time_offset, cal_a.gyro_time_offset)
    # New biases from this recording's static phase, within their std of the truth.
    assert np.max(np.abs(cal_b.accel_bias - tr_b.b) / cal_b.accel_bias_std) < 5
    assert np.max(np.abs(cal_a.accel_bias - tr_b.b)) > 0.05  # the prior's would be wrong
    # The frame is the prior's: the re-estimated directions agree with the prior's.
    assert np.abs(cal_b.accel_directions - cal_a.accel_directions).max() < 2e-3
    text = str(cal_b)
    assert "taken from the prior" in text and "positions: all channels" in text


def test_saturated_gyros_and_missing_samples(full):
    tr = truth(3)
    rec, iv = simulate(tr, 14, gyro_range=9.0)
    sat = rec.gyro_saturated()
    assert sat.sum() > 1000
    acc = np.array(rec.accel)
    gy = np.array(rec.gyro)
    rng = np.random.default_rng(0)
    acc[rng.random(acc.shape) < 0.01] = np.nan
    gy[rng.random(gy.shape) < 0.01] = np.nan
    rec = dataclasses.replace(rec, accel=acc, gyro=gy)
    cal = calibrate(rec, intervals=iv)
    assert cal.summary["converged"]
    g = in_gauge(tr, NOMINAL_DIRS, IMU_POSITIONS, NOMINAL_DIRS, per_axis=True)
    assert _z(cal.accel_gain, g.gain, cal.accel_gain_std).max() < 5
    assert _z(cal.gyro_gain, g.gyro_gain, cal.gyro_gain_std).max() < 5
    assert _z(cal.accel_positions, g.r, cal.accel_positions_std).max() < 5


def test_static_intervals_are_found():
    rng = np.random.default_rng(3)
    fs = 62.5
    n = 3000
    rest = np.ones(n, dtype=bool)
    rest[700:900] = False
    rest[1800:2000] = False
    t = np.arange(n) / fs
    acc = np.tile([0.0, 0.0, G], (n, 1)) + 0.04 * rng.standard_normal((n, 3))
    gyr = 0.02 + 0.004 * rng.standard_normal((n, 3))
    moving = ~rest
    acc[moving, 0] += 4 * np.sin(9 * t[moving])
    gyr[moving, 2] += 3 * np.cos(7 * t[moving])
    lay = gfimu.Layout(np.zeros((3, 3)), np.eye(3))
    rec = gfimu.io.ArrayRecording(t=t, accel=acc, layout=lay, gyro=gyr, fs=fs)
    iv = static_intervals(rec)
    assert len(iv) == 3
    for a, b in iv:
        assert rest[a:b].all()
    covered = sum(b - a for a, b in iv)
    assert covered > 0.85 * rest.sum()
    assert dynamic_phase(rec, iv) in [(iv[0][1], iv[1][0]), (iv[1][1], iv[2][0])]
    # Without the gyros the accelerometers alone find the same rests.
    assert len(static_intervals(rec, use_gyro=False)) == 3
    # A missing stretch is no rest, and NaN never crashes.
    acc2 = acc.copy()
    acc2[100:300] = np.nan
    gyr2 = gyr.copy()
    gyr2[100:300] = np.nan
    iv2 = static_intervals(dataclasses.replace(rec, accel=acc2, gyro=gyr2))
    assert all(not (a < 300 and b > 100 + 20) for a, b in iv2)


def test_apply_corrects_every_channel(full):
    _, rec, _, cal = full
    acc = np.array(rec.accel)
    acc[5, 3] = np.nan
    rec = dataclasses.replace(rec, accel=acc)
    out = cal.apply(rec)
    assert_allclose(out.accel, (acc - cal.accel_bias) / cal.accel_gain, equal_nan=True, rtol=0, atol=0)
    assert np.isnan(out.accel[5, 3])
    assert_allclose(out.layout.positions, cal.accel_positions)
    assert_allclose(out.layout.directions, cal.accel_directions, atol=1e-12)
    assert out.layout.names == rec.layout.names
    assert_allclose(out.gyro_directions, cal.gyro_directions, atol=1e-12)
    # The gyro stream resampled at t + offset: compare with np.interp of the corrected gyro.
    g = (rec.gyro - cal.gyro_bias) / cal.gyro_gain
    for c in (0, 13):
        want = np.interp(rec.t + cal.gyro_time_offset[c], rec.t, g[:, c])
        inside = (rec.t + cal.gyro_time_offset[c] >= rec.t[0]) & (
            rec.t + cal.gyro_time_offset[c] <= rec.t[-1]
        )
        assert_allclose(out.gyro[inside, c], want[inside], rtol=1e-12, atol=1e-12)
        assert np.all(np.isnan(out.gyro[~inside, c]))
    assert out.meta["calibration"]["source"] == rec.meta["source"]
    assert rec.accel is not out.accel and np.shares_memory(rec.accel, acc) is False


def test_apply_keeps_saturation():
    lay = gfimu.Layout(np.zeros((2, 3)), np.eye(3)[:2])
    t = np.arange(6) / 10.0
    acc = np.array([[1.0, 2.0], [10.0, -10.0], [3.0, 9.99], [-10.5, 0.0], [0.0, 0.0], [np.nan, 1.0]])
    gyr = np.array([[0.0, 0.0, 0.0]] * 6)
    gyr[2] = [5.0, -5.0, 1.0]
    rec = gfimu.io.ArrayRecording(t=t, accel=acc, layout=lay, accel_range=10.0, gyro=gyr, gyro_range=5.0)
    cal = ArrayCalibration(
        names=lay.names,
        accel_bias=[0.3, -0.2],
        accel_bias_std=[np.nan] * 2,
        accel_gain=[1.02, 0.97],
        accel_gain_std=[np.nan] * 2,
        accel_directions=np.eye(3)[:2],
        accel_directions_std=np.full((2, 3), np.nan),
        accel_positions=np.zeros((2, 3)),
        accel_positions_std=np.full((2, 3), np.nan),
        accel_noise_sd=[0.1, 0.1],
        accel_dynamic_sd=[np.nan] * 2,
        gyro_names=rec.gyro_names,
        gyro_bias=[0.01, 0.0, -0.01],
        gyro_bias_std=[np.nan] * 3,
        gyro_gain=[1.01, 1.0, 0.99],
        gyro_gain_std=[np.nan] * 3,
        gyro_directions=np.eye(3),
        gyro_directions_std=np.full((3, 3), np.nan),
        gyro_time_offset=[0.02, 0.0, -0.03],
        gyro_time_offset_std=[np.nan] * 3,
        gyro_noise_sd=[0.01] * 3,
        gyro_dynamic_sd=[np.nan] * 3,
    )
    out = cal.apply(rec)
    was = rec.accel_saturated()
    now = out.accel_saturated()
    assert np.all(now[was])  # every saturated sample is still saturated
    assert out.accel_range == pytest.approx(min((10 - 0.3) / 1.02, (10 - 0.2) / 0.97))
    assert out.gyro_range == pytest.approx(min((5 - 0.01) / 1.01, 5 / 1.0, (5 - 0.01) / 0.99))
    gs = out.gyro_saturated()
    assert gs[2, 0] and gs[2, 1]  # shifted by 0.2 samples / unshifted: still saturated
    # Next to a saturated sample the nearer sample as it is: row 1 is resampled 0.2 samples
    # later, so it keeps its own (unsaturated) value, not its saturated neighbour's.
    assert not gs[1, 0] and out.gyro[1, 0] == pytest.approx((0.0 - 0.01) / 1.01)
    assert np.isnan(out.accel[5, 0])


def _gyro_calibration(m: int, offset: float) -> ArrayCalibration:
    nan = [np.nan] * m
    return ArrayCalibration(
        names=("a0",),
        accel_bias=[0.0],
        accel_bias_std=[np.nan],
        accel_gain=[1.0],
        accel_gain_std=[np.nan],
        accel_directions=[[1.0, 0.0, 0.0]],
        accel_directions_std=np.full((1, 3), np.nan),
        accel_positions=np.zeros((1, 3)),
        accel_positions_std=np.full((1, 3), np.nan),
        accel_noise_sd=[0.1],
        accel_dynamic_sd=[np.nan],
        gyro_names=tuple(f"g{k}" for k in range(m)),
        gyro_bias=[0.0] * m,
        gyro_bias_std=nan,
        gyro_gain=[1.0] * m,
        gyro_gain_std=nan,
        gyro_directions=np.tile(np.eye(3), (m // 3, 1)),
        gyro_directions_std=np.full((m, 3), np.nan),
        gyro_time_offset=[offset] * m,
        gyro_time_offset_std=nan,
        gyro_noise_sd=[0.01] * m,
        gyro_dynamic_sd=nan,
    )


@pytest.mark.parametrize("offset", [-0.0015, 0.0015, -0.012, 0.012])
def test_apply_never_mixes_in_a_value_from_beyond_a_clip(offset):
    # A fast sine clipped at +-10 rad/s, sampled at 62.5 Hz, resampled by a fraction of a sample.
    t = np.arange(400) / 62.5
    w = 25.0 * np.sin(2 * np.pi * 3.1 * t)[:, None] * np.array([1.0, -0.7, 0.4])
    clip = 10.0
    g = np.clip(w, -clip, clip)
    lay = gfimu.Layout(np.zeros((1, 3)), [[1.0, 0.0, 0.0]])
    rec = gfimu.io.ArrayRecording(t=t, accel=np.zeros((t.size, 1)), layout=lay, gyro=g, gyro_range=clip)
    out = _gyro_calibration(3, offset).apply(rec)
    sat = rec.gyro_saturated()
    frac = (offset * 62.5) % 1.0  # where in the sample interval each instant falls
    step = int(np.floor(offset * 62.5))
    nearer = step + (1 if frac >= 0.5 else 0)
    for c in range(3):
        for k in range(2, t.size - 2):
            lo, hi = k + step, k + step + 1
            v = out.gyro[k, c]
            if sat[lo, c] or sat[hi, c]:
                assert v == g[k + nearer, c]  # the nearer sample exactly, saturated or not
            else:
                assert v == pytest.approx((1 - frac) * g[lo, c] + frac * g[hi, c])
    if abs(offset) * 62.5 < 0.5:
        # The nearer sample is the row's own: an unsaturated one moves by at most what the
        # signal does over the offset, a saturated one stays saturated.
        inside = np.isfinite(out.gyro)
        ok = ~sat & inside
        assert np.abs(out.gyro - g)[ok].max() <= 25.0 * 2 * np.pi * 3.1 * abs(offset) * (1 + 1e-9)
        assert np.all(out.gyro_saturated()[sat & inside])


def test_files_round_trip(full, tmp_path):
    cal = full[3]
    for suffix in (".toml", ".json"):
        p = tmp_path / f"board{suffix}"
        cal.to_file(p)
        back = ArrayCalibration.from_file(p)
        for f in dataclasses.fields(ArrayCalibration):
            if f.name in ("covariance", "parameter_names", "clocks"):  # kept in memory only
                continue
            a, b = getattr(cal, f.name), getattr(back, f.name)
            if isinstance(a, np.ndarray) or (isinstance(a, float) and np.isnan(a)):
                assert_allclose(b, a, rtol=0, atol=0, equal_nan=True, err_msg=f.name)
            elif f.name == "summary":
                assert set(a) == set(b)
            else:
                assert a == b, f.name
        assert str(back).split("\n\n", 1)[1] == str(cal).split("\n\n", 1)[1]  # the tables


def test_report_lists_every_parameter_with_its_std(full):
    cal = full[3]
    text = str(cal)
    for name in cal.names + cal.gyro_names:
        assert name in text
    assert text.count("±") > 24 * 8
    assert "every parameter was identifiable" in text
    assert repr(cal).startswith("ArrayCalibration(")


def test_covariance_is_consistent_with_the_reported_std(full):
    cal = full[3]
    names = cal.parameter_names
    cov = cal.covariance
    assert cov.shape == (len(names), len(names))
    i = names.index("imu3.ay.bias")
    assert math.isclose(math.sqrt(cov[i, i]), cal.accel_bias_std[7], rel_tol=1e-12)
    assert_allclose(cov, cov.T, atol=0)


# -- bad input -------------------------------------------------------------------------------------
def test_calibration_for_another_layout_is_refused(full):
    _, rec, _, cal = full
    small = gfimu.io.ArrayRecording(
        t=rec.t, accel=rec.accel[:, :12], layout=mimu4444_layout().select(range(12)), gyro=rec.gyro
    )
    with pytest.raises(gfimu.GfimuError, match=r"another layout.*24 accelerometer channels.*has 12"):
        cal.apply(small)
    with pytest.raises(gfimu.GfimuError, match="another layout"):
        calibrate(small, prior=cal)
    renamed = dataclasses.replace(
        rec, layout=gfimu.Layout(rec.layout.positions, rec.layout.directions, [f"c{k}" for k in range(24)])
    )
    with pytest.raises(gfimu.GfimuError, match=r"channel 0 is 'imu1\.ax'"):
        cal.apply(renamed)


def test_bad_options_and_inputs(full):
    _, rec, iv, _ = full
    with pytest.raises(gfimu.GfimuError, match="dynamic must be one of"):
        calibrate(rec, intervals=iv, dynamic="maybe")
    with pytest.raises(gfimu.GfimuError, match="gravity"):
        calibrate(rec, intervals=iv, gravity=-1)
    with pytest.raises(gfimu.GfimuError, match="intervals"):
        calibrate(rec, intervals=[(10, 5)])
    with pytest.raises(gfimu.GfimuError, match="rec must be"):
        calibrate("exp_1.bin")  # type: ignore[arg-type]
    with pytest.raises(gfimu.GfimuError, match="prior must be"):
        calibrate(rec, prior="board.toml")  # type: ignore[arg-type]
    # Nothing at rest and no gyros: nothing to calibrate from.
    moving = gfimu.io.ArrayRecording(t=rec.t[-500:], accel=rec.accel[-500:], layout=rec.layout)
    with pytest.raises(gfimu.GfimuError, match="no interval at rest and no usable dynamic phase"):
        calibrate(moving, intervals=[])
    with pytest.raises(gfimu.GfimuError, match="dynamic='on'"):
        calibrate(dataclasses.replace(rec, gyro=np.full(rec.gyro.shape, np.nan)), intervals=iv, dynamic="on")


def test_bad_calibration_files(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text('format = "gfimu-layout"\n')
    with pytest.raises(gfimu.GfimuError, match=r"x\.toml: format must be 'gfimu-calibration'"):
        ArrayCalibration.from_file(p)
    p.write_text("not = [toml")
    with pytest.raises(gfimu.GfimuError, match=r"x\.toml: not valid TOML"):
        ArrayCalibration.from_file(p)
    p.write_text('format = "gfimu-calibration"\nversion = 1\n[[accel]]\nname = "a"\nbias = "x"\n')
    with pytest.raises(gfimu.GfimuError, match=r"accel\[0\].bias: expected a number"):
        ArrayCalibration.from_file(p)
    p.write_text("a = " + "1" * 5000)  # an integer beyond Python's conversion limit
    with pytest.raises(gfimu.GfimuError, match=r"x\.toml: not valid TOML"):
        ArrayCalibration.from_file(p)
    p.write_text("a = " + "[" * 100_000)
    with pytest.raises(gfimu.GfimuError, match=r"x\.toml: not a calibration \(nested too deeply"):
        ArrayCalibration.from_file(p)
    with pytest.raises(gfimu.GfimuError, match=r"end in \.toml or \.json"):
        ArrayCalibration.from_file(tmp_path / "x.yaml")
    with pytest.raises(gfimu.GfimuError, match="cannot read"):
        ArrayCalibration.from_file(tmp_path / "missing.json")


@given(
    bias=st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    gain=st.lists(st.floats(0.9, 1.1), min_size=3, max_size=3),
    holes=st.lists(st.integers(0, 29), max_size=10),
)
def test_apply_is_the_affine_correction_and_keeps_nan(bias, gain, holes):
    lay = gfimu.Layout(np.zeros((3, 3)), np.eye(3))
    rng = np.random.default_rng(len(holes))
    acc = rng.standard_normal((10, 3)) * 5
    acc.ravel()[holes] = np.nan
    rec = gfimu.io.ArrayRecording(t=np.arange(10.0), accel=acc, layout=lay)
    nan3 = np.full((3, 3), np.nan)
    cal = ArrayCalibration(
        names=lay.names,
        accel_bias=bias,
        accel_bias_std=[np.nan] * 3,
        accel_gain=gain,
        accel_gain_std=[np.nan] * 3,
        accel_directions=np.eye(3),
        accel_directions_std=nan3,
        accel_positions=np.zeros((3, 3)),
        accel_positions_std=nan3,
        accel_noise_sd=[0.1] * 3,
        accel_dynamic_sd=[np.nan] * 3,
    )
    out = cal.apply(rec)
    assert np.array_equal(np.isnan(out.accel), np.isnan(acc))
    ok = ~np.isnan(acc)
    assert_allclose((out.accel * np.asarray(gain) + np.asarray(bias))[ok], acc[ok], atol=1e-12)


def test_a_calibration_without_gyros_leaves_them_alone():
    lay = gfimu.Layout(np.zeros((3, 3)), np.eye(3))
    rng = np.random.default_rng(1)
    rec = gfimu.io.ArrayRecording(
        t=np.arange(8.0), accel=rng.standard_normal((8, 3)), layout=lay, gyro=rng.standard_normal((8, 3))
    )
    nan3 = np.full((3, 3), np.nan)
    cal = ArrayCalibration(
        names=lay.names,
        accel_bias=[0.1, 0.2, 0.3],
        accel_bias_std=[np.nan] * 3,
        accel_gain=[1.0, 1.0, 1.0],
        accel_gain_std=[np.nan] * 3,
        accel_directions=np.eye(3),
        accel_directions_std=nan3,
        accel_positions=np.zeros((3, 3)),
        accel_positions_std=nan3,
        accel_noise_sd=[0.1] * 3,
        accel_dynamic_sd=[np.nan] * 3,
    )
    out = cal.apply(rec)
    assert np.array_equal(out.gyro, rec.gyro)
    assert_allclose(out.accel, rec.accel - [0.1, 0.2, 0.3])
    assert out.meta["calibration"]["gyro_time_offset_applied"] is False


@given(
    segments=st.lists(st.tuples(st.booleans(), st.integers(40, 400)), min_size=1, max_size=8),
    seed=st.integers(0, 10_000),
)
def test_detected_intervals_lie_at_rest(segments, seed):
    rng = np.random.default_rng(seed)
    fs = 62.5
    rest = np.concatenate([np.full(n, r) for r, n in segments] + [np.ones(400, dtype=bool)])
    n = rest.size
    t = np.arange(n) / fs
    acc = np.tile([0.0, 0.0, G], (n, 1)) + 0.04 * rng.standard_normal((n, 3))
    gyr = 0.01 + 0.004 * rng.standard_normal((n, 3))
    moving = ~rest
    acc[moving] += 3 * np.sin(5 * t[moving])[:, None]
    gyr[moving] += 2 * np.cos(4 * t[moving])[:, None]
    lay = gfimu.Layout(np.zeros((3, 3)), np.eye(3))
    rec = gfimu.io.ArrayRecording(t=t, accel=acc, layout=lay, gyro=gyr, fs=fs)
    iv = static_intervals(rec)
    assert iv == sorted(iv)
    for a, b in iv:
        assert 0 <= a < b <= n and b - a >= 2 * fs - 2 * round(0.25 * fs)
        assert rest[a:b].all()
    # the final 400 samples at rest (6.4 s) are always found
    assert any(b == n - round(0.25 * fs) for _, b in iv)


def test_an_array_without_gyros_is_calibrated_at_rest():
    tr = truth(4)
    rec, iv = simulate(tr, 15, n_dynamic=300)
    bare = gfimu.io.ArrayRecording(t=rec.t, accel=rec.accel, layout=rec.layout, meta={"source": "no gyros"})
    cal = calibrate(bare, intervals=iv)
    assert cal.n_gyro == 0 and cal.summary["dynamic_samples"] == 0
    assert cal.status["bias"] == ("estimated",) * 24 and cal.status["position"] == ("nominal",) * 24
    assert np.max(np.abs(cal.accel_bias - tr.b) / cal.accel_bias_std) < 5
    assert np.max(np.abs(cal.accel_gain - tr.gain) / cal.accel_gain_std) < 5
    assert "gyro" not in str(cal).split("\n\n")[1]
    out = cal.apply(bare)
    assert out.gyro is None


def test_too_few_orientations_are_reported_not_identifiable():
    """One triad in 8 orientations: 24 equations, 16 gravity unknowns, 9 parameters beyond the
    rotation gauge -- under-determined, so nothing is reported as estimated."""
    bias = np.array([0.1, -0.2, 0.3])
    acc, iv = [], []
    rng = np.random.default_rng(0)
    for m in range(8):
        a = m * 0.9
        f = np.array([np.cos(a), np.sin(a), 0.8 * np.cos(1.7 * a)])
        acc.append(9.81 * f / np.linalg.norm(f) + bias + 0.01 * rng.standard_normal((20, 3)))
        iv.append((20 * m, 20 * m + 20))
    lay = gfimu.Layout(np.zeros((3, 3)), np.eye(3))
    rec = gfimu.io.ArrayRecording(t=np.arange(160) / 10, accel=np.vstack(acc), layout=lay)
    cal = calibrate(rec, intervals=iv)
    assert cal.summary["null_directions"] >= 1
    assert set(cal.status["bias"]) == {"nominal"} and set(cal.status["vector"]) == {"nominal"}
    assert np.all(np.isnan(cal.accel_bias_std)) and np.all(np.isnan(cal.accel_gain_std))
    text = str(cal)
    assert "not identifiable from this recording:" in text
    assert "accelerometer biases: all channels (nominal values kept)" in text
    # Twelve orientations determine it.
    acc2, iv2 = list(acc), list(iv)
    for m in range(8, 12):
        a = m * 0.9
        f = np.array([np.cos(a), np.sin(a), 0.8 * np.cos(1.7 * a)])
        acc2.append(9.81 * f / np.linalg.norm(f) + bias + 0.01 * rng.standard_normal((20, 3)))
        iv2.append((20 * m, 20 * m + 20))
    rec2 = gfimu.io.ArrayRecording(t=np.arange(240) / 10, accel=np.vstack(acc2), layout=lay)
    cal2 = calibrate(rec2, intervals=iv2)
    assert set(cal2.status["bias"]) == {"estimated"}
    assert np.max(np.abs(cal2.accel_bias - bias) / cal2.accel_bias_std) < 5


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("direction", [0, 0, 0], r"accel_directions\[0\] must be a non-zero vector"),
        ("gain", 5e-324, "accel_gain must be between 1e-06 and 1e\\+06"),
        ("gain", 1e300, "accel_gain must be between"),
        ("gain", 0, "accel_gain must be positive"),
        ("bias", 10**400, r"accel\[0\]\.bias = 1e\+400 is beyond the range of a float"),
        ("bias", 1e400, "accel_bias must be finite"),
        ("status", [1, 2], r"accel\[0\]\.status: expected a table of strings"),
        ("status", {"bias": 3}, r"accel\[0\]\.status: expected a table of strings"),
        ("status", "x", r"accel\[0\]\.status: expected a table of strings"),
    ],
)
def test_bad_channel_fields_are_refused_naming_the_file(full, tmp_path, field, value, match):
    cal = full[3]
    d = cal.as_dict()
    d["accel"][0][field] = value
    with pytest.raises(gfimu.GfimuError, match=rf"^f: .*{match}"):
        ArrayCalibration.from_dict(d, source="f")


def test_a_status_of_some_channels_only_is_refused(full):
    d = full[3].as_dict()
    del d["accel"][1]["status"]
    with pytest.raises(gfimu.GfimuError, match=r"^f: status\.bias must be 24 strings"):
        ArrayCalibration.from_dict(d, source="f")


def test_huge_numbers_in_a_toml_calibration(full, tmp_path):
    p = tmp_path / "c.toml"
    text = full[3].as_toml()
    p.write_text(text.replace("gravity = ", "gravity = 1" + "0" * 400 + " # ", 1))
    with pytest.raises(gfimu.GfimuError, match=r"c\.toml: gravity = 1e\+400 is beyond the range"):
        ArrayCalibration.from_file(p)


def test_arguments_of_the_phase_functions_are_checked(full):
    _, rec, iv, _ = full
    with pytest.raises(gfimu.GfimuError, match=r"cal must be a gfimu\.calibration\.ArrayCalibration"):
        gfimu.calibration.report(None)  # type: ignore[arg-type]
    for kw, match in (
        ({"threshold": "abc"}, "threshold must be a number"),
        ({"threshold": np.array([3.0, 4.0])}, "threshold must be a number"),
        ({"window": 1e308}, r"window = 1e\+308 s is longer than the recording"),
        ({"window": "1"}, "window must be a number of seconds"),
        ({"min_duration": math.inf}, "min_duration must be a non-negative number of seconds"),
        ({"margin": -1.0}, "margin must be a non-negative"),
        ({"floor_quantile": None}, "floor_quantile must be a number"),
        ({"use_gyro": "no"}, "use_gyro must be True or False"),
    ):
        with pytest.raises(gfimu.GfimuError, match=match):
            static_intervals(rec, **kw)
    for bad, match in (
        ([(0, math.inf)], r"\(0, inf\) is not a non-empty range"),
        ([(0, 10.5)], r"\(0, 10.5\) is not a non-empty range"),
        ([(0, "x")], r"intervals\[0\] is \(0, 'x'\)"),
        (5, "intervals must be a sequence"),
        (np.broadcast_to([[0, 60]], (10**9, 2)), r"1000000000 intervals at rest in a recording of"),
    ):
        with pytest.raises(gfimu.GfimuError, match=match):
            calibrate(rec, intervals=bad)
        with pytest.raises(gfimu.GfimuError, match=match):
            dynamic_phase(rec, bad)
    with pytest.raises(gfimu.GfimuError, match="dynamic must be one of"):
        calibrate(rec, intervals=iv, dynamic=np.array(["on", "off"]))  # type: ignore[arg-type]
    assert calibrate(rec, intervals=np.asarray(iv), dynamic="off").n_accel == 24


def test_calibrations_and_recordings_pickle_and_copy(full):
    import copy
    import pickle

    _, rec, _, cal = full
    for other in (pickle.loads(pickle.dumps(cal)), copy.deepcopy(cal), copy.copy(cal)):
        assert other.as_dict() == cal.as_dict()
        assert other.parameter_names == cal.parameter_names
        np.testing.assert_array_equal(other.covariance, cal.covariance)
        assert dict(other.status) == dict(cal.status)
        out, want = other.apply(rec), cal.apply(rec)
        np.testing.assert_array_equal(out.accel, want.accel)
        np.testing.assert_array_equal(out.gyro, want.gyro)
