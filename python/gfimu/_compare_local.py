"""Stand-ins used by ``gfimu compare`` until the simulator lands on main.

TO BE REPLACED (issue #3, branch ``sim``): :func:`truth` and :func:`outputs` by
``gfimu.trajectories`` + ``gfimu.simulate``; :func:`differential_only` by
``gfimu.integrate_differential``; :func:`algebraic_only` by ``gfimu.recover_omega_algebraic``.
They are deliberately small: exact motion of four simple trajectories, white noise only, and
the two baselines of DESIGN §7.2-7.3 written out in numpy. Conventions as ``gfimu.trajectories``:
NED navigation frame, ``f = a - g``, a body at rest senses ``f = -R^T g``.
"""

from __future__ import annotations

import math

import numpy as np

from gfimu import nav
from gfimu._core import GfimuError
from gfimu.layout import Layout

TRAJECTORIES = ("stationary", "spin", "coning", "projectile")
_PAIRS = [(1, 2), (0, 2), (0, 1), (0, 0), (1, 1), (2, 2)]
_LINEAR = [0, 1, 2, 9, 10, 11]


def truth(kind: str, n: int, fs: float, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, omega, omega_dot, f) of trajectory ``kind`` with main rate ``rate`` (rad/s).

    * stationary: at rest, level.
    * spin: constant rate ``rate`` about the body axis (1, 2, 3)/sqrt(14), origin at rest.
    * coning: ``(a cos Wt, a sin Wt, rate/2)``, a = rate/5, W = 2 pi rad/s, origin at rest.
    * projectile: roll ``rate`` about x with 0.3 rad/s pitch/yaw coning at 1 Hz, free flight.
    """
    t = np.arange(n) / fs
    zeros = np.zeros((n, 3))
    if kind == "stationary":
        w, wd = zeros, zeros
    elif kind == "spin":
        w = np.tile(rate * np.array([1.0, 2.0, 3.0]) / math.sqrt(14.0), (n, 1))
        wd = zeros
    elif kind == "coning":
        om, a = 2 * math.pi, rate / 5.0
        w = np.column_stack([a * np.cos(om * t), a * np.sin(om * t), np.full(n, rate / 2.0)])
        wd = np.column_stack([-a * om * np.sin(om * t), a * om * np.cos(om * t), np.zeros(n)])
    elif kind == "projectile":
        om = 2 * math.pi
        w = np.column_stack([np.full(n, rate), 0.3 * np.sin(om * t), 0.3 * np.cos(om * t)])
        wd = np.column_stack([np.zeros(n), 0.3 * om * np.cos(om * t), -0.3 * om * np.sin(om * t)])
    else:
        raise GfimuError(f"trajectory must be one of {', '.join(TRAJECTORIES)}, got {kind!r}")
    if kind == "projectile":
        f = zeros
    else:
        att = nav.strapdown(t, w, zeros, gravity=(0.0, 0.0, 0.0)).q
        f = -np.array([_rotate_back(q, [0.0, 0.0, nav.STANDARD_GRAVITY]) for q in att])
    return t, w, wd, f


def _rotate_back(q: np.ndarray, v: list[float]) -> np.ndarray:
    """R(q)^T v."""
    w, x, y, z = q
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return r.T @ np.asarray(v)


def outputs(
    layout: Layout, w: np.ndarray, wd: np.ndarray, f: np.ndarray, sigma: float, seed: int
) -> np.ndarray:
    """(n, N) outputs ``y = H x`` plus white noise of standard deviation ``sigma``."""
    x = np.column_stack([wd, *(w[:, a] * w[:, b] for a, b in _PAIRS), f])
    y = x @ layout.h_matrix().T
    return y + sigma * np.random.default_rng(seed).standard_normal(y.shape)


def _equations(layout: Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    h = layout.h_matrix()
    a, c = h[:, _LINEAR], h[:, 3:9]
    u, s, vt = np.linalg.svd(a)
    r = int(np.sum(s > max(a.shape) * np.finfo(float).eps * s.max()))
    pinv = vt[:r].T @ np.diag(1.0 / s[:r]) @ u[:, :r].T
    return pinv[:3], c, u[:, r:]


def differential_only(layout: Layout, y: np.ndarray, fs: float, omega0: np.ndarray) -> np.ndarray:
    """Forward Euler on ``wdot = S (y - C q(w))`` (DESIGN §7.3)."""
    s, c, _ = _equations(layout)
    sc = s @ c
    sy = y @ s.T
    out = np.empty((len(y), 3))
    w = np.asarray(omega0, float).copy()
    for k in range(len(y)):
        out[k] = w
        q = np.array([w[a] * w[b] for a, b in _PAIRS])
        w = w + (sy[k] - sc @ q) / fs
        if not np.all(np.isfinite(w)) or np.abs(w).max() > 1e6:
            out[k + 1 :] = np.nan
            break
    return out


def algebraic_only(layout: Layout, y: np.ndarray, omega0: np.ndarray) -> np.ndarray:
    """Per sample: quadratic terms by least squares on the algebraic equations, magnitudes from
    the squares, signs from the cross products where determined, else from the previous
    estimate (DESIGN §7.2)."""
    _, c, null = _equations(layout)
    d = null.T @ c
    q_hat = (y @ null) @ np.linalg.pinv(d).T
    proj = np.linalg.pinv(d) @ d
    cross_known = bool(np.all(np.diag(proj)[:3] > 1 - 1e-6))
    mag = np.sqrt(np.clip(q_hat[:, 3:], 0.0, None))
    out = np.empty((len(y), 3))
    prev = np.asarray(omega0, float)
    signs = [np.array(s) for s in ([1, 1, 1], [1, 1, -1], [1, -1, 1], [1, -1, -1])]
    for k in range(len(y)):
        if cross_known:

            def misfit(sign: np.ndarray, k: int = k) -> float:
                v = sign * mag[k]
                return float(np.sum((np.array([v[1] * v[2], v[0] * v[2], v[0] * v[1]]) - q_hat[k, :3]) ** 2))

            w = min(signs, key=misfit) * mag[k]
            w = -w if w @ prev < 0 else w
        else:
            w = np.where(prev < 0, -mag[k], mag[k])
        out[k] = w
        prev = w
    return out
