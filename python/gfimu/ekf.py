"""The paper's Kalman filter of the angular rate, :class:`DifferentialAlgebraicEkf` (Section 2.3).

The differential equations of a layout (angular accelerations from the tangential
accelerometers, Eqs. 25, 34-36, 55-57, 69) are the process model and its algebraic equations
(quadratic terms from the centripetal ones, Eqs. 27, 37-39, 58-63, 70) the measurement model of
an extended Kalman filter whose state is the angular rate. The filter runs in the Rust core;
its constants are built once per layout, a step is fixed work without allocation.

Model (whitened outputs ``y_k / accel_sd_k``; ``A = [J_wdot | J_f]``, ``C`` the quadratic columns
of H, ``q(w) = [wy wz, wx wz, wx wy, wx^2, wy^2, wz^2]``, ``S`` the ``wdot`` rows of ``pinv(A)``,
``N`` an orthonormal basis of the left null space of ``A``):

* process: ``wdot = S (y - C q(w))``, noise ``Q = q_scale dt^2 S S^T``;
* measurement: ``N^T y = N^T C q(w) + v``, ``cov v = I``, ``dof = N - rank A`` equations.

Timing
------
Row ``k`` of :meth:`DifferentialAlgebraicEkf.run` is the **posterior after sample k**. The prior of sample 0 is
``omega0`` with covariance ``p0``. From sample ``k-1`` to ``k`` the rate is propagated by the
differential equations evaluated at ``y[k-1]`` and ``y[k]`` (Heun's trapezoid, the default; it
does not lag on coning motion) or at ``y[k-1]`` only (``integration="euler"``, Eq. 40), then
the algebraic equations of ``y[k]`` update it.

Update
------
Second-order (Gaussian) by default: for a quadratic measurement the predicted mean
``E[q(w)]`` and covariance are exact for a Gaussian prior, which keeps the filter consistent near
``w = 0`` where the first-order EKF of Eqs. 40-45 (``second_order=False``) is overconfident.
Joseph-form covariance update, gain from a Cholesky solve.

GR-IMU and 2-D
--------------
With ``gyro_axes`` the state is the other axes (Eqs. 67-70): gyro readings enter ``q(w)`` at
every sample, with variance ``gyro_sd**2`` (exact gyros when None). The output holds all
three axes (gyro axes: the reading refined by the update). The planar case of Section 3.1 is
``gyro_axes="xy"`` with ``gyro=0.0`` (rotation about z only).

Bad samples, outliers, faults
-----------------------------
A NaN/inf channel, or one at or past ``accel_range``, is dropped for that sample and the
equations are rebuilt for the valid channels. When the valid channels no longer determine the
angular accelerations, the prediction uses the last good process input with ``hold_q_factor``
times the process noise (:data:`FLAG_INPUT_HELD`) and the algebraic equations of the valid
channels still update; a sample with no algebraic equation left does not update at all
(``valid`` is False). A missing (NaN) gyro reading makes its axis a state axis for that sample
when the accelerometers determine its angular acceleration, so a GR-IMU whose accelerometers
would do on their own loses accuracy, never the estimate.

A sample whose NIS exceeds its chi-square gate (``nis_gate_z``) is screened channel by channel
at the prediction that does not use it: channels whose normalised residual exceeds
``channel_gate_z`` are rejected (at most three, and only if the others are then consistent),
channels between ``huber_k`` and the gate are down-weighted (Huber weights), and a sample that
stays beyond ``reject_nis_factor`` times the gate is not used. A glitch is rejected, never
absorbed. A channel rejected ``isolate_after`` times within ``isolate_window`` samples, or whose
running residual mean shows a persistent bias, is isolated (excluded from every sample) where
the layout can tell its fault from any other channel's (:func:`gfimu.analyze` reports it), and
re-admitted after ``readmit_after`` consistent checks. :attr:`EkfResult.excluded` says which
channels each sample left out. A persistent fault that the fault test detects, or a channel that
screening gates on most samples of the last second, that no channel can be isolated for (the
layout's parity space detects the channel's fault and cannot tell it from another's: in
``gfimu.analyze(layout).detectable``, not in ``.isolable``) is flagged
:data:`FLAG_FAULT_DETECTED`, and :attr:`EkfResult.fault_detected_count` counts those samples.
When the fault test's evidence points clearly at a group of channels whose faults the layout
cannot tell apart (e.g. a tangential pair that alone measures one angular acceleration), the
group is withheld from every sample for 0.25 s at a time (flagged :data:`FLAG_FAULT_DETECTED`,
never :data:`FLAG_ISOLATED`), so that the fault does not drive the rate through the
differential equations; the other channels are never excluded for it.

When the NIS stays above its gate for ``reinit_after`` samples, the rate is re-initialised from
the algebraic solution of the sample if that fits the data significantly better. Each
re-initialisation doubles the count needed for the next (a persistent model error such as a
large bias is not divergence); 16 times that many samples inside the gate restore it. Since
``q(-w) = q(w)``, the algebraic equations cannot tell ``w`` from ``-w``; the branch monitor
compares the two through the process model (the tangential accelerometers measure the sign of
``wdot``) and moves the estimate to the branch the dynamics support (``branch_evidence``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gfimu import _core, _display
from gfimu._arrays import (
    as_count,
    as_each,
    as_float_array,
    as_int,
    as_layout,
    as_positive,
    as_real,
    as_samples,
    as_vector3,
    contiguous,
    frozen,
    named_as_passed,
    shown,
)
from gfimu._core import GfimuError
from gfimu._deprecation import SD_RENAMED, legacy_arguments, module_getattr
from gfimu._deprecation import warn as _deprecation_warning
from gfimu.layout import Layout
from gfimu.model import canonical_gyro_axes

__all__ = [
    "FLAG_DROPPED",
    "FLAG_FAULT_DETECTED",
    "FLAG_GATED",
    "FLAG_GYRO_MISSING",
    "FLAG_HELD",
    "FLAG_INPUT_HELD",
    "FLAG_ISOLATED",
    "FLAG_REINIT",
    "FLAG_USED",
    "DifferentialAlgebraicEkf",
    "EkfResult",
    "EkfStep",
    "KfIndex",
    "kf_index",
]

#: ``flags`` bit: the sample's algebraic equations updated the estimate (= ``valid``).
FLAG_USED: int = _core.EKF_USED
#: ``flags`` bit: at least one channel was dropped (NaN/inf or past its range).
FLAG_DROPPED: int = _core.EKF_DROPPED
#: ``flags`` bit: the sample did not update the estimate; the prediction carried on with
#: inflated noise. Every sample has :data:`FLAG_USED` or this bit.
FLAG_HELD: int = _core.EKF_HELD
#: ``flags`` bit: the estimate was re-initialised at this sample.
FLAG_REINIT: int = _core.EKF_REINIT
#: ``flags`` bit: a gyro reading was not finite: its axis was estimated from the
#: accelerometers where they determine it, else held.
FLAG_GYRO_MISSING: int = _core.EKF_GYRO_MISSING
#: ``flags`` bit: screening rejected or down-weighted a channel, or rejected the sample, or
#: (``integration="euler"``) rejected the last sample's input (the prediction from this
#: sample's own input fitted where the one from the last sample's did not).
FLAG_GATED: int = _core.EKF_GATED
#: ``flags`` bit: at least one channel is isolated (excluded until it is consistent again).
FLAG_ISOLATED: int = _core.EKF_ISOLATED
#: ``flags`` bit: the sample's differential equations could not be formed (the channels that
#: determine an angular acceleration were left out); the prediction used the last good input.
FLAG_INPUT_HELD: int = _core.EKF_INPUT_HELD
#: ``flags`` bit: a persistent fault that no channel could be isolated for: the fault test
#: alarmed, or screening gated a channel on most samples of the last second, and the layout
#: detects the channel's fault but cannot tell it from another's
#: (``gfimu.analyze(layout).detectable`` but not ``.isolable``); also every sample that
#: withholds the group of channels such a fault lies in.
#: :attr:`EkfResult.fault_detected_count` counts these samples.
FLAG_FAULT_DETECTED: int = _core.EKF_FAULT_DETECTED

#: The filter's default options (defined once, in the Rust core).
_DEFAULTS = _core.ekf_default_options()
DEFAULT_OPTIONS: dict[str, Any] = {name: getattr(_DEFAULTS, name) for name in _DEFAULTS.NAMES}

_INTEGRATIONS = ("trapezoid", "euler")


def _covariance(value: object, name: str) -> np.ndarray:
    """A variance, (3,) variances or a (3, 3) covariance, (rad/s)^2, as (3, 3)."""
    arr = as_float_array(value, name)
    if arr.ndim == 0:
        v = as_positive(float(arr), name)
        return np.eye(3) * v
    if arr.shape == (3,):
        if not np.all(np.isfinite(arr) & (arr > 0)):
            raise GfimuError(f"{name} variances must be positive and finite, got {shown(arr.tolist())}")
        return np.diag(arr)
    if arr.shape == (3, 3):
        if not np.all(np.isfinite(arr)):
            raise GfimuError(f"{name} must be finite")
        return np.ascontiguousarray(arr)
    raise GfimuError(f"{name} must be a variance, 3 variances or a (3, 3) covariance, got shape {arr.shape}")


def _gyro_sd(value: object, axes: str) -> np.ndarray | None:
    """The gyro noise sd per gyro axis (None: exact gyro rates)."""
    if value is None:
        return None
    if not axes:
        raise GfimuError("gyro_sd is given but gyro_axes is empty")
    return as_each(value, len(axes), "gyro_sd", of="gyro axis", unit="rad/s per sample", zero=True)


#: Noise inputs are ``_sd`` (standard deviations) everywhere.


def _integration(value: object) -> str:
    if not isinstance(value, str) or value not in _INTEGRATIONS:
        raise GfimuError(f"integration must be one of {', '.join(_INTEGRATIONS)}, got {shown(value)}")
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
        raise GfimuError(f"gyro data is required: the filter has gyro axes {shown(axes)}")
    arr = as_float_array(gyro, "gyro")
    if arr.ndim == 0 or (arr.ndim == 1 and arr.shape == (g,)):
        return contiguous(np.broadcast_to(arr, (n, g)), "gyro")
    if arr.ndim == 2 and arr.shape == (n, 3) and g < 3:
        return contiguous(arr[:, ["xyz".index(a) for a in axes]], "gyro")
    if arr.ndim == 2 and arr.shape == (n, g):
        return contiguous(arr, "gyro")
    raise GfimuError(
        f"gyro must have shape ({n}, {g}) (one column per gyro axis {shown(axes)}) or ({n}, 3), "
        f"or be a constant; got {arr.shape}"
    )


def _flag_bits() -> dict[str, int]:
    """The ``FLAG_*`` bits by lower-case name ("used", "dropped", ...)."""
    return {k[5:].lower(): int(v) for k, v in globals().items() if k.startswith("FLAG_")}


@dataclass(frozen=True)
class EkfResult:
    """The output of :meth:`DifferentialAlgebraicEkf.run` (read-only arrays), row k = posterior after sample k.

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
    flags : (n,) ndarray of uint16
        Bits :data:`FLAG_USED`, :data:`FLAG_DROPPED`, :data:`FLAG_HELD`, :data:`FLAG_REINIT`,
        :data:`FLAG_GYRO_MISSING`, :data:`FLAG_GATED`, :data:`FLAG_ISOLATED`,
        :data:`FLAG_INPUT_HELD`, :data:`FLAG_FAULT_DETECTED`.
    excluded : (n, N) ndarray of bool
        The channel was left out of the sample: dropped (NaN/inf, past its range), rejected by
        screening, isolated, or withheld with a detected fault the layout cannot isolate.
    """

    omega: np.ndarray = field(repr=False)
    covariance: np.ndarray = field(repr=False)
    nis: np.ndarray = field(repr=False)
    dof: np.ndarray = field(repr=False)
    flags: np.ndarray = field(repr=False)
    excluded: np.ndarray = field(repr=False)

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
    def fault_detected(self) -> np.ndarray:
        """(n,) bool: a fault was detected at the sample that no channel could be isolated for."""
        return (self.flags & FLAG_FAULT_DETECTED) != 0

    @property
    def fault_detected_count(self) -> int:
        """Number of samples with :data:`FLAG_FAULT_DETECTED` (0 on a run without faults)."""
        return int(np.count_nonzero(self.fault_detected))

    @property
    def std(self) -> np.ndarray:
        """(n, 3) posterior standard deviation per axis, rad/s."""
        return np.sqrt(np.clip(np.diagonal(self.covariance, axis1=1, axis2=2), 0.0, None))


@dataclass(frozen=True)
class EkfStep:
    """The output of :meth:`DifferentialAlgebraicEkf.step` for one sample (fields as in :class:`EkfResult`)."""

    omega: np.ndarray
    covariance: np.ndarray = field(repr=False)
    nis: float
    dof: int
    flags: int
    excluded: np.ndarray = field(repr=False)

    @property
    def valid(self) -> bool:
        """Whether the sample updated the estimate."""
        return bool(self.flags & FLAG_USED)

    def __str__(self) -> str:
        std = np.sqrt(np.clip(np.diagonal(np.asarray(self.covariance)), 0.0, None))
        names = [
            k.replace("_", " ")
            for k, b in sorted(_flag_bits().items(), key=lambda kv: kv[1])
            if self.flags & b
        ]
        return (
            f"EKF step: omega {_display.vec(self.omega, 'rad/s')}, std {_display.vec(std, 'rad/s', 2)}\n"
            f"  NIS {_display.num(self.nis)} over {self.dof} dof; flags: {', '.join(names) or 'none'}"
        )


class DifferentialAlgebraicEkf:
    """The paper's extended Kalman filter of the angular rate of a GF-IMU or GR-IMU: the layout's
    differential equations predict, its algebraic equations update (Section 2.3; see the module
    docs). ``gfimu.Ekf``, its former name, still works until the next release, with a
    :class:`DeprecationWarning`. For recordings of real arrays see :func:`gfimu.estimate_rate`,
    whose tracker follows ``[w; wdot]`` over every channel.

    Parameters
    ----------
    layout : Layout
        The accelerometer array. Its angular accelerations (of the axes without gyro) must be
        determined by ``A = [J_wdot | J_f]`` and it must have algebraic equations in those axes;
        otherwise :class:`GfimuError` says what to add.
    fs : float
        Sampling rate, Hz.
    accel_sd : float or (N,) array_like
        Accelerometer white noise, standard deviation per sample, m/s^2 (one per sensor or one
        for all); e.g. VRW (m/s/sqrt(s)) times sqrt(fs).
    omega0 : (3,) array_like
        Prior of the rate at sample 0, rad/s (entries of gyro axes are ignored).
    p0 : float, (3,) or (3, 3) array_like, default 1.0
        Prior covariance, (rad/s)^2: a variance, per-axis variances, or a matrix.
    gyro_axes : str, default ""
        Axes measured by gyroscopes ("" for a GF-IMU, "yz", "xy" for planar motion, ...).
    gyro_sd : float or (G,) array_like, optional
        Gyro white noise, standard deviation per sample, rad/s (one for all or one per gyro
        axis, in x, y, z order); None: exact gyro rates.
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
        NIS gate in normal standard deviations (Wilson-Hilferty chi-square quantile). A sample
        above it is screened channel by channel.
    channel_gate_z : float, default 5.0
        Gate of one channel's normalised residual (standard deviations): beyond it the channel
        is rejected for the sample.
    huber_k : float, default 2.5
        Huber threshold: in a screened sample, channels between it and the gate get the weight
        ``huber_k / |r|``.
    reject_nis_factor : float, default 10
        A sample whose NIS stays above this times the gate after screening is not used.
    isolate_after, isolate_window : int, default 3, 20
        A channel rejected ``isolate_after`` times within ``isolate_window`` samples is isolated
        until it recovers (0 disables isolation).
    monitor_every : int, default 32
        Samples between the checks of every channel's running residual mean (a persistent bias
        below the gate is isolated from it) and of isolated channels' recovery.
    readmit_after : int, default 8
        Consecutive consistent checks that re-admit an isolated channel.
    branch_evidence : float, default 30
        Log-likelihood ratio at which the branch monitor moves the estimate to a mirror image
        (``-w``) that the process model supports better (``inf`` disables it).

    Raises
    ------
    GfimuError
        For invalid numbers or shapes, or a layout the filter cannot work with, or one of more
        than 1024 accelerometers (the filter's constant tables grow as N^2 and their
        construction as N^3; a long construction can be interrupted with Ctrl-C).

    Examples
    --------
    >>> import numpy as np, gfimu
    >>> lay = gfimu.presets.get("son2026_fig6", l=1.0)
    >>> w = np.array([3.0, -4.0, 5.0])
    >>> x = np.r_[np.zeros(3), w[1] * w[2], w[0] * w[2], w[0] * w[1], w**2, 0.0, 0.0, -9.81]
    >>> y = np.tile(lay.h_matrix() @ x, (500, 1))
    >>> ekf = gfimu.DifferentialAlgebraicEkf(lay, fs=1000.0, accel_sd=1e-3, omega0=w + 0.2)
    >>> out = ekf.run(y)
    >>> bool(np.allclose(out.omega[-1], w, atol=1e-6)), bool(out.valid.all())
    (True, True)
    """

    __slots__ = ("_args", "_core", "_fs", "_gyro_axes", "_info", "_layout")

    @legacy_arguments(renamed=SD_RENAMED)
    def __init__(
        self,
        layout: Layout,
        fs: float,
        accel_sd: object,
        omega0: object,
        *,
        p0: object = 1.0,
        gyro_axes: str = "",
        gyro_sd: object = None,
        q_scale: float = DEFAULT_OPTIONS["q_scale"],
        accel_range: object = None,
        integration: str = DEFAULT_OPTIONS["integration"],
        second_order: bool = DEFAULT_OPTIONS["second_order"],
        hold_q_factor: float = DEFAULT_OPTIONS["hold_q_factor"],
        reinit_after: int = DEFAULT_OPTIONS["reinit_after"],
        nis_gate_z: float = DEFAULT_OPTIONS["nis_gate_z"],
        channel_gate_z: float = DEFAULT_OPTIONS["channel_gate_z"],
        huber_k: float = DEFAULT_OPTIONS["huber_k"],
        reject_nis_factor: float = DEFAULT_OPTIONS["reject_nis_factor"],
        isolate_after: int = DEFAULT_OPTIONS["isolate_after"],
        isolate_window: int = DEFAULT_OPTIONS["isolate_window"],
        monitor_every: int = DEFAULT_OPTIONS["monitor_every"],
        readmit_after: int = DEFAULT_OPTIONS["readmit_after"],
        branch_evidence: float = DEFAULT_OPTIONS["branch_evidence"],
    ) -> None:
        lay = as_layout(layout)
        rate = as_positive(fs, "fs")
        sd = as_each(accel_sd, lay.n, "accel_sd", unit="m/s^2")
        axes = canonical_gyro_axes(gyro_axes)
        gsd = _gyro_sd(gyro_sd, axes)
        rng = (
            None
            if accel_range is None
            else as_each(accel_range, lay.n, "accel_range", unit="m/s^2", inf=True)
        )
        reinit_after = as_int(reinit_after, "reinit_after", minimum=0)
        isolate_after = as_int(isolate_after, "isolate_after", minimum=0)
        isolate_window = as_int(isolate_window, "isolate_window", minimum=1)
        monitor_every = as_int(monitor_every, "monitor_every", minimum=1)
        readmit_after = as_int(readmit_after, "readmit_after", minimum=1)
        if not isinstance(second_order, bool):
            raise GfimuError(f"second_order must be True or False, got {shown(second_order)}")
        # The core's keywords (kept in pickles).
        self._args: dict[str, Any] = dict(
            fs=rate,
            accel_sigma=sd,
            omega0=as_vector3(omega0, "omega0", unit="rad/s"),
            p0=_covariance(p0, "p0"),
            gyro_axes=axes,
            gyro_sigma=gsd,
            accel_range=rng,
            q_scale=as_positive(q_scale, "q_scale"),
            hold_q_factor=as_positive(hold_q_factor, "hold_q_factor"),
            integration=_integration(integration),
            second_order=second_order,
            reinit_after=min(reinit_after, 2**32 - 1),
            nis_gate_z=as_positive(nis_gate_z, "nis_gate_z"),
            channel_gate_z=as_positive(channel_gate_z, "channel_gate_z"),
            huber_k=as_positive(huber_k, "huber_k"),
            reject_nis_factor=_at_least_one(reject_nis_factor, "reject_nis_factor"),
            isolate_after=min(isolate_after, 2**32 - 1),
            isolate_window=min(isolate_window, 2**32 - 1),
            monitor_every=min(monitor_every, 2**32 - 1),
            readmit_after=min(readmit_after, 2**32 - 1),
            branch_evidence=_evidence(branch_evidence),
        )
        with named_as_passed(**SD_RENAMED):
            self._core = _core.Ekf(lay.positions, lay.directions, **self._args)
        self._layout = lay
        self._fs = rate
        self._gyro_axes = axes
        self._info = self._core.info()

    # -- copies ----------------------------------------------------------------------------------
    def __copy__(self) -> DifferentialAlgebraicEkf:
        """An independent filter with the same model and state."""
        new = object.__new__(DifferentialAlgebraicEkf)
        for name in ("_args", "_fs", "_gyro_axes", "_info", "_layout"):
            setattr(new, name, getattr(self, name))
        new._core = self._core.copy()
        return new

    def __deepcopy__(self, memo: dict[int, Any]) -> DifferentialAlgebraicEkf:
        return self.__copy__()

    def __getstate__(self) -> dict[str, Any]:
        state, workspace = self._core.export_state()
        return {"layout": self._layout, "args": self._args, "state": state, "workspace": workspace}

    def __setstate__(self, d: dict[str, Any]) -> None:
        self._layout = d["layout"]
        self._args = d["args"]
        self._fs = float(self._args["fs"])
        self._gyro_axes = str(self._args["gyro_axes"])
        self._core = _core.Ekf(self._layout.positions, self._layout.directions, **self._args)
        self._core.restore(np.ascontiguousarray(d["state"]), np.ascontiguousarray(d["workspace"]))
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
        return int(self._info.dof)

    @property
    def algebraic_rank(self) -> int:
        """``rank(N^T C)``: independent combinations of quadratic terms the equations measure."""
        return int(self._info.algebraic_rank)

    def __repr__(self) -> str:
        gyro = f", gyro_axes={self._gyro_axes!r}" if self._gyro_axes else ""
        return f"DifferentialAlgebraicEkf(N={self._layout.n}, fs={self._fs:g} Hz, dof={self.dof}{gyro})"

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
        self._core.set_state(as_vector3(omega, "omega", unit="rad/s"), _covariance(covariance, "covariance"))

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
            Row k is the posterior after sample k. Ctrl-C raises KeyboardInterrupt within a
            fraction of a second; the filter then holds the state after the last sample it
            processed.
        """
        arr, _ = as_samples(y, self._layout.n, one_sample=False)
        g = _gyro_rows(gyro, arr.shape[0], self._gyro_axes)
        out = self._core.run(arr, g)
        return EkfResult(
            omega=frozen(out.omega),
            covariance=frozen(out.covariance),
            nis=frozen(out.nis),
            dof=frozen(out.dof, None),
            flags=frozen(out.flags, None),
            excluded=frozen(out.excluded, None),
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
        omega, cov, nis, dof, flags, excluded = self._core.step(
            np.ascontiguousarray(arr), None if g is None else np.ascontiguousarray(g[0])
        )
        return EkfStep(
            omega=frozen(omega),
            covariance=frozen(cov),
            nis=float(nis),
            dof=int(dof),
            flags=int(flags),
            excluded=frozen(excluded, None),
        )


def _at_least_one(value: object, name: str) -> float:
    v = as_real(value, name)
    if not v >= 1.0:
        raise GfimuError(f"{name} must be >= 1 (inf never rejects a whole sample), got {shown(v)}")
    return v


def _evidence(value: object) -> float:
    v = as_real(value, "branch_evidence")
    if not v > 0.0:
        raise GfimuError(
            f"branch_evidence must be positive (inf disables the branch monitor), got {shown(v)}"
        )
    return v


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
    gyro_axes : str
        The gyro axes ("" for a GF-IMU).
    """

    std: np.ndarray
    posterior: np.ndarray = field(repr=False)
    prior: np.ndarray = field(repr=False)
    converged: bool
    iterations: int
    omega: np.ndarray = field(repr=False)
    fs: float = field(repr=False)
    gyro_axes: str = field(default="", repr=False)

    def __str__(self) -> str:
        state = (
            f"steady state after {self.iterations} samples"
            if self.converged
            else (f"no steady state on every axis after {self.iterations} samples (inf: not observable)")
        )
        return (
            f"Kalman-filter index at omega = {_display.vec(self.omega, 'rad/s')}, fs {self.fs:g} Hz: {state}\n"
            f"  steady-state std {_display.vec(self.std, 'rad/s', 3)} per axis, "
            f"index sqrt(trace P) {_display.num(self.value, 3)} rad/s"
        )

    @property
    def value(self) -> float:
        """The index, rad/s: ``sqrt(trace P) = sqrt(sum_i std_i**2)`` of the steady-state
        posterior over the axes without gyro, ``inf`` unless every axis reached a steady state.

        It is the ``kf`` objective of :func:`gfimu.design.optimize` (and the same scale as its
        ``gdop = sqrt(trace pinv(H^T H))`` and ``crb = sqrt(trace CRB(w))``).
        """
        if not self.converged:
            return math.inf
        axes = [i for i in range(3) if "xyz"[i] not in self.gyro_axes]
        return float(np.sqrt(np.sum(np.square(self.std[axes]))))

    @property
    def rms(self) -> float:
        """Deprecated: ``sqrt(mean(std**2))`` over the three axes; use :attr:`value`."""
        _deprecation_warning(
            "KfIndex.rms (sqrt(mean(std**2))) is deprecated, use KfIndex.value "
            "(sqrt(trace P), sqrt(3) times rms without gyros)"
        )
        return float(np.sqrt(np.mean(np.square(self.std))))

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (``value`` is :attr:`value`)."""
        return {
            "omega": self.omega.tolist(),
            "fs": self.fs,
            "gyro_axes": self.gyro_axes,
            "std": [float(v) if math.isfinite(v) else "inf" for v in self.std],
            "value": self.value if math.isfinite(self.value) else "inf",
            "converged": self.converged,
            "iterations": self.iterations,
        }


@legacy_arguments(renamed=SD_RENAMED)
def kf_index(
    layout: Layout,
    omega: object,
    fs: float,
    accel_sd: object,
    *,
    gyro_axes: str = "",
    gyro_sd: object = None,
    q_scale: float = 1.0,
    integration: str = "trapezoid",
    max_iterations: int = 1_000_000,
) -> KfIndex:
    """Steady-state accuracy of the Kalman filter at a constant rate (the paper's future work).

    Iterates the filter's own covariance recursion (prediction and update of :class:`DifferentialAlgebraicEkf`,
    linearised at ``omega``, ``omega_dot = 0``; first order, as the second-order terms vanish in
    steady state) from zero until it stops changing: the posterior standard deviation the filter
    settles to, per axis. An axis without a steady state (not observable at ``omega``) gets
    ``inf``. Unlike the DOPs it accounts for the dynamics (differential equations), the rate
    itself (the algebraic equations measure ``q(w)``, so their information grows with ``|w|``)
    and the sample rate. :attr:`KfIndex.value` is the scalar index, ``sqrt(trace P)``.

    Parameters
    ----------
    layout : Layout
    omega : (3,) array_like
        Nominal rate, rad/s (gyro axes: the nominal reading).
    fs : float
        Sampling rate, Hz.
    accel_sd : float or (N,) array_like
        Accelerometer noise, standard deviation per sample, m/s^2.
    gyro_axes, gyro_sd, q_scale, integration
        As for :class:`DifferentialAlgebraicEkf`.
    max_iterations : int, default 1_000_000
        Cap on the iterations (samples).

    Returns
    -------
    KfIndex

    Examples
    --------
    >>> import gfimu
    >>> lay = gfimu.presets.get("son2026_fig6", l=1.0)
    >>> ix = gfimu.kf_index(lay, [5.8, 5.8, 5.8], fs=1000.0, accel_sd=0.0039)
    >>> ix.converged, bool((ix.std < 1e-4).all())
    (True, True)
    >>> bool(gfimu.kf_index(lay, [0.0, 0.0, 10.0], fs=1000.0, accel_sd=0.0039).std[0] == float("inf"))
    True
    """
    lay = as_layout(layout)
    axes = canonical_gyro_axes(gyro_axes)
    max_iterations = as_count(max_iterations, "max_iterations")
    w = as_vector3(omega, "omega", unit="rad/s")
    rate = as_positive(fs, "fs")
    with named_as_passed(**SD_RENAMED):
        out = _core.kf_index(
            lay.positions,
            lay.directions,
            rate,
            as_each(accel_sd, lay.n, "accel_sd", unit="m/s^2"),
            w,
            gyro_axes=axes,
            gyro_sigma=_gyro_sd(gyro_sd, axes),
            q_scale=as_positive(q_scale, "q_scale"),
            integration=_integration(integration),
            max_iterations=max_iterations,
        )
    return KfIndex(
        std=frozen(out.std),
        posterior=frozen(out.posterior),
        prior=frozen(out.prior),
        converged=bool(out.converged),
        iterations=int(out.iterations),
        omega=frozen(w),
        fs=rate,
        gyro_axes=axes,
    )


# The filter's former name (deprecated: it did not say which of the package's filters it is).
__getattr__ = module_getattr(__name__, {"Ekf": ("gfimu.DifferentialAlgebraicEkf", DifferentialAlgebraicEkf)})
