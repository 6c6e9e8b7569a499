"""`gfimu.analyze` on every preset against what the paper says of it (Figs. 3, 5-10; Eqs. 11-13,
25-27, 34-39, 55-63, 67-70), with the paper's equations checked as identities of a measurement
matrix built here from the vector formula y = d.(f + wdot x r + w x (w x r))."""

import json

import numpy as np
import pytest

import gfimu
from gfimu import presets
from gfimu.cli import main

# Columns of the 12-variable vector (the columns of H, Eq. 73).
V = {name: i for i, name in enumerate(gfimu.VARIABLES)}
Q_NAMES = ("wy_wz", "wx_wz", "wx_wy", "wx2", "wy2", "wz2")


def h_direct(lay: gfimu.Layout) -> np.ndarray:
    """H by probing the vector formula with unit variable vectors (independent of the core)."""
    h = np.zeros((lay.n, 12))
    pairs = {3: (1, 2), 4: (0, 2), 5: (0, 1), 6: (0, 0), 7: (1, 1), 8: (2, 2)}
    for k, (r, d) in enumerate(zip(lay.positions, lay.directions, strict=True)):
        for j in range(12):
            if j < 3:
                a = np.cross(np.eye(3)[j], r)
            elif j < 9:
                m = np.zeros((3, 3))
                m[pairs[j]] = m[pairs[j][::-1]] = 1.0
                a = m @ r - np.trace(m) * r  # (w.r) w - |w|^2 r with the monomial set to 1
            else:
                a = np.eye(3)[j - 9]
            h[k, j] = d @ a
    return h


def combo(lay: gfimu.Layout, sensors: dict[str, float]) -> np.ndarray:
    """sum_k a_k h_k for named sensors."""
    a = np.zeros(lay.n)
    for name, c in sensors.items():
        a[lay.names.index(name)] = c
    return a @ h_direct(lay)


def target(**coefs: float) -> np.ndarray:
    t = np.zeros(12)
    for k, c in coefs.items():
        t[V[k]] = c
    return t


def assert_identity(lay, sensors, **coefs):
    np.testing.assert_allclose(combo(lay, sensors), target(**coefs), atol=1e-12)


def algebraic_span(rep: gfimu.LayoutAnalysis) -> np.ndarray:
    """Rows of quadratic coefficients of the reported algebraic equations (gyro suffix dropped)."""
    names = gfimu.analysis.QUADRATIC_TERMS
    rows = []
    for e in rep.algebraic:
        row = np.zeros(6)
        for k, c in e.quadratic.items():
            row[names.index(k.removesuffix("(gyro)"))] = c
        rows.append(row)
    return np.array(rows).reshape(-1, 6)


def in_span(rows: np.ndarray, v: np.ndarray) -> bool:
    if rows.size == 0:
        return bool(np.allclose(v, 0))
    coef, *_ = np.linalg.lstsq(rows.T, v, rcond=None)
    return bool(np.allclose(rows.T @ coef, v, atol=1e-9))


def quad_vector(**coefs: float) -> np.ndarray:
    return np.array([coefs.get(n, 0.0) for n in Q_NAMES])


@pytest.mark.parametrize("name", presets.names())
@pytest.mark.parametrize("l", [1.0, 0.07])
def test_reported_equations_are_identities_of_the_model(name, l):
    lay = presets.get(name, l=l)
    rep = gfimu.analyze(lay, gyro_axes=lay.gyro_axes)
    qn = gfimu.analysis.QUADRATIC_TERMS
    for d in rep.differential:
        # sum a_k y_k = wdot_i - sum b_j q_j  (the b_j are the equation's quadratic coefficients)
        want = target(**{f"wdot_{d.axis}": 1.0})
        for k, c in d.quadratic.items():
            want[3 + qn.index(k.removesuffix("(gyro)"))] = -c
        for k, c in d.known.items():
            want[V[k]] = -c
        np.testing.assert_allclose(combo(lay, d.sensors), want, atol=1e-9)
    for e in rep.algebraic:
        want = np.zeros(12)
        for k, c in e.quadratic.items():
            want[3 + qn.index(k.removesuffix("(gyro)"))] = c
        for k, c in e.known.items():
            want[V[k]] = c
        np.testing.assert_allclose(combo(lay, e.sensors), want, atol=1e-9)
    # Identifiability agrees with an SVD of the independent H.
    h = h_direct(lay)[:, [V[v] for v in rep.unknowns]]
    assert np.linalg.matrix_rank(h, tol=1e-9) == rep.rank
    d = rep.as_dict()
    assert json.loads(json.dumps(d))["kalman_filter"] == rep.kalman_filter


