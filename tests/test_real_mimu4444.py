"""Calibration of the real MIMU4444 recordings: the shipped exp_1 always, the other five when
../shared/data/mimu4444 is present."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import gfimu
from _mimu4444 import DATA, HAVE_SHARED, SHARED
from gfimu.calibration import ArrayCalibration, calibrate, static_intervals
from gfimu.io import read_mimu4444
from gfimu.io.mimu4444 import IMU_POSITIONS

NOMINAL = np.repeat(IMU_POSITIONS, 3, axis=0)


@pytest.fixture(scope="module")
def exp1():
    rec = read_mimu4444(DATA / "exp_1.bin")
    return rec, calibrate(rec)


def test_intervals_at_rest_of_exp_1(exp1):
    rec, cal = exp1
    iv = static_intervals(rec)
    assert 20 <= len(iv) <= 22  # 20 orientations; one is interrupted by a knock at 7.5 s
    assert all(b - a >= 125 for a, b in iv)
    a, b = gfimu.calibration.dynamic_phase(rec, iv)
    assert 490 < rec.t[a] < 500 and rec.t[b - 1] > 590
    assert rec.static_phase().n == a and rec.dynamic_phase().n == b - a
    assert cal.summary["intervals"] == len(iv)


def test_exp_1_calibration(exp1):
    _, cal = exp1
    s = cal.summary
    assert s["converged"] and s["null_directions"] == 0
    assert s["dynamic_samples"] > 8000
    assert all(v == "estimated" for vals in cal.status.values() for v in vals)
    assert s["static_rms"] < 5e-3  # m/s^2 over 21 x 24 interval means
    assert 0.5 < s["dynamic_rms"] < 3.0  # the accelerometers in motion are far noisier than at rest
    for arr in (
        cal.accel_bias_std,
        cal.accel_gain_std,
        cal.accel_positions_std,
        cal.gyro_gain_std,
        cal.gyro_time_offset_std,
    ):
        assert np.all(np.isfinite(arr)) and np.all(arr > 0)
    assert np.abs(cal.accel_bias).max() < 1.0
    assert np.abs(cal.accel_gain - 1).max() < 0.01
    assert np.abs(cal.gyro_gain - 1).max() < 0.03
    misalignment = np.arccos(
        np.clip(np.sum(cal.accel_directions * np.tile(np.eye(3), (8, 1)), axis=1), -1, 1)
    )
    assert misalignment.max() < 0.02  # rad
    # One position per channel: within 1.5 mm of the IMU's nominal position, each to 0.2 mm.
    assert np.abs(cal.accel_positions - NOMINAL).max() < 1.5e-3
    assert cal.accel_positions_std.max() < 2e-4
    # The gyro stream leads the accelerometers by 1 to 2 ms, far beyond its std.
    tau = cal.gyro_time_offset
    assert np.all((-2e-3 < tau) & (tau < -1e-3))
    assert np.all(np.abs(tau) > 20 * cal.gyro_time_offset_std)
    assert_allclose(cal.accel_noise_sd, 0.035, rtol=0.5, atol=0.1)


def test_exp_1_applied(exp1, tmp_path):
    rec, cal = exp1
    out = cal.apply(rec)
    for a, b in static_intervals(rec):
        f = np.nanmean(out.accel[a:b], axis=0)
        # the calibrated channels see one gravity vector of magnitude `gravity`
        k = out.layout.directions
        g = np.linalg.lstsq(k, f, rcond=None)[0]
        assert abs(np.linalg.norm(g) - cal.gravity) < 0.02
        assert np.abs(k @ g - f).max() < 0.15
        assert np.abs(np.nanmean(out.gyro[a:b], axis=0)).max() < 0.01
    assert out.gyro_saturated().sum() >= rec.gyro_saturated().sum()
    cal.to_file(tmp_path / "board.toml")
    back = ArrayCalibration.from_file(tmp_path / "board.toml")
    assert_allclose(back.accel_positions, cal.accel_positions, rtol=0, atol=0)


@pytest.mark.skipif(not HAVE_SHARED, reason="../shared/data/mimu4444 not present")
def test_the_six_recordings_agree(exp1):
    _, c1 = exp1
    for k in range(2, 7):
        rec = read_mimu4444(SHARED / f"exp_{k}.bin")
        cal = calibrate(rec)
        s = cal.summary
        assert s["converged"], k
        assert s["static_rms"] < 1e-2, k
        # The board's constants agree across recordings (turn-on biases do not).
        assert np.abs(cal.accel_positions - c1.accel_positions).max() < 1e-3, k
        assert np.abs(cal.accel_gain - c1.accel_gain).max() < 2e-3, k
        assert np.abs(cal.gyro_gain - c1.gyro_gain).max() < 1e-2, k
        assert np.abs(cal.gyro_time_offset - c1.gyro_time_offset).max() < 2e-4, k


@pytest.mark.skipif(not HAVE_SHARED, reason="../shared/data/mimu4444 not present")
def test_prior_for_a_recording_whose_dynamic_gyros_are_hidden(exp1):
    _, c1 = exp1
    rec = read_mimu4444(SHARED / "exp_2.bin")
    a, _ = gfimu.calibration.dynamic_phase(rec)
    hidden = rec.with_gyro_hidden(a, None)
    cal = calibrate(hidden, prior=c1)
    assert cal.summary["dynamic_samples"] == 0
    assert set(cal.status["position"]) == {"from prior"}
    assert set(cal.status["gyro_vector"]) == {"from prior"}
    assert set(cal.status["bias"]) == {"estimated"}
    assert_allclose(cal.accel_positions, c1.accel_positions)
    full = calibrate(rec)

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(x**2)))

    # Biases of this recording from its static phase alone: those of its own full calibration,
    # not the prior's turn-on biases.
    assert rms(cal.accel_bias - full.accel_bias) < 0.1 * rms(c1.accel_bias - full.accel_bias)
    assert rms(cal.gyro_bias - full.gyro_bias) < 0.1 * rms(c1.gyro_bias - full.gyro_bias)


def test_the_readme_calibration_example_runs(tmp_path, monkeypatch, capsys):
    text = (DATA.parents[1] / "README.md").read_text(encoding="utf-8")
    at = text.index("## Real arrays: recordings and calibration")
    start = text.index("```python", at) + len("```python")
    code = text[start : text.index("```", start)].replace("data/mimu4444/exp_1.bin", str(DATA / "exp_1.bin"))
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert (tmp_path / "board.toml").exists()
    assert "imu8.gz" in capsys.readouterr().out
    assert namespace["rec_c"].layout.names == namespace["rec"].layout.names
