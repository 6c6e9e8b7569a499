"""A straightforward numpy implementation of gfimu's rate tracker, for tests and benchmarks.

Written from the measurement model, independently of the core's sufficient statistics: each
channel's prediction ``d . (s + a x r + w x (w x r))`` and its Jacobian row in ``[w, a, s]``, the
full 12-unknown Gauss-Newton normal equations over ``[w, wdot, a, s]`` solved as they stand (no
Schur complement) from the nuisance ``[a, s]`` that minimises the cost at each iterate's
``[w, wdot]`` (variable projection), the Rauch-Tung-Striebel smoother in its textbook form.
Same conventions as ``gfimu.estimate_rate`` (see ``gfimu.rate``).
"""

from __future__ import annotations

import numpy as np

# The Gauss-Newton update ends at a step of this size in units of its posterior covariance
# (the tracker's tolerance: a hundredth of a standard deviation).
FILTER_STEP_TOL = 1e-4


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class NumpyTracker:
    def __init__(
        self,
        positions,
        directions,
        accel_sd,
        fs,
        *,
        jerk_psd,
        rate_noise,
        wdot_noise,
        noise="static",
        noise_floor=0.0,
        noise_per_rate=0.0,
        noise_gain=0.1,
        iterations=4,
        gyro_directions=None,
        gyro_sd=None,
        gyro_range=np.inf,
    ):
        self.r = np.asarray(positions, float)
        d = np.asarray(directions, float)
        self.d = d / np.linalg.norm(d, axis=1)[:, None]
        self.var = np.broadcast_to(np.asarray(accel_sd, float) ** 2, (len(self.r),)).copy()
        self.rms = float(np.sqrt(self.var.mean()))
        dt = 1.0 / fs
        self.f = np.eye(6)
        self.f[:3, 3:] = dt * np.eye(3)
        i3 = np.eye(3)
        self.q = jerk_psd * np.block([[dt**3 / 3 * i3, dt**2 / 2 * i3], [dt**2 / 2 * i3, dt * i3]])
        self.q[:3, :3] += rate_noise**2 * i3
        self.snu2 = wdot_noise**2
        self.noise, self.floor, self.per_rate, self.gain = noise, noise_floor, noise_per_rate, noise_gain
        self.iterations = iterations
        self.gyro = None
        if gyro_directions is not None:
            g = np.asarray(gyro_directions, float)
            self.gyro = (g / np.linalg.norm(g, axis=1)[:, None], np.asarray(gyro_sd, float) ** 2, gyro_range)
        self.gamma = 1.0

    def predict_channels(self, w, a, s):
        """Every channel's output for rate w, angular acceleration a and specific force s."""
        return np.array(
            [
                dk @ (s + np.cross(a, rk) + np.cross(w, np.cross(w, rk)))
                for rk, dk in zip(self.r, self.d, strict=True)
            ]
        )

    def jacobian(self, w):
        """(N, 9) rows d/d[w, a, s] of the channels at w."""
        rows = []
        for rk, dk in zip(self.r, self.d, strict=True):
            # d/dw of d . (w x (w x r)) = d . ((w.r) w - |w|^2 r)
            jw = (w @ rk) * dk + (dk @ w) * rk - 2.0 * (dk @ rk) * w
            ja = np.cross(rk, dk)  # d . (a x r) = a . (r x d)
            rows.append(np.r_[jw, ja, dk])
        return np.array(rows)

    def _gamma(self, w):
        if self.noise == "motion":
            return max(1.0, ((self.floor + self.per_rate * np.linalg.norm(w)) / self.rms) ** 2)
        if self.noise == "adaptive":
            return self.gamma
        return 1.0

    def _gyro_info(self, z):
        if self.gyro is None or z is None:
            return np.zeros((3, 3)), np.zeros(3)
        g, v, rng = self.gyro
        ok = np.isfinite(z) & (np.abs(np.where(np.isfinite(z), z, 0.0)) < rng)
        lg = (g[ok] / v[ok][:, None]).T @ g[ok]
        return lg, (g[ok] / v[ok][:, None]).T @ z[ok]

    def _gyro_bounds(self, z):
        """The saturated channels as bounds ``e . w >= r`` (``e = sign(z) g``), with 1/sigma^2."""
        if self.gyro is None or z is None:
            return np.zeros((0, 3)), np.zeros(0), np.zeros(0)
        g, v, rng = self.gyro
        rng = np.broadcast_to(rng, np.shape(z))
        zz = np.where(np.isfinite(z), z, 0.0)
        sat = np.isfinite(z) & (np.abs(zz) >= rng)
        return np.sign(zz[sat])[:, None] * g[sat], 1.0 / v[sat], rng[sat]

    def update(self, x0, p0, y, z=None):
        ok = np.isfinite(y)
        gamma = self._gamma(x0[:3])
        wts = 1.0 / (self.var[ok] * gamma)
        lg, bg = self._gyro_info(z)
        eb, wb, rb = self._gyro_bounds(z)
        p_inv = np.linalg.inv(p0)
        zx = np.r_[x0, x0[3:], np.zeros(3)]  # [w, wdot, a, s]
        # Gauss-Newton without the saturated gyros' bounds; where the estimate breaks one, its
        # rate reflected through each such channel's plane whose sign it gets wrong, then
        # Gauss-Newton again with the bounds' violated rows (which do not enter the covariance).
        zx, free = self._iterate(zx, x0, p_inv, y, ok, wts, lg, bg, None)
        if np.any(rb - eb @ zx[:3] > 0):
            for e in eb:
                if e @ zx[:3] < 0:
                    zx[:3] = zx[:3] - 2 * (e @ zx[:3]) * e / (e @ e)
            zx, free = self._iterate(zx, x0, p_inv, y, ok, wts, lg, bg, (eb, wb, rb))
        cov = np.linalg.inv(free)[:6, :6]
        zx[6:] = self._nuisance(zx[:6], y, ok, wts)
        w, a, s = zx[:3], zx[6:9], zx[9:]
        res = y[ok] - self.predict_channels(w, a, s)[ok]
        cost = float(np.sum(wts * res**2))
        dof = int(ok.sum()) - 9
        if self.noise == "adaptive":
            self.gamma = max(1.0, (1 - self.gain) * self.gamma + self.gain * cost / dof * gamma)
        return zx[:6], 0.5 * (cov + cov.T), cost / dof, gamma

    def _nuisance(self, x, y, ok, wts):
        """The ``[a, s]`` minimising ``sum wts (y - h)^2 + |a - wdot|^2 / wdot_noise^2`` at the state x."""
        j = self.jacobian(x[:3])[ok][:, 3:]
        res = y[ok] - self.predict_channels(x[:3], np.zeros(3), np.zeros(3))[ok]
        big = (j * wts[:, None]).T @ j
        big[:3, :3] += np.eye(3) / self.snu2
        g = (j * wts[:, None]).T @ res
        g[:3] += x[3:6] / self.snu2
        return np.linalg.solve(big, g)

    def _iterate(self, zx, x0, p_inv, y, ok, wts, lg, bg, bounds):
        """Up to ``iterations`` Gauss-Newton steps; the state and the last normal matrix
        without the bounds."""
        free = None
        for _ in range(self.iterations):
            # The nuisance [a, s] at its minimum given [w, wdot] (the outputs are linear in it).
            zx[6:] = self._nuisance(zx[:6], y, ok, wts)
            w, wd, a, s = zx[:3], zx[3:6], zx[6:9], zx[9:]
            res = y[ok] - self.predict_channels(w, a, s)[ok]
            j = self.jacobian(w)[ok]
            big = np.zeros((12, 12))
            g = np.zeros(12)
            big[:6, :6] += p_inv
            g[:6] -= p_inv @ (zx[:6] - x0)
            # a ~ N(wdot, snu^2)
            e = np.zeros((3, 12))
            e[:, 6:9] = np.eye(3)
            e[:, 3:6] = -np.eye(3)
            big += e.T @ e / self.snu2
            g -= e.T @ (a - wd) / self.snu2
            jj = np.zeros((len(res), 12))
            jj[:, :3] = j[:, :3]
            jj[:, 6:] = j[:, 3:]
            big += (jj * wts[:, None]).T @ jj
            g += (jj * wts[:, None]).T @ res
            big[:3, :3] += lg
            g[:3] += bg - lg @ w
            free = big.copy()
            if bounds is not None:
                eb, wb, rb = bounds
                short = rb - eb @ w
                act = short > 0
                big[:3, :3] += (eb[act] * wb[act][:, None]).T @ eb[act]
                g[:3] += (eb[act] * wb[act][:, None]).T @ short[act]
            step = np.linalg.solve(big, g)
            zx = zx + step
            # The step in units of the posterior: step^T H step over [w, wdot] with a, s
            # eliminated = the reduced gradient times the step.
            h_red = big[:6, :6] - big[:6, 6:] @ np.linalg.solve(big[6:, 6:], big[6:, :6])
            if step[:6] @ h_red @ step[:6] <= FILTER_STEP_TOL:
                break
        return zx, free

    def run(self, accel, x0, p0, gyro=None, smooth=False):
        n = len(accel)
        x, p = np.asarray(x0, float), np.asarray(p0, float)
        xs, ps, xp, pp = np.zeros((n, 6)), np.zeros((n, 6, 6)), np.zeros((n, 6)), np.zeros((n, 6, 6))
        for k in range(n):
            if k > 0:
                x, p = self.f @ x, self.f @ p @ self.f.T + self.q
            xp[k], pp[k] = x, p
            x, p, _, _ = self.update(x, p, accel[k], None if gyro is None else gyro[k])
            xs[k], ps[k] = x, p
        if not smooth:
            return xs, ps
        xsm, psm = xs.copy(), ps.copy()
        for k in range(n - 2, -1, -1):
            c = ps[k] @ self.f.T @ np.linalg.inv(pp[k + 1])
            xsm[k] = xs[k] + c @ (xsm[k + 1] - xp[k + 1])
            psm[k] = ps[k] + c @ (psm[k + 1] - pp[k + 1]) @ c.T
        return xsm, psm
