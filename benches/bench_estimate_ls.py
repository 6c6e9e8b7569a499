"""gfimu.estimate_ls against numpy's ``y @ pinv(H).T``, side by side on the same arrays.

Runs itself twice in child processes: with BLAS pinned to one thread (OPENBLAS_NUM_THREADS =
OMP_NUM_THREADS = MKL_NUM_THREADS = 1) and gfimu's ``threads=1`` (the one-core comparison), and
with the defaults (numpy's BLAS and gfimu both use every core). In each it times
both on the same C-contiguous (n, N) float64 array, interleaved, and prints the best and median
of the repeats, samples/s, and the ratio gfimu / numpy (lower is better; the target is <= 1.25).
Each call includes everything a user pays: gfimu builds its solver (an SVD of H) and allocates
the (n, 12) output; numpy's pinv(H) is computed once outside the timing (in its favour).

Run: .venv/bin/python benches/bench_estimate_ls.py [--samples 1000000] [--repeat 9]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

PIN = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def blas_threads() -> str:
    """Threads numpy's bundled OpenBLAS will use (asked from the library itself)."""
    import ctypes
    import glob

    import numpy as np

    libs = glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs", "*openblas*"))
    for path in libs:
        lib = ctypes.CDLL(path)
        for name in (
            "scipy_openblas_get_num_threads64_",
            "openblas_get_num_threads64_",
            "openblas_get_num_threads",
        ):
            fn = getattr(lib, name, None)
            if fn is not None:
                return str(fn())
    return "unknown"


def child(samples: int, repeat: int, threads: int | None) -> None:
    import time

    import numpy as np

    import gfimu

    rng = np.random.default_rng(7)
    pins = ", ".join(f"{v}={os.environ.get(v, 'unset')}" for v in PIN)
    print(f"  BLAS threads: {blas_threads()}  ({pins}); gfimu threads: {threads or os.cpu_count()}")
    for name in ("son2026_fig6", "edwan2011"):
        lay = gfimu.presets.get(name, l=0.05)
        y = np.ascontiguousarray(rng.normal(size=(samples, lay.n)))
        p_t = np.ascontiguousarray(np.linalg.pinv(lay.h_matrix()).T)
        ours, ref = [], []
        a = gfimu.estimate_ls(lay, y, threads=threads)  # warm-up, and the equality check
        b = y @ p_t
        err = float(np.abs(a - b).max() / np.abs(b).max())
        del a, b
        for _ in range(repeat):
            t0 = time.perf_counter()
            x = gfimu.estimate_ls(lay, y, threads=threads)
            t1 = time.perf_counter()
            del x
            t2 = time.perf_counter()
            x = y @ p_t
            t3 = time.perf_counter()
            del x
            ours.append(t1 - t0)
            ref.append(t3 - t2)
        ours_b, ref_b = min(ours), min(ref)
        ours_m, ref_m = float(np.median(ours)), float(np.median(ref))
        print(
            f"  {name:13s} N={lay.n:2d}  gfimu {1e3 * ours_b:7.2f} ms ({samples / ours_b / 1e6:6.1f} M samples/s)"
            f"  numpy {1e3 * ref_b:7.2f} ms ({samples / ref_b / 1e6:6.1f} M/s)"
            f"  ratio best {ours_b / ref_b:4.2f}  median {ours_m / ref_m:4.2f}  (max rel diff {err:.1e})"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--threads", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.samples, args.repeat, args.threads)
        return
    print(f"estimate_ls vs numpy y @ pinv(H).T, {args.samples:,} samples, {os.cpu_count()} CPUs")
    argv = [sys.executable, __file__, "--child", "--samples", str(args.samples), "--repeat", str(args.repeat)]
    for label, env, extra in (
        (
            "one core (BLAS pinned to 1 thread, gfimu threads=1)",
            os.environ | dict.fromkeys(PIN, "1"),
            ["--threads", "1"],
        ),
        ("default threads (both)", {k: v for k, v in os.environ.items() if k not in PIN}, []),
    ):
        print(label)
        sys.stdout.flush()
        subprocess.run(argv + extra, env=env, check=True)


if __name__ == "__main__":
    main()