def test_tangential3_fig5_only_differential_equations():
    lay = presets.get("tangential3", l=0.5)
    rep = gfimu.analyze(lay)
    assert [d.axis for d in rep.differential] == ["x", "y", "z"]
    assert rep.algebraic_rank == 0 and not rep.kalman_filter
    # Eq. 25: wdot_z = (y1 - y_O2)/l - wx wy, with y1 the tangential sensor at +l e_x.
    assert_identity(lay, {"+x:y": 2.0, "O:y": -2.0}, wdot_z=1.0, wx_wy=1.0)
    assert "3 rotation accelerometers: only differential equations for wdot_x, wdot_y, wdot_z" in rep.summary
    assert "no algebraic equation" in rep.summary and "centripetal" in rep.summary
    assert "cannot estimate" in rep.summary


def test_section_3_2_single_plane_variants():
    # Eqs. 22-27: tangential, centripetal and diagonal sensors at +l e_x in the xy plane.
    l = 0.2
    tri = presets.get("tangential3", l=l).select(["O:x", "O:y", "O:z"])
    s = 1 / np.sqrt(2)
    cen = tri.concat(gfimu.Layout([[l, 0, 0]], [[-1, 0, 0]], ["y2"]))
    rep = gfimu.analyze(cen, gyro_axes="xy")  # Eq. 27: an algebraic equation in the z rate only
    assert rep.algebraic_rank == 1 and not rep.differential
    assert_identity(cen, {"y2": 1 / l, "O:x": 1 / l}, wy2=1.0, wz2=1.0)
    diag = tri.concat(gfimu.Layout([[l, 0, 0]], [[-s, s, 0]], ["y3"]))
    # Eq. 26: wdot_z = (sqrt2 y3 + y_O1 - y_O2)/l - wy^2 - wz^2; Eqs. 24/26 as printed drop the
    # l wx wy that Eq. 21 contributes (a known term with gyros on x and y).
    assert_identity(
        diag, {"y3": np.sqrt(2) / l, "O:x": 1 / l, "O:y": -1 / l}, wdot_z=1.0, wx_wy=1.0, wy2=1.0, wz2=1.0
    )
    rep = gfimu.analyze(diag, gyro_axes="xy")
    assert [d.axis for d in rep.differential] == ["z"] and rep.algebraic_rank == 0


def test_fig6_three_differential_three_algebraic_in_squares():
    l = 0.5
    lay = presets.get("son2026_fig6", l=l)
    rep = gfimu.analyze(lay)
    assert len(rep.differential) == 3 and rep.algebraic_rank == 3 and rep.kalman_filter
    for e in rep.algebraic:  # only the squares (Eqs. 37-39)
        assert set(e.quadratic) <= {"wx^2", "wy^2", "wz^2"}
    # The preset's centripetal sensors measure toward the centre (-e_x at +l e_x), the paper's
    # Eqs. 28, 30, 32 along +e_x, +e_y, +e_z: their coefficients change sign.
    assert_identity(lay, {"+y:z": 1 / l, "O:z": -1 / l}, wdot_x=1.0, wy_wz=1.0)  # Eq. 34
    assert_identity(lay, {"+z:x": 1 / l, "O:x": -1 / l}, wdot_y=1.0, wx_wz=1.0)  # Eq. 35
    assert_identity(lay, {"+x:y": 1 / l, "O:y": -1 / l}, wdot_z=1.0, wx_wy=1.0)  # Eq. 36
    eq37 = {"O:x": -1, "O:y": 1, "O:z": 1, "+x:-x": -1, "+y:-y": 1, "+z:-z": 1}
    eq38 = {"O:x": 1, "O:y": -1, "O:z": 1, "+x:-x": 1, "+y:-y": -1, "+z:-z": 1}
    eq39 = {"O:x": 1, "O:y": 1, "O:z": -1, "+x:-x": 1, "+y:-y": 1, "+z:-z": -1}
    span = algebraic_span(rep)
    for eq, sq in ((eq37, "wx2"), (eq38, "wy2"), (eq39, "wz2")):
        assert_identity(lay, {k: v / (2 * l) for k, v in eq.items()}, **{sq: 1.0})
        assert in_span(span, quad_vector(**{sq: 1.0}))
    assert "a Kalman filter can estimate" in rep.summary


