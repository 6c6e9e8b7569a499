"""A straightforward numpy implementation of gfimu's angular-rate EKF, for tests and benchmarks.

Written from first principles and independently of gfimu's code: H from the vector formula
``y = d . (f + wdot x r + w x (w x r))``, whitening, ``pinv(A)`` and the left null space of
``A`` by SVD, the full ``N - rank A`` algebraic equations ``z = N^T y`` (no compression), and
the Kalman update in that explicit measurement space (gain by a matrix inverse, Joseph form).
Dropped channels rebuild every matrix for the valid rows by SVD; when the valid rows no longer
determine every linear unknown, the sample gives no process input but its algebraic equations
(the null space of the valid rows of ``A``) still update. Same conventions as ``gfimu.DifferentialAlgebraicEkf``
(see its docstring): trapezoid or Euler prediction, second-order (Gaussian) measurement, gyro
axes as a joint prior each sample, a missing gyro reading's axis estimated like the others when
``A`` determines its angular acceleration. The screening of outliers, fault isolation and the
branch monitor are not modelled: compare on data where they do nothing.
"""

from __future__ import annotations

import numpy as np

PAIRS = [(1, 2), (0, 2), (0, 1), (0, 0), (1, 1), (2, 2)]
LINEAR = [0, 1, 2, 9, 10, 11]


