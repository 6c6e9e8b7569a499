"""`gfimu simulate`, `gfimu estimate`, `gfimu plot` and `gfimu reproduce table4`."""

import json

import matplotlib
import numpy as np
import pytest

import gfimu
from gfimu.cli import main

matplotlib.use("Agg")


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_reproduce_table4(capsys) -> None:
    code, out, _ = run(capsys, "reproduce", "table4")
    assert code == 0
    assert "0.0009 / 0.0008650" in out and "0.0004250 / 0.0004325" in out and "All 48 entries agree" in out


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_simulate_then_estimate(capsys, tmp_path, suffix: str) -> None:
    sim_path = tmp_path / f"sim{suffix}"
    code, out, _ = run(
        capsys,
        "simulate",
        "son2026_fig6",
        "--l",
        "0.5",
        "--trajectory",
        "spin",
        "--set",
        "rate=3",
        "--set",
        "axis=0.6,0.8,0",
        "--fs",
        "200",
        "--duration",
        "2",
        "--noise",
        "rba500-vrw",
        "--seed",
        "4",
        "-o",
        str(sim_path),
    )
    assert code == 0 and "400 samples at 200 Hz of 9 accelerometers" in " ".join(out.split())
    sim = gfimu.Simulation.from_file(sim_path)
    lay = gfimu.presets.get("son2026_fig6", l=0.5)
    want = gfimu.simulate(
        lay,
        gfimu.trajectories.spin(3.0, (0.6, 0.8, 0.0)),
        200.0,
        2.0,
        noise=gfimu.AccelNoise.rba500(include_bias=False),
        seed=4,
    )
    np.testing.assert_array_equal(sim.y, want.y)
    est_path = tmp_path / f"est{suffix}"
    code, out, _ = run(capsys, "estimate", str(sim_path), "-o", str(est_path))
    assert code == 0 and "predicted std" in out and "wz2" in out
    if suffix == ".npz":
        with np.load(est_path) as z:
            np.testing.assert_allclose(z["estimate"], gfimu.estimate_ls(lay, want.y))
            assert json.loads(str(z["meta"]))["method"] == "ls"
    else:
        table = np.loadtxt(est_path, delimiter=",", comments="#")
        np.testing.assert_allclose(table[:, 1:], gfimu.estimate_ls(lay, want.y), rtol=1e-15, atol=1e-15)
    code, out, _ = run(capsys, "estimate", str(sim_path), "--method", "algebraic", "--prior", "1,1,0")
    assert code == 0 and "omega_x" in out
    code, out, _ = run(capsys, "estimate", str(sim_path), "--method", "differential")
    assert code == 0 and "omega_z" in out


def test_estimate_plain_outputs_with_a_layout(capsys, tmp_path) -> None:
    lay = gfimu.presets.get("edwan2011")
    x = np.random.default_rng(0).normal(size=(5, 12))
    y = x @ lay.h_matrix().T
    np.savetxt(tmp_path / "y.csv", y, delimiter=",")
    code, _, _ = run(
        capsys, "estimate", str(tmp_path / "y.csv"), "--layout", "edwan2011", "-o", str(tmp_path / "x.npz")
    )
    assert code == 0
    with np.load(tmp_path / "x.npz") as z:
        np.testing.assert_allclose(z["estimate"], x, atol=1e-10)
    code, _, err = run(capsys, "estimate", str(tmp_path / "y.csv"))
    assert code == 2 and "--layout" in err
    code, _, err = run(capsys, "estimate", str(tmp_path / "y.csv"), "--layout", "tan2001")
    assert code == 2 and "N = 9" in err


def test_simulate_refuses_bad_options(capsys, tmp_path) -> None:
    out = str(tmp_path / "s.npz")
    for argv, match in [
        (["--fs", "0"], "fs"),
        (["--duration", "-1"], "duration"),
        (["--noise-set", "vrw=-1"], "noise.vrw"),
        (["--noise-set", "loudness=3"], "unknown field"),
        (["--set", "spin=3"], "takes"),
        (["--set", "rate"], "KEY=VALUE"),
        (["--gyro-arw-deg-sqrt-h", "0.3"], "gyro_axes is empty"),
        (["--gyro-noise-set", "arw=1e-3"], "--gyro-arw-deg-sqrt-h"),
    ]:
        code, _, err = run(capsys, "simulate", "tan2001", "-o", out, *argv)
        assert code == 2 and match in err, (argv, err)


def test_plot_layout_and_errors(capsys, tmp_path) -> None:
    png = tmp_path / "layout.png"
    code, _, _ = run(capsys, "plot", "layout", "son2026_fig6", "--names", "-o", str(png))
    assert code == 0 and png.stat().st_size > 20_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    err_png = tmp_path / "errors.png"
    code, _, _ = run(
        capsys, "plot", "errors", "tan2001", "--duration", "5", "--noise", "rba500-vrw", "-o", str(err_png)
    )
    assert code == 0 and err_png.stat().st_size > 50_000


def test_plot_functions_return_figures(tmp_path) -> None:
    lay = gfimu.presets.get("gr_fig10")
    fig = gfimu.plots.plot_layout(lay)
    assert len(fig.axes) == 1 and fig.axes[0].name == "3d"
    assert gfimu.plots.sensor_kinds(lay) == ["origin"] * 3 + ["tangential", "centripetal"]
    with pytest.raises(gfimu.GfimuError, match=r"\(n, 12\)"):
        gfimu.plots.plot_errors(np.zeros(3), np.zeros((3, 11)))
    import matplotlib.pyplot as plt

    plt.close("all")
