"""When each chip of an array samples: the sawtooth model of the chips' sample ages.

Each chip runs on its own clock; the board reads all chips at the record time ``t``, and clock
``c``'s newest sample is then ``a_c(t)`` old::

    a_c(t) = P * frac(phase_c + rate_c * (t - t0) + drift(t)),    0 <= a_c < P

``P`` the chip's internal sample period (1 ms for the MPU-9150s of the MIMU4444), ``rate_c``
the clock's rate offset against the processor's clock in cycles of ``P`` per second (a board
property; ``-eps_c / P`` for a chip period ``P (1 + eps_c)``), ``phase_c`` new at every
power-up, ``drift`` a slow phase drift common to all clocks. A channel of clock ``c`` reads its
signal at ``t - a_c(t)``. The gyros carry in addition their filter's delay behind the
accelerometers, which :class:`gfimu.calibration.ArrayCalibration` keeps as
``gyro_time_offset`` (the same for every chip, applied by ``apply``).

The ages are found where a rate of change shows them: between the chips' gyros (their
disagreement is the age difference times the angular acceleration) by :func:`fit_gyro_clocks`,
and from the accelerometers (the age times the rate of change of the specific force, left
over by a free rigid-body fit) by :func:`track_clocks`, which needs the rate offsets (e.g. of
another recording of the board). The numerics are in ``gfimu_core::timing``.

The gyro-to-accelerometer delay. The MPU-9150's datasheet gives its gyro filter 0.98 ms of
delay and its accelerometer filter 0 ms at ``DLPF_CFG = 0``, so the gyros should lag the
accelerometers by about 1 ms. The six MIMU4444 recordings say the opposite: the calibration
finds the gyro stream 1.44-1.53 ms *ahead* (``gyro_time_offset`` about -1.5 ms, Fisher std
0.014 ms). The chips' ages do not explain that: a chip's gyro and accelerometer share its
clock, so its age is common to both and averages out of the delay over the motion; with the
ages fitted from the gyros and the accelerometers' rate of change solved for, a fit of the
delay against the rigid-body accelerometer model moves to about -1.8 ms, not towards +1 ms.
The delay the calibration estimates is therefore a property of the board's data (the
accelerometer path lagging the gyro path by about 1.5 ms more than the datasheet says) and is
kept as it is estimated; the ages are modelled on top of it, the same for a chip's
accelerometer and gyro channels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gfimu import _core
from gfimu._core import GfimuError
from gfimu.io.recording import ArrayRecording

#: Internal sample period of an MPU-9150 at SMPLRT_DIV = 7, s.
MPU9150_PERIOD = 1e-3
#: Length of the windows of the drift (a common phase per window), s.
WINDOW = 4.0
#: Noise of a calibrated gyro in motion against the differenced mean rate's error as a guess of
#: the angular acceleration ((rad/s) / (rad/s^2), squared): the weight of that guess.
_GYRO_RIDGE = (0.05 / 600.0) ** 2
#: Fewest records in motion with a usable rate of change for a timing fit.
MIN_RECORDS = 500
#: Smallest share of the residual power the ages must explain for a fit to count.
MIN_EXPLAINED = 0.1


@dataclass(frozen=True, eq=False)
class ClockFit:
    """Clocks fitted to a recording (see the module docs for the model).

    Attributes
    ----------
    period : float, s
    t0 : float, s, the reference time of the phases
    rate, rate_std : (K,) cycles/s
    phase, phase_std : (K,) cycles at ``t0``
    drift_t, drift : (W,) s and cycles, the common drift's knots
    window_t : (W,) s, window_phase : (W, K) cycles, each clock's phase per window less the
        model's (what the drift and the standard deviations are made from)
    residual, residual_without : float, residual power per record with the fitted ages and
        without the timing term (squared units of the channels)
    records : int, records used
    source : str, ``"gyros"`` or ``"accelerometers"``
    """

    period: float
    t0: float
    rate: np.ndarray
    rate_std: np.ndarray
    phase: np.ndarray
    phase_std: np.ndarray
    drift_t: np.ndarray
    drift: np.ndarray
    window_t: np.ndarray = field(repr=False)
    window_phase: np.ndarray = field(repr=False)
    residual: float
    residual_without: float
    records: int
    source: str

    @property
    def n_clocks(self) -> int:
        """Number of clocks K."""
        return int(self.rate.size)

    def ages(self, t: np.ndarray) -> np.ndarray:
        """The ages ``(n, K)`` at times ``t`` (s), s."""
        return _core.clock_ages(
            np.ascontiguousarray(t, dtype=np.float64),
            self.period,
            self.t0,
            self.rate,
            self.phase,
            self.drift_t,
            self.drift,
        )

    @property
    def rate_offset(self) -> np.ndarray:
        """(K,) each clock's rate less the mean rate, cycles/s: the board's property."""
        return self.rate - self.rate.mean()


def _fit(res: _core.ClockFitResult, source: str) -> ClockFit:
    return ClockFit(
        period=res.period,
        t0=res.t0,
        rate=res.rate,
        rate_std=res.rate_std,
        phase=res.phase,
        phase_std=res.phase_std,
        drift_t=res.drift_t,
        drift=res.drift,
        window_t=res.window_t,
        window_phase=res.window_phase,
        residual=res.residual,
        residual_without=res.residual_without,
        records=res.records,
        source=source,
    )


def _clocks(rec: ArrayRecording, which: str) -> np.ndarray:
    clock = rec.accel_clock if which == "accel" else rec.gyro_clock
    if clock is None:
        raise GfimuError(
            f"rec: the recording does not say which clock samples each {which} channel "
            f"({which}_clock is None)"
        )
    return np.asarray(clock, dtype=np.int64)


def _motion(rec: ArrayRecording, span: tuple[int, int] | None, *, gyros: bool) -> np.ndarray:
    """Records in ``span`` where no channel is saturated (and none of the used ones missing),
    and not next to one."""
    bad = rec.accel_saturated().any(axis=1) | ~np.isfinite(rec.accel).all(axis=1)
    gs = rec.gyro_saturated()
    if gs is not None and rec.gyro is not None:
        bad |= gs.any(axis=1)  # the motion of such a record is at the edge of the model
        if gyros:
            bad |= ~np.isfinite(rec.gyro).all(axis=1)
    ok = ~(bad | np.roll(bad, 1) | np.roll(bad, -1))
    if span is not None:
        sel = np.zeros(rec.n, dtype=bool)
        sel[span[0] : span[1]] = True
        ok &= sel
    return ok


def fit_gyro_clocks(
    rec: ArrayRecording,
    *,
    span: tuple[int, int] | None = None,
    period: float = MPU9150_PERIOD,
    window: float = WINDOW,
) -> ClockFit:
    """Rates, phases and drift of the clocks from the gyros of a calibrated recording in motion.

    Each clock's gyro triad (directions from ``rec.gyro_directions``) reads the common rate
    at its own age; the fit takes the angular acceleration per record from the spread of the
    triads (first guess: the differenced mean rate, which the folded content above 31 Hz
    makes a poor value but a usable start) and searches rates from -5 to 5 cycles/s (0.5 % of
    a 1 ms period).

    Parameters
    ----------
    rec : ArrayRecording
        Calibrated (``ArrayCalibration.apply``), with ``gyro_clock``.
    span : (start, stop), optional
        The records to use (default all; those with a saturated or missing channel and their
        neighbours are left out).
    period : float
        The chips' internal sample period, s.
    window : float
        Length of the drift's windows, s.

    Raises
    ------
    GfimuError
        Without gyros or clocks, or with too little motion (fewer than :data:`MIN_RECORDS`
        usable records, or ages that explain less than :data:`MIN_EXPLAINED` of the gyros'
        disagreement).
    """
    if rec.gyro is None:
        raise GfimuError("rec: the recording has no gyros to fit the clocks to")
    clock = _clocks(rec, "gyro")
    ok = _motion(rec, span, gyros=True)
    m = rec.n_gyro
    _enough(int(ok.sum()), "gyro")
    common = np.asarray(rec.gyro_directions, dtype=np.float64)
    res = _core.fit_clocks(
        np.ascontiguousarray(rec.t),
        np.ascontiguousarray(np.nan_to_num(rec.gyro)),
        ok,
        common,
        np.ascontiguousarray(np.asarray(rec.gyro_directions, dtype=np.float64).reshape(m, 3)),
        clock,
        0,
        _GYRO_RIDGE,
        period,
        -5.0,
        5.0,
        0.002,
        window,
        4,
    )
    return _checked(_fit(res, "gyros"))


def _rigid_model(rec: ArrayRecording) -> np.ndarray:
    """The free rigid-body model ``d . (s + W r)`` of the accelerometers, (N, 12)."""
    d = np.asarray(rec.layout.directions, dtype=np.float64)
    r = np.asarray(rec.layout.positions, dtype=np.float64)
    return np.ascontiguousarray(np.concatenate([d, np.einsum("ji,jk->jik", d, r).reshape(-1, 9)], axis=1))


def track_clocks(
    rec: ArrayRecording,
    rate_offset: np.ndarray,
    common_rate: float,
    *,
    span: tuple[int, int] | None = None,
    period: float = MPU9150_PERIOD,
    window: float = WINDOW,
    common_rate_span: float = 0.2,
) -> ClockFit:
    """Phases, rates and drift of the clocks from the accelerometers alone, from the board's rate offsets.

    Parameters
    ----------
    rec : ArrayRecording
        Calibrated, with ``accel_clock``; the gyros are not read.
    rate_offset : (K,) array_like
        Each clock's rate less the mean rate, cycles/s (a board property, e.g.
        :attr:`ClockFit.rate_offset` of another recording).
    common_rate : float
        The mean rate, cycles/s, searched within ``common_rate_span`` of this value in steps of
        0.02 (on the MIMU4444 it moves by up to 0.17 cycles/s between recordings: widen the
        span where the tracked ages do not explain the residual). Each clock's own rate is
        then fitted to the recording (the offsets move by up to 0.02 cycles/s, whole cycles
        over a minute), window by window (see the core's ``timing::track_clocks``).
    span, period, window
        As in :func:`fit_gyro_clocks`.

    Raises
    ------
    GfimuError
        Without clocks, with offsets of another length, or with too little motion.
    """
    clock = _clocks(rec, "accel")
    ok = _motion(rec, span, gyros=False)
    _enough(int(ok.sum()), "accelerometer")
    off = np.asarray(rate_offset, dtype=np.float64)
    k = int(clock.max()) + 1
    if off.shape != (k,) or not np.all(np.isfinite(off)):
        raise GfimuError(f"rate_offset must be {k} finite numbers (one per clock), got shape {off.shape}")
    res = _core.track_clocks(
        np.ascontiguousarray(rec.t),
        np.ascontiguousarray(np.nan_to_num(rec.accel)),
        ok,
        _rigid_model(rec),
        np.ascontiguousarray(rec.layout.directions, dtype=np.float64),
        clock,
        0.0,
        np.ascontiguousarray(off),
        float(common_rate),
        period,
        window,
        common_rate_span,
    )
    return _checked(_fit(res, "accelerometers"))


def at_record_time(
    rec: ArrayRecording,
    ages: np.ndarray | None = None,
    *,
    omega: np.ndarray | None = None,
    omega_dot: np.ndarray | None = None,
) -> np.ndarray:
    """The accelerometers moved to the record time, ``(n, N)`` m/s^2.

    A channel of clock ``c`` sampled ``a_c`` before the record time reads, to first order,
    ``y_k(t - a_c) = y_k(t) - a_c dy_k/dt``, ``dy_k/dt = d_k . (fdot + d/dt (Wdot + W^2) r_k)``
    (Eqs. 1-2, ``fdot`` the rate of change of the specific force). With an estimate of the
    motion (``omega``, ``omega_dot``) the centripetal term's part, ``d_k . (wdot x (w x r_k) +
    w x (wdot x r_k))``, is added back first; then ``fdot`` is fitted per record with the free
    rigid-body model ``d . (s + W r)`` (15 unknowns from the ``N`` channels) and its term added
    back. What is left is the tangential term's, ``a_c d_k . (wddot x r_k)``, and the second
    order. Records with a missing channel are returned as they are; a saturated reading enters
    the record's fit as it is (the estimators leave it out; on the MIMU4444 recordings moving
    the records next to a clip this way measured better than leaving them at their sampling
    instants).

    Parameters
    ----------
    rec : ArrayRecording
        Calibrated, with ``accel_clock``.
    ages : (n, K) array_like, optional
        Each clock's sample age, s; default ``rec.sample_age``.
    omega, omega_dot : (n, 3) array_like, optional
        The rate (rad/s) and its derivative (rad/s^2) at each record, e.g. a first estimate's
        (:attr:`gfimu.RateEstimate.omega`, ``omega_dot``); both or neither.

    Raises
    ------
    GfimuError
        Without clocks or ages, or arguments of another shape.
    """
    clock = _clocks(rec, "accel")
    a = rec.sample_age if ages is None else ages
    if a is None:
        raise GfimuError("rec: the recording has no sample ages (rec.sample_age is None; pass ages)")
    k = int(clock.max()) + 1
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.shape != (rec.n, k) or not np.all(np.isfinite(a)):
        raise GfimuError(f"ages must be ({rec.n}, {k}) finite numbers (s), got shape {a.shape}")
    y = np.array(rec.accel, dtype=np.float64)
    if (omega is None) != (omega_dot is None):
        raise GfimuError("omega and omega_dot: give both (the motion's estimate) or neither")
    if omega is not None:
        rot = _core.rotational_rate_of_change(
            np.ascontiguousarray(rec.layout.positions, dtype=np.float64),
            np.ascontiguousarray(rec.layout.directions, dtype=np.float64),
            np.ascontiguousarray(omega, dtype=np.float64),
            np.ascontiguousarray(omega_dot, dtype=np.float64),
        )
        if rot.shape != y.shape:
            raise GfimuError(
                f"omega and omega_dot must have one row per record ({rec.n}), got {rot.shape[0]}"
            )
        y += a[:, clock] * rot  # y(t - a) + a d . d/dt (W^2 r)
    ok = np.asarray(np.isfinite(y).all(axis=1), dtype=bool)
    out = _core.clock_at_record_time(
        np.ascontiguousarray(rec.t),
        np.ascontiguousarray(np.nan_to_num(y)),
        ok,
        _rigid_model(rec),
        np.ascontiguousarray(rec.layout.directions, dtype=np.float64),
        clock,
        0,
        0.0,
        a,
    )
    out[~ok] = y[~ok]  # as they are, NaN included
    return out


def _enough(records: int, what: str) -> None:
    if records < MIN_RECORDS:
        raise GfimuError(
            f"rec: too little motion to find when each chip samples: {records} usable records of the "
            f"{what}s (at least {MIN_RECORDS}, in motion, none saturated)"
        )


def _checked(fit: ClockFit) -> ClockFit:
    explained = 1.0 - fit.residual / fit.residual_without if fit.residual_without > 0 else 0.0
    if not explained >= MIN_EXPLAINED:
        raise GfimuError(
            f"rec: the chips' sample ages explain {100 * explained:.0f} % of the {fit.source}' residual "
            f"(at least {100 * MIN_EXPLAINED:.0f} %): too little motion to find them"
        )
    return fit


def residuals(
    rec: ArrayRecording,
    ages: np.ndarray | None,
    *,
    sensor: str = "accel",
    span: tuple[int, int] | None = None,
) -> tuple[float, float]:
    """Residual RMS per channel with the given ages ``(n, K)`` and without them.

    ``sensor="accel"``: the accelerometers' residual of a free rigid-body fit per record (12
    unknowns; with ages 3 more, the rate of change of the specific force), per degree of
    freedom; ``"gyro"``: the gyros' disagreement per channel (the common rate removed; with
    ages the angular acceleration fitted too). Over the records in ``span`` where nothing is
    saturated.
    """
    if sensor not in ("accel", "gyro"):
        raise GfimuError(f"sensor must be 'accel' or 'gyro', got {sensor!r}")
    ok = _motion(rec, span, gyros=sensor == "gyro")
    if sensor == "accel":
        y, common, dirs, clock, ridge = (
            rec.accel,
            _rigid_model(rec),
            rec.layout.directions,
            _clocks(rec, "accel"),
            0.0,
        )
        dof_without, dof_with = y.shape[1] - 12, y.shape[1] - 15
    else:
        if rec.gyro is None:
            raise GfimuError("rec: the recording has no gyros")
        y, common, dirs, clock, ridge = (
            rec.gyro,
            np.asarray(rec.gyro_directions),
            np.asarray(rec.gyro_directions),
            _clocks(rec, "gyro"),
            _GYRO_RIDGE,
        )
        dof_without, dof_with = y.shape[1] - 3, y.shape[1] - 6
    k = int(clock.max()) + 1
    a = np.full((rec.n, k), 0.5e-3) if ages is None else np.ascontiguousarray(ages, dtype=np.float64)
    with_, without = _core.clock_residuals(
        np.ascontiguousarray(rec.t),
        np.ascontiguousarray(np.nan_to_num(y)),
        ok,
        np.ascontiguousarray(common, dtype=np.float64),
        np.ascontiguousarray(dirs, dtype=np.float64),
        clock,
        0,
        ridge,
        a,
    )
    return float(np.sqrt(with_ / dof_with)), float(np.sqrt(without / dof_without))
