"""Maximum-likelihood snapshot estimation of ``(w, wdot, f)`` (Gauss-Newton, in the Rust core).

Each sample is solved on its own: the model is linear in ``wdot`` and ``f``, which are eliminated
exactly, leaving a three-parameter Gauss-Newton problem in ``w`` on the algebraic equations
(plus the gyros); ``wdot`` and ``f`` then follow from the differential equations. Because
``q(w) = q(-w)``, a GF-IMU cannot tell ``w`` from ``-w`` in one sample: ``omega_prior`` (e.g. the
previous estimate or a coarse known spin direction) starts the search and picks the sign.
The estimate reaches the Cramér-Rao bound (:func:`gfimu.crb`) at moderate and high rates.

:class:`MlEstimator` is built once per layout (the projections of Eqs. (12)-(14) and the sign
patterns of the unseen cross products) and estimates any number of samples; a gyro reading that
is NaN (missing) or at or beyond ``gyro_range`` (saturated) gives no information in its sample.
:func:`estimate_ml` is the one-call form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gfimu import _core, _display
from gfimu._arrays import (
    as_bool,
    as_float_array,
    as_int,
    as_layout,
    as_positive,
    as_samples,
    named_as_passed,
    shown,
)
from gfimu._core import GfimuError
from gfimu._deprecation import SD_RENAMED, legacy_arguments
from gfimu.cramer_rao import accel_sds, gyro_range_of, gyro_sds
from gfimu.layout import Layout
from gfimu.model import canonical_gyro_axes

__all__ = ["MLEstimate", "MlEstimator", "estimate_ml"]


@dataclass(frozen=True)
class MLEstimate:
    """ML snapshot estimates of n samples.

    Attributes
    ----------
    omega : (n, 3) ndarray
        Angular rate, rad/s.
    omega_dot : (n, 3) ndarray
        Angular acceleration, rad/s^2 (minimum-norm where the layout does not determine it).
    f : (n, 3) ndarray
        Specific force at the origin, m/s^2 (minimum-norm where not determined).
    f_dot : (n, 3) ndarray
        Rate of change of the specific force, m/s^3, fitted with sample ages (zero without
        them or when every age of the sample is equal).
    converged : (n,) ndarray of bool
        Whether Gauss-Newton met its step tolerance.
    iterations : (n,) ndarray of int
    determined : (n,) ndarray of bool
        Whether the accelerometers and the gyros that read determine every rate axis in that
        sample (a gyro-reduced layout whose gyro is missing or saturated may not).
    gyros_used : (n, 3) ndarray of bool
        Per sample and axis x, y, z, whether its gyro read (a gyro axis, finite, below the range).
    """

    omega: np.ndarray
    omega_dot: np.ndarray
    f: np.ndarray
    f_dot: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    determined: np.ndarray
    gyros_used: np.ndarray

    def __repr__(self) -> str:
        return f"MLEstimate(n={int(self.omega.shape[0])}, converged={int(np.count_nonzero(self.converged))})"

    def __str__(self) -> str:
        n = int(self.omega.shape[0])
        it = np.asarray(self.iterations)
        lines = [
            f"maximum-likelihood estimates of {n} samples: {int(np.count_nonzero(self.converged))} converged, "
            f"median {_display.num(np.median(it) if n else 0)} Gauss-Newton iterations",
            "  omega (n, 3) rad/s, omega_dot (n, 3) rad/s^2, f (n, 3) m/s^2",
        ]
        undetermined = n - int(np.count_nonzero(self.determined))
        if undetermined:
            lines.append(f"  {undetermined} samples not determined (a gyro the layout needs did not read)")
        return "\n".join(lines)


class MlEstimator:
    """The maximum-likelihood snapshot estimator of one layout, built once and reused.

    Parameters
    ----------
    layout : Layout
    accel_sd : float or (N,) array_like
        Accelerometer noise sd per sample, m/s^2.
    gyro_axes : str, default ""
        Axes with a gyro.
    gyro_sd : float or sequence, optional
        Gyro noise sd per axis, rad/s; required with gyros.
    gyro_range : float, default inf
        Gyro range, rad/s: a reading with ``|g| >= gyro_range`` is saturated and not used.
    max_iterations : int, default 100
        Largest number of Gauss-Newton iterations per start.
    tol : float, default 1e-12
        Convergence: a step ``|dw| <= tol (1 + |w|)``.

    Raises
    ------
    GfimuError
        For non-positive sds, options out of range, and layouts whose algebraic equations and
        gyros cannot determine every rate axis (see :func:`gfimu.analyze`).

    Examples
    --------
    >>> import numpy as np, gfimu
    >>> lay = gfimu.presets.get("edwan2011", l=0.1)
    >>> est = gfimu.MlEstimator(lay, accel_sd=0.01)
    >>> w, f = np.array([0.0, 0.0, 10.0]), np.array([0.0, 0.0, -9.8])
    >>> y = np.sum(lay.directions * (f + np.cross(w, np.cross(w, lay.positions))), axis=1)  # Eq. (1)
    >>> np.round(est.estimate(y, omega_prior=[0, 0, 1]).omega, 6)
    array([[ 0.,  0., 10.]])
    """

    def __init__(
        self,
        layout: Layout,
        accel_sd: object,
        *,
        gyro_axes: str = "",
        gyro_sd: object = None,
        gyro_range: float = math.inf,
        max_iterations: int = 100,
        tol: float = 1e-12,
    ) -> None:
        self._layout = as_layout(layout)
        canon = canonical_gyro_axes(gyro_axes)  # checks that it is a string of axes
        self._gyro_axes = canon
        self._gyro_order = gyro_axes.lower()
        sd = accel_sds(accel_sd, self._layout.n)
        gs = gyro_sds(self._gyro_order, gyro_sd)
        rng = gyro_range_of(gyro_range)
        iters = as_int(max_iterations, "max_iterations", minimum=1, maximum=2**32 - 1)
        step = as_positive(tol, "tol")
        # The validated arguments: how the estimator is pickled and copied.
        self._arguments = dict(
            layout=self._layout,
            accel_sd=sd,
            gyro_axes=gyro_axes,
            gyro_sd=np.array([gs["xyz".index(a)] for a in self._gyro_order]) if canon else None,
            gyro_range=rng,
            max_iterations=iters,
            tol=step,
        )
        with named_as_passed(**SD_RENAMED):
            self._core = _core.MlEstimator(
                self._layout.positions, self._layout.directions, sd, canon, gs, iters, step, rng
            )

    def __getstate__(self) -> dict[str, object]:
        # Pickled and copied as its arguments: the estimator is built again from them.
        return dict(self._arguments)

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__init__(**state)  # type: ignore[misc]

    @property
    def layout(self) -> Layout:
        """The layout."""
        return self._layout

    @property
    def gyro_axes(self) -> str:
        """The axes with a gyro (canonical order)."""
        return self._gyro_axes

    def __repr__(self) -> str:
        gyro = f", gyro_axes={self._gyro_axes!r}" if self._gyro_axes else ""
        return f"MlEstimator({self._layout.n} sensors{gyro})"

    def estimate(
        self,
        y: object,
        omega_prior: object,
        gyro: object = None,
        *,
        carry_sign: bool = False,
        ages: object = None,
        clock: object = None,
    ) -> MLEstimate:
        """The ML estimate of ``(w, wdot, f)`` from each sample of ``y``.

        With ``ages`` each accelerometer is taken as sampled that long before the record time
        (a chip on its own clock, :mod:`gfimu.timing`): to first order a sensor of age ``a``
        reads ``y_k(t - a) = y_k(t) - a d_k . (fdot + d/dt[(Wdot + W^2) r_k])`` (Eqs. (1)-(2)
        differentiated). The rate of change of the specific force ``fdot`` is three more linear
        unknowns, eliminated with ``wdot`` and ``f`` (returned as ``f_dot``); the centripetal
        term's rate of change is taken at a first estimate and the sample solved again from it,
        as :func:`gfimu.timing.at_record_time` moves it. The estimate is of the record time; the
        tangential term's rate of change (``wddot``) and the second order are left out. Every
        age zero gives the estimate without ages exactly.

        Parameters
        ----------
        y : (n, N) or (N,) array_like
            Accelerometer outputs, m/s^2, one column per sensor of the layout.
        omega_prior : (3,) or (n, 3) array_like
            Prior angular rate, rad/s: the starting point, and the sign among equally likely
            solutions (``w`` and ``-w`` without gyros).
        gyro : (n, G) or (G,) array_like, optional
            Gyro outputs, rad/s, one column per axis of ``gyro_axes`` in its order; required with
            gyros. NaN marks a missing reading.
        carry_sign : bool, default False
            Each sample after the first starts from the previous estimate (``omega_prior`` is
            then one rate, for the first sample): the sign of a gyro-free array is carried
            through the motion.
        ages : (n, N) or (n, K) array_like, optional
            Sample age of each sensor (``(n, N)``), or of each clock (``(n, K)``) with ``clock``,
            s, non-negative; a 1-D array for one sample. E.g. ``rec.sample_age`` with
            ``clock=rec.accel_clock`` of an :class:`gfimu.io.ArrayRecording`.
        clock : (N,) array_like of int, optional
            The clock (column of ``ages``) of each sensor.

        Returns
        -------
        MLEstimate

        Raises
        ------
        GfimuError
            For wrong shapes and non-finite accelerometer outputs or priors (the message names
            the sample), infinite gyro outputs, and ages of another shape, not finite or
            negative, or clock indices outside the columns of ``ages``.
        """
        yy, _ = as_samples(y, self._layout.n)
        n = yy.shape[0]
        if n == 0:
            raise GfimuError(f"y has no samples: shape {yy.shape}")
        carry = as_bool(carry_sign, "carry_sign")
        prior = as_float_array(omega_prior, "omega_prior")
        if carry and prior.shape != (3,):
            raise GfimuError(
                f"omega_prior must have shape (3,) with carry_sign (the first sample's), got {prior.shape}"
            )
        if prior.shape not in ((3,), (n, 3)):
            raise GfimuError(f"omega_prior must have shape (3,) or ({n}, 3), got {prior.shape}")
        if not carry and prior.shape == (3,):
            prior = np.broadcast_to(prior, (n, 3))
        age_table, clocks = self._ages(ages, clock, n)
        with named_as_passed(**SD_RENAMED):
            r = self._core.estimate(
                yy, self._gyro_table(gyro, n), np.ascontiguousarray(prior), carry, age_table, clocks
            )
        return MLEstimate(
            omega=r.omega,
            omega_dot=r.omega_dot,
            f=r.f,
            f_dot=r.f_dot,
            converged=r.converged,
            iterations=r.iterations.astype(np.int64),
            determined=r.determined,
            gyros_used=r.gyros_used,
        )

    def _ages(self, ages: object, clock: object, n: int) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The ages as a contiguous (n, width) table and the clocks as int64 (the core checks
        the rest: finite, non-negative, clock indices in range)."""
        if ages is None:
            if clock is not None:
                raise GfimuError("clock was given without ages (it names each sensor's column of ages)")
            return None, None
        a = as_float_array(ages, "ages")
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2 or a.shape[0] != n:
            raise GfimuError(
                f"ages must have one row per sample ({n}): shape ({n}, N) or ({n}, K), got {a.shape}"
            )
        if clock is None:
            if a.shape[1] != self._layout.n:
                raise GfimuError(
                    f"ages must have one column per sensor ({self._layout.n}) without clock, got {a.shape}"
                )
            return np.ascontiguousarray(a), None
        c = np.asarray(clock)
        if c.shape != (self._layout.n,) or not np.issubdtype(c.dtype, np.integer):
            raise GfimuError(
                f"clock must be {self._layout.n} integers (the clock of each sensor), got {shown(clock)}"
            )
        return np.ascontiguousarray(a), np.ascontiguousarray(c, dtype=np.int64)

    def _gyro_table(self, gyro: object, n: int) -> np.ndarray:
        """The gyro outputs as (n, 3) in axis order x, y, z (NaN where an axis has no gyro)."""
        order = self._gyro_order
        g3 = np.full((n, 3), np.nan)
        if not order:
            if gyro is not None:
                raise GfimuError("gyro was given but gyro_axes is empty; name the gyro axes")
            return g3
        if gyro is None:
            raise GfimuError(f"gyro (the gyro outputs, rad/s) is required with gyro_axes={shown(order)}")
        gm = as_float_array(gyro, "gyro")
        if gm.ndim == 1:
            gm = gm[None, :]
        if gm.shape != (n, len(order)):
            raise GfimuError(
                f"gyro must have shape ({n}, {len(order)}) (one column per axis of {shown(order)}), got {gm.shape}"
            )
        if np.any(np.isinf(gm)):
            raise GfimuError("gyro must be finite or NaN (a missing reading), rad/s; it contains inf")
        for j, axis in enumerate(order):
            g3[:, "xyz".index(axis)] = gm[:, j]
        return g3


