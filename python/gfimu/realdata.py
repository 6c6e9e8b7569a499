"""The rate of the MIMU4444 recordings against their gyros: the evaluation behind
``gfimu reproduce mimu4444``.

Protocol (per evaluated recording):

1. The board is calibrated on one recording (:func:`gfimu.calibration.calibrate`, the
   dynamic phase with its gyros).
2. Every other recording is seen with its dynamic-phase gyros hidden: its calibration is its
   own static phase with the first recording's as the prior (biases re-estimated, the rest
   from the prior).
3. Accelerometer-only rates (``ml``, ``tracker``, ``smoother``) on the hidden recording; fused
   rates (``tracker``, ``smoother``) on the recording with its gyros clipped at ``clip`` rad/s.
4. The reference is the mean of the eight gyros less their static-phase bias (raw timing and
   gains, as the recordings' README defines it), and, beside it, the same gyros calibrated
   (gains, directions, and the 1.5 ms by which they lead the accelerometers).
5. Each chip's sample ages are tracked from the accelerometers (the clocks' rate offsets of the
   first recording's gyros) and the image of the rate (``w``, ``-w``, the board's mirror and its
   negative) is chosen over a window (:func:`gfimu.estimate_rate`, both by default); beside it
   the smoother without the ages, with its image carried from the start, with each chip given
   another chip's ages (a control), an oracle that takes on every sample the image nearest the
   reference (for scale only: it reads the reference), and a control whose choices are shifted
   by half the record.
6. The figure of merit is the relative RMS error ``sqrt(sum |e|^2 / sum |w|^2)`` over the
   dynamic-phase samples where no gyro saturated and ``|w| > 10`` rad/s; the fused rates are
   scored separately on the samples where a clipped gyro clipped and on the others, beside the
   calibrated gyros themselves on those others (their base: the reference is the raw gyros,
   which lead the accelerometers and carry no calibration). The snapshot Cramér-Rao bound at the reference rate, with the accelerometers' noise in motion,
   is the same ratio for an efficient snapshot estimator.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from gfimu._core import GfimuError
from gfimu._progress import bar as progress_bar
from gfimu._progress import wanted
from gfimu.calibration import PARAMETER_KINDS, ArrayCalibration, calibrate, dynamic_phase, static_intervals
from gfimu.cramer_rao import crb
from gfimu.folding import FoldedError, folded_error
from gfimu.io import ArrayRecording, read_mimu4444
from gfimu.rate import RateEstimate, estimate_rate

__all__ = [
    "ErrorBudget",
    "Evaluation",
    "RecordingScore",
    "calibration_summary",
    "data_dir",
    "error_budget",
    "evaluate_mimu4444",
    "gyro_reference",
    "image_scores",
    "relative_rms",
    "saturated_window",
    "triad_rates",
]

#: The rate above which samples are scored, rad/s.
MIN_RATE = 10.0


def data_dir() -> Path | None:
    """The recordings shipped with the repository (``data/mimu4444``), if this is a checkout."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent / "data" / "mimu4444"
        if (cand / "exp_1.bin").is_file():
            return cand
    return None


def relative_rms(est: np.ndarray, ref: np.ndarray, sel: np.ndarray) -> float:
    """``sqrt(sum |est - ref|^2 / sum |ref|^2)`` over the samples ``sel`` (NaN if none)."""
    if not np.any(sel):
        return float("nan")
    e = est[sel] - ref[sel]
    return float(np.sqrt(np.sum(e * e) / np.sum(ref[sel] ** 2)))


