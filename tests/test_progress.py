"""Progress on long calls: shown on a terminal or when asked, silent in logs and tests, silenced
by ``progress=False``."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest

import gfimu
from gfimu import _progress


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_wanted_follows_the_argument_the_terminal_and_the_environment(monkeypatch) -> None:
    monkeypatch.delenv("GFIMU_PROGRESS", raising=False)
    monkeypatch.setattr("sys.stderr", io.StringIO())
    assert not _progress.wanted(True)  # a log or a pipe: silent
    monkeypatch.setattr("sys.stderr", Tty())
    assert _progress.wanted(True) and not _progress.wanted(False)
    monkeypatch.setenv("GFIMU_PROGRESS", "0")
    assert not _progress.wanted(True)
    monkeypatch.setattr("sys.stderr", io.StringIO())
    monkeypatch.setenv("GFIMU_PROGRESS", "1")
    assert _progress.wanted(True) and not _progress.wanted(False)
    with pytest.raises(gfimu.GfimuError, match="progress"):
        _progress.wanted("yes")


def test_status_shows_the_elapsed_time_only_after_its_delay_and_erases_itself() -> None:
    out = io.StringIO()
    with _progress.Status("working", True, delay=0.05, stream=out) as st:
        time.sleep(0.3)
    text = out.getvalue()
    assert st.shown and "\rworking ... 0 s" in text
    assert text.endswith("\r" + " " * len("working ... 0 s") + "\r")  # erased
    quick = io.StringIO()
    with _progress.Status("working", True, delay=5.0, stream=quick) as st:
        pass
    assert not st.shown and quick.getvalue() == ""  # a short call shows nothing
    off = io.StringIO()
    assert _progress.Status("x", False, delay=0.0, stream=off).run(time.sleep, 0.1) is None
    assert off.getvalue() == ""


def _recording() -> gfimu.io.ArrayRecording:
    lay = gfimu.io.mimu4444_layout()
    y = gfimu.simulate(lay, gfimu.trajectories.spin(3.0, (0, 0, 1)), 62.5, 2.0, seed=2).y
    return gfimu.io.ArrayRecording(t=np.arange(y.shape[0]) / 62.5, accel=y, layout=lay)


def test_estimate_rate_shows_a_status_when_asked(monkeypatch, capsys) -> None:
    rec = _recording()
    monkeypatch.setattr(_progress, "STATUS_DELAY", 0.0)
    monkeypatch.setenv("GFIMU_PROGRESS", "1")
    quiet = gfimu.estimate_rate(rec, "tracker", use_gyro=False, accel_sd=0.05, progress=False)
    assert capsys.readouterr().err == ""
    shown = gfimu.estimate_rate(rec, "tracker", use_gyro=False, accel_sd=0.05)
    assert "estimate_rate: tracker over 125 samples ..." in capsys.readouterr().err
    np.testing.assert_array_equal(shown.omega, quiet.omega)  # the same estimate either way
    monkeypatch.delenv("GFIMU_PROGRESS")
    gfimu.estimate_rate(rec, "tracker", use_gyro=False, accel_sd=0.05)
    assert capsys.readouterr().err == ""  # not a terminal
    with pytest.raises(gfimu.GfimuError, match="progress"):
        gfimu.estimate_rate(rec, "tracker", use_gyro=False, accel_sd=0.05, progress="no")


def test_parallel_map_shows_no_bar_off_a_terminal(monkeypatch, capsys) -> None:
    from gfimu._executors import parallel_map

    monkeypatch.delenv("GFIMU_PROGRESS", raising=False)
    assert parallel_map(abs, [-1, -2, 3], executor="serial", progress=True) == [1, 2, 3]
    assert capsys.readouterr().err == ""
