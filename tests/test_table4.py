"""Table 4 of the paper: simulated LS errors agree with the index prediction and the printed values.

The prediction is recomputed here with numpy from H built by the vector formula, and the
simulated errors are recomputed with numpy's own pinv on the simulated outputs.
"""

import math

import numpy as np
import pytest

import gfimu
from _reference import h_by_probing
from gfimu import paper, presets
from gfimu.cli.table4 import table4
from gfimu.paper import Table4Entry

SD = 0.00734 / 60.0 * math.sqrt(100.0)  # RBA-500 VRW (Table 3) at 100 Hz, m/s^2 per sample


@pytest.fixture(scope="module")
def entries() -> list[Table4Entry]:
    sd, got = paper.reproduce_table4(seed=0)
    assert sd == pytest.approx(SD, rel=1e-12)
    assert round(sd, 7) == 0.0012233
    return got


def test_prediction_is_numpy_dop_times_sd(entries: list[Table4Entry]) -> None:
    for i, name in enumerate(presets.FIG11):
        lay = presets.get(name, l=1.0)
        h = h_by_probing(lay.positions, lay.directions)
        want = np.sqrt(np.clip(np.diag(np.linalg.pinv(h.T @ h)), 0, None)) * SD
        got = np.array([e.predicted for e in entries[12 * i : 12 * (i + 1)]])
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-15)


def test_simulated_errors_are_numpy_pinv_errors(entries: list[Table4Entry]) -> None:
    for i, name in enumerate(presets.FIG11):
        lay = presets.get(name, l=1.0)
        noise = gfimu.AccelNoise.rba500(include_bias=False)
        sim = gfimu.simulate(lay, gfimu.trajectories.stationary(), 100.0, 100.0, noise=noise, seed=0)
        assert sim.n == 10_000
        h = h_by_probing(lay.positions, lay.directions)
        err = np.asarray(sim.y) @ np.linalg.pinv(h).T - sim.truth
        got = np.array([e.simulated for e in entries[12 * i : 12 * (i + 1)]])
        np.testing.assert_allclose(got, err.std(axis=0), rtol=1e-9, atol=1e-15)


def test_every_entry_agrees_with_the_prediction_and_the_paper(entries: list[Table4Entry]) -> None:
    assert len(entries) == 48
    for e in entries:
        assert e.printed == paper.TABLE4[e.layout][gfimu.VARIABLES.index(e.variable)]
        assert e.simulated_matches_prediction(), e
        assert e.agrees(e.predicted) and e.agrees(e.simulated), e
        if (paper.decimals(e.printed) or 0) <= 4:  # printed to 1-2 significant digits
            assert round(e.predicted, paper.decimals(e.printed) or 0) == float(e.printed), e
    # The margin is 4 sd of a 10,000-sample std; "a few percent".
    assert paper.TABLE4_REL_TOL == pytest.approx(0.0283, abs=1e-4)


def test_zero_columns_give_exactly_zero_error(entries: list[Table4Entry]) -> None:
    zeros = [e for e in entries if e.printed == "0"]
    assert len(zeros) == 9  # the squares of Figs. 11a-c
    assert all(e.predicted == 0.0 and e.simulated == 0.0 for e in zeros)


def test_fig_11b_min_norm_split(entries: list[Table4Entry]) -> None:
    b = {e.variable: e for e in entries if e.layout == "vaknin2016"}
    for wd, cross in (("wdot_x", "wy_wz"), ("wdot_y", "wx_wz"), ("wdot_z", "wx_wy")):
        assert b[wd].simulated == pytest.approx(b[cross].simulated, rel=1e-12)  # one min-norm share of a sum
    assert b["wdot_x"].predicted == pytest.approx(SD * 0.6124 / math.sqrt(3), rel=1e-4)


def test_reproduce_table4_prints_and_passes(capsys: pytest.CaptureFixture[str]) -> None:
    assert table4() == 0
    out = capsys.readouterr().out
    assert "0.0004250 / 0.0004325" in out and "All 48 entries agree" in out
