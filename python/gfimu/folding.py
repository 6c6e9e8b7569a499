"""Content above the Nyquist frequency: how much of a rate estimate's error it explains.

A board that decimates (sends every ``m``-th of its chips' samples, as the MIMU4444 does at
62.5 Hz from 1 kHz) keeps the motion's content above the Nyquist frequency ``fs / 2``: it folds
into the band. A snapshot estimator reads each record at its own instant and is not hurt by the
folding as such; what the folded content does is make the motion rough between records and
within the chips' sample ages (0-1 ms), where the first-order timing model (the rate of change of
the specific force, the centripetal term's) leaves the higher-order terms out.

What the recorded data cannot show (its content above ``fs / 2`` is folded into it) is modelled:
the reference's spectrum over a band below the Nyquist frequency is fitted by a power law
``S(f) = A f^-p`` and extended from ``fs / 2`` to ``f_max`` (the sensors' filter edge) with
random phases (:func:`extend_past_nyquist`). :func:`folded_error` simulates the layout with that
motion at a high rate, reads each channel at its own sample time, and runs the same estimator on
the records with and without the extension: the difference of the squared errors is the part
the folded content explains.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from gfimu._core import GfimuError
from gfimu.layout import Layout
from gfimu.ml import MlEstimator

__all__ = ["FoldedError", "Rolloff", "extend_past_nyquist", "fit_rolloff", "folded_error"]


@dataclass(frozen=True)
class Rolloff:
    """A power-law spectrum ``S(f) = amplitude * f^-exponent`` (one-sided PSD summed over the
    columns, units^2/Hz), fitted over ``band`` (Hz)."""

    amplitude: float
    exponent: float
    band: tuple[float, float]

    def psd(self, f: np.ndarray) -> np.ndarray:
        return self.amplitude * np.asarray(f, dtype=float) ** -self.exponent


def _psd(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided periodogram (units^2/Hz) of the columns of ``x`` summed, and its frequencies."""
    n = x.shape[0]
    spec = np.fft.rfft(x - x.mean(axis=0), axis=0)
    p = np.sum(np.abs(spec) ** 2, axis=1) / (fs * n)
    p[1 : (n + 1) // 2] *= 2.0
    return np.fft.rfftfreq(n, 1.0 / fs), p


def fit_rolloff(x: object, fs: float, band: tuple[float, float] = (8.0, 25.0)) -> Rolloff:
    """The power law ``A f^-p`` that fits the periodogram of ``x`` ((n,) or (n, k), sampled at
    ``fs`` Hz, columns summed) over ``band`` Hz (least squares in log-log, over bands of 1 Hz).

    Raises
    ------
    GfimuError
        For a band outside ``(0, fs / 2)`` or without frequencies of ``x``, or non-finite data.
    """
    xx = np.asarray(x, dtype=float)
    xx = xx[:, None] if xx.ndim == 1 else xx
    if not np.all(np.isfinite(xx)):
        raise GfimuError("x must be finite")
    lo, hi = float(band[0]), float(band[1])
    if not 0.0 < lo < hi <= fs / 2:
        raise GfimuError(f"band must satisfy 0 < low < high <= fs / 2 = {fs / 2:g} Hz, got {band}")
    f, p = _psd(xx, fs)
    edges = np.arange(lo, hi + 1e-9, 1.0)
    cf, cp = [], []
    for a, b in itertools.pairwise(edges):
        m = (f >= a) & (f < b)
        if m.any() and np.mean(p[m]) > 0:
            cf.append(np.mean(f[m]))
            cp.append(np.mean(p[m]))
    if len(cf) < 2:
        raise GfimuError(
            f"band {band} Hz holds too few frequencies of x ({xx.shape[0]} samples at {fs:g} Hz)"
        )
    slope, icpt = np.polyfit(np.log(cf), np.log(cp), 1)
    return Rolloff(amplitude=float(np.exp(icpt)), exponent=float(-slope), band=(lo, hi))


def extend_past_nyquist(
    x: object,
    fs: float,
    factor: int,
    rolloff: Rolloff | None,
    f_max: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """``x`` ((n, k) at ``fs``) at ``factor * fs``: its band-limited interpolation, plus (with
    ``rolloff``) content from ``fs / 2`` to ``f_max`` Hz with that power law's spectrum, shared
    over the columns in the proportions of their power, and random phases. Periodic over the
    record (its ends are joined). Returns ``(n * factor, k)``."""
    xx = np.asarray(x, dtype=float)
    n, k = xx.shape
    m = n * factor
    spec = np.fft.rfft(xx, axis=0) * factor
    out = np.zeros((m // 2 + 1, k), dtype=complex)
    keep = (n + 1) // 2
    out[:keep] = spec[:keep]
    if n % 2 == 0:
        # The Nyquist bin: a cosine at fs / 2, half of it the positive frequency's.
        out[n // 2] = spec[n // 2].real / 2.0
    if rolloff is not None:
        fh = np.fft.rfftfreq(m, 1.0 / (factor * fs))
        sel = (fh > fs / 2) & (fh <= f_max)
        share = np.var(xx, axis=0)
        share = share / share.sum() if share.sum() > 0 else np.full(k, 1.0 / k)
        # |X_j|^2 = S(f) fs_h m / 2 per column share: the one-sided periodogram's inverse.
        mag = np.sqrt(rolloff.psd(fh[sel])[:, None] * share[None, :] * (factor * fs) * m / 2.0)
        phase = rng.uniform(0.0, 2 * np.pi, size=mag.shape)
        out[sel] = mag * np.exp(1j * phase)
    return np.fft.irfft(out, n=m, axis=0)


def _derivative(x: np.ndarray, fs: float) -> np.ndarray:
    spec = np.fft.rfft(x, axis=0)
    f = np.fft.rfftfreq(x.shape[0], 1.0 / fs)
    return np.fft.irfft(spec * (2j * np.pi * f)[:, None], n=x.shape[0], axis=0)


@dataclass(frozen=True)
class FoldedError:
    """The part of a rate estimate's error that content above the Nyquist frequency explains
    (see :func:`folded_error`).

    Attributes
    ----------
    rolloff : Rolloff
        The reference's spectrum fitted below the Nyquist frequency (the assumption).
    f_max : float
        Where the extension stops, Hz.
    above_nyquist : float
        Share (relative RMS) of the extended rate's signal above the Nyquist frequency.
    error_with, error_without : float
        Relative RMS error ``|e| / |w|`` of the estimate on the simulated records with and
        without the content above the Nyquist frequency.
    folded : float
        ``sqrt(max(error_with^2 - error_without^2, 0))``: the relative RMS error the folded
        content explains.
    """

    rolloff: Rolloff
    f_max: float
    above_nyquist: float
    error_with: float
    error_without: float
    folded: float


def folded_error(
    layout: Layout,
    omega: object,
    f: object,
    fs: float,
    accel_sd: object,
    *,
    ages: object = None,
    clock: object = None,
    band: tuple[float, float] = (8.0, 25.0),
    f_max: float = 260.0,
    factor: int = 64,
    min_rate: float = 10.0,
    seed: int = 0,
) -> FoldedError:
    """How much of the ML estimate's error (with the sample ages) content above ``fs / 2``
    explains, on the motion ``omega`` (rad/s) and specific force ``f`` (m/s^2), ``(n, 3)`` at
    ``fs`` Hz (e.g. a recording's reference in motion).

    Both are extended past the Nyquist frequency by their own roll-off fitted over ``band``
    (:func:`extend_past_nyquist`; an assumption: the data cannot show that content) up to
    ``f_max`` Hz, at ``factor * fs``. Each channel ``k`` of clock ``c`` is read by Eq. (2),
    ``y_k = d_k . (f + wdot x r_k + w x (w x r_k))``, at its own sample time ``t - a_c(t)``
    (``ages`` (n, K) s with ``clock`` (N,); none: at ``t``), with noise ``accel_sd``; the same
    noise and ages with and without the extension. :class:`gfimu.MlEstimator` estimates each
    record with the ages (sign from the truth) and is scored where ``|w| > min_rate``.

    Raises
    ------
    GfimuError
        For shapes that do not fit, non-finite inputs, or no sample above ``min_rate``.
    """
    w = np.asarray(omega, dtype=float)
    sf = np.asarray(f, dtype=float)
    if w.ndim != 2 or w.shape[1] != 3 or sf.shape != w.shape:
        raise GfimuError(f"omega and f must both have shape (n, 3), got {w.shape} and {sf.shape}")
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(sf))):
        raise GfimuError("omega and f must be finite (interpolate over dropped records first)")
    n = w.shape[0]
    if ages is None:
        a = np.zeros((n, 1))
        clk = np.zeros(layout.n, dtype=np.int64)
    else:
        a = np.asarray(ages, dtype=float)
        clk = np.asarray(clock, dtype=np.int64)
        if a.ndim != 2 or a.shape[0] != n or clk.shape != (layout.n,):
            raise GfimuError(f"ages must be ({n}, K) with clock ({layout.n},), got {a.shape} and {clk.shape}")
    roll_w = fit_rolloff(w, fs, band)
    roll_f = fit_rolloff(sf, fs, band)
    fh = factor * fs
    t = np.arange(n) / fs
    th = np.arange(n * factor) / fh
    r, d = np.asarray(layout.positions), np.asarray(layout.directions)
    est = MlEstimator(layout, accel_sd)
    noise = np.random.default_rng(seed).standard_normal((n, layout.n)) * np.broadcast_to(
        np.asarray(accel_sd, dtype=float), (layout.n,)
    )
    errors, above = {}, 0.0
    for extended in (True, False):
        rng = np.random.default_rng(seed + 1)
        wh = extend_past_nyquist(w, fs, factor, roll_w if extended else None, f_max, rng)
        fhh = extend_past_nyquist(sf, fs, factor, roll_f if extended else None, f_max, rng)
        wdh = _derivative(wh, fh)
        truth = wh[::factor]
        ts = t[:, None] - a[:, clk]  # (n, N): each channel's sample time
        y = np.empty((n, layout.n))
        period = th[-1] + 1 / fh
        for k in range(layout.n):
            tk = ts[:, k]
            wk, wdk, fk = (
                np.stack([np.interp(tk, th, x[:, j], period=period) for j in range(3)], axis=1)
                for x in (wh, wdh, fhh)
            )
            arm = np.cross(wdk, r[k]) + np.cross(wk, np.cross(wk, r[k]))
            y[:, k] = (fk + arm) @ d[k]
        y += noise
        sol = est.estimate(y, truth, ages=a, clock=clk).omega
        sel = np.linalg.norm(truth, axis=1) > min_rate
        if not sel.any():
            raise GfimuError(f"no sample of omega above min_rate = {min_rate:g} rad/s")
        errors[extended] = float(np.sqrt(np.sum((sol - truth)[sel] ** 2) / np.sum(truth[sel] ** 2)))
        if extended:
            spec = np.fft.rfft(wh - wh.mean(axis=0), axis=0)
            fr = np.fft.rfftfreq(wh.shape[0], 1.0 / fh)
            pw = np.sum(np.abs(spec) ** 2, axis=1)
            above = float(np.sqrt(pw[fr >= fs / 2].sum() / pw.sum()))
    return FoldedError(
        rolloff=roll_w,
        f_max=float(f_max),
        above_nyquist=above,
        error_with=errors[True],
        error_without=errors[False],
        folded=float(np.sqrt(max(errors[True] ** 2 - errors[False] ** 2, 0.0))),
    )
