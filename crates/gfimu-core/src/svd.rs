//! The singular value decomposition of the small dense matrices of a layout (N x m, N and m up
//! to a few dozen), with the left null space.
//!
//! `A = U diag(s) V^T` over the singular values above the rank tolerance of Eq. (81),
//! `max(rows, cols) eps s_max`, by one-sided Jacobi ([`crate::linalg::jacobi_svd`]) on `A^T`:
//! its right singular vectors are all `rows` left singular vectors of `A`, so the left null
//! space comes with the range. Accurate to about `eps |A|` also for repeated and zero singular
//! values.
//!
//! Why not `nalgebra::SVD`: in nalgebra 0.35 it returns inaccurate factors for some structured
//! matrices of this crate: the H of Fig. 11a (l = 0.7 m) padded to a square reconstructs with a
//! relative error of 4e-4, and the `A = [J_wdot | J_f]` of Fig. 11b (l = 0.3 m) with 0.15 (its
//! pseudo-inverse fails the Penrose conditions by 0.15); and in the Kalman filter's build it
//! put the process-model coefficients of random 12-sensor layouts up to 0.6% off. The tests
//! below check every preset.

use alloc::vec;
use alloc::vec::Vec;

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::linalg::jacobi_svd;

/// The thin SVD of a matrix, singular values in decreasing order, and its left null space.
#[derive(Debug, Clone)]
pub struct Svd {
    /// Left singular vectors, rows x rank (orthonormal columns).
    pub u: DMatrix<f64>,
    /// The singular values above the tolerance, decreasing.
    pub singular_values: Vec<f64>,
    /// Right singular vectors, cols x rank (orthonormal columns).
    pub v: DMatrix<f64>,
    /// Largest singular value (0 for a zero matrix).
    pub s_max: f64,
    /// Rank tolerance used: `max(rows, cols) eps s_max`.
    pub tolerance: f64,
    /// Orthonormal basis of the left null space, rows x (rows - rank).
    null: DMatrix<f64>,
}

/// The SVD of `a` (see the module docs).
///
/// # Errors
/// [`Error::NotFinite`] for NaN/inf entries, [`Error::NoConvergence`] if Jacobi does not converge.
pub fn svd(a: &DMatrix<f64>) -> Result<Svd> {
    let (r, c) = a.shape();
    if a.iter().any(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            argument: "matrix",
            detail: "the layout's matrix has NaN or infinite entries".into(),
        });
    }
    let scale = if r == 0 || c == 0 { 0.0 } else { a.amax() };
    if scale == 0.0 {
        return Ok(Svd {
            u: DMatrix::zeros(r, 0),
            singular_values: Vec::new(),
            v: DMatrix::zeros(c, 0),
            s_max: 0.0,
            tolerance: 0.0,
            null: DMatrix::identity(r, r),
        });
    }
    // Column j of A^T (column-major, c rows) is row j of A, scaled to unit max entry so that
    // squares neither overflow nor underflow.
    let mut at: Vec<f64> = (0..r)
        .flat_map(|j| (0..c).map(move |i| (j, i)))
        .map(|(j, i)| a[(j, i)] / scale)
        .collect();
    let mut uu = vec![0.0; r * r];
    let mut sv = vec![0.0; r];
    if !jacobi_svd(&mut at, c, r, &mut uu, &mut sv) {
        return Err(Error::NoConvergence { what: "Jacobi SVD" });
    }
    // A^T U = V diag(s): column j of `at` is s_j v_j, column j of `uu` is u_j.
    let mut order: Vec<usize> = (0..r).collect();
    order.sort_by(|&x, &y| sv[y].total_cmp(&sv[x]));
    let s_max = sv[order[0]];
    let tolerance = r.max(c) as f64 * f64::EPSILON * s_max;
    let k = order
        .iter()
        .take_while(|&&j| s_max > 0.0 && sv[j] > tolerance)
        .count();
    let (keep, drop) = order.split_at(k);
    let u = DMatrix::from_fn(r, k, |i, col| uu[keep[col] * r + i]);
    let v = DMatrix::from_fn(c, k, |i, col| at[keep[col] * c + i] / sv[keep[col]]);
    let null = DMatrix::from_fn(r, drop.len(), |i, col| uu[drop[col] * r + i]);
    Ok(Svd {
        u,
        singular_values: keep.iter().map(|&j| sv[j] * scale).collect(),
        v,
        s_max: s_max * scale,
        tolerance: tolerance * scale,
        null,
    })
}

impl Svd {
    /// Numerical rank.
    pub fn rank(&self) -> usize {
        self.singular_values.len()
    }

    /// Moore-Penrose inverse `V diag(1/s) U^T` (cols x rows).
    pub fn pinv(&self) -> DMatrix<f64> {
        let inv = DVector::from_iterator(self.rank(), self.singular_values.iter().map(|s| 1.0 / s));
        &self.v * DMatrix::from_diagonal(&inv) * self.u.transpose()
    }

    /// Fraction of unit vector `e_j` (column `j`) in the row space: `sum_i V[j, i]^2`.
    pub fn row_space_weight(&self, j: usize) -> f64 {
        self.v.row(j).norm_squared()
    }

