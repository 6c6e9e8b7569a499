"""``gfimu compare`` and ``gfimu indices --kf-omega``."""

from __future__ import annotations

import json
import re

import pytest

from gfimu.cli import main


def test_compare_shows_the_ekf_stable_where_differential_only_diverges(capsys, tmp_path):
    plot = tmp_path / "errors.png"
    assert (
        main(["compare", "son2026_fig6", "--trajectory", "spin", "--duration", "3", "--plot", str(plot)]) == 0
    )
    out = capsys.readouterr().out
    rows = {
        line.split("  ")[0]: line.split()
        for line in out.splitlines()
        if line.startswith(("EKF", "diff", "alg"))
    }
    ekf_rms = [float(v) for v in rows["EKF"][1:4]]
    assert max(ekf_rms) < 2e-4
    # Differential-only integration diverges: no RMS, and the time it diverged.
    assert rows["differential only"][2:] == ["-"] * 6
    when = re.search(r"differential only: diverged after ([0-9.]+) s", out)
    assert when is not None and 0.1 < float(when.group(1)) < 3.0
    assert plot.stat().st_size > 10_000


def test_compare_json(capsys):
    args = ["compare", "edwan2011", "--l", "0.05", "--trajectory", "projectile", "--duration", "1", "--json"]
    assert main(args) == 0
    data = json.loads(capsys.readouterr().out)
    est = data["estimators"]
    assert set(est) == {"EKF", "differential only", "algebraic only"}
    assert max(est["EKF"]["rms"]) < 1e-3
    assert est["EKF"]["attitude_error_deg"] < 0.01
    assert data["rate"] == pytest.approx(157.07963, rel=1e-6)


def test_compare_refuses_bad_input(capsys):
    assert main(["compare", "tangential3"]) == 2
    assert "no algebraic equations" in capsys.readouterr().err
    assert main(["compare", "son2026_fig6", "--fs", "-1"]) == 2
    assert main(["compare", "son2026_fig6", "--accel-sd", "0"]) == 2


def test_compare_gr_imu_uses_the_simulated_gyros(capsys):
    # Fig. 10 with gyros on y and z: the EKF estimates w_x from one tangential and one
    # centripetal accelerometer (Eqs. 67-70); differential-only integration of wdot_x drifts.
    args = ["compare", "gr_fig10", "--trajectory", "spin", "--duration", "3", "--json"]
    assert main(args) == 0
    est = json.loads(capsys.readouterr().out)["estimators"]
    assert est["EKF"]["rms"][0] < 2e-3
    assert est["differential only"]["rms"][0] > 10 * est["EKF"]["rms"][0]


def test_indices_with_the_kf_index(capsys):
    assert main(["indices", "son2026_fig6", "--kf-omega", "0", "0", "10"]) == 0
    out = capsys.readouterr().out
    assert "Kalman-filter index" in out and "not observable" in out
    lines = {
        line.split()[0]: line.split()[-1]
        for line in out.splitlines()
        if line[:1] in "xyz" and len(line.split()) == 2
    }
    assert lines["x"] == "inf" and float(lines["z"]) < 1e-4
    assert main(["indices", "son2026_fig6", "--kf-omega", "3", "-4", "5", "--json"]) == 0
    kf = json.loads(capsys.readouterr().out)["kf_index"]
    assert kf["converged"] and all(s < 1e-4 for s in kf["std"])
    assert main(["indices", "tangential3", "--kf-omega", "1", "2", "3", "--json"]) == 0
    kf = json.loads(capsys.readouterr().out)["kf_index"]
    assert not kf["available"] and "no algebraic equations" in kf["reason"]
