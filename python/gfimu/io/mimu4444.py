"""Reader of the MIMU4444 / OpenShoe packet stream (8 MPU-9150 IMUs, 24 + 24 channels).

The packet format, frames and geometry are those of the recordings published with Carlsson,
Skog & Jaldén, "Self-Calibration of Inertial Sensor Arrays", IEEE Sensors J. 21(6), 2021.
Parsing is vectorised numpy (a 4 MB recording reads in tens of milliseconds), which keeps file
formats out of the numerical core.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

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
        ``meta``.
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
        leading and trailing (truncated) bytes, missing and duplicate packets, time-stamp
        wraps and the saturated samples per channel. Each IMU samples on its own clock:
        ``accel_clock`` and ``gyro_clock`` are ``k`` for the six channels of IMU ``k + 1``;
        ``sample_age`` is None (the recording does not say when each chip sampled).

    Raises
    ------
    GfimuError
        If the file cannot be read, holds no valid packet (another format) or only a
        truncated one; naming the file and the byte offset.
    """
    p = Path(path)
    if gaps not in ("nan", "drop"):
        raise GfimuError(f"gaps must be 'nan' or 'drop', got {gaps!r}")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise GfimuError(f"path: cannot read {p} ({exc.strerror})") from None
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
    # Duplicates (same time stamp as the previous packet) are dropped and counted.
    dts = np.diff(stamp) % (1 << 32)
    keep = np.concatenate([[True], dts != 0])
    duplicates = int(np.count_nonzero(~keep))
    number, stamp, values = number[keep], stamp[keep], values[keep]
    dts = np.diff(stamp) % (1 << 32)
    wraps = int(np.count_nonzero(np.diff(stamp) < 0))
    ticks = np.concatenate([[0], np.cumsum(dts)])
    t = ticks / CLOCK_HZ
    period = float(np.median(np.diff(t))) if t.size > 1 else 1.0 / SAMPLE_RATE
    # Packet-number gaps (mod 2**16), confirmed by the time stamps.
    dnum = np.diff(number) % (1 << 16)
    gap_rows: list[tuple[int, int]] = []
    missing = 0
    unexplained: list[dict[str, Any]] = []
    for k in np.flatnonzero(dnum != 1).tolist():
        lost = int(dnum[k]) - 1
        span = (t[k + 1] - t[k]) / period
        if lost >= 1 and abs(span - (lost + 1)) <= 0.5 * (lost + 1):
            gap_rows.append((int(k), lost))
            missing += lost
        else:
            unexplained.append(
                {"sample": int(k), "packet_step": int(dnum[k]), "time_step": float(t[k + 1] - t[k])}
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
    if gaps == "nan" and gap_rows:
        total = t.size + missing
        shift = np.zeros(t.size, dtype=np.int64)
        for k, lost in gap_rows:
            shift[k + 1] += lost
        idx = np.arange(t.size) + np.cumsum(shift)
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
        "duplicate_packets": duplicates,
        "missing_packets": int(missing),
        "gaps": [{"sample": k, "missing": lost} for k, lost in gap_rows],
        "gaps_filled": gaps == "nan",
        "unexplained_gaps": unexplained,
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


def write_mimu4444_packet(number: int, stamp: int, values: np.ndarray) -> bytes:
    """One 106-byte packet (for tests and tools): ``values`` is (8, 6) int16 counts
    ``ax ay az gx gy gz`` per IMU in each IMU's own frame."""
    v = np.asarray(values, dtype=np.int64).reshape(N_IMU * 6)
    if np.any(v < -32768) or np.any(v > 32767):
        raise GfimuError("values must fit in int16")
    body = bytearray([0xAA, (number >> 8) & 0xFF, number & 0xFF, PAYLOAD_LENGTH])
    body += int(stamp % (1 << 32)).to_bytes(4, "big")
    body += b"".join(int(x).to_bytes(2, "big", signed=True) for x in v)
    body += (sum(body) & 0xFFFF).to_bytes(2, "big")
    return bytes(body)
