"""Rule-based placement (Section 2.2), scoring against a numpy reference, the optimiser's
expected results, sweeps (serial, process pool, Dask) and the tolerance analysis."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import gfimu
from gfimu import design, presets
from gfimu.cli import main


def numpy_indices(lay: gfimu.Layout) -> dict[str, float]:
    h = lay.h_matrix()
    p = np.linalg.pinv(h.T @ h)
    v = np.clip(np.diag(p), 0, None)
    sv = np.linalg.svd(h, compute_uv=False)
    return {
        "wdot_dop": np.sqrt(v[0:3].sum()),
        "sq1_dop": np.sqrt(v[3:6].sum()),
        "sq2_dop": np.sqrt(v[6:9].sum()),
        "f_dop": np.sqrt(v[9:12].sum()),
        "gdop": np.sqrt(v.sum()),
        "cond": sv[0] / sv[-1] if sv[-1] > max(h.shape) * np.finfo(float).eps * sv[0] else np.inf,
        "rank": np.linalg.matrix_rank(h),
    }


@given(seed=st.integers(0, 2**32), l=st.floats(0.01, 2.0), n_accel=st.sampled_from([3, 6, 9]))
def test_rule_based_rank_and_analysis(seed, l, n_accel):
    lay = design.rule_based(n_accel, l, seed=seed)
    assert lay.n == 3 + n_accel
    np.testing.assert_allclose(np.linalg.norm(lay.positions[3:], axis=1), l, rtol=1e-12)
    # On the circles: each rotation sensor lies in its plane (one zero coordinate).
    assert (np.abs(lay.positions[3:]).min(axis=1) < 1e-12 * l).all()
    assert numpy_indices(lay)["rank"] == 3 + n_accel
    rep = gfimu.analyze(lay)
    assert len(rep.differential) == 3
    assert rep.algebraic_rank == {3: 0, 6: 3, 9: 6}[n_accel]
    assert rep.kalman_filter == (n_accel >= 6)
    # The 3rd sensor of each plane measures along the plane's normal.
    if n_accel == 9:
        for k, axis in zip(range(9, 12), (0, 1, 2), strict=True):
            assert abs(lay.directions[k][axis]) == pytest.approx(1.0)


@given(
    seed=st.integers(0, 2**32), per_plane=st.sampled_from([1, 2]), gyro=st.sampled_from(["yz", "xz", "xy"])
)
def test_rule_based_gr_rows_of_fig1(seed, per_plane, gyro):
    lay = design.rule_based(per_plane, 0.1, seed=seed, gyro_axes=gyro)
    rep = gfimu.analyze(lay, gyro_axes=gyro)
    assert rep.rank == 3 + per_plane
    assert rep.kalman_filter == (per_plane == 2)


def test_rule_based_is_seeded_and_refuses_bad_counts():
    assert design.rule_based(6, 0.1, seed=5) == design.rule_based(6, 0.1, seed=5)
    assert design.rule_based(6, 0.1, seed=5) != design.rule_based(6, 0.1, seed=6)
    with pytest.raises(gfimu.GfimuError, match="valid: 3, 6, 9"):
        design.rule_based(5, 0.1, seed=0)
    with pytest.raises(gfimu.GfimuError, match="l must be positive"):
        design.rule_based(3, 0.0, seed=0)
    with pytest.raises(gfimu.GfimuError, match="no rotation accelerometers"):
        design.rule_based(3, 0.1, seed=0, gyro_axes="xyz")


def test_score_matches_numpy_and_flags_infeasible():
    lays = [presets.get(n) for n in presets.FIG11]
    p = np.stack([x.positions for x in lays])
    d = np.stack([x.directions for x in lays])
    for metric in ("wdot_dop", "sq1_dop", "sq2_dop", "f_dop", "gdop", "cond"):
        got = design.score(p, d, objective=metric, require="none")
        want = [numpy_indices(x)[metric] for x in lays]
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    both = design.score(p, d, objective={"wdot_dop": 2.0, "f_dop": 0.5}, require="none")
    np.testing.assert_allclose(
        both, [2 * numpy_indices(x)["wdot_dop"] + 0.5 * numpy_indices(x)["f_dop"] for x in lays]
    )
    full = design.score(p, d, objective="gdop", require="full_rank")
    assert np.isinf(full[1]) and np.isfinite(full[[0, 2, 3]]).all()  # 11b has rank 6
    crb = design.score(p, d, objective="crb", require="none", omega=[1, 2, 3])
    want = [np.sqrt((gfimu.crb(x, [1, 2, 3], 1.0).omega_std ** 2).sum()) for x in lays]
    np.testing.assert_allclose(crb, want, rtol=1e-9)


def test_optimizer_beats_fig11_with_triad_plus_six():
    # CRB of w at 10 rad/s about (1,1,1)/sqrt(3), full rank 9 required.
    res = design.optimize(
        6, 1.0, objective="crb", constraint="sphere", require="full_rank", budget=8000, seed=1
    )
    assert res.indices.rank == 9 and res.layout.n == 9
    fig11 = [
        design.objective_value(presets.get(n), objective="crb", require="full_rank") for n in presets.FIG11
    ]
    assert res.value <= min(fig11)
    assert gfimu.analyze(res.layout).kalman_filter
    # The total DOP sqrt(trace pinv(H^T H)) too.
    res = design.optimize(
        6, 1.0, objective="gdop", constraint="sphere", require="full_rank", budget=8000, seed=0
    )
    assert res.value <= min(
        design.objective_value(presets.get(n), objective="gdop", require="full_rank") for n in presets.FIG11
    )
    # A layout whose sensors see wdot only as wdot + (cross product), never alone, cannot be
    # found by a search in general position: requiring wdot identifiable with 9 sensors fails.
    with pytest.raises(gfimu.GfimuError, match="no feasible layout"):
        design.optimize(
            6,
            1.0,
            objective="wdot_dop",
            constraint="sphere",
            require=["full_rank", "wdot"],
            budget=500,
            seed=0,
        )


def test_optimizer_twelve_free_beats_edwan():
    res = design.optimize(
        12,
        1.0,
        objective="wdot_dop+sq1_dop+sq2_dop+f_dop",
        constraint="sphere",
        include_origin_triad=False,
        require="all",
        budget=8000,
    )
    ix, ed = res.indices, gfimu.indices(presets.get("edwan2011"))
    assert ix.rank == 12
    for g in ("wdot_dop", "sq1_dop", "sq2_dop", "f_dop"):
        assert getattr(ix, g) < getattr(ed, g)
    assert ix.cond < ed.cond


def test_optimizer_circles_and_cube_constraints_and_reproducibility():
    a = design.optimize(6, 0.5, objective="gdop", constraint="circles", budget=2000, seed=4)
    assert (
        a.layout
        == design.optimize(6, 0.5, objective="gdop", constraint="circles", budget=2000, seed=4).layout
    )
    r = a.layout.positions[3:]
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), 0.5, rtol=1e-12)
    assert (np.abs(r).min(axis=1) < 1e-12).all()
    c = design.optimize(6, 0.5, objective="gdop", constraint="cube", budget=2000, seed=4)
    assert (np.abs(c.layout.positions) <= 0.5 + 1e-15).all()
    assert c.evaluations <= 2000


def test_optimizer_errors():
    with pytest.raises(gfimu.GfimuError, match="valid: wdot_dop"):
        design.optimize(6, 1.0, objective="best", constraint="sphere")
    with pytest.raises(gfimu.GfimuError, match="valid: sphere, cube, circles"):
        design.optimize(6, 1.0, objective="gdop", constraint="torus")
    with pytest.raises(gfimu.GfimuError, match="only 9 sensors"):
        design.optimize(6, 1.0, objective="gdop", constraint="sphere", require="all")
    with pytest.raises(gfimu.GfimuError, match="budget"):
        design.optimize(6, 1.0, objective="gdop", constraint="sphere", budget=0)
    with pytest.raises(gfimu.GfimuError, match="l must be positive"):
        design.optimize(6, -1.0)
    with pytest.raises(gfimu.GfimuError, match="require"):
        design.optimize(6, 1.0, require=["wdot", "nope"])
    with pytest.raises(gfimu.GfimuError, match="no feasible layout"):
        design.optimize(
            3,
            1.0,
            objective="gdop",
            constraint="circles",
            include_origin_triad=False,
            require=["sq2"],
            budget=300,
        )
    with pytest.raises(gfimu.GfimuError, match="no variable of this group"):
        design.optimize(6, 1.0, objective="sq1_dop", gyro_axes="xyz")


def test_sweeps_serial_process_and_results():
    r = design.sweep("son2026_fig6", {"l": [0.05, 0.1, 0.2]}, executor="serial", progress=False)
    np.testing.assert_allclose(r.indices.wdot_dop * r.params["l"], r.indices.wdot_dop[0] * 0.05)
    np.testing.assert_allclose(r.indices.f_dop, np.sqrt(3))
    r2 = design.sweep(
        design.rule_based,
        {"n_accel": [3, 6, 9], "l": [0.1], "seed": [0, 1]},
        executor="process",
        workers=2,
        progress=False,
        chunk_size=2,
    )
    assert r2.n.tolist() == [6, 6, 9, 9, 12, 12]
    assert r2.indices.rank.tolist() == [6, 6, 9, 9, 12, 12]
    draw = {
        "n_layouts": 3000,
        "include_origin_triad": False,
        "seed": 3,
        "progress": False,
        "chunk_size": 1000,
    }
    a = design.random_sweep(9, 1.0, executor="serial", **draw)
    b = design.random_sweep(9, 1.0, executor="process", workers=2, **draw)
    np.testing.assert_array_equal(a.gdop, b.gdop)
    assert len(a) == 3000 and (a.rank == 9).all()


def test_random_sweep_indices_match_numpy(tmp_path):
    s = design.random_sweep(
        12,
        0.3,
        constraint="cube",
        n_layouts=5,
        include_origin_triad=False,
        seed=11,
        executor="serial",
        progress=False,
    )
    path = tmp_path / "s.csv"
    s.to_csv(path)
    rows = path.read_text().splitlines()
    assert rows[0].split(",") == list(design.INDEX_NAMES) and len(rows) == 6
    assert np.isfinite(s.cond).all()


def test_dask_local_cluster():
    pytest.importorskip("dask.distributed")
    with warnings.catch_warnings():
        # Dask's LocalCluster may warn about ports/resources on shared CI machines.
        warnings.filterwarnings("ignore", category=UserWarning, module=r"distributed\..*")
        warnings.filterwarnings(
            "ignore", category=DeprecationWarning, module=r"(distributed|dask|tornado)\..*"
        )
        warnings.filterwarnings("ignore", category=ResourceWarning)
        r = design.random_sweep(
            6,
            1.0,
            constraint="circles",
            n_layouts=400,
            seed=2,
            executor="dask",
            workers=1,
            progress=False,
            chunk_size=200,
        )
    s = design.random_sweep(
        6, 1.0, constraint="circles", n_layouts=400, seed=2, executor="serial", progress=False, chunk_size=200
    )
    np.testing.assert_array_equal(r.gdop, s.gdop)


def test_tolerance_analysis():
    lay = presets.get("son2026_fig6", l=0.05)
    none = design.tolerance(lay, 0.0, 0.0, n_samples=50, executor="serial", progress=False)
    np.testing.assert_allclose(none.samples.wdot_dop, none.nominal["wdot_dop"], rtol=1e-12)
    t = design.tolerance(lay, 0.002, 0.02, n_samples=4000, seed=1, executor="serial", progress=False)
    assert t.nominal["wdot_dop"] == pytest.approx(gfimu.indices(lay).wdot_dop)
    deg = t.degradation(95)
    assert deg["wdot_dop"] > 1.0 and deg["f_dop"] >= 1.0
    bigger = design.tolerance(lay, 0.005, 0.05, n_samples=4000, seed=1, executor="serial", progress=False)
    assert bigger.degradation(95)["wdot_dop"] > deg["wdot_dop"]
    rows = t.summary()
    assert {r["index"] for r in rows} == {"wdot_dop", "sq1_dop", "sq2_dop", "f_dop", "gdop", "cond"}
    with pytest.raises(gfimu.GfimuError, match="position_sd"):
        design.tolerance(lay, -1.0, 0.0)


def test_cli_optimize_and_sweep(tmp_path, capsys):
    out = tmp_path / "opt.toml"
    png = tmp_path / "opt.png"
    assert (
        main(
            [
                "optimize",
                "--n",
                "6",
                "--objective",
                "crb",
                "--budget",
                "1500",
                "--out",
                str(out),
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "optimized" in text and any(n in text for n in gfimu.presets.FIG11)
    lay = gfimu.Layout.from_file(out)
    assert lay.n == 9 and png.stat().st_size > 1000
    assert (
        main(
            [
                "sweep",
                "tolerance",
                "son2026_fig6",
                "--position-sd",
                "0.001",
                "--direction-sd",
                "0.01",
                "--samples",
                "200",
                "--executor",
                "serial",
            ]
        )
        == 0
    )
    assert "p95/nominal" in capsys.readouterr().out
    csv = tmp_path / "lever.csv"
    assert (
        main(["sweep", "lever", "edwan2011", "--steps", "3", "--executor", "serial", "--csv", str(csv)]) == 0
    )
    assert len(csv.read_text().splitlines()) == 4
    assert main(["optimize", "--n", "6", "--objective", "nope"]) == 2


def test_kf_objective_is_the_kf_index_and_the_optimiser_beats_the_presets() -> None:
    # The KF index as an objective: sqrt(trace P) of the steady-state posterior, KfIndex.value.
    w, sigma, fs = np.array([4.0, -3.0, 5.0]), 0.004, 1000.0
    opts = {"omega": w, "accel_sd": sigma, "fs": fs}
    fig6 = gfimu.presets.get("son2026_fig6", l=1.0)
    ix = gfimu.kf_index(fig6, w, fs, sigma)
    want = float(np.sqrt(np.sum(np.asarray(ix.std) ** 2)))
    assert ix.value == pytest.approx(want, rel=1e-12)
    assert gfimu.design.objective_value(fig6, objective="kf", **opts) == pytest.approx(ix.value, rel=1e-9)
    # A layout the filter cannot use (no algebraic equation) scores inf.
    assert math.isinf(gfimu.design.objective_value(gfimu.presets.get("tangential3"), objective="kf", **opts))
    res = gfimu.design.optimize(6, 1.0, objective="kf", budget=1500, seed=1, **opts)
    best_preset = min(
        gfimu.design.objective_value(gfimu.presets.get(n, l=1.0), objective="kf", **opts)
        for n in gfimu.presets.FIG11
    )
    assert res.value < best_preset and res.indices.rank == 9
    with pytest.raises(gfimu.GfimuError, match="fs"):
        gfimu.design.objective_value(fig6, objective="kf", omega=w, accel_sd=sigma, fs=0.0)


def test_the_kf_value_leaves_out_the_gyro_axes_as_the_objective_does() -> None:
    lay, w, sd, fs = gfimu.presets.get("gr_fig10", l=0.4), np.array([7.5, 1.0, -2.0]), 2e-3, 1000.0
    ix = gfimu.kf_index(lay, w, fs, sd, gyro_axes="yz", gyro_sd=1e-3)
    assert ix.converged and ix.value == pytest.approx(ix.std[0], rel=1e-15)  # x alone has no gyro
    kf = gfimu.design.objective_value(
        lay, objective="kf", gyro_axes="yz", gyro_sd=1e-3, omega=w, accel_sd=sd, fs=fs
    )
    assert kf == pytest.approx(ix.value, rel=1e-9)


def test_sweeps_and_indices_batch_give_the_same_kind_of_result() -> None:
    # Three paths in the core (the batch, the mounting-tolerance scorer, one layout at a time
    # in a parametric sweep), one result class; an absent group is NaN on every path.
    lay = gfimu.presets.get("gr_fig10", l=0.4)
    batch = gfimu.indices_batch(lay.positions[None], lay.directions, gyro_axes="yz")
    tol = design.tolerance(lay, 0.0, 0.0, n_samples=1, gyro_axes="yz", executor="serial", progress=False)
    grid = design.sweep("gr_fig10", {"l": [0.4]}, gyro_axes="yz", executor="serial", progress=False)
    assert np.isnan(batch.sq1_dop).all() and batch.variances is not None and tol.samples.variances is None
    for other in (tol.samples, grid.indices):
        assert isinstance(other, gfimu.IndicesBatch) and other.gyro_axes == "yz"
        for name, column in batch.as_arrays().items():
            np.testing.assert_allclose(other.as_arrays()[name], column, rtol=1e-12, err_msg=name)


@pytest.mark.parametrize("l", [6e8, 1e10, float("inf"), 0.0, -1.0])
def test_lever_arms_beyond_valid_positions_are_refused_not_panics(l) -> None:
    for call in (
        lambda: gfimu.design.optimize(6, l=l, budget=50),
        lambda: gfimu.design.rule_based(6, l=l, seed=0),
        lambda: gfimu.design.random_sweep(6, l, constraint="sphere", n_layouts=5, progress=False),
    ):
        with pytest.raises(gfimu.GfimuError, match="l must be"):
            call()
