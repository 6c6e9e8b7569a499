"""What the docs build relies on: the README's code blocks as the walk-through pages take them,
and a calibrated recording that carries what estimate_rate needs by default."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import gfimu

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
runcode = pytest.importorskip("runcode")  # needs sphinx (the docs extra)


def test_the_pages_take_the_python_block_of_each_readme_section() -> None:
    readme = ROOT / "README.md"
    text = readme.read_text(encoding="utf-8")
    tour = runcode.markdown_block(readme, "A tour")
    assert tour.startswith("import numpy as np\nimport gfimu\n") and tour in text
    real = runcode.markdown_block(readme, "Real arrays: recordings and calibration")
    assert "gfimu.calibration.calibrate(rec)" in real and real in text
    rate = runcode.markdown_block(readme, "Real data: the rate through gyro saturation")
    assert "gfimu.estimate_rate(rec" in rate
    with pytest.raises(Exception, match="no python block of its own"):
        runcode.markdown_block(readme, "Placement indices")
    with pytest.raises(Exception, match="no section"):
        runcode.markdown_block(readme, "No such section")


def test_a_calibrated_recording_carries_the_accelerometer_noise() -> None:
    from test_printed_width import _calibration

    cal = _calibration()
    lay = gfimu.io.mimu4444_layout()
    y = gfimu.simulate(lay, gfimu.trajectories.spin(3.0, (0, 0, 1)), 62.5, 1.0, seed=2).y
    rec = gfimu.io.ArrayRecording(t=np.arange(y.shape[0]) / 62.5, accel=y, layout=lay)
    with pytest.raises(gfimu.GfimuError, match="accel_sd is needed"):
        gfimu.estimate_rate(rec, "tracker", use_gyro=False, progress=False)
    out = cal.apply(rec)
    assert out.meta["accel_noise_sd"] == pytest.approx(list(cal.accel_noise_sd))
    default = gfimu.estimate_rate(out, "tracker", use_gyro=False, progress=False)
    given = gfimu.estimate_rate(out, "tracker", use_gyro=False, accel_sd=cal.accel_noise_sd, progress=False)
    np.testing.assert_array_equal(default.omega, given.omega)
