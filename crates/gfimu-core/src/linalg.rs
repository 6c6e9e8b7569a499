//! Fixed-capacity dense kernels for matrices of at most [`MAX_DIM`] columns.
//!
//! The placement indices need, for every candidate layout, `pinv(H^T H)` and the extreme singular
//! values of an N x m matrix (m <= 12). nalgebra's general SVD takes about 8 us for 12 x 12, more
//! than the 3 us budget for a whole layout, so the fast path here works on the m x m Gram matrix
//! (Cholesky inverse, largest eigenvalues by Householder tridiagonalisation and Laguerre's
//! iteration; the loops keep several independent accumulators because their speed is bound
//! by floating-point latency, not throughput),
//! and [`crate::indices`] falls back to a Givens QR of the rows, then to a one-sided Jacobi SVD
//! ([`jacobi_svd`]), whenever the Gram matrix is too ill-conditioned to be accurate.
//! Everything here lives on the stack: no allocation, `no_std`.

#![allow(clippy::needless_range_loop)] // index loops mirror the textbook algorithms

use crate::math::{frexp, pow2, sqrt};

/// Largest number of columns handled.
pub const MAX_DIM: usize = 12;

/// A square m x m matrix (m <= [`MAX_DIM`]) in a fixed 12 x 12 buffer, row-major.
pub type Square = [[f64; MAX_DIM]; MAX_DIM];

/// The zero buffer.
pub const ZERO: Square = [[0.0; MAX_DIM]; MAX_DIM];

/// Dot product with four independent accumulators (floating-point addition is not
/// associative, so the compiler cannot split the dependency chain by itself).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    for (l, (x, y)) in ra.iter().zip(rb).enumerate() {
        acc[l] += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// In-place Cholesky factorisation `A = L L^T` of the leading m x m block (lower triangle read
/// and overwritten with L; the strict upper triangle is left as it was). Returns `false` if a
/// pivot is not positive and finite.
#[inline(always)]
pub fn cholesky_in_place(a: &mut Square, m: usize) -> bool {
    let m = m.min(MAX_DIM);
    for j in 0..m {
        let Some((row_j, below)) = a[j..m].split_first_mut() else {
            return false;
        };
        let d = row_j[j] - dot(&row_j[..j], &row_j[..j]);
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let ljj = sqrt(d);
        row_j[j] = ljj;
        let inv = 1.0 / ljj;
        for row_i in below.iter_mut() {
            row_i[j] = (row_i[j] - dot(&row_i[..j], &row_j[..j])) * inv;
        }
    }
    true
}

/// `(L L^T)^{-1}` from a Cholesky factor L (leading m x m lower triangle of `l`), written in full
/// (both triangles) into `out`; the rest of `out` is zeroed.
#[inline(always)]
pub fn cholesky_inverse(l: &Square, m: usize, out: &mut Square) {
    let m = m.min(MAX_DIM);
    // W = L^{-1}, lower triangular, row by row: W_i = (e_i - sum_{k<i} L_ik W_k) / L_ii.
    // Rows are handled 12 wide (W_k vanishes beyond k), which the compiler vectorises.
    let mut w = ZERO;
    for i in 0..m {
        let mut row = [0.0f64; MAX_DIM];
        row[i] = 1.0;
        for k in 0..i {
            let c = l[i][k];
            let wk = &w[k];
            for j in 0..MAX_DIM {
                row[j] -= c * wk[j];
            }
        }
        let inv = 1.0 / l[i][i];
        for v in row.iter_mut() {
            *v *= inv;
        }
        w[i] = row;
    }
    // (L L^T)^{-1} = W^T W: row i is sum over k >= i of W_ki W_k.
    *out = ZERO;
    for (k, wk) in w[..m].iter().enumerate() {
        for i in 0..=k {
            let c = wk[i];
            let row = &mut out[i];
            for j in 0..MAX_DIM {
                row[j] += c * wk[j];
            }
        }
    }
}

