"""The analysis of many-sensor layouts against numpy, and the latency of Ctrl-C.

1. ``gfimu.analyze`` (projector form, linear in N) beside a numpy reference that does what the
   analysis did before: the full N x N left singular vectors of A = [J_wdot | J_f], the null
   space N from them and the algebraic equations N^T C (their rank and basis). Both on one
   core, medians of repeats, and the ratio.
2. How long after SIGINT each long call raises KeyboardInterrupt (subprocesses, as
   tests/test_interrupt.py), median of ``--repeats`` runs per call.

Run: .venv/bin/python benches/bench_limits.py [--sensors 100 1000 3000] [--repeats 3]
"""

from __future__ import annotations

import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse
import signal
import statistics
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np

import gfimu


def random_layout(n: int, seed: int = 0) -> gfimu.Layout:
    rng = np.random.default_rng(seed)
    return gfimu.Layout(rng.normal(size=(n, 3)) * 0.1, rng.normal(size=(n, 3)))


def numpy_analysis(lay: gfimu.Layout) -> int:
    """Rank of the algebraic equations N^T C from the full left null space of A."""
    h = lay.h_matrix()
    a = h[:, [0, 1, 2, 9, 10, 11]]
    c = h[:, 3:9]
    u, s, _ = np.linalg.svd(a, full_matrices=True)
    rank = int((s > max(a.shape) * np.finfo(float).eps * s[0]).sum())
    null = u[:, rank:]
    m = null.T @ c
    sv = np.linalg.svd(m, compute_uv=False)
    return int((sv > 1e-10 * np.linalg.norm(c)).sum())


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_analysis(sizes: list[int], repeats: int) -> None:
    print("analyze: gfimu (projector form) vs numpy (full N x N null space), one core, median")
    print(f"{'N':>6} {'gfimu s':>10} {'numpy s':>10} {'numpy/gfimu':>12}")
    for n in sizes:
        lay = random_layout(n)
        assert gfimu.analyze(lay).algebraic_rank == numpy_analysis(lay)
        tg = median_time(lambda lay=lay: gfimu.analyze(lay), repeats)
        tn = median_time(lambda lay=lay: numpy_analysis(lay), repeats)
        print(f"{n:>6} {tg:>10.4f} {tn:>10.4f} {tn / tg:>12.1f}")


def bench_interrupts(repeats: int) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_interrupt import CASES, CHILD, SETUP  # the calls of the test, one place

    print(f"\nCtrl-C: KeyboardInterrupt after SIGINT (SIGINT 0.3 s into the call), median of {repeats}")
    for case, (prepare, call) in CASES.items():
        code = CHILD.format(setup=SETUP, prepare=textwrap.dedent(prepare), call=call)
        latencies = []
        for _ in range(repeats):
            proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
            assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
            time.sleep(0.3)
            sent = time.monotonic()
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=60)
            words = out.split()
            if not words or words[0] != "interrupted":
                raise SystemExit(f"{case}: not interrupted: {out!r}")
            latencies.append(float(words[1]) - sent)
        print(
            f"  {case:<24} {statistics.median(latencies) * 1e3:6.0f} ms (max {max(latencies) * 1e3:.0f} ms)"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sensors", type=int, nargs="+", default=[100, 1000, 3000])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-interrupts", action="store_true", help="only the analysis")
    args = ap.parse_args()
    bench_analysis(args.sensors, args.repeats)
    if not args.no_interrupts:
        bench_interrupts(args.repeats)


if __name__ == "__main__":
    main()
