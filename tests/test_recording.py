"""gfimu.io.ArrayRecording: validation, read-only data, slicing, .npz and CSV round trips."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_array_equal

import gfimu
from gfimu.io import ArrayRecording


def _rec(n: int = 20, nacc: int = 6, ngyro: int | None = 3, seed: int = 0) -> ArrayRecording:
    rng = np.random.default_rng(seed)
    lay = gfimu.Layout(rng.standard_normal((nacc, 3)) * 0.01, rng.standard_normal((nacc, 3)))
    acc = rng.standard_normal((n, nacc))
    acc[2, 1] = np.nan
    kw: dict[str, Any] = {}
    if ngyro:
        g = rng.standard_normal((n, ngyro))
        g[4, 0] = np.nan
        kw = dict(
            gyro=g, gyro_directions=rng.standard_normal((ngyro, 3)), gyro_positions=np.zeros((ngyro, 3))
        )
    return ArrayRecording(
        t=np.arange(n) * 0.016 + 5.0,
        accel=acc,
        layout=lay,
        accel_range=150.0,
        gyro_range=35.0,
        meta={"source": "x", "nested": {"a": [1, 2.5, "s"], "b": None}},
        **kw,
    )


def _same(a: ArrayRecording, b: ArrayRecording) -> None:
    assert_array_equal(a.t, b.t)
    assert_array_equal(a.accel, b.accel)
    # A layout normalises its directions when it is built, so reading may move them by an ulp.
    assert a.layout.names == b.layout.names
    assert_array_equal(a.layout.positions, b.layout.positions)
    np.testing.assert_allclose(a.layout.directions, b.layout.directions, rtol=0, atol=4e-16)
    if a.gyro is None:
        assert b.gyro is None
    else:
        assert_array_equal(a.gyro, b.gyro)
        assert_array_equal(a.gyro_directions, b.gyro_directions)
        assert_array_equal(a.gyro_positions, b.gyro_positions)
        assert a.gyro_names == b.gyro_names
    assert (a.accel_range, a.gyro_range, a.fs) == (b.accel_range, b.gyro_range, b.fs)
    assert dict(a.meta) == dict(b.meta)


def test_fields_are_validated_and_read_only():
    rec = _rec()
    assert rec.n == 20 and rec.n_accel == 6 and rec.n_gyro == 3 and len(rec) == 20
    assert rec.fs == pytest.approx(62.5)
    assert rec.gyro_names == ("g0", "g1", "g2")
    assert_array_equal(np.linalg.norm(rec.gyro_directions, axis=1).round(12), 1.0)
    for arr in (rec.t, rec.accel, rec.gyro, rec.gyro_directions):
        with pytest.raises(ValueError):
            arr[0] = 1.0
    with pytest.raises(TypeError):
        rec.meta["x"] = 1  # type: ignore[index]
    with pytest.raises(dataclasses.FrozenInstanceError):
        rec.fs = 10.0  # type: ignore[misc]
    assert rec.meta["nested"]["a"] == (1, 2.5, "s")
    # NaN is missing data, never an error.
    assert np.isnan(rec.accel[2, 1])


def test_inputs_are_not_mutated_or_shared():
    acc = np.ones((5, 3))
    lay = gfimu.Layout(np.zeros((3, 3)), np.eye(3))
    rec = ArrayRecording(t=np.arange(5.0), accel=acc, layout=lay)
    acc[0, 0] = 7.0
    assert rec.accel[0, 0] == 1.0
    assert acc.flags.writeable


def test_bad_fields():
    lay = gfimu.Layout(np.zeros((3, 3)), np.eye(3))
    t = np.arange(5.0)
    with pytest.raises(
        gfimu.GfimuError, match=r"t must be strictly increasing; t\[2\] = 2\.0 and t\[3\] = 2\.0"
    ):
        ArrayRecording(t=[0, 1, 2, 2, 3], accel=np.zeros((5, 3)), layout=lay)
    with pytest.raises(gfimu.GfimuError, match=r"t must be finite; t\[1\]"):
        ArrayRecording(t=[0, np.nan, 2], accel=np.zeros((3, 3)), layout=lay)
    with pytest.raises(gfimu.GfimuError, match="accel has 4 rows but t has 5 samples"):
        ArrayRecording(t=t, accel=np.zeros((4, 3)), layout=lay)
    with pytest.raises(gfimu.GfimuError, match="gyro has 6 rows but t has 5 samples"):
        ArrayRecording(t=t, accel=np.zeros((5, 3)), layout=lay, gyro=np.zeros((6, 3)))
    with pytest.raises(gfimu.GfimuError, match="accel has 2 columns but the layout has 3 channels"):
        ArrayRecording(t=t, accel=np.zeros((5, 2)), layout=lay)
    with pytest.raises(gfimu.GfimuError, match=r"layout must be a gfimu\.Layout"):
        ArrayRecording(t=t, accel=np.zeros((5, 3)), layout="imu")  # type: ignore[arg-type]
    with pytest.raises(gfimu.GfimuError, match="gyro_directions is needed for 2 gyro channels"):
        ArrayRecording(t=t, accel=np.zeros((5, 3)), layout=lay, gyro=np.zeros((5, 2)))
    with pytest.raises(gfimu.GfimuError, match="gyro_directions has 2 rows but gyro has 3 channels"):
        ArrayRecording(
            t=t, accel=np.zeros((5, 3)), layout=lay, gyro=np.zeros((5, 3)), gyro_directions=np.eye(3)[:2]
        )
    with pytest.raises(gfimu.GfimuError, match="gyro_positions is given but gyro is None"):
        ArrayRecording(t=t, accel=np.zeros((5, 3)), layout=lay, gyro_positions=np.zeros((3, 3)))
    with pytest.raises(gfimu.GfimuError, match="accel_range must be positive"):
        ArrayRecording(t=t, accel=np.zeros((5, 3)), layout=lay, accel_range=0)
    with pytest.raises(gfimu.GfimuError, match=r"meta\.x: metadata must be"):
        ArrayRecording(t=t, accel=np.zeros((5, 3)), layout=lay, meta={"x": object()})
    with pytest.raises(gfimu.GfimuError, match="t must be strictly increasing"):
        dataclasses.replace(_rec(), t=np.zeros(20))


def test_slicing_helpers():
    rec = _rec(n=50)
    s = rec.select(10, 20)
    assert s.n == 10 and s.meta["selected"] == (10, 20)
    assert_array_equal(s.accel, rec.accel[10:20])
    assert s.select(2, 4).meta["selected"] == (12, 14)
    b = rec.between(rec.t[5], rec.t[9])
    assert_array_equal(b.t, rec.t[5:9])
    h = rec.with_gyro_hidden(30)
    assert np.all(np.isnan(h.gyro[30:])) and not np.any(np.isnan(h.gyro[:4]))
    assert np.isnan(rec.gyro[4, 0]) and not np.isnan(rec.gyro[30:]).all()
    with pytest.raises(gfimu.GfimuError, match="holds no sample"):
        rec.select(10, 10)
    with pytest.raises(gfimu.GfimuError, match="no gyros"):
        _rec(ngyro=None).with_gyro_hidden()


def test_saturation_flags():
    rec = _rec()
    acc = np.array(rec.accel)
    acc[0, 0] = 150.0
    acc[1, 0] = -200.0
    r = dataclasses.replace(rec, accel=acc)
    sat = r.accel_saturated()
    assert sat[0, 0] and sat[1, 0] and sat.sum() == 2  # NaN is missing, not saturated


def test_npz_round_trip(tmp_path):
    for rec in (_rec(), _rec(ngyro=None), dataclasses.replace(_rec(), accel_range=math.inf)):
        p = tmp_path / "r.npz"
        rec.save(p)
        _same(rec, ArrayRecording.load(p))


def test_csv_round_trip(tmp_path):
    for rec in (_rec(), _rec(ngyro=None)):
        p = tmp_path / "r.csv"
        rec.to_csv(p)
        _same(rec, ArrayRecording.from_csv(p))
    head = (tmp_path / "r.csv").read_text().splitlines()
    assert head[0] == "# gfimu-recording 1"
    assert next(line for line in head if not line.startswith("#")).startswith("t,a0,a1")


def test_plain_csv_with_a_layout(tmp_path):
    lay = gfimu.Layout(np.zeros((2, 3)), np.eye(3)[:2], ["ax", "ay"])
    p = tmp_path / "plain.csv"
    p.write_text("t,ax,ay,gx,gy,gz\n0,1,2,0.1,0.2,0.3\n0.01,1.5,nan,0.1,0.2,0.3\n")
    rec = ArrayRecording.from_csv(p, layout=lay, accel_range=160.0)
    assert rec.n == 2 and rec.n_gyro == 3 and rec.gyro_names == ("gx", "gy", "gz")
    assert np.isnan(rec.accel[1, 1]) and rec.accel_range == 160.0 and rec.fs == pytest.approx(100.0)


def test_bad_files(tmp_path):
    p = tmp_path / "x.npz"
    p.write_bytes(b"not a zip file at all")
    with pytest.raises(gfimu.GfimuError, match=r"x\.npz: not a \.npz recording"):
        ArrayRecording.load(p)
    np.savez(p, a=np.zeros(3))
    with pytest.raises(gfimu.GfimuError, match=r"x\.npz: not a gfimu recording \(no field 't'\)"):
        ArrayRecording.load(p)
    with pytest.raises(gfimu.GfimuError, match="cannot read"):
        ArrayRecording.load(tmp_path / "none.npz")
    with pytest.raises(gfimu.GfimuError, match=r"saved as \.npz"):
        _rec().save(tmp_path / "x.csv")
    c = tmp_path / "x.csv"
    c.write_text("a,b\n1,2\n")
    with pytest.raises(gfimu.GfimuError, match=r"x\.csv: line 1: the first column must be 't'"):
        ArrayRecording.from_csv(c)
    c.write_text("t,a0\n0,1\n")
    with pytest.raises(gfimu.GfimuError, match="no '# layout:' header line; pass layout="):
        ArrayRecording.from_csv(c)
    lay = gfimu.Layout(np.zeros((1, 3)), [[1, 0, 0]], ["a0"])
    c.write_text("t,a0\n0,1\n1,x\n")
    with pytest.raises(gfimu.GfimuError, match="data rows are not numbers"):
        ArrayRecording.from_csv(c, layout=lay)
    c.write_text("t,a0\n0,1\n0,2\n")
    with pytest.raises(gfimu.GfimuError, match=r"x\.csv: t must be strictly increasing"):
        ArrayRecording.from_csv(c, layout=lay)
    c.write_text("t,b0\n0,1\n")
    with pytest.raises(gfimu.GfimuError, match="must be the layout's channels"):
        ArrayRecording.from_csv(c, layout=lay)


@given(
    n=st.integers(1, 12),
    nacc=st.integers(1, 5),
    ngyro=st.sampled_from([0, 3, 6]),
    nan_frac=st.floats(0, 0.5),
    seed=st.integers(0, 1000),
)
def test_round_trips_are_exact(tmp_path_factory, n, nacc, ngyro, nan_frac, seed):
    rng = np.random.default_rng(seed)
    lay = gfimu.Layout(rng.standard_normal((nacc, 3)), rng.standard_normal((nacc, 3)))
    acc = rng.standard_normal((n, nacc)) * 10 ** rng.uniform(-300, 300, size=(n, nacc))
    acc[rng.random((n, nacc)) < nan_frac] = np.nan
    kw: dict[str, Any] = {}
    if ngyro:
        g = rng.standard_normal((n, ngyro))
        g[rng.random((n, ngyro)) < nan_frac] = np.nan
        kw = dict(gyro=g)
    rec = ArrayRecording(t=np.cumsum(rng.uniform(1e-3, 1, n)), accel=acc, layout=lay, fs=50.0, **kw)
    d = tmp_path_factory.mktemp("rt")
    rec.save(d / "r.npz")
    _same(rec, ArrayRecording.load(d / "r.npz"))
    rec.to_csv(d / "r.csv")
    _same(rec, ArrayRecording.from_csv(d / "r.csv"))


def _timed(n: int = 20, ngyro: int | None = 3, ages: bool = True) -> ArrayRecording:
    rec = _rec(n=n, ngyro=ngyro)
    rng = np.random.default_rng(7)
    return dataclasses.replace(
        rec,
        accel_clock=np.array([0, 0, 1, 1, 2, 2]),
        gyro_clock=np.array([2, 1, 0]) if ngyro else None,
        sample_age=rng.uniform(0, 1e-3, (n, 4)) if ages else None,
    )


def _same_clocks(a: ArrayRecording, b: ArrayRecording) -> None:
    for name in ("accel_clock", "gyro_clock", "sample_age"):
        x, y = getattr(a, name), getattr(b, name)
        if x is None:
            assert y is None, name
        else:
            assert_array_equal(x, y)
            assert x.dtype == y.dtype, name


def test_clocks_and_ages_are_kept():
    rec = _timed()
    assert rec.accel_clock is not None and rec.accel_clock.dtype == np.int64
    assert rec.n_clocks == 4 and _rec().n_clocks == 0 and _timed(ages=False).n_clocks == 3
    for arr in (rec.accel_clock, rec.gyro_clock, rec.sample_age):
        with pytest.raises(ValueError):
            arr[0] = 1  # type: ignore[index]
    part = rec.select(3, 9)
    assert_array_equal(part.sample_age, rec.sample_age[3:9])
    assert_array_equal(part.accel_clock, rec.accel_clock)
    _same_clocks(rec, dataclasses.replace(rec, fs=62.5))
    _same_clocks(rec.with_gyro_hidden(2, 5), rec)
    # A recording without timing information has none of it.
    plain = _rec()
    assert plain.accel_clock is None and plain.gyro_clock is None and plain.sample_age is None


def test_bad_clocks_name_the_argument():
    rec = _rec()
    bad: list[tuple[dict[str, Any], str]] = [
        (dict(sample_age=np.zeros((20, 2))), "sample_age is given but accel_clock is None"),
        (dict(gyro_clock=[0, 0, 0]), "gyro_clock is given but accel_clock is None"),
        (dict(accel_clock=[0, 0, 1]), r"accel_clock must be a 1-dimensional array of 6"),
        (dict(accel_clock=[0, 0, 1, 1, 2, -1]), r"accel_clock must be >= 0"),
        (dict(accel_clock=[0, 0, 1, 1, 2, 2.5]), r"accel_clock must hold integer"),
        (dict(accel_clock=[True] * 6), r"accel_clock must hold integer"),
        (
            dict(accel_clock=np.zeros(6, int), gyro_clock=[0, 1]),
            r"gyro_clock must be a 1-dimensional array of 3",
        ),
        (dict(accel_clock=np.zeros(6, int), sample_age=np.zeros((19, 1))), r"sample_age has 19 rows"),
        (dict(accel_clock=[0, 0, 1, 1, 2, 2], sample_age=np.zeros((20, 2))), r"sample_age has 2 columns"),
        (
            dict(accel_clock=np.zeros(6, int), gyro_clock=[0, 0, 3], sample_age=np.zeros((20, 3))),
            r"sample_age has 3 columns but the clock indices reach 3",
        ),
        (
            dict(accel_clock=np.zeros(6, int), sample_age=np.full((20, 1), np.nan)),
            r"sample_age must be finite; sample_age\[0, 0\]",
        ),
    ]
    for kw, msg in bad:
        with pytest.raises(gfimu.GfimuError, match=msg):
            dataclasses.replace(rec, **kw)
    with pytest.raises(gfimu.GfimuError, match="gyro_clock is given but gyro is None"):
        dataclasses.replace(_rec(ngyro=None), accel_clock=np.zeros(6, int), gyro_clock=[0, 0, 0])


def test_clock_round_trips(tmp_path):
    for rec in (_timed(), _timed(ages=False), _timed(ngyro=None), _rec()):
        rec.save(tmp_path / "r.npz")
        back = ArrayRecording.load(tmp_path / "r.npz")
        _same(rec, back)
        _same_clocks(rec, back)
        rec.to_csv(tmp_path / "r.csv")
        back = ArrayRecording.from_csv(tmp_path / "r.csv")
        _same(rec, back)
        _same_clocks(rec, back)
    head = (tmp_path / "r.csv").read_text()
    assert "accel_clock" not in head and "age.c" not in head
    _timed().to_csv(tmp_path / "t.csv")
    text = (tmp_path / "t.csv").read_text().splitlines()
    assert "# accel_clock: [0, 0, 1, 1, 2, 2]" in text and "# sample_age_columns: 4" in text
    assert next(x for x in text if x.startswith("t,")).endswith(",g0,g1,g2,age.c0,age.c1,age.c2,age.c3")
    broken = [x.replace("# sample_age_columns: 4", "# sample_age_columns: 99") for x in text]
    (tmp_path / "b.csv").write_text("\n".join(broken) + "\n")
    with pytest.raises(gfimu.GfimuError, match="sample_age_columns must be a count"):
        ArrayRecording.from_csv(tmp_path / "b.csv")
