//! Placement indices (Section 4): DOPs and condition numbers of H (and of Hanson's J).
//!
//! For the columns of H that are unknown (all 12 for a GF-IMU, fewer with gyros, DESIGN §4):
//!
//! ```text
//! P        = pinv(H^T H)                                  (Eq. 76, Moore-Penrose)
//! wdot_dop = sqrt(P_00 + P_11 + P_22)                     (Eq. 77; 78-80 likewise for the
//! cond     = s_max / s_min over the min(N, m) singular    other groups; Eqs. 82-84 for GR-IMU)
//!            values of H, inf if s_min <= max(N, m) eps s_max   (Eq. 81)
//! ```
//!
//! A variable whose column of H is zero gets variance 0 and is not identifiable; a DOP whose
//! group has no unknown variable (GR-IMU) is `None`. Hanson's indices are the same computation
//! on the columns of J (`wdot` and `f`).
//!
//! Numerics: a Cholesky fast path on the column-equilibrated Gram matrix when that is well
//! conditioned (relative error below about 2e-8, see [`FAST_PATH_MAX_SCALED_COND`]), otherwise
//! an SVD of H (Givens QR, then one-sided Jacobi); see [`crate::linalg`].

// Index loops over small fixed-size buffers read more clearly than iterator chains here.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::layout::{GyroAxes, Sensor};
use crate::linalg::{self, MAX_DIM, Square, ZERO};
use crate::math::{frexp, pow2, sqrt};
use crate::model::{Group, N_VARIABLES, VariableSet, h_row};

/// Largest bound on the condition number of the column-equilibrated `H^T H` for which the
/// Gram (Cholesky) path is used: its results then have a relative error below about
/// `1e8 eps = 2e-8`. Beyond it an SVD of H is used.
pub const FAST_PATH_MAX_SCALED_COND: f64 = 1e8;

/// Relative accuracy asked of the smallest eigenvalue of `H^T H` when it is taken from the
/// tridiagonalisation of `H^T H` itself (else it comes from the largest eigenvalue of the inverse).
const SMALLEST_EIGENVALUE_REL_TOL: f64 = 1e-7;

/// A variable counts as identifiable when at least this fraction of its unit vector lies in the
/// row space of H (1 minus the tolerance).
pub const IDENTIFIABLE_TOL: f64 = 1e-8;

/// Indices of a layout for the extended model (all 12 variables or the GR-IMU reduction).
#[derive(Debug, Clone, PartialEq)]
pub struct Indices {
    /// The variables that are unknown (estimated from the accelerometers).
    pub unknowns: VariableSet,
    /// `sqrt(sum var(wdot_i))` over unknown `wdot_i` (Eqs. 77, 82); `None` if none is unknown.
    pub wdot_dop: Option<f64>,
    /// Cross-product group `omega_SQ1` (Eqs. 78, 83).
    pub sq1_dop: Option<f64>,
    /// Squares group `omega_SQ2` (Eqs. 79, 84).
    pub sq2_dop: Option<f64>,
    /// Specific force at the origin (Eq. 80). Always present.
    pub f_dop: f64,
    /// Condition number of H over its unknown columns (Eq. 81); `inf` when rank deficient.
    pub cond: f64,
    /// Numerical rank of H over its unknown columns.
    pub rank: usize,
    /// The unknown variables whose value the layout determines (row space of H).
    pub identifiable: VariableSet,
    /// `pinv(H^T H)` for unit accelerometer noise, indexed by the 12 variables; rows and
    /// columns of known (gyro) variables are zero.
    pub covariance: [[f64; N_VARIABLES]; N_VARIABLES],
}

impl Indices {
    /// The DOP of a group, `None` if the group has no unknown variable.
    pub fn dop(&self, group: Group) -> Option<f64> {
        match group {
            Group::AngularAcceleration => self.wdot_dop,
            Group::CrossProducts => self.sq1_dop,
            Group::Squares => self.sq2_dop,
            Group::SpecificForce => Some(self.f_dop),
        }
    }

