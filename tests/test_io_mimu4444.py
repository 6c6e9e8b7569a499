"""gfimu.io.read_mimu4444: a synthetic stream written packet by packet (checksums, time-stamp
wrap, lost and corrupted packets, a truncated tail, saturation, the bottom IMUs' frame),
properties over random corruption, and the shipped recording."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

import gfimu
from _mimu4444 import DATA, HAVE_SHARED, SHARED
from gfimu.io import read_mimu4444, write_mimu4444_packet

C = np.array([[0.0, -1, 0], [-1, 0, 0], [0, 0, -1]])
ACC = 9.80665 / 2048
GYR = math.radians(1 / 16.4)
TICKS = 1_024_000  # 16 ms at 64 MHz


def _values(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.integers(-3000, 3000, size=(n, 8, 6))


def _stream(values: np.ndarray, numbers: list[int], stamps: list[int]) -> list[bytes]:
    return [write_mimu4444_packet(n, s, v) for n, s, v in zip(numbers, stamps, values, strict=True)]


def _expected(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Array-frame accelerometer (m/s^2) and gyro (rad/s) samples, computed from the counts."""
    acc = values[:, :, :3] * ACC
    gyr = values[:, :, 3:] * GYR
    for k in range(1, 8, 2):
        acc[:, k] = acc[:, k] @ C.T
        gyr[:, k] = gyr[:, k] @ C.T
    return acc.reshape(-1, 24), gyr.reshape(-1, 24)


def test_synthetic_stream(tmp_path):
    rng = np.random.default_rng(0)
    n = 40
    vals = _values(rng, n)
    vals[3, 1, 1] = 32767  # IMU 2 sensor y accel saturated -> array x of IMU 2 (channel 3)
    vals[4, 0, 5] = -32768  # IMU 1 gyro z saturated -> channel 2
    vals[5, 3, 3] = -32767  # IMU 4 gyro sensor x -> array y (channel 10)
    start = (1 << 32) - 10 * TICKS  # the time stamp wraps after 10 packets
    numbers = [(65530 + k) % 65536 for k in range(n)]  # the packet number wraps too
    stamps = [(start + k * TICKS) % (1 << 32) for k in range(n)]
    pk = _stream(vals, numbers, stamps)
    corrupt = bytearray(pk[12])
    corrupt[50] ^= 0xFF  # a bad checksum
    lost = 20  # a packet missing from the stream
    body = (
        b"\x01\x02\xaa\x03"
        + b"".join(pk[:12])
        + bytes(corrupt)
        + b"".join(pk[13:lost])
        + b"".join(pk[lost + 1 :])
    )
    body += pk[0][:50]  # a truncated tail
    path = tmp_path / "s.bin"
    path.write_bytes(body)
    rec = read_mimu4444(path)
    m = rec.meta
    assert m["leading_bytes"] == 4 and m["packets"] == n - 2
    assert m["checksum_errors"] == 1
    assert m["skipped"] == (
        {"offset": 4 + 12 * 106, "length": 106, "reason": "checksum mismatch", "bad_checksum_headers": 1},
    )
    assert m["trailing_bytes"] == 50 and m["trailing_offset"] == len(body) - 50
    assert m["timestamp_wraps"] == 1 and m["duplicate_packets"] == 0
    assert m["missing_packets"] == 2
    assert [g["missing"] for g in m["gaps"]] == [1, 1]
    # Rows: every packet in order, NaN for the two that did not arrive.
    assert rec.n == n
    acc, gyr = _expected(vals.astype(float))
    ok = np.ones(n, dtype=bool)
    ok[[12, lost]] = False
    assert_allclose(rec.accel[ok], acc[ok], rtol=0, atol=1e-12)
    assert_allclose(rec.gyro[ok], gyr[ok], rtol=0, atol=1e-12)
    assert np.all(np.isnan(rec.accel[~ok])) and np.all(np.isnan(rec.gyro[~ok]))
    # Time stamps unwrapped: exactly 16 ms apart, interpolated at the missing rows.
    assert_allclose(rec.t, np.arange(n) * TICKS / 64e6, rtol=0, atol=1e-12)
    assert rec.fs == 62.5
    # Saturation: at full scale, in the array-frame channel of the sensor axis.
    sat_a = rec.accel_saturated()
    sat_g = rec.gyro_saturated()
    assert sat_a[3, 3] and sat_a.sum() == 1
    assert sat_g[4, 2] and sat_g[5, 10] and sat_g.sum() == 2
    assert m["saturated_accel"][3] == 1 and m["saturated_gyro"][2] == 1 and m["saturated_gyro"][10] == 1
    # With gaps="drop" the missing rows are left out, counted all the same.
    dropped = read_mimu4444(path, gaps="drop")
    assert dropped.n == n - 2 and dropped.meta["missing_packets"] == 2
    assert_allclose(dropped.accel, acc[ok], rtol=0, atol=1e-12)


