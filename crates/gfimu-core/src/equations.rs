//! Differential and algebraic equations of a layout (the paper's Section 2).
//!
//! Split the columns of H into the linear unknowns `A` (angular accelerations and specific
//! force), the quadratic terms `C` (columns of `q(w) = [wy wz, wx wz, wx wy, wx^2, wy^2, wz^2]`)
//! and known inputs `K` (angular accelerations measured by gyros, when the caller supplies them):
//!
//! ```text
//! y = A [wdot; f] + C q(w) + K wdot_known + v
//! ```
//!
//! With the quadratic terms treated as known functions of `w`, least squares on `A` gives the
//! **differential equations** `wdot = S (y - C q(w) - K wdot_known)`, `S` the `wdot` rows of
//! `pinv(A)` (Eqs. 25, 34-36, 55-57). The left null space `N` of `A` (`N^T A = 0`) removes the
//! linear unknowns: `N^T y = N^T C q(w) + N^T K wdot_known` are the **algebraic equations**
//! (Eqs. 27, 37-39, 58-63). Rows are whitened by per-sensor noise sigmas when given, so that
//! `v` has unit covariance and `N^T v` stays white.

use alloc::vec::Vec;

use nalgebra::{DMatrix, DVector};

use crate::detail;
use crate::error::{Error, Result};
use crate::layout::Sensor;
use crate::model::{N_VARIABLES, VariableSet, h_row};

/// Relative tolerance (times `max(rows, cols) * eps`) for the ranks in this module.
fn rank_tol(rows: usize, cols: usize, s_max: f64) -> f64 {
    rows.max(cols) as f64 * f64::EPSILON * s_max
}

/// A layout's equations for a given set of linear unknowns.
#[derive(Debug, Clone)]
pub struct Equations {
    /// Columns of H that form `A`, in variable order (a subset of `wdot` and `f`).
    pub linear: VariableSet,
    /// Columns of `K`: the `wdot` columns not in `linear` (known from gyros).
    pub known: VariableSet,
    /// `A`, N x |linear|, rows whitened.
    pub a: DMatrix<f64>,
    /// `C`, N x 6 (all six quadratic columns), rows whitened.
    pub c: DMatrix<f64>,
    /// `K`, N x |known|, rows whitened.
    pub k: DMatrix<f64>,
    /// Per-sensor whitening factors `1 / sigma_k` (all 1 without sigmas).
    pub whitening: Vec<f64>,
    /// Numerical rank of `A`.
    pub a_rank: usize,
    /// `pinv(A)`, |linear| x N (applies to whitened outputs).
    pub a_pinv: DMatrix<f64>,
    /// The linear unknowns that `A` determines (row space of `A`).
    pub a_identifiable: VariableSet,
    /// Orthonormal basis of the left null space of `A`, N x (N - rank A).
    pub null_basis: DMatrix<f64>,
    /// `N^T C`, (N - rank A) x 6: the algebraic equations in the quadratic terms.
    pub algebraic: DMatrix<f64>,
    /// Number of independent algebraic equations, `rank(N^T C)`.
    pub algebraic_rank: usize,
}

