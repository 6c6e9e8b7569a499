"""Channels sampled before the record time: the simulator's exact delayed outputs, and the rate
estimators with the clocks' ages against the same estimators without them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import gfimu
from gfimu import trajectories as tr
from gfimu.io import ArrayRecording

FS = 62.5
SD = 0.003
# Eight triads on the corners of a 19 x 19 x 12 mm box (not near-planar: no mirror image of the
# rate competes), each a chip on its own clock.
CORNERS = np.array(
    [[sx * 0.0095, sy * 0.0095, sz * 0.006] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)]
)
LAYOUT = gfimu.Layout(np.repeat(CORNERS, 3, axis=0), np.tile(np.eye(3), (8, 1)))
CLOCK = np.repeat(np.arange(8), 3)
# Phases and drifts (sawtooth periods per second) of no pattern over the corners: ages that are
# an affine function of the chips' positions would let fdot stand in for the rotational terms.
PHASE = np.array([0.12, 0.83, 0.47, 0.05, 0.66, 0.29, 0.91, 0.38])
DRIFT = np.array([-2.6, 1.1, -0.4, 2.3, -1.7, 0.6, -3.1, 1.9])
TUMBLE = tr.sinusoidal(amplitude=(1.0, 0.8, 0.6), frequency_hz=(3.0, 2.5, 2.0), rate=(5.0, 0.0, 10.0))


def sawtooth(t: np.ndarray) -> np.ndarray:
    """Per-chip ages, s: ``P frac(phase_g + drift_g t)`` with P = 1 ms."""
    return 1e-3 * np.mod(PHASE + DRIFT * np.asarray(t)[:, None], 1.0)


def test_delayed_outputs_are_the_trajectory_at_the_sampling_instants() -> None:
    sim = gfimu.simulate(LAYOUT, TUMBLE, fs=FS, duration=1.0, sample_age=sawtooth, clock=CLOCK)
    assert sim.sample_age is not None and sim.sample_age.shape == (sim.n, 8)
    np.testing.assert_array_equal(sim.clock, CLOCK)
    # Channel i of sample k: Eq. 2 at t_k - age, from the trajectory's exact motion.
    pos, dirs = np.asarray(LAYOUT.positions), np.asarray(LAYOUT.directions)
    for k in (0, 17, 40):
        for i in (0, 5, 23):
            t = sim.t[k] - sim.sample_age[k, CLOCK[i]]
            m = TUMBLE.evaluate(t)
            w, wd, f = m.omega[0], m.omega_dot[0], m.f[0]
            y = dirs[i] @ (f + np.cross(wd, pos[i]) + np.cross(w, np.cross(w, pos[i])))
            assert sim.y[k, i] == pytest.approx(y, abs=1e-12)
    # Without ages: the outputs at t; the same noise stream either way.
    plain = gfimu.simulate(LAYOUT, TUMBLE, fs=FS, duration=1.0)
    assert plain.sample_age is None and plain.clock is None
    assert 1e-3 < np.abs(sim.y - plain.y).max() < 1.0


def test_linearised_age_model_against_finite_differences() -> None:
    # y(t - a) = y(t) - a dy/dt + O(a^2), dy/dt = d . (fdot + d/dt[(Wdot + W^2) r]).
    t0, a = 0.4, 8e-4
    m = TUMBLE.evaluate(np.array([t0 - a, t0, t0 - 1e-6, t0 + 1e-6]))
    pos, dirs = np.asarray(LAYOUT.positions), np.asarray(LAYOUT.directions)

    def out(j: int) -> np.ndarray:
        w, wd, f = m.omega[j], m.omega_dot[j], m.f[j]
        return np.einsum("ij,ij->i", dirs, f + np.cross(wd, pos) + np.cross(w, np.cross(w, pos)))

    fdot = (m.f[3] - m.f[2]) / 2e-6
    w, wd = m.omega[1], m.omega_dot[1]
    wddot = (m.omega_dot[3] - m.omega_dot[2]) / 2e-6
    # d/dt[(Wdot + W^2) r] = wddot x r + wdot x (w x r) + w x (wdot x r).
    rot = np.cross(wddot, pos) + np.cross(wd, np.cross(w, pos)) + np.cross(w, np.cross(wd, pos))
    dydt = np.einsum("ij,ij->i", dirs, fdot + rot)
    numeric = (out(3) - out(2)) / 2e-6
    np.testing.assert_allclose(dydt, numeric, rtol=1e-5, atol=1e-5)
    first = out(1) - a * dydt
    err_first = np.abs(out(0) - first).max()
    err_none = np.abs(out(0) - out(1)).max()
    assert err_first < 0.02 * err_none, (err_first, err_none)


def _recording(seed: int = 3) -> tuple[ArrayRecording, np.ndarray]:
    sim = gfimu.simulate(
        LAYOUT,
        TUMBLE,
        fs=FS,
        duration=8.0,
        noise=gfimu.AccelNoise(vrw=SD / np.sqrt(FS)),
        sample_age=sawtooth,
        clock=CLOCK,
        seed=seed,
    )
    rec = ArrayRecording(t=sim.t, accel=sim.y, layout=LAYOUT, accel_clock=CLOCK, sample_age=sim.sample_age)
    return rec, np.asarray(sim.omega)


@pytest.mark.parametrize(("method", "gain"), [("tracker", 0.8), ("smoother", 0.8), ("ml", 0.4)])
def test_estimators_with_the_ages_remove_the_timing_bias(method: str, gain: float) -> None:
    # ``gain``: how much of the error without ages is left at most. The filter and smoother
    # keep more (a few samples near a zero crossing of a rate component stop at another local
    # fit: the model neglects the tangential term's age, alpha wddot x r, about 0.02-0.09
    # m/s^2 on this fast tumble, far above the noise).
    rec, omega = _recording()
    # Wrong phases: each chip given another chip's ages.
    shuffled = dataclasses.replace(rec, sample_age=np.roll(rec.sample_age, 3, axis=1))
    motion = gfimu.MotionModel(rate_noise=0.3, iterations=6, noise="static")

    def rms(r: ArrayRecording, use_timing: bool) -> tuple[float, float]:
        e = gfimu.estimate_rate(
            r, method, accel_sd=SD, omega0=omega[0], motion=motion, use_timing=use_timing, choose_image=False
        )
        err = (e.omega - omega)[20:]
        return float(np.sqrt(np.mean(np.sum(err**2, axis=1)))), float(np.median(e.std[20:]))

    with_ages, _ = rms(rec, True)
    without, _ = rms(rec, False)
    wrong, _ = rms(shuffled, True)
    assert with_ages < gain * without, (with_ages, without)
    assert with_ages < 0.5 * wrong, (with_ages, wrong)


def _shaken_motion(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A slow tumble shaken at 9-14 Hz (up to 20 m/s^2 of specific force), body frame: the
    rate, its derivative and the specific force at times ``t``. The ages' error is mostly the
    specific force's rate of change, what :func:`gfimu.timing.at_record_time` removes."""
    c, s = np.cos, np.sin
    omega = np.stack([3 * s(1.1 * t), 2 * c(0.8 * t), 10 + 2 * s(0.5 * t)], axis=1)
    omega_dot = np.stack([3.3 * c(1.1 * t), -1.6 * s(0.8 * t), 1.0 * c(0.5 * t)], axis=1)
    f = np.stack(
        [20 * s(2 * np.pi * 14 * t), 12 * c(2 * np.pi * 11 * t), 9.81 + 15 * s(2 * np.pi * 9 * t)], axis=1
    )
    return omega, omega_dot, f