def gyro_reference(
    rec: ArrayRecording, intervals: Sequence[tuple[int, int]] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The reference rate (n, 3), rad/s: the mean over the board's triads of its gyros less
    their bias at rest (over ``intervals``, by default :func:`gfimu.calibration.static_intervals`);
    and (n,) bool, whether any gyro saturated."""
    sat = rec.gyro_saturated()
    if rec.gyro is None or sat is None:
        raise GfimuError(f"gyro_reference: recording {rec.meta.get('source', '')!r} has no gyros")
    g = np.asarray(rec.gyro, dtype=np.float64)
    iv = static_intervals(rec) if intervals is None else intervals
    if not iv:
        raise GfimuError("gyro_reference: no interval at rest to take the gyro biases from")
    rest = np.concatenate([g[a:b] for a, b in iv])
    w = (g - np.nanmean(rest, axis=0)).reshape(len(g), -1, 3).mean(axis=1)
    return w, np.asarray(sat.any(axis=1))


def triad_rates(rec: ArrayRecording) -> np.ndarray:
    """(n, T, 3) rad/s: the rate each gyro triad reads, ``D_t^-1 g_t`` with ``D_t`` the triad's
    gyro directions (rows) and ``g_t`` its three channels (of a calibrated recording, say)."""
    if rec.gyro is None or rec.gyro_directions is None or rec.gyro.shape[1] % 3:
        raise GfimuError("triad_rates: the recording needs gyros in triads (3 channels each)")
    g = np.asarray(rec.gyro, dtype=np.float64).reshape(rec.n, -1, 3)
    d = np.asarray(rec.gyro_directions, dtype=np.float64).reshape(-1, 3, 3)
    return np.einsum("tij,ntj->nti", np.linalg.inv(d), g)


@dataclass(frozen=True)
class RecordingScore:
    """The errors on one recording (relative RMS, see the module docs)."""

    name: str
    in_sample: bool
    accel_only: dict[str, float]
    fused_clipped: dict[str, float]
    fused_other: dict[str, float]
    gyros_other: float
    aligned: dict[str, float]
    images: dict[str, float]
    crb: float
    n_scored: int
    n_clipped: int
    calibration: ArrayCalibration = field(repr=False)
    estimates: dict[str, RateEstimate] = field(repr=False)
    t: np.ndarray = field(repr=False)
    reference: np.ndarray = field(repr=False)
    aligned_reference: np.ndarray = field(repr=False)
    saturated: np.ndarray = field(repr=False)
    clipped: np.ndarray = field(repr=False)
    scored: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class Evaluation:
    """The board's calibration and the scores of the recordings evaluated with it."""

    calibrated_on: str
    calibration: ArrayCalibration = field(repr=False)
    scores: list[RecordingScore]
    budget: ErrorBudget
    clip: float


def evaluate_mimu4444(
    paths: list[Path],
    *,
    calibration_index: int = 0,
    clip: float = 10.0,
    keep: bool = False,
    progress: bool = True,
) -> Evaluation:
    """Score the methods on each of ``paths`` (MIMU4444 ``.bin`` files), the board calibrated on
    ``paths[calibration_index]``; with a single file, that one (in sample). ``keep`` keeps the
    estimates, the references and the sample masks (for plots); otherwise they are empty.
    ``progress`` shows a bar of the steps (the calibration, each recording, the error budget) on
    a terminal or in a notebook."""
    if not paths:
        raise GfimuError("evaluate_mimu4444: paths is empty; give at least one recording")
    if not 0 <= calibration_index < len(paths):
        raise GfimuError(f"calibration_index must be in [0, {len(paths)}), got {calibration_index}")
    recs = [read_mimu4444(p) for p in paths]
    rests = [static_intervals(rec) for rec in recs]
    base = recs[calibration_index]
    steps = progress_bar(len(recs) + 1 + (len(recs) == 1), "mimu4444", wanted(progress), unit="step")
    _step(steps, f"calibrating {Path(paths[calibration_index]).stem}", 0)
    with warnings.catch_warnings():
        # A recording with too little motion has no chip clocks; the scores below say what is
        # missing, and --plot-timing says it of the clocks.
        warnings.filterwarnings("ignore", message="calibrate: no chip clocks", category=UserWarning)
        cal_a = calibrate(base, intervals=rests[calibration_index], progress=False)
    out = []
    for i, (path, rec) in enumerate(zip(paths, recs, strict=True)):
        if len(recs) > 1 and i == calibration_index:
            continue
        _step(steps, f"scoring {Path(path).stem}")
        in_sample = len(recs) == 1
        ref, sat = gyro_reference(rec, rests[i])
        a, b = dynamic_phase(rec, rests[i])
        scored = np.zeros(rec.n, bool)
        scored[a:b] = True
        scored &= ~sat & (np.linalg.norm(ref, axis=1) > MIN_RATE)
        if not scored.any():
            raise GfimuError(
                f"{Path(path).name}: nothing to score: no sample in motion (the gyros' reference above "
                f"{MIN_RATE:g} rad/s outside the intervals at rest, unsaturated); a recording needs a dynamic phase"
            )
        if in_sample:
            cal, hidden = cal_a, rec
        else:
            hidden = rec.with_gyro_hidden(a, b)
            cal = calibrate(hidden, prior=cal_a, progress=False)
        # The accelerometer-only estimates never read the gyros, so the calibrated recording
        # with its gyros serves both.
        full = cal.apply(rec)
        aligned = triad_rates(full).mean(axis=1)
        clipped = (np.abs(np.asarray(rec.gyro)) >= clip).any(axis=1)
        accel_sd = cal.accel_noise_sd
        # The gyros' sd in motion; without a dynamic phase to measure it, estimate_rate's default.
        gyro_sd = cal_a.gyro_dynamic_sd if np.all(np.isfinite(cal_a.gyro_dynamic_sd)) else None
        est: dict[str, RateEstimate] = {}
        accel_only, fused_c, fused_o, vs_aligned = {}, {}, {}, {}
        for method in ("ml", "tracker", "smoother"):
            e = estimate_rate(full, method, use_gyro=False, accel_sd=accel_sd, progress=False)
            accel_only[method] = relative_rms(e.omega, ref, scored)
            vs_aligned[method] = relative_rms(e.omega, aligned, scored)
            est[method] = e
        images = image_scores(full, est["smoother"], ref, scored, accel_sd)
        for method in ("tracker", "smoother"):
            e = estimate_rate(
                full,
                method,
                use_gyro=True,
                accel_sd=accel_sd,
                gyro_sd=gyro_sd,
                gyro_range=clip,
                progress=False,
            )
            fused_c[method] = relative_rms(e.omega, ref, scored & clipped)
            fused_o[method] = relative_rms(e.omega, ref, scored & ~clipped)
            vs_aligned[f"fused_{method}_other"] = relative_rms(e.omega, aligned, scored & ~clipped)
            est[f"fused_{method}"] = e
        sd = cal.accel_dynamic_sd if np.all(np.isfinite(cal.accel_dynamic_sd)) else cal_a.accel_dynamic_sd
        bound = crb(full.layout, aligned[scored], sd)
        crb_rel = float(np.sqrt(np.sum(bound.omega_std**2) / np.sum(aligned[scored] ** 2)))
        out.append(
            RecordingScore(
                name=Path(path).stem,
                in_sample=in_sample,
                accel_only=accel_only,
                fused_clipped=fused_c,
                fused_other=fused_o,
                gyros_other=relative_rms(aligned, ref, scored & ~clipped),
                aligned=vs_aligned,
                images=images,
                crb=crb_rel,
                n_scored=int(scored.sum()),
                n_clipped=int((scored & clipped).sum()),
                calibration=cal,
                estimates=est if keep else {},
                t=np.asarray(rec.t) if keep else np.empty(0),
                reference=ref if keep else np.empty((0, 3)),
                aligned_reference=aligned if keep else np.empty((0, 3)),
                saturated=sat if keep else np.empty(0, bool),
                clipped=clipped if keep else np.empty(0, bool),
                scored=scored if keep else np.empty(0, bool),
            )
        )
    _step(steps, "error budget")
    budget = error_budget(base, cal_a, intervals=rests[calibration_index])
    _step(steps, "done")
    if steps is not None:
        steps.close()
    return Evaluation(Path(paths[calibration_index]).stem, cal_a, out, budget, clip)


def _step(bar: Any, what: str, advance: int = 1) -> None:
    if bar is not None:
        bar.update(advance)
        bar.set_postfix_str(what)


def image_scores(
    rec: ArrayRecording, chosen: RateEstimate, ref: np.ndarray, scored: np.ndarray, accel_sd: np.ndarray
) -> dict[str, float]:
    """How much the image choice and the sample ages of the accelerometer-only estimate
    ``chosen`` (the default, both used) are worth, scored as :func:`relative_rms` against
    ``ref`` on ``scored``: ``"chosen"`` (the estimate itself), ``"no_ages"`` (the image chosen,
    every channel at the record time), ``"carried"`` (the ages modelled by the filter, the image
    carried from the start), ``"wrong_ages"`` (a control: each chip given another chip's ages),
    ``"oracle"`` (on each sample the image nearest the reference: the scale of what a perfect
    choice would give; it reads the reference), ``"shifted"`` (a control: the choices shifted
    by half the record), and ``"undecided"``, the share of the scored samples whose image has a
    posterior below 0.9. Without ages in ``rec`` the ages' columns are NaN."""
    n = chosen.n
    kw: dict[str, Any] = dict(use_gyro=False, accel_sd=accel_sd, progress=False)
    ages = rec.sample_age
    nan = float("nan")

    def score(r: ArrayRecording, **extra: Any) -> float:
        return relative_rms(estimate_rate(r, chosen.method, **kw, **extra).omega, ref, scored)

    rates = chosen.image_rates
    nearest = np.argmin(np.linalg.norm(rates - ref[:, None, :], axis=2), axis=1)
    shifted = np.roll(chosen.image, n // 2)
    k = np.arange(n)
    return {
        "chosen": relative_rms(chosen.omega, ref, scored),
        "no_ages": score(rec, use_timing=False) if ages is not None else nan,
        "carried": score(rec, choose_image=False),
        "wrong_ages": score(replace(rec, sample_age=np.roll(ages, 3, axis=1))) if ages is not None else nan,
        "oracle": relative_rms(rates[k, nearest], ref, scored),
        "shifted": relative_rms(rates[k, shifted], ref, scored),
        "undecided": float(np.mean(chosen.image_probability[scored] < 0.9)) if scored.any() else nan,
    }


def calibration_summary(cal: ArrayCalibration) -> list[str]:
    """A few lines on a calibration: its fit, the spread of its parameters and what the
    recording could not determine (the whole table is :func:`gfimu.calibration.report`)."""
    s = cal.summary
    moving = int(s.get("dynamic_samples", 0)) > 0 and bool(np.all(np.isfinite(cal.accel_dynamic_sd)))
    lines = [
        f"{s.get('intervals', 0)} intervals at rest, {s.get('dynamic_samples', 0)} dynamic samples, "
        f"{s.get('iterations', 0)} iterations ({'converged' if s.get('converged') else 'NOT converged'}); "
        f"residuals {1e3 * float(s.get('static_rms', np.nan)):.2f} mm/s^2 at rest"
        + (f", {float(s.get('dynamic_rms', np.nan)):.2f} m/s^2 in motion" if moving else ""),
        f"accelerometers: |bias| <= {np.nanmax(np.abs(cal.accel_bias)):.3f} m/s^2, "
        f"|gain - 1| <= {np.nanmax(np.abs(cal.accel_gain - 1)):.4f}, "
        f"noise sd {np.nanmedian(cal.accel_noise_sd):.4f} m/s^2 at rest (median)"
        + (f", {np.median(cal.accel_dynamic_sd):.2f} in motion" if moving else ""),
    ]
    if cal.n_gyro:
        lines.append(
            f"gyros: |bias| <= {np.nanmax(np.abs(cal.gyro_bias)):.4f} rad/s, "
            f"|gain - 1| <= {np.nanmax(np.abs(cal.gyro_gain - 1)):.4f}, "
            f"time offset {1e3 * np.nanmedian(cal.gyro_time_offset):.2f} ms (median; < 0: the gyros lead)"
        )
    kept = sorted({k for k, vals in cal.status.items() for v in vals if v != "estimated"})
    if kept:
        lines.append(
            "not identifiable here (from the prior or nominal): "
            + ", ".join(PARAMETER_KINDS.get(k, k) for k in kept)
        )
    return lines


def saturated_window(scored: np.ndarray, saturated: np.ndarray, fs: float, *, span: float = 4.0) -> slice:
    """A window of ``span`` seconds around the longest stretch of ``saturated`` samples inside
    the dynamic phase (``scored`` marks it), or the first ``span`` s of ``scored`` if none."""
    n = len(saturated)
    width = max(2, round(span * fs))
    sat = np.asarray(saturated, bool)
    if not sat.any():
        first = int(np.argmax(scored)) if np.any(scored) else 0
        return slice(first, min(n, first + width))
    edges = np.flatnonzero(np.diff(np.concatenate([[0], sat.astype(np.int8), [0]])))
    starts, stops = edges[::2], edges[1::2]
    k = int(np.argmax(stops - starts))
    mid = (starts[k] + stops[k]) // 2
    a = int(np.clip(mid - width // 2, 0, max(0, n - width)))
    return slice(a, min(n, a + width))


@dataclass(frozen=True)
class ErrorBudget:
    """What limits the rate on a recording (see :func:`error_budget`).

    Attributes
    ----------
    pairs : int
        Pairs of co-located accelerometer channels (same direction, within 3 mm).
    pair_sd : dict of str to float
        Per-channel sd (m/s^2) of the pairs' disagreement, ``(e_i - e_j) / sqrt(2)`` with ``e`` the
        rigid-body residual, at rest and in motion by ``|w|`` band ("rest", "<10", "10-30", ">=30"
        rad/s).
    gyro_spread : dict of str to float
        RMS (rad/s) of each calibrated gyro triad less the mean of the triads, "rest" and "motion".
    gyro_gain_percent : tuple of float
        The smallest and largest gyro gain less 1, %: the scale errors of an uncalibrated reference.
    gyro_lead_ms : float
        How much the gyros lead the accelerometers (median over the channels), ms.
    raw_vs_calibrated : float
        Relative RMS difference of the raw reference against the calibrated, time-aligned one
        over the scored samples.
    above_20_hz : float
        The share (relative RMS) of the reference's dynamic-phase signal above 20 Hz.
    folded : FoldedError or None
        The part of the ML estimate's error that content above the Nyquist frequency explains,
        on the layout simulated with the dynamic phase's reference and specific force extended
        past the Nyquist frequency by their fitted roll-off, with the chips' ages
        (:func:`gfimu.folding.folded_error`); None without ages or clocks.
    """

    pairs: int
    pair_sd: dict[str, float]
    gyro_spread: dict[str, float]
    gyro_gain_percent: tuple[float, float]
    gyro_lead_ms: float
    raw_vs_calibrated: float
    above_20_hz: float
    folded: FoldedError | None = None


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def error_budget(
    rec: ArrayRecording, cal: ArrayCalibration, *, intervals: Sequence[tuple[int, int]] | None = None
) -> ErrorBudget:
    """The error budget of a recording with gyros and its calibration (``intervals``: the
    intervals at rest, by default detected).

    The rigid-body residual of accelerometer ``k`` is ``e_k = y_k - d_k . (f + wdot x r_k +
    w x (w x r_k))`` (Eq. (1)) with ``w`` the calibrated gyros, ``wdot`` its time derivative and
    ``f`` the least-squares specific force of the sample; on a pair of co-located channels
    of one direction ``e_i - e_j`` cancels what the reference gets wrong (``f``, and ``wdot``, ``w``
    scaled by the few mm between them), leaving the sensors' own errors.
    """
    iv = static_intervals(rec) if intervals is None else list(intervals)
    ref, sat = gyro_reference(rec, iv)
    full = cal.apply(rec)
    lay = full.layout
    pos, dirs = np.asarray(lay.positions), np.asarray(lay.directions)
    y = np.asarray(full.accel, dtype=np.float64)
    g = triad_rates(full)
    w = g.mean(axis=1)
    t = np.asarray(rec.t, dtype=np.float64)
    wdot = np.gradient(w, t, axis=0)
    arm = np.cross(wdot[:, None, :], pos[None]) + np.cross(w[:, None, :], np.cross(w[:, None, :], pos[None]))
    c = np.einsum("nkj,kj->nk", arm, dirs)
    f = np.linalg.lstsq(dirs, np.nan_to_num(y - c).T, rcond=None)[0].T
    e = y - c - f @ dirs.T
    pairs = [
        (i, j)
        for i in range(lay.n)
        for j in range(i + 1, lay.n)
        if dirs[i] @ dirs[j] > 0.99 and np.linalg.norm(pos[i] - pos[j]) < 3e-3
    ]
    diff = np.stack([e[:, i] - e[:, j] for i, j in pairs], axis=1) / np.sqrt(2.0) if pairs else None
    rest = np.zeros(rec.n, bool)
    for a, b in iv:
        rest[a:b] = True
    a, b = dynamic_phase(rec, iv)
    moving = np.zeros(rec.n, bool)
    moving[a:b] = True
    moving &= ~sat
    speed = np.linalg.norm(ref, axis=1)
    bands = {
        "rest": rest,
        "<10": moving & (speed < 10),
        "10-30": moving & (speed >= 10) & (speed < 30),
        ">=30": moving & (speed >= 30),
    }
    pair_sd = {k: _rms(diff[m]) if diff is not None else float("nan") for k, m in bands.items()}
    spread = g - w[:, None, :]
    gyro_spread = {"rest": _rms(spread[rest]), "motion": _rms(spread[moving])}
    scored = moving & (speed > MIN_RATE)
    # A dropped packet is a row of NaN: interpolated over, for the spectrum only.
    seg = np.array(ref[a:b])
    ok = np.isfinite(seg).all(axis=1)
    if ok.any() and not ok.all():
        for k in range(3):
            seg[~ok, k] = np.interp(t[a:b][~ok], t[a:b][ok], seg[ok, k])
    spec = np.fft.rfft(seg, axis=0)
    freq = np.fft.rfftfreq(b - a, d=float(np.median(np.diff(t))))
    power = np.sum(np.abs(spec) ** 2, axis=1)
    gain = np.asarray(cal.gyro_gain) - 1.0
    folded = None
    if full.sample_age is not None and full.accel_clock is not None:
        fseg = np.array(f[a:b])
        for k in range(3):
            okf = np.isfinite(fseg[:, k])
            fseg[~okf, k] = np.interp(t[a:b][~okf], t[a:b][okf], fseg[okf, k])
        sd = cal.accel_dynamic_sd if np.all(np.isfinite(cal.accel_dynamic_sd)) else cal.accel_noise_sd
        folded = folded_error(
            lay,
            seg,
            fseg,
            float(1.0 / np.median(np.diff(t))),
            sd,
            ages=np.asarray(full.sample_age)[a:b],
            clock=np.asarray(full.accel_clock),
            min_rate=MIN_RATE,
        )
    return ErrorBudget(
        pairs=len(pairs),
        pair_sd=pair_sd,
        gyro_spread=gyro_spread,
        gyro_gain_percent=(float(100 * gain.min()), float(100 * gain.max())),
        gyro_lead_ms=float(-1e3 * np.median(cal.gyro_time_offset)),
        raw_vs_calibrated=relative_rms(ref, w, scored),
        above_20_hz=float(np.sqrt(power[freq > 20.0].sum() / power.sum())),
        folded=folded,
    )
