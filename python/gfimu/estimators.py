"""Snapshot estimators, batch over numpy arrays, run in the Rust core.

* :func:`estimate_ls` — least squares of the 12 variables per sample (``y = H x``, the paper's
  Eqs. 73-76): the minimum-norm solution ``pinv(H) y`` (unweighted, as in the paper's Table 4, or
  weighted by ``weight_sd``). With gyros on ``gyro_axes`` the known columns of H move to the
  measured side and only the unknown variables (Eqs. 67-70) are estimated. Its error covariance
  for white noise of sd ``accel_sd`` is ``accel_sd^2 pinv(H^T H)``, the covariance behind the
  DOPs (:func:`ls_error_std`).
* :func:`recover_omega_algebraic` — ``omega`` from the estimated quadratic terms (the algebraic
  equations, Eqs. 27 and 37-39): magnitudes from the squares, relative signs from the cross
  products (when identifiable), the global sign from a prior.
* :func:`integrate_differential` — the differential-only baseline: forward-Euler integration of
  ``wdot = S (y - C q(w))`` (the differential equations, Eqs. 25 and 34-36). It drifts and
  diverges with noise.

The equation map in the gfimu-core crate docs lists where each equation is implemented. All take
``y`` as an (n, N) array of accelerometer outputs (m/s^2) in the layout's sensor order, release
the GIL, and never modify their inputs.
"""

from __future__ import annotations

import numpy as np

from gfimu import _core
from gfimu._arrays import (
    as_each,
    as_float_array,
    as_int,
    as_layout,
    as_positive,
    as_samples,
    as_vector3,
    contiguous,
    named_as_passed,
    shown,
)
from gfimu._core import GfimuError
from gfimu._deprecation import legacy_arguments
from gfimu.layout import Layout
from gfimu.model import canonical_gyro_axes

__all__ = ["estimate_ls", "integrate_differential", "ls_error_std", "recover_omega_algebraic"]


def _rates(value: object, name: str, n: int, single: bool) -> np.ndarray | None:
    if value is None:
        return None
    arr = as_float_array(value, name)
    if single and arr.ndim == 1:
        arr = arr[None, :]
    if arr.shape != (n, 3):
        raise GfimuError(
            f"{name} must have shape (n, 3) = ({n}, 3), one row per sample of y, got {arr.shape}"
        )
    return contiguous(arr, name)


def _gyro_inputs(
    gyro_axes: str, gyro: object, gyro_dot: object, n: int, single: bool
) -> tuple[str, np.ndarray | None, np.ndarray | None]:
    g = canonical_gyro_axes(gyro_axes)
    if not g and (gyro is not None or gyro_dot is not None):
        raise GfimuError(
            "gyro data is given but gyro_axes is empty: name the axes with gyros, e.g. gyro_axes='yz'"
        )
    if g and gyro is None:
        raise GfimuError(f"gyro_axes={shown(g)} names gyros, so gyro (n, 3) rates in rad/s are needed")
    return g, _rates(gyro, "gyro", n, single), _rates(gyro_dot, "gyro_dot", n, single)


def _weights(weight_sd: object, layout: Layout) -> np.ndarray | None:
    return None if weight_sd is None else as_each(weight_sd, layout.n, "weight_sd", unit="m/s^2")


#: The deprecated keyword of the weights: their own name now, as accel_sd is the noise everywhere.
_WEIGHTS_RENAMED = {"accel_sigma": "weight_sd"}
_WEIGHTS_NOTE = {"accel_sigma": "the sd that weights the least squares; accel_sd names the noise"}


