"""Fault isolation where the layout's redundancy promises it, and no absurd estimate flagged valid
after a finite glitch of any size, with either integration.

Every case is checked against the simulator's exact truth and the fault-free run of the same data.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gfimu
from gfimu.ekf import FLAG_REINIT

RBA500 = gfimu.AccelNoise.rba500(include_bias=False)
W = np.array([3.0, -4.0, 5.0])
FS = 1000.0
ONSET = 1000


def _spin(lay: gfimu.Layout, w: np.ndarray = W, duration: float = 3.0, seed: int = 1):
    rate = float(np.linalg.norm(w))
    return gfimu.simulate(
        lay, gfimu.trajectories.spin(rate, w / rate), fs=FS, duration=duration, noise=RBA500, seed=seed
    )


def _rms(omega: np.ndarray, w: np.ndarray, start: int) -> float:
    return float(np.sqrt(np.mean((omega[start:] - w) ** 2)))


@pytest.fixture(scope="module")
def tan2001_spin():
    lay = gfimu.presets.get("tan2001", l=1.0)
    sim = _spin(lay)
    clean = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, W + 0.1, p0=0.01).run(sim.y)
    return lay, sim, _rms(clean.omega, W, ONSET + 1000)


def test_tan2001_promises_isolation_of_every_channel():
    lay = gfimu.presets.get("tan2001", l=1.0)
    assert len(gfimu.analyze(lay).isolable) == lay.n


@pytest.mark.parametrize("kind", ["bias", "stuck"])
@pytest.mark.parametrize("channel", range(9))
def test_tan2001_isolates_a_faulty_channel(tan2001_spin, kind, channel):
    """A bias of 10 white-noise sds, or a channel stuck at its value at the onset (gravity
    turns in the spinning body, so a stuck channel is off by up to 1 g): excluded on >= 90 % of
    the samples from 1 s after the onset, and the error back to within 3x the clean run's."""
    lay, sim, clean = tan2001_spin
    y = np.array(sim.y)
    if kind == "bias":
        y[ONSET:, channel] += 10.0 * sim.accel_sd[channel]
    else:
        y[ONSET:, channel] = y[ONSET, channel]
    out = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, W + 0.1, p0=0.01).run(y)
    assert out.excluded[ONSET + 1000 :, channel].mean() >= 0.9
    assert _rms(out.omega, W, ONSET + 1000) <= 3.0 * clean


def _isolable_cases():
    cases = []
    for name, l in [("tan2001", 1.0), ("edwan2011", 0.05), ("padgaonkar1975", 0.1)]:
        lay = gfimu.presets.get(name, l=l)
        names = gfimu.analyze(lay).isolable
        for channel in (0, lay.n // 2, lay.n - 1):
            if lay.names[channel] in names:
                cases.append((name, l, channel))
    return cases


@settings(deadline=None, max_examples=12)
@given(
    case=st.sampled_from(_isolable_cases()),
    kind=st.sampled_from(["bias", "stuck"]),
    sign=st.sampled_from([1, -1]),
)
def test_isolable_channels_are_isolated_on_every_layout(case, kind, sign):
    name, l, channel = case
    lay = gfimu.presets.get(name, l=l)
    sim = _spin(lay, duration=2.5, seed=2)
    clean = _rms(
        gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, W + 0.1, p0=0.01).run(sim.y).omega,
        W,
        ONSET + 1000,
    )
    y = np.array(sim.y)
    if kind == "bias":
        y[ONSET:, channel] += sign * 10.0 * sim.accel_sd[channel]
    else:
        y[ONSET:, channel] = y[ONSET, channel]
    out = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, W + 0.1, p0=0.01).run(y)
    assert out.excluded[ONSET + 1000 :, channel].mean() >= 0.9
    assert _rms(out.omega, W, ONSET + 1000) <= 3.0 * clean


@pytest.fixture(scope="module")
def edwan_fast_spin():
    lay = gfimu.presets.get("edwan2011", l=0.05)
    w = np.array([10.0, 0.0, 0.0])
    return lay, w, _spin(lay, w, duration=1.5, seed=0)


def test_a_huge_glitch_on_a_tangential_channel_is_not_a_valid_estimate(edwan_fast_spin):
    """y = 1e14 on one channel drove the trapezoid's prior to |w| ~ 1e11 and its NIS cancelled to
    0: the sample was valid with P ~ 1e-26."""
    lay, w, sim = edwan_fast_spin
    y = np.array(sim.y)
    y[1000, 7] = 1e14
    out = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, w, p0=0.01).run(y)
    assert np.abs(out.omega[out.valid]).max() < 10.0 * np.linalg.norm(w)
    assert np.abs(out.omega[-1] - w).max() < 0.01
    ekf = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, w, p0=0.01)
    ekf.run(sim.y[:1000])
    s = ekf.step(y[1000])
    assert not s.valid or np.abs(s.omega).max() < 10.0 * np.linalg.norm(w)


@settings(deadline=None, max_examples=30)
@given(channel=st.integers(0, 11), exponent=st.integers(3, 20), sign=st.sampled_from([1.0, -1.0]))
def test_no_valid_sample_is_absurd_after_a_finite_glitch(edwan_fast_spin, channel, exponent, sign):
    lay, w, sim = edwan_fast_spin
    y = np.array(sim.y)
    y[1000, channel] = sign * 10.0**exponent
    out = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, w, p0=0.01).run(y)
    speed = np.linalg.norm(out.omega, axis=1)
    assert not (out.valid & (speed > 10.0 * np.linalg.norm(w))).any()
    assert not out.flags[1000] & FLAG_REINIT, "re-initialised on the glitch (reinit_after is 20)"
    assert np.abs(out.omega[-1] - w).max() < 0.01


@pytest.mark.parametrize("value", [1e3, 1e6, 1e10, -1e10, 1e12])
def test_a_glitch_on_a_tangential_pair_channel_excludes_it(value):
    """+z:y (10) and +y:z (8) alone measure wdot_x: a glitch on one excludes both, never only
    the other."""
    lay = gfimu.presets.get("edwan2011", l=0.05)
    sim = _spin(lay, duration=1.2)
    y = np.array(sim.y)
    y[1000, 10] = value
    out = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, W + 0.1, p0=0.01).run(y)
    assert out.excluded[1000, 10]
    assert set(np.flatnonzero(out.excluded[1000])) <= {8, 10}


@pytest.mark.parametrize("integration", ["euler", "trapezoid"])
@pytest.mark.parametrize("channel", [4, 6, 7])
@pytest.mark.parametrize("value", [3e3, -3e3])
def test_one_glitch_never_fails_for_good(integration, channel, value):
    """son2026_fig6 (l = 0.05) at 10 rad/s: a glitch on a channel that only the differential
    equations see used to leave an Euler filter 14 rad/s off for good."""
    lay = gfimu.presets.get("son2026_fig6", l=0.05)
    w = 10.0 * W / np.linalg.norm(W)
    sim = _spin(lay, w, duration=2.0)
    clean = gfimu.DifferentialAlgebraicEkf(
        lay, FS, sim.accel_sd, w + 0.1, p0=0.01, integration=integration
    ).run(sim.y)
    y = np.array(sim.y)
    y[1000, channel] = value
    out = gfimu.DifferentialAlgebraicEkf(
        lay, FS, sim.accel_sd, w + 0.1, p0=0.01, integration=integration
    ).run(y)
    assert _rms(out.omega, w, 1200) <= 1.5 * _rms(clean.omega, w, 1200)
    speed = np.linalg.norm(out.omega, axis=1)
    assert not (out.valid & (speed > 10.0 * np.linalg.norm(w))).any()