    /// Standard deviation of variable `i` for unit accelerometer noise (0 for known ones).
    pub fn std(&self, i: usize) -> f64 {
        sqrt(self.covariance[i][i].max(0.0))
    }
}

/// Hanson's indices on J = [ (r x d)^T , d^T ] (Eqs. 71-72, Hanson 2005).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HansonIndices {
    /// `sqrt(trace)` of the `wdot` block of `pinv(J^T J)`.
    pub wdot_dop: f64,
    /// `sqrt(trace)` of the `f` block.
    pub f_dop: f64,
    /// Condition number of J; `inf` when rank deficient.
    pub cond: f64,
    /// Numerical rank of J.
    pub rank: usize,
}

/// What the column-subset computation yields.
#[derive(Debug, Clone)]
struct ColumnStats {
    cov: Square,
    cond: f64,
    rank: usize,
    identifiable: VariableSet,
}

/// The extended indices of a layout with gyroscopes on `gyro` (empty for a GF-IMU).
///
/// ```
/// use gfimu_core::{indices::indices, layout::{GyroAxes, Sensor}};
/// // Padgaonkar et al. (1975) with the origin triad, l = 1 m: Table 2, row c.
/// let e = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
/// let mut s = vec![];
/// for d in e { s.push(Sensor::new([0.0; 3], d).unwrap()); }
/// for (p, d) in [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)] {
///     s.push(Sensor::new(e[p], e[d]).unwrap());
/// }
/// let ix = indices(&s, GyroAxes::NONE).unwrap();
/// assert!((ix.wdot_dop.unwrap() - 3f64.sqrt()).abs() < 1e-12);
/// assert_eq!(ix.sq2_dop, Some(0.0));
/// assert_eq!((ix.rank, format!("{:.2}", ix.cond)), (9, "3.23".into()));
/// ```
///
/// # Errors
/// [`Error::InvalidGeometry`] for an empty layout; [`Error::NoConvergence`] only for numerically
/// pathological input (validated sensors never cause it in practice).
pub fn indices(sensors: &[Sensor], gyro: GyroAxes) -> Result<Indices> {
    let unknowns = VariableSet::unknown_for(gyro);
    let stats = dispatch_column_stats(sensors, unknowns)?;
    let group_dop = |g: Group| {
        let cols = g.columns().and(unknowns);
        (cols.count() > 0).then(|| sqrt(cols.iter().map(|i| stats.cov[i][i].max(0.0)).sum::<f64>()))
    };
    let mut covariance = [[0.0; N_VARIABLES]; N_VARIABLES];
    for (dst, src) in covariance.iter_mut().zip(stats.cov.iter()) {
        dst.copy_from_slice(&src[..N_VARIABLES]);
    }
    Ok(Indices {
        unknowns,
        wdot_dop: group_dop(Group::AngularAcceleration),
        sq1_dop: group_dop(Group::CrossProducts),
        sq2_dop: group_dop(Group::Squares),
        f_dop: group_dop(Group::SpecificForce).unwrap_or(0.0),
        cond: stats.cond,
        rank: stats.rank,
        identifiable: stats.identifiable,
        covariance,
    })
}

/// Hanson's indices of a layout (J only: the quadratic terms are ignored, as in Hanson 2005).
///
/// # Errors
/// As [`indices`].
pub fn hanson_indices(sensors: &[Sensor]) -> Result<HansonIndices> {
    let stats = dispatch_column_stats(sensors, VariableSet::LINEAR)?;
    let trace = |g: Group| {
        sqrt(
            g.columns()
                .iter()
                .map(|i| stats.cov[i][i].max(0.0))
                .sum::<f64>(),
        )
    };
    Ok(HansonIndices {
        wdot_dop: trace(Group::AngularAcceleration),
        f_dop: trace(Group::SpecificForce),
        cond: stats.cond,
        rank: stats.rank,
    })
}

