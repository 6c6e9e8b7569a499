"""The simulator: exact outputs equal Eq. (2), the truth is self-consistent, runs are reproducible,
bad input is refused, results round-trip through files."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import gfimu
from gfimu import trajectories as tr

G = 9.80665


def direct(
    positions: np.ndarray, directions: np.ndarray, omega: np.ndarray, omega_dot: np.ndarray, f: np.ndarray
):
    """y[i, k] = d_k . (f_i + wdot_i x r_k + w_i x (w_i x r_k)) (Eqs. 1-2), by numpy cross products."""
    n, m = omega.shape[0], positions.shape[0]
    y = np.empty((n, m))
    for k in range(m):
        r = np.broadcast_to(positions[k], (n, 3))
        acc = f + np.cross(omega_dot, r) + np.cross(omega, np.cross(omega, r))
        y[:, k] = acc @ directions[k]
    return y


def random_layout(rng: np.random.Generator, n: int, l: float = 0.2) -> gfimu.Layout:
    return gfimu.Layout(rng.uniform(-l, l, (n, 3)), rng.normal(size=(n, 3)) + np.array([0, 0, 0.1]))


TRAJECTORIES = [
    tr.stationary(),
    tr.spin(5.0, (1, 1, 0)),
    tr.coning(3.0, 0.3),
    tr.projectile(),
    tr.sinusoidal(),
]


@pytest.mark.parametrize("traj", TRAJECTORIES, ids=lambda t: type(t).__name__)
def test_exact_outputs_are_eq_2(traj: tr.Trajectory) -> None:
    lay = random_layout(np.random.default_rng(1), 10)
    sim = gfimu.simulate(lay, traj, 200.0, 1.0)
    m = traj.evaluate(sim.t)
    want = direct(lay.positions, lay.directions, m.omega, m.omega_dot, m.f)
    np.testing.assert_allclose(sim.y, want, rtol=1e-12, atol=1e-12 * (1 + np.abs(want).max()))
    np.testing.assert_array_equal(sim.omega, m.omega)
    np.testing.assert_allclose(sim.t, np.arange(200) / 200.0, rtol=0, atol=1e-15)


@given(seed=st.integers(0, 2**32), n=st.integers(1, 16), rate=st.floats(-30, 30), beta=st.floats(-1, 1))
def test_exact_outputs_are_eq_2_for_random_layouts(seed: int, n: int, rate: float, beta: float) -> None:
    lay = random_layout(np.random.default_rng(seed), n, l=1.0)
    traj = tr.coning(rate, beta)
    sim = gfimu.simulate(lay, traj, 50.0, 0.2)
    m = traj.evaluate(sim.t)
    want = direct(lay.positions, lay.directions, m.omega, m.omega_dot, m.f)
    np.testing.assert_allclose(sim.y, want, atol=1e-12 * (1 + np.abs(want).max()))


def test_truth_is_self_consistent() -> None:
    lay = gfimu.presets.get("son2026_fig6", l=0.1)
    fs = 2000.0
    sim = gfimu.simulate(
        lay, tr.projectile(roll_rate_hz=5.0, pitch_yaw_hz=2.0, pitch_yaw_amplitude=0.2), fs, 1.0
    )
    w, x = sim.omega, sim.truth
    np.testing.assert_array_equal(
        x[:, 3:9],
        np.column_stack(
            [
                w[:, 1] * w[:, 2],
                w[:, 0] * w[:, 2],
                w[:, 0] * w[:, 1],
                w[:, 0] ** 2,
                w[:, 1] ** 2,
                w[:, 2] ** 2,
            ]
        ),
    )
    # wdot is the derivative of w: second-order central differences in the interior.
    fd = (w[2:] - w[:-2]) * (fs / 2.0)
    np.testing.assert_allclose(x[1:-1, :3], fd, atol=1e-4 * np.abs(x[:, :3]).max())
    # The outputs are H x of the truth (the rows of H for the nominal geometry).
    np.testing.assert_allclose(sim.y, x @ lay.h_matrix().T, atol=1e-11)


def test_same_seed_same_samples_and_streams_per_sensor() -> None:
    lay = gfimu.presets.get("edwan2011", l=0.05)
    noise = gfimu.AccelNoise(
        vrw=1e-3, bias_sd=1e-2, bias_instability=1e-3, bias_instability_tau=5.0, misalignment_sd=1e-3
    )
    traj = tr.coning()
    a = gfimu.simulate(lay, traj, 100.0, 2.0, noise=noise, seed=11)
    b = gfimu.simulate(lay, traj, 100.0, 2.0, noise=noise, seed=11)
    np.testing.assert_array_equal(a.y, b.y)
    c = gfimu.simulate(lay, traj, 100.0, 2.0, noise=noise, seed=12)
    assert not np.any(a.y == c.y)
    # Sensor k's noise does not depend on the sensors after it.
    sub = gfimu.simulate(lay.select(range(5)), traj, 100.0, 2.0, noise=noise, seed=11)
    np.testing.assert_array_equal(sub.y, a.y[:, :5])
    # Switching a source off leaves the others' samples unchanged.
    white = gfimu.simulate(lay, traj, 100.0, 2.0, noise=gfimu.AccelNoise(vrw=1e-3), seed=11)
    white_and_bias = gfimu.simulate(
        lay, traj, 100.0, 2.0, noise=gfimu.AccelNoise(vrw=1e-3, bias_sd=1e-2), seed=11
    )
    np.testing.assert_allclose(white_and_bias.y - white.y, np.tile(white_and_bias.bias, (200, 1)), atol=1e-15)


def test_noise_none_and_a_perfect_model_are_exact() -> None:
    lay = gfimu.presets.get("tan2001")
    a = gfimu.simulate(lay, tr.spin(), 100.0, 1.0, noise=None)
    b = gfimu.simulate(lay, tr.spin(), 100.0, 1.0, noise=gfimu.AccelNoise())
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.accel_sd, 0.0)


def test_from_arrays_uses_its_own_rate_and_length() -> None:
    fs = 50.0
    t = np.arange(100) / fs + 3.0
    w = np.column_stack([np.sin(t), np.cos(t), 0.5 * t])
    wd = np.column_stack([np.cos(t), -np.sin(t), np.full_like(t, 0.5)])
    f = np.tile([0.0, 0.0, -G], (100, 1))
    traj = tr.from_arrays(t, w, wd, f)
    lay = gfimu.presets.get("edwan2011")
    sim = gfimu.simulate(lay, traj)
    assert sim.n == 100 and sim.fs == pytest.approx(fs)
    np.testing.assert_allclose(sim.t, t, atol=1e-12)
    np.testing.assert_allclose(sim.omega, w, atol=1e-12)
    np.testing.assert_allclose(sim.y, direct(lay.positions, lay.directions, w, wd, f), atol=1e-11)
    with pytest.raises(gfimu.GfimuError, match="trajectory ends"):
        gfimu.simulate(lay, traj, fs, 3.0)


def test_gyros_measure_their_axes() -> None:
    lay = gfimu.presets.get("gr_fig10")
    noise = gfimu.GyroNoise(arw=1e-3, bias=(0.0, 0.01, -0.02), range=12.0)
    sim = gfimu.simulate(
        lay, tr.spin(10.0, (0.6, 0.8, 0.0)), 400.0, 50.0, gyro_axes="zy", gyro_noise=noise, seed=3
    )
    assert sim.gyro_axes == "yz"
    assert np.all(np.isnan(sim.gyro[:, 0]))
    err = sim.gyro[:, 1:] - sim.omega[:, 1:]
    np.testing.assert_allclose(err.mean(axis=0), [0.01, -0.02], atol=5 * 1e-3 * np.sqrt(400) / np.sqrt(sim.n))
    sd = err.std(axis=0)
    np.testing.assert_allclose(sd[1], 1e-3 * np.sqrt(400.0), rtol=5 / np.sqrt(2 * sim.n))
    # w_y = 8 rad/s is within range; a 12 rad/s range clips a 15 rad/s rate.
    fast = gfimu.simulate(
        lay, tr.spin(15.0, (0, 1, 0)), 100.0, 0.1, gyro_axes="yz", gyro_noise=gfimu.GyroNoise(range=12.0)
    )
    np.testing.assert_array_equal(fast.gyro[:, 1], 12.0)
    assert gfimu.simulate(lay, tr.spin(), 100.0, 0.1).gyro is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"fs": 0.0}, "fs must be positive"),
        ({"fs": -5.0}, "fs must be positive"),
        ({"fs": float("nan")}, "fs must be positive"),
        ({"fs": float("inf")}, "fs must be positive"),
        ({"duration": 0.0}, "duration must be positive"),
        ({"duration": -1.0}, "duration must be positive"),
        ({"duration": float("nan")}, "duration must be positive"),
        ({"duration": 0.001}, "at least one sample"),
        ({"fs": 1e300, "duration": 1e300}, "more than any machine"),
        ({"fs": 1e6, "duration": 1e7}, "GiB"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"seed": 2**64}, "seed"),
        ({"gyro_noise": gfimu.GyroNoise(arw=1e-3)}, "gyro_axes is empty"),
        ({"gyro_axes": "xx"}, "gyro_axes"),
        ({"noise": "rba500"}, "AccelNoise"),
    ],
)
def test_bad_input_is_refused(kwargs: dict, match: str) -> None:
    args = {"fs": 100.0, "duration": 1.0} | kwargs
    with pytest.raises(gfimu.GfimuError, match=match):
        gfimu.simulate(gfimu.presets.get("tan2001"), tr.stationary(), **args)


def test_layout_and_trajectory_must_be_gfimu_objects() -> None:
    with pytest.raises(gfimu.GfimuError, match="layout"):
        gfimu.simulate(np.zeros((3, 3)), tr.stationary(), 100.0, 1.0)  # type: ignore[arg-type]
    with pytest.raises(gfimu.GfimuError, match="trajectory"):
        gfimu.simulate(gfimu.presets.get("tan2001"), "coning", 100.0, 1.0)  # type: ignore[arg-type]
    with pytest.raises(gfimu.GfimuError, match="duration"):
        gfimu.simulate(gfimu.presets.get("tan2001"), tr.coning(), 100.0)


def test_per_sensor_noise_must_fit_the_layout() -> None:
    noise = gfimu.AccelNoise(vrw=np.full(4, 1e-3))
    with pytest.raises(gfimu.GfimuError, match="one value per sensor"):
        gfimu.simulate(gfimu.presets.get("tan2001"), tr.stationary(), 100.0, 1.0, noise=noise)


def test_results_are_read_only_and_inputs_untouched() -> None:
    pos = np.array([[0.0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]])
    dirs = np.array([[1.0, 0, 0], [0, 2.0, 0], [0, 0, 1.0]])
    before = (pos.copy(), dirs.copy())
    bias = np.array([1e-3, 2e-3, 3e-3])
    lay = gfimu.Layout(pos, dirs)
    sim = gfimu.simulate(lay, tr.coning(), 100.0, 0.5, noise=gfimu.AccelNoise(bias=bias), seed=1)
    np.testing.assert_array_equal(pos, before[0])
    np.testing.assert_array_equal(dirs, before[1])
    np.testing.assert_array_equal(bias, [1e-3, 2e-3, 3e-3])
    for arr in (sim.t, sim.y, sim.truth, sim.omega):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1.0


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_files_round_trip(tmp_path, suffix: str) -> None:
    lay = gfimu.presets.get("gr_fig10", l=0.3)
    sim = gfimu.simulate(
        lay,
        tr.coning(),
        100.0,
        0.5,
        noise=gfimu.AccelNoise.rba500(),
        seed=5,
        gyro_axes="yz",
        gyro_noise=gfimu.GyroNoise(arw=1e-4),
    )
    path = tmp_path / f"run{suffix}"
    sim.to_file(path)
    back = gfimu.Simulation.from_file(path)
    for name in ("t", "y", "truth", "omega", "gyro", "accel_sd"):
        np.testing.assert_array_equal(getattr(back, name), getattr(sim, name))
    assert back.layout == lay and back.fs == sim.fs and back.seed == 5 and back.gyro_axes == "yz"
    if suffix == ".npz":
        np.testing.assert_array_equal(back.bias, sim.bias)
    with pytest.raises(gfimu.GfimuError, match=r"\.npz or \.csv"):
        sim.to_file(tmp_path / "run.txt")
    (tmp_path / "bad.csv").write_text("1,2,3\n")
    with pytest.raises(gfimu.GfimuError, match="not a gfimu simulation"):
        gfimu.Simulation.from_file(tmp_path / "bad.csv")
