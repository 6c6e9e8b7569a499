//! A thin singular value decomposition of the small dense matrices of a layout (N x m).
//!
//! `A = U diag(s) V^T` over the singular values above the rank tolerance of Eq. (81),
//! `max(rows, cols) eps s_max`, computed from the symmetric eigendecomposition of the
//! Jordan-Wielandt matrix
//!
//! ```text
//! J = [[0, A], [A^T, 0]],   J [u; v] = s [u; v]  <=>  A v = s u,  A^T u = s v,
//! ```
//!
//! whose positive eigenvalues are the singular values (the eigenvector splits into `u / sqrt 2`
//! and `v / sqrt 2`). This keeps the accuracy of an SVD (absolute error about `eps s_max`, no
//! squared condition number as with `A^T A`).
//!
//! Why not `nalgebra::SVD`: in nalgebra 0.35 it returns inaccurate factors for some structured
//! matrices of this crate: the H of Fig. 11a (l = 0.7 m) padded to a square reconstructs with a
//! relative error of 4e-4, and the `A = [J_wdot | J_f]` of Fig. 11b (l = 0.3 m) with 0.15 (its
//! pseudo-inverse fails the Penrose conditions by 0.15). `nalgebra::SymmetricEigen` is accurate on
//! all of them (the tests below check both on every preset and scale).

use alloc::vec::Vec;

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use crate::error::{Error, Result};

/// Convergence threshold handed to the symmetric eigensolver (nalgebra's own default).
const EIGEN_EPS: f64 = 5.0 * f64::EPSILON;

/// The thin SVD of a matrix, singular values in decreasing order.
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
}

/// The thin SVD of `a` (see the module docs).
///
/// ```
/// use gfimu_core::svd::svd;
/// use nalgebra::DMatrix;
/// // Rank 1: the second column is twice the first.
/// let a = DMatrix::from_row_slice(3, 2, &[1.0, 2.0, 2.0, 4.0, 2.0, 4.0]);
/// let d = svd(&a)?;
/// assert_eq!(d.rank(), 1);
/// assert!((d.singular_values[0] - 45f64.sqrt()).abs() < 1e-12);
/// assert!((&a * d.pinv() * &a - &a).amax() < 1e-12);
/// # Ok::<(), gfimu_core::Error>(())
/// ```
///
/// # Errors
/// [`Error::NotFinite`] for NaN/inf entries, [`Error::NoConvergence`] if the eigensolver fails.
pub fn svd(a: &DMatrix<f64>) -> Result<Svd> {
    let (r, c) = a.shape();
    if a.iter().any(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            argument: "matrix",
            detail: "the layout's matrix has NaN or infinite entries".into(),
        });
    }
    let empty = |s_max: f64| Svd {
        u: DMatrix::zeros(r, 0),
        singular_values: Vec::new(),
        v: DMatrix::zeros(c, 0),
        s_max,
        tolerance: 0.0,
    };
    if r == 0 || c == 0 || a.amax() == 0.0 {
        return Ok(empty(0.0));
    }
    // Scale to unit max entry so that squares neither overflow nor underflow.
    let scale = a.amax();
    let mut j = DMatrix::zeros(r + c, r + c);
    j.view_mut((0, r), (r, c)).copy_from(&(a / scale));
    j.view_mut((r, 0), (c, r))
        .copy_from(&(a.transpose() / scale));
    let eig = SymmetricEigen::try_new(j, EIGEN_EPS, 0).ok_or(Error::NoConvergence {
        what: "eigendecomposition for the SVD",
    })?;
    let s_max = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
    let tolerance = r.max(c) as f64 * f64::EPSILON * s_max;
    let mut keep: Vec<usize> = (0..r + c)
        .filter(|&i| s_max > 0.0 && eig.eigenvalues[i] > tolerance)
        .collect();
    keep.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let k = keep.len();
    let mut u = DMatrix::zeros(r, k);
    let mut v = DMatrix::zeros(c, k);
    for (col, &i) in keep.iter().enumerate() {
        let x = eig.eigenvectors.column(i);
        let (xu, xv) = (x.rows(0, r), x.rows(r, c));
        let (nu, nv) = (xu.norm(), xv.norm());
        if nu == 0.0 || nv == 0.0 {
            return Err(Error::NoConvergence {
                what: "eigendecomposition for the SVD",
            });
        }
        u.column_mut(col).copy_from(&(xu / nu));
        v.column_mut(col).copy_from(&(xv / nv));
    }
    Ok(Svd {
        u,
        singular_values: keep.iter().map(|&i| eig.eigenvalues[i] * scale).collect(),
        v,
        s_max: s_max * scale,
        tolerance: tolerance * scale,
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

    /// An orthonormal basis of the left null space (rows x (rows - rank)): the complement of U.
    ///
    /// # Errors
    /// [`Error::NoConvergence`] if the eigensolver fails.
    pub fn left_null_basis(&self) -> Result<DMatrix<f64>> {
        let r = self.u.nrows();
        let k = self.rank();
        if k == 0 {
            return Ok(DMatrix::identity(r, r));
        }
        // The projector onto the complement has eigenvalues 1 (null space) and 0 (range of U).
        let p = DMatrix::identity(r, r) - &self.u * self.u.transpose();
        let eig = SymmetricEigen::try_new(p, EIGEN_EPS, 0).ok_or(Error::NoConvergence {
            what: "eigendecomposition of the null-space projector",
        })?;
        let mut order: Vec<usize> = (0..r).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        Ok(DMatrix::from_fn(r, r - k, |i, j| {
            eig.eigenvectors[(i, order[j])]
        }))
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
                        let nb = d.left_null_basis().unwrap();
                        assert_eq!(nb.ncols(), a.nrows() - k);
                        assert!((nb.transpose() * &a).amax() < 1e-12 * scale);
                        assert!(
                            (nb.transpose() * &nb - DMatrix::identity(nb.ncols(), nb.ncols()))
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