def test_fig7_edwan_three_differential_six_algebraic():
    l = 0.3
    lay = presets.get("edwan2011", l=l)
    rep = gfimu.analyze(lay)
    assert len(rep.differential) == 3 and rep.algebraic_rank == 6 and rep.kalman_filter
    assert rep.rank == 12
    y = {
        i: n
        for i, n in enumerate(["+x:x", "+x:y", "+x:z", "+y:x", "+y:y", "+y:z", "+z:x", "+z:y", "+z:z"], 1)
    }
    # Eqs. 55-57 with the 1/(2l) of Eq. 64 (an erratum of the equation map in the gfimu-core docs).
    assert_identity(
        lay, {k: v / (2 * l) for k, v in {"O:y": 1, "O:z": -1, y[6]: 1, y[8]: -1}.items()}, wdot_x=1.0
    )
    assert_identity(
        lay, {k: v / (2 * l) for k, v in {"O:x": -1, "O:z": 1, y[3]: -1, y[7]: 1}.items()}, wdot_y=1.0
    )
    assert_identity(
        lay, {k: v / (2 * l) for k, v in {"O:x": 1, "O:y": -1, y[2]: 1, y[4]: -1}.items()}, wdot_z=1.0
    )
    span = algebraic_span(rep)
    eqs = [  # Eqs. 58-63
        ({"O:y": -1, "O:z": -1, y[6]: 1, y[8]: 1}, "wy_wz"),
        ({"O:x": -1, "O:z": -1, y[3]: 1, y[7]: 1}, "wx_wz"),
        ({"O:x": -1, "O:y": -1, y[2]: 1, y[4]: 1}, "wx_wy"),
        ({"O:x": -1, "O:y": 1, "O:z": 1, y[1]: 1, y[5]: -1, y[9]: -1}, "wx2"),
        ({"O:x": 1, "O:y": -1, "O:z": 1, y[1]: -1, y[5]: 1, y[9]: -1}, "wy2"),
        ({"O:x": 1, "O:y": 1, "O:z": -1, y[1]: -1, y[5]: -1, y[9]: 1}, "wz2"),
    ]
    for eq, term in eqs:
        assert_identity(lay, {k: v / (2 * l) for k, v in eq.items()}, **{term: 1.0})
        assert in_span(span, quad_vector(**{term: 1.0}))


@pytest.mark.parametrize("name", ["tan2001", "padgaonkar1975"])
def test_fig8_six_accelerometer_layouts_give_cross_product_equations(name):
    rep = gfimu.analyze(presets.get(name))
    assert len(rep.differential) == 3 and rep.algebraic_rank == 3 and rep.kalman_filter
    for e in rep.algebraic:
        assert set(e.quadratic) <= {"wy*wz", "wx*wz", "wx*wy"}


def test_vaknin_pairs_cancel_their_centripetal_parts():
    # Fig. 8c / 11b: the paper counts it among the six-accelerometer layouts, but each plane's two
    # sensors measure the same direction at opposite points: their centripetal parts cancel and
    # the null space of A gives only 0 = 0 (the sums y(+x:y) + y(-x:y) - 2 y(O:y) vanish).
    lay = presets.get("vaknin2016")
    assert_identity(lay, {"+x:y": 1, "-x:y": 1, "O:y": -2})
    rep = gfimu.analyze(lay)
    assert len(rep.differential) == 3 and rep.algebraic_rank == 0 and not rep.kalman_filter


def test_planar_fig3_eqs_11_and_13():
    l = 0.4
    lay = presets.get("planar2d", l=l)
    rep = gfimu.analyze(lay, gyro_axes="xy")
    assert [d.axis for d in rep.differential] == ["z"] and rep.algebraic_rank == 1 and rep.kalman_filter
    assert_identity(lay, {"+x:y": 1 / l, "O:y": -1 / l}, wdot_z=1.0, wx_wy=1.0)  # Eq. 11 (+ gyro term)
    assert_identity(lay, {"+x:-x": 1 / l, "O:x": 1 / l}, wy2=1.0, wz2=1.0)  # Eq. 13 (wy = 0 in 2-D)
    assert "f_z is not determined" in " ".join(rep.advice)


