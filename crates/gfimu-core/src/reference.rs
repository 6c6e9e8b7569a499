//! Test-only reference SVD, independent of this crate's own kernels: faer's (a dev-dependency).
//!
//! Not nalgebra's SVD (see [`crate::svd`] for why). faer's is checked here too before a test
//! trusts it: the factors must reconstruct the matrix and be orthonormal to a few hundred ulps.

use nalgebra::DMatrix;

/// A verified thin SVD `a = u diag(s) v^T`, singular values in decreasing order.
pub struct Svd {
    pub u: DMatrix<f64>,
    pub s: Vec<f64>,
    pub v: DMatrix<f64>,
}

impl Svd {
    /// The SVD of `a`; panics if the reference itself is not accurate.
    pub fn of(a: &DMatrix<f64>) -> Svd {
        let (rows, cols) = a.shape();
        let f = faer::Mat::<f64>::from_fn(rows, cols, |i, j| a[(i, j)]);
        let d = f.thin_svd().expect("faer's SVD converges");
        let to_nalgebra =
            |m: faer::MatRef<'_, f64>| DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)]);
        let (u, v) = (to_nalgebra(d.U()), to_nalgebra(d.V()));
        let s: Vec<f64> = (0..u.ncols()).map(|k| d.S()[k]).collect();

        let k = s.len();
        let tol = 256.0 * f64::EPSILON * rows.max(cols) as f64;
        let sigma = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&s));
        let residual = (&u * sigma * v.transpose() - a).norm();
        assert!(
            residual <= tol * a.norm()
                && (u.transpose() * &u - DMatrix::identity(k, k)).norm() <= tol
                && (v.transpose() * &v - DMatrix::identity(k, k)).norm() <= tol
                && s.windows(2).all(|w| w[0] >= w[1])
                && s.iter().all(|&x| x >= 0.0),
            "the reference SVD of a {rows}x{cols} matrix is inaccurate (residual {residual:e})"
        );
        Svd { u, s, v }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_ones_matrices_nalgebra_gets_wrong() {
        // The all-ones L x K matrix has the single singular value sqrt(L K) (crate::svd: where
        // nalgebra's is wrong).
        for (l, k) in [(3, 5), (6, 21), (5, 3), (12, 9), (30, 30)] {
            let d = Svd::of(&DMatrix::from_element(l, k, 1.0));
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
        // diag(2, 4) over a zero row: pinv = [[1/2, 0, 0], [0, 1/4, 0]].
        let a = DMatrix::from_row_slice(3, 2, &[2.0, 0.0, 0.0, 4.0, 0.0, 0.0]);
        let d = Svd::of(&a);
        let want = DMatrix::from_row_slice(2, 3, &[0.5, 0.0, 0.0, 0.0, 0.25, 0.0]);
        assert!((d.pinv(d.tolerance()) - want).norm() < 1e-15);
    }
}