/// The largest eigenvalue of the symmetric positive-semidefinite leading m x m block of `a`
/// (both triangles must hold the matrix; `a` is destroyed).
///
/// Householder tridiagonalisation, then Laguerre's iteration on the characteristic polynomial
/// from above the spectrum (a Gershgorin bound): for a real-rooted polynomial it converges
/// monotonically and cubically to the largest root, and the three-term recurrence of the
/// characteristic polynomials of the leading blocks gives `p'/p` and `p''/p` in O(m) without
/// a division. Both steps are normwise backward stable, so the result has a relative error of
/// a few ulps. Returns `None` for non-finite input or if the iteration fails.
#[inline(always)]
pub fn largest_eigenvalue(a: &mut Square, m: usize) -> Option<f64> {
    let t = Tridiagonal::new(a, m)?;
    if t.upper <= 0.0 {
        return (t.upper == 0.0).then_some(0.0);
    }
    // For a positive-semidefinite matrix the trace also bounds the largest eigenvalue.
    let trace: f64 = t.d[..t.m].iter().sum();
    let upper = t.upper.min(trace.max(0.0));
    let mut hi = [LaguerreState::new(
        -upper * (1.0 + 4.0 * f64::EPSILON) - f64::MIN_POSITIVE,
    )];
    for _ in 0..60 {
        if hi[0].done {
            break;
        }
        LaguerreState::step_all(&mut hi, [&t.neg[..t.m]], &t.b[..t.m])?;
    }
    hi[0].done.then_some(-hi[0].x * t.unit)
}

/// The smallest and the largest eigenvalue of the symmetric positive-definite leading m x m
/// block of `a` (both triangles; destroyed), as [`largest_eigenvalue`] with a second Laguerre
/// iteration from `lower_bound` (a number known to be below the smallest eigenvalue, e.g. 0 or
/// `1 / trace(A^-1)`) for the smallest, the two interleaved.
///
/// The smallest carries an absolute error of order `m eps lambda_max` (the tridiagonal
/// reduction is normwise stable), i.e. a relative error of order `m eps cond`. Returns `None`
/// if the matrix is not numerically positive definite above `lower_bound` or an iteration fails.
#[inline(always)]
pub fn extreme_eigenvalues(a: &mut Square, m: usize, lower_bound: f64) -> Option<(f64, f64)> {
    let t = Tridiagonal::new(a, m)?;
    if t.upper <= 0.0 || lower_bound.is_nan() || lower_bound < 0.0 {
        return None;
    }
    // For a positive-definite matrix the trace also bounds the largest eigenvalue.
    let trace: f64 = t.d[..t.m].iter().sum();
    let upper = t.upper.min(trace);
    // The smallest eigenvalue of T, and of -T for the largest, the two recurrences in step.
    let mut both = [
        LaguerreState::new(lower_bound / t.unit),
        LaguerreState::new(-upper * (1.0 + 4.0 * f64::EPSILON) - f64::MIN_POSITIVE),
    ];
    for _ in 0..60 {
        if both[0].done && both[1].done {
            break;
        }
        LaguerreState::step_all(&mut both, [&t.d[..t.m], &t.neg[..t.m]], &t.b[..t.m])?;
    }
    let [lo, hi] = both;
    // Equal eigenvalues may come out in the wrong order by an ulp.
    let (lmin, lmax) = (lo.x.min(-hi.x), lo.x.max(-hi.x));
    (lo.done && hi.done && lmin > 0.0).then_some((lmin * t.unit, lmax * t.unit))
}

/// A symmetric tridiagonal matrix prepared for Laguerre's iteration, in units of `unit` (a power
/// of two, so the scaling is exact) that bring the largest diagonal entry of the matrix it was
/// made from into [1/2, 1). For a positive-semidefinite matrix the Householder reduction then
/// cannot overflow (and only entries far below eps times the norm can underflow), and the
/// characteristic polynomials of the leading blocks stay far from overflow (below about 50^12).
struct Tridiagonal {
    m: usize,
    /// Diagonal, and its negation.
    d: [f64; MAX_DIM],
    neg: [f64; MAX_DIM],
    /// `b[i]` = square of the coupling of rows `i-1` and `i`.
    b: [f64; MAX_DIM],
    /// Gershgorin bound on the largest eigenvalue.
    upper: f64,
    /// The matrix is `unit` times the one stored.
    unit: f64,
}

