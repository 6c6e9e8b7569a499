"""Maximum-likelihood snapshot estimation of ``(w, wdot, f)`` (Gauss-Newton, in the Rust core).

Each sample is solved on its own: the model is linear in ``wdot`` and ``f``, which are eliminated
exactly, leaving a three-parameter Gauss-Newton problem in ``w`` on the algebraic equations
(plus the gyros); ``wdot`` and ``f`` then follow from the differential equations. Because
``q(w) = q(-w)``, a GF-IMU cannot tell ``w`` from ``-w`` in one sample: ``omega_prior`` (e.g. the
previous estimate or a coarse known spin direction) starts the search and picks the sign.
The estimate reaches the Cramér-Rao bound (:func:`gfimu.crb`) at moderate and high rates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gfimu import _core, _display
from gfimu._arrays import as_float_array, as_layout, as_samples, named_as_passed, shown
from gfimu._core import GfimuError
from gfimu._deprecation import legacy_arguments
from gfimu.cramer_rao import _SD_RENAMED, accel_sds, gyro_sds
from gfimu.layout import Layout
from gfimu.model import canonical_gyro_axes

__all__ = ["MLEstimate", "estimate_ml"]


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
    converged : (n,) ndarray of bool
        Whether Gauss-Newton met its step tolerance.
    iterations : (n,) ndarray of int
    """

    omega: np.ndarray
    omega_dot: np.ndarray
    f: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray

    def __repr__(self) -> str:
        return f"MLEstimate(n={int(self.omega.shape[0])}, converged={int(np.count_nonzero(self.converged))})"

    def __str__(self) -> str:
        n = int(self.omega.shape[0])
        it = np.asarray(self.iterations)
        return (
            f"maximum-likelihood estimates of {n} samples: {int(np.count_nonzero(self.converged))} converged, "
            f"median {_display.num(np.median(it) if n else 0)} Gauss-Newton iterations\n"
            "  omega (n, 3) rad/s, omega_dot (n, 3) rad/s^2, f (n, 3) m/s^2"
        )


@legacy_arguments(
    old_order=("layout", "y", "omega_prior", "accel_sigma", "gyro_axes", "gyro", "gyro_sigma"),
    renamed=_SD_RENAMED,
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
) -> MLEstimate:
    """Maximum-likelihood estimate of ``(w, wdot, f)`` from each sample of ``y``.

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
        Gyro outputs, rad/s, one column per axis of ``gyro_axes`` in its order; required with gyros.
    gyro_axes : str, default ""
        Axes with a gyro.
    gyro_sd : float or sequence, optional
        Gyro noise sd per axis, rad/s; required with gyros.

    Returns
    -------
    MLEstimate

    Raises
    ------
    GfimuError
        For wrong shapes, non-finite data, non-positive sds, and layouts whose algebraic
        equations and gyros cannot determine every rate axis (see :func:`gfimu.analyze`).
    """
    layout = as_layout(layout)
    canon = canonical_gyro_axes(gyro_axes)
    yy, _ = as_samples(y, layout.n)
    n = yy.shape[0]
    if n == 0:
        raise GfimuError(f"y has no samples: shape {yy.shape}")
    if not np.all(np.isfinite(yy)):
        bad = np.argwhere(~np.isfinite(yy))[0]
        raise GfimuError(f"y must be finite; y[{bad[0]}, {bad[1]}] = {yy[bad[0], bad[1]]}")
    prior = as_float_array(omega_prior, "omega_prior")
    if prior.shape == (3,):
        prior = np.broadcast_to(prior, (n, 3))
    if prior.shape != (n, 3):
        raise GfimuError(f"omega_prior must have shape (3,) or ({n}, 3), got {prior.shape}")
    if not np.all(np.isfinite(prior)):
        raise GfimuError("omega_prior must be finite (rad/s)")
    order = gyro_axes.lower()
    g3 = np.zeros((n, 3))
    if canon:
        if gyro is None:
            raise GfimuError(f"gyro (the gyro outputs, rad/s) is required with gyro_axes={shown(gyro_axes)}")
        gm = as_float_array(gyro, "gyro")
        if gm.ndim == 1:
            gm = gm[None, :]
        if gm.shape != (n, len(order)):
            raise GfimuError(
                f"gyro must have shape ({n}, {len(order)}) (one column per axis of {shown(gyro_axes)}), got {gm.shape}"
            )
        if not np.all(np.isfinite(gm)):
            raise GfimuError("gyro must be finite (rad/s)")
        for j, axis in enumerate(order):
            g3[:, "xyz".index(axis)] = gm[:, j]
    elif gyro is not None:
        raise GfimuError("gyro was given but gyro_axes is empty; name the gyro axes")
    sd = accel_sds(accel_sd, layout.n)
    gs = gyro_sds(order, gyro_sd)
    with named_as_passed(**_SD_RENAMED):
        r = _core.estimate_ml(
            layout.positions, layout.directions, yy, np.ascontiguousarray(prior), sd, canon, g3, gs
        )
    return MLEstimate(
        omega=r.omega,
        omega_dot=r.omega_dot,
        f=r.f,
        converged=r.converged,
        iterations=r.iterations.astype(np.int64),
    )
