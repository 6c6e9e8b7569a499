"""Reader of the MIMU4444 / OpenShoe packet stream (8 MPU-9150 IMUs, 24 + 24 channels).

The packet format, frames and geometry are those of the recordings published with Carlsson,
Skog & Jaldén, "Self-Calibration of Inertial Sensor Arrays", IEEE Sensors J. 21(6), 2021.
Parsing is vectorised numpy (a 4 MB recording reads in tens of milliseconds), which keeps file
formats out of the numerical core.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gfimu._arrays import as_choice, as_float_array, as_int, as_path, check_memory, shown
from gfimu._core import GfimuError
from gfimu.io.recording import ArrayRecording
from gfimu.layout import Layout

#: Bytes per packet: header 0xAA, packet number (u16), payload length (u8), time stamp (u32),
#: 8 x 6 int16 samples, checksum (u16); all big-endian.
PACKET_BYTES = 106
#: Payload length byte of a data packet.
PAYLOAD_LENGTH = 100
#: Time-stamp clock, Hz (the stamp wraps at 2**32 ticks, about 67 s).
CLOCK_HZ = 64e6
#: Ticks after which the time stamp wraps.
STAMP_WRAP = 1 << 32
#: Packet numbers wrap after this many packets.
COUNTER_WRAP = 1 << 16
#: A packet whose number is at most this many behind the stream's arrived late (it is put back
#: in its place); a larger step back is a discontinuity of the stream.
REORDER_WINDOW = 64
# The jump of the unwrapped packet numbers at a discontinuity (beyond any gap).
_SEGMENT = 1 << 20
#: Nominal sample rate of the recordings, Hz.
SAMPLE_RATE = 62.5
#: Accelerometer scale, m/s^2 per count (+-16 g).
ACCEL_SCALE = 9.80665 / 2048.0
#: Gyro scale, rad/s per count (+-2000 deg/s).
GYRO_SCALE = math.radians(1.0 / 16.4)
#: Largest raw magnitude that is not saturated is 32766; 32767 and -32768 are saturated.
RAW_FULL_SCALE = 32767
#: Full scale in physical units: ``|value| >= range`` is saturated.
ACCEL_RANGE = RAW_FULL_SCALE * ACCEL_SCALE
GYRO_RANGE = RAW_FULL_SCALE * GYRO_SCALE
#: Frame of the even (bottom) IMUs: array-frame vector = C @ sensor-frame vector.
BOTTOM_FRAME = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: Nominal IMU positions in the array frame, m (rows: IMU 1..8).
IMU_POSITIONS = np.array(
    [
        [-0.00945, 0.00945, 0.001],
        [-0.00945, 0.00945, -0.001],
        [-0.00945, -0.00945, 0.001],
        [-0.00945, -0.00945, -0.001],
        [0.00945, 0.00945, 0.001],
        [0.00945, 0.00945, -0.001],
        [0.00945, -0.00945, 0.001],
        [0.00945, -0.00945, -0.001],
    ]
)
N_IMU = 8
# Memory per byte of the file while it is parsed (the bytes, the header masks, the running
# checksum and its temporaries, the gathered packets and the samples they become), and per
# sample of the result (t, accelerometers and gyros, their NaN-filled and read-only copies, the
# saturation masks).
_BYTES_PER_FILE_BYTE = 48
_BYTES_PER_ROW = 3 * 8 * (1 + 6 * N_IMU) + 6 * N_IMU


def mimu4444_layout() -> Layout:
    """The nominal layout of the 24 accelerometer channels: channel ``3k + i`` is IMU ``k + 1``,
    axis ``i`` (x, y, z) of the array frame, at that IMU's nominal position."""
    pos = np.repeat(IMU_POSITIONS, 3, axis=0)
    dirs = np.tile(np.eye(3), (N_IMU, 1))
    names = [f"imu{k + 1}.a{ax}" for k in range(N_IMU) for ax in "xyz"]
    return Layout(pos, dirs, names, title="MIMU4444, 8 corner MPU-9150 IMUs")


def _be16(b: np.ndarray, at: int) -> np.ndarray:
    return (b[:, at].astype(np.int64) << 8) | b[:, at + 1]


