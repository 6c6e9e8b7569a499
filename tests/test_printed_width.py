"""Every result a user prints fits in 100 columns: one example of every class of the package that
prints itself (its own ``__str__``) and of every class the top-level namespace exports. A new
such class without an example here fails the test."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from collections.abc import Callable

import numpy as np
import pytest

import gfimu

WIDTH = 100


def _fig6() -> gfimu.Layout:
    return gfimu.presets.get("son2026_fig6", l=0.05)


def _sim() -> gfimu.Simulation:
    return gfimu.simulate(
        _fig6(),
        gfimu.trajectories.spin(10.0, (1, 2, 3)),
        1000.0,
        0.2,
        noise=gfimu.AccelNoise.rba500(),
        seed=1,
    )


def _calibration() -> gfimu.calibration.ArrayCalibration:
    """A calibration of the MIMU4444 layout with the widest numbers a board gives (negative
    biases, stds in exponent notation), without running the fit."""
    lay = gfimu.io.mimu4444_layout()
    rng = np.random.default_rng(0)
    n, m = lay.n, 24
    gnames = tuple(f"imu{k // 3 + 1}.g{'xyz'[k % 3]}" for k in range(m))
    return gfimu.calibration.ArrayCalibration(
        names=lay.names,
        accel_bias=rng.uniform(-0.7, 0.7, n),
        accel_bias_std=rng.uniform(1e-5, 3e-3, n),
        accel_gain=rng.uniform(0.99, 1.01, n),
        accel_gain_std=rng.uniform(1e-5, 5e-4, n),
        accel_directions=lay.directions + rng.normal(0, 3e-3, (n, 3)),
        accel_directions_std=rng.uniform(1e-8, 5e-4, (n, 3)),
        accel_positions=lay.positions * 1.07 - 0.0005,
        accel_positions_std=rng.uniform(1e-5, 1.2e-4, (n, 3)),
        accel_noise_sd=rng.uniform(0.03, 0.12, n),
        accel_dynamic_sd=rng.uniform(1.0, 1.7, n),
        accel_static_rms=rng.uniform(3e-4, 0.0115, n),
        gyro_names=gnames,
        gyro_bias=rng.uniform(-0.04, 0.04, m),
        gyro_bias_std=rng.uniform(5e-5, 3e-4, m),
        gyro_gain=rng.uniform(0.98, 1.02, m),
        gyro_gain_std=rng.uniform(7e-4, 1.1e-3, m),
        gyro_directions=np.tile(np.eye(3), (8, 1)) + rng.normal(0, 1e-2, (m, 3)),
        gyro_directions_std=rng.uniform(3e-6, 1.3e-3, (m, 3)),
        gyro_time_offset=np.full(m, -1.5202e-3),
        gyro_time_offset_std=np.full(m, 1.4e-5),
        gyro_noise_sd=rng.uniform(1e-3, 1e-2, m),
        gyro_dynamic_sd=rng.uniform(0.14, 0.17, m),
        status={"bias": ("estimated",) * n, "position": ("from prior",) * n},
        summary={
            "source": "a_long_recording_name_exp_1.bin",
            "prior": "another_board_calibration.toml",
            "intervals": 21,
            "dynamic_samples": 8777,
            "iterations": 7,
            "converged": True,
            "reference": "nominal layout",
            "gauges": "rotation, origin (per axis, 3 classes of channels), scale (gyro)",
            "static_rms": 2.97e-3,
            "static_variance_factor": 2.47,
            "static_gyro_rms": 4.3e-4,
            "dynamic_rms": 1.208,
            "dynamic_gyro_rms": 0.1469,
        },
    )


def _rate() -> gfimu.RateEstimate:
    sim = _sim()
    lay = gfimu.io.mimu4444_layout()
    y = gfimu.simulate(lay, gfimu.trajectories.spin(3.0, (0, 0, 1)), 62.5, 2.0, seed=2).y
    rec = gfimu.io.ArrayRecording(t=np.arange(y.shape[0]) / 62.5, accel=y, layout=lay)
    del sim
    return gfimu.estimate_rate(
        rec, "tracker", use_gyro=False, accel_sd=0.05, omega0=[0, 0, 3.0], progress=False
    )


def _ekf() -> gfimu.DifferentialAlgebraicEkf:
    return gfimu.DifferentialAlgebraicEkf(_fig6(), fs=1000.0, accel_sd=0.004, omega0=[3.0, -4.0, 5.0])


def _analysis() -> gfimu.LayoutAnalysis:
    return gfimu.analyze(_fig6())


#: One example per class, by qualified name.
EXAMPLES: dict[str, Callable[[], object]] = {
    "gfimu.analysis.DifferentialEquation": lambda: _analysis().differential[0],
    "gfimu.analysis.AlgebraicEquation": lambda: _analysis().algebraic[0],
    "gfimu.analysis.LayoutAnalysis": _analysis,
    "gfimu.calibration.result.ArrayCalibration": _calibration,
    "gfimu.cramer_rao.CramerRaoBound": lambda: gfimu.crb(_fig6(), np.tile([3.0, -4.0, 5.0], (7, 1)), 0.004),
    "gfimu.design.optimizer.OptimizeResult": lambda: gfimu.design.optimize(
        6, l=0.05, objective="crb", seed=0, budget=300
    ),
    "gfimu.design.sweeps.SweepResult": lambda: gfimu.design.sweep(
        "son2026_fig6", {"l": [0.01, 0.05, 0.1]}, executor="serial", progress=False
    ),
    "gfimu.design.sweeps.ToleranceResult": lambda: gfimu.design.tolerance(
        _fig6(), 1e-4, 1e-3, n_samples=20, executor="serial", progress=False
    ),
    "gfimu.ekf.EkfResult": lambda: _ekf().run(_sim().y),
    "gfimu.ekf.EkfStep": lambda: _ekf().step(_sim().y[0]),
    "gfimu.ekf.DifferentialAlgebraicEkf": _ekf,
    "gfimu.ekf.KfIndex": lambda: gfimu.kf_index(_fig6(), [3, -4, 5], 1000.0, 0.004),
    "gfimu.indices.Indices": lambda: gfimu.indices(_fig6()),
    "gfimu.indices.HansonIndices": lambda: gfimu.hanson_indices(_fig6()),
    "gfimu.indices.IndicesBatch": lambda: gfimu.indices_batch(
        np.random.default_rng(0).uniform(-0.05, 0.05, (50, 12, 3)),
        np.random.default_rng(1).normal(size=(50, 12, 3)),
    ),
    "gfimu.io.recording.ArrayRecording": lambda: gfimu.io.read_mimu4444("data/mimu4444/exp_1.bin"),
    "gfimu.layout.Layout": lambda: gfimu.io.mimu4444_layout(),
    "gfimu.ml.MLEstimate": lambda: gfimu.estimate_ml(_fig6(), _sim().y[:20], [3.0, -4.0, 5.0], 0.004),
    "gfimu.ml.MlEstimator": lambda: gfimu.MlEstimator(_fig6(), 0.004),
    "gfimu.montecarlo.MonteCarloResult": lambda: gfimu.monte_carlo(
        {"fig6": _fig6()},
        gfimu.trajectories.spin(10.0, (1, 2, 3)),
        500.0,
        0.1,
        noise=gfimu.AccelNoise.rba500(),
        seeds=2,
        executor="serial",
        progress=False,
    ),
    "gfimu.nav.Navigation": lambda: gfimu.nav.strapdown(_sim().t, _sim().omega, _sim().truth[:, 9:12]),
    "gfimu.noise.AccelNoise": gfimu.AccelNoise.rba500,
    "gfimu.noise.GyroNoise": lambda: gfimu.GyroNoise.from_datasheet(arw_deg_sqrt_h=0.2, bias_deg_h=10.0),
    "gfimu.rate.MotionModel": gfimu.MotionModel,
    "gfimu.rate.RateEstimate": _rate,
    "gfimu.sim.Simulation": _sim,
}


def _printing_classes() -> set[str]:
    """The classes of the package with their own ``__str__``, and those ``gfimu`` exports."""
    names = set()
    for info in pkgutil.walk_packages(gfimu.__path__, "gfimu."):
        if info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for cls in vars(module).values():
            if inspect.isclass(cls) and cls.__module__ == module.__name__ and "__str__" in vars(cls):
                names.add(f"{cls.__module__}.{cls.__qualname__}")
    for name in gfimu.__all__:
        obj = getattr(gfimu, name)
        if inspect.isclass(obj) and not issubclass(obj, BaseException):
            names.add(f"{obj.__module__}.{obj.__qualname__}")
    return names


def test_every_printing_class_has_an_example() -> None:
    missing = _printing_classes() - set(EXAMPLES)
    assert not missing, f"add an example to EXAMPLES for {sorted(missing)}"


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_str_fits_in_100_columns(name: str, monkeypatch) -> None:
    monkeypatch.chdir(__import__("pathlib").Path(__file__).resolve().parent.parent)
    obj = EXAMPLES[name]()
    assert f"{type(obj).__module__}.{type(obj).__qualname__}" == name
    text = str(obj)
    assert text.strip(), name
    wide = [line for line in text.splitlines() if len(line) > WIDTH]
    assert not wide, f"{name}: {len(wide)} lines over {WIDTH} columns, e.g.\n{wide[0]}"
    assert "array(" not in text and "np.float64" not in text, text


# -- what some results say ----------------------------------------------------------------------


def test_a_layout_prints_its_sensor_table() -> None:
    text = str(_fig6())
    lines = text.splitlines()
    assert lines[0] == "Son, Han & Hwang 2026 Fig. 6, origin triad + 6 (9 accelerometers)"
    assert lines[1].split() == ["sensor", "x", "(mm)", "y", "(mm)", "z", "(mm)", "d_x", "d_y", "d_z"]
    # One row per sensor: its name, position in mm and unit direction, as the layout holds them.
    lay = _fig6()
    for line, name, r, d in zip(lines[2:], lay.names, lay.positions, lay.directions, strict=True):
        cells = line.split()
        assert cells[0] == name
        np.testing.assert_allclose([float(c) for c in cells[1:4]], 1e3 * r, atol=5e-4)
        np.testing.assert_allclose([float(c) for c in cells[4:]], d, atol=5e-5)
    # Metres for a large array; the gyro hint in the heading.
    big = gfimu.presets.get("gr_fig10")
    assert "x (m)" in str(big) and "meant for gyros on yz" in _flat(str(big))
    assert repr(lay) == "Layout(n=9, title='Son, Han & Hwang 2026 Fig. 6, origin triad + 6')"


def _cli(capsys, argv: list[str]) -> str:
    from gfimu.cli import main

    assert main(argv) == 0
    out = capsys.readouterr().out
    assert max(len(line) for line in out.splitlines()) <= WIDTH, out
    return out


def _flat(text: str) -> str:
    return " ".join(text.split())


def test_optimize_says_where_crb_and_kf_are_evaluated(capsys) -> None:
    out = _flat(_cli(capsys, ["optimize", "--n", "3", "--objective", "crb", "--budget", "200"]))
    assert "evaluated at w = 10 rad/s about (1, 1, 1), accelerometer noise 1 m/s^2 per sample" in out
    out = _cli(
        capsys, ["optimize", "--n", "3", "--objective", "kf", "--budget", "200", "--omega", "1", "2", "3"]
    )
    assert "evaluated at w = (1, 2, 3) rad/s" in out and "1000 Hz" in out
    out = _cli(capsys, ["optimize", "--n", "3", "--objective", "gdop", "--budget", "200"])
    assert "evaluated at" not in out


def test_estimate_shows_the_part_of_the_mean_error_the_simulated_bias_causes(capsys, tmp_path) -> None:
    run = tmp_path / "run.npz"
    _cli(capsys, ["simulate", "son2026_fig6", "--trajectory", "coning", "-o", str(run)])
    out = _cli(capsys, ["estimate", str(run), "--method", "ls"])
    assert "from bias" in out and "the simulated accelerometer biases" in _flat(out)
    # The bias part is H's pseudo-inverse applied to the run's biases (least squares is linear).
    sim = gfimu.Simulation.from_file(run)
    expected = np.linalg.pinv(sim.layout.h_matrix()) @ np.asarray(sim.bias)
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line[:1].isalpha()}
    for j, name in enumerate(gfimu.VARIABLES):
        assert float(rows[name][2]) == pytest.approx(expected[j], abs=2e-7)
    white = tmp_path / "white.npz"
    _cli(capsys, ["simulate", "son2026_fig6", "--noise", "rba500-vrw", "-o", str(white)])
    assert "from bias" not in _cli(capsys, ["estimate", str(white), "--method", "ls"])