def test_layout_and_frames():
    lay = gfimu.io.mimu4444_layout()
    assert lay.n == 24 and lay.names[:4] == ("imu1.ax", "imu1.ay", "imu1.az", "imu2.ax")
    assert_allclose(lay.positions[3], [-0.00945, 0.00945, -0.001])
    assert_allclose(lay.directions, np.tile(np.eye(3), (8, 1)))
    csv = np.loadtxt(DATA / "IMU_positions.csv", delimiter=",", skiprows=1, usecols=range(1, 9))
    assert_allclose(lay.positions[::3], csv.T)


def test_duplicates_are_dropped_and_counted(tmp_path):
    vals = _values(np.random.default_rng(1), 5)
    pk = _stream(vals, [0, 1, 2, 3, 4], [k * TICKS for k in range(5)])
    path = tmp_path / "d.bin"
    path.write_bytes(b"".join(pk[:3]) + pk[2] + b"".join(pk[3:]))
    rec = read_mimu4444(path)
    assert rec.n == 5 and rec.meta["duplicate_packets"] == 1


# -- bad input -------------------------------------------------------------------------------------
def test_another_format_is_refused(tmp_path):
    p = tmp_path / "notes.bin"
    p.write_text("time,ax,ay\n" * 100)
    with pytest.raises(
        gfimu.GfimuError, match=r"notes\.bin: not a MIMU4444 recording: no valid 106-byte packet"
    ):
        read_mimu4444(p)
    rec_npz = tmp_path / "x.bin"
    rec_npz.write_bytes(bytes(range(256)) * 4)  # holds 0xAA, but no valid packet
    with pytest.raises(
        gfimu.GfimuError, match=r"the first 0xAA header at byte 170 does not start a valid packet"
    ):
        read_mimu4444(rec_npz)


def test_truncated_file_is_refused(tmp_path):
    pk = write_mimu4444_packet(0, 0, np.zeros((8, 6)))
    p = tmp_path / "t.bin"
    p.write_bytes(pk[:80])
    with pytest.raises(gfimu.GfimuError, match=r"t\.bin: truncated .*80 bytes \(a packet header at byte 0\)"):
        read_mimu4444(p)
    p.write_bytes(b"")
    with pytest.raises(gfimu.GfimuError, match="0 bytes"):
        read_mimu4444(p)
    with pytest.raises(gfimu.GfimuError, match="cannot read"):
        read_mimu4444(tmp_path / "missing.bin")
    with pytest.raises(gfimu.GfimuError, match="gaps must be"):
        read_mimu4444(p, gaps="zero")


@given(
    n=st.integers(2, 30),
    corrupt=st.sets(st.integers(0, 29), max_size=6),
    junk=st.lists(st.binary(min_size=1, max_size=40), min_size=0, max_size=4),
    seed=st.integers(0, 2**16),
)
def test_recovers_every_intact_packet(tmp_path_factory, n, corrupt, junk, seed):
    rng = np.random.default_rng(seed)
    vals = _values(rng, n)
    pk = _stream(vals, list(range(n)), [k * TICKS for k in range(n)])
    bad = {k for k in corrupt if k < n}
    parts = []
    for k, p in enumerate(pk):
        if k in bad:
            q = bytearray(p)
            q[int(rng.integers(8, 104))] ^= 1 + int(rng.integers(0, 255))
            p = bytes(q)
        parts.append(p)
        if junk and k % 7 == 3:
            parts.append(junk[k % len(junk)])
    path = tmp_path_factory.mktemp("h") / "r.bin"
    path.write_bytes(b"".join(parts))
    good = [k for k in range(n) if k not in bad]
    if not good:
        with pytest.raises(gfimu.GfimuError):
            read_mimu4444(path)
        return
    rec = read_mimu4444(path, gaps="drop")
    assert rec.meta["packets"] == len(good)
    acc, _ = _expected(vals.astype(float))
    assert_allclose(rec.accel, acc[good], rtol=0, atol=1e-12)
    assert rec.meta["missing_packets"] == sum(1 for k in bad if good[0] < k < good[-1])
    skipped = sum(s["length"] for s in rec.meta["skipped"])
    assert rec.meta["leading_bytes"] + skipped + 106 * len(good) + rec.meta["trailing_bytes"] == len(
        b"".join(parts)
    )


