"""The filter under bad data: glitches, stuck and biased channels, missing gyro readings, absurd
values, mirror-image starts; copies and pickles of a running filter.

Every case is checked against the simulator's exact truth and, where it applies, against the
fault-free run of the same data.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gfimu
from gfimu.ekf import (
    FLAG_FAULT_DETECTED,
    FLAG_GATED,
    FLAG_GYRO_MISSING,
    FLAG_HELD,
    FLAG_ISOLATED,
    FLAG_REINIT,
    FLAG_USED,
)

RBA500 = gfimu.AccelNoise.rba500(include_bias=False)
W = np.array([3.0, -4.0, 5.0])
FS = 1000.0


def _spin(lay: gfimu.Layout, w: np.ndarray = W, duration: float = 2.0, seed: int = 1):
    rate = float(np.linalg.norm(w))
    return gfimu.simulate(
        lay, gfimu.trajectories.spin(rate, w / rate), fs=FS, duration=duration, noise=RBA500, seed=seed
    )


@pytest.fixture(scope="module")
def edwan_spin():
    lay = gfimu.presets.get("edwan2011", l=0.05)
    sim = _spin(lay)
    base = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, W + 0.1, p0=0.01).run(sim.y)
    rms = float(np.sqrt(np.mean((base.omega[500:] - W) ** 2)))
    return lay, sim, rms


def _filter(lay, sim, **kw):
    return gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, W + 0.1, p0=0.01, **kw)


def _on_branch(omega: np.ndarray, w: np.ndarray = W) -> bool:
    return bool(np.linalg.norm(omega - w) < np.linalg.norm(omega + w))


@pytest.mark.parametrize(("value", "accel_range"), [(1e3, None), (150.0, 200.0), (-1e3, None)])
def test_a_single_glitch_is_rejected_not_absorbed(edwan_spin, value, accel_range):
    """One finite glitch used to flip the filter to -w for good (q(-w) = q(w))."""
    lay, sim, rms = edwan_spin
    y = np.array(sim.y)
    y[100, 3] = value
    out = _filter(lay, sim, accel_range=accel_range).run(y)
    assert out.flags[100] & FLAG_GATED and out.flags[100] & FLAG_USED
    assert out.excluded[100, 3] and out.excluded[100].sum() == 1
    assert np.abs(out.omega[101] - out.omega[99]).max() < 0.01
    assert _on_branch(out.omega[-1])
    assert np.sqrt(np.mean((out.omega[500:] - W) ** 2)) < 1.5 * rms


@pytest.mark.parametrize("channel", range(12))
def test_a_channel_stuck_for_a_second_leaves_no_trace(edwan_spin, channel):
    """Stuck for 1 s during the spin: isolated where the layout can tell the fault apart, gated
    per sample where it cannot (a tangential pair); never on the wrong branch."""
    lay, sim, rms = edwan_spin
    y = np.array(sim.y)
    y[500:1500, channel] = y[500, channel]
    out = _filter(lay, sim).run(y)
    err = np.sqrt(np.mean((out.omega - W) ** 2, axis=1))
    assert _on_branch(out.omega[-1])
    assert err[600:1500].max() < 0.05
    assert np.sqrt(np.mean((out.omega[1700:] - W) ** 2)) < 1.5 * rms
    # Left out during (most of) the fault, and used again afterwards.
    assert out.excluded[600:1500, channel].mean() > 0.9
    assert not out.excluded[1800:, channel].any()


@pytest.mark.parametrize("channel", [0, 3, 7, 11])
def test_a_persistent_bias_is_isolated(edwan_spin, channel):
    """+10 mg on one sensor (25 sd at 1 kHz): isolated within a few samples, and the error is
    that of the fault-free filter."""
    lay, sim, rms = edwan_spin
    y = np.array(sim.y) + np.where(np.arange(lay.n) == channel, 0.0980665, 0.0)
    out = _filter(lay, sim).run(y)
    assert out.excluded[50:, channel].all()
    assert (out.flags[50:] & FLAG_ISOLATED).all()
    assert not out.excluded[50:, np.arange(lay.n) != channel].any()
    assert np.sqrt(np.mean((out.omega[500:] - W) ** 2)) < 1.3 * rms


def test_a_small_bias_is_isolated_from_the_running_mean(edwan_spin):
    """A bias of 3 sd never crosses the per-sample gate; the running mean finds it."""
    lay, sim, _ = edwan_spin
    y = np.array(sim.y)
    y[:, 0] += 3.0 * sim.accel_sd[0]
    out = _filter(lay, sim).run(y)
    first = int(np.flatnonzero(out.excluded[:, 0])[0])
    assert first < 1000
    assert out.excluded[first:, 0].all()


def test_isolation_needs_redundancy():
    """Fig. 6 has as many algebraic equations as rate axes: a fault cannot be isolated (and
    analyze says so); the filter still reports every sample."""
    lay = gfimu.presets.get("son2026_fig6", l=1.0)
    sim = _spin(lay, duration=0.5)
    y = np.array(sim.y)
    y[:, 1] += 0.0980665
    out = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, W + 0.1, p0=0.01).run(y)
    assert not (out.flags & FLAG_ISOLATED).any()
    assert ((out.flags & (FLAG_USED | FLAG_HELD)) != 0).all()


def _biased(lay: gfimu.Layout, sim, channel: int, start: int, sds: float = 10.0) -> np.ndarray:
    y = np.array(sim.y)
    y[start:, channel] += sds * sim.accel_sd[channel]
    return y


def _rigid_outputs(lay: gfimu.Layout, w: np.ndarray, wdot: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Every channel's output from Eqs. 1-2: ``d . (f + wdot x r + w x (w x r))``."""
    r, d = np.asarray(lay.positions), np.asarray(lay.directions)
    return np.einsum("ij,ij->i", d, f + np.cross(wdot, r) + np.cross(w, np.cross(w, r)))


