"""The content above the Nyquist frequency: the power-law fit, the extension past Nyquist
against closed forms, and the folded error of the ML estimate."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gfimu
from gfimu.folding import Rolloff, extend_past_nyquist, fit_rolloff, folded_error
from gfimu.io.mimu4444 import IMU_POSITIONS

FS = 62.5


def power_law_signal(n: int, fs: float, amplitude: float, exponent: float, seed: int) -> np.ndarray:
    """(n, 3) with the one-sided PSD (summed over the columns) amplitude f^-exponent, random phases."""
    f = np.fft.rfftfreq(n, 1 / fs)
    rng = np.random.default_rng(seed)
    s = np.zeros((f.size, 3), complex)
    psd = np.zeros_like(f)
    psd[1:] = amplitude * f[1:] ** -exponent
    s[1:] = np.sqrt(psd[1:, None] / 3 * fs * n / 2) * np.exp(1j * rng.uniform(0, 2 * np.pi, (f.size - 1, 3)))
    return np.fft.irfft(s, n=n, axis=0)


@settings(max_examples=20, deadline=None)
@given(st.floats(0.5, 4.0), st.floats(0.1, 100.0), st.integers(0, 1000))
def test_the_rolloff_of_a_power_law_is_recovered(exponent, amplitude, seed):
    x = power_law_signal(8192, FS, amplitude, exponent, seed)
    r = fit_rolloff(x, FS, (8.0, 25.0))
    assert abs(r.exponent - exponent) < 0.15
    assert abs(np.log(r.amplitude / amplitude)) < 0.5


@pytest.mark.parametrize("exponent", [1.0, 2.0, 3.0])
def test_the_extension_holds_the_known_share_above_nyquist(exponent):
    n, factor, f_max = 4096, 16, 260.0
    roll = Rolloff(amplitude=5.0, exponent=exponent, band=(8.0, 25.0))
    x = power_law_signal(n, FS, roll.amplitude, exponent, 1)
    xh = extend_past_nyquist(x, FS, factor, roll, f_max, np.random.default_rng(2))
    # Closed form: the power in [fs/2, f_max] of A f^-p against the in-band power of x.
    p = exponent
    above = roll.amplitude * (
        (f_max ** (1 - p) - (FS / 2) ** (1 - p)) / (1 - p) if p != 1 else np.log(f_max / (FS / 2))
    )
    below = np.sum(np.var(x, axis=0))
    expected = np.sqrt(above / (above + below))
    spec = np.fft.rfft(xh - xh.mean(axis=0), axis=0)
    fr = np.fft.rfftfreq(xh.shape[0], 1 / (factor * FS))
    pw = np.sum(np.abs(spec) ** 2, axis=1)
    share = np.sqrt(pw[fr >= FS / 2].sum() / pw.sum())
    assert share == pytest.approx(expected, rel=0.03)
    # Without the extension: the band-limited interpolation, which decimates back to x.
    plain = extend_past_nyquist(x, FS, factor, None, f_max, np.random.default_rng(2))
    np.testing.assert_allclose(plain[::factor], x, atol=1e-12 * np.abs(x).max())
    # A tone below Nyquist (periodic over the record) is interpolated exactly.
    t = np.arange(n) / FS
    f0 = 655 * FS / n  # about 10 Hz
    tone = np.sin(2 * np.pi * f0 * t)[:, None] * np.ones(3)
    th = np.arange(n * factor) / (factor * FS)
    up = extend_past_nyquist(tone, FS, factor, None, f_max, np.random.default_rng(0))
    np.testing.assert_allclose(up[:, 0], np.sin(2 * np.pi * f0 * th), atol=1e-9)


def _motion(n: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) / FS
    w = np.stack(
        [8 + 6 * np.sin(2 * np.pi * 1.1 * t), -5 + 5 * np.cos(2 * np.pi * 0.7 * t), 25 + 4 * np.sin(t)], 1
    )
    w = w + power_law_signal(n, FS, 20.0, 2.0, 5)
    f = (
        np.array([0, 0, -9.8])
        + 15 * np.sin(2 * np.pi * 3 * t)[:, None]
        + power_law_signal(n, FS, 200.0, 2.0, 6)
    )
    return w, f


def test_the_folded_error_is_zero_without_content_past_nyquist_and_grows_with_it():
    lay = gfimu.Layout(np.repeat(IMU_POSITIONS, 3, axis=0), np.tile(np.eye(3), (8, 1)))
    n = 512
    w, f = _motion(n)
    clock = np.repeat(np.arange(8), 3)
    ages = 1e-3 * np.mod(np.linspace(0, 1, 8) + np.arange(n)[:, None] / FS * 1.7, 1.0)
    none = folded_error(lay, w, f, FS, 0.04, ages=ages, clock=clock, f_max=FS / 2 - 1, factor=16)
    assert none.folded == 0.0 and none.error_with == none.error_without
    some = folded_error(lay, w, f, FS, 0.04, ages=ages, clock=clock, factor=16)
    assert some.above_nyquist > 0.01
    assert some.error_with > some.error_without
    assert some.folded == pytest.approx(np.sqrt(some.error_with**2 - some.error_without**2))


def test_bad_input_is_named():
    lay = gfimu.Layout(np.repeat(IMU_POSITIONS, 3, axis=0), np.tile(np.eye(3), (8, 1)))
    w, f = _motion(256)
    with pytest.raises(gfimu.GfimuError, match="omega and f"):
        folded_error(lay, w[:, :2], f, FS, 0.04)
    bad = w.copy()
    bad[3, 1] = np.nan
    with pytest.raises(gfimu.GfimuError, match="omega and f"):
        folded_error(lay, bad, f, FS, 0.04)
    with pytest.raises(gfimu.GfimuError, match="band"):
        fit_rolloff(w, FS, (10.0, 40.0))
    with pytest.raises(gfimu.GfimuError, match="ages"):
        folded_error(lay, w, f, FS, 0.04, ages=np.zeros((5, 8)), clock=np.zeros(24, int))
