"""Presets: geometry as the paper describes it, sources, and argument checks."""

import numpy as np
import pytest

import gfimu
from gfimu import presets

TRIAD = [("O:x", [0, 0, 0], [1, 0, 0]), ("O:y", [0, 0, 0], [0, 1, 0]), ("O:z", [0, 0, 0], [0, 0, 1])]


@pytest.mark.parametrize("name", presets.names())
def test_every_preset_builds_scales_and_documents_its_source(name) -> None:
    info = presets.info(name)
    assert info.source and info.figure and info.description
    lay = presets.get(name, l=0.05)
    assert lay.n == info.n and lay.gyro_axes == info.gyro_axes
    np.testing.assert_allclose(np.linalg.norm(lay.directions, axis=1), 1.0)
    radii = np.linalg.norm(lay.positions, axis=1)
    assert np.all((radii == 0) | np.isclose(radii, 0.05))
    np.testing.assert_allclose(presets.get(name, l=0.1).positions, 2 * lay.positions)


@pytest.mark.parametrize(
    "name",
    [
        "tan2001",
        "vaknin2016",
        "padgaonkar1975",
        "son2026_fig6",
        "edwan2011",
        "tangential3",
        "gr_fig9",
        "gr_fig10",
    ],
)
def test_origin_triad_included(name) -> None:
    lay = presets.get(name)
    for k, (n, p, d) in enumerate(TRIAD):
        assert lay.names[k] == n
        np.testing.assert_array_equal(lay.positions[k], p)
        np.testing.assert_array_equal(lay.directions[k], d)


def test_fig6_and_fig7_follow_the_text() -> None:
    l = 2.0
    fig6 = presets.get("son2026_fig6", l=l)
    # Section 3.2: +x centripetal & y; +y centripetal & z; +z along x & centripetal.
    want = [
        ([l, 0, 0], [-1, 0, 0]),
        ([l, 0, 0], [0, 1, 0]),
        ([0, l, 0], [0, -1, 0]),
        ([0, l, 0], [0, 0, 1]),
        ([0, 0, l], [1, 0, 0]),
        ([0, 0, l], [0, 0, -1]),
    ]
    for k, (p, d) in enumerate(want, start=3):
        np.testing.assert_allclose(fig6.positions[k], p)
        np.testing.assert_allclose(fig6.directions[k], d)
    edwan = presets.get("edwan2011", l=l)
    assert edwan.n == 12 and gfimu.indices(edwan).rank == 12
    s = 1 / np.sqrt(2)
    tan = presets.get("tan2001")
    np.testing.assert_allclose(
        tan.directions[3:], [[0, s, s], [0, s, -s], [s, 0, s], [-s, 0, s], [s, s, 0], [s, -s, 0]]
    )


def test_gr_presets_reproduce_eqs_67_and_68() -> None:
    l = 0.4
    h = presets.get("gr_fig10", l=l).h_matrix()
    # Eq. 67: y1 = f_z + l wdot_x + l wy wz.   Eq. 68: y2 = f_y - l wz^2 - l wx^2.
    e67 = np.zeros(12)
    e67[[0, 3, 11]] = [l, l, 1]
    e68 = np.zeros(12)
    e68[[6, 8, 10]] = [-l, -l, 1]
    np.testing.assert_allclose(h[3], e67, atol=1e-15)
    np.testing.assert_allclose(h[4], e68, atol=1e-15)


def test_bad_requests() -> None:
    with pytest.raises(gfimu.GfimuError, match="unknown preset 'nope'; presets are: tan2001"):
        presets.get("nope")
    for bad in (0, -1, float("nan"), float("inf"), "a"):
        with pytest.raises(gfimu.GfimuError, match="l must be"):
            presets.get("tan2001", l=bad)
    with pytest.raises(gfimu.GfimuError, match="unknown preset"):
        presets.info("x")


# The presets as the figures describe them: (position, direction) of every sensor, "x" for
# +l e_x, "-y" for -l e_y, "O" for the origin; directions "y+z" for (e_y + e_z)/sqrt(2). The
# geometry lives in the Rust core; this is the independent spelling it must match.
_TRIAD_SPEC = [("O", "x"), ("O", "y"), ("O", "z")]
_SPECS = {
    "tan2001": [
        *_TRIAD_SPEC,
        ("x", "y+z"),
        ("-x", "y-z"),
        ("y", "x+z"),
        ("-y", "-x+z"),
        ("z", "x+y"),
        ("-z", "x-y"),
    ],
    "vaknin2016": [*_TRIAD_SPEC, ("x", "y"), ("-x", "y"), ("y", "z"), ("-y", "z"), ("z", "x"), ("-z", "x")],
    "padgaonkar1975": [*_TRIAD_SPEC, ("x", "y"), ("x", "z"), ("y", "x"), ("y", "z"), ("z", "x"), ("z", "y")],
    "son2026_fig6": [*_TRIAD_SPEC, ("x", "-x"), ("x", "y"), ("y", "-y"), ("y", "z"), ("z", "x"), ("z", "-z")],
    "edwan2011": _TRIAD_SPEC + [(a, d) for a in "xyz" for d in "xyz"],
    "tangential3": [*_TRIAD_SPEC, ("x", "y"), ("y", "z"), ("z", "x")],
    "planar2d": [("O", "x"), ("O", "y"), ("x", "y"), ("x", "-x")],
    "gr_fig9": list(_TRIAD_SPEC),
    "gr_fig10a": [*_TRIAD_SPEC, ("y", "z")],
    "gr_fig10b": [*_TRIAD_SPEC, ("y", "y")],
    "gr_fig10": [*_TRIAD_SPEC, ("y", "z"), ("y", "y")],
}
_GYROS = {"planar2d": "xy", "gr_fig9": "yz", "gr_fig10a": "yz", "gr_fig10b": "yz", "gr_fig10": "yz"}


def _spelled(spec: str) -> np.ndarray:
    v, sign, count = np.zeros(3), 1.0, 0
    for ch in spec:
        if ch in "+-":
            sign = 1.0 if ch == "+" else -1.0
        else:
            v += sign * np.eye(3)["xyz".index(ch)]
            sign, count = 1.0, count + 1
    return v / np.sqrt(count)


@pytest.mark.parametrize("name", presets.names())
def test_every_preset_is_the_figure_exactly(name) -> None:
    assert list(_SPECS) == presets.names()
    l = 0.37
    lay = presets.get(name, l=l)
    spec = _SPECS[name]
    pos = np.array([np.zeros(3) if p == "O" else _spelled(p) * l for p, _ in spec])
    dirs = np.array([_spelled(d) for _, d in spec])
    names = [f"{p if p == 'O' or p.startswith('-') else '+' + p}:{d}" for p, d in spec]
    np.testing.assert_array_equal(lay.positions, pos)
    np.testing.assert_array_equal(lay.directions, dirs)
    assert list(lay.names) == names
    assert lay.gyro_axes == _GYROS.get(name, "") == presets.info(name).gyro_axes
    assert presets.info(name).n == len(spec)
