"""Calibration of the real MIMU4444 recordings: the shipped exp_1 always, the other five when
../shared/data/mimu4444 is present."""

from __future__ import annotations

import dataclasses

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
def exp1(mimu4444_calibrated):
    return mimu4444_calibrated(DATA / "exp_1.bin")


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
def test_the_six_recordings_agree(exp1, mimu4444_calibrated):
    _, c1 = exp1
    for k in range(2, 7):
        _, cal = mimu4444_calibrated(SHARED / f"exp_{k}.bin")
        s = cal.summary
        assert s["converged"], k
        assert s["static_rms"] < 1e-2, k
        # The board's constants agree across recordings (turn-on biases do not).
        assert np.abs(cal.accel_positions - c1.accel_positions).max() < 1e-3, k
        assert np.abs(cal.accel_gain - c1.accel_gain).max() < 2e-3, k
        assert np.abs(cal.gyro_gain - c1.gyro_gain).max() < 1e-2, k
        assert np.abs(cal.gyro_time_offset - c1.gyro_time_offset).max() < 2e-4, k


@pytest.mark.skipif(not HAVE_SHARED, reason="../shared/data/mimu4444 not present")
def test_prior_for_a_recording_whose_dynamic_gyros_are_hidden(exp1, mimu4444_calibrated):
    _, c1 = exp1
    rec, full = mimu4444_calibrated(SHARED / "exp_2.bin")
    a, _ = gfimu.calibration.dynamic_phase(rec)
    hidden = rec.with_gyro_hidden(a, None)
    cal = calibrate(hidden, prior=c1)
    assert cal.summary["dynamic_samples"] == 0
    assert set(cal.status["position"]) == {"from prior"}
    assert set(cal.status["gyro_vector"]) == {"from prior"}
    assert set(cal.status["bias"]) == {"estimated"}
    assert_allclose(cal.accel_positions, c1.accel_positions)
    # The chip clocks: the board's rate offsets from the prior, the phases tracked from the
    # accelerometers of the dynamic phase (its gyros hidden).
    assert cal.clocks is not None and cal.clocks.source == "accelerometers"
    # Each chip's rate is refitted to the recording (the offsets move by up to 0.02 cycles/s
    # between recordings, whole cycles of the sawtooth over a minute).
    offsets = cal.clock_rate - cal.clock_rate.mean()
    assert_allclose(offsets, c1.clock_rate - c1.clock_rate.mean(), atol=0.02)
    assert full.clocks is not None and full.clocks.source == "gyros"
    # The ages tracked from the accelerometers alone are those the gyros of the same motion say,
    # to a few hundredths of the 1 ms period (here 0.057 ms RMS; uniform ages on the circle would
    # differ by 0.29 ms, and a chip given another's by more than 0.2 ms).
    t = np.asarray(rec.t)
    tracked, from_gyros = cal.clocks.ages(t)[a:], full.clocks.ages(t)[a:]
    d = (tracked - from_gyros + 0.5e-3) % 1e-3 - 0.5e-3
    assert float(np.sqrt(np.mean(d**2))) < 0.1e-3
    shuffled = (np.roll(tracked, 3, axis=1) - from_gyros + 0.5e-3) % 1e-3 - 0.5e-3
    assert float(np.sqrt(np.mean(shuffled**2))) > 0.2e-3

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(x**2)))

    # Biases of this recording from its static phase alone: those of its own full calibration,
    # not the prior's turn-on biases.
    assert rms(cal.accel_bias - full.accel_bias) < 0.1 * rms(c1.accel_bias - full.accel_bias)
    assert rms(cal.gyro_bias - full.gyro_bias) < 0.1 * rms(c1.gyro_bias - full.gyro_bias)


def _readme_block(text: str, heading: str) -> str:
    at = text.index(heading)
    start = text.index("```python", at) + len("```python")
    return text[start : text.index("```", start)].replace("data/mimu4444/exp_1.bin", str(DATA / "exp_1.bin"))


def test_the_readme_calibration_and_rate_examples_run(tmp_path, monkeypatch, capsys):
    text = (DATA.parents[1] / "README.md").read_text(encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    code = _readme_block(text, "## Real arrays: recordings and calibration")
    exec(compile(code, "README.md", "exec"), namespace)
    assert (tmp_path / "board.toml").exists()
    assert "imu8.gz" in capsys.readouterr().out
    assert namespace["rec_c"].layout.names == namespace["rec"].layout.names
    # The next block goes on from the calibration, as written: the calibrated recording carries
    # the noise the filter needs.
    code = _readme_block(text, "## Real data: the rate through gyro saturation")
    exec(compile(code, "README.md", "exec"), namespace)
    est, cal = namespace["est"], namespace["cal"]
    assert est.omega.shape == (namespace["rec"].n, 3)
    assert_allclose(namespace["rec"].meta["accel_noise_sd"], cal.accel_noise_sd)
    assert_allclose(namespace["rec"].meta["gyro_dynamic_sd"], cal.gyro_dynamic_sd)
    moving = np.linalg.norm(est.omega, axis=1) > 10
    g = namespace["rec"].gyro.reshape(-1, 8, 3).mean(axis=1)
    ok = moving & np.all(np.abs(namespace["rec"].gyro) < 30, axis=1)
    err = np.linalg.norm(est.omega[ok] - g[ok], axis=1) / np.linalg.norm(g[ok], axis=1)
    assert ok.sum() > 1000 and np.sqrt(np.mean(err**2)) < 0.1  # fused with the gyros: close to them


@pytest.mark.skipif(not HAVE_SHARED, reason="../shared/data/mimu4444 not present")
def test_apply_next_to_saturated_gyros_on_exp_2():
    # The calibrated gyros are resampled by the ~1.5 ms gyro delay; next to a saturated sample
    # (as recorded at 34.9 rad/s, or clipped at 10 rad/s) an unsaturated one keeps its own value
    # (corrected), never its saturated neighbour's.
    rec = read_mimu4444(SHARED / "exp_2.bin")
    cal = calibrate(rec, dynamic="on")
    clipped = dataclasses.replace(rec, gyro=np.clip(rec.gyro, -10, 10), gyro_range=10.0)
    for r in (rec, clipped):
        sat = r.gyro_saturated()
        out = cal.apply(r)
        ok = ~sat & np.isfinite(out.gyro)
        # the neighbour each sample is interpolated with: the previous one for a negative delay
        side = np.where(cal.gyro_time_offset < 0, 1, -1)
        beside = np.stack([np.roll(sat[:, c], side[c]) for c in range(r.n_gyro)], axis=1)
        next_to_sat = ok & beside
        assert next_to_sat.sum() > 1000
        corrected = (r.gyro - cal.gyro_bias) / cal.gyro_gain
        assert np.abs(out.gyro - corrected)[next_to_sat].max() < 1e-12
        assert np.abs(out.gyro - r.gyro)[ok].max() < 3.0
        assert np.all(out.gyro_saturated()[sat & np.isfinite(out.gyro)])
