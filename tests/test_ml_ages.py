"""``MlEstimator`` with the sensors' sample ages, against a rigid body simulated here with numpy
at each channel's own sample time (Eq. (2), ``y = d . (f + wdot x r + w x (w x r))``, evaluated
at ``t - a_c(t)`` for a per-chip sawtooth of ages), and its properties."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gfimu
from gfimu.io.mimu4444 import IMU_POSITIONS

FS = 62.5
SIGMA = 0.02
CLOCK = np.repeat(np.arange(8), 3)
LAYOUT = gfimu.Layout(np.repeat(IMU_POSITIONS, 3, axis=0), np.tile(np.eye(3), (8, 1)))
# Rate offsets (cycles of 1 ms per second) and phases of the eight chips' sawtooth.
RATES = np.array([2.5, -1.3, 0.7, 1.9, -2.2, 0.4, 1.1, -0.6])
PHASES = np.array([0.13, 0.71, 0.42, 0.05, 0.88, 0.27, 0.59, 0.94])


def motion(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A hand-held tumble: rate (rad/s), its derivative and the specific force (m/s^2), (n, 3)."""
    t = np.asarray(t, dtype=float)[..., None]
    u, v = 2 * np.pi * 1.2, 2 * np.pi * 6.0
    ph = np.array([0.0, 1.0, 2.0])
    w = np.array([8.0, -5.0, 25.0]) + np.array([6.0, 5.0, 4.0]) * np.sin(u * t + ph)
    wd = np.array([6.0, 5.0, 4.0]) * u * np.cos(u * t + ph)
    f = np.array([0.0, 0.0, -9.8]) + np.array([20.0, 15.0, 18.0]) * np.sin(v * t + ph)
    return w, wd, f


def eq2(w: np.ndarray, wd: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Eq. (2) per sensor, rows of (w, wdot, f) one per sensor."""
    r, d = LAYOUT.positions, LAYOUT.directions
    return np.einsum("kj,kj->k", d, f + np.cross(wd, r) + np.cross(w, np.cross(w, r)))


def recording(n: int, seed: int, sigma: float = SIGMA) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Record times' true rates (n, 3), the chips' ages (n, 8) and the outputs (n, 24), every
    channel read at its own sample time."""
    t = np.arange(n) / FS
    ages = 1e-3 * np.mod(PHASES + RATES * t[:, None], 1.0)
    rng = np.random.default_rng(seed)
    y = np.empty((n, LAYOUT.n))
    for i in range(n):
        w, wd, f = motion(t[i] - ages[i, CLOCK])
        y[i] = eq2(w, wd, f) + sigma * rng.standard_normal(LAYOUT.n)
    return motion(t)[0], ages, y


def rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


def test_the_ages_remove_the_bias_of_the_chips_sample_times():
    n = 1500
    truth, ages, y = recording(n, 3)
    est = gfimu.MlEstimator(LAYOUT, accel_sd=SIGMA)
    prior = truth[0]
    aged = est.estimate(y, prior, carry_sign=True, ages=ages, clock=CLOCK).omega
    plain = est.estimate(y, prior, carry_sign=True).omega
    wrong = est.estimate(y, prior, carry_sign=True, ages=np.roll(ages, 3, axis=1), clock=CLOCK).omega
    # The same noise on channels read at the record time, with the same ages: the noise alone.
    rng = np.random.default_rng(3)
    t = np.arange(n) / FS
    w, wd, f = motion(t)
    y0 = np.array(
        [eq2(np.tile(w[i], (24, 1)), np.tile(wd[i], (24, 1)), np.tile(f[i], (24, 1))) for i in range(n)]
    )
    y0 += SIGMA * rng.standard_normal(y0.shape)
    noise = est.estimate(y0, prior, carry_sign=True, ages=ages, clock=CLOCK).omega - truth
    e = aged - truth
    assert np.all(np.abs(e.mean(axis=0)) < 4 * e.std(axis=0) / np.sqrt(n)), e.mean(axis=0)
    assert rms(e) < 1.3 * rms(noise)
    assert rms(e) < 0.25 * rms(plain - truth)
    assert rms(wrong - truth) > 2.0 * rms(e)
    # Per sensor or per clock: the same.
    per_sensor = est.estimate(y, prior, carry_sign=True, ages=ages[:, CLOCK]).omega
    np.testing.assert_array_equal(per_sensor, aged)


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.floats(-30, 30), min_size=3, max_size=3),
    st.lists(st.floats(-300, 300), min_size=3, max_size=3),
    st.integers(0, 2**31),
)
def test_zero_ages_are_the_estimate_without_ages(w, wd, seed):
    rng = np.random.default_rng(seed)
    y = eq2(np.tile(w, (24, 1)), np.tile(wd, (24, 1)), np.tile([0.0, 0.0, -9.8], (24, 1)))
    y = y + SIGMA * rng.standard_normal(24)
    est = gfimu.MlEstimator(LAYOUT, accel_sd=SIGMA)
    prior = np.asarray(w) + 0.5
    a = est.estimate(y, prior)
    b = est.estimate(y, prior, ages=np.zeros(8), clock=CLOCK)
    for name in ("omega", "omega_dot", "f", "f_dot", "converged", "iterations"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.floats(-1000, 1000), min_size=3, max_size=3),
    st.lists(st.floats(0.0, 1e-3), min_size=8, max_size=8),
)
def test_a_specific_force_linear_in_time_is_recovered_with_its_rate_of_change(fdot, chip_ages):
    # Constant rate (no wdot): y_k(t - a) = d_k . (f - a fdot + w x (w x r_k)) exactly.
    a = np.asarray(chip_ages)
    w, f = np.array([5.0, -3.0, 20.0]), np.array([1.0, 2.0, -9.8])
    fa = f - a[CLOCK, None] * np.asarray(fdot)
    y = eq2(np.tile(w, (24, 1)), np.zeros((24, 3)), fa)
    sol = gfimu.MlEstimator(LAYOUT, accel_sd=SIGMA).estimate(y, w, ages=a, clock=CLOCK)
    np.testing.assert_allclose(sol.omega[0], w, atol=1e-7)
    np.testing.assert_allclose(sol.f[0], f, atol=1e-6)
    if np.ptp(a) > 1e-4:
        np.testing.assert_allclose(sol.f_dot[0], fdot, atol=1e-3)


@pytest.mark.parametrize(
    ("ages", "clock", "named"),
    [
        (np.zeros((1, 7)), CLOCK, "clock"),
        (np.zeros((1, 23)), None, "ages"),
        (np.zeros((2, 8)), CLOCK, "ages"),
        (np.full((1, 8), np.nan), CLOCK, "ages"),
        (np.full((1, 8), -1e-4), CLOCK, "ages"),
        (np.full((1, 24), np.inf), None, "ages"),
        (np.zeros((1, 8)), CLOCK[:-1], "clock"),
        (np.zeros((1, 8)), -CLOCK, "clock"),
        (np.zeros((1, 8)), CLOCK + 0.5, "clock"),
        (None, CLOCK, "clock"),
    ],
)
def test_bad_ages_are_named(ages, clock, named):
    est = gfimu.MlEstimator(LAYOUT, accel_sd=SIGMA)
    with pytest.raises(gfimu.GfimuError, match=named):
        est.estimate(np.zeros(24), [0.0, 0.0, 1.0], ages=ages, clock=clock)
