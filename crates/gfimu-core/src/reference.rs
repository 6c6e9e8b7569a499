//! Test-only reference decompositions, independent of this crate's own kernels.
//!
//! nalgebra's `svd(true, true)` sometimes returns wrong singular values with orthonormal
//! vectors (dimforge/nalgebra#1172, open against 0.35: `U S V^T` is then far from the input),
//! so a reference built on it is checked before it is trusted: it must reconstruct the matrix
//! to rounding. When it does not, the SVD of the transpose (a different sequence of rotations)
//! is tried, then the same on the triangular factor of a Householder QR (`A = Q R` has the
//! singular values and right vectors of `R`).

use nalgebra::DMatrix;

/// A verified thin SVD `a = u diag(s) v^T`, singular values in decreasing order.
pub struct Svd {
    pub u: DMatrix<f64>,
    pub s: Vec<f64>,
    pub v: DMatrix<f64>,
}

impl Svd {
    /// The SVD of `a`; panics if no route gives a decomposition that reconstructs `a`.
    pub fn of(a: &DMatrix<f64>) -> Svd {
        nalgebra_svd(a)
            .or_else(|| {
                // Tall by transposing if needed: a^T = Q R  =>  a = R^T Q^T.
                let wide = a.nrows() < a.ncols();
                let tall = if wide { a.transpose() } else { a.clone() };
                let qr = tall.qr();
                let r = nalgebra_svd(&qr.r())?;
                let (u, v) = (qr.q() * r.u, r.v);
                let (u, v) = if wide { (v, u) } else { (u, v) };
                verified(a, u, r.s, v)
            })
            .unwrap_or_else(|| panic!("no reference SVD of the {}x{} matrix", a.nrows(), a.ncols()))
    }

    /// Numerical-rank threshold `max(rows, cols) eps s_max`.
    pub fn tolerance(&self) -> f64 {
        let n = self.u.nrows().max(self.v.nrows()) as f64;
        n * f64::EPSILON * self.s.first().copied().unwrap_or(0.0)
    }

    /// Moore-Penrose pseudo-inverse, singular values at or below `tol` dropped.
    pub fn pinv(&self, tol: f64) -> DMatrix<f64> {
        let mut out = DMatrix::zeros(self.v.nrows(), self.u.nrows());
        for (k, &s) in self.s.iter().enumerate() {
            if s > tol {
                out += self.v.column(k) * self.u.column(k).transpose() / s;
            }
        }
        out
    }
}

/// nalgebra's SVD of `a`, or of `a^T`, whichever reconstructs `a`.
fn nalgebra_svd(a: &DMatrix<f64>) -> Option<Svd> {
    let d = a.clone().svd(true, true);
    verified(
        a,
        d.u?,
        d.singular_values.as_slice().to_vec(),
        d.v_t?.transpose(),
    )
    .or_else(|| {
        let t = a.transpose().svd(true, true);
        // a^T = U S V^T  =>  a = V S U^T.
        verified(
            a,
            t.v_t?.transpose(),
            t.singular_values.as_slice().to_vec(),
            t.u?,
        )
    })
}

/// Sorts the factors by decreasing singular value and accepts them if `u diag(s) v^T`
/// reconstructs `a` and `u`, `v` are orthonormal, to 1e-10 (nalgebra stops its iteration at
/// residuals of about 1e-12 relative; the bug it guards against is wrong in the first digits).
fn verified(a: &DMatrix<f64>, u: DMatrix<f64>, s: Vec<f64>, v: DMatrix<f64>) -> Option<Svd> {
    let mut order: Vec<usize> = (0..s.len()).collect();
    order.sort_by(|&i, &j| s[j].total_cmp(&s[i]));
    let u = u.select_columns(&order);
    let v = v.select_columns(&order);
    let s: Vec<f64> = order.iter().map(|&i| s[i]).collect();
    let k = s.len();
    let tol = 1e-10;
    let sigma = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&s));
    let ok = (&u * sigma * v.transpose() - a).norm() <= tol * a.norm()
        && (u.transpose() * &u - DMatrix::identity(k, k)).norm() <= tol
        && (v.transpose() * &v - DMatrix::identity(k, k)).norm() <= tol
        && s.iter().all(|&x| x >= 0.0);
    ok.then_some(Svd { u, s, v })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_the_all_ones_matrices_nalgebra_gets_wrong() {
        // dimforge/nalgebra#1172: the all-ones L x K matrix has the single singular value
        // sqrt(L K); nalgebra's svd(true, true) is wrong for 231 of the 841 shapes 2..=30.
        for (l, k) in [(3, 5), (6, 21), (5, 3), (12, 9), (30, 30)] {
            let a = DMatrix::from_element(l, k, 1.0);
            let d = Svd::of(&a);
            let exact = ((l * k) as f64).sqrt();
            assert!(
                (d.s[0] - exact).abs() < 1e-12 * exact,
                "{l}x{k}: {}",
                d.s[0]
            );
            assert!(d.s[1..].iter().all(|&s| s < 1e-12 * exact));
        }
    }

    #[test]
    fn pinv_of_a_known_matrix() {
        // diag(2, 4) padded with a zero row: pinv = [[1/2, 0, 0], [0, 1/4, 0]].
        let a = DMatrix::from_row_slice(3, 2, &[2.0, 0.0, 0.0, 4.0, 0.0, 0.0]);
        let d = Svd::of(&a);
        let want = DMatrix::from_row_slice(2, 3, &[0.5, 0.0, 0.0, 0.0, 0.25, 0.0]);
        assert!((d.pinv(d.tolerance()) - want).norm() < 1e-15);
    }
}
