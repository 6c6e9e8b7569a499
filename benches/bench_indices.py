"""indices_batch against numpy, side by side on the same layouts, one core.

Prints layouts/s for gfimu.indices_batch, for a per-layout numpy loop (H, pinv(H^T H), SVD),
and for numpy's batched np.linalg.svd / pinv on stacked (B, N, 12) arrays, and the ratios.
Run: .venv/bin/python benches/bench_indices.py [--layouts 20000] [--sensors 12]
"""

from __future__ import annotations

import os

# One core for every contender (numpy's LAPACK calls may otherwise use threads).
for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse
import time

import numpy as np

import gfimu


def h_numpy(p: np.ndarray, d: np.ndarray) -> np.ndarray:
    """H for (..., N, 3) positions/unit directions, vectorised (Eqs. 73-75)."""
    rx, ry, rz = p[..., 0], p[..., 1], p[..., 2]
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    rxd = np.cross(p, d)
    sq1 = np.stack([dy * rz + dz * ry, dx * rz + dz * rx, dx * ry + dy * rx], axis=-1)
    sq2 = -np.stack([dy * ry + dz * rz, dx * rx + dz * rz, dx * rx + dy * ry], axis=-1)
    return np.concatenate([rxd, sq1, sq2, d], axis=-1)


def dops_from(var: np.ndarray) -> np.ndarray:
    return np.sqrt(np.clip(var, 0, None).reshape(*var.shape[:-1], 4, 3).sum(-1))


def numpy_loop(pos: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dops, cond = np.empty((len(pos), 4)), np.empty(len(pos))
    for b in range(len(pos)):
        h = h_numpy(pos[b], dirs[b])
        s = np.linalg.svd(h, compute_uv=False)
        tol = max(h.shape) * np.finfo(float).eps * s[0]
        cond[b] = np.inf if s[-1] <= tol else s[0] / s[-1]
        ph = np.linalg.pinv(h)
        dops[b] = dops_from(np.sum(ph * ph, axis=-1))
    return dops, cond


def numpy_batched(pos: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    h = h_numpy(pos, dirs)
    s = np.linalg.svd(h, compute_uv=False)
    tol = max(h.shape[-2:]) * np.finfo(float).eps * s[:, 0]
    cond = np.where(s[:, -1] <= tol, np.inf, s[:, 0] / s[:, -1])
    # diag pinv(H^T H) = row sums of squares of pinv(H) (better conditioned than pinv of H^T H).
    ph = np.linalg.pinv(h)
    return dops_from(np.sum(ph * ph, axis=-1)), cond


def timed(fn, *args, repeat: int = 3):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(*args)
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--layouts", type=int, default=20000)
    ap.add_argument("--sensors", type=int, default=12)
    ap.add_argument("--lever", type=float, default=0.05, help="half-side of the cube holding the sensors, m")
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    b, n = args.layouts, args.sensors
    pos = rng.uniform(-args.lever, args.lever, (b, n, 3))
    dirs = rng.normal(size=(b, n, 3))
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)

    t_gf, res = timed(lambda: gfimu.indices_batch(pos, dirs))
    n_loop = min(b, 2000)  # the loop is slow: time a slice and scale
    t_loop, (loop_dops, _) = timed(numpy_loop, pos[:n_loop], dirs[:n_loop], repeat=1)
    t_bat, (bat_dops, bat_cond) = timed(numpy_batched, pos, dirs)

    ours = np.stack([res.wdot_dop, res.sq1_dop, res.sq2_dop, res.f_dop], axis=1)
    ok = np.isfinite(bat_cond) & (bat_cond < 1e6)
    err_dop = np.max(np.abs(ours[ok] - bat_dops[ok]) / bat_dops[ok])
    err_cond = np.max(np.abs(res.cond[ok] - bat_cond[ok]) / bat_cond[ok])
    assert np.allclose(ours[:n_loop][ok[:n_loop]], loop_dops[ok[:n_loop]], rtol=1e-6)

    rate = lambda t, count: count / t  # noqa: E731
    r_gf, r_loop, r_bat = rate(t_gf, b), rate(t_loop, n_loop), rate(t_bat, b)
    print(f"{b} layouts of {n} sensors (cube half-side {args.lever} m), one thread")
    print(f"  gfimu.indices_batch     {r_gf:12,.0f} layouts/s   ({1e6 / r_gf:6.2f} us/layout)")
    print(
        f"  numpy per-layout loop   {r_loop:12,.0f} layouts/s   ratio gfimu/loop    = {r_gf / r_loop:6.1f}x"
    )
    print(f"  numpy batched svd/pinv  {r_bat:12,.0f} layouts/s   ratio gfimu/batched = {r_gf / r_bat:6.1f}x")
    print(f"  max relative difference to numpy (cond < 1e6): DOPs {err_dop:.1e}, cond {err_cond:.1e}")


if __name__ == "__main__":
    main()
