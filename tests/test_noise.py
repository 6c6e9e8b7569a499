"""Sensor error models: each error source against its definition, within statistical bounds.

Bounds are explicit: the sd of a sample variance of n Gaussian values is sqrt(2/n) var, of a
sample autocorrelation about 1/sqrt(n); we allow 5 of those sds (a false alarm once in ~2 million),
which a wrong factor (sqrt(fs) vs fs, sd vs variance, phi vs phi^2) exceeds by far.
"""

import math

import numpy as np
import pytest

import gfimu
from gfimu import trajectories as tr

G = 9.80665


def many_sensors(n: int) -> gfimu.Layout:
    """n sensors at the origin along random directions (outputs d . f for the stationary case)."""
    rng = np.random.default_rng(0)
    return gfimu.Layout(np.zeros((n, 3)), rng.normal(size=(n, 3)))


def noise_only(
    lay: gfimu.Layout, noise: gfimu.AccelNoise, fs: float, duration: float, seed: int = 1
) -> np.ndarray:
    """Output minus the exact output, on a zero-g stationary trajectory."""
    traj = tr.stationary((0.0, 0.0, 0.0))
    sim = gfimu.simulate(lay, traj, fs, duration, noise=noise, seed=seed)
    return np.asarray(sim.y)


def autocorr(x: np.ndarray, lag: int) -> float:
    x = x - x.mean()
    return float((x[:-lag] * x[lag:]).mean() / x.var())


def test_vrw_white_noise_sd_is_vrw_sqrt_fs() -> None:
    fs, vrw = 400.0, 2e-3
    e = noise_only(many_sensors(20), gfimu.AccelNoise(vrw=vrw), fs, 50.0)  # 20 x 20000 samples
    n = e.size
    sd = vrw * math.sqrt(fs)
    assert abs(e.var() / sd**2 - 1) < 5 * math.sqrt(2 / n)
    assert abs(e.mean()) < 5 * sd / math.sqrt(n)
    # White: no correlation between consecutive samples, nor between sensors.
    for k in range(3):
        assert abs(autocorr(e[:, k], 1)) < 5 / math.sqrt(e.shape[0])
    c = np.corrcoef(e.T)
    assert np.abs(c[np.triu_indices(20, 1)]).max() < 5 / math.sqrt(e.shape[0])


def test_gauss_markov_bias_has_its_variance_and_autocorrelation() -> None:
    fs, tau, sd = 100.0, 0.1, 3e-3  # tau = 10 samples
    e = noise_only(
        many_sensors(10), gfimu.AccelNoise(bias_instability=sd, bias_instability_tau=tau), fs, 400.0
    )
    phi = math.exp(-1 / (fs * tau))
    # AR(1): rho(k) = phi^k; the variance of the sample variance of an AR(1) series of n values
    # is about (2/n) var^2 (1 + phi^2) / (1 - phi^2).
    n_eff = e.size * (1 - phi**2) / (1 + phi**2)
    assert abs(e.var() / sd**2 - 1) < 5 * math.sqrt(2 / n_eff)
    for lag in (1, 10, 20):
        r = np.mean([autocorr(e[:, k], lag) for k in range(e.shape[1])])
        assert abs(r - phi**lag) < 5 * math.sqrt((1 + phi**2) / (1 - phi**2) / e.size), (lag, r, phi**lag)
    # Stationary from the first sample: the first values already have sd.
    first = noise_only(
        many_sensors(400), gfimu.AccelNoise(bias_instability=sd, bias_instability_tau=tau), fs, 0.01
    )
    assert abs(first[0].var() / sd**2 - 1) < 5 * math.sqrt(2 / 400)


def test_drawn_bias_is_constant_per_run_with_its_sd() -> None:
    lay = many_sensors(500)
    e = noise_only(lay, gfimu.AccelNoise(bias=0.01, bias_sd=2e-3), 100.0, 0.5, seed=4)
    sim = gfimu.simulate(
        lay, tr.stationary((0, 0, 0)), 100.0, 0.5, noise=gfimu.AccelNoise(bias=0.01, bias_sd=2e-3), seed=4
    )
    np.testing.assert_array_equal(e, np.tile(sim.bias, (50, 1)))  # constant over the run
    drawn = sim.bias - 0.01
    assert abs(drawn.var() / 2e-3**2 - 1) < 5 * math.sqrt(2 / 500)
    assert abs(drawn.mean()) < 5 * 2e-3 / math.sqrt(500)
    other = gfimu.simulate(
        lay, tr.stationary((0, 0, 0)), 100.0, 0.5, noise=gfimu.AccelNoise(bias_sd=2e-3), seed=5
    )
    assert abs(np.corrcoef(other.bias, drawn)[0, 1]) < 5 / math.sqrt(500)  # a new draw per run