def test_gr_imu_fig9_fig10_eqs_67_to_70():
    l = 0.25
    rep9 = gfimu.analyze(presets.get("gr_fig9", l=l), gyro_axes="yz")
    assert not rep9.differential and rep9.algebraic_rank == 0 and not rep9.kalman_filter
    assert rep9.axis("y").gyro and rep9.axis("z").gyro
    a = presets.get("gr_fig10a", l=l)
    rep_a = gfimu.analyze(a, gyro_axes="yz")
    assert [d.axis for d in rep_a.differential] == ["x"] and rep_a.algebraic_rank == 0
    assert_identity(a, {"+y:z": 1 / l, "O:z": -1 / l}, wdot_x=1.0, wy_wz=1.0)  # Eqs. 67, 69
    assert not rep_a.kalman_filter and "centripetal" in rep_a.summary
    b = presets.get("gr_fig10b", l=l)
    rep_b = gfimu.analyze(b, gyro_axes="yz")
    assert not rep_b.differential and rep_b.algebraic_rank == 1 and not rep_b.kalman_filter
    assert_identity(b, {"+y:y": -1 / l, "O:y": 1 / l}, wx2=1.0, wz2=1.0)  # Eqs. 68, 70
    assert rep_b.algebraic[0].quadratic == pytest.approx({"wx^2": 1.0, "wz^2(gyro)": 1.0})
    assert "tangential" in rep_b.summary
    rep = gfimu.analyze(presets.get("gr_fig10", l=l), gyro_axes="yz")
    assert rep.kalman_filter and rep.axis("x").differential and rep.axis("x").algebraic