def _fault_free_fit(lay: gfimu.Layout, y: np.ndarray, sd: float, free_wdot: bool):
    """The least-squares fit of one sample ``y`` by a fault-free rigid body (a rate, a specific
    force and, with ``free_wdot``, an angular acceleration), from the true motion: its residual
    in noise sds and its rate."""
    from scipy.optimize import least_squares

    def resid(p: np.ndarray) -> np.ndarray:
        wdot = p[6:9] if free_wdot else np.zeros(3)
        return (_rigid_outputs(lay, p[:3], wdot, p[3:6]) - y) / sd

    start = np.r_[W, 0.0, 0.0, 9.80665, np.zeros(3 if free_wdot else 0)]
    fit = least_squares(resid, start, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return float(np.linalg.norm(fit.fun)), fit.x[:3]


def test_a_bias_of_the_origin_triad_from_the_first_sample_is_another_constant_spin():
    """tan2001 (l = 1 m): a constant 10 sd bias on its origin channel O:x, present from the first
    sample of a constant spin, gives exactly the outputs of another constant spin (another rate
    and specific force, no angular acceleration): no estimator can tell it from a clean run, so
    none can isolate it (analyze's isolability is of a fault's onset). The filter tracks that
    other spin as closely as it tracks the true one in the clean run."""
    lay = SWEEP_LAYOUTS["tan2001"]()
    sim = _spin(lay, duration=3.0)
    sd = float(np.asarray(sim.accel_sd).ravel()[0])
    biased = _rigid_outputs(lay, W, np.zeros(3), np.array([0.0, 0.0, 9.80665]))
    biased[0] += 10.0 * sd
    residual, other = _fault_free_fit(lay, biased, sd, free_wdot=False)
    assert residual < 1e-6
    assert np.linalg.norm(other - W) > 1e-3
    clean = _filter(lay, sim).run(sim.y)
    clean_rms = float(np.sqrt(np.mean((clean.omega[2000:] - W) ** 2)))
    out = _filter(lay, sim).run(_biased(lay, sim, 0, 0))
    assert float(np.sqrt(np.mean((out.omega[2000:] - other) ** 2))) <= 3.0 * clean_rms
    assert not out.excluded.any() and out.fault_detected_count == 0


@pytest.mark.xfail(
    strict=True,
    reason="a bias present from the first sample that only the dynamics reveal is never excluded: "
    "the fault test and screening at the prediction have no clean reference",
)
def test_a_bias_from_the_first_sample_that_the_dynamics_reveal_is_excluded():
    """tan2001's channel +x:y+z: a snapshot fits its 10 sd bias from the first sample only with
    an angular acceleration (a fault-free fit with none leaves 7 sds), which a constant spin does
    not follow, so the dynamics reveal it. It is never excluded: the rate stays hundreds of
    times the clean run's error off."""
    lay = SWEEP_LAYOUTS["tan2001"]()
    assert lay.names[3] in gfimu.analyze(lay).isolable
    sim = _spin(lay, duration=3.0)
    sd = float(np.asarray(sim.accel_sd).ravel()[0])
    biased = _rigid_outputs(lay, W, np.zeros(3), np.array([0.0, 0.0, 9.80665]))
    biased[3] += 10.0 * sd
    assert _fault_free_fit(lay, biased, sd, free_wdot=False)[0] > 5.0
    assert _fault_free_fit(lay, biased, sd, free_wdot=True)[0] < 1e-6
    clean = _filter(lay, sim).run(sim.y)
    clean_rms = float(np.sqrt(np.mean((clean.omega[2000:] - W) ** 2)))
    out = _filter(lay, sim).run(_biased(lay, sim, 3, 0))
    assert out.excluded[1000:, 3].mean() >= 0.9
    assert float(np.sqrt(np.mean((out.omega[2000:] - W) ** 2))) <= 3.0 * clean_rms


def test_a_fault_the_layout_only_detects_is_flagged_and_counted():
    """Fig. 6 (9 channels, 3 algebraic equations): the fault of its origin x channel is
    detectable but not isolable (analyze says so). A 10 sd bias from t = 0.5 s is flagged within
    1 s and counted; nothing is isolated, and the clean run flags and counts nothing."""
    lay = gfimu.presets.get("son2026_fig6", l=1.0)
    caps = gfimu.analyze(lay)
    assert lay.names[0] in caps.detectable and lay.names[0] not in caps.isolable
    sim = _spin(lay)
    clean = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, W + 0.1, p0=0.01).run(sim.y)
    assert clean.fault_detected_count == 0
    assert not (clean.flags & FLAG_FAULT_DETECTED).any()
    start = 500
    out = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, W + 0.1, p0=0.01).run(
        _biased(lay, sim, 0, start)
    )
    hits = np.flatnonzero(out.flags & FLAG_FAULT_DETECTED)
    assert hits.size > 0 and hits[0] >= start and hits[0] < start + FS
    assert out.fault_detected_count == hits.size == int(out.fault_detected.sum())
    assert out.flags.dtype == np.uint16
    assert not (out.flags & FLAG_ISOLATED).any()
    # Flagged samples still used every channel (the filter cannot exclude the faulty one).
    assert (out.flags[hits] & FLAG_USED).all() and not out.excluded[hits].any()
    assert "fault detected" in str(out)