def _outputs(t: np.ndarray) -> np.ndarray:
    """Eq. 2 of every channel at times ``t`` (n, N)."""
    pos, dirs = np.asarray(LAYOUT.positions), np.asarray(LAYOUT.directions)
    w, wd, f = (m[:, None, :] for m in _shaken_motion(t))
    acc = f + np.cross(wd, pos) + np.cross(w, np.cross(w, pos))
    return np.einsum("nij,ij->ni", acc, dirs)


def _shaken(seed: int = 5) -> tuple[ArrayRecording, np.ndarray, np.ndarray]:
    """The shaken board at 62.5 Hz, each chip sampled at its age: the recording, the true rate
    and the exact outputs at the record times."""
    t = np.arange(1, 500) / FS
    ages = sawtooth(t)
    aged = np.stack([_outputs(t - ages[:, CLOCK[i]])[:, i] for i in range(LAYOUT.n)], axis=1)
    y = aged + SD * np.random.default_rng(seed).standard_normal(aged.shape)
    rec = ArrayRecording(t=t, accel=y, layout=LAYOUT, accel_clock=CLOCK, sample_age=ages)
    return rec, _shaken_motion(t)[0], _outputs(t)


def test_channels_moved_to_the_record_time_remove_most_of_a_shaken_board_s_timing_error() -> None:
    rec, omega, exact = _shaken()
    moved = gfimu.timing.at_record_time(rec)
    before = np.sqrt(np.mean((rec.accel - exact) ** 2))
    after = np.sqrt(np.mean((moved - exact) ** 2))
    assert after < 0.25 * before, (after, before)
    # With the chips' ages shuffled the channels move the wrong way.
    wrong = gfimu.timing.at_record_time(rec, np.roll(rec.sample_age, 3, axis=1))
    assert np.sqrt(np.mean((wrong - exact) ** 2)) > 0.9 * before
    # The default estimate (the image chosen) takes the ages: better than without them, and
    # than with the shuffled ones.
    motion = gfimu.MotionModel(rate_noise=0.3, noise="static")

    def rms(r: ArrayRecording, use_timing: bool) -> float:
        e = gfimu.estimate_rate(r, accel_sd=SD, omega0=omega[0], motion=motion, use_timing=use_timing)
        return float(np.sqrt(np.mean(np.sum((e.omega - omega)[20:] ** 2, axis=1))))

    with_ages, without = rms(rec, True), rms(rec, False)
    shuffled = rms(dataclasses.replace(rec, sample_age=np.roll(rec.sample_age, 3, axis=1)), True)
    assert with_ages < 0.5 * without, (with_ages, without)
    assert with_ages < 0.5 * shuffled, (with_ages, shuffled)
    np.testing.assert_array_equal(rec.accel, _shaken()[0].accel)  # the recording is not changed


