//! Covariance of the board parameters from the Fisher information, under the gauge
//! conditions, and the parameters the data cannot determine.
//!
//! `S` is the Fisher information of the board parameters with the motion eliminated (the Schur
//! complement of the per-sample blocks of the Gauss-Newton matrix: the information left after
//! the motion is estimated too). The gauge freedoms are null directions of `S`. With `C` the
//! Jacobian of the gauge conditions and `U` an orthonormal basis of the null space of `C`, the
//! constrained Cramér-Rao bound is (Stoica & Ng, IEEE Trans. Signal Process. 46(7), 1998)
//!
//! ```text
//! Cov = U (U^T S U)^-1 U^T
//! ```
//!
//! Everything is computed in Jacobi-scaled coordinates (`S_ii = 1`), so the tolerances are
//! unit-free. Eigenvalues of `U^T S U` below [`NULL_TOL`] are directions the data do not
//! determine beyond the gauges; a parameter with more than [`PARTICIPATION_TOL`] of its
//! (scaled) weight in such directions, or with no information at all, is not identifiable and
//! gets no variance. The inverse is taken over the remaining eigen-directions.
//!
//! ```
//! use gfimu_core::calibration::fisher::constrained_covariance;
//! use nalgebra::DMatrix;
//! // Two parameters seen only through their sum, with a gauge fixing their difference.
//! let s = DMatrix::from_row_slice(2, 2, &[4.0, 4.0, 4.0, 4.0]);
//! let c = DMatrix::from_row_slice(1, 2, &[1.0, -1.0]);
//! let f = constrained_covariance(&s, &c);
//! assert!((f.covariance[(0, 0)] - 1.0 / 16.0).abs() < 1e-12);
//! assert!(f.identifiable.iter().all(|&x| x));
//! ```

use alloc::vec;
use alloc::vec::Vec;

use nalgebra::{DMatrix, DVector};

/// Eigenvalue (in Jacobi-scaled coordinates) below which a direction is not determined.
pub const NULL_TOL: f64 = 1e-9;

/// Share of a parameter's scaled weight in undetermined directions above which it is reported
/// as not identifiable.
pub const PARTICIPATION_TOL: f64 = 1e-2;

/// Jacobi scaling and a basis of the directions the gauge conditions allow.
#[derive(Debug, Clone)]
pub struct GaugedBasis {
    /// `D_i = 1 / sqrt(S_ii)` (1 where `S_ii = 0`).
    pub scale: DVector<f64>,
    /// Whether parameter i carries any information (`S_ii > 0`).
    pub informed: Vec<bool>,
    /// `C D` with normalised rows (the scaled constraints).
    pub constraints: DMatrix<f64>,
}

impl GaugedBasis {
    /// The scaling of `s` and its scaled constraints `c`.
    pub fn new(s: &DMatrix<f64>, c: &DMatrix<f64>) -> Self {
        let p = s.nrows();
        let mut scale = DVector::from_element(p, 1.0);
        let mut informed = vec![false; p];
        let max_diag = (0..p).map(|i| s[(i, i)]).fold(0.0, f64::max);
        for i in 0..p {
            let d = s[(i, i)];
            if d > 1e-300 && d > max_diag * 1e-30 {
                scale[i] = 1.0 / d.sqrt();
                informed[i] = true;
            }
        }
        let mut cs = c.clone();
        for r in 0..cs.nrows() {
            for j in 0..p {
                cs[(r, j)] *= scale[j];
            }
            let n = cs.row(r).norm();
            if n > 0.0 {
                cs.row_mut(r).scale_mut(1.0 / n);
            }
        }
        GaugedBasis {
            scale,
            informed,
            constraints: cs,
        }
    }

    /// The damped, gauge-constrained Gauss-Newton step: minimises
    /// `d^T S d / 2 - g^T d + lambda |D^-1 d|^2 / 2` subject to `C d = 0` (the Levenberg-
    /// Marquardt step in scaled coordinates), by the bordered (KKT) system. `None` when that
    /// system is singular.
    pub fn step(&self, s: &DMatrix<f64>, g: &DVector<f64>, lambda: f64) -> Option<DVector<f64>> {
        let p = s.nrows();
        let c = self.constraints.nrows();
        let mut k = DMatrix::zeros(p + c, p + c);
        let mut rhs = DVector::zeros(p + c);
        for i in 0..p {
            for j in 0..p {
                k[(i, j)] = self.scale[i] * s[(i, j)] * self.scale[j];
            }
            k[(i, i)] += if self.informed[i] { lambda } else { 1.0 };
            rhs[i] = self.scale[i] * g[i];
        }
        for r in 0..c {
            for j in 0..p {
                k[(p + r, j)] = self.constraints[(r, j)];
                k[(j, p + r)] = self.constraints[(r, j)];
            }
        }
        let sol = k.lu().solve(&rhs)?;
        if !sol.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(DVector::from_iterator(
            p,
            (0..p).map(|i| {
                if self.informed[i] {
                    self.scale[i] * sol[i]
                } else {
                    0.0
                }
            }),
        ))
    }
}

/// The covariance and identifiability of [`constrained_covariance`].
#[derive(Debug, Clone)]
pub struct Fisher {
    /// Covariance of the parameters (rows and columns of non-identifiable ones are NaN).
    pub covariance: DMatrix<f64>,
    /// Whether each parameter is identifiable.
    pub identifiable: Vec<bool>,
    /// Number of undetermined directions beyond the gauges.
    pub null_directions: usize,
    /// Smallest eigenvalue of the scaled, gauge-reduced information kept in the inverse.
    pub smallest_eigenvalue: f64,
}