def h_rows(positions: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(N, 12) H: the output for unit values of each variable, by the vector formula."""
    d = directions / np.linalg.norm(directions, axis=1)[:, None]
    rows = np.zeros((len(positions), 12))
    e = np.eye(3)
    for k, (r, dk) in enumerate(zip(positions, d, strict=True)):
        for i in range(3):
            rows[k, i] = dk @ np.cross(e[i], r)  # wdot_i
            rows[k, 9 + i] = dk[i]  # f_i

        # Quadratic terms: w x (w x r) = (w.r) w - |w|^2 r is bilinear in w; polarise it.
        def centripetal(a, b, r=r, dk=dk):
            return dk @ (0.5 * (np.cross(a, np.cross(b, r)) + np.cross(b, np.cross(a, r))))

        for col, (a, b) in enumerate(PAIRS):
            rows[k, 3 + col] = centripetal(e[a], e[b]) * (1.0 if a == b else 2.0)
    return rows


def quad(w: np.ndarray) -> np.ndarray:
    return np.array([w[a] * w[b] for a, b in PAIRS])


def dquad(w: np.ndarray) -> np.ndarray:
    j = np.zeros((6, 3))
    for i, (a, b) in enumerate(PAIRS):
        j[i, a] += w[b]
        j[i, b] += w[a]
    return j


def quad_bias(p: np.ndarray) -> np.ndarray:
    return np.array([p[a, b] for a, b in PAIRS])


def sigma2(p: np.ndarray) -> np.ndarray:
    """Covariance of q(w) beyond first order for Gaussian w with covariance p (Isserlis)."""
    s = np.zeros((6, 6))
    for i, (a, b) in enumerate(PAIRS):
        for j, (c, d) in enumerate(PAIRS):
            s[i, j] = p[a, c] * p[b, d] + p[a, d] * p[b, c]
    return s


class Equations:
    """pinv(A) rows (every axis whose angular acceleration A determines) and the null space for
    the whitened rows ``hw``."""

    def __init__(self, hw: np.ndarray):
        a = hw[:, LINEAR]
        self.c = hw[:, 3:9]
        u, s, vt = np.linalg.svd(a, full_matrices=True)
        n = a.shape[0]
        tol = max(n, 6) * np.finfo(float).eps * (s.max() if s.size else 0.0)
        r = int(np.sum(s > tol))
        self.rank = r
        self.pinv = vt[:r].T @ np.diag(1.0 / s[:r]) @ u[:, :r].T
        self.null = u[:, r:]
        # wdot_i is determined when e_i lies in the row space of A.
        proj = vt[:r].T @ vt[:r]
        self.determined = [bool(abs(proj[i, i] - 1.0) < 1e-9) for i in range(3)]
        self.s = np.zeros((3, n))
        for i in range(3):
            if self.determined[i]:
                self.s[i] = self.pinv[i]
        self.d = self.null.T @ self.c


class NumpyEkf:
    """The reference filter. Arguments as :class:`gfimu.DifferentialAlgebraicEkf` (arrays already broadcast)."""

    def __init__(
        self,
        positions,
        directions,
        fs,
        accel_sd,
        omega0,
        p0,
        *,
        gyro_axes="",
        gyro_sd=None,
        accel_range=None,
        q_scale=1.0,
        hold_q_factor=100.0,
        integration="trapezoid",
        second_order=True,
    ):
        positions = np.asarray(positions, float)
        directions = np.asarray(directions, float)
        self.n = len(positions)
        self.h = h_rows(positions, directions)
        self.wt = 1.0 / np.broadcast_to(np.asarray(accel_sd, float), (self.n,))
        self.range = np.full(self.n, np.inf) if accel_range is None else np.asarray(accel_range, float)
        self.gyro = [i for i in range(3) if "xyz"[i] in gyro_axes]
        self.state_axes = [i for i in range(3) if i not in self.gyro]
        self.mask = np.array([0.0 if i in self.gyro else 1.0 for i in range(3)])
        self.gvar = np.zeros(3)
        if gyro_sd is not None:
            self.gvar[self.gyro] = np.asarray(gyro_sd, float) ** 2
        self.dt = 1.0 / fs
        self.q_scale = q_scale
        self.hold = hold_q_factor
        self.trapezoid = integration == "trapezoid"
        self.second_order = second_order
        self.full = Equations(self.h * self.wt[:, None])
        e = np.diag(self.mask)
        self.p0 = e @ np.asarray(p0, float) @ e
        self.omega0 = np.asarray(omega0, float).copy()
        self.reset()

    def reset(self):
        self.w = self.omega0.copy()
        self.p = self.p0.copy()
        self.started = False
        self.input = None
        self.prev_fresh = False

    def _input(self, y, valid):
        """(process input or None, algebraic equations or None) of the valid channels."""
        hw = (self.h * self.wt[:, None])[valid]
        eq = self.full if valid.all() else Equations(hw)
        if np.count_nonzero(valid) <= eq.rank:
            return None, None
        yw = (y * self.wt)[valid]
        meas = (eq, yw)
        if eq.rank < self.full.rank:
            return None, meas
        return (eq.s @ yw, eq.s @ eq.c, eq.s @ eq.s.T), meas

    def _predict(self, in0, in1, g3, factor, mask):
        dt, mu, p = self.dt, self.w, self.p
        e = np.diag(mask)

        def mix(a):
            return np.where(mask > 0, a, g3)

        u0, sc0, sst0 = in0
        sc0 = e @ sc0
        d1 = e @ (u0 - sc0 @ quad(mu))
        fe = e - dt * sc0 @ dquad(mu)
        euler = mix(mu + dt * d1)
        ge = np.eye(3) - e
        if self.trapezoid:
            u1, sc1, sst1 = in1
            sc1 = e @ sc1
            d2 = e @ (u1 - sc1 @ quad(euler))
            w = mix(mu + 0.5 * dt * (d1 + d2))
            a1 = sc1 @ dquad(euler)
            f = e - 0.5 * dt * (sc0 @ dquad(mu) + a1 @ fe)
            gm = ge - 0.5 * dt * a1 @ ge
            q = 0.5 * dt**2 * e @ (sst0 + sst1) @ e
        else:
            w, f, gm, q = euler, fe, ge, dt**2 * e @ sst0 @ e
        p = f @ p @ f.T + gm @ np.diag(self.gvar) @ gm.T + factor * self.q_scale * q
        return w, 0.5 * (p + p.T)

    def step(self, y, gyro=()):
        """One sample; returns (omega, covariance, nis, dof)."""
        y = np.asarray(y, float)
        g3 = self.w.copy()
        mask = self.mask.copy()
        for j, axis in enumerate(self.gyro):
            if np.isfinite(gyro[j]):
                g3[axis] = gyro[j]
            elif self.full.determined[axis]:
                mask[axis] = 1.0  # estimated from the accelerometers for this sample
        valid = np.isfinite(y) & (np.abs(np.where(np.isfinite(y), y, 0.0)) < self.range)
        now, meas = self._input(y, valid) if valid.any() else (None, None)
        fresh = now is not None
        if self.started:
            in0 = self.input if self.input is not None else now
            if in0 is None:
                in0 = (np.zeros(3), np.zeros((3, 6)), np.zeros((3, 3)))
            in1 = now if now is not None else in0
            factor = 1.0 if (fresh and self.prev_fresh) else self.hold
            mu, p = self._predict(in0, in1, g3, factor, mask)
        else:
            mu = np.where(mask > 0, self.w, g3)
            p = self.p.copy()
            for i in range(3):
                if mask[i] == 0.0:
                    p[i, :] = 0.0
                    p[:, i] = 0.0
                    p[i, i] = self.gvar[i]
                elif p[i, i] == 0.0:
                    p[i, i] = max(self.p0[i, i], 1.0)
        nis, dof = np.nan, 0
        if meas is not None:
            eq, yw = meas
            d = eq.d
            if d.shape[0] > 0 and np.abs(d).max() > 0:
                qp = quad(mu) + (quad_bias(p) if self.second_order else 0.0)
                nu = eq.null.T @ yw - d @ qp
                hm = d @ dquad(mu)
                r = np.eye(len(nu)) + (d @ sigma2(p) @ d.T if self.second_order else 0.0)
                s = hm @ p @ hm.T + r
                k = p @ hm.T @ np.linalg.inv(s)
                mu = mu + k @ nu
                ikh = np.eye(3) - k @ hm
                p = ikh @ p @ ikh.T + k @ r @ k.T
                p = 0.5 * (p + p.T)
                nis = float(nu @ np.linalg.solve(s, nu))
                dof = len(nu)
        self.w, self.p = mu, p
        self.started = True
        if now is not None:
            self.input = now
        self.prev_fresh = fresh
        return mu.copy(), p.copy(), nis, dof

    def run(self, y, gyro=None):
        n = len(y)
        out = np.zeros((n, 3))
        cov = np.zeros((n, 3, 3))
        nis = np.zeros(n)
        dof = np.zeros(n, int)
        for k in range(n):
            g = () if gyro is None else gyro[k]
            out[k], cov[k], nis[k], dof[k] = self.step(y[k], g)
        return out, cov, nis, dof
