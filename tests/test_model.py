"""H and J against the direct vector formula of Eqs. (1)-(2)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import gfimu
from _reference import direct_output, h_by_probing
from gfimu.model import canonical_gyro_axes

finite = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
vec3 = arrays(np.float64, 3, elements=finite)


def state(w: np.ndarray, wdot: np.ndarray, f: np.ndarray) -> np.ndarray:
    """The 12 variables in the order of H's columns (Eq. 73), written out by hand."""
    wx, wy, wz = w
    return np.array([*wdot, wy * wz, wx * wz, wx * wy, wx * wx, wy * wy, wz * wz, *f])


@given(
    positions=arrays(np.float64, (7, 3), elements=finite),
    directions=arrays(np.float64, (7, 3), elements=st.floats(0.1, 1.0)),
    w=vec3,
    wdot=vec3,
    f=vec3,
)
def test_h_times_x_is_the_direct_formula(positions, directions, w, wdot, f) -> None:
    lay = gfimu.Layout(positions, directions)
    y = lay.h_matrix() @ state(w, wdot, f)
    want = [direct_output(r, d, w, wdot, f) for r, d in zip(lay.positions, lay.directions, strict=True)]
    np.testing.assert_allclose(y, want, rtol=1e-12, atol=1e-11)


@given(
    positions=arrays(np.float64, (5, 3), elements=finite),
    directions=arrays(np.float64, (5, 3), elements=st.floats(0.1, 1.0)),
)
def test_h_columns_match_probing_and_j_is_hansons(positions, directions) -> None:
    lay = gfimu.Layout(positions, directions)
    h = lay.h_matrix()
    np.testing.assert_allclose(h, h_by_probing(positions, directions), rtol=1e-12, atol=1e-12)
    # Eq. 71: J = [(r x d)^T, d^T].
    j = np.hstack([np.cross(lay.positions, lay.directions), lay.directions])
    np.testing.assert_allclose(lay.j_matrix(), j, rtol=1e-12, atol=1e-12)


def test_paper_rows_with_the_typos_corrected() -> None:
    l = 0.3
    # Eq. 67 with its erratum corrected (the equation map in the gfimu-core crate docs): +l e_y
    # measuring e_z gives f_z + l wdot_x + l wy wz.
    h = gfimu.Layout([[0, l, 0]], [[0, 0, 1]]).h_matrix()[0]
    want = np.zeros(12)
    want[[0, 3, 11]] = [l, l, 1.0]
    np.testing.assert_allclose(h, want)
    # Eq. 16 third entry: at +l e_y the z component of wdot x r is +l wdot_x.
    h = gfimu.Layout([[0, l, 0]], [[0, 0, 1]]).h_matrix()[0]
    assert h[0] == pytest.approx(l)


def test_variables_and_gyro_axes() -> None:
    assert gfimu.VARIABLES == (
        "wdot_x",
        "wdot_y",
        "wdot_z",
        "wy_wz",
        "wx_wz",
        "wx_wy",
        "wx2",
        "wy2",
        "wz2",
        "f_x",
        "f_y",
        "f_z",
    )
    assert canonical_gyro_axes("ZY") == "yz"
    for bad in ("xx", "w", "x y", 3):
        with pytest.raises(gfimu.GfimuError, match="gyro_axes"):
            canonical_gyro_axes(bad)  # type: ignore[arg-type]
