"""Monte Carlo over seeds and layouts: pooled statistics, executors, and the ratio to the indices."""

import math
import warnings

import numpy as np
import pytest

import gfimu
from gfimu import trajectories as tr

VRW = gfimu.AccelNoise.rba500(include_bias=False)


def fig11() -> dict[str, gfimu.Layout]:
    return {name: gfimu.presets.get(name) for name in gfimu.presets.FIG11}


def test_pooled_statistics_match_a_direct_computation() -> None:
    lays = {"fig6": gfimu.presets.get("son2026_fig6"), "edwan": gfimu.presets.get("edwan2011")}
    noise = gfimu.AccelNoise.rba500()  # with the per-run bias draw
    mc = gfimu.monte_carlo(
        lays, tr.coning(), 50.0, 4.0, noise=noise, seeds=[3, 5, 8], executor="serial", progress=False
    )
    assert mc.labels == ("fig6", "edwan") and mc.runs == 3 and mc.samples_per_run == 200
    for i, (_name, lay) in enumerate(lays.items()):
        errs = []
        for s in (3, 5, 8):
            sim = gfimu.simulate(lay, tr.coning(), 50.0, 4.0, noise=noise, seed=s)
            errs.append(gfimu.estimate_ls(lay, sim.y) - sim.truth)
        e = np.vstack(errs)
        np.testing.assert_allclose(mc.mean[i], e.mean(axis=0), rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(mc.std[i], e.std(axis=0), rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(mc.rms[i], np.sqrt((e**2).mean(axis=0)), rtol=1e-9)
        np.testing.assert_allclose(mc.run_std[i, 1], errs[1].std(axis=0), rtol=1e-9)
        np.testing.assert_allclose(mc.predicted_std[i], gfimu.ls_error_std(lay, float(noise.white_sd(50.0))))


def test_ratio_to_the_indices_is_one_for_white_noise_and_above_with_bias() -> None:
    mc = gfimu.monte_carlo(
        fig11(), tr.stationary(), 100.0, 20.0, noise=VRW, seeds=4, executor="serial", progress=False
    )
    n = 4 * 2000
    r = mc.ratio[np.isfinite(mc.ratio)]
    assert r.size == 4 * 12 - 9  # the nine zero columns have no ratio
    assert np.abs(r - 1).max() < 5 / math.sqrt(2 * n)
    biased = gfimu.monte_carlo(
        fig11(),
        tr.stationary(),
        100.0,
        20.0,
        noise=gfimu.AccelNoise.rba500(),
        seeds=4,
        executor="serial",
        progress=False,
    )
    # 1 mg of bias (9.8e-3 m/s^2) per sensor per run dwarfs 1.2e-3 m/s^2 of white noise.
    assert np.nanmedian(biased.ratio) > 3
    assert "ratio" in mc.table("tan2001")


def test_process_pool_gives_the_serial_result() -> None:
    args = (gfimu.presets.get("son2026_fig6"), tr.coning(), 50.0, 2.0)
    a = gfimu.monte_carlo(*args, noise=VRW, seeds=3, executor="serial", progress=False)
    b = gfimu.monte_carlo(*args, noise=VRW, seeds=3, executor="process", workers=2, progress=False)
    np.testing.assert_array_equal(a.std, b.std)
    np.testing.assert_array_equal(a.run_mean, b.run_mean)


def test_dask_local_cluster_gives_the_serial_result() -> None:
    pytest.importorskip("dask.distributed")
    args = (gfimu.presets.get("edwan2011"), tr.spin(), 50.0, 1.0)
    a = gfimu.monte_carlo(*args, noise=VRW, seeds=4, executor="serial", progress=False)
    with warnings.catch_warnings():
        # A LocalCluster may warn about ports or resources on a busy machine; not gfimu's.
        warnings.filterwarnings("ignore", category=UserWarning, module=r"distributed(\..*)?")
        warnings.filterwarnings("ignore", category=ResourceWarning)
        b = gfimu.monte_carlo(*args, noise=VRW, seeds=4, executor="dask", workers=2, progress=False)
    np.testing.assert_array_equal(a.std, b.std)


def custom_estimator(sim: gfimu.Simulation) -> np.ndarray:
    return np.asarray(sim.truth) + 1.0


def test_custom_estimator_and_gyros() -> None:
    mc = gfimu.monte_carlo(
        gfimu.presets.get("tan2001"),
        tr.spin(),
        20.0,
        1.0,
        noise=None,
        seeds=2,
        estimator=custom_estimator,
        executor="serial",
        progress=False,
    )
    np.testing.assert_allclose(mc.mean, 1.0)
    np.testing.assert_allclose(mc.std, 0.0, atol=1e-12)
    gr = gfimu.monte_carlo(
        gfimu.presets.get("gr_fig10"),
        tr.spin(3.0, (1, 0.5, 0.2)),
        50.0,
        1.0,
        noise=VRW,
        seeds=2,
        gyro_axes="yz",
        gyro_noise=gfimu.GyroNoise(arw=1e-4),
        executor="serial",
        progress=False,
    )
    x = gfimu.VARIABLES.index("wdot_x")
    assert np.isfinite(gr.ratio[0, x]) and abs(gr.ratio[0, x] - 1) < 0.2
    assert np.isnan(gr.predicted_std[0, gfimu.VARIABLES.index("wdot_y")])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"seeds": 0}, "seeds"),
        ({"seeds": []}, "seeds"),
        ({"seeds": [-1]}, "seeds"),
        ({"executor": "threads"}, "executor"),
        ({"estimator": "kalman"}, "estimator"),
    ],
)
def test_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(gfimu.GfimuError, match=match):
        gfimu.monte_carlo(
            gfimu.presets.get("tan2001"), tr.stationary(), 10.0, 1.0, noise=VRW, progress=False, **kwargs
        )
    with pytest.raises(gfimu.GfimuError, match="layouts"):
        gfimu.monte_carlo([], tr.stationary(), 10.0, 1.0, noise=VRW, progress=False)
    with pytest.raises(gfimu.GfimuError, match="fs"):
        gfimu.monte_carlo(gfimu.presets.get("tan2001"), tr.stationary(), -1.0, 1.0, noise=VRW, progress=False)
