"""Cramér-Rao bound of snapshot estimates of the angular rate, angular acceleration and force.

For one sample of the accelerometers (white Gaussian noise of sd ``accel_sd`` m/s^2 per sensor)
and optional gyros (sd ``gyro_sd`` rad/s), the Fisher information of ``theta = (w, wdot, f)``
is ``I = J^T R^-1 J`` with the Jacobian rows (from ``y = d.(f + wdot x r + w x (w x r))``)::

    dy/dw = (w.d) r + (w.r) d - 2 (r.d) w,    dy/dwdot = r x d,    dy/df = d

plus ``1/gyro_sd^2`` on the diagonal of each gyro axis (Skog et al. 2016). Any unbiased
snapshot estimator has covariance at least ``I^-1``. Without gyros the rate is not estimable at
``w = 0`` (its bound is ``inf``); in general a parameter whose information is degenerate gets
``inf``. :func:`gfimu.estimate_ml` reaches the bound at moderate and high rates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gfimu import _core, _display
from gfimu._arrays import as_each, as_float_array, as_layout, as_real, named_as_passed, shown
from gfimu._core import GfimuError
from gfimu._deprecation import SD_RENAMED, legacy_arguments, renamed_property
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
    omega_std : (3,) ndarray
        Bound on the standard deviation of ``w``, rad/s (``inf`` where not estimable).
    omega_dot_std : (3,) ndarray
        Of ``wdot``, rad/s^2.
    f_std : (3,) ndarray
        Of ``f``, m/s^2.
    covariance : (9, 9) ndarray
        The bound in the order of :data:`PARAMETERS`; rows/columns of non-estimable parameters
        hold ``inf`` on the diagonal and ``nan`` elsewhere.
    estimable : (9,) ndarray of bool
    omega : (3,) ndarray
        The rate the bound was computed at, rad/s.
    """

    omega_std: np.ndarray
    omega_dot_std: np.ndarray
    f_std: np.ndarray
    covariance: np.ndarray
    estimable: np.ndarray
    omega: np.ndarray

    omega_sd = renamed_property("omega_std", "omega_sd")
    omega_dot_sd = renamed_property("omega_dot_std", "omega_dot_sd")
    f_sd = renamed_property("f_std", "f_sd")

    def __repr__(self) -> str:
        shape = np.asarray(self.omega).shape
        at = f"omega={_display.vec(self.omega)}" if len(shape) == 1 else f"{shape[0]} rates"
        return f"CramerRaoBound({at}, omega_std={_display.vec(np.ravel(self.omega_std)[:3])}{'' if len(shape) == 1 else ', ...'})"

    def __str__(self) -> str:
        w = np.atleast_2d(np.asarray(self.omega))
        sd = [np.atleast_2d(np.asarray(a)) for a in (self.omega_std, self.omega_dot_std, self.f_std)]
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


#: Noise sds accepted (as the Kalman filter's): their information 1/sd^2 stays finite and
#: normal against the layout's coefficients.
SD_RANGE = (1e-100, 1e100)
_SD_WHY = "the information 1/sd^2 must stay finite"


def gyro_sds(gyro_axes: str, gyro_sd: object, name: str = "gyro_sd") -> np.ndarray:
    """(3,) per-axis gyro noise from a scalar or one value per named axis (in ``gyro_axes`` order)."""
    out = np.zeros(3)
    if not gyro_axes:
        return out
    if gyro_sd is None:
        raise GfimuError(f"{name} is required with gyro_axes={shown(gyro_axes)} (the gyro noise sd, rad/s)")
    sd = as_each(gyro_sd, len(gyro_axes), name, of="gyro axis", unit="rad/s", bounds=SD_RANGE, why=_SD_WHY)
    for axis, s in zip(gyro_axes.lower(), sd, strict=True):
        out["xyz".index(axis)] = s
    return out


def gyro_range_of(gyro_range: object) -> float:
    """The gyro range (rad/s): positive, ``inf`` for gyros that never saturate."""
    rng = as_real(gyro_range, "gyro_range")
    if not rng > 0:
        raise GfimuError(f"gyro_range must be positive (rad/s; inf for no saturation), got {rng}")
    return rng


def accel_sds(accel_sd: object, n: int) -> np.ndarray:
    """(n,) accelerometer noise sds: one value, or one per sensor, each in :data:`SD_RANGE`."""
    return as_each(accel_sd, n, "accel_sd", unit="m/s^2", bounds=SD_RANGE, why=_SD_WHY)


@legacy_arguments(old_order=("layout", "omega", "accel_sigma", "gyro_axes", "gyro_sigma"), renamed=SD_RENAMED)
def crb(
    layout: Layout,
    omega: object,
    accel_sd: object,
    *,
    gyro_axes: str = "",
    gyro_sd: object = None,
    gyro_range: float = math.inf,
) -> CramerRaoBound:
    """Cramér-Rao bound of a snapshot estimate of ``(w, wdot, f)`` at the rate ``omega``.

    Parameters
    ----------
    layout : Layout
    omega : (3,) or (M, 3) array_like
        Angular rate(s), rad/s (the bound does not depend on ``wdot`` or ``f``).
    accel_sd : float or (N,) array_like
        Accelerometer noise standard deviation per sample, m/s^2 (one for all, or per sensor).
    gyro_axes : str, default ""
        Axes with a gyro.
    gyro_sd : float or sequence, optional
        Noise std of the gyro on each named axis (rad/s), required with gyros: one number for
        all, or one per axis in the order of ``gyro_axes``.
    gyro_range : float, default inf
        Gyro range, rad/s: at a rate whose component on a gyro axis has ``|w_i| >= gyro_range``
        that gyro is saturated and gives no information, so the bound there is the one without it.

    Returns
    -------
    CramerRaoBound

    Raises
    ------
    GfimuError
        For NaN/inf ``omega``, non-positive sds, wrong shapes.

    Examples
    --------
    >>> import gfimu
    >>> b = gfimu.crb(gfimu.presets.get("edwan2011", l=0.1), [0, 0, 10], accel_sd=0.01)
    >>> bool(b.omega_std[2] < b.omega_std[0])
    True
    """
    layout = as_layout(layout)
    g = canonical_gyro_axes(gyro_axes)
    w = as_float_array(omega, "omega")
    if w.shape not in ((3,),) and not (w.ndim == 2 and w.shape[1] == 3 and w.shape[0] > 0):
        raise GfimuError(f"omega must have shape (3,) or (M, 3), got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise GfimuError("omega must be finite (rad/s); it contains NaN or inf")
    sd = accel_sds(accel_sd, layout.n)
    gs = gyro_sds(gyro_axes.lower() if isinstance(gyro_axes, str) else g, gyro_sd)
    with named_as_passed(**SD_RENAMED):
        r = _core.cramer_rao(layout.positions, layout.directions, w, sd, g, gs, gyro_range_of(gyro_range))
    cov, est = r.covariance, r.estimable
    if w.ndim == 1:
        cov, est = cov[0], est[0]
    std = np.sqrt(np.clip(np.diagonal(cov, axis1=-2, axis2=-1), 0.0, None))
    return CramerRaoBound(
        omega_std=std[..., 0:3],
        omega_dot_std=std[..., 3:6],
        f_std=std[..., 6:9],
        covariance=cov,
        estimable=est,
        omega=w.copy(),
    )
