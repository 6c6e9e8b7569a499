"""Strapdown navigation: how angular-rate error becomes attitude, velocity and position error.

:func:`strapdown` integrates body rates and specific force into attitude (quaternion), velocity
and position; :func:`attitude_error` compares two attitude histories.

Frames and conventions
----------------------
* Navigation frame: local level **NED** (z down), treated as inertial and flat (no Earth rate,
  no transport rate, constant gravity). Gravity defaults to ``(0, 0, +9.80665)`` m/s^2 and the
  specific force is ``f = a - g``: a body at rest and level senses ``f = (0, 0, -9.80665)``
  (as in :mod:`gfimu.trajectories`).
* Attitude: unit quaternion ``q = [w, x, y, z]`` (scalar first, Hamilton) of the rotation body
  -> navigation (``v_n = R(q) v_b``). Note that scipy's ``Rotation.from_quat`` takes scalar-last
  ``[x, y, z, w]``.
* Second-order (trapezoidal) integration between samples; exact attitude for a constant rate.

Example
-------
>>> import numpy as np, gfimu
>>> t = np.linspace(0.0, 1.0, 1001)
>>> nav = gfimu.nav.strapdown(t, np.tile([0.0, 0.0, np.pi], (1001, 1)), np.zeros((1001, 3)), gravity=(0, 0, 0))
>>> np.round(nav.q[-1], 12).tolist()  # half a turn about z
[0.0, 0.0, 0.0, 1.0]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gfimu import _core, _display
from gfimu._arrays import as_float_array, contiguous, frozen
from gfimu._core import GfimuError

__all__ = ["STANDARD_GRAVITY", "Navigation", "attitude_error", "strapdown"]

#: Standard gravity (m/s^2).
STANDARD_GRAVITY: float = _core.STANDARD_GRAVITY


@dataclass(frozen=True)
class Navigation:
    """The result of :func:`strapdown` (read-only arrays).

    Attributes
    ----------
    t : (n,) ndarray
        Times, s.
    q : (n, 4) ndarray
        Attitude quaternions body -> NED, scalar first.
    v : (n, 3) ndarray
        Velocity in NED, m/s.
    p : (n, 3) ndarray
        Position in NED, m.
    """

    t: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    v: np.ndarray = field(repr=False)
    p: np.ndarray = field(repr=False)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    def __repr__(self) -> str:
        return f"Navigation(n={self.n})"

    def __str__(self) -> str:
        if self.n == 0:
            return "strapdown navigation of 0 samples"
        return (
            f"strapdown navigation of {self.n} samples, t = {_display.num(self.t[0])} to "
            f"{_display.num(self.t[-1])} s; at the end:\n"
            f"  attitude q {_display.vec(self.q[-1])} (body -> NED, scalar first)\n"
            f"  velocity {_display.vec(self.v[-1], 'm/s')} (NED)\n"
            f"  position {_display.vec(self.p[-1], 'm')} (NED)"
        )


def _rows(value: object, name: str, n: int, width: int) -> np.ndarray:
    arr = as_float_array(value, name)
    if arr.shape != (n, width):
        raise GfimuError(f"{name} must have shape ({n}, {width}), got {arr.shape}")
    return contiguous(arr, name)


def _fixed(value: object, name: str, width: int) -> np.ndarray:
    arr = as_float_array(value, name)
    if arr.shape != (width,):
        raise GfimuError(f"{name} must have {width} entries, got shape {arr.shape}")
    return contiguous(arr, name)


def strapdown(
    t: object,
    omega: object,
    f: object,
    q0: object = (1.0, 0.0, 0.0, 0.0),
    v0: object = (0.0, 0.0, 0.0),
    p0: object = (0.0, 0.0, 0.0),
    *,
    gravity: object = (0.0, 0.0, STANDARD_GRAVITY),
) -> Navigation:
    """Integrate attitude, velocity and position from body rates and specific force.

    Parameters
    ----------
    t : (n,) array_like
        Sample times, s, strictly increasing (any spacing).
    omega : (n, 3) array_like
        Body angular rate, rad/s (e.g. an estimator's output).
    f : (n, 3) array_like
        Specific force at the body origin, body frame, m/s^2.
    q0 : (4,) array_like, default identity
        Initial attitude body -> NED, scalar first (normalised).
    v0, p0 : (3,) array_like, default 0
        Initial velocity (m/s) and position (m) in NED.
    gravity : (3,) array_like
        Gravity in NED, m/s^2.

    Returns
    -------
    Navigation
        Row k is the state at ``t[k]``.

    Raises
    ------
    GfimuError
        For wrong shapes, non-finite values, times that do not increase, a zero ``q0``.
    """
    tt = as_float_array(t, "t", ndim=1)
    n = tt.shape[0]
    out = _core.strapdown(
        contiguous(tt, "t"),
        _rows(omega, "omega", n, 3),
        _rows(f, "f", n, 3),
        _fixed(q0, "q0", 4),
        _fixed(v0, "v0", 3),
        _fixed(p0, "p0", 3),
        _fixed(gravity, "gravity", 3),
    )
    return Navigation(t=frozen(tt), q=frozen(out.q), v=frozen(out.v), p=frozen(out.p))


def attitude_error(q: object, q_ref: object) -> np.ndarray:
    """Rotation angle between two attitude histories, rad in [0, pi].

    Parameters
    ----------
    q, q_ref : (n, 4) array_like
        Quaternions, scalar first (normalised here).

    Returns
    -------
    (n,) ndarray
    """
    a = as_float_array(q, "q")
    if a.ndim != 2 or a.shape[1] != 4:
        raise GfimuError(f"q must have shape (n, 4), got {a.shape}")
    b = _rows(q_ref, "q_ref", a.shape[0], 4)
    return _core.attitude_errors(contiguous(a, "q"), b)
