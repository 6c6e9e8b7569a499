"""gfimu: gyro-free and gyro-reduced inertial measurement units.

Arrays of single-axis accelerometers that measure a rigid body's rotation where gyroscopes
saturate. gfimu models such an array, scores placements (the extended DOP and condition-number
indices of Son, Han & Hwang 2026, and Hanson's), simulates it and estimates angular velocity.

Real arrays: :mod:`gfimu.io` reads a recording into an :class:`~gfimu.io.ArrayRecording`
(:func:`gfimu.io.read_mimu4444` for the MIMU4444 board), :mod:`gfimu.calibration` calibrates
the array from it (:func:`gfimu.calibration.calibrate`, then ``cal.apply(rec)``), and
:func:`estimate_rate` tracks its angular rate, the gyros fused where they read::

    rec = gfimu.io.read_mimu4444("data/mimu4444/exp_1.bin")
    cal = gfimu.calibration.calibrate(rec)
    est = gfimu.estimate_rate(cal.apply(rec), "tracker")   # est.omega (n, 3) rad/s, est.std

Simulated arrays: :class:`Layout` and :mod:`presets`, :func:`indices`, :func:`analyze`,
:func:`simulate`, the estimators (:func:`estimate_ls`, the paper's Kalman filter
:class:`DifferentialAlgebraicEkf`, :func:`estimate_ml`) and
:mod:`design`. Built docs: ``./scripts/docs.sh`` writes them to ``docs/_build/html``.

Conventions (used everywhere in the package)
--------------------------------------------
* Body frame b, origin at the reference point (centre of gravity); SI units: m, s, m/s^2,
  rad/s, rad/s^2.
* A sensor is a position ``r`` (m) and a sensitive direction ``d`` (normalised on input). It
  measures ``y = d . (f + wdot x r + w x (w x r))`` (the paper's Eqs. 1-2).
* The 12 variables, in this order everywhere (:data:`VARIABLES`): ``wdot_x, wdot_y, wdot_z``
  (rad/s^2), ``wy_wz, wx_wz, wx_wy`` (the paper's omega_SQ1), ``wx2, wy2, wz2`` (omega_SQ2),
  (rad^2/s^2), ``f_x, f_y, f_z`` (m/s^2, specific force at the origin).
* ``gyro_axes`` is a string of distinct axes ("", "x", "yz", ...) that a GR-IMU measures with
  gyroscopes; variables involving them are known, not estimated.
* An input given as a standard deviation ends in ``_sd`` (``accel_sd``, ``gyro_sd``: per sample
  for white noise; ``weight_sd``: the weights of least squares) or is a density through
  explicitly named constructors (``_psd``, datasheet units); a result that is a standard
  deviation is ``std`` or ends in ``_std`` (:attr:`Indices.std`, :attr:`KfIndex.std`,
  :attr:`CramerRaoBound.omega_std`).
* Data arguments (layouts, measurements, rates, the sample rate, the noise a model needs) are
  positional; options (``gyro_axes``, seeds, weights, objectives, executors, ...) are
  keyword-only. The previous spellings (``accel_sigma``, ``gyro_sigma``, ``n_rot``,
  ``nominal_omega``, ``omega_sd``, options passed by position) still work until the next
  release, with a :class:`DeprecationWarning` naming the new one.
* Every invalid input raises :class:`GfimuError`, a :class:`ValueError` whose message names the
  argument (a wrong Python type may raise :class:`TypeError`); nothing else escapes, and an
  internal failure is a ``GfimuError("internal error ...")``.
* Arguments that would need more memory than :func:`memory_limit` (half of the physical memory
  unless :func:`set_memory_limit` or ``GFIMU_MEMORY_LIMIT`` says otherwise) are refused before
  anything is allocated. Long calls run without the GIL and honour Ctrl-C (KeyboardInterrupt)
  within a fraction of a second.

Example
-------
>>> import gfimu
>>> lay = gfimu.presets.get("son2026_fig6", l=1.0)
>>> ix = gfimu.indices(lay)
>>> round(ix.wdot_dop, 4), round(ix.sq2_dop, 4), round(ix.cond, 2)
(1.2247, 2.1213, 4.22)
"""

from gfimu import _deprecation, calibration, design, io, nav, plots, presets, trajectories
from gfimu._arrays import memory_limit, set_memory_limit
from gfimu._core import GfimuError, __version__
from gfimu.analysis import LayoutAnalysis, analyze
from gfimu.cramer_rao import CramerRaoBound, crb
from gfimu.ekf import DifferentialAlgebraicEkf, EkfResult, EkfStep, KfIndex, kf_index
from gfimu.estimators import estimate_ls, integrate_differential, ls_error_std, recover_omega_algebraic
from gfimu.indices import (
    HansonIndices,
    Indices,
    IndicesBatch,
    hanson_indices,
    indices,
    indices_batch,
)
from gfimu.layout import Layout
from gfimu.ml import MLEstimate, MlEstimator, estimate_ml
from gfimu.model import VARIABLES
from gfimu.montecarlo import MonteCarloResult, monte_carlo
from gfimu.noise import AccelNoise, GyroNoise
from gfimu.rate import MotionModel, RateEstimate, estimate_rate
from gfimu.sim import Simulation, simulate

__all__ = [
    "VARIABLES",
    "AccelNoise",
    "CramerRaoBound",
    "DifferentialAlgebraicEkf",
    "EkfResult",
    "EkfStep",
    "GfimuError",
    "GyroNoise",
    "HansonIndices",
    "Indices",
    "IndicesBatch",
    "KfIndex",
    "Layout",
    "LayoutAnalysis",
    "MLEstimate",
    "MlEstimator",
    "MonteCarloResult",
    "MotionModel",
    "RateEstimate",
    "Simulation",
    "__version__",
    "analyze",
    "calibration",
    "crb",
    "design",
    "estimate_ls",
    "estimate_ml",
    "estimate_rate",
    "hanson_indices",
    "indices",
    "indices_batch",
    "integrate_differential",
    "io",
    "kf_index",
    "ls_error_std",
    "memory_limit",
    "monte_carlo",
    "nav",
    "plots",
    "presets",
    "recover_omega_algebraic",
    "set_memory_limit",
    "simulate",
    "trajectories",
]

# Former names, still served until the next release with a DeprecationWarning.
__getattr__ = _deprecation.module_getattr(
    __name__, {"Ekf": ("gfimu.DifferentialAlgebraicEkf", DifferentialAlgebraicEkf)}
)
