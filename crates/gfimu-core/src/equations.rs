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
//!
//! [`ProjectedEquations`] holds them with `N N^T` (the projector onto the left null space) in
//! place of `N`: linear in the number of sensors, which is all that the analysis, the ML
//! estimator and the integrators need; [`Equations`] adds the explicit basis `N`.

use alloc::vec::Vec;

use nalgebra::{DMatrix, DVector};

use crate::detail;
use crate::error::{Error, Result};
use crate::layout::{Sensor, SigmaRule, check_sigmas};
use crate::model::{N_VARIABLES, VariableSet, h_row};
use crate::svd::{Svd, svd};

pub use crate::model::ALGEBRAIC_RANK_TOL;

/// A layout's equations for a given set of linear unknowns, with the algebraic equations in
/// projector form: `P C`, `P = I - U U^T` the orthogonal projector onto the left null space of
/// `A` (`U` an orthonormal basis of `range(A)`). Since `N N^T = P`, `P C` has the Gram matrix
/// `C^T P C` of `N^T C`, hence its singular values, rank and row space, and an output
/// combination `a = N t` is the vector `P a` itself; no N x (N - rank A) basis is formed, so
/// time and memory are linear in the number of sensors.
#[derive(Debug, Clone)]
pub struct ProjectedEquations {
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
    /// `P C`, N x 6: the quadratic columns projected onto the left null space of `A`, without
    /// its singular values at or below [`ALGEBRAIC_RANK_TOL`] `|C|` (round-off: exactly zero
    /// when no algebraic equation exists).
    pub projected: DMatrix<f64>,
    /// Number of independent algebraic equations, `rank(N^T C) = rank(P C)`.
    pub algebraic_rank: usize,
    /// The SVD of `A` (its left null space on demand).
    svd_a: Svd,
}

/// [`ProjectedEquations`] with an explicit orthonormal basis `N` of the left null space of `A`
/// and the algebraic equations `N^T C` in it (what a filter that stores its measurement rows
/// needs). Time `N^2 rank A` and memory `N^2` for N sensors. The fields of the projected form
/// are reached through `Deref`.
#[derive(Debug, Clone)]
pub struct Equations {
    /// The equations in projector form.
    pub projected_form: ProjectedEquations,
    /// Orthonormal basis of the left null space of `A`, N x (N - rank A).
    pub null_basis: DMatrix<f64>,
    /// `N^T C`, (N - rank A) x 6: the algebraic equations in the quadratic terms.
    pub algebraic: DMatrix<f64>,
}

impl core::ops::Deref for Equations {
    type Target = ProjectedEquations;

    fn deref(&self) -> &ProjectedEquations {
        &self.projected_form
    }
}

impl Equations {
    /// The equations of `sensors` with linear unknowns `linear` (a subset of
    /// [`VariableSet::LINEAR`]) and optional per-sensor noise `sigmas` (m/s^2, one per sensor).
    ///
    /// # Errors
    /// As [`ProjectedEquations::new`].
    pub fn new(sensors: &[Sensor], linear: VariableSet, sigmas: Option<&[f64]>) -> Result<Self> {
        let projected_form = ProjectedEquations::new(sensors, linear, sigmas)?;
        let null_basis = projected_form.svd_a.left_null_basis().clone();
        let algebraic = null_basis.transpose() * &projected_form.c;
        Ok(Equations {
            projected_form,
            null_basis,
            algebraic,
        })
    }
}