@pytest.mark.parametrize("channel", [0, 3, 7])
def test_a_fault_the_layout_isolates_is_isolated_not_only_flagged(channel):
    """Edwan's layout isolates the faults of its triad and radial channels: the same 10 sd bias
    is isolated (FLAG_ISOLATED) within 1 s, never flagged as unattributed."""
    lay = gfimu.presets.get("edwan2011", l=0.05)
    caps = gfimu.analyze(lay)
    assert lay.names[channel] in caps.isolable
    sim = _spin(lay)
    start = 500
    out = _filter(lay, sim).run(_biased(lay, sim, channel, start))
    isolated = np.flatnonzero(out.flags & FLAG_ISOLATED)
    assert isolated.size > 0 and start <= isolated[0] < start + FS
    assert out.excluded[isolated[0] :, channel].all()
    assert out.fault_detected_count == 0


@pytest.mark.parametrize("value", [1e10, 1e30, 1e300, -1e300])
def test_absurd_values_keep_the_filter_sound(edwan_spin, value):
    lay, sim, rms = edwan_spin
    for rows in (slice(100, 101), slice(100, 110)):
        y = np.array(sim.y)
        y[rows] = value
        out = _filter(lay, sim).run(y)
        assert np.linalg.eigvalsh(out.covariance).min() > 0.0
        assert np.nanmin(out.nis) >= 0.0
        assert ((out.flags & (FLAG_USED | FLAG_HELD)) != 0).all()
        assert _on_branch(out.omega[-1])
        assert np.sqrt(np.mean((out.omega[500:] - W) ** 2)) < 1.5 * rms


