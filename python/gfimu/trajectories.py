"""Trajectories: the exact body-frame motion that drives the simulator.

A trajectory gives, at any time ``t`` (s), the angular rate ``omega`` (rad/s), the angular
acceleration ``omega_dot`` (rad/s^2, analytic: never a finite difference) and the specific force
``f`` at the origin (m/s^2), all in the body frame: the inputs of the measurement model (Eq. 2).
The objects here are small frozen descriptions; the evaluation runs in the Rust core.

Frames
------
The navigation frame is treated as inertial (Earth rate ignored) with z pointing **down**
(NED). Gravity is ``(0, 0, +g)`` in it and the specific force is ``f = a - g``, so a body at
rest and level senses ``f = (0, 0, -g)``: hence :func:`stationary`'s default
``f=(0, 0, -9.80665)`` (body z axis down). Trajectories with a moving attitude (:func:`spin`,
:func:`coning`, :func:`sinusoidal`) keep the origin at rest and rotate the gravity reaction into
the body frame; :func:`projectile` is in free flight, where gravity is not sensed.

Example
-------
>>> import gfimu
>>> m = gfimu.trajectories.spin(rate=10.0).evaluate([0.0, 0.5])
>>> m.omega[1].tolist(), m.f[0].tolist()
([0.0, 0.0, 10.0], [0.0, 0.0, -9.80665])
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gfimu import _core
from gfimu._arrays import as_finite, as_float_array, as_vector3, frozen, shown
from gfimu._core import GfimuError

__all__ = [
    "STANDARD_GRAVITY",
    "Coning",
    "Motion",
    "Projectile",
    "Sampled",
    "Sinusoidal",
    "Spin",
    "Stationary",
    "Trajectory",
    "coning",
    "from_arrays",
    "projectile",
    "sinusoidal",
    "spin",
    "stationary",
]

#: Standard gravity (m/s^2).
STANDARD_GRAVITY = 9.80665

_REST = (0.0, 0.0, -STANDARD_GRAVITY)


def _vec3(value: object, name: str) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in as_vector3(value, name))
    return (x, y, z)


def _non_negative(value: object, name: str) -> float:
    v = as_finite(value, name)
    if v < 0:
        raise GfimuError(f"{name} must be non-negative, got {v}")
    return v


@dataclass(frozen=True)
class Motion:
    """The motion at the times ``t``.

    Attributes
    ----------
    t : (n,) ndarray
        Times, s.
    omega : (n, 3) ndarray
        Angular rate, rad/s (body frame).
    omega_dot : (n, 3) ndarray
        Angular acceleration, rad/s^2.
    f : (n, 3) ndarray
        Specific force at the origin, m/s^2.
    """

    t: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray
    f: np.ndarray

    def variables(self) -> np.ndarray:
        """(n, 12) the 12 variables of :data:`gfimu.VARIABLES` (the truth of an estimate)."""
        w = self.omega
        quad = np.column_stack(
            [
                w[:, 1] * w[:, 2],
                w[:, 0] * w[:, 2],
                w[:, 0] * w[:, 1],
                w[:, 0] ** 2,
                w[:, 1] ** 2,
                w[:, 2] ** 2,
            ]
        )
        return np.column_stack([self.omega_dot, quad, self.f])


class Trajectory:
    """Base of the trajectory descriptions. Use the constructor functions of this module."""

    kind: str = ""

    def _params(self) -> tuple[float, ...]:
        raise NotImplementedError

    def _samples(self) -> tuple[np.ndarray, ...] | None:
        return None

    def _core_args(self) -> tuple[str, list[float], Any]:
        return self.kind, list(self._params()), self._samples()

    def _validate(self) -> None:
        # The core checks everything once (and raises GfimuError naming the argument).
        kind, params, samples = self._core_args()
        _core.trajectory_motion(kind, params, np.zeros(0), samples)

    @property
    def start_time(self) -> float:
        """Time (s) of a simulation's first sample: 0, or the first sample of :func:`from_arrays`."""
        return 0.0

    def _span(self) -> tuple[float, float]:
        """Times at which the motion is defined (all times for the analytic trajectories)."""
        return (-math.inf, math.inf)

    @property
    def end_time(self) -> float:
        """Last time (s) the trajectory defines (``inf`` for analytic trajectories)."""
        return math.inf

    def evaluate(self, t: object) -> Motion:
        """The exact motion at times ``t``.

        Parameters
        ----------
        t : float or (n,) array_like
            Times, s (within ``[start_time, end_time]``).

        Returns
        -------
        Motion
        """
        times = np.atleast_1d(as_float_array(t, "t"))
        if times.ndim != 1 or not np.all(np.isfinite(times)):
            raise GfimuError("t must be a finite number or a 1-D array of finite times")
        kind, params, samples = self._core_args()
        lo, hi = self._span()
        slack = 1e-9 * max(1.0, abs(lo) if math.isfinite(lo) else 0.0, abs(hi) if math.isfinite(hi) else 0.0)
        if times.size and (times.min() < lo - slack or times.max() > hi + slack):
            raise GfimuError(
                f"t must lie in [{lo}, {hi}] s for this trajectory, got [{times.min()}, {times.max()}]"
            )
        d = _core.trajectory_motion(kind, params, np.ascontiguousarray(times), samples)
        return Motion(frozen(times), frozen(d.omega), frozen(d.omega_dot), frozen(d.f))