impl Tridiagonal {
    #[inline(always)]
    fn new(a: &mut Square, m: usize) -> Option<Self> {
        let m = m.min(MAX_DIM);
        if m == 0 {
            return None;
        }
        let mut t = Tridiagonal {
            m,
            d: [0.0; MAX_DIM],
            neg: [0.0; MAX_DIM],
            b: [0.0; MAX_DIM],
            upper: f64::NEG_INFINITY,
            unit: 1.0,
        };
        // For a positive-semidefinite matrix the largest entry is on the diagonal.
        let max_diag = (0..m).map(|i| a[i][i].abs()).fold(0.0, f64::max);
        let (_, exp) = frexp(max_diag); // exponent 0 (no scaling) for 0, subnormals, NaN
        let scale = pow2(-exp);
        if scale != 1.0 {
            for row in a[..m].iter_mut() {
                for v in row[..m].iter_mut() {
                    *v *= scale;
                }
            }
        }
        t.unit = 1.0 / scale;
        let mut e = [0.0f64; MAX_DIM];
        tridiagonalize(a, m, &mut t.d, &mut e);
        for i in 0..m {
            t.neg[i] = -t.d[i];
            let left = if i > 0 { e[i - 1].abs() } else { 0.0 };
            if i > 0 {
                t.b[i] = e[i - 1] * e[i - 1];
            }
            t.upper = t
                .upper
                .max(t.d[i] + left + if i + 1 < m { e[i].abs() } else { 0.0 });
        }
        let finite = t.d[..m].iter().chain(&t.b[..m]).all(|v| v.is_finite());
        (finite && t.upper.is_finite()).then_some(t)
    }
}

/// Laguerre's iteration towards the smallest eigenvalue of a tridiagonal matrix (diagonal `a`,
/// squared couplings `b`), from a start `x` below it.
struct LaguerreState {
    x: f64,
    moved: bool,
    done: bool,
}

impl LaguerreState {
    fn new(x: f64) -> Self {
        LaguerreState {
            x,
            moved: false,
            done: false,
        }
    }

    /// One step of each of the `L` iterations not yet done, on the tridiagonal matrices with
    /// diagonals `diag` and the shared squared couplings `b`. The recurrences run interleaved:
    /// each is a chain of dependent divisions, so two cost about as much time as one. `None`
    /// if a start is not below its spectrum or an iteration breaks down.
    #[inline(always)]
    fn step_all<const L: usize>(
        states: &mut [LaguerreState; L],
        diag: [&[f64]; L],
        b: &[f64],
    ) -> Option<()> {
        let x: [f64; L] = core::array::from_fn(|l| states[l].x);
        // p_i = det(T_i - x I) of the leading i x i blocks and their first two derivatives in x,
        // by the three-term recurrence p_i = c_i p_{i-1} - b_i p_{i-2}, c_i = a_i - x: no
        // division on the chain of dependent operations (the pivots p_i / p_{i-1} would need
        // one per row).
        let mut p: [f64; L] = core::array::from_fn(|l| diag[l][0] - x[l]);
        let (mut dp, mut ddp) = ([-1.0; L], [0.0; L]);
        let (mut p1, mut dp1, mut ddp1) = ([1.0; L], [0.0; L], [0.0; L]); // p_{i-2} and derivatives
        let mut below: [bool; L] = core::array::from_fn(|l| p[l] > 0.0); // false for NaN too
        for (i, &bi) in b.iter().enumerate().skip(1) {
            for l in 0..L {
                let c = diag[l][i] - x[l];
                let next = (
                    c * p[l] - bi * p1[l],
                    c * dp[l] - p[l] - bi * dp1[l],
                    c * ddp[l] - 2.0 * dp[l] - bi * ddp1[l],
                );
                (p1[l], dp1[l], ddp1[l]) = (p[l], dp[l], ddp[l]);
                (p[l], dp[l], ddp[l]) = next;
                // Every leading minor positive: x is below the spectrum.
                below[l] &= p[l] > 0.0;
            }
        }
        // Laguerre's G = p'/p and H = G^2 - p''/p.
        let g: [f64; L] = core::array::from_fn(|l| dp[l] / p[l]);
        let h: [f64; L] = core::array::from_fn(|l| g[l] * g[l] - ddp[l] / p[l]);
        let nf = b.len() as f64;
        for (l, state) in states.iter_mut().enumerate() {
            if state.done {
                continue;
            }
            if !below[l] {
                // A non-positive leading minor: x is not below the spectrum. After a step that
                // can only be rounding at convergence; at the start the matrix is not positive
                // definite.
                state.done = true;
                if !state.moved {
                    return None;
                }
                continue;
            }
            let disc = ((nf - 1.0) * (nf * h[l] - g[l] * g[l])).max(0.0);
            let denom = g[l] - sqrt(disc); // g < 0 below the spectrum: the larger magnitude
            if !(denom < 0.0 && denom.is_finite()) {
                return None;
            }
            let step = -nf / denom;
            let next = x[l] + step;
            if step <= 4.0 * f64::EPSILON * next.abs() {
                state.done = true;
            }
            if step > 0.0 {
                state.x = next;
                state.moved = true;
            }
        }
        Some(())
    }
}

