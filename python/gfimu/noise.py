"""Sensor error models: accelerometers (:class:`AccelNoise`) and gyroscopes (:class:`GyroNoise`).

Every parameter is in SI units and is either one number (common to all sensors) or one value
per sensor. Datasheet units (mg, m/s/sqrt(h), ppm, deg/sqrt(h), ...) enter only through the
explicitly named constructors :meth:`AccelNoise.from_datasheet`, :meth:`AccelNoise.rba500` and
:meth:`GyroNoise.from_datasheet`, which convert.

The accelerometer model (accelerometer k, nominal position r, direction d; the simulator runs it
in Rust):

.. code-block:: text

    y = Q(sat((1 + s) d'.(f + wdot x r' + w x (w x r')) + b + b_gm(t) + v))
    d' = R(m) d             misalignment: rotation vector m (rad)
    r' = r + dr             position error (m)
    s                       scale-factor error (1e-3 = 1000 ppm)
    b                       constant bias (m/s^2): ``bias`` + a draw of sd ``bias_sd`` per run
    b_gm                    bias instability: first-order Gauss-Markov, steady-state sd
                            ``bias_instability``, correlation time ``bias_instability_tau``,
                            exact discretisation b' = phi b + sd sqrt(1 - phi^2) n, phi = exp(-dt/tau)
    v                       white noise of sd ``vrw * sqrt(fs)`` per sample (VRW in m/s/sqrt(s))
    sat, Q                  clip to [-range, range], then round to a multiple of ``quantization``

Seeds: every error source of every sensor has its own random stream derived from
``(seed, sensor index, source)`` (SplitMix64 into Xoshiro256++), so the same seed always gives
the same samples, sensor k's noise does not depend on the number of sensors, and switching one
source on or off leaves the others unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from gfimu import _core, _display
from gfimu._arrays import as_bool, as_count, as_float_array, as_positive, as_real, check_memory, frozen, shown
from gfimu._core import GfimuError

__all__ = ["AccelNoise", "G", "GyroNoise"]

#: Standard gravity (m/s^2): 1 mg = 1e-3 G m/s^2.
G = 9.80665

_SQRT_H = 60.0  # sqrt(3600 s / h)
_DEG = math.pi / 180.0


def _param(
    value: object, name: str, *, vector: bool = False, minimum: float | None = 0.0, prefix: str = "noise"
) -> np.ndarray | float:
    """A common or per-sensor parameter, validated: a float (or (3,) array for a vector
    parameter) when common, a read-only (N,) (or (N, 3)) array when per sensor."""
    arr = as_float_array(value, f"{prefix}.{name}")
    # Its checks and its read-only copy (a broadcast array is copied in full).
    check_memory(f"{prefix}.{name}", 10.0 * arr.size, f"a copy of its {shown(arr.size)} values")
    ok = arr.ndim in (1, 2) and arr.shape[-1] == 3 if vector else arr.ndim in (0, 1)
    if not ok:
        want = "3 numbers or an (N, 3) array" if vector else "a number or an (N,) array"
        raise GfimuError(f"{prefix}.{name} must be {want} (common or one per sensor), got shape {arr.shape}")
    if arr.size == 0:
        raise GfimuError(f"{prefix}.{name} is empty")
    if name == "range":
        bad = ~(arr > 0)
        if np.any(bad):
            raise GfimuError(
                f"{prefix}.{name} must be positive (inf for no saturation), got {arr[bad].ravel()[0]}"
            )
    else:
        if not np.all(np.isfinite(arr)):
            raise GfimuError(f"{prefix}.{name} must be finite, got {shown(arr.ravel().tolist())}")
        if minimum is not None and np.any(arr < minimum):
            raise GfimuError(f"{prefix}.{name} must be >= {minimum:g}, got {arr.min()}")
    return float(arr) if arr.ndim == 0 else frozen(arr)


def _per_sensor(value: np.ndarray | float, name: str, n: int, width: int = 0) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    want = (n, width) if width else (n,)
    if arr.ndim == len(want):
        if arr.shape != want:
            raise GfimuError(
                f"noise.{name} has one value per sensor for {arr.shape[0]} sensors, the layout has {n}"
            )
        return arr
    return np.broadcast_to(arr, want)


@dataclass(frozen=True, eq=False)
class AccelNoise:
    """Error model of the accelerometers (SI units; each a number or one value per sensor).

    Parameters
    ----------
    vrw : float or (N,) array_like, m/s/sqrt(s)
        Velocity random walk: white noise of sd ``vrw * sqrt(fs)`` m/s^2 per sample.
    bias : float or (N,), m/s^2
        Fixed bias.
    bias_sd : float or (N,), m/s^2
        Standard deviation of a bias drawn once per run (turn-on bias).
    bias_instability : float or (N,), m/s^2
        Steady-state sd of a first-order Gauss-Markov bias.
    bias_instability_tau : float or (N,), s
        Its correlation time.
    scale_factor : float or (N,)
        Fixed scale-factor error (dimensionless).
    scale_factor_sd : float or (N,)
        Sd of a scale-factor error drawn per run.
    misalignment : (3,) or (N, 3), rad
        Fixed misalignment: a rotation vector applied to the sensing direction.
    misalignment_sd : float or (N,), rad
        Sd per axis perpendicular to the direction of a misalignment drawn per run.
    position_error : (3,) or (N, 3), m
        Fixed error of the sensor position (lever arm).
    position_error_sd : float or (N,), m
        Sd per axis of a position error drawn per run.
    quantization : float or (N,), m/s^2
        Quantisation step (0 for none).
    range : float or (N,), m/s^2
        Full scale: outputs clip to ``[-range, range]`` (``inf`` for none).

    Examples
    --------
    >>> import gfimu
    >>> n = gfimu.AccelNoise.rba500(include_bias=False)
    >>> round(n.white_sd(100.0), 7)  # m/s^2 per sample at 100 Hz (Table 4's noise)
    0.0012233
    """

    vrw: np.ndarray | float = 0.0
    bias: np.ndarray | float = 0.0
    bias_sd: np.ndarray | float = 0.0
    bias_instability: np.ndarray | float = 0.0
    bias_instability_tau: np.ndarray | float = 100.0
    scale_factor: np.ndarray | float = 0.0
    scale_factor_sd: np.ndarray | float = 0.0
    misalignment: np.ndarray | float = 0.0
    misalignment_sd: np.ndarray | float = 0.0
    position_error: np.ndarray | float = 0.0
    position_error_sd: np.ndarray | float = 0.0
    quantization: np.ndarray | float = 0.0
    range: np.ndarray | float = math.inf

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("misalignment", "position_error"):
                arr = as_float_array(value, f.name)
                v = _param(
                    np.full(3, float(arr)) if arr.ndim == 0 else arr, f.name, vector=True, minimum=None
                )
            elif f.name in ("bias", "scale_factor"):
                v = _param(value, f.name, minimum=None)
            else:
                v = _param(value, f.name)
            if f.name == "scale_factor" and np.any(np.asarray(v) <= -1.0):
                raise GfimuError("noise.scale_factor must be greater than -1")
            if f.name == "bias_instability_tau" and np.any(np.asarray(v) <= 0):
                raise GfimuError(f"noise.bias_instability_tau must be positive (s), got {np.min(v)}")
            object.__setattr__(self, f.name, v)

    # -- datasheet constructors ---------------------------------------------------------------
    @classmethod
    def from_datasheet(
        cls,
        *,
        vrw_m_s_sqrt_h: float = 0.0,
        bias_mg: float = 0.0,
        bias_fixed: bool = False,
        bias_instability_mg: float = 0.0,
        bias_instability_tau_s: float = 100.0,
        scale_factor_ppm: float = 0.0,
        misalignment_mrad: float = 0.0,
        quantization_mg: float = 0.0,
        range_g: float = math.inf,
    ) -> AccelNoise:
        """An error model from datasheet units (converted to SI; the same for every sensor).

        Parameters
        ----------
        vrw_m_s_sqrt_h : float
            Velocity random walk, m/s/sqrt(h) (= 60 m/s/sqrt(s)).
        bias_mg : float
            Bias, mg. Drawn per run with this sd (a datasheet bias is a 1-sigma spread) unless
            ``bias_fixed``, which applies it as a fixed offset.
        bias_instability_mg, bias_instability_tau_s : float
            Gauss-Markov bias instability (mg) and its correlation time (s).
        scale_factor_ppm : float
            Sd of the scale-factor error drawn per run, ppm.
        misalignment_mrad : float
            Sd of the misalignment drawn per run, mrad per axis.
        quantization_mg : float
            Quantisation step, mg.
        range_g : float
            Full scale, g.
        """
        mg = 1e-3 * G
        bias = _scalar_ds(bias_mg, "bias_mg") * mg
        fixed = as_bool(bias_fixed, "bias_fixed")
        return cls(
            vrw=_scalar_ds(vrw_m_s_sqrt_h, "vrw_m_s_sqrt_h") / _SQRT_H,
            bias=bias if fixed else 0.0,
            bias_sd=0.0 if fixed else bias,
            bias_instability=_scalar_ds(bias_instability_mg, "bias_instability_mg") * mg,
            bias_instability_tau=as_positive(bias_instability_tau_s, "bias_instability_tau_s"),
            scale_factor_sd=_scalar_ds(scale_factor_ppm, "scale_factor_ppm") * 1e-6,
            misalignment_sd=_scalar_ds(misalignment_mrad, "misalignment_mrad") * 1e-3,
            quantization=_scalar_ds(quantization_mg, "quantization_mg") * mg,
            range=_range_ds(range_g, "range_g", G),
        )

    @classmethod
    def rba500(cls, *, include_bias: bool = True) -> AccelNoise:
        """The RBA-500 accelerometer of the paper's Table 3: VRW 0.00734 m/s/sqrt(h), bias 1 mg.

        The bias is drawn per run with sd 1 mg (independently per sensor);
        ``include_bias=False`` keeps the VRW only, as the paper's Table 4 does.
        """
        return cls.from_datasheet(vrw_m_s_sqrt_h=0.00734, bias_mg=1.0 if include_bias else 0.0)

    # -- helpers ------------------------------------------------------------------------------
    def white_sd(self, fs: float) -> float | np.ndarray:
        """White-noise sd per sample (m/s^2) at ``fs`` Hz: ``vrw * sqrt(fs)``."""
        return self.vrw * math.sqrt(as_positive(fs, "fs"))

    def table(self, n: int) -> np.ndarray:
        """(n, 17) parameter table for ``n`` sensors in the core's column order."""
        n = as_count(n, "n")
        check_memory("n", n * len(_core.ACCEL_ERROR_FIELDS) * 8.0, f"the noise table of {shown(n)} sensors")
        cols = []
        for name in _core.ACCEL_ERROR_FIELDS:
            if name.endswith(("_x", "_y", "_z")) and name.rsplit("_", 1)[0] in (
                "misalignment",
                "position_error",
            ):
                base, axis = name.rsplit("_", 1)
                cols.append(_per_sensor(getattr(self, base), base, n, 3)[:, "xyz".index(axis)])
            else:
                cols.append(_per_sensor(getattr(self, name), name, n))
        return np.ascontiguousarray(np.column_stack(cols))

    def is_exact(self) -> bool:
        """Whether every error is off (the simulation then gives exact outputs)."""
        zero: tuple[str, ...] = (
            "vrw",
            "bias",
            "bias_sd",
            "bias_instability",
            "scale_factor",
            "scale_factor_sd",
        )
        zero += ("misalignment", "misalignment_sd", "position_error", "position_error_sd", "quantization")
        return all(np.all(np.asarray(getattr(self, k)) == 0) for k in zero) and bool(
            np.all(np.isinf(np.asarray(self.range)))
        )

    def __repr__(self) -> str:
        parts = []
        for f in fields(self):
            v = getattr(self, f.name)
            default = f.default
            if isinstance(v, np.ndarray) or v != default:
                parts.append(f"{f.name}={np.asarray(v).tolist()!r}")
        return f"AccelNoise({', '.join(parts)})"

    def __str__(self) -> str:
        return _display.wrapped(repr(self))


