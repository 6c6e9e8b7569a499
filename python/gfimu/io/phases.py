"""The phases of a recording: the intervals at rest (the static orientations of a
multi-position calibration) and the dynamic phase between them.

The readers and the calibration both use them; :mod:`gfimu.calibration` re-exports
:func:`static_intervals` and :func:`dynamic_phase`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gfimu import _core
from gfimu._arrays import as_bool, as_real, shown
from gfimu._core import GfimuError
from gfimu.io.recording import ArrayRecording


def as_recording(rec: object) -> ArrayRecording:
    if not isinstance(rec, ArrayRecording):
        raise GfimuError(f"rec must be a gfimu.io.ArrayRecording, got {type(rec).__name__}")
    return rec


def static_intervals(
    rec: ArrayRecording,
    *,
    window: float = 0.5,
    threshold: float = 3.0,
    min_duration: float = 2.0,
    margin: float = 0.25,
    floor_quantile: float = 0.1,
    use_gyro: bool = True,
) -> list[tuple[int, int]]:
    """The intervals at rest of a recording, detected automatically.

    A sample is at rest when over a centred window every channel's standard deviation is below
    ``threshold`` times its noise floor (the ``floor_quantile`` quantile of its windowed
    standard deviations over the recording) and every gyro's windowed mean is within
    ``threshold`` noise floors of its level at rest (so a slow steady turn is not rest). Runs
    of at least ``min_duration`` are kept, shortened by ``margin`` at both ends.

    Parameters
    ----------
    rec : ArrayRecording
    window : float
        Window of the statistics, s (default 0.5).
    threshold : float
        Multiple of the noise floor (> 1, default 3).
    min_duration : float
        Shortest interval kept, s (default 2).
    margin : float
        Cut at both ends of each interval, s (default 0.25).
    floor_quantile : float
        Quantile taken as the noise floor, in (0, 1) (default 0.1: at least 10 % of the
        recording must be at rest).
    use_gyro : bool
        Use the gyros too (default True; ignored without gyros).

    Returns
    -------
    list of (int, int)
        Half-open sample ranges ``(start, stop)`` in increasing order.
    """
    rec = as_recording(rec)
    fs = float(rec.fs)
    duration = rec.n / fs
    samples = {}
    for name, v in (("window", window), ("min_duration", min_duration), ("margin", margin)):
        s = as_real(v, name, what="a number of seconds")
        if not (math.isfinite(s) and s >= 0):
            raise GfimuError(f"{name} must be a non-negative number of seconds, got {shown(v)}")
        if s > duration:
            raise GfimuError(f"{name} = {shown(s)} s is longer than the recording ({shown(duration)} s)")
        samples[name] = round(s * fs)
    iv = _core.static_intervals(
        np.ascontiguousarray(rec.accel),
        rec.accel_range,
        np.ascontiguousarray(rec.gyro) if (as_bool(use_gyro, "use_gyro") and rec.gyro is not None) else None,
        rec.gyro_range,
        window=max(3, samples["window"] | 1),
        threshold=as_real(threshold, "threshold"),
        floor_quantile=as_real(floor_quantile, "floor_quantile"),
        min_length=samples["min_duration"],
        margin=samples["margin"],
    )
    return [(int(a), int(b)) for a, b in iv]


def dynamic_phase(rec: ArrayRecording, intervals: Sequence[tuple[int, int]] | None = None) -> tuple[int, int]:
    """The longest stretch of samples between intervals at rest (or before the first / after
    the last), as ``(start, stop)``: the dynamic phase of a calibration recording."""
    rec = as_recording(rec)
    iv = static_intervals(rec) if intervals is None else checked_intervals(intervals, rec.n)
    edges = [0] + [x for a, b in iv for x in (a, b)] + [rec.n]
    gaps = [(edges[2 * k], edges[2 * k + 1]) for k in range(len(edges) // 2)]
    start, stop = max(gaps, key=lambda g: g[1] - g[0])
    if stop <= start:
        raise GfimuError("the recording has no samples outside its intervals at rest")
    return int(start), int(stop)


def checked_intervals(intervals: object, n: int) -> list[tuple[int, int]]:
    """``intervals`` as sorted ``(start, stop)`` sample ranges of a recording of ``n`` samples."""
    what = "intervals must be a sequence of (start, stop) sample indices"
    try:
        count = len(intervals)  # type: ignore[arg-type]
    except TypeError:
        raise GfimuError(what) from None
    if count > n:
        raise GfimuError(f"intervals: {shown(count)} intervals at rest in a recording of {n} samples")
    iv = []
    pairs: Sequence[object] = intervals  # type: ignore[assignment]
    for k, pair in enumerate(pairs):
        try:
            a, b = pair  # type: ignore[misc]
            a_, b_ = as_real(a, "start"), as_real(b, "stop")  # type: ignore[has-type]
        except (TypeError, ValueError, GfimuError):
            raise GfimuError(f"{what}; intervals[{k}] is {shown(pair)}") from None
        if not (0 <= a_ < b_ <= n and a_ == int(a_) and b_ == int(b_)):
            raise GfimuError(
                f"intervals: ({shown(a_)}, {shown(b_)}) is not a non-empty range of the {n} samples"
            )
        iv.append((int(a_), int(b_)))
    return sorted(iv)
