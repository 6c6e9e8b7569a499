"""gfimu.DifferentialAlgebraicEkf against a straightforward numpy implementation of the same filter, in one run.

Both filter the same samples of Edwan et al.'s 12-accelerometer layout (l = 5 cm, RBA-500 noise
at 1 kHz, 20 rad/s spin); the numpy reference (tests/numpy_ekf.py: explicit N^T measurement,
matrix inverse, Joseph form, float64) runs a shorter block because it is slow. Prints samples/s
of each, the ratio, the agreement of the two estimates, and the time per sample against a
10 kHz real-time budget.

    .venv/bin/python benches/ekf_vs_numpy.py [--samples 2000000] [--reference-samples 3000]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import gfimu
from numpy_ekf import NumpyEkf, h_rows

PAIRS = [(1, 2), (0, 2), (0, 1), (0, 0), (1, 1), (2, 2)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2_000_000)
    ap.add_argument("--reference-samples", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    lay = gfimu.presets.get("edwan2011", l=0.05)
    fs = 1000.0
    sigma = 0.00734 / 60 * math.sqrt(fs)
    w = np.array([20.0, -3.0, 5.0])
    h = h_rows(lay.positions, lay.directions)
    x = np.r_[np.zeros(3), [w[a] * w[b] for a, b in PAIRS], 0.0, 0.0, -9.80665]
    rng = np.random.default_rng(0)
    y = (h @ x) + sigma * rng.standard_normal((args.samples, lay.n))
    w0 = w + 0.05

    best = math.inf
    for _ in range(args.repeats):
        ekf = gfimu.DifferentialAlgebraicEkf(lay, fs, sigma, w0, p0=1e-2)
        t0 = time.perf_counter()
        out = ekf.run(y)
        best = min(best, time.perf_counter() - t0)
    gf_rate = args.samples / best

    m = args.reference_samples
    ref = NumpyEkf(lay.positions, lay.directions, fs, np.full(lay.n, sigma), w0, 1e-2 * np.eye(3))
    t0 = time.perf_counter()
    r_omega, _, _, _ = ref.run(y[:m])
    np_rate = m / (time.perf_counter() - t0)

    diff = np.abs(out.omega[:m] - r_omega).max()
    print(f"layout edwan2011 (N = {lay.n}), fs = {fs:g} Hz, default options (trapezoid, second order)")
    print(
        f"gfimu.DifferentialAlgebraicEkf.run : {gf_rate / 1e6:8.3f} M samples/s  ({1e9 / gf_rate:7.1f} ns/sample, {args.samples} samples, best of {args.repeats})"
    )
    print(f"numpy EKF     : {np_rate / 1e3:8.3f} k samples/s  ({1e6 / np_rate:7.1f} us/sample, {m} samples)")
    print(f"ratio         : {gf_rate / np_rate:8.0f} x")
    print(f"max |omega difference| over the common samples: {diff:.2e} rad/s")
    print(
        f"10 kHz real time: {1e9 / gf_rate:.0f} ns of the 100000 ns budget per sample ({1e5 / (1e9 / gf_rate):.0f}x headroom)"
    )


if __name__ == "__main__":
    main()
