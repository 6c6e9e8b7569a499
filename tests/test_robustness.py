"""No input makes the core panic, hang or crash: it either works or raises GfimuError."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import gfimu

#: Every finite float, with the edges the numerics must survive.
EDGES = [0.0, 1e-300, -1e-300, 5e-324, 1e9, -1e9]
finite = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False), st.floats(-1e12, 1e12), st.sampled_from(EDGES)
)
#: What a layout accepts as a position component: |r_i| <= 1e9 m.
position = st.one_of(st.floats(-1e9, 1e9), st.sampled_from(EDGES))
#: A direction component large enough to give the direction a norm >= 1e-9 on its own.
big = st.one_of(
    st.floats(1e-9, 1.7e308, allow_infinity=False), st.floats(-1.7e308, -1e-9, allow_infinity=False)
)
#: Sensors per layout, and the gyro axes (all three included: nothing left to estimate).
sensors = st.integers(1, 15)
gyros = st.sampled_from(["", "x", "yz", "xyz"])


@st.composite
def valid_layouts(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    """Positions and directions every layout accepts: finite, positions within 1e9 m, each
    direction with one component of magnitude >= 1e-9 (the others anything finite)."""
    n = draw(sensors)
    pos = draw(arrays(np.float64, (n, 3), elements=position))
    dirs = draw(arrays(np.float64, (n, 3), elements=finite))
    axis = draw(arrays(np.int64, (n,), elements=st.integers(0, 2)))
    dirs[np.arange(n), axis] = draw(arrays(np.float64, (n,), elements=big))
    return pos, dirs


@st.composite
def rejected_layouts(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, str]:
    """A valid layout with one sensor spoiled, and the argument the error must name."""
    pos, dirs = draw(valid_layouts())
    k, j = draw(st.integers(0, len(pos) - 1)), draw(st.integers(0, 2))
    kind = draw(
        st.sampled_from(
            ["position_not_finite", "position_too_far", "direction_not_finite", "direction_short"]
        )
    )
    if kind == "position_not_finite":
        pos[k, j] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    elif kind == "position_too_far":
        pos[k, j] = draw(
            st.floats(1e9, 1.7e308, exclude_min=True) | st.floats(-1.7e308, -1e9, exclude_max=True)
        )
    elif kind == "direction_not_finite":
        dirs[k, j] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    else:  # every component below 5e-10: a norm below 1e-9
        dirs[k] = draw(arrays(np.float64, (3,), elements=st.floats(-5e-10, 5e-10)))
    return pos, dirs, "positions" if kind.startswith("position") else "directions"


@given(layout=valid_layouts(), gyro=gyros)
def test_every_valid_layout_gives_numbers(layout, gyro) -> None:
    pos, dirs = layout
    lay = gfimu.Layout(pos, dirs)
    # A validated layout always yields numbers: cond >= 1 or inf (never NaN), rank >= 1
    # (the f columns are never all zero), a finite covariance.
    ix = gfimu.indices(lay, gyro_axes=gyro)
    hx = gfimu.hanson_indices(lay)
    for result in (ix, hx):
        assert result.cond >= 1.0 and not np.isnan(result.cond)
        assert 1 <= result.rank <= 12
    assert np.all(np.isfinite(ix.covariance)) and ix.f_dop >= 0
    # The batch path takes the raw arrays too, and on the layout's own arrays it is the same.
    raw = gfimu.indices_batch(pos[None], dirs[None], gyro_axes=gyro)
    assert len(raw) == 1 and 1 <= raw.rank[0] <= 12 and raw.cond[0] >= 1.0 and np.isfinite(raw.gdop[0])
    same = gfimu.indices_batch(lay.positions[None], lay.directions[None], gyro_axes=gyro)
    assert same.rank[0] == ix.rank and same.cond[0] == ix.cond


@given(layout=rejected_layouts(), gyro=gyros)
def test_every_rejected_layout_is_refused_by_name(layout, gyro) -> None:
    pos, dirs, argument = layout
    with pytest.raises(gfimu.GfimuError, match=argument):
        gfimu.Layout(pos, dirs)
    with pytest.raises(gfimu.GfimuError, match=argument):
        gfimu.indices_batch(pos[None], dirs[None], gyro_axes=gyro)


def test_directions_whose_norm_overflows_are_still_normalised() -> None:
    # A hypothesis draw: |d| = 1.8e308 overflows, the direction had come out as zero.
    lay = gfimu.Layout([[0.0, 0.0, 0.0]], [[1.03789862e308] * 3])
    np.testing.assert_allclose(lay.directions, np.full((1, 3), 3**-0.5), rtol=1e-15)
    assert gfimu.indices(lay).rank == 1


def test_extreme_but_valid_geometry_gives_finite_numbers_or_inf() -> None:
    for scale in (1e-300, 1e-9, 1e6, 1e9):
        lay = gfimu.presets.get("edwan2011", l=scale)
        ix = gfimu.indices(lay)
        assert np.all(np.isfinite(ix.covariance)), scale
        # At 1e-300 m the lever-arm columns vanish against the f columns: only f is identifiable.
        assert ix.rank == (3 if scale < 1e-100 else 12), scale
