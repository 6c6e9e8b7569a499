"""The rate on the real MIMU4444 recordings against their gyros (`gfimu.realdata` and
`gfimu reproduce mimu4444`): the shipped exp_1 always, the six recordings when present."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import gfimu
from _mimu4444 import DATA, HAVE_SHARED, SHARED
from _simrec import simulate, truth
from gfimu import GfimuError
from gfimu.calibration import calibrate, static_intervals
from gfimu.cli import main
from gfimu.io import read_mimu4444
from gfimu.realdata import (
    error_budget,
    evaluate_mimu4444,
    gyro_reference,
    relative_rms,
    saturated_window,
    triad_rates,
)


def test_relative_rms_is_the_direct_ratio() -> None:
    rng = np.random.default_rng(3)
    ref = rng.normal(size=(50, 3))
    est = ref + 0.1 * rng.normal(size=(50, 3))
    sel = rng.random(50) < 0.6
    num = sum(float(np.dot(est[i] - ref[i], est[i] - ref[i])) for i in range(50) if sel[i])
    den = sum(float(np.dot(ref[i], ref[i])) for i in range(50) if sel[i])
    assert relative_rms(est, ref, sel) == pytest.approx(np.sqrt(num / den), rel=1e-13)
    assert relative_rms(ref, ref, sel) == 0.0
    assert np.isnan(relative_rms(est, ref, np.zeros(50, bool)))


@given(
    st.lists(st.booleans(), min_size=1, max_size=300),
    st.floats(0.5, 5.0),
    st.floats(10.0, 100.0),
)
def test_saturated_window_holds_the_longest_saturated_stretch(flags, span, fs) -> None:
    sat = np.array(flags)
    n = len(sat)
    w = saturated_window(np.ones(n, bool), sat, fs, span=span)
    width = max(2, round(span * fs))
    assert 0 <= w.start < w.stop <= n
    assert w.stop - w.start == min(n, width)
    if sat.any():
        edges = np.flatnonzero(np.diff(np.concatenate([[0], sat.astype(int), [0]])))
        lengths = edges[1::2] - edges[::2]
        inside = sat[w.start : w.stop]
        # The window is centred on a longest stretch: it holds min(width, longest) of its samples.
        assert inside.sum() >= min(lengths.max(), width)


def test_gyro_reference_of_exp_1() -> None:
    rec = read_mimu4444(DATA / "exp_1.bin")
    ref, sat = gyro_reference(rec)
    g = np.asarray(rec.gyro)
    assert ref.shape == (rec.n, 3) and sat.shape == (rec.n,)
    np.testing.assert_array_equal(sat, (np.abs(g) >= rec.gyro_range).any(axis=1))
    # The bias is the mean over all the rests together; each rest on its own then reads (almost)
    # nothing, as a stable bias does. In the hand shaking the reference reaches the gyros' range.
    for a, b in static_intervals(rec):
        assert np.abs(ref[a:b].mean(axis=0)).max() < 2e-3 and np.abs(ref[a:b]).max() < 0.05
    assert np.linalg.norm(ref, axis=1).max() > 30.0
    with pytest.raises(GfimuError, match="paths is empty"):
        evaluate_mimu4444([])


def test_error_budget_of_a_rigid_body_with_white_noise() -> None:
    # A simulated board (tests/_simrec.py): rigid-body motion, white noise of 0.04 m/s^2 at rest
    # and 0.05 in motion. The co-located pairs then disagree by that noise alone.
    tr = truth(5)
    rec, iv = simulate(tr, 5, static_sd=0.04, dynamic_sd=0.05, n_dynamic=4000)
    cal = calibrate(rec, intervals=iv)
    bud = error_budget(rec, cal, intervals=iv)
    assert bud.pairs == 12
    assert bud.pair_sd["rest"] == pytest.approx(0.04, rel=0.1)
    for band in ("<10", "10-30"):
        assert bud.pair_sd[band] == pytest.approx(0.05, rel=0.15)
    assert bud.gyro_spread["rest"] < 0.01 and bud.gyro_spread["motion"] < 0.02
    assert bud.gyro_lead_ms == pytest.approx(-1e3 * tr.tau, abs=0.1)
    assert bud.above_20_hz < 0.01  # the motion is a sum of sinusoids below 3 Hz
    # A dropped packet in the motion (a row of NaN, as read_mimu4444 fills it) leaves the
    # budget finite.
    a, b = gfimu.calibration.dynamic_phase(rec, iv)
    accel, gyro = np.array(rec.accel), np.array(rec.gyro)
    accel[(a + b) // 2] = np.nan
    gyro[(a + b) // 2] = np.nan
    holed = error_budget(dataclasses.replace(rec, accel=accel, gyro=gyro), cal, intervals=iv)
    assert holed.above_20_hz == pytest.approx(bud.above_20_hz, rel=0.1, abs=1e-3)
    assert np.isfinite(holed.raw_vs_calibrated)


def test_triad_rates_undo_the_gyro_directions() -> None:
    rec = read_mimu4444(DATA / "exp_1.bin").select(0, 50)
    rng = np.random.default_rng(2)
    dirs = np.tile(np.eye(3), (8, 1)) + 0.02 * rng.normal(size=(24, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    w = rng.normal(size=(50, 8, 3))
    g = np.einsum("tij,ntj->nti", dirs.reshape(8, 3, 3), w).reshape(50, 24)
    r = dataclasses.replace(rec, gyro=g, gyro_directions=dirs)
    np.testing.assert_allclose(triad_rates(r), w, rtol=1e-12, atol=1e-12)


def _numbers(out: str, label: str) -> list[float]:
    line = next(ln for ln in out.splitlines() if ln.startswith(label))
    return [float(x) for x in re.findall(r"\d+\.\d+", line)]


def test_reproduce_mimu4444_on_the_shipped_recording(capsys, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    picture = "rate.png"
    code = main(["reproduce", "mimu4444", str(DATA), "--plot", picture])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert all(len(line) <= 100 for line in out.splitlines())
    assert "calibration of the board, on exp_1" in out and "converged" in out
    ml, ekf, smoother, ekf_clip, smth_clip, ekf_other, smth_other, gyros, crb = _numbers(out, "exp_1")
    # In sample (its own calibration, the ages from its gyros) the three agree to 0.002: the
    # causal filter is not behind the offline estimates by more than the last digit.
    assert 0.0 < smoother < 0.12 and 0.0 < ml < 0.12 and 0.0 < ekf < 0.12
    assert max(smoother, ml) <= ekf + 0.002
    # Fusing the clipped gyros helps where they clip.
    assert smth_clip < smoother and ekf_clip < ekf
    assert 0.1 < crb < 0.3
    # The calibrated gyros themselves are within 0.2 of the raw reference where none clipped.
    assert 0.0 < gyros < 0.2
    # Where they read, the fused rate follows the gyros as calibrated (gains, and the 1.5 ms by
    # which they lead): it is closer to them than to the raw reference.
    *_, aligned_ekf_other, aligned_smth_other = _numbers(out.split("The same errors against")[1], "exp_1")
    assert aligned_smth_other < min(0.05, smth_other) and aligned_ekf_other < min(0.05, ekf_other)
    assert "in sample" in out and "Error budget, on exp_1" in out
    assert (tmp_path / picture).stat().st_size > 10_000 and f"figure: {picture}" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["reproduce", "mimu4444", "/nonexistent/folder"], "is not a folder"),
        (["reproduce", "table2", "somewhere"], "takes no DIR"),
        (["reproduce", "mimu4444", str(DATA), "--plot", "x.unknown"], "cannot draw"),
    ],
)
def test_reproduce_mimu4444_refuses(capsys, argv, message) -> None:
    assert main(argv) == 2
    _, err = capsys.readouterr()
    assert message in err and err.count("\n") == 1


def test_reproduce_mimu4444_without_recordings(capsys, tmp_path) -> None:
    assert main(["reproduce", "mimu4444", str(tmp_path)]) == 2
    assert "no exp_*.bin" in capsys.readouterr().err


@pytest.fixture(scope="module")
def six():
    if not HAVE_SHARED:
        pytest.skip(f"the six MIMU4444 recordings are not in {SHARED}")
    return evaluate_mimu4444([SHARED / f"exp_{k}.bin" for k in range(1, 7)])


def test_out_of_sample_scores(six) -> None:
    assert six.calibrated_on == "exp_1"
    bud = six.budget
    # In motion the co-located accelerometers disagree 10-50 times more than at rest, and more
    # the faster the board turns.
    sd = [bud.pair_sd[k] for k in ("rest", "<10", "10-30", ">=30")]
    assert sd == sorted(sd) and sd[0] < 0.06 and sd[1] > 5 * sd[0]
    # The calibrated, time-aligned gyros differ from the raw ones by their gains and the lead
    # (about 4 %; next to a saturated sample a calibrated one keeps its own value).
    assert 1.3 < bud.gyro_lead_ms < 1.7 and 0.03 < bud.raw_vs_calibrated < 0.15
    assert [s.name for s in six.scores] == [f"exp_{k}" for k in range(2, 7)]
    for s in six.scores:
        assert not s.in_sample and s.n_scored > 4000 and s.n_clipped > 1000
        acc = s.accel_only
        # The accelerometers alone, the chips' ages tracked from them: the default (smoother)
        # within 13 %, the causal filter within 15 %, the smoother not behind it.
        assert 0.05 < acc["smoother"] <= 0.13 and acc["tracker"] <= 0.15 and acc["ml"] < 0.15
        assert acc["smoother"] <= acc["tracker"] + 0.002
        # The ages are what helps: without them, or each chip given another's, it is worse.
        img = s.images
        assert img["no_ages"] > 1.15 * img["chosen"] and img["wrong_ages"] > 1.15 * img["chosen"]
        assert img["oracle"] < img["chosen"] < 0.5 * img["shifted"]
        assert s.fused_clipped["smoother"] < acc["smoother"]
        assert s.fused_clipped["tracker"] < acc["tracker"]
        # Fused through the clipping, the clipped gyros bounding their axes: within 9 %.
        assert max(s.fused_clipped.values()) <= 0.09
        # Against the gyros calibrated and aligned in time, the fused rate off the clipped
        # stretches is within a tenth.
        assert s.aligned["fused_smoother_other"] < 0.1
        # Where no gyro clipped, the fused rate is no further from the raw reference than 1.1x
        # the calibrated gyros themselves, which are within 0.2 of it.
        assert 0.0 < s.gyros_other < 0.2
        assert max(s.fused_other.values()) <= 1.1 * s.gyros_other
        # Biases re-estimated from the recording's own static phase; positions from the prior.
        assert all(v == "estimated" for v in s.calibration.status["bias"])
        assert all(v == "from prior" for v in s.calibration.status["position"])


def test_the_readme_shows_what_reproduce_mimu4444_prints(six) -> None:
    from gfimu.cli.reproduce import results_text

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    opening = "prints the\ncalibrations, then (about two minutes on a shared 2-core machine):\n\n```text\n"
    start = text.index(opening) + len(opening)
    assert text[start : text.index("```", start)].rstrip("\n") == results_text(six)


def test_reproduce_mimu4444_on_a_recording_without_a_dynamic_phase(capsys, tmp_path) -> None:
    # The first 28,000 packets of exp_1: rest in several orientations and the turns between
    # them, no shaking. The message says what is missing, not an option the user never gave.
    raw = (DATA / "exp_1.bin").read_bytes()
    (tmp_path / "exp_1.bin").write_bytes(raw[: 4 + 28_000 * 106])
    code = main(["reproduce", "mimu4444", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert "exp_1.bin: nothing to score: no sample in motion" in err
    assert "gyro_sd" not in err and "nan" not in err