    /// An orthonormal basis of the left null space (rows x (rows - rank)).
    pub fn left_null_basis(&self) -> &DMatrix<f64> {
        &self.null
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::equations::Equations;
    use crate::layout::Sensor;
    use crate::model::{VariableSet, h_matrix};

    const X: [f64; 3] = [1.0, 0.0, 0.0];
    const Y: [f64; 3] = [0.0, 1.0, 0.0];
    const Z: [f64; 3] = [0.0, 0.0, 1.0];

    /// The four Fig. 11 layouts, Edwan 2011 and the three-tangential layout at lever arm `l`.
    fn presets(l: f64) -> Vec<Vec<Sensor>> {
        let c = 1.0 / 2f64.sqrt();
        let at = |a: [f64; 3], s: f64| a.map(|v| v * s * l);
        let mut out = vec![];
        let base: Vec<([f64; 3], [f64; 3])> = vec![([0.0; 3], X), ([0.0; 3], Y), ([0.0; 3], Z)];
        let rest: [Vec<([f64; 3], [f64; 3])>; 6] = [
            vec![
                (at(X, 1.0), [0.0, c, c]),
                (at(X, -1.0), [0.0, c, -c]),
                (at(Y, 1.0), [c, 0.0, c]),
                (at(Y, -1.0), [-c, 0.0, c]),
                (at(Z, 1.0), [c, c, 0.0]),
                (at(Z, -1.0), [c, -c, 0.0]),
            ],
            vec![
                (at(X, 1.0), Y),
                (at(X, -1.0), Y),
                (at(Y, 1.0), Z),
                (at(Y, -1.0), Z),
                (at(Z, 1.0), X),
                (at(Z, -1.0), X),
            ],
            vec![
                (at(X, 1.0), Y),
                (at(X, 1.0), Z),
                (at(Y, 1.0), X),
                (at(Y, 1.0), Z),
                (at(Z, 1.0), X),
                (at(Z, 1.0), Y),
            ],
            vec![
                (at(X, 1.0), [-1.0, 0.0, 0.0]),
                (at(X, 1.0), Y),
                (at(Y, 1.0), [0.0, -1.0, 0.0]),
                (at(Y, 1.0), Z),
                (at(Z, 1.0), X),
                (at(Z, 1.0), [0.0, 0.0, -1.0]),
            ],
            [X, Y, Z]
                .iter()
                .flat_map(|p| [X, Y, Z].map(|d| (at(*p, 1.0), d)))
                .collect(),
            vec![(at(X, 1.0), Y), (at(Y, 1.0), Z), (at(Z, 1.0), X)],
        ];
        for r in rest {
            let spec: Vec<_> = base.iter().chain(&r).collect();
            out.push(
                spec.iter()
                    .map(|(p, d)| Sensor::new(*p, *d).unwrap())
                    .collect(),
            );
        }
        out
    }

    fn columns(h: &DMatrix<f64>, cols: &[usize]) -> DMatrix<f64> {
        DMatrix::from_fn(h.nrows(), cols.len(), |i, j| h[(i, cols[j])])
    }

    #[test]
    fn reconstructs_and_inverts_every_preset_matrix() {
        let subsets: [&[usize]; 4] = [
            &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11],
            &[0, 1, 2, 9, 10, 11],
            &[0, 6, 9, 10, 11],
            &[3, 4, 5, 6, 7, 8],
        ];
        for l in [0.05, 0.3, 0.7, 1.0, 2.0] {
            for s in presets(l) {
                let h = h_matrix(&s);
                for cols in subsets {
                    for a in [columns(&h, cols), columns(&h, cols).transpose()] {
                        let d = svd(&a).unwrap();
                        let rec = &d.u
                            * DMatrix::from_diagonal(&DVector::from_vec(d.singular_values.clone()))
                            * d.v.transpose();
                        let scale = a.amax();
                        assert!((rec - &a).amax() < 1e-13 * scale, "l={l} {cols:?}");
                        let k = d.rank();
                        assert!((d.u.transpose() * &d.u - DMatrix::identity(k, k)).amax() < 1e-13);
                        assert!((d.v.transpose() * &d.v - DMatrix::identity(k, k)).amax() < 1e-13);
                        let p = d.pinv();
                        assert!((&a * &p * &a - &a).amax() < 1e-12 * scale);
                        assert!((&p * &a * &p - &p).amax() < 1e-12 * p.amax().max(1.0));
                        assert!((&a * &p - (&a * &p).transpose()).amax() < 1e-12);
                        assert!((&p * &a - (&p * &a).transpose()).amax() < 1e-12);
                        let nb = d.left_null_basis();
                        assert_eq!(nb.ncols(), a.nrows() - k);
                        assert!((nb.transpose() * &a).amax() < 1e-12 * scale);
                        assert!(
                            (nb.transpose() * nb - DMatrix::identity(nb.ncols(), nb.ncols()))
                                .amax()
                                < 1e-12
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn ranks_of_the_fig_11_layouts() {
        let ranks: Vec<usize> = presets(1.0)
            .iter()
            .map(|s| svd(&h_matrix(s)).unwrap().rank())
            .collect();
        assert_eq!(ranks, [9, 6, 9, 9, 12, 6]);
        assert_eq!(svd(&DMatrix::zeros(3, 4)).unwrap().rank(), 0);
        assert!(svd(&DMatrix::from_element(2, 2, f64::NAN)).is_err());
    }

    #[test]
    fn equations_pseudo_inverse_satisfies_the_penrose_conditions() {
        // The case nalgebra's SVD got wrong: A = [J_wdot | J_f] of Fig. 11b at l = 0.3 m.
        for l in [0.05, 0.3, 0.7, 1.0, 2.0] {
            for s in presets(l) {
                for lin in [VariableSet::LINEAR, VariableSet(0b111 << 9 | 1)] {
                    let eq = Equations::new(&s, lin, None).unwrap();
                    let (a, p) = (&eq.a, &eq.a_pinv);
                    assert!((a * p * a - a).amax() < 1e-12, "l={l}");
                    assert!((p * a * p - p).amax() < 1e-12 * p.amax().max(1.0), "l={l}");
                    assert!((eq.null_basis.transpose() * a).amax() < 1e-12);
                }
            }
        }
    }
}
