"""The maximum-likelihood fit: :func:`calibrate` (the model is in :mod:`gfimu.calibration`)."""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from gfimu import _core
from gfimu._arrays import as_choice, as_int, as_positive
from gfimu._core import GfimuError
from gfimu._progress import Status, wanted
from gfimu.calibration.constants import ESTIMATED, FROM_PRIOR, GRAVITY, MIN_RICH_SAMPLES, NOMINAL
from gfimu.calibration.result import ArrayCalibration
from gfimu.io.phases import as_recording, checked_intervals, dynamic_phase, static_intervals
from gfimu.io.recording import ArrayRecording
from gfimu.timing import fit_gyro_clocks, track_clocks


def _groups(positions: np.ndarray) -> np.ndarray:
    """Group index of each channel: channels at identical positions share one, in order of
    first appearance."""
    seen: dict[tuple[float, ...], int] = {}
    out = np.empty(positions.shape[0], dtype=np.int64)
    for j, p in enumerate(positions):
        key = tuple(float(x) for x in p)
        out[j] = seen.setdefault(key, len(seen))
    return out


def _position_classes(directions: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Class of each position group for the origin condition.

    When every position group holds one channel and the channels fall into mutually
    orthogonal direction classes (e.g. the x, y and z channels of a triad array, each with its
    own position), a common shift of one class's positions only changes the specific force
    along that class's direction: the data barely determine it, so each class gets its own
    origin condition. Otherwise one condition on all groups.
    """
    n_groups = int(groups.max()) + 1
    sizes = np.bincount(groups, minlength=n_groups)
    if np.any(sizes > 1):
        return np.zeros(n_groups, dtype=np.int64)
    keys: dict[tuple[float, ...], int] = {}
    cls = np.empty(n_groups, dtype=np.int64)
    for j, d in enumerate(directions):
        cls[groups[j]] = keys.setdefault(tuple(np.round(d, 6)), len(keys))
    uniq = np.array([list(k) for k in keys])
    counts = np.bincount(cls, minlength=len(keys))
    orthogonal = len(keys) <= 3 and np.allclose(uniq @ uniq.T, np.eye(len(keys)), atol=1e-6)
    if len(keys) < 2 or not orthogonal or np.any(counts < 2):
        return np.zeros(n_groups, dtype=np.int64)
    return cls


def calibrate(
    rec: ArrayRecording,
    prior: ArrayCalibration | None = None,
    *,
    intervals: Sequence[tuple[int, int]] | None = None,
    gravity: float = GRAVITY,
    dynamic: str = "auto",
    positions: str = "channel",
    gyro_time_offset: str = "common",
    scale_gauge: str = "gyro",
    max_iterations: int = 100,
    tolerance: float = 1e-10,
    variance_rounds: int = 6,
    progress: bool = True,
    clocks: bool = True,
) -> ArrayCalibration:
    """Calibrate an array from a recording (multi-position static + dynamic self-calibration).

    Parameters
    ----------
    rec : ArrayRecording
        A recording with intervals at rest in several orientations (for gains, directions and
        biases) and, for positions and gyro gains, directions and time offset, a dynamic phase
        with gyros.
    prior : ArrayCalibration, optional
        A calibration of the same board from another recording. It gives the starting point,
        the frame (the gauges are fixed against its directions and positions), and every value
        this recording cannot determine (e.g. positions and gyro gains when the dynamic phase
        is absent or its gyros are hidden), with its standard deviation. Biases are always
        re-estimated (turn-on biases change).
    intervals : sequence of (start, stop), optional
        The intervals at rest; default :func:`static_intervals`.
    gravity : float
        Magnitude of gravity, m/s^2 (default 9.81; use the local value, gains scale with it).
    dynamic : {"auto", "on", "off"}
        Use the samples outside the intervals at rest whose gyros (valid or saturated) see
        every axis: "auto" when there are at least 100 of them and :data:`MIN_RICH_SAMPLES`
        turn fast (see there), "on" whenever there are 100 (an error otherwise), "off" (static
        calibration only).
    positions : {"channel", "group", "fixed"}
        One position per channel (default: the three axes of a MEMS accelerometer sense at
        points a fraction of a millimetre apart, which shows at high rates), one per group of
        channels at the same nominal position (e.g. per IMU), or none estimated (nominal or
        prior). With one position per channel of a triad array the mean position of each
        axis's channels is fixed like the origin (a common shift of them is, to the order of
        the misalignments, a specific force along that axis).
    gyro_time_offset : {"common", "group", "none"}
        One delay of the gyro stream behind the accelerometers (default), one per gyro group
        (gyros at the same nominal position, e.g. per IMU), or none.
    scale_gauge : {"gyro", "positions"}
        What fixes the scale of positions against gyro gains (see the module docs).
    max_iterations, tolerance, variance_rounds
        Levenberg-Marquardt iterations per fit, relative decrease of the cost at convergence,
        and the largest number of fits with re-estimated noise variances.
    progress : bool
        A one-line status with the time elapsed while the fit runs (about 7 s for 600 s of the
        MIMU4444 board), on a terminal or in a notebook; ``False`` never shows it.
    clocks : bool
        For a recording that says which clock samples each channel (``accel_clock``,
        ``gyro_clock``): fit each chip clock's rate and phase (:mod:`gfimu.timing`) from the
        calibrated gyros in its dynamic phase, or, where they are hidden or saturated and the
        prior has the board's rate offsets, track the phases from the accelerometers. Kept as
        ``clock_rate``, ``clock_rate_std`` and ``clocks``; a recording with too little motion
        gets a warning and, with a prior, the prior's rates.

    Returns
    -------
    ArrayCalibration

    Raises
    ------
    GfimuError
        For a prior of another layout, bad options, or a recording without intervals at rest
        and without a usable dynamic phase.
    """
    rec = as_recording(rec)
    if prior is not None:
        if not isinstance(prior, ArrayCalibration):
            raise GfimuError(f"prior must be an ArrayCalibration, got {type(prior).__name__}")
        prior.check_recording(rec)
        if rec.gyro is not None and prior.n_gyro == 0:
            raise GfimuError("prior: calibration for another layout: it has no gyro channels")
    for name, v, ok in (
        ("dynamic", dynamic, ("auto", "on", "off")),
        ("positions", positions, ("group", "channel", "fixed")),
        ("gyro_time_offset", gyro_time_offset, ("common", "group", "none")),
        ("scale_gauge", scale_gauge, ("gyro", "positions")),
    ):
        as_choice(v, name, ok)
    g = as_positive(gravity, "gravity")
    iv = static_intervals(rec) if intervals is None else checked_intervals(intervals, rec.n)
    lay = rec.layout
    n = rec.n_accel
    m = rec.n_gyro
    groups = np.arange(n) if positions == "channel" else _groups(lay.positions)
    n_groups = int(groups.max()) + 1
    if m:
        gyro_dirs = np.asarray(rec.gyro_directions)
        if gyro_time_offset == "group":
            dgroups = _groups(np.asarray(rec.gyro_positions))
        else:
            dgroups = np.zeros(m, dtype=np.int64)
    else:
        gyro_dirs = np.zeros((0, 3))
        dgroups = np.zeros(0, dtype=np.int64)
    n_delay = int(dgroups.max()) + 1 if m else 0
    if prior is None:
        k0 = lay.directions.copy()
        b0 = np.zeros(n)
        r_ch = lay.positions
        kg0 = gyro_dirs.copy()
        bg0 = np.zeros(m)
        tau_ch = np.zeros(m)
        ref_d, ref_r, ref_kg = lay.directions, lay.positions, gyro_dirs
    else:
        k0 = prior.accel_directions * prior.accel_gain[:, None]
        b0 = prior.accel_bias.copy()
        r_ch = prior.accel_positions
        kg0 = prior.gyro_directions * prior.gyro_gain[:, None] if m else np.zeros((0, 3))
        bg0 = prior.gyro_bias.copy() if m else np.zeros(0)
        tau_ch = prior.gyro_time_offset.copy() if m else np.zeros(0)
        ref_d, ref_r, ref_kg = prior.accel_directions, prior.accel_positions, kg0
    r0 = np.array([r_ch[groups == q].mean(axis=0) for q in range(n_groups)])
    ref_rg = np.array([np.asarray(ref_r)[groups == q].mean(axis=0) for q in range(n_groups)])
    tau0 = np.array([tau_ch[dgroups == q].mean() for q in range(n_delay)]) if m else np.zeros(0)
    classes = _position_classes(lay.directions, groups)
    status = Status(f"calibrate: fitting {rec.n} samples of {lay.n} + {m} channels", wanted(progress))
    res = status.run(
        _core.self_calibrate,
        np.ascontiguousarray(rec.accel),
        rec.accel_range,
        np.ascontiguousarray(rec.gyro) if m else None,
        rec.gyro_range,
        np.asarray(iv, dtype=np.int64).reshape(-1, 2),
        groups.astype(np.int64),
        dgroups.astype(np.int64),
        np.ascontiguousarray(k0, dtype=np.float64),
        np.ascontiguousarray(b0, dtype=np.float64),
        np.ascontiguousarray(r0, dtype=np.float64),
        np.ascontiguousarray(kg0, dtype=np.float64).reshape(m, 3),
        np.ascontiguousarray(bg0, dtype=np.float64),
        np.ascontiguousarray(tau0, dtype=np.float64),
        np.ascontiguousarray(ref_d, dtype=np.float64),
        np.ascontiguousarray(ref_rg, dtype=np.float64),
        np.ascontiguousarray(ref_kg, dtype=np.float64).reshape(m, 3),
        classes,
        estimate_accel_vector=True,
        estimate_position=positions != "fixed",
        estimate_gyro_vector=True,
        estimate_gyro_delay=gyro_time_offset != "none",
        dynamic=dynamic != "off" and m > 0,
        min_rich_samples=0 if dynamic == "on" else MIN_RICH_SAMPLES,
        scale_gauge=scale_gauge,
        gravity=g,
        max_iterations=as_int(max_iterations, "max_iterations", minimum=1, maximum=2**32 - 1),
        tolerance=as_positive(tolerance, "tolerance"),
        variance_rounds=as_int(variance_rounds, "variance_rounds", maximum=2**32 - 1),
    )
    if dynamic == "on" and res.dynamic_samples.size == 0:
        raise GfimuError(
            "dynamic='on' but the recording has no usable dynamic phase (at least 100 samples outside "
            "the intervals at rest whose gyros see every axis)"
        )
    cal = _build(rec, prior, res, groups, dgroups, g, iv, int(classes.max()) + 1)
    return _with_clocks(rec, cal, prior) if clocks else cal


def _with_clocks(
    rec: ArrayRecording, cal: ArrayCalibration, prior: ArrayCalibration | None
) -> ArrayCalibration:
    """The calibration with the chip clocks of the recording (see :func:`calibrate`)."""
    if rec.accel_clock is None:
        return cal
    has_prior = prior is not None and prior.clock_rate.size > 0
    rc = cal.apply(rec, timing=False)
    try:
        span: tuple[int, int] | None = dynamic_phase(rec)
    except GfimuError:
        span = None
    problems = []
    if rec.gyro is not None and rec.gyro_clock is not None:
        try:
            fit = fit_gyro_clocks(rc, span=span)
            return dataclasses.replace(
                cal, clock_period=fit.period, clock_rate=fit.rate, clock_rate_std=fit.rate_std, clocks=fit
            )
        except GfimuError as exc:
            problems.append(f"from the gyros: {exc}")
    if has_prior:
        assert prior is not None
        try:
            fit = track_clocks(
                rc,
                prior.clock_rate - prior.clock_rate.mean(),
                float(prior.clock_rate.mean()),
                span=span,
                period=prior.clock_period,
            )
            return dataclasses.replace(
                cal,
                clock_period=fit.period,
                clock_rate=fit.rate,
                clock_rate_std=prior.clock_rate_std,
                clocks=fit,
            )
        except GfimuError as exc:
            problems.append(f"from the accelerometers: {exc}")
        warnings.warn(f"calibrate: the chip clocks are the prior's ({'; '.join(problems)})", stacklevel=3)
        return dataclasses.replace(
            cal,
            clock_period=prior.clock_period,
            clock_rate=prior.clock_rate,
            clock_rate_std=prior.clock_rate_std,
        )
    if problems:
        warnings.warn(f"calibrate: no chip clocks ({'; '.join(problems)})", stacklevel=3)
    return cal


def _status(codes: np.ndarray, prior: ArrayCalibration | None) -> tuple[str, ...]:
    other = FROM_PRIOR if prior is not None else NOMINAL
    return tuple(ESTIMATED if c == 0 else other for c in codes)


def _build(
    rec: ArrayRecording,
    prior: ArrayCalibration | None,
    res: _core.SelfCalibration,
    groups: np.ndarray,
    dgroups: np.ndarray,
    gravity: float,
    iv: list[tuple[int, int]],
    classes: int,
) -> ArrayCalibration:
    m = rec.n_gyro
    st_vec = _status(res.accel_vector_status, prior)
    st_b = _status(res.accel_bias_status, prior)
    st_r = _status(res.position_status[groups], prior)
    gst_vec = _status(res.gyro_vector_status, prior)
    gst_b = _status(res.gyro_bias_status, prior)
    gst_tau = _status(res.gyro_delay_status[dgroups], prior) if m else ()

    def keep(est: np.ndarray, status: tuple[str, ...], prior_std: np.ndarray | None) -> np.ndarray:
        out = np.array(est, dtype=np.float64)
        for j, s in enumerate(status):
            if s == FROM_PRIOR and prior_std is not None:
                out[j] = prior_std[j]
        return out

    p = prior
    accel_gain_std = keep(res.accel_gain_std, st_vec, None if p is None else p.accel_gain_std)
    accel_dir_std = keep(res.accel_direction_std, st_vec, None if p is None else p.accel_directions_std)
    accel_bias_std = keep(res.accel_bias_std, st_b, None if p is None else p.accel_bias_std)
    pos = res.position[groups]
    pos_std = keep(res.position_std[groups], st_r, None if p is None else p.accel_positions_std)
    noise = np.array(res.accel_static_sd)
    if p is not None:
        noise = np.where(np.isfinite(noise), noise, p.accel_noise_sd)
    gyro_kw: dict[str, Any] = {}
    if m:
        gnoise = np.array(res.gyro_static_sd)
        if p is not None:
            gnoise = np.where(np.isfinite(gnoise), gnoise, p.gyro_noise_sd)
        gyro_kw = dict(
            gyro_names=rec.gyro_names,
            gyro_bias=res.gyro_bias,
            gyro_bias_std=keep(res.gyro_bias_std, gst_b, None if p is None else p.gyro_bias_std),
            gyro_gain=res.gyro_gain,
            gyro_gain_std=keep(res.gyro_gain_std, gst_vec, None if p is None else p.gyro_gain_std),
            gyro_directions=res.gyro_direction,
            gyro_directions_std=keep(
                res.gyro_direction_std, gst_vec, None if p is None else p.gyro_directions_std
            ),
            gyro_time_offset=res.gyro_delay[dgroups],
            gyro_time_offset_std=keep(
                res.gyro_delay_std[dgroups], gst_tau, None if p is None else p.gyro_time_offset_std
            ),
            gyro_noise_sd=gnoise,
            gyro_dynamic_sd=res.gyro_dynamic_sd,
        )
    status = {
        "bias": st_b,
        "vector": st_vec,
        "position": st_r,
        "gyro_bias": gst_b,
        "gyro_vector": gst_vec,
        "gyro_time_offset": gst_tau,
    }
    if not m:
        status = {k: v for k, v in status.items() if not k.startswith("gyro")}
    gauges = []
    if res.gauge_rotation:
        gauges.append("rotation")
    if res.gauge_translation:
        gauges.append("origin" if classes == 1 else f"origin (per axis, {classes} classes of channels)")
    if res.gauge_scale:
        gauges.append(f"scale ({res.gauge_scale})")
    summary = {
        "source": str(rec.meta.get("source", "")),
        "prior": "" if p is None else str(p.summary.get("source", "")) or "given",
        "samples": rec.n,
        "intervals": len(iv),
        "static_samples": int(sum(b - a for a, b in iv)),
        "dynamic_samples": int(res.dynamic_samples.size),
        "static_rms": float(res.static_rms),
        "static_gyro_rms": float(res.static_gyro_rms),
        "static_variance_factor": float(res.static_variance_factor),
        "dynamic_rms": float(res.dynamic_rms),
        "dynamic_gyro_rms": float(res.dynamic_gyro_rms),
        "iterations": int(res.iterations),
        "converged": bool(res.converged),
        "null_directions": int(res.null_directions),
        "gauges": ", ".join(gauges) if gauges else "none",
        "reference": "prior" if p is not None else "nominal layout",
    }
    names = _parameter_names(rec, res)
    return ArrayCalibration(
        names=rec.layout.names,
        accel_bias=res.accel_bias,
        accel_bias_std=accel_bias_std,
        accel_gain=res.accel_gain,
        accel_gain_std=accel_gain_std,
        accel_directions=res.accel_direction,
        accel_directions_std=accel_dir_std,
        accel_positions=pos,
        accel_positions_std=pos_std,
        accel_noise_sd=noise,
        accel_dynamic_sd=res.accel_dynamic_sd,
        accel_static_rms=res.accel_static_rms,
        gravity=gravity,
        status=status,
        summary=summary,
        covariance=res.covariance,
        parameter_names=names,
        **gyro_kw,
    )


def _parameter_names(rec: ArrayRecording, res: _core.SelfCalibration) -> tuple[str, ...]:
    size = int(res.covariance.shape[0])
    names = [""] * size
    for j, i in enumerate(res.index_accel_vector):
        if i >= 0:
            for a, ax in enumerate("xyz"):
                names[i + a] = f"{rec.layout.names[j]}.k{ax}"
    for j, i in enumerate(res.index_accel_bias):
        if i >= 0:
            names[i] = f"{rec.layout.names[j]}.bias"
    for q, i in enumerate(res.index_position):
        if i >= 0:
            for a, ax in enumerate("xyz"):
                names[i + a] = f"position[{q}].{ax}"
    gn = rec.gyro_names or ()
    for j, i in enumerate(res.index_gyro_vector):
        if i >= 0:
            for a, ax in enumerate("xyz"):
                names[i + a] = f"{gn[j]}.k{ax}"
    for j, i in enumerate(res.index_gyro_bias):
        if i >= 0:
            names[i] = f"{gn[j]}.bias"
    for q, i in enumerate(res.index_gyro_delay):
        if i >= 0:
            names[i] = f"gyro_time_offset[{q}]"
    return tuple(names)