@legacy_arguments(
    old_order=("layout", "y", "gyro_axes", "gyro"), renamed=_WEIGHTS_RENAMED, notes=_WEIGHTS_NOTE
)
def estimate_ls(
    layout: Layout,
    y: object,
    gyro: object = None,
    gyro_dot: object = None,
    *,
    gyro_axes: str = "",
    weight_sd: object = None,
    threads: int | None = None,
) -> np.ndarray:
    """Snapshot least-squares estimate of the 12 variables at every sample.

    Parameters
    ----------
    layout : Layout
    y : (n, N) array_like
        Accelerometer outputs, m/s^2 (an (N,) array is one sample).
    gyro : (n, 3) array_like, optional
        Gyro rates, rad/s (required with ``gyro_axes``; only those columns are read).
    gyro_dot : (n, 3) array_like, optional
        Angular acceleration of the gyro axes, rad/s^2, needed only when a gyro axis' ``wdot``
        column of H is not zero (e.g. ``numpy.gradient(gyro, 1 / fs, axis=0)``).
    gyro_axes : str, default ""
        Axes with gyros (GR-IMU): their variables are known and move to the measured side.
    weight_sd : float or (N,) array_like, optional
        The weights of weighted least squares, as a noise sd per sensor (m/s^2): sensor k weighs
        ``1 / weight_sd[k]**2`` (only the ratios matter). Unweighted ``pinv(H)`` without.
    threads : int, optional
        Threads for large batches (each takes a contiguous block of at least 16,384 samples);
        default one per CPU, like numpy's BLAS. The result does not depend on it (bit for bit).

    Returns
    -------
    (n, 12) ndarray
        Estimates in :data:`gfimu.VARIABLES` order: the minimum-norm solution, so variables the
        layout cannot separate share their combination and zero columns give 0. With gyros the
        known variables are filled from them (products of gyro rates, ``gyro_dot``), NaN where
        they cannot be. A sample with NaN in ``y`` gives NaN for that sample only.

    Examples
    --------
    >>> import numpy as np, gfimu
    >>> lay = gfimu.presets.get("edwan2011")
    >>> x = np.array([0.1, 0.2, 0.3, 2.0, -1.0, 0.5, 1.0, 4.0, 0.25, 0.0, 0.0, -9.8])
    >>> np.allclose(gfimu.estimate_ls(lay, lay.h_matrix() @ x), x)
    True
    """
    lay = as_layout(layout)
    arr, single = as_samples(y, lay.n)
    g, gyr, gyr_dot = _gyro_inputs(gyro_axes, gyro, gyro_dot, arr.shape[0], single)
    n_threads = 0 if threads is None else as_int(threads, "threads", minimum=1)
    with named_as_passed(**_WEIGHTS_RENAMED):
        out = _core.estimate_ls(
            lay.positions, lay.directions, arr, g, gyr, gyr_dot, _weights(weight_sd, lay), n_threads
        )
    return out[0] if single else out


@legacy_arguments(renamed=_WEIGHTS_RENAMED, notes=_WEIGHTS_NOTE)
def ls_error_std(
    layout: Layout, accel_sd: object, *, gyro_axes: str = "", weight_sd: object = None
) -> np.ndarray:
    """Predicted sd of :func:`estimate_ls`'s error for white accelerometer noise.

    ``sqrt(diag(M diag(accel_sd^2) M^T))`` with M the estimator matrix; for equal sd and no
    weighting this is ``accel_sd * sqrt(diag(pinv(H^T H)))``, the per-variable DOP times the noise
    (:attr:`gfimu.Indices.std`).

    Parameters
    ----------
    layout : Layout
    accel_sd : float or (N,) array_like
        Noise sd per sample of each accelerometer, m/s^2 (e.g. ``AccelNoise.white_sd(fs)``).
    gyro_axes : str, default ""
    weight_sd : float or (N,) array_like, optional
        The weights :func:`estimate_ls` uses (default: unweighted).

    Returns
    -------
    (12,) ndarray
        Sd per variable (rad/s^2, rad^2/s^2, m/s^2); NaN for variables known from gyros.
    """
    lay = as_layout(layout)
    g = canonical_gyro_axes(gyro_axes)
    if accel_sd is None:
        raise GfimuError("accel_sd is required: the noise sd per sample of the accelerometers (m/s^2)")
    sd = as_each(accel_sd, lay.n, "accel_sd", unit="m/s^2", zero=True)
    with named_as_passed(**_WEIGHTS_RENAMED):
        info = _core.ls_info(lay.positions, lay.directions, g, _weights(weight_sd, lay), sd)
    assert info.covariance is not None  # asked for with accel_sd
    std = np.sqrt(np.clip(np.diag(info.covariance), 0.0, None))
    known = np.ones(12, dtype=bool)
    known[info.unknowns] = False
    std[known] = np.nan
    return std