CORRUPTIONS = st.sampled_from(["glitch", "nan", "inf", "huge", "stuck", "row"])


@settings(deadline=None)
@given(
    kinds=st.lists(CORRUPTIONS, min_size=1, max_size=6),
    channels=st.lists(st.integers(0, 11), min_size=6, max_size=6),
    starts=st.lists(st.integers(20, 900), min_size=6, max_size=6),
    sizes=st.lists(st.floats(-1e12, 1e12, allow_nan=False), min_size=6, max_size=6),
)
def test_garbage_streams(edwan_spin, kinds, channels, starts, sizes):
    """Covariance positive definite, NIS >= 0, a flag on every sample, whatever is thrown at it;
    after a single glitch the filter is on the right branch."""
    lay, sim, _ = edwan_spin
    y = np.array(sim.y[:1200])
    for kind, ch, k, size in zip(kinds, channels, starts, sizes, strict=False):
        if kind == "glitch":
            y[k, ch] += size
        elif kind == "nan":
            y[k : k + 5, ch] = np.nan
        elif kind == "inf":
            y[k, ch] = np.inf
        elif kind == "huge":
            y[k, ch] = 1e300
        elif kind == "stuck":
            y[k : k + 200, ch] = y[k, ch]
        else:
            y[k] = size
    out = _filter(lay, sim).run(y)
    assert np.isfinite(out.omega).all()
    assert np.linalg.eigvalsh(out.covariance).min() > 0.0
    assert not (out.nis < 0).any()
    assert ((out.flags & (FLAG_USED | FLAG_HELD)) != 0).all()
    if len(kinds) == 1 and kinds[0] == "glitch":
        assert _on_branch(out.omega[-1])
        assert np.abs(out.omega[-1] - W).max() < 0.01


def test_a_missing_gyro_costs_accuracy_not_the_estimate():
    """GR-IMU with a z gyro whose reading is NaN for 2 s during coning: the accelerometers
    carry the z axis, the other axes stay right."""
    lay = gfimu.presets.get("edwan2011", l=0.10)
    sim = gfimu.simulate(
        lay, gfimu.trajectories.coning(6.0, 0.3), fs=FS, duration=6.0, noise=RBA500, seed=3, gyro_axes="z"
    )
    gz = np.array(sim.gyro)[:, 2:3]
    gap = gz.copy()
    gap[2000:4000] = np.nan

    def run(g):
        return gfimu.DifferentialAlgebraicEkf(
            lay, FS, sim.accel_sd, sim.omega[0], p0=0.01, gyro_axes="z", gyro_sd=1e-3
        ).run(sim.y, g)

    full, holes = run(gz), run(gap)
    assert (holes.flags[2000:4000] & FLAG_GYRO_MISSING).all() and holes.valid[2000:4000].all()
    rms = lambda o: np.sqrt(np.mean((o - np.asarray(sim.omega))[2000:4000] ** 2, axis=0))  # noqa: E731
    assert (rms(holes.omega) < np.maximum(3.0 * rms(full.omega), 2e-3)).all()
    assert np.abs(holes.omega[4500:] - np.asarray(sim.omega)[4500:]).max() < 0.01


