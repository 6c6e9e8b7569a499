"""gfimu.calibration.calibrate on a 600 s MIMU4444 recording (data/mimu4444/exp_1.bin), one core.

Two measurements, each the median of the repeats:

1. The full calibration (intervals at rest found automatically; multi-position static phase,
   about 8,800 samples in motion, 24 accelerometer and 24 gyro channels, 265 board parameters
   jointly with the motion of every sample), against the target of 30 s.
2. The static multi-position calibration alone (``dynamic="off"``, fixed noise weights) beside
   a dense numpy Gauss-Newton of the same maximum-likelihood problem (every sensing vector,
   bias and gravity direction at once, minimum-norm steps across the rotation gauge). Both must
   agree to 1e-8 before they are timed; the ratio gfimu / numpy is printed (lower is better).

The core is single-threaded; BLAS is pinned to one thread for numpy.

Run: .venv/bin/python benches/bench_calibrate.py [--repeat 3] [--file data/mimu4444/exp_1.bin]
"""

from __future__ import annotations

import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

import gfimu

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 30.0


def timed(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def tangent(f: np.ndarray) -> np.ndarray:
    u = f / np.linalg.norm(f)
    e1 = np.cross(u, [1.0, 0, 0] if abs(u[0]) < 0.6 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(u, e1)])


def numpy_static(rec: gfimu.io.ArrayRecording, iv: list[tuple[int, int]], gravity: float):
    """Dense Gauss-Newton of the multi-position calibration (interval means, weights
    samples / pooled variance), from the nominal directions."""
    acc = rec.accel
    means = np.array([np.nanmean(acc[a:b], axis=0) for a, b in iv])
    counts = np.array([np.sum(np.isfinite(acc[a:b]), axis=0) for a, b in iv], dtype=float)
    ss = sum(np.nansum((acc[a:b] - means[i]) ** 2, axis=0) for i, (a, b) in enumerate(iv))
    sd = np.sqrt(ss / (counts - 1).sum(axis=0))
    sw = np.sqrt(counts) / sd
    n, m = acc.shape[1], len(iv)
    k = rec.layout.directions.copy()
    b = np.zeros(n)
    f = np.array([np.linalg.lstsq(k, y, rcond=None)[0] for y in means])
    f *= gravity / np.linalg.norm(f, axis=1, keepdims=True)
    rows = np.arange(m * n)
    mi, j = np.divmod(rows, n)
    for _ in range(100):
        bases = np.array([tangent(fm) for fm in f])  # (m, 3, 2)
        res = (sw * (means - f @ k.T - b)).ravel()
        jac = np.zeros((m * n, 4 * n + 2 * m))
        w = sw[mi, j]
        for a in range(3):
            jac[rows, 4 * j + a] = w * f[mi, a]
        jac[rows, 4 * j + 3] = w
        kb = np.einsum("ja,mab->mjb", k, bases)  # (m, n, 2)
        jac[rows, 4 * n + 2 * mi] = w * kb[mi, j, 0]
        jac[rows, 4 * n + 2 * mi + 1] = w * kb[mi, j, 1]
        step = np.linalg.lstsq(jac, res, rcond=None)[0]
        k += step[: 4 * n].reshape(n, 4)[:, :3]
        b += step[: 4 * n].reshape(n, 4)[:, 3]
        fn = f + np.einsum("mab,mb->ma", bases, step[4 * n :].reshape(m, 2))
        f = gravity * fn / np.linalg.norm(fn, axis=1, keepdims=True)
        if np.abs(step).max() < 1e-13:
            break
    return k, b


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--file", default=str(ROOT / "data" / "mimu4444" / "exp_1.bin"))
    args = ap.parse_args()
    t_read, rec = timed(lambda: gfimu.io.read_mimu4444(args.file), args.repeat)
    assert isinstance(rec, gfimu.io.ArrayRecording)
    t_iv, iv = timed(lambda: gfimu.calibration.static_intervals(rec), args.repeat)
    assert isinstance(iv, list)
    print(
        f"{Path(args.file).name}: {rec.n} samples, {rec.t[-1] - rec.t[0]:.0f} s; {len(iv)} intervals at rest"
    )
    print(f"read_mimu4444     {1e3 * t_read:9.1f} ms")
    print(f"static_intervals  {1e3 * t_iv:9.1f} ms")

    t_full, cal = timed(lambda: gfimu.calibration.calibrate(rec, intervals=iv), args.repeat)
    assert isinstance(cal, gfimu.calibration.ArrayCalibration)
    s = cal.summary
    print(
        f"calibrate (full)  {t_full:9.2f} s   ({s['dynamic_samples']} samples in motion, "
        f"{len(cal.parameter_names)} parameters, {s['iterations']} iterations); "
        f"target {TARGET_S:.0f} s: {t_full / TARGET_S:.2f} of it"
    )

    def gf_static():
        # The accelerometers' static fit alone (the chips' clocks are fitted from the motion).
        return gfimu.calibration.calibrate(rec, intervals=iv, dynamic="off", variance_rounds=1, clocks=False)

    t_gs, cs = timed(gf_static, args.repeat)
    t_np, (k, b) = timed(lambda: numpy_static(rec, iv, cs.gravity), args.repeat)
    kc = cs.accel_directions * cs.accel_gain[:, None]
    err = max(np.abs(cs.accel_bias - b).max(), np.abs(kc @ kc.T - k @ k.T).max())
    assert err < 1e-8, f"static calibrations disagree by {err}"
    print(
        f"calibrate (static only) gfimu {1e3 * t_gs:8.1f} ms, numpy dense Gauss-Newton {1e3 * t_np:8.1f} ms: "
        f"ratio {t_gs / t_np:.3f} (agree to {err:.1e})"
    )


if __name__ == "__main__":
    main()