/// Householder reduction of the symmetric leading m x m block of `a` (both triangles) to
/// tridiagonal form: diagonal `d[..m]`, sub-diagonal `e[..m-1]` (`e[i]` couples `i` and `i+1`).
/// `a` is destroyed; entries outside the leading block must be zero.
///
/// Every step works on whole 12-wide rows (the reflector is zero outside the active block, so
/// the extra products vanish): more arithmetic than the triangular loops of `tred2`, but
/// fixed-length loops that the compiler unrolls and vectorises, which is faster at this size.
#[inline(always)]
pub fn tridiagonalize(a: &mut Square, m: usize, d: &mut [f64; MAX_DIM], e: &mut [f64; MAX_DIM]) {
    let m = m.min(MAX_DIM);
    for i in (2..m).rev() {
        // Reflector P = I - u u^T / h turning row i's leading part into a multiple of e_{i-1}.
        let mut u = [0.0f64; MAX_DIM];
        u[..i].copy_from_slice(&a[i][..i]);
        let h0 = dot12(&u, &u);
        if h0 == 0.0 {
            e[i - 1] = 0.0;
            continue;
        }
        let f = u[i - 1];
        let g = if f >= 0.0 { -sqrt(h0) } else { sqrt(h0) };
        e[i - 1] = g;
        let h = h0 - f * g;
        u[i - 1] = f - g;
        let inv_h = 1.0 / h;
        // p = A u / h over the active rows (A symmetric: a sum of rows, 12-wide axpys with no
        // horizontal reductions; the entries from i on are not part of p and are cleared),
        // K = u.p / 2h, q = p - K u.
        let mut p = [0.0f64; MAX_DIM];
        for (row, &uk) in a[..i].iter().zip(&u) {
            for (pj, &akj) in p.iter_mut().zip(row) {
                *pj += uk * akj;
            }
        }
        for (j, pj) in p.iter_mut().enumerate() {
            *pj = if j < i { *pj * inv_h } else { 0.0 };
        }
        let kk = dot12(&u, &p) * 0.5 * inv_h;
        let mut q = [0.0f64; MAX_DIM];
        for k in 0..MAX_DIM {
            q[k] = p[k] - kk * u[k];
        }
        // A <- A - u q^T - q u^T (only the active block changes: u and q vanish outside it).
        // Row i-1 first: the next reflector is made from it, so that step's chain of dependent
        // operations can start while the other rows are still being updated.
        for (row, (&uj, &qj)) in a[..i].iter_mut().zip(u.iter().zip(&q)).rev() {
            for (r, (&qk, &uk)) in row[..i].iter_mut().zip(q[..i].iter().zip(&u[..i])) {
                *r -= uj * qk + qj * uk;
            }
        }
    }
    for i in 0..m {
        d[i] = a[i][i];
    }
    e[m.saturating_sub(1)] = 0.0;
    if m >= 2 {
        e[0] = a[1][0];
    }
}