@legacy_arguments(
    old_order=("layout", "y", "omega_prior", "gyro_axes", "gyro"),
    renamed=_WEIGHTS_RENAMED,
    notes=_WEIGHTS_NOTE,
)
def recover_omega_algebraic(
    layout: Layout,
    y: object,
    omega_prior: object,
    gyro: object = None,
    gyro_dot: object = None,
    *,
    gyro_axes: str = "",
    weight_sd: object = None,
) -> np.ndarray:
    """Angular rate from the quadratic terms of the snapshot LS estimate (Eqs. 27, 37-39).

    Magnitudes come from the estimated squares ``wi2`` (negative estimates clip to 0), the
    relative signs from the cross products when the layout identifies them (else each axis takes
    its sign from the prior), and the global sign — which ``q(w) = q(-w)`` cannot give — from
    ``omega_prior``.

    Parameters
    ----------
    layout : Layout
        Must identify the squares of the axes without gyro (e.g. Fig. 6, Edwan 2011).
    y : (n, N) array_like
        Accelerometer outputs, m/s^2.
    omega_prior : (3,) or (n, 3) array_like
        rad/s. A (3,) prior is used for the first sample and each later sample takes the previous
        estimate (sign tracking); an (n, 3) array gives one prior per sample (e.g. a filter's
        prediction).
    gyro, gyro_dot, gyro_axes, weight_sd
        As for :func:`estimate_ls`; gyro axes take the gyro rate.

    Returns
    -------
    (n, 3) ndarray
        rad/s; NaN for a sample with NaN outputs.

    Raises
    ------
    GfimuError
        When the layout does not identify the squares (the message says what to add).
    """
    lay = as_layout(layout)
    arr, single = as_samples(y, lay.n)
    n = arr.shape[0]
    g, gyr, gyr_dot = _gyro_inputs(gyro_axes, gyro, gyro_dot, n, single)
    prior = as_float_array(omega_prior, "omega_prior")
    if single and prior.ndim == 2 and prior.shape == (1, 3):
        prior = prior[0]
    if prior.shape not in ((3,), (n, 3)):
        raise GfimuError(f"omega_prior must have shape (3,) or (n, 3) = ({n}, 3), got {prior.shape}")
    if not np.all(np.isfinite(prior)) and prior.shape == (3,):
        raise GfimuError(f"omega_prior must be finite, got {shown(prior.tolist())}")
    with named_as_passed(**_WEIGHTS_RENAMED):
        out = _core.recover_omega(
            lay.positions,
            lay.directions,
            arr,
            np.ascontiguousarray(prior),
            g,
            gyr,
            gyr_dot,
            _weights(weight_sd, lay),
        )
    return out[0] if single else out


@legacy_arguments(
    old_order=("layout", "y", "fs", "omega0", "gyro_axes", "gyro"),
    renamed=_WEIGHTS_RENAMED,
    notes=_WEIGHTS_NOTE,
)
def integrate_differential(
    layout: Layout,
    y: object,
    fs: float,
    omega0: object,
    gyro: object = None,
    gyro_dot: object = None,
    *,
    gyro_axes: str = "",
    weight_sd: object = None,
) -> np.ndarray:
    """Differential-only integration of the angular rate, the baseline a Kalman filter beats.

    Forward Euler on the differential equations: ``w[k+1] = w[k] + S (y[k] - C q(w[k])) / fs``,
    with S the ``wdot`` rows of ``pinv(A)``, ``A = [J_wdot | J_f]`` and C the quadratic columns of
    H (the paper's Eqs. 25, 34-36). Noise integrates into a random walk and the quadratic feedback
    amplifies it: this is what a Kalman filter is compared against.

    Parameters
    ----------
    layout : Layout
        Must identify the angular accelerations of the axes without gyro from A.
    y : (n, N) array_like
        Accelerometer outputs, m/s^2, sampled at ``fs``.
    fs : float
        Sampling rate, Hz.
    omega0 : (3,) array_like
        Initial rate, rad/s (row 0 of the result).
    gyro, gyro_dot, gyro_axes, weight_sd
        As for :func:`estimate_ls`; gyro axes take the gyro rate.

    Returns
    -------
    (n, 3) ndarray
        rad/s. A sample with NaN outputs is skipped (the rate is held over it).
    """
    lay = as_layout(layout)
    arr, _ = as_samples(y, lay.n)
    n = arr.shape[0]
    g, gyr, gyr_dot = _gyro_inputs(gyro_axes, gyro, gyro_dot, n, False)
    w0 = as_vector3(omega0, "omega0", unit="rad/s")
    rate = as_positive(fs, "fs")
    with named_as_passed(**_WEIGHTS_RENAMED):
        return _core.integrate_differential(
            lay.positions,
            lay.directions,
            arr,
            rate,
            [float(v) for v in w0],
            g,
            gyr,
            gyr_dot,
            _weights(weight_sd, lay),
        )
