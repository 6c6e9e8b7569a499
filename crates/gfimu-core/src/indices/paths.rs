//! The four numerical paths of the column statistics: the Cholesky fast path on the
//! equilibrated Gram matrix (tall blocks), the Givens-QR path (tall blocks too ill-conditioned
//! for the Gram matrix), the wide-block path on `H H^T`, and the exact path (QR, then one-sided
//! Jacobi SVD) that decides whenever the others decline.

// Index loops over small fixed-size buffers read more clearly than iterator chains here.
#![allow(clippy::needless_range_loop)]

use super::{
    ColumnStats, FAST_PATH_MAX_SCALED_COND, IDENTIFIABLE_TOL, SMALLEST_EIGENVALUE_REL_TOL,
};
use crate::error::{Error, Result};
use crate::layout::Sensor;
use crate::linalg::{self, MAX_DIM, Square, ZERO};
use crate::math::{frexp, pow2, sqrt};
use crate::model::h_row;

impl ColumnStats {
    /// Write the covariance `p` (m x m) of the non-zero selected columns into the slots of their
    /// variables, mark those `identifiable` says (by position in `nz`), and set rank and cond.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn put(
        &mut self,
        p: &Square,
        m: usize,
        sel: &[usize; MAX_DIM],
        nz: &[usize; MAX_DIM],
        identifiable: impl Fn(usize) -> bool,
        rank: usize,
        cond: f64,
    ) {
        for a in 0..m {
            for b in 0..m {
                self.cov[sel[nz[a]]][sel[nz[b]]] = p[a][b];
            }
            if identifiable(a) {
                self.identifiable.0 |= 1 << sel[nz[a]];
            }
        }
        self.rank = rank;
        self.cond = cond;
    }
}

/// The inverse of the symmetric positive-definite Gram matrix `g` (m x m) by a Cholesky
/// factorisation after equilibration, or `None` when that would not be accurate.
///
/// With `D` the square roots of the diagonal rounded to powers of two (so scaling is exact),
/// `Gs = D^-1 G D^-1` has a diagonal in [1/4, 1); `G^-1 = D^-1 Gs^-1 D^-1` then carries a
/// relative error of about `eps cond(Gs)`, and `cond(Gs) <= lambda_max(Gs) lambda_max(Gs^-1)
/// <= m trace(Gs^-1)`, which must stay below [`FAST_PATH_MAX_SCALED_COND`].
#[inline(always)]
pub(super) fn spd_inverse(g: &Square, m: usize) -> Option<Square> {
    let mut inv_d = [0.0f64; MAX_DIM];
    for i in 0..m {
        let (_, exp) = frexp(sqrt(g[i][i]));
        inv_d[i] = pow2(-exp);
    }
    let mut l = ZERO;
    for i in 0..m {
        for j in 0..m {
            l[i][j] = g[i][j] * inv_d[i] * inv_d[j];
        }
    }
    if !linalg::cholesky_in_place(&mut l, m) {
        return None;
    }
    let mut p = ZERO;
    linalg::cholesky_inverse(&l, m, &mut p);
    let trace: f64 = (0..m).map(|i| p[i][i]).sum();
    if !(trace.is_finite() && m as f64 * trace <= FAST_PATH_MAX_SCALED_COND) {
        return None;
    }
    for i in 0..m {
        for j in 0..m {
            p[i][j] *= inv_d[i] * inv_d[j];
        }
    }
    Some(p)
}

/// `s_max / s_min` of a matrix from its Gram matrix `g` (m x m, positive definite) and the
/// accurate inverse `inv` of it: `sqrt(lambda_max(g) / lambda_min(g))`.
///
/// Both extreme eigenvalues come from one tridiagonalisation when the smallest is accurate to
/// [`SMALLEST_EIGENVALUE_REL_TOL`] (`m eps lambda_max / lambda_min` small enough); otherwise
/// the smallest is `1 / lambda_max(inv)`, a largest eigenvalue and so accurate to a few ulps.
#[inline(always)]
pub(super) fn cond_from_gram(g: &Square, inv: &Square, m: usize) -> Option<f64> {
    // trace(G^-1) = sum 1/lambda_i >= 1/lambda_min: a start for Laguerre just below lambda_min.
    let trace_inv: f64 = (0..m).map(|i| inv[i][i]).sum();
    let lower = (1.0 - 1e-6) / trace_inv;
    let (lmin, lmax) = linalg::extreme_eigenvalues(&mut g.clone(), m, lower)?;
    if m as f64 * f64::EPSILON * lmax <= SMALLEST_EIGENVALUE_REL_TOL * lmin {
        Some(sqrt(lmax / lmin))
    } else {
        let lp = linalg::largest_eigenvalue(&mut inv.clone(), m)?;
        Some(sqrt(lmax * lp))
    }
}