impl ProjectedEquations {
    /// Which cross products `wy wz, wx wz, wx wy` (columns 0-2 of `q`) the algebraic equations
    /// see: their column of `P C` above [`ALGEBRAIC_RANK_TOL`] `|C|` (a column the truncation of
    /// `P C` leaves holds round-off only). An unseen one leaves the signs of its two rates free
    /// ([`crate::ambiguity::sign_patterns`]).
    pub fn cross_seen(&self) -> [bool; 3] {
        let floor = ALGEBRAIC_RANK_TOL * self.c.norm().max(f64::MIN_POSITIVE);
        core::array::from_fn(|j| self.projected.column(j).norm() > floor)
    }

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
                check_sigmas(s, n, &SigmaRule::WEIGHTS)?;
                s.iter().map(|&v| 1.0 / v).collect()
            }
        };
        let known = VariableSet(VariableSet::LINEAR.0 & !linear.0 & 0b111);
        let cols = |set: VariableSet| set.iter().collect::<Vec<_>>();
        let (lin, quad, kn) = (cols(linear), cols(VariableSet::QUADRATIC), cols(known));
        let rows: Vec<[f64; N_VARIABLES]> = sensors.iter().map(h_row).collect();
        let take = |c: &[usize]| DMatrix::from_fn(n, c.len(), |k, j| rows[k][c[j]] * whitening[k]);
        let (a, c, k) = (take(&lin), take(&quad), take(&kn));

        if [&a, &c, &k]
            .iter()
            .any(|m| m.iter().any(|v| !v.is_finite()))
        {
            return Err(Error::NotFinite {
                argument: "accel_sigma",
                detail: "the whitened outputs (y / sigma) overflow; use sigmas in m/s^2".into(),
            });
        }

        // Rank, Moore-Penrose inverse, identifiability and range of A from one SVD.
        let d = svd(&a)?;
        let a_rank = d.rank();
        let a_pinv = d.pinv();
        let mut a_identifiable = VariableSet(0);
        for (r, &var) in lin.iter().enumerate() {
            if d.row_space_weight(r) >= 1.0 - crate::indices::IDENTIFIABLE_TOL {
                a_identifiable.0 |= 1 << var;
            }
        }
        // Rank of P C relative to the size of C itself: where the quadratic columns lie in the
        // range of A (e.g. Vaknin's layout) P C holds only round-off, which must count as 0,
        // and is dropped from P C.
        let raw = d.project_out(&c);
        let c_floor = ALGEBRAIC_RANK_TOL * c.norm();
        let d_pc = svd(&raw)?;
        let algebraic_rank = d_pc
            .singular_values
            .iter()
            .filter(|&&x| x > c_floor)
            .count();
        let projected = if algebraic_rank == d_pc.rank() {
            raw
        } else {
            let (u, v) = (
                d_pc.u.columns(0, algebraic_rank),
                d_pc.v.columns(0, algebraic_rank),
            );
            let s = DMatrix::from_fn(algebraic_rank, algebraic_rank, |i, j| {
                if i == j { d_pc.singular_values[i] } else { 0.0 }
            });
            u * s * v.transpose()
        };
        Ok(ProjectedEquations {
            linear,
            known,
            a,
            c,
            k,
            whitening,
            a_rank,
            a_pinv,
            a_identifiable,
            projected,
            algebraic_rank,
            svd_a: d,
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

    fn fig6(l: f64) -> Vec<Sensor> {
        crate::presets::SON2026_FIG6.sensors(l).unwrap()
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
        let s = crate::presets::TANGENTIAL3.sensors(1.0).unwrap();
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

    #[test]
    fn projected_form_has_the_gram_and_rank_of_the_null_space_form() {
        for l in [0.05, 0.5, 2.0] {
            let eq = Equations::new(&fig6(l), VariableSet::LINEAR, None).unwrap();
            // C^T P C = (N^T C)^T (N^T C), and P C = N N^T C.
            let g1 = eq.projected.transpose() * &eq.projected;
            let g2 = eq.algebraic.transpose() * &eq.algebraic;
            assert!((g1 - g2).amax() < 1e-12 * eq.c.norm_squared());
            assert!((&eq.null_basis * &eq.algebraic - &eq.projected).amax() < 1e-12 * eq.c.amax());
            assert_eq!(eq.algebraic_rank, 3);
        }
    }
}
