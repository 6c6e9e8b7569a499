//! Fixed-size dense helpers for the filter: the quadratic terms and their derivatives,
//! Cholesky factorisations of at most 6 x 6 matrices, chi-square gates. No allocation.

#![allow(clippy::needless_range_loop)] // index loops mirror the textbook algorithms

use super::Real;
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};

use crate::math;

/// 6 x 3 matrix (Jacobians of the quadratic terms).
pub(crate) type Matrix6x3 = SMatrix<Real, 6, 3>;
/// 3 x 6 matrix.
pub(crate) type Matrix3x6 = SMatrix<Real, 3, 6>;

/// `q(w)`.
#[inline]
pub(crate) fn quad(w: &Vector3<Real>) -> Vector6<Real> {
    Vector6::new(
        w.y * w.z,
        w.x * w.z,
        w.x * w.y,
        w.x * w.x,
        w.y * w.y,
        w.z * w.z,
    )
}

/// `dq/dw` (6 x 3), [`crate::model::quadratic_jacobian`] in the filter's precision.
#[inline]
#[rustfmt::skip]
pub(crate) fn dquad(w: &Vector3<Real>) -> Matrix6x3 {
    let (x, y, z) = (w.x, w.y, w.z);
    Matrix6x3::new(
        0.0, z, y,         // wy wz
        z, 0.0, x,         // wx wz
        y, x, 0.0,         // wx wy
        2.0 * x, 0.0, 0.0, // wx^2
        0.0, 2.0 * y, 0.0, // wy^2
        0.0, 0.0, 2.0 * z, // wz^2
    )
}

/// `E[q(w)] - q(E[w])` for Gaussian `w` with covariance `p`: `[p_yz, p_xz, p_xy, p_xx, p_yy, p_zz]`.
#[inline]
pub(crate) fn quad_bias(p: &Matrix3<Real>) -> Vector6<Real> {
    Vector6::new(
        p[(1, 2)],
        p[(0, 2)],
        p[(0, 1)],
        p[(0, 0)],
        p[(1, 1)],
        p[(2, 2)],
    )
}

/// The symmetric 3 x 3 matrix `A` with `w^T A w = row . q(w)`.
#[inline]
pub(crate) fn quadratic_form(row: &[Real; 6]) -> Matrix3<Real> {
    let [a, b, c, d, e, f] = *row;
    Matrix3::new(
        d,
        0.5 * c,
        0.5 * b,
        0.5 * c,
        e,
        0.5 * a,
        0.5 * b,
        0.5 * a,
        f,
    )
}

/// Gershgorin bound on the spectral radius of a square matrix: the largest row sum of `|a|`.
pub(crate) fn gershgorin<const D: usize>(a: &SMatrix<Real, D, D>) -> Real {
    let mut best: Real = 0.0;
    for i in 0..D {
        let mut s = 0.0;
        for j in 0..D {
            s += a[(i, j)].abs();
        }
        best = best.max(s);
    }
    best
}

/// The symmetric 3 x 3 matrix with lower triangle `f(i, j)` (`i >= j`), each entry evaluated
/// once.
#[inline(always)]
pub(crate) fn sym3(f: impl Fn(usize, usize) -> Real) -> Matrix3<Real> {
    let (a00, a10, a20, a11, a21, a22) = (f(0, 0), f(1, 0), f(2, 0), f(1, 1), f(2, 1), f(2, 2));
    Matrix3::new(a00, a10, a20, a10, a11, a21, a20, a21, a22)
}

/// Symmetric part `(a + a^T) / 2`.
#[inline]
pub(crate) fn symmetric<const D: usize>(a: &SMatrix<Real, D, D>) -> SMatrix<Real, D, D> {
    (a + a.transpose()) * 0.5
}

/// A Cholesky factorisation `A = L L^T` with the reciprocals of the pivots kept, so that the
/// solves multiply instead of dividing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Cholesky<const D: usize> {
    pub(crate) l: SMatrix<Real, D, D>,
    inv: SVector<Real, D>,
}