/// [`column_stats`] compiled for the widest SIMD instruction set of the CPU it runs on (pulp's
/// safe runtime dispatch: AVX2 on most x86-64 machines), so that the fixed-size kernels of
/// [`crate::linalg`], inlined into it, are vectorised four-wide; the portable build otherwise.
#[cfg(feature = "std")]
fn dispatch_column_stats(sensors: &[Sensor], columns: VariableSet) -> Result<ColumnStats> {
    struct Op<'a>(&'a [Sensor], VariableSet);
    impl pulp::WithSimd for Op<'_> {
        type Output = Result<ColumnStats>;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
            column_stats(self.0, self.1)
        }
    }
    pulp::Arch::new().dispatch(Op(sensors, columns))
}

#[cfg(not(feature = "std"))]
fn dispatch_column_stats(sensors: &[Sensor], columns: VariableSet) -> Result<ColumnStats> {
    column_stats(sensors, columns)
}

/// pinv of the Gram matrix, condition number, rank and identifiability of the sub-matrix of H
/// made of the columns in `columns`; results indexed by the 12 variables.
#[inline(always)]
fn column_stats(sensors: &[Sensor], columns: VariableSet) -> Result<ColumnStats> {
    let n = sensors.len();
    if n == 0 {
        return Err(Error::InvalidGeometry {
            argument: "positions",
            reason: "a layout needs at least one sensor".into(),
        });
    }
    let mut sel = [0usize; MAX_DIM];
    let m = columns.iter().fold(0, |k, c| {
        sel[k] = c;
        k + 1
    });
    let mut stats = ColumnStats {
        cov: ZERO,
        cond: f64::INFINITY,
        rank: 0,
        identifiable: VariableSet(0),
    };
    if m == 0 {
        return Ok(stats);
    }

    // One pass: the Gram matrix of the selected columns, as rank-one updates of whole 12-wide
    // rows (the unused columns of `hs` are zero), which vectorise.
    let mut gram = ZERO;
    for s in sensors {
        let h = h_row(s);
        let mut hs = [0.0; MAX_DIM];
        for a in 0..m {
            hs[a] = h[sel[a]];
        }
        for (row, &ha) in gram[..m].iter_mut().zip(&hs) {
            for (g, hb) in row.iter_mut().zip(&hs) {
                *g += ha * hb;
            }
        }
    }
    if gram.iter().flatten().any(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            argument: "H^T H",
            detail: "the layout's coordinates overflow; rescale them".into(),
        });
    }

    // Zero columns: variance 0, not identifiable, no part in the rank (DESIGN §4).
    let tol_factor = n.max(m) as f64 * f64::EPSILON;
    let max_norm = sqrt((0..m).map(|a| gram[a][a]).fold(0.0, f64::max));
    let mut nz = [0usize; MAX_DIM]; // positions (within `sel`) of the non-zero columns
    let mut mnz = 0;
    for a in 0..m {
        if sqrt(gram[a][a]) > tol_factor * max_norm {
            nz[mnz] = a;
            mnz += 1;
        }
    }
    if mnz == 0 {
        return Ok(stats);
    }
    let mut g = ZERO;
    for i in 0..mnz {
        for j in i..mnz {
            let v = gram[nz[i]][nz[j]];
            g[i][j] = v;
            g[j][i] = v;
        }
    }
    // H (N x m) has min(N, m) singular values; its non-zero part min(N, mnz). Any surplus is 0.
    let surplus_zero = n.min(m) > n.min(mnz);

    let fast = if n >= mnz {
        fast_path_tall(&g, mnz, surplus_zero, &sel, &nz, &mut stats)
            || qr_path_tall(
                sensors,
                &g,
                mnz,
                surplus_zero,
                tol_factor,
                &sel,
                &nz,
                &mut stats,
            )
    } else {
        fast_path_wide(sensors, mnz, &sel, &nz, &mut stats)
    };
    if !fast {
        exact_path(
            sensors,
            mnz,
            surplus_zero,
            tol_factor,
            &sel,
            &nz,
            &mut stats,
        )?;
    }
    Ok(stats)
}

