"""Kalman-filter estimation of the angular rate (the paper's Section 2.3, DESIGN §7.4).

The differential equations of a layout (angular accelerations from the tangential
accelerometers, Eqs. 25, 34-36, 55-57, 69) are the process model and its algebraic equations
(quadratic terms from the centripetal ones, Eqs. 27, 37-39, 58-63, 70) the measurement model of
an extended Kalman filter whose state is the angular rate. The filter runs in the Rust core;
its constants are built once per layout, a step is fixed work without allocation.

Model (whitened outputs ``y_k / sigma_k``; ``A = [J_wdot | J_f]``, ``C`` the quadratic columns
of H, ``q(w) = [wy wz, wx wz, wx wy, wx^2, wy^2, wz^2]``, ``S`` the ``wdot`` rows of ``pinv(A)``,
``N`` an orthonormal basis of the left null space of ``A``):

* process: ``wdot = S (y - C q(w))``, noise ``Q = q_scale dt^2 S S^T``;
* measurement: ``N^T y = N^T C q(w) + v``, ``cov v = I``, ``dof = N - rank A`` equations.

Timing
------
Row ``k`` of :meth:`Ekf.run` is the **posterior after sample k**. The prior of sample 0 is
``omega0`` with covariance ``p0``. From sample ``k-1`` to ``k`` the rate is propagated by the
differential equations evaluated at ``y[k-1]`` and ``y[k]`` (Heun's trapezoid, the default; it
does not lag on coning motion) or at ``y[k-1]`` only (``integration="euler"``, DESIGN §7.4), then
the algebraic equations of ``y[k]`` update it.

Update
------
Second-order (Gaussian) by default: for a quadratic measurement the predicted mean
``E[q(w)]`` and covariance are exact for a Gaussian prior, which keeps the filter consistent near
``w = 0`` where the first-order EKF of DESIGN §7.4 (``second_order=False``) is overconfident.
Joseph-form covariance update, gain from a Cholesky solve.

GR-IMU and 2-D
--------------
With ``gyro_axes`` the state is the other axes (Eqs. 67-70): gyro readings enter ``q(w)`` at
every sample, with variance ``gyro_sigma**2`` (exact gyros when None). The output holds all
three axes (gyro axes: the reading refined by the update). The planar case of Section 3.1 is
``gyro_axes="xy"`` with ``gyro=0.0`` (rotation about z only).

Bad samples
-----------
A NaN/inf channel, or one at or past ``accel_range``, is dropped for that sample and the
equations are rebuilt for the valid channels. A sample that cannot be used (nothing valid, the
valid channels no longer determine the angular accelerations, a non-finite gyro reading) does
not update: the prediction carries on from the last good data with ``hold_q_factor`` times the
process noise, and ``valid`` is False. When the NIS stays above its chi-square gate for
``reinit_after`` samples, the rate is re-initialised from the algebraic solution of the sample
(sign from the prediction) if that fits the data significantly better. Each re-initialisation
doubles the count needed for the next (a persistent model error such as a large bias is not
divergence); 16 times that many samples inside the gate restore it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gfimu import _core, _display
from gfimu._arrays import as_float_array, as_positive, frozen
from gfimu._core import GfimuError
from gfimu.layout import Layout
from gfimu.model import canonical_gyro_axes

__all__ = [
    "FLAG_DROPPED",
    "FLAG_GYRO_MISSING",
    "FLAG_HELD",
    "FLAG_REINIT",
    "FLAG_USED",
    "Ekf",
    "EkfResult",
    "EkfStep",
    "KfIndex",
    "kf_index",
]

#: ``flags`` bit: the sample's algebraic equations updated the estimate (= ``valid``).
FLAG_USED: int = _core.EKF_USED
#: ``flags`` bit: at least one channel was dropped (NaN/inf or past its range).
FLAG_DROPPED: int = _core.EKF_DROPPED
#: ``flags`` bit: the sample could not be used; the prediction carried on with inflated noise.
FLAG_HELD: int = _core.EKF_HELD
#: ``flags`` bit: the estimate was re-initialised at this sample.
FLAG_REINIT: int = _core.EKF_REINIT
#: ``flags`` bit: a gyro reading was not finite (the last estimate was held).
FLAG_GYRO_MISSING: int = _core.EKF_GYRO_MISSING

_INTEGRATIONS = ("trapezoid", "euler")


def _layout(layout: object) -> Layout:
    if not isinstance(layout, Layout):
        raise GfimuError(f"layout must be a gfimu.Layout, got {type(layout).__name__}")
    return layout


def _per_sensor(value: object, n: int, name: str, *, allow_inf: bool = False) -> np.ndarray:
    """A scalar or (N,) array of positive numbers, as (N,) float64."""
    arr = as_float_array(value, name)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise GfimuError(f"{name} must be a number or one value per sensor ({n}), got shape {arr.shape}")
    bad = np.isnan(arr) | (arr <= 0) | (~np.isfinite(arr) if not allow_inf else False)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        want = "positive" if allow_inf else "positive and finite"
        raise GfimuError(f"{name} must be {want}, got {arr[k]} for sensor {k}")
    return np.ascontiguousarray(arr)


def _vector3(value: object, name: str) -> np.ndarray:
    arr = as_float_array(value, name)
    if arr.shape != (3,):
        raise GfimuError(f"{name} must be 3 numbers (rad/s), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GfimuError(f"{name} must be finite, got {arr.tolist()}")
    return np.ascontiguousarray(arr)


def _covariance(value: object, name: str) -> np.ndarray:
    """A variance, (3,) variances or a (3, 3) covariance, (rad/s)^2, as (3, 3)."""
    arr = as_float_array(value, name)
    if arr.ndim == 0:
        v = as_positive(float(arr), name)
        return np.eye(3) * v
    if arr.shape == (3,):
        if not np.all(np.isfinite(arr) & (arr > 0)):
            raise GfimuError(f"{name} variances must be positive and finite, got {arr.tolist()}")
        return np.diag(arr)
    if arr.shape == (3, 3):
        if not np.all(np.isfinite(arr)):
            raise GfimuError(f"{name} must be finite")
        return np.ascontiguousarray(arr)
    raise GfimuError(f"{name} must be a variance, 3 variances or a (3, 3) covariance, got shape {arr.shape}")


def _gyro_sigma(value: object, g: int) -> np.ndarray | None:
    if value is None:
        return None
    if g == 0:
        raise GfimuError("gyro_sigma is given but gyro_axes is empty")
    arr = as_float_array(value, "gyro_sigma")
    if arr.ndim == 0:
        arr = np.full(g, float(arr))
    if arr.shape != (g,):
        raise GfimuError(f"gyro_sigma must be a number or one per gyro axis ({g}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr) & (arr >= 0)):
        raise GfimuError(f"gyro_sigma must be finite and >= 0 (rad/s per sample), got {arr.tolist()}")
    return np.ascontiguousarray(arr)


def _integration(value: object) -> str:
    if value not in _INTEGRATIONS:
        raise GfimuError(f"integration must be one of {', '.join(_INTEGRATIONS)}, got {value!r}")
    return str(value)


def _gyro_rows(gyro: object, n: int, axes: str) -> np.ndarray | None:
    """Gyro data as (n, G): from (n, G), (n, 3) (the gyro columns are taken, as in
    :class:`gfimu.Simulation`), a scalar or (G,) constant."""
    g = len(axes)
    if g == 0:
        if gyro is not None:
            raise GfimuError("gyro data is given but the filter has no gyro axes")
        return None
    if gyro is None:
        raise GfimuError(f"gyro data is required: the filter has gyro axes {axes!r}")
    arr = as_float_array(gyro, "gyro")
    if arr.ndim == 0 or (arr.ndim == 1 and arr.shape == (g,)):
        return np.ascontiguousarray(np.broadcast_to(arr, (n, g)))
    if arr.ndim == 2 and arr.shape == (n, 3) and g < 3:
        return np.ascontiguousarray(arr[:, ["xyz".index(a) for a in axes]])
    if arr.ndim == 2 and arr.shape == (n, g):
        return np.ascontiguousarray(arr)
    raise GfimuError(
        f"gyro must have shape ({n}, {g}) (one column per gyro axis {axes!r}) or ({n}, 3), "
        f"or be a constant; got {arr.shape}"
    )


def _flag_bits() -> dict[str, int]:
    """The ``FLAG_*`` bits by lower-case name ("used", "dropped", ...)."""
    return {k[5:].lower(): int(v) for k, v in globals().items() if k.startswith("FLAG_")}


@dataclass(frozen=True)
class EkfResult:
    """The output of :meth:`Ekf.run` (read-only arrays), row k = posterior after sample k.

    Attributes
    ----------
    omega : (n, 3) ndarray
        Angular rate estimate, rad/s.
    covariance : (n, 3, 3) ndarray
        Its covariance, (rad/s)^2.
    nis : (n,) ndarray
        Normalised innovation squared of the algebraic equations (chi-square with ``dof``
        degrees of freedom when the filter is consistent); NaN where the sample was not used.
    dof : (n,) ndarray of int
        Number of algebraic equations used (fewer when channels were dropped; 0 when unused).
    flags : (n,) ndarray of uint8
        Bits :data:`FLAG_USED`, :data:`FLAG_DROPPED`, :data:`FLAG_HELD`, :data:`FLAG_REINIT`,
        :data:`FLAG_GYRO_MISSING`.
    """

    omega: np.ndarray = field(repr=False)
    covariance: np.ndarray = field(repr=False)
    nis: np.ndarray = field(repr=False)
    dof: np.ndarray = field(repr=False)
    flags: np.ndarray = field(repr=False)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.omega.shape[0])

    def __repr__(self) -> str:
        return f"EkfResult(n={self.n}, updated={int(np.count_nonzero(self.valid))})"

    def __str__(self) -> str:
        lines = [f"EKF run of {self.n} samples: {int(np.count_nonzero(self.valid))} updated the estimate"]
        flags = np.asarray(self.flags)
        events = []
        for name, bit in sorted(_flag_bits().items(), key=lambda kv: kv[1]):
            hits = int(np.count_nonzero(flags & bit))
            if name != "used" and hits:
                events.append(f"{name.replace('_', ' ')} {hits}")
        if events:
            lines.append("  samples flagged: " + ", ".join(events))
        if self.n:
            std = self.std[-1]
            lines.append(
                f"  final omega {_display.vec(self.omega[-1], 'rad/s')}, std {_display.vec(std, 'rad/s', 2)}"
            )
            nis = np.asarray(self.nis, dtype=float)
            dof = np.asarray(self.dof)
            used = np.isfinite(nis) & (dof > 0)
            if used.any():
                lines.append(
                    f"  mean NIS {_display.num(nis[used].mean(), 3)} over {int(used.sum())} updates "
                    f"(expected: the mean dof, {_display.num(dof[used].mean(), 3)})"
                )
        return "\n".join(lines)

    @property
    def valid(self) -> np.ndarray:
        """(n,) bool: the sample's algebraic equations updated the estimate."""
        return (self.flags & FLAG_USED) != 0

    @property
    def reinitialized(self) -> np.ndarray:
        """(n,) bool: the estimate was re-initialised at the sample."""
        return (self.flags & FLAG_REINIT) != 0

    @property
    def std(self) -> np.ndarray:
        """(n, 3) posterior standard deviation per axis, rad/s."""
        return np.sqrt(np.clip(np.diagonal(self.covariance, axis1=1, axis2=2), 0.0, None))