/// Cholesky factorisation of the symmetric matrix `a` (lower triangle read). `None` unless
/// every pivot is at least `min_pivot`, positive and finite.
pub(crate) fn cholesky<const D: usize>(
    a: &SMatrix<Real, D, D>,
    min_pivot: Real,
) -> Option<Cholesky<D>> {
    let mut l = SMatrix::<Real, D, D>::zeros();
    let mut inv = SVector::<Real, D>::zeros();
    for j in 0..D {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if !(d >= min_pivot && d.is_finite() && d > 0.0) {
            return None;
        }
        let ljj = math::sqrt(d);
        l[(j, j)] = ljj;
        let r = 1.0 / ljj;
        inv[j] = r;
        for i in j + 1..D {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s * r;
        }
    }
    Some(Cholesky { l, inv })
}

impl<const D: usize> Cholesky<D> {
    /// Solve `L x = b` in place for each column of `b`.
    pub(crate) fn solve_lower<const C: usize>(&self, b: &mut SMatrix<Real, D, C>) {
        for c in 0..C {
            for i in 0..D {
                let mut s = b[(i, c)];
                for k in 0..i {
                    s -= self.l[(i, k)] * b[(k, c)];
                }
                b[(i, c)] = s * self.inv[i];
            }
        }
    }

    /// Solve `L^T x = b` in place for each column of `b`.
    pub(crate) fn solve_lower_transpose<const C: usize>(&self, b: &mut SMatrix<Real, D, C>) {
        for c in 0..C {
            for i in (0..D).rev() {
                let mut s = b[(i, c)];
                for k in i + 1..D {
                    s -= self.l[(k, i)] * b[(k, c)];
                }
                b[(i, c)] = s * self.inv[i];
            }
        }
    }

    /// Solve `A x = b` in place.
    pub(crate) fn solve<const C: usize>(&self, b: &mut SMatrix<Real, D, C>) {
        self.solve_lower(b);
        self.solve_lower_transpose(b);
    }

    /// `A^{-1} = L^{-T} L^{-1}`, from the triangular inverse (a third of the work of solving
    /// for the identity).
    pub(crate) fn inverse(&self) -> SMatrix<Real, D, D> {
        // M = L^{-1}, lower triangular, column by column.
        let mut m = SMatrix::<Real, D, D>::zeros();
        for j in 0..D {
            m[(j, j)] = self.inv[j];
            for i in j + 1..D {
                let mut s = 0.0;
                for k in j..i {
                    s -= self.l[(i, k)] * m[(k, j)];
                }
                m[(i, j)] = s * self.inv[i];
            }
        }
        // A^{-1} = M^T M (symmetric: the lower triangle, mirrored).
        let mut a = SMatrix::<Real, D, D>::zeros();
        for i in 0..D {
            for j in 0..=i {
                let mut s = 0.0;
                for k in i..D {
                    s += m[(k, i)] * m[(k, j)];
                }
                a[(i, j)] = s;
                a[(j, i)] = s;
            }
        }
        a
    }
}

/// The pivots of a symmetric 3 x 3 `a = T D T^T` (`T` unit lower triangular), a pivot that is
/// not positive and finite leaving its column of `T` zero: `d_j`, their reciprocals (0 where
/// not positive), `t_10, t_20, t_21`, and whether each pivot is positive. One division per
/// column and no square root, so the chain of dependent operations is two divisions long.
#[inline(always)]
fn pivots3(a: &Matrix3<Real>) -> ([Real; 3], [Real; 3], [Real; 3], [bool; 3]) {
    let pivot_ok = |d: Real| d > 0.0 && d.is_finite();
    let inverse = |ok: bool, d: Real| if ok { 1.0 / d } else { 0.0 };
    let d0 = a[(0, 0)];
    let ok0 = pivot_ok(d0);
    let r0 = inverse(ok0, d0);
    let (t10, t20) = (a[(1, 0)] * r0, a[(2, 0)] * r0);
    let d1 = a[(1, 1)] - a[(1, 0)] * t10;
    let ok1 = pivot_ok(d1);
    let r1 = inverse(ok1, d1);
    let c21 = a[(2, 1)] - a[(2, 0)] * t10;
    let t21 = c21 * r1;
    let d2 = a[(2, 2)] - a[(2, 0)] * t20 - c21 * t21;
    let ok2 = pivot_ok(d2);
    (
        [d0, d1, d2],
        [r0, r1, inverse(ok2, d2)],
        [t10, t20, t21],
        [ok0, ok1, ok2],
    )
}

