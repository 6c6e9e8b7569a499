"""Table 2 of the paper, to the printed digits, from an independent numpy computation."""

import numpy as np
import pytest

import gfimu
from gfimu import paper, presets


def reference_indices(lay: gfimu.Layout) -> tuple[float, float, float, float, float]:
    """DOPs and cond straight from numpy, with H built from the vector formula y = d.(f + wd x r + w x (w x r))."""
    # Column j of H is the output for the unit vector x = e_j: probe the direct formula.
    h = np.zeros((lay.n, 12))
    for j in range(12):
        for k, (r, d) in enumerate(zip(lay.positions, lay.directions, strict=True)):
            h[k, j] = direct_output(r, d, j)
    p = np.linalg.pinv(h.T @ h)
    var = np.clip(np.diag(p), 0, None)
    sv = np.linalg.svd(h, compute_uv=False)
    tol = max(h.shape) * np.finfo(float).eps * sv[0]
    cond = np.inf if sv[-1] <= tol else sv[0] / sv[-1]
    dops = [float(np.sqrt(var[i : i + 3].sum())) for i in (0, 3, 6, 9)]
    return (*dops, float(cond))


def direct_output(r: np.ndarray, d: np.ndarray, j: int) -> float:
    """d . (f + wdot x r + w x (w x r)) for the variable vector e_j, written per term."""
    wdot = np.eye(3)[j] if j < 3 else np.zeros(3)
    f = np.eye(3)[j - 9] if j >= 9 else np.zeros(3)
    centripetal = np.zeros(3)
    if 3 <= j < 9:
        # w x (w x r) = (w.r) w - |w|^2 r, with the quadratic monomial e_j set to 1.
        m = np.zeros((3, 3))  # m[a, b] = w_a w_b
        pair = {3: (1, 2), 4: (0, 2), 5: (0, 1), 6: (0, 0), 7: (1, 1), 8: (2, 2)}[j]
        m[pair] = m[pair[::-1]] = 1.0
        centripetal = m @ r - np.trace(m) * r
    return float(d @ (f + np.cross(wdot, r) + centripetal))


@pytest.mark.parametrize("name", presets.FIG11)
def test_table2_matches_paper_and_numpy(name: str) -> None:
    lay = presets.get(name, l=1.0)
    ix = gfimu.indices(lay)
    ours = (ix.wdot_dop, ix.sq1_dop, ix.sq2_dop, ix.f_dop, ix.cond)
    for printed, value in zip(paper.TABLE2[name], ours, strict=True):
        assert paper.matches(printed, value), (name, printed, value)
    ref = reference_indices(lay)
    np.testing.assert_allclose(ours, ref, rtol=1e-10, atol=1e-12)