@pytest.mark.parametrize("wdot", [0.3, 1.0])
def test_the_branch_monitor_finds_the_branch_the_dynamics_support(wdot):
    """Started on the mirror image -w of a slowly accelerating spin: the algebraic equations fit
    -w as well as w (and the NIS stays near normal), the tangential accelerometers do not.
    Divergence re-initialisation is off, so only the branch monitor can act."""
    lay = gfimu.presets.get("edwan2011", l=0.05)
    n = 3000
    t = np.arange(n) / FS
    acc = np.tile(np.array([1.0, 0.6, -0.8]) * wdot, (n, 1))
    omega = W + acc * t[:, None]
    traj = gfimu.trajectories.from_arrays(t, omega, acc, np.tile([0.0, 0.0, -9.80665], (n, 1)))
    sim = gfimu.simulate(lay, traj, fs=FS, duration=n / FS, noise=RBA500, seed=4)
    truth = np.asarray(sim.omega)
    on = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, -truth[0], p0=1e-4, reinit_after=0).run(sim.y)
    first = int(np.flatnonzero(on.flags & FLAG_REINIT)[0])
    assert first < 1500
    assert np.abs(on.omega[first + 500 :] - truth[first + 500 :]).max() < 0.01
    off = gfimu.DifferentialAlgebraicEkf(
        lay, FS, sim.accel_sd, -truth[0], p0=1e-4, reinit_after=0, branch_evidence=np.inf
    )
    o = off.run(sim.y)
    assert not (o.flags & FLAG_REINIT).any()
    assert np.abs(o.omega[-500:] + truth[-500:]).max() < np.abs(o.omega[-500:] - truth[-500:]).max()


def test_about_a_constant_rate_nothing_tells_the_images_apart(edwan_spin):
    """-w fits a constant spin exactly as well as w: the monitor must not move (it cannot know),
    and the estimate keeps the branch it was given."""
    lay, sim, _ = edwan_spin
    out = gfimu.DifferentialAlgebraicEkf(lay, FS, sim.accel_sd, -W, p0=1e-4).run(sim.y)
    assert not (out.flags & FLAG_REINIT).any()
    assert np.abs(out.omega[-100:] + W).max() < 0.01


def test_copies_and_pickles_carry_on_independently(edwan_spin):
    lay, sim, _ = edwan_spin
    y = np.array(sim.y[:400])
    y[:, 2] += 0.0980665  # an isolated channel is part of the state
    ekf = _filter(lay, sim)
    ekf.run(y[:200])
    twins = [copy.copy(ekf), copy.deepcopy(ekf), pickle.loads(pickle.dumps(ekf))]
    want = ekf.run(y[200:])
    for twin in twins:
        got = twin.run(y[200:])
        np.testing.assert_array_equal(got.omega, want.omega)
        np.testing.assert_array_equal(got.covariance, want.covariance)
        np.testing.assert_array_equal(got.excluded, want.excluded)
    ekf.reset()
    assert np.array_equal(twins[0].omega, want.omega[-1])


def test_step_reports_the_excluded_channels(edwan_spin):
    lay, sim, _ = edwan_spin
    ekf = _filter(lay, sim)
    y = np.array(sim.y[0])
    y[5] = np.nan
    s = ekf.step(y)
    assert s.excluded.dtype == bool and s.excluded.shape == (lay.n,)
    assert s.excluded.tolist() == [k == 5 for k in range(lay.n)]
    out = ekf.run(sim.y[1:3])
    assert out.excluded.shape == (2, lay.n) and not out.excluded.any()


def _projector(lay: gfimu.Layout) -> np.ndarray:
    """The residual projector ``P = I - A pinv(A)`` of the outputs with the rate known (equal
    noise on every channel), computed from the positions and directions: ``A = [r x d, d]``."""
    pos, dirs = np.asarray(lay.positions), np.asarray(lay.directions)
    a = np.hstack([np.cross(pos, dirs), dirs])
    return np.eye(lay.n) - a @ np.linalg.pinv(a)