def test_bad_input_and_cli(capsys):
    with pytest.raises(gfimu.GfimuError, match="gyro_axes"):
        gfimu.analyze(presets.get("edwan2011"), gyro_axes="q")
    with pytest.raises(gfimu.GfimuError, match="Layout"):
        gfimu.analyze("edwan2011")
    assert main(["analyze", "tangential3"]) == 0
    out = capsys.readouterr().out
    assert "only differential equations" in out and "Per axis:" in out
    assert main(["analyze", "gr_fig10", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["kalman_filter"] is True and data["axes"]["x"]["algebraic"] is True
    assert main(["analyze", "nosuch"]) == 2


def q_of(w: np.ndarray) -> np.ndarray:
    """The quadratic terms (wy wz, wx wz, wx wy, wx^2, wy^2, wz^2) of a rate."""
    return np.array([w[1] * w[2], w[0] * w[2], w[0] * w[1], w[0] ** 2, w[1] ** 2, w[2] ** 2])


def fits_equally(lay: gfimu.Layout, w: np.ndarray, m: np.ndarray, gyro_axes: str = "") -> bool:
    """Whether the rate ``m w`` explains every output that ``w`` does, with some angular
    acceleration (of the axes without gyro) and specific force: the difference of the quadratic
    parts lies in the span of the linear columns of H."""
    h = h_direct(lay)
    free = [i for i in range(3) if "xyz"[i] not in gyro_axes] + [9, 10, 11]
    a = h[:, free]
    diff = h[:, 3:9] @ (q_of(w) - q_of(m @ w))
    resid = diff - a @ np.linalg.lstsq(a, diff, rcond=None)[0]
    return bool(np.linalg.norm(resid) <= 1e-9 * (1 + np.linalg.norm(diff)))


SIGNS = [np.diag([sx, sy, sz]) for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)][1:]


@pytest.mark.parametrize(
    ("name", "gyro_axes"),
    [(n, "") for n in gfimu.presets.names()[:6]] + [("planar2d", "xy"), ("gr_fig10", "yz")],
)
def test_images_are_exactly_the_sign_patterns_that_fit_every_sample(name, gyro_axes):
    """Each reported image fits a generic sample as well as w; each sign pattern that does is
    reported (a gyro axis keeps its sign)."""
    lay = presets.get(name)
    rep = gfimu.analyze(lay, gyro_axes=gyro_axes)
    w = np.array([0.83, -1.37, 2.11])
    for m in rep.images:
        assert fits_equally(lay, w, m, gyro_axes), f"{name}: {m}"
    reported = {tuple(np.diag(m)) for m in rep.images if np.allclose(m, np.diag(np.diag(m)))}
    for s in SIGNS:
        keeps_gyros = all(s[i, i] > 0 for i in range(3) if "xyz"[i] in gyro_axes)
        if keeps_gyros and fits_equally(lay, w, s, gyro_axes):
            assert tuple(np.diag(s)) in reported, f"{name}: {np.diag(s)} fits but is not reported"
    # A GF-IMU always has -w; Edwan's rank-12 layout has nothing else.
    if not gyro_axes:
        assert any(np.allclose(m, -np.eye(3)) for m in rep.images)
    if name == "edwan2011":
        assert len(rep.images) == 1 and "(-wx, -wy, -wz)" in str(rep)


def test_the_plane_null_directions_and_faults_against_direct_computations():
    # Planar (a triad and a ring in the xy plane): the plane, its normal and the mirror
    # (wx, wy, -wz), which fits every sample as well as w.
    ring = [[0.1 * np.cos(a), 0.1 * np.sin(a), 0.0] for a in np.arange(6) * np.pi / 3]
    lay = gfimu.Layout([[0.0] * 3] * 3 + ring * 2, list(np.eye(3)) + [[1.0, 0, 0]] * 6 + [[0, 1.0, 0]] * 6)
    rep = gfimu.analyze(lay)
    assert rep.plane is not None and rep.plane.planar
    np.testing.assert_allclose(rep.plane.normal, [0, 0, 1], atol=1e-12)
    assert "planar (normal" in str(rep) and "(wx, wy, -wz)" in str(rep)
    assert fits_equally(lay, np.array([0.83, -1.37, 2.11]), np.diag([1.0, 1.0, -1.0]))
    # Positions on a line (Fig. 3's two points) span no single plane.
    assert gfimu.analyze(presets.get("planar2d"), gyro_axes="xy").plane is None
    # A board 1 mm thick over 5 cm: nearly planar, the thickness reported.
    pos = [
        [0.05 * np.cos(a), 0.05 * np.sin(a), 0.001 * (-1) ** k]
        for k, a in enumerate(np.arange(8) * np.pi / 4)
    ]
    dirs = [np.eye(3)[k % 3] for k in range(8)]
    thin = gfimu.analyze(gfimu.Layout(pos, dirs))
    assert thin.plane is not None and not thin.plane.planar
    np.testing.assert_allclose(thin.plane.thickness, 0.001, rtol=1e-12)
    assert "m RMS from the plane" in str(thin)
    # Null directions: H v = 0, and as many as 12 - rank.
    lay = presets.get("son2026_fig6")
    rep = gfimu.analyze(lay)
    readable = {n: i for i, n in enumerate(gfimu.analysis._READABLE)}
    h = h_direct(lay)
    assert len(rep.null_directions) == 12 - rep.rank
    for v in rep.null_directions:
        x = np.zeros(12)
        for k, c in v.items():
            x[readable[k]] = c
        np.testing.assert_allclose(h @ x, 0.0, atol=1e-12)
    assert "wdot_x - wy*wz" in str(rep)
    # Faults with the rate known: the residual projector of the linear columns.
    for name in ("son2026_fig6", "edwan2011", "tan2001"):
        lay = presets.get(name)
        rep = gfimu.analyze(lay)
        a = h_direct(lay)[:, [0, 1, 2, 9, 10, 11]]
        p = np.eye(lay.n) - a @ np.linalg.pinv(a)
        assert rep.redundancy == lay.n - np.linalg.matrix_rank(a)
        cols = [
            p[:, k] / np.linalg.norm(p[:, k]) if np.linalg.norm(p[:, k]) > 1e-9 else None
            for k in range(lay.n)
        ]
        detectable = [lay.names[k] for k in range(lay.n) if cols[k] is not None]
        isolable = [
            lay.names[k]
            for k in range(lay.n)
            if cols[k] is not None
            and all(j == k or cols[j] is None or abs(cols[j] @ cols[k]) < 1 - 1e-9 for j in range(lay.n))
        ]
        assert list(rep.detectable) == detectable, name
        assert list(rep.isolable) == isolable, name
        assert rep.snapshot_redundancy == lay.n - np.linalg.matrix_rank(h_direct(lay))
    d = rep.as_dict()
    json.dumps(d)
    assert d["isolable"] == list(rep.isolable) and d["images"][0] == (-np.eye(3)).tolist()
