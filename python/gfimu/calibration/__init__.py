"""Calibration of an accelerometer array (and its gyros) from a recording.

Model and method
----------------
Per accelerometer channel ``j`` a bias ``b_j`` (m/s^2), a gain ``g_j`` and a unit sensing
direction ``d_j`` (misalignment included), and a position ``r_j`` (m, shared by channels at the
same nominal position, e.g. the three axes of one IMU); per gyro channel a bias, gain and
direction, and the delay ``tau`` of the gyro stream behind the accelerometers (s):

* at rest in orientation ``m``: ``y = g_j d_j . f_m + b_j`` with ``|f_m| = gravity`` (the
  multi-position calibration) and ``y_gyro = b_i``;
* in motion: ``y = g_j d_j . (s + wdot x r_j + w x (w x r_j)) + b_j`` and
  ``y_gyro = g_i d_i . (w(t - tau)) + b_i``, with the motion ``w, wdot, s`` of every sample
  unknown.

:func:`calibrate` estimates everything jointly by maximum likelihood (Carlsson, Skog & Jaldén,
"Self-Calibration of Inertial Sensor Arrays", IEEE Sensors J. 21(6):8451-8463, 2021), with the
noise of every channel at rest and in motion estimated too, and reports each parameter's
standard deviation from the Fisher information (the motion marginalised). NaN and saturated
samples are missing data (a saturated gyro gives the sign of its rate, no value).

Gauges (what no recording can determine, fixed by convention):

* rotation: the array frame is that of the reference directions (the nominal layout, or the
  prior's): the calibrated sensing vectors are not rotated against them as a whole,
  ``sum_j g_j d_j x d_ref_j = 0`` (orthogonal Procrustes);
* origin: the mean of the calibrated positions equals the reference's (with one position per
  channel of a triad array: the mean of each axis's channels, see :func:`calibrate`);
* scale of positions against gyro gains: the mean gyro gain equals the reference's (1 for a
  nominal start), as in Carlsson et al., or (``scale_gauge="positions"``) the RMS spread of the
  positions equals the reference's.

Example
-------
>>> import gfimu  # doctest: +SKIP
>>> rec = gfimu.io.read_mimu4444("data/mimu4444/exp_1.bin")  # doctest: +SKIP
>>> cal = gfimu.calibration.calibrate(rec)  # doctest: +SKIP
>>> print(cal)  # doctest: +SKIP
>>> rec_c = cal.apply(rec)  # doctest: +SKIP

Modules: :mod:`gfimu.io.phases` (the phases of a recording),
:mod:`~gfimu.calibration.fit` (:func:`calibrate`), :mod:`~gfimu.calibration.result`
(:class:`ArrayCalibration`, applying it, its files), :mod:`~gfimu.calibration.report`.
"""

from gfimu.calibration.constants import (
    ESTIMATED,
    FILE_FORMAT,
    FILE_VERSION,
    FROM_PRIOR,
    GRAVITY,
    MIN_RICH_SAMPLES,
    NOMINAL,
    PARAMETER_KINDS,
)
from gfimu.calibration.fit import calibrate
from gfimu.calibration.report import report
from gfimu.calibration.result import ArrayCalibration
from gfimu.io.phases import dynamic_phase, static_intervals

__all__ = [
    "ESTIMATED",
    "FILE_FORMAT",
    "FILE_VERSION",
    "FROM_PRIOR",
    "GRAVITY",
    "MIN_RICH_SAMPLES",
    "NOMINAL",
    "PARAMETER_KINDS",
    "ArrayCalibration",
    "calibrate",
    "dynamic_phase",
    "report",
    "static_intervals",
]