def read_mimu4444(path: str | Path, *, gaps: str = "nan", layout: Layout | None = None) -> ArrayRecording:
    """Read a MIMU4444 recording (the raw OpenShoe packet stream, e.g. ``exp_1.bin``).

    Parameters
    ----------
    path : str or Path
        The binary file.
    gaps : {"nan", "drop"}
        Packets missing from the stream (a gap in the packet numbers, e.g. a packet skipped for
        a bad checksum) become rows of NaN at their interpolated times ("nan", default: the
        sample grid stays uniform), or are left out ("drop"). Either way they are counted in
        ``meta``. Only gaps the recording itself confirms are filled: the time stamps agree
        with the packet numbers, the gap is shorter than half the time-stamp wrap (33.5 s), and
        the filled gaps hold no more samples than the packets read. Any other jump is a
        discontinuity (``meta["discontinuities"]``, with its reason): ``t`` follows the time
        stamps across it, without rows of NaN.
    layout : Layout, optional
        The 24 accelerometer channels; default :func:`mimu4444_layout`.

    Returns
    -------
    ArrayRecording
        ``t`` from the unwrapped time stamps (s, 0 at the first packet); ``accel`` (m/s^2) and
        ``gyro`` (rad/s) with channel ``3k + i`` = IMU ``k + 1``, axis ``i`` in the array frame
        (the even IMUs rotated by :data:`BOTTOM_FRAME`); saturated samples keep their clipped
        value (``|value| >= accel_range`` / ``gyro_range``). ``meta`` holds the source, the
        packet count, every skipped byte range with its offset and reason, checksum errors,
        leading and trailing (truncated) bytes, missing and duplicate packets, packets that
        arrived out of order (``reordered_packets``: put back in their place by packet number;
        ``out_of_order_dropped``: dropped because their time stamp disagrees with their
        number), the gaps filled and the discontinuities (``sample``: the row before the
        jump), time-stamp wraps and the saturated samples per channel. Each IMU samples on its own clock:
        ``accel_clock`` and ``gyro_clock`` are ``k`` for the six channels of IMU ``k + 1``;
        ``sample_age`` is None (the recording does not say when each chip sampled).

    Raises
    ------
    GfimuError
        If the file cannot be read, holds no valid packet (another format) or only a
        truncated one; naming the file and the byte offset. If reading it would need more
        memory than :func:`gfimu.memory_limit`.
    """
    p = Path(as_path(path, "path"))
    as_choice(gaps, "gaps", ("nan", "drop"))
    try:
        with p.open("rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            check_memory("path", size * _BYTES_PER_FILE_BYTE, f"reading {p.name} ({shown(size)} bytes)")
            raw = fh.read()
    except OSError as exc:
        raise GfimuError(f"path: cannot read {p} ({exc.strerror or exc})") from None
    b = np.frombuffer(raw, dtype=np.uint8)
    size = b.size
    name = p.name
    if size < PACKET_BYTES:
        where = int(np.flatnonzero(b == 0xAA)[0]) if np.any(b == 0xAA) else None
        what = f"a packet header at byte {where}" if where is not None else "no packet header"
        raise GfimuError(
            f"{name}: truncated or not a MIMU4444 recording: {size} bytes ({what}); a packet has {PACKET_BYTES}"
        )
    # Candidate packet starts: header byte, payload length byte, matching checksum.
    cand = np.flatnonzero(b[: size - PACKET_BYTES + 1] == 0xAA)
    cand = cand[b[cand + 3] == PAYLOAD_LENGTH]
    csum = np.concatenate([[0], np.cumsum(b, dtype=np.int64)])
    sums = (csum[cand + 104] - csum[cand]) & 0xFFFF
    stored = (b[cand + 104].astype(np.int64) << 8) | b[cand + 105]
    good = cand[sums == stored]
    bad_checksum = set(cand[sums != stored].tolist())
    if good.size == 0:
        first = int(np.flatnonzero(b == 0xAA)[0]) if np.any(b == 0xAA) else None
        detail = (
            f"the first 0xAA header at byte {first} does not start a valid packet"
            if first is not None
            else "no 0xAA packet header"
        )
        raise GfimuError(
            f"{name}: not a MIMU4444 recording: no valid {PACKET_BYTES}-byte packet (header 0xAA, "
            f"payload length {PAYLOAD_LENGTH}, checksum); {detail}"
        )
    # Walk the stream: a valid packet advances by one packet, anything else resynchronises on
    # the next valid packet start.
    is_good = np.zeros(size + 1, dtype=bool)
    is_good[good] = True
    starts: list[int] = []
    skipped: list[dict[str, Any]] = []
    i = int(good[0])
    leading = i
    while i + PACKET_BYTES <= size:
        if is_good[i]:
            starts.append(i)
            i += PACKET_BYTES
            continue
        k = int(np.searchsorted(good, i, side="right"))
        nxt = int(good[k]) if k < good.size else size
        reason = "checksum mismatch" if i in bad_checksum else "no packet header"
        if nxt >= size:
            break
        skipped.append({"offset": i, "length": nxt - i, "reason": reason})
        i = nxt
    trailing = size - i
    # Count every bad-checksum packet header inside the skipped ranges too.
    bad_sorted = np.array(sorted(bad_checksum), dtype=np.int64)
    for s in skipped:
        lo, hi = s["offset"], s["offset"] + s["length"]
        s["bad_checksum_headers"] = int(
            np.searchsorted(bad_sorted, hi, side="left") - np.searchsorted(bad_sorted, lo, side="left")
        )
    checksum_errors = int(sum(s["bad_checksum_headers"] for s in skipped))
    pk = b[np.asarray(starts)[:, None] + np.arange(PACKET_BYTES)]
    number = _be16(pk, 1)
    stamp = (_be16(pk, 4) << 16) | _be16(pk, 6)
    counts = pk[:, 8:104].reshape(-1, 48, 2)
    values = ((counts[:, :, 0].astype(np.int16) << 8) | counts[:, :, 1].astype(np.int16)).reshape(
        -1, N_IMU, 6
    )
    order = _packet_order(number, stamp)
    number, stamp, values = number[order.keep], stamp[order.keep], values[order.keep]
    dts = np.diff(stamp) % STAMP_WRAP
    wraps = int(np.count_nonzero(np.diff(stamp) < 0))
    ticks = np.concatenate([[0], np.cumsum(dts)])
    t = ticks / CLOCK_HZ
    period = order.period / CLOCK_HZ
    gap_rows, discontinuities = _gaps(order.key, number, dts, order.period)
    missing = sum(lost for _, lost in gap_rows)
    if gaps == "nan" and missing:
        check_memory(
            "path",
            (t.size + missing) * _BYTES_PER_ROW,
            f"{name}: the {shown(t.size + missing)} samples of the recording with its gaps filled (NaN)",
        )
    raw_vals = values.astype(np.float64)
    accel = raw_vals[:, :, :3] * ACCEL_SCALE
    gyro = raw_vals[:, :, 3:] * GYRO_SCALE
    for imu in range(1, N_IMU, 2):
        accel[:, imu] = accel[:, imu] @ BOTTOM_FRAME.T
        gyro[:, imu] = gyro[:, imu] @ BOTTOM_FRAME.T
    accel = accel.reshape(-1, 3 * N_IMU)
    gyro = gyro.reshape(-1, 3 * N_IMU)
    # A count at full scale reads +-range once scaled (the bottom frame only permutes and flips
    # axes): the saturation of the recording as ArrayRecording.accel_saturated() sees it.
    sat_a = np.abs(accel) >= ACCEL_RANGE
    sat_g = np.abs(gyro) >= GYRO_RANGE
    # The row of each packet in the result.
    shift = np.zeros(t.size, dtype=np.int64)
    if gaps == "nan":
        for k, lost in gap_rows:
            shift[k + 1] += lost
    idx = np.arange(t.size) + np.cumsum(shift)
    if gaps == "nan" and gap_rows:
        total = t.size + missing
        full_t = np.empty(total)
        full_a = np.full((total, 3 * N_IMU), np.nan)
        full_g = np.full((total, 3 * N_IMU), np.nan)
        full_t[idx] = t
        full_a[idx] = accel
        full_g[idx] = gyro
        for k, lost in gap_rows:
            a, bnd = idx[k], idx[k + 1]
            full_t[a + 1 : bnd] = t[k] + (t[k + 1] - t[k]) * np.arange(1, lost + 1) / (lost + 1)
        t, accel, gyro = full_t, full_a, full_g
    names = [f"imu{k + 1}.g{ax}" for k in range(N_IMU) for ax in "xyz"]
    lay = mimu4444_layout() if layout is None else layout
    meta = {
        "source": name,
        "format": "mimu4444",
        "file_bytes": int(size),
        "packets": len(starts),
        "leading_bytes": int(leading),
        "skipped": skipped,
        "skipped_bytes": int(sum(s["length"] for s in skipped)),
        "checksum_errors": checksum_errors,
        "trailing_bytes": int(trailing),
        "trailing_offset": int(size - trailing),
        "duplicate_packets": order.duplicates,
        "reordered_packets": order.reordered,
        "out_of_order_dropped": order.dropped,
        "missing_packets": int(missing),
        "gaps": [{"sample": int(idx[k]), "missing": lost} for k, lost in gap_rows],
        "gaps_filled": gaps == "nan",
        "discontinuities": [dict(d, sample=int(idx[d["sample"]])) for d in discontinuities],
        "timestamp_wraps": wraps,
        "first_timestamp_ticks": int(stamp[0]),
        "first_packet_number": int(number[0]),
        "sample_period_median": period,
        "saturated_accel": np.count_nonzero(sat_a, axis=0).tolist(),
        "saturated_gyro": np.count_nonzero(sat_g, axis=0).tolist(),
        "saturated_gyro_samples": int(np.count_nonzero(sat_g.any(axis=1))),
        "saturated_accel_samples": int(np.count_nonzero(sat_a.any(axis=1))),
    }
    try:
        return ArrayRecording(
            t=t,
            accel=accel,
            layout=lay,
            gyro=gyro,
            gyro_directions=np.tile(np.eye(3), (N_IMU, 1)),
            gyro_positions=np.repeat(IMU_POSITIONS, 3, axis=0),
            accel_range=ACCEL_RANGE,
            gyro_range=GYRO_RANGE,
            fs=SAMPLE_RATE,
            meta=meta,
            gyro_names=tuple(names),
            accel_clock=np.repeat(np.arange(N_IMU), 3),
            gyro_clock=np.repeat(np.arange(N_IMU), 3),
        )
    except GfimuError as exc:
        raise GfimuError(f"{name}: {exc}") from None


@dataclass(frozen=True)
class _Order:
    """Which packets are kept, in which order, and the counts of :func:`_packet_order`."""

    keep: np.ndarray  # indices of the kept packets, in sample order
    key: np.ndarray  # their packet numbers unwrapped (a jump of _SEGMENT at a discontinuity)
    duplicates: int
    reordered: int
    dropped: int
    period: float  # the sample period, ticks: the median step of consecutive packet numbers


def _signed(step: np.ndarray, wrap: int) -> np.ndarray:
    """A step of a counter that wraps at ``wrap``, in ``[-wrap / 2, wrap / 2)``."""
    return (step + wrap // 2) % wrap - wrap // 2


def _packet_order(number: np.ndarray, stamp: np.ndarray) -> _Order:
    """The packets in the order of their numbers, each once, with time stamps that increase.

    A packet whose number is at most :data:`REORDER_WINDOW` behind the one before it arrived
    late and is put back in its place; a larger step back (or a forward step of half the
    counter range or more) starts a new stretch of the stream (a discontinuity, kept in file
    order). A number seen before (within the window) is a duplicate: the first copy is kept.
    A packet whose time stamp is not after the previous kept packet's (by less than the window)
    disagrees with its number and is dropped.
    """
    n = number.size
    step = _signed(np.diff(number), COUNTER_WRAP)
    late = (step < 0) & (step >= -REORDER_WINDOW)
    key = np.concatenate([[0], np.cumsum(np.where(step < -REORDER_WINDOW, _SEGMENT, step))])
    order = np.argsort(key, kind="stable")
    first = np.concatenate([[True], np.diff(key[order]) != 0])
    duplicates = int(n - np.count_nonzero(first))
    order = order[first]
    # The period from consecutive packets (nominal without any), and the window of a late
    # time stamp, in ticks.
    one = np.diff(number) % COUNTER_WRAP == 1
    dstamp = np.diff(stamp) % STAMP_WRAP
    period = float(np.median(dstamp[one])) if np.any(one) else CLOCK_HZ / SAMPLE_RATE
    window = REORDER_WINDOW * max(period, 1.0)
    ds = _signed(np.diff(stamp[order]), STAMP_WRAP)
    dropped = 0
    if np.any((ds <= 0) & (ds > -window)):
        kept = [int(order[0])]
        for i in order[1:].tolist():
            d = (int(stamp[i] - stamp[kept[-1]]) + STAMP_WRAP // 2) % STAMP_WRAP - STAMP_WRAP // 2
            if -window < d <= 0:
                if d == 0:
                    duplicates += 1
                else:
                    dropped += 1
                continue
            kept.append(i)
        order = np.asarray(kept, dtype=np.int64)
    return _Order(order, key[order], duplicates, int(np.count_nonzero(late)), dropped, period)


def _gaps(
    key: np.ndarray, number: np.ndarray, dts: np.ndarray, period: float
) -> tuple[list[tuple[int, int]], list[dict[str, Any]]]:
    """The gaps of the stream that the recording itself confirms, as (packet before the gap,
    packets missing), and the jumps it does not confirm (discontinuities).

    A step of ``k > 1`` in the packet numbers is a gap of ``k - 1`` lost packets when the time
    stamps say so too (``k`` periods, within half of it), the time it spans is shorter than
    half the time-stamp wrap (longer ones the stamps cannot measure) and the gaps filled so far
    hold no more samples than the packets read (a stream more missing than read is not one
    recording with gaps). ``period`` is in ticks.
    """
    filled: list[tuple[int, int]] = []
    jumps: list[dict[str, Any]] = []
    budget = key.size
    dk = np.diff(key)
    for k in np.flatnonzero(dk != 1).tolist():
        step = int(dk[k])
        lost = step - 1
        span = float(dts[k])
        if step > COUNTER_WRAP // 2:
            reason = "the packet number jumps back or by half its range"
        elif abs(span / period - step) > 0.5 * step:
            reason = "the time stamps disagree with the packet numbers"
        elif span >= STAMP_WRAP // 2:
            reason = "longer than the time stamps can measure"
        elif lost > budget:
            reason = "more packets missing than read"
        else:
            filled.append((k, lost))
            budget -= lost
            continue
        jumps.append(
            {
                "sample": k,
                "packet_step": int((number[k + 1] - number[k]) % COUNTER_WRAP),
                "time_step": span / CLOCK_HZ,
                "reason": reason,
            }
        )
    return filled, jumps


def write_mimu4444_packet(number: int, stamp: int, values: object) -> bytes:
    """One 106-byte packet (for tests and tools): packet ``number`` in [0, 2**16), time stamp
    ``stamp`` (ticks, taken modulo 2**32), ``values`` (8, 6) integer counts
    ``ax ay az gx gy gz`` per IMU in each IMU's own frame, in the int16 range."""
    num = as_int(number, "number", maximum=COUNTER_WRAP - 1)
    tick = as_int(stamp, "stamp", maximum=2**63 - 1)
    arr = as_float_array(values, "values")
    if arr.size != N_IMU * 6:
        raise GfimuError(f"values must be ({N_IMU}, 6) counts, got shape {arr.shape}")
    v = arr.reshape(N_IMU * 6)
    bad = ~(np.isfinite(v) & (v == np.round(v)) & (v >= -32768) & (v <= 32767))
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise GfimuError(f"values must be integers in the int16 range, got {shown(v[k])} at {k}")
    body = bytearray([0xAA, (num >> 8) & 0xFF, num & 0xFF, PAYLOAD_LENGTH])
    body += int(tick % STAMP_WRAP).to_bytes(4, "big")
    body += b"".join(int(x).to_bytes(2, "big", signed=True) for x in v)
    body += (sum(body) & 0xFFFF).to_bytes(2, "big")
    return bytes(body)