@dataclass(frozen=True)
class Stationary(Trajectory):
    """At rest: ``omega = omega_dot = 0``, constant specific force ``f`` (m/s^2, body frame)."""

    f: tuple[float, float, float] = _REST
    kind = "stationary"

    def __post_init__(self) -> None:
        object.__setattr__(self, "f", _vec3(self.f, "f"))

    def _params(self) -> tuple[float, ...]:
        return self.f


@dataclass(frozen=True)
class Spin(Trajectory):
    """Constant rate about a fixed axis through the origin, origin at rest (a rate table).

    ``omega = rate * axis``, ``omega_dot = 0``, ``f(t) = R(axis, -rate t) f`` (the gravity
    reaction, fixed in the navigation frame, seen rotating in the body).
    """

    rate: float = 10.0
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    f: tuple[float, float, float] = _REST
    kind = "spin"

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate", as_finite(self.rate, "rate"))
        object.__setattr__(self, "axis", _vec3(self.axis, "axis"))
        object.__setattr__(self, "f", _vec3(self.f, "f"))
        self._validate()

    def _params(self) -> tuple[float, ...]:
        return (self.rate, *self.axis, *self.f)


@dataclass(frozen=True)
class Coning(Trajectory):
    """Classical coning: the body z axis traces a cone of ``half_angle`` about the vertical.

    Attitude quaternion ``[cos(b/2), sin(b/2) cos(W t), sin(b/2) sin(W t), 0]`` (W = ``rate``,
    b = ``half_angle``); ``omega = W [-sin b sin Wt, sin b cos Wt, -(1 - cos b)]``,
    ``omega_dot = W^2 [-sin b cos Wt, -sin b sin Wt, 0]``, origin at rest,
    ``f = C_nb^T (0, 0, -gravity)``.
    """

    rate: float = 2.0 * math.pi
    half_angle: float = 0.1
    gravity: float = STANDARD_GRAVITY
    kind = "coning"

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate", as_finite(self.rate, "rate"))
        object.__setattr__(self, "half_angle", as_finite(self.half_angle, "half_angle"))
        object.__setattr__(self, "gravity", _non_negative(self.gravity, "gravity"))

    def _params(self) -> tuple[float, ...]:
        return (self.rate, self.half_angle, self.gravity)