impl Equations {
    /// The equations of `sensors` with linear unknowns `linear` (a subset of
    /// [`VariableSet::LINEAR`]) and optional per-sensor noise `sigmas` (m/s^2, one per sensor).
    ///
    /// # Errors
    /// [`Error::InvalidGeometry`] for an empty layout or `linear` outside the linear variables,
    /// [`Error::ShapeMismatch`] / [`Error::OutOfRange`] for bad `sigmas`,
    /// [`Error::NoConvergence`] for a pathological SVD.
    pub fn new(sensors: &[Sensor], linear: VariableSet, sigmas: Option<&[f64]>) -> Result<Self> {
        let n = sensors.len();
        if n == 0 {
            return Err(Error::InvalidGeometry {
                argument: "positions",
                reason: "a layout needs at least one sensor".into(),
            });
        }
        if linear.0 & !VariableSet::LINEAR.0 != 0 {
            return Err(Error::InvalidGeometry {
                argument: "linear",
                reason: "only wdot and f columns can be linear unknowns".into(),
            });
        }
        let whitening: Vec<f64> = match sigmas {
            None => alloc::vec![1.0; n],
            Some(s) => {
                if s.len() != n {
                    return Err(Error::ShapeMismatch {
                        argument: "accel_sigma (one per sensor)",
                        expected: n,
                        got: s.len(),
                    });
                }
                s.iter()
                    .map(|&v| {
                        if v.is_finite() && v > 0.0 {
                            Ok(1.0 / v)
                        } else {
                            Err(Error::OutOfRange {
                                argument: "accel_sigma",
                                requirement: "positive and finite",
                                value: v,
                            })
                        }
                    })
                    .collect::<Result<_>>()?
            }
        };
        let known = VariableSet(VariableSet::LINEAR.0 & !linear.0 & 0b111);
        let cols = |set: VariableSet| set.iter().collect::<Vec<_>>();
        let (lin, quad, kn) = (cols(linear), cols(VariableSet::QUADRATIC), cols(known));
        let rows: Vec<[f64; N_VARIABLES]> = sensors.iter().map(h_row).collect();
        let take = |c: &[usize]| DMatrix::from_fn(n, c.len(), |k, j| rows[k][c[j]] * whitening[k]);
        let (a, c, k) = (take(&lin), take(&quad), take(&kn));

        // Rank, pseudo-inverse and left null space of A from the symmetric eigen-decomposition
        // of its column-scaled Gram matrix. (nalgebra's SVD of A, padded to N columns, lost up to
        // 10% accuracy on the repeated singular values of symmetric layouts such as Vaknin's or
        // Tan's; the symmetric eigen-solver is reliable.) Scaling the columns to unit norm
        // removes the different sizes of the wdot (~l) and f (~1) columns; zero columns are left
        // out (not identifiable, zero rows of the pseudo-inverse).
        let m = lin.len();
        let norms: Vec<f64> = (0..m).map(|j| a.column(j).norm()).collect();
        let nmax = norms.iter().copied().fold(0.0, f64::max);
        let nz: Vec<usize> = (0..m)
            .filter(|&j| nmax > 0.0 && norms[j] > rank_tol(n, m, nmax))
            .collect();
        let a_s = DMatrix::from_fn(n, nz.len(), |r, j| a[(r, nz[j])] / norms[nz[j]]);
        let gram = a_s.transpose() * &a_s;
        let eig = nalgebra::linalg::SymmetricEigen::new(gram);
        let lmax = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
        let gram_tol = 64.0 * n.max(m) as f64 * f64::EPSILON * lmax;
        let in_range: Vec<usize> = (0..nz.len())
            .filter(|&j| lmax > 0.0 && eig.eigenvalues[j] > gram_tol)
            .collect();
        let a_rank = in_range.len();
        let v_r = DMatrix::from_fn(nz.len(), a_rank, |r, j| eig.eigenvectors[(r, in_range[j])]);
        let inv_l = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            a_rank,
            in_range.iter().map(|&j| 1.0 / eig.eigenvalues[j]),
        ));
        // pinv(A_s) = V_r L^-1 V_r^T A_s^T; pinv(A) = D^-1 pinv(A_s) on the non-zero columns (a
        // least-squares inverse: A pinv(A) is the orthogonal projector onto the range of A).
        let pinv_s = &v_r * &inv_l * v_r.transpose() * a_s.transpose();
        let mut a_pinv = DMatrix::zeros(m, n);
        for (i, &j) in nz.iter().enumerate() {
            for col in 0..n {
                a_pinv[(j, col)] = pinv_s[(i, col)] / norms[j];
            }
        }
        let mut a_identifiable = VariableSet(0);
        for (i, &j) in nz.iter().enumerate() {
            let w: f64 = (0..a_rank).map(|r| v_r[(i, r)] * v_r[(i, r)]).sum();
            if w >= 1.0 - crate::indices::IDENTIFIABLE_TOL {
                a_identifiable.0 |= 1 << lin[j];
            }
        }
        // Left null space: eigenvectors of the projector I - Q Q^T with eigenvalue 1, Q an
        // orthonormal basis of the range of A.
        let range = &a_s * &v_r;
        let q = if a_rank > 0 {
            range.qr().q()
        } else {
            DMatrix::zeros(n, 0)
        };
        let proj = DMatrix::<f64>::identity(n, n) - &q * q.transpose();
        let peig = nalgebra::linalg::SymmetricEigen::new(proj);
        let null: Vec<usize> = (0..n).filter(|&j| peig.eigenvalues[j] > 0.5).collect();
        let null_basis = DMatrix::from_fn(n, null.len(), |r, j| peig.eigenvectors[(r, null[j])]);
        let algebraic = null_basis.transpose() * &c;
        // Rank of N^T C relative to the size of C itself: where the quadratic columns lie in the
        // range of A (e.g. Vaknin's layout) N^T C holds only round-off, which must count as 0.
        let algebraic_rank = if algebraic.nrows() == 0 {
            0
        } else {
            let g = algebraic.transpose() * &algebraic;
            let ev = nalgebra::linalg::SymmetricEigen::new(g).eigenvalues;
            let lmax = ev.iter().copied().fold(0.0, f64::max);
            let c_floor = 1e-10 * c.norm();
            let floor = (c_floor * c_floor).max(64.0 * 6.0 * f64::EPSILON * lmax);
            ev.iter().filter(|&&x| x > floor).count()
        };
        Ok(Equations {
            linear,
            known,
            a,
            c,
            k,
            whitening,
            a_rank,
            a_pinv,
            a_identifiable,
            null_basis,
            algebraic,
            algebraic_rank,
        })
    }

    /// Number of sensors N.
    pub fn n_sensors(&self) -> usize {
        self.whitening.len()
    }

    /// Whitened outputs `y_k / sigma_k`.
    pub fn whiten(&self, y: &[f64]) -> Result<DVector<f64>> {
        if y.len() != self.n_sensors() {
            return Err(Error::ShapeMismatch {
                argument: "y (one value per sensor)",
                expected: self.n_sensors(),
                got: y.len(),
            });
        }
        Ok(DVector::from_iterator(
            y.len(),
            y.iter().zip(&self.whitening).map(|(v, w)| v * w),
        ))
    }

    /// Rows of `pinv(A)` that give the angular accelerations in `linear` (the matrix `S` of the
    /// differential equations), with the variable index of each row.
    pub fn differential_rows(&self) -> (Vec<usize>, DMatrix<f64>) {
        let lin: Vec<usize> = self.linear.iter().collect();
        let picks: Vec<usize> = (0..lin.len()).filter(|&r| lin[r] < 3).collect();
        let s = DMatrix::from_fn(picks.len(), self.n_sensors(), |r, col| {
            self.a_pinv[(picks[r], col)]
        });
        (picks.iter().map(|&r| lin[r]).collect(), s)
    }

    /// A layout description for error messages: "N sensors, rank A = r, m algebraic equations".
    pub fn summary(&self) -> crate::error::Detail {
        detail!(
            "{} sensors, rank A = {}, {} algebraic equations",
            self.n_sensors(),
            self.a_rank,
            self.algebraic_rank
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(spec: &[([f64; 3], [f64; 3])]) -> Vec<Sensor> {
        spec.iter()
            .map(|(p, d)| Sensor::new(*p, *d).unwrap())
            .collect()
    }

    fn fig6(l: f64) -> Vec<Sensor> {
        let (x, y, z) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
        let (lx, ly, lz) = ([l, 0.0, 0.0], [0.0, l, 0.0], [0.0, 0.0, l]);
        layout(&[
            ([0.0; 3], x),
            ([0.0; 3], y),
            ([0.0; 3], z),
            (lx, [-1.0, 0.0, 0.0]),
            (lx, y),
            (ly, [0.0, -1.0, 0.0]),
            (ly, z),
            (lz, x),
            (lz, [0.0, 0.0, -1.0]),
        ])
    }

    #[test]
    fn fig6_has_three_differential_and_three_algebraic_equations() {
        let eq = Equations::new(&fig6(0.5), VariableSet::LINEAR, None).unwrap();
        assert_eq!(eq.a_rank, 6);
        assert_eq!(eq.a_identifiable, VariableSet::LINEAR);
        assert_eq!(eq.null_basis.ncols(), 3);
        assert_eq!(eq.algebraic_rank, 3);
        // N^T A = 0 and N^T N = I.
        assert!((eq.null_basis.transpose() * &eq.a).amax() < 1e-12);
        assert!(
            (eq.null_basis.transpose() * &eq.null_basis - DMatrix::<f64>::identity(3, 3)).amax()
                < 1e-12
        );
        // The algebraic equations involve only the squares (Eqs. 37-39): zero cross-product columns.
        assert!(eq.algebraic.columns(0, 3).amax() < 1e-12);
    }

    #[test]
    fn differential_rows_reproduce_eq_36() {
        // Eq. 36: wdot_z = (y_2 - y_O2)/l - wx wy, i.e. S row z applied to y - C q(w).
        let l = 0.5;
        let eq = Equations::new(&fig6(l), VariableSet::LINEAR, None).unwrap();
        let (vars, s) = eq.differential_rows();
        assert_eq!(vars, [0, 1, 2]);
        let (w, wd, f) = ([0.3, -0.2, 1.1], [0.5, -0.7, 0.25], [0.1, 0.2, -9.8]);
        let x = crate::model::variables(&w, &wd, &f);
        let y: Vec<f64> = fig6(l)
            .iter()
            .map(|s| crate::model::output(s, &x))
            .collect();
        let q = crate::model::quadratic_terms(&w);
        let rhs = DVector::from_vec(y) - &eq.c * DVector::from_row_slice(&q);
        let wdot = &s * rhs;
        for i in 0..3 {
            assert!((wdot[i] - wd[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn tangential_only_layout_has_no_algebraic_equations() {
        let (x, y, z) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
        let s = layout(&[
            ([0.0; 3], x),
            ([0.0; 3], y),
            ([0.0; 3], z),
            (x, y),
            (y, z),
            (z, x),
        ]);
        let eq = Equations::new(&s, VariableSet::LINEAR, None).unwrap();
        assert_eq!((eq.a_rank, eq.algebraic_rank), (6, 0));
    }

    #[test]
    fn whitening_and_bad_sigmas() {
        let s = fig6(1.0);
        let sig = [2.0; 9];
        let eq = Equations::new(&s, VariableSet::LINEAR, Some(&sig)).unwrap();
        assert!((eq.a[(0, 3)] - 0.5).abs() < 1e-15);
        assert!(Equations::new(&s, VariableSet::LINEAR, Some(&sig[..3])).is_err());
        let mut bad = sig;
        bad[4] = -1.0;
        assert!(
            Equations::new(&s, VariableSet::LINEAR, Some(&bad))
                .unwrap_err()
                .to_string()
                .contains("accel_sigma")
        );
        assert!(Equations::new(&s, VariableSet(1 << 5), None).is_err());
    }
}