/// Fast path for a tall (N >= m) block of full column rank: `P = (H^T H)^-1` from its Gram
/// matrix. Returns false (nothing written) if the Gram matrix is too ill-conditioned.
#[inline(always)]
pub(super) fn fast_path_tall(
    g: &Square,
    m: usize,
    surplus_zero: bool,
    sel: &[usize; MAX_DIM],
    nz: &[usize; MAX_DIM],
    out: &mut ColumnStats,
) -> bool {
    let Some(p) = spd_inverse(g, m) else {
        return false;
    };
    let cond = if surplus_zero {
        Some(f64::INFINITY)
    } else {
        cond_from_gram(g, &p, m)
    };
    let Some(cond) = cond else {
        return false;
    };
    out.put(&p, m, sel, nz, |_| true, m, cond);
    true
}

/// The m x m upper-triangular factor R of the non-zero columns of H (`H = Q R`), by Givens
/// rotations of the rows as they are generated (no N x m buffer).
pub(super) fn qr_factor(
    sensors: &[Sensor],
    m: usize,
    sel: &[usize; MAX_DIM],
    nz: &[usize; MAX_DIM],
) -> Square {
    let mut r = ZERO;
    for s in sensors {
        let h = h_row(s);
        let mut row = [0.0; MAX_DIM];
        for a in 0..m {
            row[a] = h[sel[nz[a]]];
        }
        linalg::givens_add_row(&mut r, m, &mut row);
    }
    r
}

/// Middle path for a tall block of full column rank that is too ill-conditioned for the Gram
/// matrix: `P = R^-1 R^-T` from the Givens QR factor R of H, which carries a relative error of
/// about `eps cond(H)` (as an SVD's), and `cond = sqrt(lambda_max(G) lambda_max(P))`. Returns
/// false (nothing written) unless `s_min` is clearly above the rank tolerance; then the SVD
/// decides.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn qr_path_tall(
    sensors: &[Sensor],
    g: &Square,
    m: usize,
    surplus_zero: bool,
    tol_factor: f64,
    sel: &[usize; MAX_DIM],
    nz: &[usize; MAX_DIM],
    out: &mut ColumnStats,
) -> bool {
    let r = qr_factor(sensors, m, sel, nz);
    // W = R^-1 (upper triangular), column by column by back substitution.
    let mut w = ZERO;
    for j in 0..m {
        if r[j][j].is_nan() || r[j][j] <= 0.0 {
            return false;
        }
        w[j][j] = 1.0 / r[j][j];
        for i in (0..j).rev() {
            let acc: f64 = (i + 1..=j).map(|k| r[i][k] * w[k][j]).sum();
            w[i][j] = -acc / r[i][i];
        }
    }
    let mut p = ZERO;
    for i in 0..m {
        for j in i..m {
            let v: f64 = w[i][j..m].iter().zip(&w[j][j..m]).map(|(a, b)| a * b).sum();
            p[i][j] = v;
            p[j][i] = v;
        }
    }
    let (Some(lg), Some(lp)) = (
        linalg::largest_eigenvalue(&mut g.clone(), m),
        linalg::largest_eigenvalue(&mut p.clone(), m),
    ) else {
        return false;
    };
    let (s_max, s_min) = (sqrt(lg), 1.0 / sqrt(lp));
    if !(s_min.is_finite() && s_min > 1e3 * tol_factor * s_max) {
        return false;
    }
    let cond = if surplus_zero {
        f64::INFINITY
    } else {
        s_max / s_min
    };
    out.put(&p, m, sel, nz, |_| true, m, cond);
    true
}