def test_shipped_recording():
    rec = read_mimu4444(DATA / "exp_1.bin")
    m = rec.meta
    assert (rec.n, rec.n_accel, rec.n_gyro) == (37439, 24, 24)
    assert m["packets"] == 37439 and m["leading_bytes"] == 4 and m["trailing_bytes"] == 83
    assert m["checksum_errors"] == 0 and m["missing_packets"] == 0 and m["skipped"] == ()
    assert m["timestamp_wraps"] == 9
    assert 598 < rec.t[-1] < 600 and abs(np.median(np.diff(rec.t)) - 0.016) < 1e-6
    assert m["saturated_gyro_samples"] > 800
    # After the frame rotation every IMU senses the same gravity at rest (within the biases).
    f = rec.accel[:400].mean(axis=0).reshape(8, 3)
    assert np.abs(f - f.mean(axis=0)).max() < 1.0
    assert_allclose(np.linalg.norm(f, axis=1), 9.81, atol=0.8)
    # ... and the same rotation: the gyros agree in motion.
    g = rec.gyro[31000:37000].reshape(-1, 8, 3)
    okay = ~rec.gyro_saturated()[31000:37000].reshape(-1, 8, 3).any(axis=(1, 2))
    spread = np.abs(g[okay] - g[okay].mean(axis=1, keepdims=True)).mean()
    assert spread < 0.2 * np.abs(g[okay]).mean()


@pytest.mark.skipif(not HAVE_SHARED, reason="../shared/data/mimu4444 not present")
@pytest.mark.parametrize("k", range(1, 7))
def test_shared_recordings_parse_cleanly(k):
    rec = read_mimu4444(SHARED / f"exp_{k}.bin")
    m = rec.meta
    assert m["checksum_errors"] == 0 and m["missing_packets"] == 0 and m["skipped"] == ()
    assert 37000 <= m["packets"] <= 39500
    assert_array_equal(np.diff(rec.t) > 0, True)


# -- bounded in memory, in order ------------------------------------------------------------------
@pytest.fixture
def limit():
    before = gfimu.memory_limit()
    yield
    gfimu.set_memory_limit(before)


def _forged(n: int, step: int) -> bytes:
    """Valid packets whose numbers and time stamps (in periods) both jump by ``step``."""
    vals = _values(np.random.default_rng(2), n)
    numbers = [(k * step) % 65536 for k in range(n)]
    stamps = [(k * step * TICKS) % (1 << 32) for k in range(n)]
    return b"".join(_stream(vals, numbers, stamps))


@pytest.mark.parametrize("step", [65534, 30000, 4000, 2100])
def test_a_gap_the_recording_cannot_confirm_is_a_discontinuity(tmp_path, step):
    n = 40
    path = tmp_path / "forged.bin"
    path.write_bytes(_forged(n, step))
    rec = read_mimu4444(path)
    # No rows of NaN: every row is a packet read; each jump is reported with its reason.
    assert rec.n <= 2 * n and rec.meta["missing_packets"] <= n
    assert not np.isnan(rec.accel).any()
    assert len(rec.meta["discontinuities"]) == n - 1
    assert all(d["reason"] for d in rec.meta["discontinuities"])
    assert_array_equal(np.diff(rec.t) > 0, True)


def test_gaps_fill_at_most_as_many_rows_as_packets_read(tmp_path):
    # A forged clock of 1 tick per packet: 300 packets in a row, then 100 packets with 100
    # missing before each. The time stamps agree with the numbers, yet the gaps filled hold
    # no more samples than the 400 packets read.
    n = 400
    vals = _values(np.random.default_rng(3), n)
    numbers = [k if k < 300 else 299 + (k - 299) * 101 for k in range(n)]
    path = tmp_path / "sparse.bin"
    path.write_bytes(b"".join(_stream(vals, numbers, numbers)))
    rec = read_mimu4444(path)
    assert rec.meta["missing_packets"] == 400 and rec.n == 800
    assert [g["missing"] for g in rec.meta["gaps"]] == [100] * 4
    assert len(rec.meta["discontinuities"]) == 96
    assert {d["reason"] for d in rec.meta["discontinuities"]} == {"more packets missing than read"}


