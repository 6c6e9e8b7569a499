"""Table 2 of the paper, to the printed digits, from an independent numpy computation."""

import numpy as np
import pytest

import gfimu
from _reference import h_by_probing, pinv_indices
from gfimu import paper, presets


def reference_indices(lay: gfimu.Layout) -> tuple[float, float, float, float, float]:
    """DOPs and cond straight from numpy, with H built from the vector formula y = d.(f + wd x r + w x (w x r))."""
    ref = pinv_indices(h_by_probing(lay.positions, lay.directions))
    dops = [float(np.sqrt(ref["var"][i : i + 3].sum())) for i in (0, 3, 6, 9)]
    return (*dops, ref["cond"])


@pytest.mark.parametrize("name", presets.FIG11)
def test_table2_matches_paper_and_numpy(name: str) -> None:
    lay = presets.get(name, l=1.0)
    ix = gfimu.indices(lay)
    ours = (ix.wdot_dop, ix.sq1_dop, ix.sq2_dop, ix.f_dop, ix.cond)
    for printed, value in zip(paper.TABLE2[name], ours, strict=True):
        assert paper.matches(printed, value), (name, printed, value)
    ref = reference_indices(lay)
    np.testing.assert_allclose(ours, ref, rtol=1e-10, atol=1e-12)