/// The constrained covariance `U (U^T S U)^-1 U^T` of information `s` under gauge constraints
/// `c` (rows `C`, `C delta = 0`), with the identifiability analysis described in the module.
pub fn constrained_covariance(s: &DMatrix<f64>, c: &DMatrix<f64>) -> Fisher {
    let p = s.nrows();
    let basis = GaugedBasis::new(s, c);
    let d = &basis.scale;
    let mut ss = DMatrix::zeros(p, p);
    for i in 0..p {
        for j in 0..p {
            ss[(i, j)] = d[i] * s[(i, j)] * d[j];
        }
    }
    // Orthonormal basis U of null(C): the left null space of C^T, from the crate's SVD
    // (crate::svd; not nalgebra's). Non-finite constraints leave nothing identifiable.
    let cs = &basis.constraints;
    let u = if cs.nrows() == 0 {
        DMatrix::identity(p, p)
    } else {
        crate::svd::svd(&cs.transpose())
            .map_or_else(|_| DMatrix::zeros(p, 0), |f| f.left_null_basis().clone())
    };
    let reduced = u.transpose() * &ss * &u;
    let eig = reduced.symmetric_eigen();
    let q = u.ncols();
    let mut weight_null = vec![0.0; p];
    let mut cov = DMatrix::zeros(p, p);
    let mut nulls = 0;
    let mut smallest = f64::INFINITY;
    for k in 0..q {
        let z = &u * eig.eigenvectors.column(k);
        let lam = eig.eigenvalues[k];
        if lam < NULL_TOL {
            nulls += 1;
            for i in 0..p {
                weight_null[i] += z[i] * z[i];
            }
        } else {
            smallest = smallest.min(lam);
            cov += &z * z.transpose() / lam;
        }
    }
    let identifiable: Vec<bool> = (0..p)
        .map(|i| basis.informed[i] && weight_null[i] < PARTICIPATION_TOL)
        .collect();
    for i in 0..p {
        for j in 0..p {
            cov[(i, j)] = if identifiable[i] && identifiable[j] {
                d[i] * cov[(i, j)] * d[j]
            } else {
                f64::NAN
            };
        }
    }
    Fisher {
        covariance: cov,
        identifiable,
        null_directions: nulls,
        smallest_eigenvalue: smallest,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_inverse_without_gauges() {
        let s = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0]);
        let f = constrained_covariance(&s, &DMatrix::zeros(0, 3));
        let inv = s.clone().try_inverse().unwrap();
        assert!((f.covariance - inv).abs().max() < 1e-12);
        assert_eq!(f.null_directions, 0);
    }

    #[test]
    fn gauge_constrained_matches_elimination() {
        // x0, x1, x2 with S blind to a common shift (1,1,1); gauge x0 + x1 + x2 = 0.
        // Direct: parametrise by y (2 dims) x = U y with U orthonormal in the constraint's
        // null space, invert U^T S U.
        let a = DMatrix::from_row_slice(2, 3, &[1.0, -1.0, 0.0, 0.0, 2.0, -2.0]);
        let s = a.transpose() * DMatrix::from_diagonal(&DVector::from_vec(vec![2.0, 5.0])) * &a;
        let c = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]);
        let f = constrained_covariance(&s, &c);
        let u = DMatrix::from_row_slice(
            3,
            2,
            &[
                1.0 / 2f64.sqrt(),
                1.0 / 6f64.sqrt(),
                -1.0 / 2f64.sqrt(),
                1.0 / 6f64.sqrt(),
                0.0,
                -2.0 / 6f64.sqrt(),
            ],
        );
        let direct = &u * (u.transpose() * &s * &u).try_inverse().unwrap() * u.transpose();
        assert!((f.covariance - direct).abs().max() < 1e-10);
        assert!(f.identifiable.iter().all(|&x| x));
    }

    #[test]
    fn a_parameter_without_information_is_not_identifiable() {
        let s = DMatrix::from_row_slice(3, 3, &[2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3.0]);
        let f = constrained_covariance(&s, &DMatrix::zeros(0, 3));
        assert_eq!(f.identifiable, vec![true, false, true]);
        assert!((f.covariance[(0, 0)] - 0.5).abs() < 1e-14);
        assert!(f.covariance[(1, 1)].is_nan());
        // Two parameters seen only through their sum, no gauge: neither is identifiable.
        let s = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
        let f = constrained_covariance(&s, &DMatrix::zeros(0, 2));
        assert_eq!(f.identifiable, vec![false, false]);
        assert_eq!(f.null_directions, 1);
    }

    #[test]
    fn the_step_keeps_the_constraints() {
        let a = DMatrix::from_row_slice(2, 3, &[1.0, -1.0, 0.0, 0.0, 2.0, -2.0]);
        let s = a.transpose() * &a;
        let c = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]);
        let g = DVector::from_vec(vec![1.0, 0.5, -1.5]);
        let b = GaugedBasis::new(&s, &c);
        let d = b.step(&s, &g, 1e-12).unwrap();
        assert!((d.sum()).abs() < 1e-9);
        // Undamped, the step solves S d = g on the constraint's null space.
        let r = &s * &d - &g;
        assert!(r.norm() < 1e-6 * g.norm(), "{r}");
    }
}