/// The inverse of the symmetric positive-definite Gram matrix `g` (m x m) by a Cholesky
/// factorisation after equilibration, or `None` when that would not be accurate.
///
/// With `D` the square roots of the diagonal rounded to powers of two (so scaling is exact),
/// `Gs = D^-1 G D^-1` has a diagonal in [1/4, 1); `G^-1 = D^-1 Gs^-1 D^-1` then carries a
/// relative error of about `eps cond(Gs)`, and `cond(Gs) <= lambda_max(Gs) lambda_max(Gs^-1)
/// <= m trace(Gs^-1)`, which must stay below [`FAST_PATH_MAX_SCALED_COND`].
#[inline(always)]
fn spd_inverse(g: &Square, m: usize) -> Option<Square> {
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
fn cond_from_gram(g: &Square, inv: &Square, m: usize) -> Option<f64> {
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
fn fast_path_tall(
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
    for i in 0..m {
        for j in 0..m {
            out.cov[sel[nz[i]]][sel[nz[j]]] = p[i][j];
        }
        out.identifiable.0 |= 1 << sel[nz[i]];
    }
    out.rank = m;
    out.cond = cond;
    true
}

/// The m x m upper-triangular factor R of the non-zero columns of H (`H = Q R`), by Givens
/// rotations of the rows as they are generated (no N x m buffer).
fn qr_factor(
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
fn qr_path_tall(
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
    for i in 0..m {
        for j in 0..m {
            out.cov[sel[nz[i]]][sel[nz[j]]] = p[i][j];
        }
        out.identifiable.0 |= 1 << sel[nz[i]];
    }
    out.rank = m;
    out.cond = if surplus_zero {
        f64::INFINITY
    } else {
        s_max / s_min
    };
    true
}

/// Fast path for a wide block (N < m) of full row rank: with `K = (H H^T)^-1` (N x N),
/// `pinv(H^T H) = H^+ H^+T = (K H)^T (K H)`, the projector on the row space is `H^T K H`
/// (variable i is identifiable when its diagonal entry is 1) and the N singular values of H are
/// the square roots of the eigenvalues of `H H^T`. Returns false if `H H^T` is too
/// ill-conditioned (then the exact path decides the rank).
#[inline(always)]
fn fast_path_wide(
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
    for a in 0..m {
        for b in 0..m {
            out.cov[sel[nz[a]]][sel[nz[b]]] = cov[a][b];
        }
        if proj[a] >= 1.0 - IDENTIFIABLE_TOL {
            out.identifiable.0 |= 1 << sel[nz[a]];
        }
    }
    out.rank = n;
    out.cond = cond;
    true
}

/// Singular value decomposition of the non-zero columns: Givens QR of the rows into the m x m
/// factor R (same singular values and right singular vectors as H), then one-sided Jacobi on
/// R^T, whose columns end as `s_j v_j` (`R = W S V^T`, so `R^T W = V S`): the right singular
/// vectors of the range come out normalised, without accumulating the rotations.
fn exact_path(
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

#[cfg(feature = "alloc")]
pub use batch::{BatchSink, indices_batch, indices_batch_with};

#[cfg(feature = "alloc")]
mod batch {
    use super::*;
    use crate::detail;
    use alloc::vec::Vec;

    /// Receives the indices of layout `b` of a batch.
    pub trait BatchSink {
        /// Called once per layout, in order.
        fn put(&mut self, b: usize, ix: &Indices);
    }

    impl<F: FnMut(usize, &Indices)> BatchSink for F {
        fn put(&mut self, b: usize, ix: &Indices) {
            self(b, ix)
        }
    }

    /// Indices of B layouts of `n_sensors` sensors each; `positions` and `directions` hold
    /// `B * n_sensors` rows, layout after layout. Every input is validated before any result is
    /// produced, so on error `sink` has not been called.
    ///
    /// # Errors
    /// As [`Sensor::new`] (the message names the layout and sensor), [`Error::ShapeMismatch`] when
    /// the row counts do not fit `n_sensors`.
    pub fn indices_batch(
        positions: &[[f64; 3]],
        directions: &[[f64; 3]],
        n_sensors: usize,
        gyro: GyroAxes,
        sink: &mut impl BatchSink,
    ) -> Result<()> {
        indices_batch_with(
            positions,
            directions,
            n_sensors,
            gyro,
            sink,
            &mut crate::interrupt::never(),
        )
    }

    /// [`indices_batch`], calling `keep_going` every [`crate::interrupt::CHECK_EVERY`] sensors
    /// while validating and every as many layouts while evaluating.
    ///
    /// # Errors
    /// As [`indices_batch`], and [`Error::Interrupted`] when `keep_going` returns `false`.
    pub fn indices_batch_with(
        positions: &[[f64; 3]],
        directions: &[[f64; 3]],
        n_sensors: usize,
        gyro: GyroAxes,
        sink: &mut impl BatchSink,
        keep_going: crate::interrupt::KeepGoing<'_>,
    ) -> Result<()> {
        use crate::interrupt::{CHECK_EVERY, check};
        if n_sensors == 0 {
            return Err(Error::InvalidGeometry {
                argument: "positions",
                reason: "a layout needs at least one sensor".into(),
            });
        }
        if directions.len() != positions.len() {
            return Err(Error::ShapeMismatch {
                argument: "directions (one per position)",
                expected: positions.len(),
                got: directions.len(),
            });
        }
        if positions.len() % n_sensors != 0 {
            return Err(Error::ShapeMismatch {
                argument: "positions (rows, a multiple of n_sensors)",
                expected: n_sensors,
                got: positions.len(),
            });
        }
        let mut sensors = Vec::with_capacity(positions.len());
        for (i, (p, d)) in positions.iter().zip(directions).enumerate() {
            if i % CHECK_EVERY == 0 {
                check(keep_going)?;
            }
            let s =
                Sensor::at_index(*p, *d, i % n_sensors).map_err(|e| in_layout(e, i / n_sensors))?;
            sensors.push(s);
        }
        for (b, layout) in sensors.chunks_exact(n_sensors).enumerate() {
            if b % CHECK_EVERY == 0 {
                check(keep_going)?;
            }
            let ix = indices(layout, gyro)?;
            sink.put(b, &ix);
        }
        Ok(())
    }

    /// Prefix the detail of a sensor error with the layout it belongs to.
    fn in_layout(e: Error, b: usize) -> Error {
        match e {
            Error::NotFinite { argument, detail } => Error::NotFinite {
                argument,
                detail: detail!("layout {b}, {detail}"),
            },
            Error::InvalidGeometry { argument, reason } => Error::InvalidGeometry {
                argument,
                reason: detail!("layout {b}, {reason}"),
            },
            other => other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, Rotation3, Vector3};
    use proptest::prelude::*;

    const S: f64 = core::f64::consts::FRAC_1_SQRT_2;

    fn triad() -> Vec<Sensor> {
        (0..3)
            .map(|i| Sensor::new([0.0; 3], unit(i)).unwrap())
            .collect()
    }

    fn unit(i: usize) -> [f64; 3] {
        let mut e = [0.0; 3];
        e[i] = 1.0;
        e
    }

    fn with_triad(rot: &[([f64; 3], [f64; 3])]) -> Vec<Sensor> {
        let mut s = triad();
        s.extend(rot.iter().map(|(p, d)| Sensor::new(*p, *d).unwrap()));
        s
    }

    fn fig11() -> [Vec<Sensor>; 4] {
        let (x, y, z) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
        let neg = |v: [f64; 3]| [-v[0], -v[1], -v[2]];
        [
            with_triad(&[
                (x, [0.0, S, S]),
                (neg(x), [0.0, S, -S]),
                (y, [S, 0.0, S]),
                (neg(y), [-S, 0.0, S]),
                (z, [S, S, 0.0]),
                (neg(z), [S, -S, 0.0]),
            ]),
            with_triad(&[
                (x, y),
                (neg(x), y),
                (y, z),
                (neg(y), z),
                (z, x),
                (neg(z), x),
            ]),
            with_triad(&[(x, y), (x, z), (y, x), (y, z), (z, x), (z, y)]),
            with_triad(&[
                (x, neg(x)),
                (x, y),
                (y, neg(y)),
                (y, z),
                (z, x),
                (z, neg(z)),
            ]),
        ]
    }

    /// pinv(H^T H) from a (verified) nalgebra SVD of the 12-column H, independent of this module.
    fn reference(sensors: &[Sensor], cols: &[usize]) -> (DMatrix<f64>, f64, usize) {
        let h = DMatrix::from_fn(sensors.len(), cols.len(), |k, j| {
            crate::model::h_row(&sensors[k])[cols[j]]
        });
        let svd = crate::reference::Svd::of(&h);
        let tol = svd.tolerance();
        let rank = svd.s.iter().filter(|&&s| s > tol).count();
        let s_min = svd.s[svd.s.len() - 1];
        let cond = if s_min <= tol {
            f64::INFINITY
        } else {
            svd.s[0] / s_min
        };
        // pinv(H^T H) = pinv(H) pinv(H)^T, better conditioned than the pinv of the Gram matrix.
        let ph = svd.pinv(tol);
        (&ph * ph.transpose(), cond, rank)
    }

    #[test]
    fn table2_to_the_printed_digits() {
        let want = [
            ("a", "1.2247", "2.1213", "0.0000", "1.7321", "3.23", 9),
            ("b", "0.6124", "0.6124", "0.0000", "1.0000", "inf", 6),
            ("c", "1.7321", "1.7321", "0.0000", "1.7321", "3.23", 9),
            ("d", "1.2247", "1.2247", "2.1213", "1.7321", "4.22", 9),
        ];
        for (layout, w) in fig11().iter().zip(want) {
            let ix = indices(layout, GyroAxes::NONE).unwrap();
            let got = (
                w.0,
                format!("{:.4}", ix.wdot_dop.unwrap()),
                format!("{:.4}", ix.sq1_dop.unwrap()),
                format!("{:.4}", ix.sq2_dop.unwrap()),
                format!("{:.4}", ix.f_dop),
                format!("{:.2}", ix.cond),
                ix.rank,
            );
            assert_eq!(
                got,
                (
                    w.0,
                    w.1.into(),
                    w.2.into(),
                    w.3.into(),
                    w.4.into(),
                    w.5.into(),
                    w.6
                ),
                "Fig. 11{}",
                w.0
            );
        }
    }

    #[test]
    fn zero_columns_get_exactly_zero_variance_and_are_not_identifiable() {
        let ix = indices(&fig11()[0], GyroAxes::NONE).unwrap();
        for i in 6..9 {
            assert_eq!(ix.covariance[i][i], 0.0);
            assert!(!ix.identifiable.contains(i));
        }
        // Fig. 11b: wdot and omega_SQ1 columns coincide, so neither is identifiable on its own.
        let ix = indices(&fig11()[1], GyroAxes::NONE).unwrap();
        assert_eq!(ix.identifiable.iter().collect::<Vec<_>>(), vec![9, 10, 11]);
    }

    #[test]
    fn gr_imu_groups_are_absent_not_zero() {
        let ix = indices(&fig11()[3], GyroAxes::parse("yz").unwrap()).unwrap();
        assert_eq!(ix.sq1_dop, None);
        assert!(ix.wdot_dop.is_some() && ix.sq2_dop.is_some());
        assert_eq!(ix.unknowns.count(), 5);
        let ix = indices(&fig11()[3], GyroAxes::parse("xyz").unwrap()).unwrap();
        assert_eq!((ix.wdot_dop, ix.sq1_dop, ix.sq2_dop), (None, None, None));
        // Only f is left: every axis is measured by three of the nine sensors, D^T D = 3 I.
        assert!((ix.f_dop - 1.0).abs() < 1e-12, "{}", ix.f_dop);
    }

    #[test]
    fn hanson_cannot_tell_fig11a_from_fig11b() {
        // Section 5: J of Figs. 11a and 11b give the same Hanson indices (wdot_dop = sqrt(1.5),
        // f_dop = 1, cond = sqrt(1.5), computed by hand from J^T J), while H shows that 11b is
        // rank deficient.
        let [a, b, _, _] = fig11();
        let (ha, hb) = (hanson_indices(&a).unwrap(), hanson_indices(&b).unwrap());
        for h in [ha, hb] {
            assert!(
                (h.wdot_dop - 1.5f64.sqrt()).abs() < 1e-12 && (h.f_dop - 1.0).abs() < 1e-12,
                "{h:?}"
            );
            assert!((h.cond - 1.5f64.sqrt()).abs() < 1e-12 && h.rank == 6);
        }
        assert!(indices(&a, GyroAxes::NONE).unwrap().cond.is_finite());
        assert!(indices(&b, GyroAxes::NONE).unwrap().cond.is_infinite());
    }

    #[test]
    fn degenerate_layouts_give_inf_not_errors() {
        let same: Vec<Sensor> = (0..5)
            .map(|_| Sensor::new([0.1, 0.2, 0.3], [1.0, 1.0, 0.0]).unwrap())
            .collect();
        let ix = indices(&same, GyroAxes::NONE).unwrap();
        assert!(ix.cond.is_infinite());
        assert_eq!(ix.rank, 1);
        assert!(indices(&[], GyroAxes::NONE).is_err());
    }

    fn sensor_strategy() -> impl Strategy<Value = Sensor> {
        (
            prop::array::uniform3(-1.0..1.0f64),
            prop::array::uniform3(-1.0..1.0f64),
        )
            .prop_filter("direction", |(_, d)| Vector3::from(*d).norm() > 0.1)
            .prop_map(|(p, d)| Sensor::new(p, d).unwrap())
    }

    proptest! {
        #[test]
        fn matches_an_independent_svd(layout in prop::collection::vec(sensor_strategy(), 1..24), g in 0u8..8, l in 1e-3..1.0f64) {
            // Lever arms from 1 mm to 1 m grade the columns of H over several decades.
            let layout: Vec<Sensor> = layout.iter().map(|s| s.scaled(l)).collect();
            let gyro = GyroAxes::from_bits(g);
            let unknowns = VariableSet::unknown_for(gyro);
            let cols: Vec<usize> = unknowns.iter().collect();
            let ix = indices(&layout, gyro).unwrap();
            let (p, cond, rank) = reference(&layout, &cols);
            prop_assert_eq!(ix.rank, rank);
            if cond.is_finite() && cond < 1e6 {
                prop_assert!((ix.cond - cond).abs() <= 1e-7 * cond, "{} vs {}", ix.cond, cond);
                for (a, &i) in cols.iter().enumerate() {
                    for (b, &j) in cols.iter().enumerate() {
                        let scale = (p[(a, a)] * p[(b, b)]).sqrt().max(1e-300);
                        prop_assert!((ix.covariance[i][j] - p[(a, b)]).abs() <= 1e-6 * scale);
                    }
                }
            } else if cond.is_infinite() {
                prop_assert!(ix.cond.is_infinite() || ix.cond > 1e12);
            }
        }

        #[test]
        fn wdot_and_f_dops_are_invariant_under_rotation(layout in prop::collection::vec(sensor_strategy(), 12..20),
                                                       axis in prop::array::uniform3(-1.0..1.0f64), angle in -3.0..3.0f64) {
            let ix = indices(&layout, GyroAxes::NONE).unwrap();
            prop_assume!(ix.rank == 12 && ix.cond < 1e3);
            prop_assume!(Vector3::from(axis).norm() > 0.1);
            let rot = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::from(axis)), angle);
            let turned: Vec<Sensor> = layout.iter().map(|s| s.rotated(rot.matrix())).collect();
            let jx = indices(&turned, GyroAxes::NONE).unwrap();
            let (a, b) = (ix.wdot_dop.unwrap(), jx.wdot_dop.unwrap());
            prop_assert!((a - b).abs() <= 1e-9 * a, "{} vs {}", a, b);
            prop_assert!((ix.f_dop - jx.f_dop).abs() <= 1e-9 * ix.f_dop);
        }

        #[test]
        fn dops_scale_with_the_lever_arm(layout in prop::collection::vec(sensor_strategy(), 12..20), l in 0.01..10.0f64) {
            let ix = indices(&layout, GyroAxes::NONE).unwrap();
            prop_assume!(ix.rank == 12 && ix.cond < 1e3);
            let scaled: Vec<Sensor> = layout.iter().map(|s| s.scaled(l)).collect();
            let jx = indices(&scaled, GyroAxes::NONE).unwrap();
            // H's wdot and quadratic columns scale with l, f columns do not: wdot_dop ~ 1/l.
            let (a, b) = (ix.wdot_dop.unwrap(), jx.wdot_dop.unwrap());
            prop_assert!((a / l - b).abs() <= 1e-8 * b, "{} vs {}", a / l, b);
            let (a, b) = (ix.sq1_dop.unwrap(), jx.sq1_dop.unwrap());
            prop_assert!((a / l - b).abs() <= 1e-8 * b);
            prop_assert!((ix.f_dop - jx.f_dop).abs() <= 1e-8 * ix.f_dop);
        }
    }

    #[test]
    fn batch_equals_one_by_one_and_names_the_bad_layout() {
        let layouts = fig11();
        let pos: Vec<[f64; 3]> = layouts
            .iter()
            .flatten()
            .map(|s| (*s.position()).into())
            .collect();
        let dir: Vec<[f64; 3]> = layouts
            .iter()
            .flatten()
            .map(|s| (*s.direction()).into())
            .collect();
        let mut got = vec![];
        indices_batch(
            &pos,
            &dir,
            9,
            GyroAxes::NONE,
            &mut |_b: usize, ix: &Indices| got.push(ix.clone()),
        )
        .unwrap();
        assert_eq!(got.len(), 4);
        for (l, g) in layouts.iter().zip(&got) {
            let one = indices(l, GyroAxes::NONE).unwrap();
            assert_eq!((one.rank, one.identifiable), (g.rank, g.identifiable));
            for i in 0..12 {
                for j in 0..12 {
                    assert!((one.covariance[i][j] - g.covariance[i][j]).abs() < 1e-14);
                }
            }
        }
        let mut bad = pos.clone();
        bad[2 * 9 + 4][1] = f64::NAN;
        let mut calls = 0;
        let e = indices_batch(
            &bad,
            &dir,
            9,
            GyroAxes::NONE,
            &mut |_b: usize, _: &Indices| calls += 1,
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("layout 2, sensor 4, component 1"),
            "{e}"
        );
        assert_eq!(calls, 0);
        assert!(
            indices_batch(
                &pos,
                &dir,
                7,
                GyroAxes::NONE,
                &mut |_b: usize, _: &Indices| {}
            )
            .is_err()
        );
    }
}