def _indistinguishable(lay: gfimu.Layout, channel: int) -> list[int]:
    """``channel`` and the channels whose faults leave a residual parallel to its own."""
    p = _projector(lay)
    d = np.clip(np.diag(p), 0.0, None)
    return [
        j
        for j in range(lay.n)
        if j == channel
        or (min(d[j], d[channel]) > 1e-9 and abs(p[channel, j]) >= (1 - 1e-6) * np.sqrt(d[channel] * d[j]))
    ]


@pytest.mark.parametrize("integration", ["trapezoid", "euler"])
def test_a_fault_only_detected_is_flagged_never_put_on_another_channel(integration):
    """Edwan's tangential channel +x:y: its fault leaves the residual of +y:x's (the pair alone
    measures wdot_z), so analyze calls it detectable, not isolable. Left in, a 10 sd bias moves
    the rate through the differential equations until the residual it leaves at the drifted
    prediction looks like an isolable channel's (O:y). The fault test picks the pair and
    withholds it: the fault is flagged within 1 s, no channel is isolated, no channel the fault
    cannot be is left out, and the rate stays close."""
    lay = gfimu.presets.get("edwan2011", l=0.05)
    caps = gfimu.analyze(lay)
    channel = 4
    assert lay.names[channel] in caps.detectable and lay.names[channel] not in caps.isolable
    sim = _spin(lay)
    start = 500
    out = _filter(lay, sim, integration=integration).run(_biased(lay, sim, channel, start))
    hits = np.flatnonzero(out.flags & FLAG_FAULT_DETECTED)
    assert hits.size > 0 and start <= hits[0] < start + FS
    assert not (out.flags & FLAG_ISOLATED).any()
    group = _indistinguishable(lay, channel)
    others = [j for j in range(lay.n) if j not in group]
    assert out.excluded[:, others].mean(axis=0).max() < 0.005
    # The flagged samples leave the pair out (neither channel's equations drive the rate).
    assert out.excluded[hits][:, group].all()
    assert np.abs(out.omega[start:] - W).max() < 0.05


def _random_layout(seed: int, extra: int) -> gfimu.Layout:
    rng = np.random.default_rng(seed)
    pos = np.vstack([np.zeros((3, 3)), 0.1 * rng.uniform(-1, 1, (extra, 3))])
    dirs = np.vstack([np.eye(3), rng.uniform(-1, 1, (extra, 3))])
    return gfimu.Layout(pos, dirs)


SWEEP_LAYOUTS = {
    "edwan2011": lambda: gfimu.presets.get("edwan2011", l=0.05),
    "tan2001": lambda: gfimu.presets.get("tan2001", l=1.0),
    "son2026_fig6": lambda: gfimu.presets.get("son2026_fig6", l=1.0),
    "random9": lambda: _random_layout(7, 6),
    "random12": lambda: _random_layout(3, 9),
}


#: Layouts and integrations on which some fault still leaves another channel excluded (a
#: 10 sd bias the rate absorbs before the fault is located): random9's channel 4, whose fault
#: leaves 2 % of its energy in the parity space (a residual of 1.4 sd per sample at the rate
#: known) and drives the rate through the differential equations long before it is detected.
SWEEP_KNOWN_FAILURES = {
    ("random9", "trapezoid"),
    ("random9", "euler"),
}