/// Fast path for a wide block (N < m) of full row rank: with `K = (H H^T)^-1` (N x N),
/// `pinv(H^T H) = H^+ H^+T = (K H)^T (K H)`, the projector on the row space is `H^T K H`
/// (variable i is identifiable when its diagonal entry is 1) and the N singular values of H are
/// the square roots of the eigenvalues of `H H^T`. Returns false if `H H^T` is too
/// ill-conditioned (then the exact path decides the rank).
#[inline(always)]
pub(super) fn fast_path_wide(
    sensors: &[Sensor],
    m: usize,
    sel: &[usize; MAX_DIM],
    nz: &[usize; MAX_DIM],
    out: &mut ColumnStats,
) -> bool {
    let n = sensors.len();
    let mut rows = ZERO; // H restricted to the non-zero columns, N <= 11 rows
    for (row, s) in rows.iter_mut().zip(sensors) {
        let h = h_row(s);
        for a in 0..m {
            row[a] = h[sel[nz[a]]];
        }
    }
    // H H^T row by row, each row a sum of whole 12-wide columns of H (vectorises).
    let mut cols = ZERO; // H^T
    for (k, row) in rows[..n].iter().enumerate() {
        for a in 0..m {
            cols[a][k] = row[a];
        }
    }
    let mut r = ZERO;
    for (r_row, row) in r[..n].iter_mut().zip(&rows) {
        for (&c, col) in row[..m].iter().zip(&cols) {
            for (v, &x) in r_row.iter_mut().zip(col) {
                *v += c * x;
            }
        }
    }
    let Some(k) = spd_inverse(&r, n) else {
        return false;
    };
    let Some(cond) = cond_from_gram(&r, &k, n) else {
        return false;
    };
    // M = K H (N x m); covariance M^T M and the row-space projector's diagonal
    // sum_i H_ia M_ia, both as sums of whole 12-wide rows.
    let mut mk = ZERO;
    for (mk_row, k_row) in mk[..n].iter_mut().zip(&k) {
        for (&c, row) in k_row[..n].iter().zip(&rows) {
            for (v, &x) in mk_row.iter_mut().zip(row) {
                *v += c * x;
            }
        }
    }
    let mut cov = ZERO;
    let mut proj = [0.0f64; MAX_DIM];
    for (mk_row, row) in mk[..n].iter().zip(&rows) {
        for (cov_row, &c) in cov[..m].iter_mut().zip(mk_row) {
            for (v, &x) in cov_row.iter_mut().zip(mk_row) {
                *v += c * x;
            }
        }
        for ((pa, &h), &x) in proj.iter_mut().zip(row).zip(mk_row) {
            *pa += h * x;
        }
    }
    out.put(
        &cov,
        m,
        sel,
        nz,
        |a| proj[a] >= 1.0 - IDENTIFIABLE_TOL,
        n,
        cond,
    );
    true
}

/// Singular value decomposition of the non-zero columns: Givens QR of the rows into the m x m
/// factor R (same singular values and right singular vectors as H), then one-sided Jacobi on
/// R^T, whose columns end as `s_j v_j` (`R = W S V^T`, so `R^T W = V S`): the right singular
/// vectors of the range come out normalised, without accumulating the rotations.
pub(super) fn exact_path(
    sensors: &[Sensor],
    m: usize,
    surplus_zero: bool,
    tol_factor: f64,
    sel: &[usize; MAX_DIM],
    nz: &[usize; MAX_DIM],
    out: &mut ColumnStats,
) -> Result<()> {
    let n = sensors.len();
    let r = qr_factor(sensors, m, sel, nz);
    // Column-major R^T: column j of R^T is row j of R.
    let mut cols = [0.0f64; MAX_DIM * MAX_DIM];
    for j in 0..m {
        cols[j * m..(j + 1) * m].copy_from_slice(&r[j][..m]);
    }
    let mut sv = [0.0f64; MAX_DIM];
    if !linalg::jacobi_svd(&mut cols, m, m, &mut [], &mut sv) {
        return Err(Error::NoConvergence { what: "SVD of H" });
    }
    let mut v = [0.0f64; MAX_DIM * MAX_DIM];
    for j in 0..m {
        if sv[j] > 0.0 {
            for i in 0..m {
                v[j * m + i] = cols[j * m + i] / sv[j];
            }
        }
    }
    // Singular values in decreasing order; V's column j is v[j * m..].
    let mut order = [0usize; MAX_DIM];
    for (i, o) in order.iter_mut().enumerate() {
        *o = i;
    }
    order[..m].sort_unstable_by(|&a, &b| sv[b].total_cmp(&sv[a]));
    let k = n.min(m);
    let s_max = sv[order[0]];
    let tol = tol_factor * s_max;
    let mut rank = 0;
    for &j in &order[..k] {
        let s = sv[j];
        if s > tol && s_max > 0.0 {
            rank += 1;
            let vj = &v[j * m..(j + 1) * m];
            for a in 0..m {
                for b in 0..m {
                    out.cov[sel[nz[a]]][sel[nz[b]]] += vj[a] * vj[b] / (s * s);
                }
            }
        }
    }
    for a in 0..m {
        let in_range: f64 = order[..rank]
            .iter()
            .map(|&j| v[j * m + a] * v[j * m + a])
            .sum();
        if in_range >= 1.0 - IDENTIFIABLE_TOL {
            out.identifiable.0 |= 1 << sel[nz[a]];
        }
    }
    let s_min = sv[order[k - 1]];
    out.rank = rank;
    out.cond = if surplus_zero || s_max == 0.0 || s_min <= tol {
        f64::INFINITY
    } else {
        s_max / s_min
    };
    Ok(())
}
