"""No input makes the core panic, hang or crash: it either works or raises GfimuError."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import gfimu

anything = st.floats(allow_nan=True, allow_infinity=True, width=64)
wide = st.one_of(anything, st.floats(-1e12, 1e12), st.sampled_from([0.0, 1e-300, -1e-300, 5e-324, 1e9, -1e9]))


def call(fn, *args):
    try:
        return fn(*args)
    except gfimu.GfimuError:
        return None


@given(
    n=st.integers(1, 15),
    data=st.data(),
    gyro=st.sampled_from(["", "x", "yz", "xyz"]),
)
def test_arbitrary_floats_never_panic(n, data, gyro) -> None:
    pos = data.draw(arrays(np.float64, (n, 3), elements=wide))
    dirs = data.draw(arrays(np.float64, (n, 3), elements=wide))
    lay = call(gfimu.Layout, pos, dirs)
    if lay is None:
        return
    # A validated layout always yields numbers: cond >= 1 or inf (never NaN), rank >= 1
    # (the f columns are never all zero), a finite covariance.
    ix = gfimu.indices(lay, gyro)
    hx = gfimu.hanson_indices(lay)
    for result in (ix, hx):
        assert result.cond >= 1.0 and not np.isnan(result.cond)
        assert 1 <= result.rank <= 12
    assert np.all(np.isfinite(ix.covariance)) and ix.f_dop >= 0
    batch = call(gfimu.indices_batch, pos[None], dirs[None], gyro)
    if batch is not None:
        assert len(batch) == 1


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
