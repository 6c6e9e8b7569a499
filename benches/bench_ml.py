"""gfimu.MlEstimator against scipy.optimize.least_squares on the same samples, side by side.

The reference solves each sample's maximum-likelihood problem directly: the 9 parameters
(w, wdot, f) of Eq. (1) fitted to the N outputs by scipy's Levenberg-Marquardt (MINPACK, with the
analytic Jacobian), started at the same prior. gfimu eliminates wdot and f and runs Gauss-Newton
in w (the Rust core). Both see the same noisy samples of a rate that turns through 10-40 rad/s;
the script prints the median time per sample of each over the repeats, their ratio, and how far
the two estimates are apart (relative to |w|). Then, on a 32-triad board (96 channels), the cost
of building the estimator, of one call on one sample, and of a long series.

Run: .venv/bin/python benches/bench_ml.py [--samples 2000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import least_squares

import gfimu


def outputs(lay: gfimu.Layout, w: np.ndarray, wd: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Eq. (1) for every sensor: y_k = d_k . (f + wdot x r_k + w x (w x r_k))."""
    r, d = lay.positions, lay.directions
    return np.einsum("kj,kj->k", d, f + np.cross(wd, r) + np.cross(w, np.cross(w, r)))


def jacobian(lay: gfimu.Layout, theta: np.ndarray) -> np.ndarray:
    """d y / d (w, wdot, f), N x 9, of Eq. (1)."""
    r, d = lay.positions, lay.directions
    w = theta[:3]
    jw = np.empty((lay.n, 3))
    for i in range(3):
        e = np.eye(3)[i]
        # d/dw_i of w x (w x r) = e x (w x r) + w x (e x r)
        jw[:, i] = np.einsum("kj,kj->k", d, np.cross(e, np.cross(w, r)) + np.cross(w, np.cross(e, r)))
    jwd = np.cross(r, d)  # d . (e_i x r) = e_i . (r x d)
    return np.hstack([jw, jwd, d])


def reference(lay: gfimu.Layout, y: np.ndarray, prior: np.ndarray) -> np.ndarray:
    out = np.empty((len(y), 3))
    for i, yi in enumerate(y):
        x0 = np.concatenate([prior[i], np.zeros(6)])
        sol = least_squares(
            lambda th, yi=yi: outputs(lay, th[:3], th[3:6], th[6:]) - yi,
            x0,
            jac=lambda th: jacobian(lay, th),
            method="lm",
            xtol=1e-12,
            ftol=1e-12,
        )
        out[i] = sol.x[:3]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    rng = np.random.default_rng(3)
    n = args.samples
    a = np.linspace(0, 6 * np.pi, n)
    ws = np.column_stack([25 * np.cos(a), 25 * np.sin(a), 10 + 5 * np.sin(3 * a)])
    for name in ("son2026_fig6", "edwan2011"):
        lay = gfimu.presets.get(name, l=0.05)
        y = np.array([outputs(lay, w, rng.normal(0, 50, 3), np.array([0.1, 0.2, -9.8])) for w in ws])
        y += rng.normal(0, 0.01, y.shape)
        prior = ws * (1 + rng.normal(0, 0.05, ws.shape))
        est = gfimu.MlEstimator(lay, 0.01)
        ours, ref = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            e = est.estimate(y, prior)
            t1 = time.perf_counter()
            r = reference(lay, y, prior)
            t2 = time.perf_counter()
            ours.append((t1 - t0) / n)
            ref.append((t2 - t1) / n)
        gap = float(np.max(np.linalg.norm(e.omega - r, axis=1) / np.linalg.norm(ws, axis=1)))
        om, rm = float(np.median(ours)), float(np.median(ref))
        print(
            f"{name:13s} N={lay.n:2d}  gfimu {1e6 * om:8.2f} us/sample  scipy {1e6 * rm:8.1f} us/sample"
            f"  ratio (scipy / gfimu, median) {rm / om:7.0f}  max |w_gfimu - w_scipy|/|w| {gap:.1e}"
        )
    setup_cost(max(args.repeat, 21))


def board_of_triads(rows: int = 4, cols: int = 8, pitch: float = 0.01) -> gfimu.Layout:
    """Triads on a grid with 1 mm alternating heights (a two-sided board)."""
    pos, dirs = [], []
    for i in range(rows):
        for j in range(cols):
            for a in range(3):
                pos.append([pitch * i, pitch * j, 0.001 * ((i + j) % 2)])
                dirs.append(np.eye(3)[a])
    return gfimu.Layout(pos, dirs)


def setup_cost(repeat: int) -> None:
    lay = board_of_triads()
    w = np.array([3.0, -2.0, 20.0])
    y = outputs(lay, w, np.zeros(3), np.array([0.0, 0.0, -9.8]))
    build, one = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        est = gfimu.MlEstimator(lay, 0.01)
        t1 = time.perf_counter()
        est.estimate(y, w)
        t2 = time.perf_counter()
        build.append(t1 - t0)
        one.append(t2 - t1)
    ys = np.tile(y, (10_000, 1)) + np.random.default_rng(1).normal(0, 0.01, (10_000, lay.n))
    t0 = time.perf_counter()
    est.estimate(ys, w, carry_sign=True)
    series = (time.perf_counter() - t0) / len(ys)
    print(
        f"32 triads, N={lay.n}: build {1e6 * np.median(build):.0f} us, one call on one sample"
        f" {1e6 * np.median(one):.1f} us, a 10000-sample series {1e6 * series:.2f} us/sample (medians)"
    )


if __name__ == "__main__":
    main()