/// `L = T sqrt(D)` from [`pivots3`], a pivot that is not positive giving a zero column; and
/// the diagonal of `L`.
#[inline(always)]
fn factor3(d: &[Real; 3], t: &[Real; 3], ok: &[bool; 3]) -> (Matrix3<Real>, [Real; 3]) {
    let root = |j: usize| if ok[j] { math::sqrt(d[j]) } else { 0.0 };
    let l = [root(0), root(1), root(2)];
    let factor = Matrix3::new(
        l[0],
        0.0,
        0.0,
        t[0] * l[0],
        l[1],
        0.0,
        t[1] * l[0],
        t[2] * l[1],
        l[2],
    );
    (factor, l)
}

/// [`cholesky`] of a 3 x 3 matrix with `min_pivot = 0`, written out through the pivots of
/// `A = T D T^T` ([`pivots3`]): the square roots `l_jj = sqrt(d_j)`, and `1 / l_jj = l_jj / d_j`
/// and `l_ij = t_ij l_jj`, are independent of one another. The same factor as the
/// column-by-column loop to rounding (and `a`'s conditioning), and the same refusals.
#[inline(always)]
pub(crate) fn cholesky3(a: &Matrix3<Real>) -> Option<Cholesky<3>> {
    let (d, r, t, ok) = pivots3(a);
    if !(ok[0] && ok[1] && ok[2]) {
        return None;
    }
    let (l, diag) = factor3(&d, &t, &ok);
    Some(Cholesky {
        l,
        inv: Vector3::new(diag[0] * r[0], diag[1] * r[1], diag[2] * r[2]),
    })
}

/// Lower-triangular `L` with `L L^T = p` for a symmetric positive semi-definite 3 x 3 `p`
/// (a pivot that is not positive gives a zero column: exact gyro axes have zero variance),
/// through the pivots of `p = T D T^T` ([`pivots3`]).
#[inline(always)]
pub(crate) fn psd_cholesky3(p: &Matrix3<Real>) -> Matrix3<Real> {
    let (d, _, t, ok) = pivots3(p);
    factor3(&d, &t, &ok).0
}