@legacy_arguments(
    old_order=("layout", "y", "omega_prior", "accel_sigma", "gyro_axes", "gyro", "gyro_sigma"),
    renamed=SD_RENAMED,
)
def estimate_ml(
    layout: Layout,
    y: object,
    omega_prior: object,
    accel_sd: object,
    gyro: object = None,
    *,
    gyro_axes: str = "",
    gyro_sd: object = None,
    gyro_range: float = math.inf,
    ages: object = None,
    clock: object = None,
) -> MLEstimate:
    """Maximum-likelihood estimate of ``(w, wdot, f)`` from each sample of ``y``:
    ``MlEstimator(layout, accel_sd, ...).estimate(y, omega_prior, gyro, ages=..., clock=...)``.

    Parameters
    ----------
    layout : Layout
    y : (n, N) or (N,) array_like
        Accelerometer outputs, m/s^2, one column per sensor of ``layout``.
    omega_prior : (3,) or (n, 3) array_like
        Prior angular rate, rad/s: the starting point, and the sign among equally likely
        solutions (``w`` and ``-w`` without gyros).
    accel_sd : float or (N,) array_like
        Accelerometer noise sd per sample, m/s^2.
    gyro : (n, G) or (G,) array_like, optional
        Gyro outputs, rad/s, one column per axis of ``gyro_axes`` in its order; required with
        gyros. NaN marks a missing reading.
    gyro_axes : str, default ""
        Axes with a gyro.
    gyro_sd : float or sequence, optional
        Gyro noise sd per axis, rad/s; required with gyros.
    gyro_range : float, default inf
        Gyro range, rad/s: a reading with ``|g| >= gyro_range`` is saturated and not used.
    ages, clock : array_like, optional
        The sensors' sample ages, s (see :meth:`MlEstimator.estimate`).

    Returns
    -------
    MLEstimate

    Raises
    ------
    GfimuError
        For wrong shapes, non-finite data, non-positive sds, bad ages, and layouts whose
        algebraic equations and gyros cannot determine every rate axis (see :func:`gfimu.analyze`).
    """
    est = MlEstimator(layout, accel_sd, gyro_axes=gyro_axes, gyro_sd=gyro_sd, gyro_range=gyro_range)
    return est.estimate(y, omega_prior, gyro, ages=ages, clock=clock)