@dataclass(frozen=True)
class EkfStep:
    """The output of :meth:`Ekf.step` for one sample (fields as in :class:`EkfResult`)."""

    omega: np.ndarray
    covariance: np.ndarray = field(repr=False)
    nis: float
    dof: int
    flags: int

    @property
    def valid(self) -> bool:
        """Whether the sample updated the estimate."""
        return bool(self.flags & FLAG_USED)


class Ekf:
    """Extended Kalman filter of the angular rate of a GF-IMU or GR-IMU (see the module docs).

    Parameters
    ----------
    layout : Layout
        The accelerometer array. Its angular accelerations (of the axes without gyro) must be
        determined by ``A = [J_wdot | J_f]`` and it must have algebraic equations in those axes;
        otherwise :class:`GfimuError` says what to add.
    fs : float
        Sampling rate, Hz.
    accel_sigma : float or (N,) array_like
        Accelerometer white noise, standard deviation per sample, m/s^2 (one per sensor or one
        for all); e.g. VRW (m/s/sqrt(s)) times sqrt(fs).
    omega0 : (3,) array_like
        Prior of the rate at sample 0, rad/s (entries of gyro axes are ignored).
    p0 : float, (3,) or (3, 3) array_like, default 1.0
        Prior covariance, (rad/s)^2: a variance, per-axis variances, or a matrix.
    gyro_axes : str, default ""
        Axes measured by gyroscopes ("" for a GF-IMU, "yz", "xy" for planar motion, ...).
    gyro_sigma : float or (G,) array_like, optional
        Gyro white noise, rad/s per sample; None: exact gyro rates.
    q_scale : float, default 1.0
        Multiplier of the process noise.
    accel_range : float or (N,) array_like, optional
        Measurement range, m/s^2: outputs with ``|y| >= accel_range`` are dropped. Default
        unlimited.
    integration : {"trapezoid", "euler"}
        Integration of the differential equation between samples.
    second_order : bool, default True
        Second-order (Gaussian) measurement update; False for the first-order EKF.
    hold_q_factor : float, default 100
        Process-noise multiplier for predictions over unusable samples (>= 1).
    reinit_after : int, default 20
        Consecutive NIS exceedances that trigger re-initialisation (0 disables it).
    nis_gate_z : float, default 4.0
        NIS gate in normal standard deviations (Wilson-Hilferty chi-square quantile).

    Raises
    ------
    GfimuError
        For invalid numbers or shapes, or a layout the filter cannot work with.

    Examples
    --------
    >>> import numpy as np, gfimu
    >>> lay = gfimu.presets.get("son2026_fig6", l=1.0)
    >>> w = np.array([3.0, -4.0, 5.0])
    >>> x = np.r_[np.zeros(3), w[1] * w[2], w[0] * w[2], w[0] * w[1], w**2, 0.0, 0.0, -9.81]
    >>> y = np.tile(lay.h_matrix() @ x, (500, 1))
    >>> ekf = gfimu.Ekf(lay, fs=1000.0, accel_sigma=1e-3, omega0=w + 0.2)
    >>> out = ekf.run(y)
    >>> bool(np.allclose(out.omega[-1], w, atol=1e-6)), bool(out.valid.all())
    (True, True)
    """

    __slots__ = ("_core", "_fs", "_gyro_axes", "_info", "_layout")

    def __init__(
        self,
        layout: Layout,
        fs: float,
        accel_sigma: object,
        omega0: object,
        *,
        p0: object = 1.0,
        gyro_axes: str = "",
        gyro_sigma: object = None,
        q_scale: float = 1.0,
        accel_range: object = None,
        integration: str = "trapezoid",
        second_order: bool = True,
        hold_q_factor: float = 100.0,
        reinit_after: int = 20,
        nis_gate_z: float = 4.0,
    ) -> None:
        lay = _layout(layout)
        rate = as_positive(fs, "fs")
        sigma = _per_sensor(accel_sigma, lay.n, "accel_sigma")
        axes = canonical_gyro_axes(gyro_axes)
        gsig = _gyro_sigma(gyro_sigma, len(axes))
        rng = None if accel_range is None else _per_sensor(accel_range, lay.n, "accel_range", allow_inf=True)
        if not isinstance(reinit_after, int) or isinstance(reinit_after, bool) or reinit_after < 0:
            raise GfimuError(f"reinit_after must be a non-negative integer, got {reinit_after!r}")
        if not isinstance(second_order, bool):
            raise GfimuError(f"second_order must be True or False, got {second_order!r}")
        self._core = _core.Ekf(
            lay.positions,
            lay.directions,
            rate,
            sigma,
            _vector3(omega0, "omega0"),
            _covariance(p0, "p0"),
            gyro_axes=axes,
            gyro_sigma=gsig,
            accel_range=rng,
            q_scale=as_positive(q_scale, "q_scale"),
            hold_q_factor=as_positive(hold_q_factor, "hold_q_factor"),
            integration=_integration(integration),
            second_order=second_order,
            reinit_after=min(reinit_after, 2**32 - 1),
            nis_gate_z=as_positive(nis_gate_z, "nis_gate_z"),
        )
        self._layout = lay
        self._fs = rate
        self._gyro_axes = axes
        self._info = self._core.info()

    # -- description ---------------------------------------------------------------------------
    @property
    def layout(self) -> Layout:
        """The layout."""
        return self._layout

    @property
    def fs(self) -> float:
        """Sampling rate, Hz."""
        return self._fs

    @property
    def gyro_axes(self) -> str:
        """The gyro axes ("" for a GF-IMU)."""
        return self._gyro_axes

    @property
    def dof(self) -> int:
        """Number of algebraic equations ``N - rank A`` with every channel valid."""
        return int(self._info["dof"])

    @property
    def algebraic_rank(self) -> int:
        """``rank(N^T C)``: independent combinations of quadratic terms the equations measure."""
        return int(self._info["algebraic_rank"])

    def __repr__(self) -> str:
        gyro = f", gyro_axes={self._gyro_axes!r}" if self._gyro_axes else ""
        return f"Ekf(N={self._layout.n}, fs={self._fs:g} Hz, dof={self.dof}{gyro})"

    # -- state -----------------------------------------------------------------------------------
    @property
    def omega(self) -> np.ndarray:
        """(3,) current rate estimate, rad/s (a copy)."""
        return self._core.state()[0]

    @property
    def covariance(self) -> np.ndarray:
        """(3, 3) current covariance, (rad/s)^2 (a copy)."""
        return self._core.state()[1]

    def set_state(self, omega: object, covariance: object) -> None:
        """Make ``omega`` (3,), rad/s, and ``covariance`` (variance, (3,) or (3, 3)) the prior of
        the next sample (the process history is kept)."""
        self._core.set_state(_vector3(omega, "omega"), _covariance(covariance, "covariance"))

    def reset(self) -> None:
        """Back to the initial state (``omega0``, ``p0``, no history)."""
        self._core.reset()

    # -- data ------------------------------------------------------------------------------------
    def run(self, y: object, gyro: object = None) -> EkfResult:
        """Filter a block of samples, continuing from the current state.

        Parameters
        ----------
        y : (n, N) array_like
            Accelerometer outputs, m/s^2, one row per sample at ``fs`` (NaN for missing data).
        gyro : (n, G), (n, 3), (G,) or float, optional
            Gyro rates, rad/s, required with gyro axes: one column per gyro axis (in x, y, z
            order), or all three columns (the gyro axes' are used), or a constant.

        Returns
        -------
        EkfResult
            Row k is the posterior after sample k.
        """
        arr = as_float_array(y, "y", ndim=2)
        if arr.shape[1] != self._layout.n:
            raise GfimuError(
                f"y must have one column per accelerometer: shape (n, {self._layout.n}), got {arr.shape}"
            )
        g = _gyro_rows(gyro, arr.shape[0], self._gyro_axes)
        out = self._core.run(np.ascontiguousarray(arr), g)
        return EkfResult(
            omega=frozen(out["omega"]),
            covariance=frozen(out["covariance"]),
            nis=frozen(out["nis"]),
            dof=_frozen_int(out["dof"]),
            flags=_frozen_int(out["flags"]),
        )

    def step(self, y: object, gyro: object = None) -> EkfStep:
        """Filter one sample ``y`` (N,), m/s^2, with the gyro rates ``gyro`` (G,), (3,) or a
        constant, rad/s (required with gyro axes)."""
        arr = as_float_array(y, "y", ndim=1)
        if arr.shape != (self._layout.n,):
            raise GfimuError(f"y must have one value per accelerometer ({self._layout.n}), got {arr.shape}")
        if gyro is not None:
            gyro = as_float_array(gyro, "gyro")
            if gyro.shape == (3,) and len(self._gyro_axes) < 3:
                gyro = gyro[None, :]  # all three axes, as a row of (n, 3) data
        g = _gyro_rows(gyro, 1, self._gyro_axes)
        omega, cov, nis, dof, flags = self._core.step(
            np.ascontiguousarray(arr), None if g is None else np.ascontiguousarray(g[0])
        )
        return EkfStep(
            omega=frozen(omega), covariance=frozen(cov), nis=float(nis), dof=int(dof), flags=int(flags)
        )


