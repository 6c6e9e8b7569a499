"""Cramér-Rao bound of snapshot estimates of the angular rate, angular acceleration and force.

For one sample of the accelerometers (white Gaussian noise, ``accel_sigma`` m/s^2 per sensor)
and optional gyros (``gyro_sigma`` rad/s), the Fisher information of ``theta = (w, wdot, f)``
is ``I = J^T R^-1 J`` with the Jacobian rows (from ``y = d.(f + wdot x r + w x (w x r))``)::

    dy/dw = (w.d) r + (w.r) d - 2 (r.d) w,    dy/dwdot = r x d,    dy/df = d

plus ``1/gyro_sigma^2`` on the diagonal of each gyro axis (Skog et al. 2016). Any unbiased
snapshot estimator has covariance at least ``I^-1``. Without gyros the rate is not estimable at
``w = 0`` (its bound is ``inf``); in general a parameter whose information is degenerate gets
``inf``. :func:`gfimu.estimate_ml` reaches the bound at moderate and high rates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gfimu import _core, _display
from gfimu._arrays import as_float_array, shown
from gfimu._core import GfimuError
from gfimu.layout import Layout
from gfimu.model import canonical_gyro_axes

__all__ = ["PARAMETERS", "CramerRaoBound", "crb"]

#: The nine parameters, in the order of :attr:`CramerRaoBound.covariance`.
PARAMETERS: tuple[str, ...] = tuple(_core.CRB_PARAMETERS)


@dataclass(frozen=True)
class CramerRaoBound:
    """Cramér-Rao bound at one rate (arrays gain a leading axis M for an (M, 3) ``omega``).

    Attributes
    ----------
    omega_sd : (3,) ndarray
        Bound on the standard deviation of ``w``, rad/s (``inf`` where not estimable).
    omega_dot_sd : (3,) ndarray
        Of ``wdot``, rad/s^2.
    f_sd : (3,) ndarray
        Of ``f``, m/s^2.
    covariance : (9, 9) ndarray
        The bound in the order of :data:`PARAMETERS`; rows/columns of non-estimable parameters
        hold ``inf`` on the diagonal and ``nan`` elsewhere.
    estimable : (9,) ndarray of bool
    omega : (3,) ndarray
        The rate the bound was computed at, rad/s.
    """

    omega_sd: np.ndarray
    omega_dot_sd: np.ndarray
    f_sd: np.ndarray
    covariance: np.ndarray
    estimable: np.ndarray
    omega: np.ndarray

    def __repr__(self) -> str:
        shape = np.asarray(self.omega).shape
        at = f"omega={_display.vec(self.omega)}" if len(shape) == 1 else f"{shape[0]} rates"
        return f"CramerRaoBound({at}, omega_sd={_display.vec(np.ravel(self.omega_sd)[:3])}{'' if len(shape) == 1 else ', ...'})"

    def __str__(self) -> str:
        w = np.atleast_2d(np.asarray(self.omega))
        sd = [np.atleast_2d(np.asarray(a)) for a in (self.omega_sd, self.omega_dot_sd, self.f_sd)]
        lines = []
        for k in range(min(w.shape[0], 5)):
            rows = [
                [name, *(_display.num(v, 3) for v in a[k]), unit]
                for name, a, unit in zip(
                    ("omega", "omega_dot", "f"), sd, ("rad/s", "rad/s^2", "m/s^2"), strict=True
                )
            ]
            lines.append(f"Cramér-Rao bound on the std at omega = {_display.vec(w[k], 'rad/s')}:")
            lines.append(_display.table(["", "x", "y", "z", "unit"], rows, left=(0, -1)))
        if w.shape[0] > 5:
            lines.append(f"... and {w.shape[0] - 5} more rates")
        return "\n".join(lines)


#: Noise sds accepted (as the Kalman filter's): their information 1/sigma^2 stays finite and
#: normal against the layout's coefficients.
SIGMA_RANGE = (1e-100, 1e100)


def gyro_sigmas(gyro_axes: str, gyro_sigma: object, name: str = "gyro_sigma") -> np.ndarray:
    """(3,) per-axis gyro noise from a scalar or one value per named axis (in ``gyro_axes`` order)."""
    out = np.zeros(3)
    if not gyro_axes:
        return out
    if gyro_sigma is None:
        raise GfimuError(f"{name} is required with gyro_axes={shown(gyro_axes)} (the gyro noise std, rad/s)")
    sig = as_float_array(gyro_sigma, name)
    if sig.ndim == 0:
        sig = np.full(len(gyro_axes), float(sig))
    if sig.shape != (len(gyro_axes),):
        raise GfimuError(
            f"{name} must be one number or one per gyro axis ({len(gyro_axes)} for {shown(gyro_axes)}), "
            f"got shape {sig.shape}"
        )
    for axis, s in zip(gyro_axes.lower(), sig, strict=True):
        if not (np.isfinite(s) and SIGMA_RANGE[0] <= s <= SIGMA_RANGE[1]):
            raise GfimuError(
                f"{name} must be between {SIGMA_RANGE[0]:g} and {SIGMA_RANGE[1]:g} rad/s, got {shown(s)} for axis {axis}"
            )
        out["xyz".index(axis)] = s
    return out


def accel_sigmas(accel_sigma: object, n: int) -> np.ndarray:
    """One value, or one per sensor, each positive and finite."""
    sig = np.atleast_1d(as_float_array(accel_sigma, "accel_sigma"))
    if sig.ndim != 1 or sig.shape[0] not in (1, n):
        raise GfimuError(f"accel_sigma must be one number or one per sensor ({n}), got shape {sig.shape}")
    if not np.all(np.isfinite(sig) & (sig > 0)):
        raise GfimuError(f"accel_sigma must be positive and finite (m/s^2), got {shown(sig.tolist())}")
    if not np.all((sig >= SIGMA_RANGE[0]) & (sig <= SIGMA_RANGE[1])):
        raise GfimuError(
            f"accel_sigma must be between {SIGMA_RANGE[0]:g} and {SIGMA_RANGE[1]:g} m/s^2 (the information "
            f"1/sigma^2 must stay finite), got {shown(sig.tolist())}"
        )
    return sig


def crb(
    layout: Layout,
    omega: object,
    accel_sigma: object,
    gyro_axes: str = "",
    gyro_sigma: object = None,
) -> CramerRaoBound:
    """Cramér-Rao bound of a snapshot estimate of ``(w, wdot, f)`` at the rate ``omega``.

    Parameters
    ----------
    layout : Layout
    omega : (3,) or (M, 3) array_like
        Angular rate(s), rad/s (the bound does not depend on ``wdot`` or ``f``).
    accel_sigma : float or (N,) array_like
        Accelerometer noise standard deviation per sample, m/s^2 (one for all, or per sensor).
    gyro_axes : str, default ""
        Axes with a gyro.
    gyro_sigma : float or sequence, optional
        Noise std of the gyro on each named axis (rad/s), required with gyros: one number for
        all, or one per axis in the order of ``gyro_axes``.

    Returns
    -------
    CramerRaoBound

    Raises
    ------
    GfimuError
        For NaN/inf ``omega``, non-positive sigmas, wrong shapes.

    Examples
    --------
    >>> import gfimu
    >>> b = gfimu.crb(gfimu.presets.get("edwan2011", l=0.1), [0, 0, 10], accel_sigma=0.01)
    >>> bool(b.omega_sd[2] < b.omega_sd[0])
    True
    """
    if not isinstance(layout, Layout):
        raise GfimuError(f"layout must be a gfimu.Layout, got {type(layout).__name__}")
    g = canonical_gyro_axes(gyro_axes)
    w = as_float_array(omega, "omega")
    if w.shape not in ((3,),) and not (w.ndim == 2 and w.shape[1] == 3 and w.shape[0] > 0):
        raise GfimuError(f"omega must have shape (3,) or (M, 3), got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise GfimuError("omega must be finite (rad/s); it contains NaN or inf")
    sig = accel_sigmas(accel_sigma, layout.n)
    gs = gyro_sigmas(gyro_axes.lower() if isinstance(gyro_axes, str) else g, gyro_sigma)
    r = _core.cramer_rao(layout.positions, layout.directions, w, sig, g, gs)
    cov, est = r.covariance, r.estimable
    if w.ndim == 1:
        cov, est = cov[0], est[0]
    sd = np.sqrt(np.clip(np.diagonal(cov, axis1=-2, axis2=-1), 0.0, None))
    return CramerRaoBound(
        omega_sd=sd[..., 0:3],
        omega_dot_sd=sd[..., 3:6],
        f_sd=sd[..., 6:9],
        covariance=cov,
        estimable=est,
        omega=w.copy(),
    )