/// Rank-revealing factor of a symmetric positive semi-definite 6 x 6 matrix `m`:
/// returns `(r, p)` with `r^T r = m` (to rounding), the first `p` rows of `r` non-zero and
/// the rest zero. Diagonally pivoted Cholesky; pivots below `rel_tol * max(diag m)` end it.
pub(crate) fn psd_factor6(m: &Matrix6<Real>, rel_tol: Real) -> (Matrix6<Real>, usize) {
    let mut a = *m;
    let mut perm = [0usize, 1, 2, 3, 4, 5];
    let mut l = Matrix6::<Real>::zeros();
    let mut max_diag: Real = 0.0;
    for i in 0..6 {
        max_diag = max_diag.max(a[(i, i)]);
    }
    let mut r = Matrix6::<Real>::zeros();
    if !(max_diag > 0.0 && max_diag.is_finite()) {
        return (r, 0);
    }
    let tol = rel_tol * max_diag;
    let mut p = 0;
    for j in 0..6 {
        // Pivot: the largest remaining diagonal of the Schur complement.
        let mut best = j;
        for i in j + 1..6 {
            if a[(i, i)] > a[(best, best)] {
                best = i;
            }
        }
        if a[(best, best)].is_nan() || a[(best, best)] <= tol {
            break;
        }
        if best != j {
            a.swap_rows(j, best);
            a.swap_columns(j, best);
            l.swap_rows(j, best);
            perm.swap(j, best);
        }
        let ljj = math::sqrt(a[(j, j)]);
        l[(j, j)] = ljj;
        for i in j + 1..6 {
            l[(i, j)] = a[(i, j)] / ljj;
        }
        for i in j + 1..6 {
            for k in j + 1..=i {
                let v = a[(i, k)] - l[(i, j)] * l[(k, j)];
                a[(i, k)] = v;
                a[(k, i)] = v;
            }
        }
        p = j + 1;
    }
    // m[perm[a]][perm[b]] = sum_i l[a][i] l[b][i]  =>  r[i][perm[a]] = l[a][i].
    for a_ in 0..6 {
        for i in 0..p {
            r[(i, perm[a_])] = l[(a_, i)];
        }
    }
    (r, p)
}

/// Upper chi-square gate for `dof` degrees of freedom at `z` standard deviations
/// (Wilson-Hilferty: `dof (1 - 2/(9 dof) + z sqrt(2/(9 dof)))^3`).
pub(crate) fn chi2_gate(dof: usize, z: Real) -> Real {
    if dof == 0 {
        return 0.0;
    }
    let k = dof as Real;
    let c = 2.0 / (9.0 * k);
    let t = 1.0 - c + z * math::sqrt(c);
    k * t * t * t
}