def _frozen_int(arr: np.ndarray) -> np.ndarray:
    out = np.array(arr, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class KfIndex:
    """The Kalman-filter performance index of a layout at a nominal rate.

    Attributes
    ----------
    std : (3,) ndarray
        Steady-state posterior standard deviation of each rate axis, rad/s (``inf`` where there
        is no steady state: that axis is not observable at ``omega``).
    posterior, prior : (3, 3) ndarray
        Steady-state covariance after an update and after a prediction, (rad/s)^2.
    converged : bool
        Whether every axis reached a steady state.
    iterations : int
        Samples iterated.
    omega : (3,) ndarray
        The nominal rate, rad/s.
    fs : float
        Sampling rate, Hz.
    """

    std: np.ndarray
    posterior: np.ndarray = field(repr=False)
    prior: np.ndarray = field(repr=False)
    converged: bool
    iterations: int
    omega: np.ndarray = field(repr=False)
    fs: float = field(repr=False)

    def __str__(self) -> str:
        state = (
            f"steady state after {self.iterations} samples"
            if self.converged
            else (f"no steady state on every axis after {self.iterations} samples (inf: not observable)")
        )
        return (
            f"Kalman-filter index at omega = {_display.vec(self.omega, 'rad/s')}, fs {self.fs:g} Hz: {state}\n"
            f"  steady-state std {_display.vec(self.std, 'rad/s', 3)} per axis, rms {_display.num(self.rms, 3)}"
        )

    @property
    def rms(self) -> float:
        """``sqrt(mean(std**2))`` over the axes, rad/s."""
        return float(np.sqrt(np.mean(np.square(self.std))))

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready summary."""
        return {
            "omega": self.omega.tolist(),
            "fs": self.fs,
            "std": [float(v) if math.isfinite(v) else "inf" for v in self.std],
            "converged": self.converged,
            "iterations": self.iterations,
        }


def kf_index(
    layout: Layout,
    omega: object,
    fs: float,
    accel_sigma: object,
    *,
    gyro_axes: str = "",
    gyro_sigma: object = None,
    q_scale: float = 1.0,
    integration: str = "trapezoid",
    max_iterations: int = 1_000_000,
) -> KfIndex:
    """Steady-state accuracy of the Kalman filter at a constant rate (the paper's future work).

    Iterates the filter's own covariance recursion (prediction and update of :class:`Ekf`,
    linearised at ``omega``, ``omega_dot = 0``; first order, as the second-order terms vanish in
    steady state) from zero until it stops changing: the posterior standard deviation the filter
    settles to, per axis. An axis without a steady state (not observable at ``omega``) gets
    ``inf``. Unlike the DOPs it accounts
    for the dynamics (differential equations), the rate itself (the algebraic equations
    measure ``q(w)``, so their information grows with ``|w|``) and the sample rate.

    Parameters
    ----------
    layout : Layout
    omega : (3,) array_like
        Nominal rate, rad/s (gyro axes: the nominal reading).
    fs : float
        Sampling rate, Hz.
    accel_sigma : float or (N,) array_like
        Accelerometer noise, standard deviation per sample, m/s^2.
    gyro_axes, gyro_sigma, q_scale, integration
        As for :class:`Ekf`.
    max_iterations : int, default 1_000_000
        Cap on the iterations (samples).

    Returns
    -------
    KfIndex

    Examples
    --------
    >>> import gfimu
    >>> lay = gfimu.presets.get("son2026_fig6", l=1.0)
    >>> ix = gfimu.kf_index(lay, [5.8, 5.8, 5.8], fs=1000.0, accel_sigma=0.0039)
    >>> ix.converged, bool((ix.std < 1e-4).all())
    (True, True)
    >>> bool(gfimu.kf_index(lay, [0.0, 0.0, 10.0], fs=1000.0, accel_sigma=0.0039).std[0] == float("inf"))
    True
    """
    lay = _layout(layout)
    axes = canonical_gyro_axes(gyro_axes)
    if not isinstance(max_iterations, int) or isinstance(max_iterations, bool) or max_iterations < 1:
        raise GfimuError(f"max_iterations must be a positive integer, got {max_iterations!r}")
    w = _vector3(omega, "omega")
    rate = as_positive(fs, "fs")
    out = _core.kf_index(
        lay.positions,
        lay.directions,
        rate,
        _per_sensor(accel_sigma, lay.n, "accel_sigma"),
        w,
        gyro_axes=axes,
        gyro_sigma=_gyro_sigma(gyro_sigma, len(axes)),
        q_scale=as_positive(q_scale, "q_scale"),
        integration=_integration(integration),
        max_iterations=max_iterations,
    )
    return KfIndex(
        std=frozen(out["std"]),
        posterior=frozen(out["posterior"]),
        prior=frozen(out["prior"]),
        converged=bool(out["converged"]),
        iterations=int(out["iterations"]),
        omega=frozen(w),
        fs=rate,
    )
