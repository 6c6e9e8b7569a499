"""The angular rate of a recorded array (and its gyros): :func:`estimate_rate`.

Three methods, all in the Rust core over the whole recording:

* ``"tracker"``: causal, real-time. A Kalman filter of ``[w; wdot]`` whose measurement is every
  accelerometer channel of the sample, with the specific force and the instantaneous angular
  acceleration as nuisance unknowns, iterated to convergence (Gauss-Newton), the channels'
  noise following the motion. The gyros, where they read (not NaN, not saturated), are further
  measurements of ``w``; a saturated axis rides on the accelerometers, and its gyro still says
  on which side of its range the rate is: an estimate the accelerometers put on the other side
  (the sign of ``w``, a near-planar array's mirror) is moved onto the side the gyro allows.
* ``"smoother"``: offline, the Rauch-Tung-Striebel smoother over that filter.
* ``"ml"``: per-sample maximum likelihood (no motion model); each sample is solved from the
  causal filter's estimate of it, which carries the sign from sample to sample.

A recording that says when each chip sampled (``sample_age`` with ``accel_clock``, e.g. the
0-1 ms sawtooth of a board whose chips run on their own clocks) is modelled to first order in
the ages: each channel sees the motion of its own sampling instant (not yet together with the image
choice below: with ages the image is carried).

The accelerometers alone cannot tell ``w`` from ``-w`` in one sample (nor, for a planar array,
from its mirror image across the plane; a near-planar one barely). With ``choose_image`` (the
default for the accelerometers alone) the image is chosen from the evidence of a window: every sample's snapshot modes at
each image, linked by the dynamics (the channels' angular acceleration at an image has to be
what the image's rate does from sample to sample), the gyros where they read, and a
forward-backward recursion over the images; over the whole record for ``"smoother"`` and
``"ml"``, ``image_lag`` seconds late for the causal ``"tracker"``. :attr:`RateEstimate.image` says
which image of the filter's own estimate was taken, :attr:`RateEstimate.image_probability` how
sure. Without it the estimate keeps the branch of its start (a rest, ``w = 0``, or a start the
gyros know) as far as the process model carries it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from gfimu import _core, _deprecation, _display
from gfimu._arrays import (
    as_bool,
    as_choice,
    as_each,
    as_int,
    as_positive,
    as_real,
    as_vector3,
    frozen,
    shown,
)
from gfimu._core import GfimuError
from gfimu._progress import Status, wanted
from gfimu.io.recording import ArrayRecording
from gfimu.timing import at_record_time

__all__ = ["METHODS", "MotionModel", "RateEstimate", "estimate_rate"]

#: The methods of :func:`estimate_rate`.
METHODS = ("auto", "tracker", "smoother", "ml")

#: Former method names (deprecated): ``"ekf"`` did not tell this tracker from the paper's filter,
#: :class:`gfimu.DifferentialAlgebraicEkf`.
RENAMED_METHODS = {"ekf": "tracker"}

#: Flag bits of :attr:`RateEstimate.flags`.
FLAG_USED: int = _core.TRACK_USED
FLAG_DROPPED: int = _core.TRACK_DROPPED
FLAG_HELD: int = _core.TRACK_HELD
FLAG_GYRO: int = _core.TRACK_GYRO


@dataclass(frozen=True)
class MotionModel:
    """The process and noise model of the filter.

    The defaults are those that fit hand-held shaking of the MIMU4444 board at 62.5 Hz (rates
    up to 50 rad/s, angular accelerations beyond 1000 rad/s^2), chosen on its first recording.

    Attributes
    ----------
    jerk_psd : float
        Power spectral density of the angular jerk, (rad/s^3)^2/Hz.
    rate_noise : float
        White noise on the rate, rad/s per sample (motion between samples that a constant
        angular acceleration does not follow).
    wdot_noise : float
        Standard deviation of the instantaneous angular acceleration about the filter's,
        rad/s^2.
    noise : {"motion", "adaptive", "static"}
        How the accelerometers' noise follows the motion: ``"motion"``, standard deviation
        ``noise_floor + noise_per_rate * |w|`` (never below the static noise); ``"adaptive"``,
        from the post-fit residuals with weight ``noise_gain`` per sample; ``"static"``, the
        static noise throughout.
    noise_floor : float
        m/s^2.
    noise_per_rate : float
        m/s^2 per rad/s.
    noise_gain : float
        In (0, 1].
    iterations : int
        Gauss-Newton iterations per sample, at most.
    """

    jerk_psd: float = 1e7
    rate_noise: float = 3.16
    wdot_noise: float = 300.0
    noise: str = "motion"
    noise_floor: float = 0.5
    noise_per_rate: float = 0.04
    noise_gain: float = 0.1
    iterations: int = 3

    def __post_init__(self) -> None:
        for name in ("jerk_psd", "rate_noise", "noise_floor", "noise_per_rate"):
            v = as_real(getattr(self, name), name)
            if not (math.isfinite(v) and v >= 0.0):
                raise GfimuError(f"{name} must be finite and >= 0, got {shown(v)}")
        as_positive(self.wdot_noise, "wdot_noise")
        as_choice(self.noise, "noise", ("motion", "adaptive", "static"))
        g = as_real(self.noise_gain, "noise_gain")
        if not 0.0 < g <= 1.0:
            raise GfimuError(f"noise_gain must be in (0, 1], got {shown(g)}")
        as_int(self.iterations, "iterations", minimum=1, maximum=100)

    def __str__(self) -> str:
        return _display.wrapped(repr(self))


@dataclass(frozen=True)
class RateEstimate:
    """The angular rate of a recording (read-only arrays, one row per sample).

    Attributes
    ----------
    t : (n,) ndarray
        Sample times, s.
    omega : (n, 3) ndarray
        Angular rate, rad/s, array frame.
    std : (n, 3) ndarray
        Its standard deviation per axis, rad/s (``inf`` where a sample said nothing).
    omega_dot : (n, 3) ndarray
        Angular acceleration, rad/s^2.
    covariance : (n, 3, 3) ndarray
        Covariance of ``omega``, (rad/s)^2.
    method : str
        The method used.
    used_gyro : bool
        Whether the gyros entered.
    flags : (n,) ndarray of uint8
        Bits ``FLAG_USED``, ``FLAG_DROPPED`` (a channel missing or saturated), ``FLAG_HELD``
        (the sample did not update), ``FLAG_GYRO`` (gyro information entered).
    residual : (n,) ndarray
        Post-fit residual per degree of freedom in units of the sample's noise (about 1 when
        the noise model fits).
    gamma : (n,) ndarray
        The accelerometers' noise variance in units of their static noise.
    images : (K, 3, 3) ndarray
        The images of the rate the layout leaves open, the identity first (only the identity
        when the image was not chosen).
    image : (n,) ndarray of int
        Which image of the filter's own estimate each sample took (index into ``images``).
    image_probability : (n,) ndarray
        Posterior probability of that image (NaN when the image was not chosen): near 1, the
        data decided; near ``1/2``, ``w`` and ``-w`` fit equally (a spin without angular
        acceleration, say).
    image_posterior : (n, K) ndarray
        Posterior probability of every image.
    image_rates : (n, K, 3) ndarray
        The estimate under every image, rad/s (``image_rates[k, image[k]] == omega[k]``).
    """

    t: np.ndarray = field(repr=False)
    omega: np.ndarray = field(repr=False)
    std: np.ndarray = field(repr=False)
    omega_dot: np.ndarray = field(repr=False)
    covariance: np.ndarray = field(repr=False)
    method: str
    used_gyro: bool
    flags: np.ndarray = field(repr=False)
    residual: np.ndarray = field(repr=False)
    gamma: np.ndarray = field(repr=False)
    images: np.ndarray = field(repr=False)
    image: np.ndarray = field(repr=False)
    image_probability: np.ndarray = field(repr=False)
    image_posterior: np.ndarray = field(repr=False)
    image_rates: np.ndarray = field(repr=False)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.omega.shape[0])

    def __str__(self) -> str:
        used = int(np.count_nonzero(self.flags & FLAG_USED))
        gyro = int(np.count_nonzero(self.flags & FLAG_GYRO))
        peak = float(np.nanmax(np.linalg.norm(self.omega, axis=1))) if self.n else 0.0
        med = float(np.nanmedian(self.std)) if self.n else float("nan")
        return (
            f"angular rate of {self.n} samples by {self.method}"
            f"{' with the gyros' if self.used_gyro else ' (accelerometers only)'}: "
            f"{used} updated, {gyro} with gyro information\n"
            f"  peak |w| {peak:.4g} rad/s, median std {med:.3g} rad/s"
        )


def _carried(rec: Any, key: str) -> object:
    """A noise value the recording carries in ``meta`` (set by ``ArrayCalibration.apply``), or
    None when it is absent or not known for every channel."""
    meta = getattr(rec, "meta", {}) or {}
    v = meta.get(key)
    if isinstance(v, tuple | list) and any(x is None for x in v):
        return None
    return v


def _accel_sd(rec: ArrayRecording, accel_sd: object) -> np.ndarray:
    n = rec.layout.n
    if accel_sd is None:
        accel_sd = _carried(rec, "accel_noise_sd")
        if accel_sd is None:
            raise GfimuError(
                "accel_sd is needed: the recording does not carry the accelerometers' noise "
                "(calibrate it, or pass accel_sd in m/s^2 per sample)"
            )
    return as_each(accel_sd, n, "accel_sd", of="channel", unit="m/s^2")


def _gyro_sd(rec: ArrayRecording, gyro_sd: object, m: int) -> np.ndarray:
    if gyro_sd is None:
        for key in ("gyro_dynamic_sd", "gyro_noise_sd"):
            gyro_sd = _carried(rec, key)
            if gyro_sd is not None:
                break
        else:
            gyro_sd = 0.2
    return as_each(gyro_sd, m, "gyro_sd", of="gyro channel", unit="rad/s")


def estimate_rate(
    rec: ArrayRecording,
    method: str = "auto",
    use_gyro: bool = True,
    *,
    accel_sd: object = None,
    gyro_sd: object = None,
    gyro_range: float | None = None,
    omega0: object = None,
    motion: MotionModel | None = None,
    progress: bool = True,
    choose_image: bool | None = None,
    image_lag: float = 0.5,
    use_timing: bool | None = None,
) -> RateEstimate:
    """The angular rate of a recording.

    Parameters
    ----------
    rec : gfimu.io.ArrayRecording
        The recording (calibrated: :meth:`gfimu.calibration.ArrayCalibration.apply`). Samples
        with ``|accel| >= rec.accel_range`` are saturated and left out, as are NaN ones.
    method : {"auto", "tracker", "smoother", "ml"}
        ``"tracker"`` causal (real-time; the rate-and-derivative tracker, not the paper's
        :class:`gfimu.DifferentialAlgebraicEkf`; ``"ekf"``, its former name, still works until
        the next release, with a DeprecationWarning), ``"smoother"`` offline
        (Rauch-Tung-Striebel over the tracker), ``"ml"`` per-sample maximum likelihood with the
        sign carried; ``"auto"`` is the smoother.
    use_gyro : bool
        Fuse the gyros (each channel a measurement of its component of ``w``, left out where
        NaN or saturated). ``False`` never reads ``rec.gyro``.
    accel_sd : float or (N,) array_like, optional
        Accelerometer noise at rest, m/s^2 per sample. Default: ``rec.meta["accel_noise_sd"]``
        (set by calibration).
    gyro_sd : float or (M,) array_like, optional
        Gyro noise, rad/s per sample. Default: the calibrated recording's noise in motion
        (``rec.meta["gyro_dynamic_sd"]``, set by calibration), else its noise at rest
        (``rec.meta["gyro_noise_sd"]``), else 0.2 rad/s (the gyros of one board disagree by
        about that in motion).
    gyro_range : float, optional
        Gyro full scale, rad/s: readings at or beyond it are saturated (no measurement, only
        a bound: the rate along that gyro is beyond its range, on the reading's side). Default
        ``rec.gyro_range``; a smaller value clips the gyros (to test the fusion).
    omega0 : (3,) array_like, optional
        The rate at the first sample, rad/s: the branch the estimate keeps. Default: from the
        gyros that read at the first sample (when they are used; an axis none of them sees
        starts at 0), else 0 (a recording that starts at rest).
    motion : MotionModel, optional
        Process and noise model; default :class:`MotionModel`'s.
    progress : bool
        A one-line status with the time elapsed when the estimate takes more than 2 s (a long
        recording), on a terminal or in a notebook; ``False`` never shows it.
    choose_image : bool, optional
        Choose the image of the rate (``w``, ``-w``, a near-planar array's mirror and its
        negative) from the evidence of a window (see the module docs); ``False`` keeps the branch
        of the start. Default: chosen for the accelerometers alone, carried when the gyros are
        fused (they hold the branch where they read; the window's choice does not yet fuse well
        across stretches where they clip).
    image_lag : float
        ``"tracker"``: the delay, s, at which the causal filter decides a sample's image (from the
        data up to that much later). The smoother and ``"ml"`` choose over the whole record.
    use_timing : bool, optional
        Model when each channel was sampled, from ``rec.sample_age`` (and ``rec.accel_clock``,
        ``rec.gyro_clock``): a channel of clock ``g`` reads the motion ``rec.sample_age[:, g]``
        seconds before the record time. Default: whenever the recording has ages
        (:meth:`gfimu.calibration.ArrayCalibration.apply` fills them); ``False``, or a
        recording without ages: every channel at ``t``. With the image chosen, the
        accelerometers are moved to the record time first
        (:func:`gfimu.timing.at_record_time`: to first order, with the rate of change of the
        specific force fitted per sample; for the smoother also the centripetal term's, from a
        first pass of the smoother, so it runs twice); with the image carried, the filter models the ages
        itself, ``y(t - a) = y(t) - a dy/dt`` with the rate of change of the specific force as
        three more nuisance unknowns per sample and the centripetal term at ``w - a wdot``
        (see the core's ``tracking::age``), and a gyro reads ``w - a wdot``.

    Returns
    -------
    RateEstimate

    Raises
    ------
    GfimuError
        For an unknown method, bad noise values, or a recording the filter cannot use (fewer
        than ten accelerometer channels).
    """
    if isinstance(method, str) and method in RENAMED_METHODS:
        new = RENAMED_METHODS[method]
        _deprecation.warn(f"estimate_rate: method {method!r} is deprecated, use {new!r}")
        method = new
    method = as_choice(method, "method", METHODS)
    if not all(hasattr(rec, a) for a in ("layout", "accel", "accel_range", "fs", "t")):
        raise GfimuError(f"rec must be a gfimu.io.ArrayRecording, got {type(rec).__name__}")
    use_gyro = as_bool(use_gyro, "use_gyro")
    lag_s = as_real(image_lag, "image_lag")
    if not (math.isfinite(lag_s) and lag_s >= 0.0):
        raise GfimuError(f"image_lag must be finite and >= 0 (s), got {shown(lag_s)}")
    mm = motion if motion is not None else MotionModel()
    if not isinstance(mm, MotionModel):
        raise GfimuError(f"motion must be a gfimu.MotionModel, got {type(motion).__name__}")
    chosen = "smoother" if method == "auto" else method
    lay = rec.layout
    fs = as_positive(rec.fs, "rec.fs")
    accel = np.array(rec.accel, dtype=np.float64)
    rng = float(rec.accel_range)
    with np.errstate(invalid="ignore"):
        accel[np.abs(accel) >= rng] = np.nan
    sd = _accel_sd(rec, accel_sd)
    gyro_kw: dict[str, Any] = {}
    gyro = rec.gyro if use_gyro else None
    if gyro is not None:
        g = np.ascontiguousarray(np.asarray(gyro, dtype=np.float64))
        dirs = np.ascontiguousarray(np.asarray(rec.gyro_directions, dtype=np.float64))
        grange = rec.gyro_range if gyro_range is None else as_positive(gyro_range, "gyro_range")
        gyro_kw = dict(
            gyro=g, gyro_directions=dirs, gyro_sd=_gyro_sd(rec, gyro_sd, g.shape[1]), gyro_range=float(grange)
        )
    ages = getattr(rec, "sample_age", None)
    timing = ages is not None and (use_timing is None or as_bool(use_timing, "use_timing"))
    if choose_image is None:
        choose_image = not gyro_kw
    else:
        choose_image = as_bool(choose_image, "choose_image")
    moved = timing and choose_image
    if moved:
        # The image bank on the channels moved to the record time (first order, the rate of
        # change of the specific force fitted per sample); the gyros, if fused, read at it.
        accel = _moved(rec, rng)
    w0 = _start(omega0, gyro_kw)
    status = Status(f"estimate_rate: {chosen} over {accel.shape[0]} samples", wanted(progress))
    if timing and not choose_image:
        gyro_kw = dict(gyro_kw, **_timing(rec, gyro is not None))
    args = _Arrays(np.ascontiguousarray(lay.positions), np.ascontiguousarray(lay.directions), sd, accel, fs)
    # The image: over the whole record (smoother, ml) or `image_lag` late (ekf).
    image_kw: dict[str, Any] = {}
    if choose_image:
        lag = None if chosen != "tracker" else round(lag_s * fs)
        image_kw = dict(images=True, image_lag=lag)
    if moved and chosen == "smoother":
        # Offline, the centripetal term's rate of change too, from a first estimate (on the
        # MIMU4444 recordings this helped the smoother, 0.131 -> 0.128 at worst, and not the
        # snapshot ML, whose image choice it upset on one recording).
        first = status.run(
            _track, args, w0, mm, gyro_kw, smooth=True, image_kw=dict(images=True, image_lag=None)
        )
        args = replace(args, accel=_moved(rec, rng, first.omega, first.omega_dot))
    chosen_images = None
    if chosen == "ml":
        # The branch of each sample from the causal filter's estimate of it (its image chosen
        # over the record).
        chosen_images = status.run(_track, args, w0, mm, gyro_kw, smooth=False, image_kw=image_kw)
        guide = chosen_images.omega
        out = status.run(
            _core.snapshot_rates,
            args.positions,
            args.directions,
            args.accel_sd,
            args.accel,
            args.fs,
            w0,
            guide=np.ascontiguousarray(guide),
            iterations=max(mm.iterations, 20),
            **gyro_kw,
        )
    else:
        out = status.run(_track, args, w0, mm, gyro_kw, smooth=chosen == "smoother", image_kw=image_kw)
        chosen_images = out
    cov = out.covariance
    std = np.sqrt(np.clip(np.diagonal(cov, axis1=1, axis2=2), 0.0, None))
    return RateEstimate(
        t=frozen(np.asarray(rec.t, dtype=np.float64)),
        omega=_fresh(out.omega),
        std=_fresh(std),
        omega_dot=_fresh(out.omega_dot),
        covariance=_fresh(cov),
        method=chosen,
        used_gyro=gyro is not None,
        flags=_fresh(out.flags, None),
        residual=_fresh(out.residual),
        gamma=_fresh(out.gamma),
        **_image_fields(chosen_images, np.asarray(out.omega)),
    )


def _image_fields(series: Any, omega: np.ndarray) -> dict[str, np.ndarray]:
    """The image fields of :class:`RateEstimate` from the core's series (its image chosen, or
    not: then the identity alone)."""
    n = omega.shape[0]
    if series is None or series.image is None:
        return dict(
            images=frozen(np.eye(3)[None]),
            image=frozen(np.zeros(n, np.intp), None),
            image_probability=frozen(np.full(n, np.nan)),
            image_posterior=frozen(np.full((n, 1), np.nan)),
            image_rates=frozen(omega[:, None, :]),
        )
    label = np.asarray(series.image, dtype=np.intp)
    post = np.asarray(series.image_posterior)
    rates = np.asarray(series.image_rates)
    if not np.array_equal(rates[np.arange(n), label], omega):
        # ml: its estimate is not the filter's; the images of it instead.
        maps = np.asarray(series.images)
        base = np.einsum("nba,nb->na", maps[label], omega)
        rates = np.einsum("jab,nb->nja", maps, base)
        rates[np.arange(n), label] = omega
    return dict(
        images=_fresh(series.images),
        image=frozen(label, None),
        image_probability=_fresh(post[np.arange(n), label]),
        image_posterior=_fresh(post),
        image_rates=_fresh(rates),
    )


def _fresh(arr: Any, dtype: type | None = np.float64) -> np.ndarray:
    """:func:`gfimu._arrays.frozen` for an array made for this call alone (by the core, or
    computed here): made read-only in place and returned as a view, without a copy, when it is
    C-contiguous, of ``dtype`` and not a view of another array; else a read-only copy."""
    a = np.asarray(arr)
    if a.flags.c_contiguous and (dtype is None or a.dtype == dtype) and not isinstance(a.base, np.ndarray):
        a.setflags(write=False)
        return a.view()
    return frozen(a, dtype)


@dataclass(frozen=True)
class _Arrays:
    positions: np.ndarray
    directions: np.ndarray
    accel_sd: np.ndarray
    accel: np.ndarray
    fs: float


def _track(
    args: _Arrays,
    w0: np.ndarray,
    mm: MotionModel,
    gyro_kw: dict[str, Any],
    *,
    smooth: bool,
    image_kw: dict[str, Any] | None = None,
) -> _core.RateSeries:
    x0 = np.r_[w0, 0.0, 0.0, 0.0]
    p0 = np.diag([1.0, 1.0, 1.0, 1e4, 1e4, 1e4])
    return _core.track_rates(
        args.positions,
        args.directions,
        args.accel_sd,
        args.accel,
        args.fs,
        x0,
        p0,
        jerk_psd=float(mm.jerk_psd),
        rate_noise=float(mm.rate_noise),
        wdot_noise=float(mm.wdot_noise),
        noise=mm.noise,
        noise_gain=float(mm.noise_gain),
        noise_floor=float(mm.noise_floor),
        noise_per_rate=float(mm.noise_per_rate),
        iterations=int(mm.iterations),
        smooth=smooth,
        **gyro_kw,
        **(image_kw or {}),
    )


def _moved(rec: ArrayRecording, accel_range: float, omega: Any = None, omega_dot: Any = None) -> np.ndarray:
    """The accelerometers at the record time (:func:`gfimu.timing.at_record_time`), saturated
    readings (of the raw channels) NaN."""
    accel = at_record_time(rec, omega=omega, omega_dot=omega_dot)
    with np.errstate(invalid="ignore"):
        accel[np.abs(np.asarray(rec.accel)) >= accel_range] = np.nan
    return np.ascontiguousarray(accel)


def _timing(rec: Any, with_gyro: bool) -> dict[str, Any]:
    """The clocks and ages of a recording, as the core takes them."""
    if rec.accel_clock is None:
        raise GfimuError("rec.sample_age needs rec.accel_clock (the clock of each accelerometer channel)")
    out: dict[str, Any] = dict(
        accel_clock=np.ascontiguousarray(rec.accel_clock, dtype=np.int64),
        sample_age=np.ascontiguousarray(rec.sample_age, dtype=np.float64),
    )
    if with_gyro and rec.gyro_clock is not None:
        out["gyro_clock"] = np.ascontiguousarray(rec.gyro_clock, dtype=np.int64)
    return out


def _start(omega0: object, gyro_kw: dict[str, Any]) -> np.ndarray:
    if omega0 is not None:
        return as_vector3(omega0, "omega0", unit="rad/s")
    if gyro_kw:
        g0 = gyro_kw["gyro"][0]
        d = gyro_kw["gyro_directions"]
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(g0) & (np.abs(g0) < gyro_kw["gyro_range"])
        if ok.any():
            # Least squares over the gyros that read; axes none of them sees start at 0.
            return np.ascontiguousarray(np.linalg.lstsq(d[ok], g0[ok], rcond=None)[0])
    return np.zeros(3)