def test_a_recording_without_ages_is_estimated_as_before() -> None:
    rec, omega = _recording()
    plain = dataclasses.replace(rec, sample_age=None)
    for method in ("tracker", "ml"):
        a = gfimu.estimate_rate(plain, method, accel_sd=SD, omega0=omega[0])
        b = gfimu.estimate_rate(rec, method, accel_sd=SD, omega0=omega[0], use_timing=False)
        np.testing.assert_array_equal(a.omega, b.omega)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(sample_age=np.zeros((10, 8))), r"sample_age must be \(62, K\)"),
        (dict(sample_age=np.zeros((62, 8))), "clock is needed"),
        (dict(sample_age=np.zeros((62, 8)), clock=np.zeros(24)), "clock must be 24 integer"),
        (dict(sample_age=np.zeros((62, 8)), clock=np.full(24, 8)), r"clock indices must be in \[0, 8\)"),
        (dict(sample_age=np.full((62, 24), np.nan)), "sample_age must be finite"),
        (dict(clock=CLOCK), "clock is given but sample_age is None"),
    ],
)
def test_bad_timing_is_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(gfimu.GfimuError, match=match):
        gfimu.simulate(LAYOUT, TUMBLE, fs=FS, duration=1.0, **kwargs)


def test_the_centripetal_term_s_rate_of_change_is_moved_with_the_motion_known() -> None:
    # The fast tumble: the ages' error is mostly rotational, which the fitted rate of change of
    # the specific force cannot take; with the true rate and its derivative it is moved too.
    rec, _ = _recording()
    plain = gfimu.simulate(
        LAYOUT, TUMBLE, fs=FS, duration=8.0, noise=gfimu.AccelNoise(vrw=SD / np.sqrt(FS)), seed=3
    )
    m = TUMBLE.evaluate(np.asarray(rec.t))

    def err(y: np.ndarray) -> float:
        return float(np.sqrt(np.mean((y - plain.y) ** 2)))

    before = err(np.asarray(rec.accel))
    fitted = err(gfimu.timing.at_record_time(rec))
    known = err(gfimu.timing.at_record_time(rec, omega=m.omega, omega_dot=m.omega_dot))
    assert known < 0.8 * fitted, (before, fitted, known)
    # What is left is the tangential term's, a d . (wddot x r) (this tumble's wddot reaches
    # several 10^3 rad/s^3): added from the trajectory, the rest is second order.
    pos, dirs = np.asarray(LAYOUT.positions), np.asarray(LAYOUT.directions)
    h = 1e-6
    wddot = (
        TUMBLE.evaluate(np.asarray(rec.t) + h).omega_dot - TUMBLE.evaluate(np.asarray(rec.t) - h).omega_dot
    ) / (2 * h)
    tangential = np.einsum("nij,ij->ni", np.cross(wddot[:, None, :], pos), dirs)
    with_tangential = dataclasses.replace(
        rec, accel=rec.accel + np.asarray(rec.sample_age)[:, CLOCK] * tangential
    )
    rest = err(gfimu.timing.at_record_time(with_tangential, omega=m.omega, omega_dot=m.omega_dot))
    assert rest < 0.2 * before, (before, fitted, known, rest)
    # The term by itself, against the centripetal term differenced in time.
    rot = gfimu._core.rotational_rate_of_change(
        pos, dirs, np.ascontiguousarray(m.omega), np.ascontiguousarray(m.omega_dot)
    )
    ends = TUMBLE.evaluate(np.r_[rec.t[40] - h, rec.t[40] + h])
    cen = [np.einsum("ij,ij->i", dirs, np.cross(w, np.cross(w, pos))) for w in ends.omega]
    np.testing.assert_allclose(rot[40], (cen[1] - cen[0]) / (2 * h), rtol=1e-5, atol=1e-6)
    with pytest.raises(gfimu.GfimuError, match="both"):
        gfimu.timing.at_record_time(rec, omega=m.omega)