/// `|x|^2` of the first `p` entries.
#[inline]
pub(crate) fn norm2_head<const D: usize>(x: &SVector<Real, D>, p: usize) -> Real {
    // A fixed trip count (unrolled, no branch); the entries past `p` add an exact zero.
    let mut s = 0.0;
    for i in 0..D {
        s += if i < p { x[i] * x[i] } else { 0.0 };
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    // The tolerances are those of double precision, and multiples of the unit roundoff where
    // these are larger (the copy of this module in single precision, `crate::ekf32`).
    use super::super::precision::rounding_tol;

    #[test]
    fn dquad_is_the_derivative_of_quad() {
        let w = Vector3::new(0.3, -1.2, 2.5);
        let j = dquad(&w);
        let h = rounding_tol(1e-6, 1e4);
        for c in 0..3 {
            let mut e = Vector3::zeros();
            e[c] = h;
            let num = (quad(&(w + e)) - quad(&(w - e))) / (2.0 * h);
            for r in 0..6 {
                assert!((num[r] - j[(r, c)]).abs() < rounding_tol(1e-8, 1e5));
            }
        }
    }

    #[test]
    fn quadratic_form_reproduces_the_row() {
        let row = [0.5, -1.0, 2.0, 3.0, -0.25, 1.5];
        let a = quadratic_form(&row);
        let w = Vector3::new(0.7, -0.4, 1.1);
        let want: Real = quad(&w).iter().zip(row).map(|(q, r)| q * r).sum();
        assert!(((w.transpose() * a * w)[0] - want).abs() < rounding_tol(1e-14, 16.0));
    }

    #[test]
    fn psd_factor_of_a_rank_three_matrix() {
        let b = SMatrix::<Real, 3, 6>::from_fn(|i, j| {
            ((i * 7 + j * 3) % 5) as Real - 2.0 + 0.1 * j as Real
        });
        let m = b.transpose() * b;
        let tol = rounding_tol(1e-12, 100.0);
        let (r, p) = psd_factor6(&m, tol);
        assert_eq!(p, 3);
        assert!((r.transpose() * r - m).amax() < tol * m.amax());
        for i in p..6 {
            assert!(r.row(i).amax() == 0.0);
        }
    }

    /// The written-out 3 x 3 factorisations against their definition and the loops' refusals,
    /// on random matrices from positive definite to singular and indefinite.
    #[test]
    fn the_written_out_3x3_factorisations_are_the_loops() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut uni = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            ((state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) as Real
        };
        for case in 0..2000usize {
            let b = Matrix3::from_fn(|_, _| uni());
            let mut a = b * b.transpose() * (10.0 as Real).powi((case % 13) as i32 - 6);
            match case % 4 {
                // An exact axis (zero row and column).
                1 => {
                    let k = case % 3;
                    for j in 0..3 {
                        a[(k, j)] = 0.0;
                        a[(j, k)] = 0.0;
                    }
                }
                // Indefinite.
                2 => a[(case % 3, case % 3)] = -a[(case % 3, case % 3)] - 1.0,
                _ => {}
            }
            let looped = cholesky(&a, 0.0);
            let written = cholesky3(&a);
            assert_eq!(written.is_some(), looped.is_some(), "{a}");
            if let (Some(c), Some(w)) = (looped, written) {
                let tol = rounding_tol(1e-13, 64.0);
                assert!((c.l * c.l.transpose() - a).amax() <= tol * a.amax());
                assert!((w.l * w.l.transpose() - a).amax() <= tol * a.amax());
                // The factor with a positive diagonal is unique: reconstructing `a` to rounding
                // is being it (to `a`'s conditioning).
                assert!(
                    (0..3).all(|j| w.l[(j, j)] > 0.0)
                        && w.l.upper_triangle() == Matrix3::from_diagonal(&w.l.diagonal())
                );
                for j in 0..3 {
                    assert!((w.inv[j] * w.l[(j, j)] - 1.0).abs() <= tol);
                }
            }
            let l = psd_cholesky3(&a);
            assert!(l[(0, 1)] == 0.0 && l[(0, 2)] == 0.0 && l[(1, 2)] == 0.0);
            if case % 4 != 2 {
                let tol = rounding_tol(1e-12, 256.0) * a.amax();
                assert!((l * l.transpose() - a).amax() <= tol, "{a} {l}");
            }
            if case % 4 == 1 {
                assert!(l.column(case % 3).amax() == 0.0);
            }
        }
    }

    #[test]
    fn cholesky_solves_and_refuses_indefinite() {
        let a = Matrix3::new(4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0);
        let c = cholesky(&a, 0.0).unwrap();
        assert!((c.l * c.l.transpose() - a).amax() < rounding_tol(1e-14, 32.0));
        let mut b = SMatrix::<Real, 3, 1>::new(1.0, -2.0, 0.5);
        let want = a.try_inverse().unwrap() * b;
        c.solve(&mut b);
        assert!((b - want).amax() < rounding_tol(1e-14, 32.0));
        assert!(
            cholesky(
                &Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0),
                0.0
            )
            .is_none()
        );
    }

    #[test]
    fn the_inverse_from_the_factor_is_the_inverse() {
        let b = SMatrix::<Real, 6, 6>::from_fn(|i, j| {
            ((i * 5 + j * 3) % 7) as Real - 3.0 + 0.2 * (i == j) as u8 as Real
        });
        let a = b * b.transpose() + SMatrix::<Real, 6, 6>::identity();
        let inv = cholesky(&a, 0.0).unwrap().inverse();
        assert!((inv * a - SMatrix::<Real, 6, 6>::identity()).amax() < rounding_tol(1e-12, 1000.0));
    }

    #[test]
    fn chi2_gate_is_close_to_the_quantile() {
        // chi2 quantiles at z = 3.0902 (p = 0.999): dof 1 -> 10.83, 3 -> 16.27, 6 -> 22.46.
        for (k, want) in [(3usize, 16.27), (6, 22.46), (20, 45.31)] {
            let g = chi2_gate(k, 3.0902);
            assert!((g - want).abs() / want < 0.02, "{k}: {g} vs {want}");
        }
    }
}