/// Dot product of two 12-vectors with independent partial sums.
#[inline(always)]
fn dot12(a: &[f64; MAX_DIM], b: &[f64; MAX_DIM]) -> f64 {
    let mut acc = [0.0f64; 4];
    for k in 0..MAX_DIM {
        acc[k % 4] += a[k] * b[k];
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// One-sided Jacobi SVD (Hestenes, with Rutishauser's rotations) of a `rows x cols` matrix A
/// stored column-major in `a` (column j is `a[j * rows..(j + 1) * rows]`).
///
/// On return the columns of `a` are `s_j u_j` (`A V = U diag(s)`), `v` (`cols x cols`,
/// column-major, overwritten) holds the right singular vectors, and `s[..cols]` the singular
/// values, unsorted. An empty `v` skips accumulating the rotations (when only `U diag(s)` is
/// wanted). Pairs of columns are rotated until every pair is orthogonal to working
/// precision (`|a_p . a_q| <= rows eps |a_p| |a_q|`); the result is accurate to about `eps |A|` in
/// absolute terms also for repeated and zero singular values (the `svd` module says why not
/// nalgebra's). Returns `false` if 60 sweeps do not converge (only for non-finite input).
/// No allocation.
pub fn jacobi_svd(a: &mut [f64], rows: usize, cols: usize, v: &mut [f64], s: &mut [f64]) -> bool {
    let with_v = !v.is_empty();
    if a.len() < rows * cols || (with_v && v.len() < cols * cols) || s.len() < cols {
        return false;
    }
    if with_v {
        for (k, x) in v[..cols * cols].iter_mut().enumerate() {
            *x = if k % (cols + 1) == 0 { 1.0 } else { 0.0 };
        }
    }
    let col_dot = |a: &[f64], p: usize, q: usize| -> f64 {
        a[p * rows..(p + 1) * rows]
            .iter()
            .zip(&a[q * rows..(q + 1) * rows])
            .map(|(x, y)| x * y)
            .sum()
    };
    // A pair counts as orthogonal at `|a_p . a_q| <= rows eps |a_p| |a_q|`: below that the
    // rounding of a rotation can leave a residue as large as the one it removes, and the sweeps
    // could cycle (the bound of LAPACK's dgesvj is of this size).
    let tol = (rows.max(2)) as f64 * f64::EPSILON;
    let mut converged = false;
    for _sweep in 0..60 {
        let mut rotated = false;
        for p in 0..cols {
            for q in p + 1..cols {
                let alpha = col_dot(a, p, p);
                let beta = col_dot(a, q, q);
                let gamma = col_dot(a, p, q);
                if !(alpha.is_finite() && beta.is_finite() && gamma.is_finite()) {
                    return false;
                }
                if alpha == 0.0 || beta == 0.0 || gamma.abs() <= tol * sqrt(alpha) * sqrt(beta) {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = if zeta.abs() > 1e150 {
                    0.5 / zeta
                } else {
                    let t = 1.0 / (zeta.abs() + sqrt(1.0 + zeta * zeta));
                    if zeta < 0.0 { -t } else { t }
                };
                let c = 1.0 / sqrt(1.0 + t * t);
                let sn = c * t;
                rotate_columns(a, rows, p, q, c, sn);
                if with_v {
                    rotate_columns(v, cols, p, q, c, sn);
                }
            }
        }
        if !rotated {
            converged = true;
            break;
        }
    }
    for (j, sj) in s[..cols].iter_mut().enumerate() {
        *sj = sqrt(col_dot(a, j, j));
    }
    converged
}

/// `(x_p, x_q) <- (c x_p - s x_q, s x_p + c x_q)` for columns p < q of a column-major matrix.
fn rotate_columns(x: &mut [f64], rows: usize, p: usize, q: usize, c: f64, s: f64) {
    let (left, right) = x.split_at_mut(q * rows);
    let xp = &mut left[p * rows..(p + 1) * rows];
    let xq = &mut right[..rows];
    for (a, b) in xp.iter_mut().zip(xq.iter_mut()) {
        let (u, w) = (*a, *b);
        *a = c * u - s * w;
        *b = s * u + c * w;
    }
}

#[inline(always)]
fn hypot(a: f64, b: f64) -> f64 {
    let (a, b) = (a.abs(), b.abs());
    let (big, small) = if a > b { (a, b) } else { (b, a) };
    if big == 0.0 {
        0.0
    } else {
        let t = small / big;
        big * sqrt(1.0 + t * t)
    }
}

/// Stream one row (leading m entries of `row`, which is destroyed) into the upper-triangular
/// factor `r` of a QR factorisation, by Givens rotations: afterwards `R^T R` has grown by
/// `row row^T`. Starting from `r = ZERO` and adding the N rows of a matrix A gives `A = Q R`.
#[inline(always)]
pub fn givens_add_row(r: &mut Square, m: usize, row: &mut [f64; MAX_DIM]) {
    for j in 0..m {
        let x = row[j];
        if x == 0.0 {
            continue;
        }
        let rjj = r[j][j];
        let rho = hypot(rjj, x);
        let (c, s) = (rjj / rho, x / rho);
        r[j][j] = rho;
        row[j] = 0.0;
        for k in j + 1..m {
            let (a, b) = (r[j][k], row[k]);
            r[j][k] = c * a + s * b;
            row[k] = c * b - s * a;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;
    use proptest::prelude::*;

    fn to_square(m: &DMatrix<f64>) -> Square {
        let mut a = ZERO;
        for i in 0..m.nrows() {
            for j in 0..m.ncols() {
                a[i][j] = m[(i, j)];
            }
        }
        a
    }

    fn random_matrix(rows: usize, cols: usize, seed: u64) -> DMatrix<f64> {
        let mut s = seed.wrapping_mul(2654435761).wrapping_add(1);
        DMatrix::from_fn(rows, cols, |_, _| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / (1u64 << 53) as f64 - 0.5
        })
    }

    proptest! {
        #[test]
        fn extreme_eigenvalues_match_the_reference_svd(m in 1usize..=12, extra in 0usize..6, seed in any::<u64>(), grade in 0.0..8.0f64, decades in -150i32..150) {
            // Columns graded over `grade` decades, like H's lever-arm and specific-force columns;
            // the whole matrix scaled by 10^decades (the eigenvalues must scale with it).
            let mut a = random_matrix(m + extra, m, seed);
            for j in 0..m {
                let f = 10f64.powf(-grade * j as f64 / m as f64 + decades as f64);
                a.column_mut(j).scale_mut(f);
            }
            let gram = a.transpose() * &a;
            let sv = crate::reference::Svd::of(&a).s;
            let (smax, smin) = (sv[0], sv[m - 1]);
            let got = largest_eigenvalue(&mut to_square(&gram), m).unwrap();
            prop_assert!((got - smax * smax).abs() <= 1e-13 * smax * smax, "{got} vs {}", smax * smax);
            // The smallest: absolute error of order m eps lambda_max.
            match extreme_eigenvalues(&mut to_square(&gram), m, 0.0) {
                Some((lo, hi)) => {
                    prop_assert!((hi - smax * smax).abs() <= 1e-13 * smax * smax);
                    prop_assert!((lo - smin * smin).abs() <= 1e-13 * smax * smax, "{lo} vs {}", smin * smin);
                }
                None => prop_assert!(smin * smin <= 1e-13 * smax * smax, "refused a well-conditioned matrix"),
            }
        }

        #[test]
        fn cholesky_inverse_is_the_inverse(m in 1usize..=12, seed in any::<u64>()) {
            let a = random_matrix(m + 3, m, seed);
            let gram = a.transpose() * &a;
            let mut l = to_square(&gram);
            prop_assert!(cholesky_in_place(&mut l, m));
            let mut inv = ZERO;
            cholesky_inverse(&l, m, &mut inv);
            let inv_m = DMatrix::from_fn(m, m, |i, j| inv[i][j]);
            let eye = &gram * inv_m;
            let cond = gram.norm() * eye.norm();
            prop_assert!((eye - DMatrix::<f64>::identity(m, m)).amax() < 1e-13 * cond);
        }

        #[test]
        fn givens_qr_reproduces_the_gram_matrix(m in 1usize..=12, n in 1usize..20, seed in any::<u64>()) {
            let a = random_matrix(n, m, seed);
            let mut r = ZERO;
            for k in 0..n {
                let mut row = [0.0; MAX_DIM];
                for j in 0..m { row[j] = a[(k, j)]; }
                givens_add_row(&mut r, m, &mut row);
            }
            let r_m = DMatrix::from_fn(m, m, |i, j| r[i][j]);
            for i in 0..m { for j in 0..i { prop_assert_eq!(r[i][j], 0.0); } }
            let diff = r_m.transpose() * &r_m - a.transpose() * &a;
            prop_assert!(diff.amax() < 1e-13 * (1.0 + n as f64));
        }
    }

    #[test]
    fn largest_eigenvalue_of_known_matrices() {
        // diag(3, 1, 2); [[2, 1], [1, 2]] (1 and 3); the 12 x 12 second difference matrix
        // tridiag(-1, 2, -1), eigenvalues 2 - 2 cos(k pi / 13); a rank-one matrix; zero.
        let mut a = ZERO;
        a[0][0] = 3.0;
        a[1][1] = 1.0;
        a[2][2] = 2.0;
        assert_eq!(largest_eigenvalue(&mut a, 3), Some(3.0));
        let mut b = ZERO;
        b[0][..2].copy_from_slice(&[2.0, 1.0]);
        b[1][..2].copy_from_slice(&[1.0, 2.0]);
        assert!((largest_eigenvalue(&mut b, 2).unwrap() - 3.0).abs() < 1e-15);
        let mut t = ZERO;
        for i in 0..12 {
            t[i][i] = 2.0;
            if i > 0 {
                t[i][i - 1] = -1.0;
                t[i - 1][i] = -1.0;
            }
        }
        let (lo, hi2) = extreme_eigenvalues(&mut t.clone(), 12, 0.0).unwrap();
        let hi = largest_eigenvalue(&mut t, 12).unwrap();
        let pi13 = core::f64::consts::PI / 13.0;
        let want = 2.0 - 2.0 * (12.0 * pi13).cos();
        assert!(
            (hi - want).abs() < 1e-14 && (hi2 - want).abs() < 1e-14,
            "{hi} vs {want}"
        );
        assert!((lo - (2.0 - 2.0 * pi13.cos())).abs() < 1e-14, "{lo}");
        let mut r1 = ZERO;
        for i in 0..4 {
            for j in 0..4 {
                r1[i][j] = (i + 1) as f64 * (j + 1) as f64;
            }
        }
        assert!((largest_eigenvalue(&mut r1, 4).unwrap() - 30.0).abs() < 1e-13);
        let mut zero = ZERO;
        assert_eq!(largest_eigenvalue(&mut zero, 3), Some(0.0));
    }

    /// A = U S V^T with U, V orthonormal on the range, against nalgebra's products only.
    fn check_jacobi(a: &DMatrix<f64>) {
        let (rows, cols) = a.shape();
        let mut buf: Vec<f64> = a.as_slice().to_vec(); // nalgebra is column-major
        let mut v = vec![0.0; cols * cols];
        let mut s = vec![0.0; cols];
        assert!(jacobi_svd(&mut buf, rows, cols, &mut v, &mut s));
        let us = DMatrix::from_column_slice(rows, cols, &buf);
        let vm = DMatrix::from_column_slice(cols, cols, &v);
        let scale = a.norm().max(1e-300);
        // V orthogonal, A V = U S, and U S has orthogonal columns.
        assert!((vm.transpose() * &vm - DMatrix::<f64>::identity(cols, cols)).amax() < 1e-13);
        assert!((a * &vm - &us).amax() < 1e-13 * scale);
        let g = us.transpose() * &us;
        for p in 0..cols {
            assert!((g[(p, p)].sqrt() - s[p]).abs() <= 1e-13 * scale);
            for q in 0..cols {
                if p != q {
                    assert!(g[(p, q)].abs() <= 1e-13 * scale * scale, "{}", g[(p, q)]);
                }
            }
        }
    }

    proptest! {
        #[test]
        fn jacobi_svd_factors_random_and_degenerate_matrices(rows in 1usize..14, cols in 1usize..13, seed in any::<u64>(), dup in 0usize..4) {
            let mut a = random_matrix(rows, cols, seed);
            // Repeated rows and columns give repeated and zero singular values.
            for k in 0..dup.min(rows.saturating_sub(1)) {
                let r = a.row(k).into_owned();
                a.set_row(rows - 1 - k, &r);
            }
            if cols > 2 && dup > 1 {
                let c = a.column(0).into_owned();
                a.set_column(cols - 1, &c);
            }
            check_jacobi(&a);
        }
    }

    #[test]
    fn jacobi_svd_converges_on_many_graded_and_repeated_matrices() {
        // With the tolerance at eps instead of rows * eps, about 1 in 20,000 of these cycled.
        let mut s = 12345u64;
        let mut u = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / (1u64 << 53) as f64 - 0.5
        };
        for t in 0..30_000 {
            let (rows, cols) = (2 + t % 11, 1 + (t / 7) % 12);
            let mut a: Vec<f64> = (0..rows * cols).map(|_| u()).collect();
            if t % 2 == 0 {
                for j in 0..cols {
                    for i in 0..rows {
                        a[j * rows + i] *= 10f64.powi(-((i % 5) as i32));
                    }
                }
            }
            if t % 3 == 0 && cols > 1 {
                let c0: Vec<f64> = a[..rows].to_vec();
                a[(cols - 1) * rows..].copy_from_slice(&c0);
            }
            let mut sv = vec![0.0; cols];
            assert!(jacobi_svd(&mut a, rows, cols, &mut [], &mut sv), "case {t}");
        }
    }

    #[test]
    fn jacobi_svd_of_known_matrices() {
        // diag(3, 1, 2) permuted; a rank-one matrix; zeros.
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 3.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 2.0]);
        let mut buf = a.as_slice().to_vec();
        let (mut v, mut s) = (vec![0.0; 9], vec![0.0; 3]);
        assert!(jacobi_svd(&mut buf, 3, 3, &mut v, &mut s));
        s.sort_by(f64::total_cmp);
        assert_eq!(s, [1.0, 2.0, 3.0]);
        check_jacobi(&DMatrix::from_fn(4, 3, |i, j| {
            (i + 1) as f64 * (j + 2) as f64
        }));
        check_jacobi(&DMatrix::zeros(3, 2));
        let mut nan = vec![f64::NAN, 1.0, 1.0, 1.0];
        assert!(!jacobi_svd(&mut nan, 2, 2, &mut [0.0; 4], &mut [0.0; 2]));
    }

    #[test]
    fn non_finite_input_fails_instead_of_looping() {
        let mut a = ZERO;
        a[0][0] = f64::NAN;
        a[1][1] = 1.0;
        a[0][1] = 1.0;
        a[1][0] = 1.0;
        assert_eq!(largest_eigenvalue(&mut a, 2), None);
        let mut c = ZERO;
        c[0][0] = f64::NAN;
        assert!(!cholesky_in_place(&mut c, 1));
    }
}
