"""gfimu.DifferentialAlgebraicEkf.run: what a channel out costs, and how the cost per sample grows with N, in one run.

Two ratios, each from timings taken back to back in this process (best of --repeats; CPU time
of the process, which a machine busy with other jobs inflates far less than wall time):

- one channel NaN for the whole run against the clean run, Edwan et al.'s 12-accelerometer
  layout (l = 5 cm, RBA-500 noise at 1 kHz, 20 rad/s spin);
- the time per sample of a random 96-accelerometer layout against the 12-accelerometer one (and
  against a random 12-accelerometer layout drawn the same way), same motion and noise.

    .venv/bin/python benches/bench_ekf.py [--samples 200000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import gfimu

FS = 1000.0
SIGMA = 0.00734 / 60 * math.sqrt(FS)
W = np.array([20.0, -3.0, 5.0])


def random_layout(n: int, seed: int, half_side: float = 0.05) -> gfimu.Layout:
    """`n` accelerometers at uniform positions in a cube (m) with uniform unit directions."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-half_side, half_side, (n, 3))
    directions = rng.standard_normal((n, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return gfimu.Layout(positions, directions)


def samples(lay: gfimu.Layout, n: int, seed: int) -> np.ndarray:
    """`n` noisy samples of a constant spin W with gravity along -z."""
    x = np.r_[np.zeros(3), W[1] * W[2], W[0] * W[2], W[0] * W[1], W**2, 0.0, 0.0, -9.80665]
    rng = np.random.default_rng(seed)
    return lay.h_matrix() @ x + SIGMA * rng.standard_normal((n, lay.n))


def best_run(lay: gfimu.Layout, y: np.ndarray, repeats: int) -> float:
    """Best CPU time (s) of `Ekf.run` over `y` from a new filter."""
    best = math.inf
    for _ in range(repeats):
        ekf = gfimu.DifferentialAlgebraicEkf(lay, FS, SIGMA, W + 0.05, p0=1e-2)
        t0 = time.process_time()
        ekf.run(y)
        best = min(best, time.process_time() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    n = args.samples

    edwan = gfimu.presets.get("edwan2011", l=0.05)
    y = samples(edwan, n, 0)
    y_nan = y.copy()
    y_nan[:, 1] = np.nan
    clean = best_run(edwan, y, args.repeats)
    nan = best_run(edwan, y_nan, args.repeats)

    big, small = random_layout(96, 1), random_layout(12, 2)
    n_big = max(n // 4, 1)
    y_big, y_small = samples(big, n_big, 3), samples(small, n, 4)
    t_big = best_run(big, y_big, args.repeats) / n_big
    t_small = best_run(small, y_small, args.repeats) / n

    print(f"gfimu.DifferentialAlgebraicEkf.run, default options, fs = {FS:g} Hz, best of {args.repeats}")
    print(f"edwan2011 (N = 12), clean           : {1e9 * clean / n:7.1f} ns/sample ({n} samples)")
    print(f"edwan2011 (N = 12), channel 1 NaN   : {1e9 * nan / n:7.1f} ns/sample")
    print(f"random (N = 12)                     : {1e9 * t_small:7.1f} ns/sample ({n} samples)")
    print(f"random (N = 96)                     : {1e9 * t_big:7.1f} ns/sample ({n_big} samples)")
    print(f"ratio one channel NaN / clean       : {nan / clean:7.2f}")
    print(f"ratio N = 96 / N = 12 (edwan2011)   : {t_big / (clean / n):7.2f}")
    print(f"ratio N = 96 / N = 12 (random)      : {t_big / t_small:7.2f}")


if __name__ == "__main__":
    main()