def test_reading_is_checked_against_the_memory_limit(tmp_path, limit):
    path = tmp_path / "big.bin"
    path.write_bytes(_forged(4000, 1))  # 424 kB
    assert read_mimu4444(path).n == 4000
    gfimu.set_memory_limit(2**20)
    with pytest.raises(
        gfimu.GfimuError, match=r"path: reading big\.bin .* would need .* more than the limit"
    ):
        read_mimu4444(path)


def _swap(raw: bytes, first: int, k: int) -> bytes:
    """``raw`` with packets ``k`` and ``k + 1`` (after ``first`` leading bytes) swapped."""
    a, b, c = first + k * 106, first + (k + 1) * 106, first + (k + 2) * 106
    return raw[:a] + raw[b:c] + raw[a:b] + raw[c:]


def test_swapped_packets_are_put_back_in_order(tmp_path):
    raw = (DATA / "exp_1.bin").read_bytes()
    ref = read_mimu4444(DATA / "exp_1.bin")
    path = tmp_path / "swapped.bin"
    path.write_bytes(_swap(_swap(raw, 4, 1000), 4, 20000))
    rec = read_mimu4444(path)
    assert rec.n == ref.n and rec.meta["reordered_packets"] == 2
    assert_array_equal(rec.t, ref.t)
    assert_array_equal(rec.accel, ref.accel)
    assert_array_equal(rec.gyro, ref.gyro)
    assert rec.meta["discontinuities"] == () and rec.meta["missing_packets"] == 0


def test_a_packet_whose_time_stamp_disagrees_with_its_number_is_dropped(tmp_path):
    n = 10
    vals = _values(np.random.default_rng(5), n)
    stamps = [k * TICKS for k in range(n)]
    stamps[5] = 3 * TICKS  # number 5, but the time of packet 3
    path = tmp_path / "late.bin"
    path.write_bytes(b"".join(_stream(vals, list(range(n)), stamps)))
    rec = read_mimu4444(path)
    assert rec.meta["out_of_order_dropped"] == 1 and rec.meta["missing_packets"] == 1
    assert rec.n == n
    assert_allclose(rec.t, np.arange(n) * TICKS / 64e6, rtol=0, atol=1e-12)
    assert np.isnan(rec.accel[5]).all() and not np.isnan(np.delete(rec.accel, 5, axis=0)).any()
    dropped = read_mimu4444(path, gaps="drop")
    assert dropped.n == n - 1


def test_a_restarted_packet_counter_is_a_discontinuity_in_file_order(tmp_path):
    n = 20
    vals = _values(np.random.default_rng(6), n)
    numbers = [5000 + k for k in range(10)] + list(range(10))  # the counter restarts
    stamps = [k * TICKS for k in range(n)]
    path = tmp_path / "restart.bin"
    path.write_bytes(b"".join(_stream(vals, numbers, stamps)))
    rec = read_mimu4444(path)
    acc, _ = _expected(vals.astype(float))
    assert rec.n == n and rec.meta["reordered_packets"] == 0
    assert_allclose(rec.accel, acc, rtol=0, atol=1e-12)
    (d,) = rec.meta["discontinuities"]
    assert d["sample"] == 9 and d["packet_step"] == (0 - 5009) % 65536


def test_write_packet_checks_its_arguments():
    for args, match in (
        ((1, 2, np.nan), "values"),
        ((1, 2, np.full((8, 6), np.nan)), "values must be integers"),
        ((1, 2, np.full((8, 6), 0.5)), "values must be integers"),
        ((1, 2, np.full((8, 6), 40000)), "int16"),
        ((65536, 2, np.zeros((8, 6))), "number"),
        ((1.5, 2, np.zeros((8, 6))), "number"),
        ((1, -1, np.zeros((8, 6))), "stamp"),
        ((1, 2, "abc"), "values"),
    ):
        with pytest.raises(gfimu.GfimuError, match=match):
            write_mimu4444_packet(*args)
