"""Extended and Hanson indices against an independent numpy computation, and their invariants."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import gfimu
from _reference import h_by_probing, pinv_indices, random_rotation, unknown_columns
from gfimu import presets

GYRO_SETS = ["", "x", "y", "z", "xy", "xz", "yz", "xyz"]


def random_layout(rng: np.random.Generator, n: int, l: float = 1.0) -> gfimu.Layout:
    return gfimu.Layout(rng.uniform(-l, l, (n, 3)), rng.normal(size=(n, 3)))


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 24),
    gyro=st.sampled_from(GYRO_SETS),
    l=st.floats(1e-3, 2.0),
)
def test_indices_match_numpy(seed, n, gyro, l) -> None:
    lay = random_layout(np.random.default_rng(seed), n, l)
    ix = gfimu.indices(lay, gyro_axes=gyro)
    cols = unknown_columns(gyro)
    ref = pinv_indices(h_by_probing(lay.positions, lay.directions)[:, cols])
    assert ix.variables == tuple(gfimu.VARIABLES[c] for c in cols)
    assert ix.rank == ref["rank"]
    # Identifiable: e_i lies in the row space of H, i.e. (pinv(H) H)_ii = 1.
    h = h_by_probing(lay.positions, lay.directions)[:, cols]
    proj = np.diag(np.linalg.pinv(h, rcond=max(h.shape) * np.finfo(float).eps) @ h)
    # gfimu's threshold is 1 - 1e-8; entries within rounding of it are not compared.
    clear = (proj > 1 - 1e-9) | (proj < 1 - 1e-7)
    if ref["cond"] < 1e6 or np.isinf(ref["cond"]):
        np.testing.assert_array_equal(ix.identifiable[clear], proj[clear] > 1 - 1e-8)
    if np.isfinite(ref["cond"]) and ref["cond"] < 1e6:
        assert ix.cond == pytest.approx(ref["cond"], rel=1e-7)
        scale = np.sqrt(np.outer(ref["var"], ref["var"])) + 1e-300
        assert np.all(np.abs(ix.covariance - ref["cov"]) <= 1e-6 * scale)
    # Group DOPs from the same per-variable variances (Eqs. 77-80, 82-84).
    for group, members in gfimu.model.GROUPS.items():
        idx = [ix.variables.index(v) for v in members if v in ix.variables]
        want = None if not idx else float(np.sqrt(np.sum(np.clip(np.diag(ix.covariance)[idx], 0, None))))
        got = ix.dop(group)
        assert (got is None) == (want is None)
        if want is not None:
            assert got == pytest.approx(want, rel=1e-12, abs=1e-300)


def test_gr_imu_drops_the_known_columns() -> None:
    lay = presets.get("edwan2011", l=0.2)
    full = lay.h_matrix()
    for gyro in GYRO_SETS:
        ix = gfimu.indices(lay, gyro_axes=gyro)
        cols = unknown_columns(gyro)
        ref = pinv_indices(full[:, cols])
        np.testing.assert_allclose(ix.covariance, ref["cov"], rtol=1e-9, atol=1e-12)
        assert ix.gyro_axes == gyro
    # Eq. 83: a single x gyro leaves exactly the wy_wz cross product; y and z gyros leave none.
    assert gfimu.indices(lay, gyro_axes="x").variables[2:3] == ("wy_wz",)
    assert gfimu.indices(lay, gyro_axes="yz").sq1_dop is None


@given(seed=st.integers(0, 2**32 - 1), l=st.floats(0.01, 5.0))
def test_invariants_rotation_and_lever_arm(seed, l) -> None:
    rng = np.random.default_rng(seed)
    lay = random_layout(rng, 14)
    ix = gfimu.indices(lay)
    if ix.rank < 12 or ix.cond > 1e4:
        return
    turned = gfimu.indices(lay.rotated(random_rotation(rng)))
    assert turned.wdot_dop == pytest.approx(ix.wdot_dop, rel=1e-9)
    assert turned.f_dop == pytest.approx(ix.f_dop, rel=1e-9)
    scaled = gfimu.indices(lay.scaled(l))
    # wdot and the quadratic columns of H scale with l, the f columns do not.
    assert scaled.wdot_dop == pytest.approx(ix.wdot_dop / l, rel=1e-8)
    assert scaled.sq1_dop == pytest.approx(ix.sq1_dop / l, rel=1e-8)
    assert scaled.sq2_dop == pytest.approx(ix.sq2_dop / l, rel=1e-8)
    assert scaled.f_dop == pytest.approx(ix.f_dop, rel=1e-8)


def test_hanson_matches_numpy_and_misses_what_h_sees() -> None:
    for name in presets.names():
        lay = presets.get(name, l=0.5)
        hx = gfimu.hanson_indices(lay)
        ref = pinv_indices(lay.j_matrix())
        assert hx.rank == ref["rank"]
        assert hx.wdot_dop == pytest.approx(np.sqrt(ref["var"][:3].sum()), rel=1e-9, abs=1e-12)
        assert hx.f_dop == pytest.approx(np.sqrt(ref["var"][3:].sum()), rel=1e-9, abs=1e-12)
        assert hx.cond == pytest.approx(ref["cond"], rel=1e-9)
    # Section 5: Hanson's index rates Fig. 11a and 11b alike; H says 11b is rank deficient.
    a, b = (gfimu.hanson_indices(presets.get(n)) for n in ("tan2001", "vaknin2016"))
    assert a == b or (a.wdot_dop == pytest.approx(b.wdot_dop) and a.cond == pytest.approx(b.cond))
    assert np.isinf(gfimu.indices(presets.get("vaknin2016")).cond)


def test_rank_deficient_layouts_are_not_errors() -> None:
    lay = gfimu.Layout(np.ones((4, 3)), np.tile([1.0, 0, 0], (4, 1)))
    ix = gfimu.indices(lay)
    assert np.isinf(ix.cond) and ix.rank == 1
    assert not ix.identifiable.any()
    assert np.all(np.isfinite(ix.covariance))


def test_identifiability_follows_the_paper() -> None:
    # Fig. 11b: wdot and the cross products are confounded (Table 2 shows pinv-split DOPs).
    ix = gfimu.indices(presets.get("vaknin2016"))
    ident = dict(zip(ix.variables, ix.identifiable, strict=True))
    assert not any(ident[v] for v in ("wdot_x", "wdot_y", "wdot_z", "wy_wz", "wx_wz", "wx_wy"))
    assert all(ident[v] for v in ("f_x", "f_y", "f_z"))
    # Fig. 7 (Edwan): all 12.
    assert gfimu.indices(presets.get("edwan2011")).identifiable.all()


def test_batch_equals_one_by_one() -> None:
    rng = np.random.default_rng(7)
    layouts = [gfimu.Layout(rng.uniform(-0.1, 0.1, (12, 3)), rng.normal(size=(12, 3))) for _ in range(50)]
    # The same (normalised) inputs on both paths, so the results must agree to the last bit.
    pos = np.stack([lay.positions for lay in layouts])
    dirs = np.stack([lay.directions for lay in layouts])
    for gyro in ("", "yz"):
        batch = gfimu.indices_batch(pos, dirs, gyro_axes=gyro)
        assert len(batch) == 50
        for b in range(0, 50, 7):
            one = gfimu.indices(layouts[b], gyro_axes=gyro)
            assert batch.cond[b] == one.cond
            assert batch.rank[b] == one.rank
            np.testing.assert_array_equal(batch.variances[b], np.clip(np.diag(one.covariance), 0, None))
            np.testing.assert_array_equal(batch.identifiable[b], one.identifiable)
            for group in ("wdot", "sq1", "sq2", "f"):  # NaN where the gyros leave the group known
                want = one.dop(group)
                assert batch.dop(group)[b] == want if want is not None else np.isnan(batch.dop(group)[b])
            assert batch.gdop[b] == pytest.approx(np.sqrt(np.trace(one.covariance)), rel=1e-14)
    # The caller's arrays are read, never written.
    before = (pos.copy(), dirs.copy())
    gfimu.indices_batch(pos, dirs)
    np.testing.assert_array_equal(pos, before[0])
    np.testing.assert_array_equal(dirs, before[1])
    # Shared directions broadcast; sq1 absent with y and z gyros.
    shared = gfimu.indices_batch(pos, dirs[0], gyro_axes="yz")
    assert np.isnan(shared.sq1_dop).all() and np.isfinite(shared.wdot_dop).all()
    assert shared.cond[3] == gfimu.indices(gfimu.Layout(pos[3], dirs[0]), gyro_axes="yz").cond


def test_batch_bad_input_names_layout_and_sensor() -> None:
    pos = np.zeros((3, 4, 3))
    dirs = np.tile([1.0, 0, 0], (3, 4, 1))
    bad = pos.copy()
    bad[2, 1, 0] = np.nan
    with pytest.raises(gfimu.GfimuError, match="layout 2, sensor 1, component 0"):
        gfimu.indices_batch(bad, dirs)
    zero = dirs.copy()
    zero[1, 3] = 0
    with pytest.raises(gfimu.GfimuError, match="layout 1, sensor 3"):
        gfimu.indices_batch(pos, zero)
    with pytest.raises(gfimu.GfimuError, match=r"\(B, N, 3\)"):
        gfimu.indices_batch(pos[..., :2], dirs[..., :2])
    with pytest.raises(gfimu.GfimuError, match="3-dimensional"):
        gfimu.indices_batch(pos[0], dirs[0])
    with pytest.raises(gfimu.GfimuError, match="shape of positions"):
        gfimu.indices_batch(pos, dirs[:2])
    with pytest.raises(gfimu.GfimuError, match="empty"):
        gfimu.indices_batch(np.zeros((0, 4, 3)), np.zeros((0, 4, 3)))
    with pytest.raises(gfimu.GfimuError, match="gyro_axes"):
        gfimu.indices_batch(pos, dirs, gyro_axes="xq")


def test_indices_refuse_non_layouts_and_bad_gyro() -> None:
    with pytest.raises(gfimu.GfimuError, match=r"gfimu\.Layout"):
        gfimu.indices(np.zeros((3, 3)))  # type: ignore[arg-type]
    with pytest.raises(gfimu.GfimuError, match="repeated"):
        gfimu.indices(presets.get("tan2001"), gyro_axes="yy")


def test_json_summary() -> None:
    d = gfimu.indices(presets.get("vaknin2016")).as_dict()
    assert d["cond"] == "inf" and d["rank"] == 6 and d["std"]["f_x"] == pytest.approx(np.sqrt(1 / 3))


@given(seed=st.integers(0, 2**32 - 1))
def test_degenerate_layouts_match_numpy(seed) -> None:
    """Subsets of presets with repeated sensors, rotated: repeated and zero singular values."""
    rng = np.random.default_rng(seed)
    base = presets.get(str(rng.choice(presets.names())), l=float(rng.choice([1.0, 0.3, 0.05])))
    k = int(rng.integers(1, base.n + 1))
    idx = rng.choice(base.n, size=k, replace=False)
    extra = int(rng.integers(0, k + 1))
    pos = np.vstack([base.positions[idx], base.positions[idx][:extra]])
    dirs = np.vstack([base.directions[idx], base.directions[idx][:extra]])
    if rng.random() < 0.5:
        rot = random_rotation(rng)
        pos, dirs = pos @ rot.T, dirs @ rot.T
    gyro = str(rng.choice(GYRO_SETS))
    lay = gfimu.Layout(pos, dirs)
    ix = gfimu.indices(lay, gyro_axes=gyro)
    ref = pinv_indices(lay.h_matrix()[:, unknown_columns(gyro)])
    assert ix.rank == ref["rank"]
    scale = max(np.max(np.abs(ref["cov"])), 1e-300)
    np.testing.assert_allclose(ix.covariance, ref["cov"], rtol=0, atol=1e-9 * scale)
    if np.isfinite(ref["cond"]):
        assert ix.cond == pytest.approx(ref["cond"], rel=1e-7)
    else:
        assert np.isinf(ix.cond)


def test_percentiles_are_checked_and_a_scalar_works():
    lay = presets.get("edwan2011", l=0.1)
    batch = gfimu.indices_batch(
        np.repeat(lay.positions[None], 3, axis=0), np.repeat(lay.directions[None], 3, axis=0)
    )
    for bad in ([-1], [101], [np.nan], "50", [[5, 50]], []):
        with pytest.raises(gfimu.GfimuError, match=r"q must be percentiles in \[0, 100\]|q must hold real"):
            batch.percentiles(bad)  # type: ignore[arg-type]
    assert batch.percentiles(50)["gdop"] == pytest.approx(batch.gdop[0])
    assert batch.percentiles([5, 95])["gdop"].shape == (2,)
