"""Independent numpy reference computations used by the tests (no gfimu code inside)."""

from __future__ import annotations

import numpy as np

# Each quadratic variable as the pair of rate components it multiplies (H's column order, Eq. 73).
QUAD_PAIRS = {3: (1, 2), 4: (0, 2), 5: (0, 1), 6: (0, 0), 7: (1, 1), 8: (2, 2)}


def direct_output(r: np.ndarray, d: np.ndarray, w: np.ndarray, wdot: np.ndarray, f: np.ndarray) -> float:
    """Eq. (2): d . (f + wdot x r + w x (w x r)) by vector algebra."""
    return float(d @ (f + np.cross(wdot, r) + np.cross(w, np.cross(w, r))))


def h_by_probing(positions: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """H (N, 12) built column by column from the vector formula.

    The wdot and f columns are outputs for unit wdot / f. A quadratic column is the output for
    a symmetric "w w^T" with only that monomial set: w x (w x r) = (w.r) w - |w|^2 r = W r - tr(W) r.
    """
    d = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    h = np.zeros((len(positions), 12))
    for j in range(12):
        for k, (r, dk) in enumerate(zip(positions, d, strict=True)):
            if j < 3:
                h[k, j] = dk @ np.cross(np.eye(3)[j], r)
            elif j < 9:
                a, b = QUAD_PAIRS[j]
                m = np.zeros((3, 3))
                m[a, b] = m[b, a] = 1.0
                h[k, j] = dk @ (m @ r - np.trace(m) * r)
            else:
                h[k, j] = dk[j - 9]
    return h


def pinv_indices(h: np.ndarray) -> dict:
    """pinv(H^T H), group DOPs, cond and rank of a matrix H with columns in gfimu.VARIABLES order."""
    ph = np.linalg.pinv(h, rcond=max(h.shape) * np.finfo(float).eps)
    cov = ph @ ph.T
    var = np.clip(np.diag(cov), 0.0, None)
    sv = np.linalg.svd(h, compute_uv=False)
    tol = max(h.shape) * np.finfo(float).eps * sv[0]
    cond = np.inf if sv[-1] <= tol else sv[0] / sv[-1]
    return {"cov": cov, "var": var, "cond": float(cond), "rank": int(np.sum(sv > tol))}


def unknown_columns(gyro_axes: str) -> list[int]:
    """The unknown variables with gyros on `gyro_axes` (Eqs. 67-70 and 82-84)."""
    g = {"xyz".index(c) for c in gyro_axes}
    keep = [i for i in range(3) if i not in g]
    keep += [j for j in range(3, 9) if not set(QUAD_PAIRS[j]) & g]
    return [*keep, 9, 10, 11]


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q