_ANGLES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class Sinusoidal(Trajectory):
    """Euler-angle motion (z-y-x: ``C_nb = Rz(yaw) Ry(pitch) Rx(roll)``).

    Each angle ``a(t) = offset + rate t + amplitude sin(2 pi frequency_hz t + phase)``; the
    tuples hold (roll, pitch, yaw) in rad, rad/s, rad, Hz, rad. The rate follows from the exact
    Euler kinematics, ``omega = [roll' - yaw' sin(pitch), ...]``, and
    ``f = f_body + C_nb^T (0, 0, -gravity)``.
    """

    amplitude: tuple[float, float, float] = (0.3, 0.2, 0.1)
    frequency_hz: tuple[float, float, float] = (0.7, 0.5, 0.3)
    phase: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    f_body: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gravity: float = STANDARD_GRAVITY
    kind = "euler"

    def __post_init__(self) -> None:
        for name in ("amplitude", "frequency_hz", "phase", "rate", "offset", "f_body"):
            object.__setattr__(self, name, _vec3(getattr(self, name), name))
        object.__setattr__(self, "gravity", _non_negative(self.gravity, "gravity"))

    def _params(self) -> tuple[float, ...]:
        out: list[float] = []
        for i in range(3):  # roll, pitch, yaw: offset, rate, amplitude, frequency, phase
            out += [self.offset[i], self.rate[i], self.amplitude[i], self.frequency_hz[i], self.phase[i]]
        return (*out, *self.f_body, self.gravity)


@dataclass(frozen=True)
class Projectile(Sinusoidal):
    """A spin-stabilised projectile in free flight (see :func:`projectile`)."""


@dataclass(frozen=True, eq=False)
class Sampled(Trajectory):
    """User samples of the motion, linearly interpolated between them (exact at the samples)."""

    t: np.ndarray = field(repr=False)
    omega: np.ndarray = field(repr=False)
    omega_dot: np.ndarray = field(repr=False)
    f: np.ndarray = field(repr=False)
    kind = "sampled"

    def __post_init__(self) -> None:
        t = as_float_array(self.t, "t", ndim=1)
        n = t.shape[0]
        if n == 0:
            raise GfimuError("t must hold at least one time")
        for name in ("omega", "omega_dot", "f"):
            arr = as_float_array(getattr(self, name), name)
            if arr.ndim != 2 or arr.shape[1] != 3:
                raise GfimuError(f"{name} must have shape (n, 3), got {arr.shape}")
            if arr.shape[0] != n:
                raise GfimuError(
                    f"{name} must have one row per time in t: t has {n} samples, {name} has {arr.shape[0]}"
                )
            object.__setattr__(self, name, frozen(arr))
        object.__setattr__(self, "t", frozen(t))
        self._validate()

    def _params(self) -> tuple[float, ...]:
        return ()

    def _samples(self) -> tuple[np.ndarray, ...]:
        return (self.t, self.omega, self.omega_dot, self.f)

    @property
    def start_time(self) -> float:
        return float(self.t[0])

    @property
    def end_time(self) -> float:
        return float(self.t[-1])

    def _span(self) -> tuple[float, float]:
        return (self.start_time, self.end_time)

    @property
    def fs(self) -> float | None:
        """The sampling rate (Hz) if ``t`` is uniform (to 1e-9 relative), else None."""
        if self.t.shape[0] < 2:
            return None
        dt = np.diff(self.t)
        if np.ptp(dt) > 1e-9 * dt.mean():
            return None
        return float(1.0 / dt.mean())


def stationary(f: object = _REST) -> Stationary:
    """At rest with specific force ``f`` (m/s^2, body frame; default level, z down)."""
    return Stationary(f)  # type: ignore[arg-type]


def spin(rate: float = 10.0, axis: object = (0.0, 0.0, 1.0), *, f: object = _REST) -> Spin:
    """Constant spin at ``rate`` (rad/s) about ``axis`` (body frame, normalised).

    Parameters
    ----------
    rate : float, default 10.0
        Angular rate, rad/s.
    axis : (3,) array_like, default (0, 0, 1)
        Spin axis; the default is vertical, so gravity stays along body z.
    f : (3,) array_like, default (0, 0, -9.80665)
        Specific force at t = 0, m/s^2; it rotates with the body about ``axis``.
    """
    return Spin(rate, axis, f)  # type: ignore[arg-type]


def coning(
    rate: float = 2.0 * math.pi, half_angle: float = 0.1, *, gravity: float = STANDARD_GRAVITY
) -> Coning:
    """Classical coning at ``rate`` (rad/s, default one cone per second) with ``half_angle`` (rad).

    The standard test motion of strapdown algorithms: a non-zero, time-varying ``omega`` and
    ``omega_dot`` on all axes with a constant component ``-rate (1 - cos half_angle)`` along z.
    """
    return Coning(rate, half_angle, gravity)