def test_scale_factor_multiplies_the_exact_output() -> None:
    lay = gfimu.presets.get("edwan2011", l=0.1)
    sf = np.linspace(-1e-2, 1e-2, lay.n)
    exact = gfimu.simulate(lay, tr.coning(), 100.0, 1.0)
    scaled = gfimu.simulate(lay, tr.coning(), 100.0, 1.0, noise=gfimu.AccelNoise(scale_factor=sf))
    np.testing.assert_allclose(scaled.y, exact.y * (1 + sf), rtol=1e-14, atol=1e-14)
    drawn = gfimu.simulate(
        many_sensors(400), tr.stationary(), 100.0, 0.1, noise=gfimu.AccelNoise(scale_factor_sd=1e-3), seed=2
    )
    assert abs(drawn.scale_factor.var() / 1e-6 - 1) < 5 * math.sqrt(2 / 400)


def rodrigues(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    a = np.linalg.norm(m)
    if a == 0:
        return v
    k = m / a
    return v * math.cos(a) + np.cross(k, v) * math.sin(a) + k * (k @ v) * (1 - math.cos(a))


def outputs(positions: np.ndarray, directions: np.ndarray, sim: gfimu.Simulation) -> np.ndarray:
    """Eq. (2) for the given geometry and the simulation's truth."""
    w, wd, f = sim.omega, sim.truth[:, :3], sim.truth[:, 9:]
    cols = []
    for r, d in zip(positions, directions, strict=True):
        rr = np.broadcast_to(r, w.shape)
        cols.append((f + np.cross(wd, rr) + np.cross(w, np.cross(w, rr))) @ d)
    return np.column_stack(cols)


def test_misalignment_rotates_the_sensing_direction() -> None:
    lay = gfimu.presets.get("son2026_fig6", l=0.2)
    m = np.array([0.01, -0.02, 0.005])
    sim = gfimu.simulate(lay, tr.coning(4.0, 0.3), 100.0, 1.0, noise=gfimu.AccelNoise(misalignment=m))
    want_dirs = np.array([rodrigues(m, d) for d in lay.directions])
    np.testing.assert_allclose(sim.directions, want_dirs, atol=1e-15)
    np.testing.assert_allclose(sim.y, outputs(lay.positions, want_dirs, sim), atol=1e-12)
    # Drawn: perpendicular to d, sd per axis; the angle^2 is a chi^2 with 2 dof times sd^2.
    big = many_sensors(1000)
    drawn = gfimu.simulate(
        big, tr.stationary(), 100.0, 0.1, noise=gfimu.AccelNoise(misalignment_sd=2e-3), seed=3
    )
    cosang = np.clip(np.sum(drawn.directions * big.directions, axis=1), -1, 1)
    ang2 = np.arccos(cosang) ** 2
    assert abs(ang2.mean() / (2 * 2e-3**2) - 1) < 5 * 1 / math.sqrt(1000)
    np.testing.assert_allclose(np.linalg.norm(drawn.directions, axis=1), 1.0, atol=1e-15)


def test_position_error_moves_the_lever_arm() -> None:
    lay = gfimu.presets.get("edwan2011", l=0.05)
    dr = np.array([1e-3, -2e-3, 5e-4])
    noise = gfimu.AccelNoise(position_error=dr, position_error_sd=1e-4)
    sim = gfimu.simulate(lay, tr.projectile(), 1000.0, 0.2, noise=noise, seed=9)
    drawn = sim.positions - lay.positions - dr
    assert abs(drawn.var() / 1e-8 - 1) < 5 * math.sqrt(2 / drawn.size)
    np.testing.assert_allclose(sim.y, outputs(sim.positions, lay.directions, sim), rtol=1e-12, atol=1e-10)


def test_quantization_and_range() -> None:
    lay = gfimu.presets.get("edwan2011", l=0.05)
    exact = gfimu.simulate(lay, tr.projectile(), 1000.0, 0.2)
    step, full = 0.05, 300.0
    q = gfimu.simulate(
        lay, tr.projectile(), 1000.0, 0.2, noise=gfimu.AccelNoise(quantization=step, range=full)
    )
    want = step * np.round(np.clip(exact.y, -full, full) / step)
    # numpy rounds halves to even, gfimu away from zero: they differ only on exact halves.
    np.testing.assert_allclose(q.y, want, atol=1e-9)
    assert np.abs(q.y).max() <= full
    assert np.any(np.abs(exact.y) > full)  # the range does clip here
    np.testing.assert_allclose(q.y / step, np.round(q.y / step), atol=1e-9)


def test_datasheet_units_convert() -> None:
    n = gfimu.AccelNoise.rba500()
    assert n.vrw == pytest.approx(0.00734 / 60)
    assert n.bias_sd == pytest.approx(1e-3 * G) and n.bias == 0.0
    assert float(n.white_sd(100.0)) == pytest.approx(1.2233e-3, rel=1e-4)  # Table 4's noise
    v = gfimu.AccelNoise.rba500(include_bias=False)
    assert v.bias_sd == 0.0 and v.vrw == n.vrw
    d = gfimu.AccelNoise.from_datasheet(
        bias_mg=2.0,
        bias_fixed=True,
        bias_instability_mg=0.05,
        scale_factor_ppm=300,
        misalignment_mrad=1.0,
        quantization_mg=0.1,
        range_g=50.0,
    )
    assert d.bias == pytest.approx(2e-3 * G) and d.bias_sd == 0.0
    assert d.bias_instability == pytest.approx(5e-5 * G)
    assert d.scale_factor_sd == pytest.approx(3e-4) and d.misalignment_sd == pytest.approx(1e-3)
    assert d.quantization == pytest.approx(1e-4 * G) and d.range == pytest.approx(50 * G)
    g = gfimu.GyroNoise.from_datasheet(arw_deg_sqrt_h=0.2, bias_deg_h=10.0, range_deg_s=300.0)
    assert g.arw == pytest.approx(0.2 * math.pi / 180 / 60)
    assert g.bias_sd == pytest.approx(10 * math.pi / 180 / 3600) and g.range == pytest.approx(
        300 * math.pi / 180
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"vrw": -1e-3}, "noise.vrw must be >= 0"),
        ({"bias_sd": float("nan")}, "noise.bias_sd must be finite"),
        ({"bias_instability_tau": 0.0}, "bias_instability_tau must be positive"),
        ({"scale_factor": -1.5}, "scale_factor must be greater than -1"),
        ({"quantization": -0.1}, "quantization"),
        ({"range": 0.0}, "noise.range must be positive"),
        ({"range": -5.0}, "noise.range must be positive"),
        ({"misalignment": [1.0, 2.0]}, "misalignment must be 3 numbers"),
        ({"vrw": [[1.0]]}, "vrw must be a number or an"),
        ({"position_error_sd": -1.0}, "position_error_sd"),
        ({"vrw": "loud"}, "vrw"),
    ],
)
def test_bad_noise_parameters_name_the_field(kwargs: dict, match: str) -> None:
    with pytest.raises(gfimu.GfimuError, match=match):
        gfimu.AccelNoise(**kwargs)