def _scalar_ds(value: object, name: str) -> float:
    v = as_real(value, name)
    if not (math.isfinite(v) and v >= 0):
        raise GfimuError(f"{name} must be non-negative and finite, got {shown(v)}")
    return v


def _range_ds(value: object, name: str, unit: float) -> float:
    """A full scale in datasheet units times ``unit`` (SI): positive, inf for none."""
    v = as_real(value, name)
    if not v * unit > 0:
        raise GfimuError(f"{name} must be positive (inf for no saturation), got {shown(v)}")
    return v * unit


@dataclass(frozen=True, eq=False)
class GyroNoise:
    """Error model of the gyroscopes of a GR-IMU (SI units; a number or one value per axis x, y, z).

    Parameters
    ----------
    arw : float or (3,), rad/sqrt(s)
        Angle random walk: white noise of sd ``arw * sqrt(fs)`` rad/s per sample.
    bias : float or (3,), rad/s
        Fixed bias.
    bias_sd : float or (3,), rad/s
        Sd of a bias drawn once per run.
    range : float or (3,), rad/s
        Full scale: outputs clip to ``[-range, range]`` (``inf`` for none).
    """

    arw: np.ndarray | float = 0.0
    bias: np.ndarray | float = 0.0
    bias_sd: np.ndarray | float = 0.0
    range: np.ndarray | float = math.inf

    def __post_init__(self) -> None:
        for f in fields(self):
            v = _param(
                getattr(self, f.name), f.name, minimum=None if f.name == "bias" else 0.0, prefix="gyro_noise"
            )
            if isinstance(v, np.ndarray) and v.shape != (3,):
                raise GfimuError(
                    f"gyro_noise.{f.name} must be a number or one value per axis (3,), got {v.shape}"
                )
            object.__setattr__(self, f.name, v)

    @classmethod
    def from_datasheet(
        cls,
        *,
        arw_deg_sqrt_h: float = 0.0,
        bias_deg_h: float = 0.0,
        bias_fixed: bool = False,
        range_deg_s: float = math.inf,
    ) -> GyroNoise:
        """An error model from datasheet units: ARW in deg/sqrt(h), bias in deg/h (drawn per run
        with this sd unless ``bias_fixed``), range in deg/s."""
        bias = _scalar_ds(bias_deg_h, "bias_deg_h") * _DEG / 3600.0
        fixed = as_bool(bias_fixed, "bias_fixed")
        return cls(
            arw=_scalar_ds(arw_deg_sqrt_h, "arw_deg_sqrt_h") * _DEG / _SQRT_H,
            bias=bias if fixed else 0.0,
            bias_sd=0.0 if fixed else bias,
            range=_range_ds(range_deg_s, "range_deg_s", _DEG),
        )

    def white_sd(self, fs: float) -> float | np.ndarray:
        """White-noise sd per sample (rad/s) at ``fs`` Hz: ``arw * sqrt(fs)``."""
        return self.arw * math.sqrt(as_positive(fs, "fs"))

    def table(self) -> np.ndarray:
        """(3, 4) parameter table in the core's column order."""
        return np.ascontiguousarray(
            np.column_stack(
                [np.broadcast_to(np.asarray(getattr(self, k), float), (3,)) for k in _core.GYRO_ERROR_FIELDS]
            )
        )

    def __repr__(self) -> str:
        parts = [f"{f.name}={np.asarray(getattr(self, f.name)).tolist()!r}" for f in fields(self)]
        return f"GyroNoise({', '.join(parts)})"

    def __str__(self) -> str:
        return _display.wrapped(repr(self))
