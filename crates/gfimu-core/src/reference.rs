//! Test-only reference singular values and pseudo-inverse, independent of this crate's own
//! kernels (one-sided Jacobi, [`crate::linalg::jacobi_svd`]) and of nalgebra's SVD (see
//! [`crate::svd`] for why not that): from nalgebra's symmetric eigen-decomposition
//! (Householder tridiagonalisation and implicit QR) of the Jordan-Wielandt matrix
//!
//! ```text
//! B = [0, A; A^T, 0],   eigenvalues +-s_i and |rows - cols| zeros,
//! pinv(B) = [0, pinv(A)^T; pinv(A), 0] = sum over |lambda| > tol of x x^T / lambda,
//! ```
//!
//! so the singular values come out to about `eps |A|`, as from a backward-stable SVD (no
//! squared condition number, as from `A^T A`), and `pinv(A)` is a block of `B`'s. The matrix is
//! first scaled by a power of two (exactly), so that tiny or huge entries neither underflow nor
//! overflow in the Householder norms. The decomposition is checked here before a test trusts
//! it: `B X = X Lambda` and `X^T X = I` to a few hundred ulps.

use nalgebra::DMatrix;

/// A verified reference: singular values in decreasing order and the pseudo-inverse.
pub struct Svd {
    /// The `min(rows, cols)` singular values, decreasing.
    pub s: Vec<f64>,
    rows: usize,
    /// The power of two `a` was scaled by.
    scale: f64,
    /// Eigenvalues and orthonormal eigenvectors of `B` built from the scaled `a`.
    eigenvalues: Vec<f64>,
    eigenvectors: DMatrix<f64>,
}

impl Svd {
    /// The reference of `a`; panics if the decomposition itself is not accurate.
    pub fn of(a: &DMatrix<f64>) -> Svd {
        let (rows, cols) = a.shape();
        let amax = a.amax();
        // A power of two near 1 / max |a_ij|: scaling by it is exact.
        let scale = if amax > 0.0 && amax.is_finite() {
            2f64.powi(-amax.log2().round() as i32)
        } else {
            1.0
        };
        let n = rows + cols;
        let mut b = DMatrix::zeros(n, n);
        for i in 0..rows {
            for j in 0..cols {
                let x = a[(i, j)] * scale;
                b[(i, rows + j)] = x;
                b[(rows + j, i)] = x;
            }
        }
        let eig = b.clone().symmetric_eigen();
        let (x, lambda) = (eig.eigenvectors, eig.eigenvalues);

        let tol = 256.0 * f64::EPSILON * n as f64;
        let residual = (&b * &x - &x * DMatrix::from_diagonal(&lambda)).norm();
        let orthonormality = (x.transpose() * &x - DMatrix::identity(n, n)).norm();
        assert!(
            residual <= tol * b.norm().max(f64::MIN_POSITIVE) && orthonormality <= tol,
            "the reference decomposition of a {rows}x{cols} matrix is inaccurate (residual \
             {residual:e}, orthonormality {orthonormality:e})"
        );
        let mut sorted: Vec<f64> = lambda.iter().copied().collect();
        sorted.sort_by(|p, q| q.total_cmp(p));
        let s = sorted[..rows.min(cols)]
            .iter()
            .map(|&l| l.max(0.0) / scale)
            .collect();
        Svd {
            s,
            rows,
            scale,
            eigenvalues: lambda.iter().copied().collect(),
            eigenvectors: x,
        }
    }

    /// Numerical-rank threshold `max(rows, cols) eps s_max`.
    pub fn tolerance(&self) -> f64 {
        let cols = self.eigenvectors.nrows() - self.rows;
        self.rows.max(cols) as f64 * f64::EPSILON * self.s.first().copied().unwrap_or(0.0)
    }

    /// Moore-Penrose pseudo-inverse, singular values at or below `tol` dropped: the lower-left
    /// block of `pinv(B)`.
    pub fn pinv(&self, tol: f64) -> DMatrix<f64> {
        let (n, rows) = (self.eigenvectors.nrows(), self.rows);
        let mut out = DMatrix::zeros(n - rows, rows);
        for (k, &l) in self.eigenvalues.iter().enumerate() {
            if l.abs() > tol * self.scale {
                let x = self.eigenvectors.column(k);
                out += x.rows(rows, n - rows) * x.rows(0, rows).transpose() * (self.scale / l);
            }
        }
        out
    }
}

/// The residual projector of a layout's outputs with the rate known, `P = I - A (A^T A)^-1 A^T`,
/// `A = [r x d, d]` (one row per sensor, equal noise), computed directly for full column rank:
/// a bias `b` of the outputs leaves the residual `P b`.
pub fn residual_projector(sensors: &[crate::layout::Sensor]) -> DMatrix<f64> {
    let n = sensors.len();
    let a = DMatrix::from_fn(n, 6, |j, c| {
        let (r, d) = (sensors[j].position(), sensors[j].direction());
        if c < 3 { r.cross(d)[c] } else { d[c - 3] }
    });
    let ata = (a.transpose() * &a)
        .try_inverse()
        .expect("A = [r x d, d] of full column rank");
    DMatrix::identity(n, n) - &a * ata * a.transpose()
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