def sinusoidal(
    *,
    amplitude: object = (0.3, 0.2, 0.1),
    frequency_hz: object = (0.7, 0.5, 0.3),
    phase: object = (0.0, 0.0, 0.0),
    rate: object = (0.0, 0.0, 0.0),
    offset: object = (0.0, 0.0, 0.0),
    f_body: object = (0.0, 0.0, 0.0),
    gravity: float = STANDARD_GRAVITY,
) -> Sinusoidal:
    """Sinusoidal (roll, pitch, yaw) angles about an origin at rest; see :class:`Sinusoidal`.

    Parameters
    ----------
    amplitude : (3,) array_like, rad
    frequency_hz : (3,) array_like, Hz
    phase : (3,) array_like, rad
    rate : (3,) array_like, rad/s
        Constant part of each angle's rate.
    offset : (3,) array_like, rad
    f_body : (3,) array_like, m/s^2
        Specific force fixed in the body, added to the gravity reaction.
    gravity : float, m/s^2
    """
    return Sinusoidal(amplitude, frequency_hz, phase, rate, offset, f_body, gravity)  # type: ignore[arg-type]


def projectile(
    roll_rate_hz: float = 20.0,
    *,
    pitch_yaw_hz: float = 1.0,
    pitch_yaw_amplitude: float = 0.05,
    f: object = (-20.0, 0.0, 0.0),
    gravity: float = 0.0,
) -> Projectile:
    """A spin-stabilised projectile: fast roll about body x with slow coning of the nose.

    Roll angle ``2 pi roll_rate_hz t``; yaw ``A sin(2 pi F t)`` and pitch ``A cos(2 pi F t)``
    (A = ``pitch_yaw_amplitude``, F = ``pitch_yaw_hz``): the nose circles at F with angular
    radius A, the slow precession of a spinning shell or rocket.

    Parameters
    ----------
    roll_rate_hz : float, default 20.0
        Roll (spin) rate, rev/s (20 rev/s = 125.7 rad/s, beyond most MEMS gyros' range).
    pitch_yaw_hz : float, default 1.0
        Coning frequency of the nose, Hz.
    pitch_yaw_amplitude : float, default 0.05
        Coning amplitude, rad (about 2.9 deg).
    f : (3,) array_like, default (-20, 0, 0)
        Body-frame specific force, m/s^2: axial drag deceleration (in free flight gravity is
        not sensed).
    gravity : float, default 0
        Sensed gravity reaction, m/s^2 (set 9.80665 for a spin test on the ground).
    """
    roll = as_finite(roll_rate_hz, "roll_rate_hz")
    fy = _non_negative(pitch_yaw_hz, "pitch_yaw_hz")
    amp = _non_negative(pitch_yaw_amplitude, "pitch_yaw_amplitude")
    for name, v in (("roll_rate_hz", roll), ("pitch_yaw_hz", fy)):
        if not math.isfinite(2.0 * math.pi * v):
            raise GfimuError(f"{name} = {shown(v)} rev/s overflows as a rate in rad/s")
    return Projectile(
        amplitude=(0.0, amp, amp),
        frequency_hz=(0.0, fy, fy),
        phase=(0.0, math.pi / 2.0, 0.0),
        rate=(2.0 * math.pi * roll, 0.0, 0.0),
        offset=(0.0, 0.0, 0.0),
        f_body=f,  # type: ignore[arg-type]
        gravity=gravity,
    )


def from_arrays(t: object, omega: object, omega_dot: object, f: object) -> Sampled:
    """A trajectory from your own samples (e.g. a 6-DoF simulation or a reference IMU).

    Parameters
    ----------
    t : (n,) array_like
        Strictly increasing times, s.
    omega : (n, 3) array_like
        Angular rate, rad/s (body frame).
    omega_dot : (n, 3) array_like
        Angular acceleration, rad/s^2 (give the derivative of ``omega``; it is not checked).
    f : (n, 3) array_like
        Specific force at the origin, m/s^2.

    Between samples the motion is interpolated linearly; at the sample times it is exact. With
    uniform ``t``, :func:`gfimu.simulate` defaults to the samples' own rate and length.
    """
    return Sampled(t, omega, omega_dot, f)  # type: ignore[arg-type]
