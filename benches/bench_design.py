"""Placement design, gfimu beside a numpy reference on the same data, in one process.

Run: .venv/bin/python benches/bench_design.py
Prints layouts scored per minute (one core: the Rust batch runs on the calling thread), the
Cramér-Rao bound per call, and the ratios to numpy.
"""

from __future__ import annotations

import time

import numpy as np

import gfimu
from gfimu import design


def numpy_h(p: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(B, N, 12) H from positions and directions (Eq. 73)."""
    rx, ry, rz = p[..., 0], p[..., 1], p[..., 2]
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    rxd = np.cross(p, d)
    return np.stack(
        [
            rxd[..., 0],
            rxd[..., 1],
            rxd[..., 2],
            dy * rz + dz * ry,
            dx * rz + dz * rx,
            dx * ry + dy * rx,
            -(dy * ry + dz * rz),
            -(dx * rx + dz * rz),
            -(dx * rx + dy * ry),
            dx,
            dy,
            dz,
        ],
        axis=-1,
    )


def numpy_gdop_full_rank(p: np.ndarray, d: np.ndarray) -> np.ndarray:
    h = numpy_h(p, d)
    sv = np.linalg.svd(h, compute_uv=False)
    rank = (sv > max(h.shape[1:]) * np.finfo(float).eps * sv[:, :1]).sum(axis=1)
    gram = np.einsum("bki,bkj->bij", h, h)
    cov = np.linalg.pinv(gram, hermitian=True)
    g = np.sqrt(np.clip(np.diagonal(cov, axis1=1, axis2=2), 0, None).sum(axis=1))
    return np.where(rank == min(h.shape[1], 12), g, np.inf)


def numpy_crb(lay: gfimu.Layout, w: np.ndarray, sigma: float) -> np.ndarray:
    r, d = lay.positions, lay.directions
    dw = r * (d @ w)[:, None] + d * (r @ w)[:, None] - 2 * np.einsum("kj,kj->k", r, d)[:, None] * w
    jac = np.hstack([dw, np.cross(r, d), d]) / sigma
    return np.linalg.inv(jac.T @ jac)


def best(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    rng = np.random.default_rng(0)
    b, n = 20_000, 12
    p = rng.uniform(-0.1, 0.1, (b, n, 3))
    d = rng.standard_normal((b, n, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    ours = design.score(p, d, objective="gdop", require="full_rank")
    ref = numpy_gdop_full_rank(p, d)
    # numpy's pinv of the Gram matrix is inaccurate for ill-conditioned draws; compare the rest.
    ok = np.linalg.cond(numpy_h(p, d)) < 1e5
    assert np.allclose(ours[ok], ref[ok], rtol=1e-6), "gfimu and numpy disagree"
    t_g = best(lambda: design.score(p, d, objective="gdop", require="full_rank"))
    t_n = best(lambda: numpy_gdop_full_rank(p, d), repeat=3)
    print(f"score {b} layouts of {n} sensors (gdop, full rank):")
    print(f"  gfimu {t_g * 1e6 / b:.2f} us/layout = {60 * b / t_g / 1e6:.1f} M layouts/min (one core)")
    print(f"  numpy {t_n * 1e6 / b:.2f} us/layout = {60 * b / t_n / 1e6:.1f} M layouts/min")
    print(f"  ratio numpy/gfimu = {t_n / t_g:.1f}")

    t_r = best(
        lambda: design.random_sweep(
            n,
            0.1,
            constraint="sphere",
            n_layouts=b,
            include_origin_triad=False,
            executor="serial",
            progress=False,
        )
    )
    print(f"random_sweep (generate + all indices, serial): {60 * b / t_r / 1e6:.1f} M layouts/min")

    lay = gfimu.Layout(p[0], d[0])
    w = np.array([3.0, -1.0, 7.0])
    np.testing.assert_allclose(gfimu.crb(lay, w, 0.01).covariance, numpy_crb(lay, w, 0.01), rtol=1e-6)
    k = 2000
    t_c = best(lambda: [gfimu.crb(lay, w, 0.01) for _ in range(k)]) / k
    t_cn = best(lambda: [numpy_crb(lay, w, 0.01) for _ in range(k)]) / k
    ws = rng.standard_normal((k, 3)) * 5
    t_cb = best(lambda: gfimu.crb(lay, ws, 0.01)) / k
    print(
        f"crb, 12 sensors: gfimu.crb {t_c * 1e6:.1f} us/call (Python API), batch of rates {t_cb * 1e6:.2f} us/rate;"
        f" numpy {t_cn * 1e6:.1f} us/call; ratio numpy/gfimu(call) = {t_cn / t_c:.1f}"
    )


if __name__ == "__main__":
    main()