@pytest.mark.parametrize("integration", ["trapezoid", "euler"])
@pytest.mark.parametrize("name", list(SWEEP_LAYOUTS))
def test_every_channel_faulted_meets_what_analyze_promises(name, integration, request):
    """Every channel in turn with a bias of 10 and 30 sds and stuck from 0.5 s. Where analyze
    says the channel is isolable it is excluded on >= 90 % of the samples from 1 s after the
    onset and the error is within 3x the clean run's; where it is only detectable the fault is
    flagged; and no channel whose fault the layout tells from the faulted one's is left out on
    more than half of the last 0.6 s, nor isolated while the fault is not isolable."""
    if (name, integration) in SWEEP_KNOWN_FAILURES:
        request.applymarker(
            pytest.mark.xfail(strict=True, reason="another channel excluded, see SWEEP_KNOWN_FAILURES")
        )
    lay = SWEEP_LAYOUTS[name]()
    caps = gfimu.analyze(lay)
    sim = _spin(lay)
    clean = _filter(lay, sim, integration=integration).run(sim.y)
    clean_rms = float(np.sqrt(np.mean((clean.omega[1500:] - W) ** 2)))
    start = 500
    failures = []
    for channel in range(lay.n):
        isolable = lay.names[channel] in caps.isolable
        detectable = lay.names[channel] in caps.detectable
        others = [j for j in range(lay.n) if j not in _indistinguishable(lay, channel)]
        for fault in (10.0, 30.0, "stuck"):
            y = np.array(sim.y)
            if fault == "stuck":
                y[start:, channel] = y[start, channel]
            else:
                y[start:, channel] += fault * sim.accel_sd[channel]
            out = _filter(lay, sim, integration=integration).run(y)
            rms = float(np.sqrt(np.mean((out.omega[1500:] - W) ** 2)))
            wrong = [j for j in others if out.excluded[1400:, j].mean() > 0.5]
            ok = not wrong
            if isolable:
                ok = ok and out.excluded[1500:, channel].mean() >= 0.9 and rms <= 3.0 * clean_rms
            elif detectable:
                ok = ok and out.fault_detected_count > 0 and not (out.flags & FLAG_ISOLATED).any()
            if not ok:
                failures.append((channel, fault, isolable, wrong, rms, out.fault_detected_count))
    assert not failures, f"clean rms {clean_rms:.2e}: {failures}"


def _crossing(n_max: int, dt: float, window: float = 1.0, share: float = 0.5) -> int:
    """Samples of gating in a row after which the exponential count of the gated samples,
    ``sum_{i<n} exp(-i dt / window)``, exceeds ``share * window / dt``: a persistent fault."""
    r = np.exp(-dt / window)
    counts = np.cumsum(r ** np.arange(n_max))
    return int(np.flatnonzero(counts * dt > share * window)[0]) + 1


def test_a_channel_gated_on_every_sample_is_a_detected_fault(edwan_spin):
    """+x:y (not isolable) stuck from 0.5 s: screening rejects it with its partner +y:x on every
    sample, so the fault test (which needs every channel) never ran and the fault showed only as
    GATED. Gated on most samples of the last second, it is flagged and counted; nothing is
    isolated."""
    lay, sim, _ = edwan_spin
    channel, start = 4, 500
    y = np.array(sim.y)
    y[start:, channel] = y[start, channel]
    out = _filter(lay, sim).run(y)
    assert (out.flags[1500:] & FLAG_GATED != 0).mean() > 0.9 and out.excluded[1500:, channel].mean() > 0.9
    assert (out.flags[1500:] & FLAG_FAULT_DETECTED != 0).mean() > 0.9
    hits = np.flatnonzero(out.flags & FLAG_FAULT_DETECTED)
    assert start <= hits[0] < start + FS
    assert out.fault_detected_count == hits.size
    assert not (out.flags & FLAG_ISOLATED).any()


def test_a_channel_gated_on_every_sample_is_isolated_where_the_layout_can(edwan_spin):
    """O:x (isolable) off by 100 sds from 0.5 s with the strike count out of reach
    (``isolate_after`` huge): rejected on every sample, the channel is isolated at the sample where
    the exponential count of its rejections first exceeds half a second's samples, and the fault is
    attributed (never FAULT_DETECTED)."""
    lay, sim, rms = edwan_spin
    channel, start = 0, 500
    y = _biased(lay, sim, channel, start, sds=100.0)
    out = _filter(lay, sim, isolate_after=10**6).run(y)
    rejected = np.flatnonzero(out.excluded[:, channel])
    assert rejected[0] == start
    n = _crossing(2000, 1.0 / FS)
    assert (out.flags[start : start + n - 1] & FLAG_ISOLATED == 0).all()
    assert (out.flags[start + n - 1 :] & FLAG_ISOLATED).all()
    assert out.excluded[start:, channel].all()
    assert out.fault_detected_count == 0
    assert np.sqrt(np.mean((out.omega[1500:] - W) ** 2)) < 1.5 * rms