def test_bad_gyro_and_datasheet_parameters() -> None:
    with pytest.raises(gfimu.GfimuError, match=r"gyro_noise\.arw"):
        gfimu.GyroNoise(arw=-1.0)
    with pytest.raises(gfimu.GfimuError, match=r"one value per axis"):
        gfimu.GyroNoise(bias=[0.0, 1.0])
    with pytest.raises(gfimu.GfimuError, match="vrw_m_s_sqrt_h"):
        gfimu.AccelNoise.from_datasheet(vrw_m_s_sqrt_h=-1.0)


def test_per_sensor_parameters_apply_per_sensor() -> None:
    lay = many_sensors(3)
    e = noise_only(lay, gfimu.AccelNoise(bias=[1.0, 2.0, 3.0]), 10.0, 1.0)
    np.testing.assert_array_equal(e, np.tile([1.0, 2.0, 3.0], (10, 1)))
    arr = np.array([1.0, 2.0, 3.0])
    noise = gfimu.AccelNoise(bias=arr)
    arr[0] = 99.0  # the model keeps its own read-only copy
    assert noise.bias[0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        noise.bias[0] = 5.0


@pytest.fixture
def limit():
    before = gfimu.memory_limit()
    yield
    gfimu.set_memory_limit(before)


def test_broadcast_parameters_are_checked_against_the_memory_limit(limit):
    gfimu.set_memory_limit(2**30)
    huge = np.broadcast_to(1e-3, (10**9,))
    with pytest.raises(gfimu.GfimuError, match=r"^noise\.vrw: a copy of its 1000000000 values would need"):
        gfimu.AccelNoise(vrw=huge)
    with pytest.raises(gfimu.GfimuError, match=r"^noise\.misalignment: .* would need"):
        gfimu.AccelNoise(misalignment=np.broadcast_to(1e-3, (10**9, 3)))
    with pytest.raises(
        gfimu.GfimuError, match=r"^gyro_noise\.arw: a copy of its 1000000000 values would need"
    ):
        gfimu.GyroNoise(arw=huge)
