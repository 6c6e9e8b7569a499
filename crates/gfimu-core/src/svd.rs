//! The singular value decomposition of the dense matrices of a layout (N x m, m at most 12,
//! N from a few to many thousands), with the left null space.
//!
//! `A = U diag(s) V^T` over the singular values above the rank tolerance of Eq. (81),
//! `max(rows, cols) eps s_max`, by one-sided Jacobi ([`crate::linalg::jacobi_svd`]): on the
//! columns of `A` when it is tall (rows > cols: `cols^2 / 2` column pairs of length `rows` per
//! sweep, so time and memory are linear in the number of rows), on the columns of `A^T` when it
//! is wide (then its right singular vectors are all `rows` left singular vectors of `A`).
//! Accurate to about `eps |A|` also for repeated and zero singular values; the columns of `U`
//! are orthonormal to about `rows eps` (the stopping test of the sweeps).
//!
//! The left null space of a tall matrix (rows x (rows - rank), quadratic in the rows) is built
//! only when asked for ([`Svd::left_null_basis`]): from Householder reflections that map the
//! columns of `U` onto the first unit vectors, whose remaining columns are an orthonormal basis
//! of the complement of `range(A)`. Callers that only need to project onto it use
//! [`Svd::project_out`] (`x - U U^T x`, linear in the rows).
//!
//! ## Why not nalgebra's SVD
//! nalgebra 0.35's `svd` returned wrong singular values on some 12-sensor layouts
//! (dimforge/nalgebra#1172: the all-ones L x K matrix, whose one singular value is `sqrt(L K)`,
//! comes out wrong for 231 of the 841 shapes 2..=30), and inaccurate factors for structured
//! matrices of this crate: the H of Fig. 11a (l = 0.7 m) padded to a square reconstructs with a
//! relative error of 4e-4, the `A = [J_wdot | J_f]` of Fig. 11b (l = 0.3 m) with 0.15 (its
//! pseudo-inverse fails the Penrose conditions by 0.15), the process-model coefficients of the
//! Kalman filter of random 12-sensor layouts come out up to 0.6% off, and for close singular
//! values it stops with `U S V^T` off by 1e-9 relative. This module and
//! [`crate::linalg::jacobi_svd`] replace it everywhere; the tests below check every preset.

use alloc::vec;
use alloc::vec::Vec;
use core::cell::OnceCell;

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::linalg::jacobi_svd;
use crate::math::sqrt;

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
    /// Orthonormal basis of the left null space, rows x (rows - rank), built on first use.
    null: OnceCell<DMatrix<f64>>,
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
            null: OnceCell::from(DMatrix::identity(r, r)),
        });
    }
    if r > c {
        tall(a, scale)
    } else {
        wide(a, scale)
    }
}

/// Indices of the singular values in decreasing order, the largest, the tolerance and the rank.
fn ranked(sv: &[f64], r: usize, c: usize) -> (Vec<usize>, f64, f64, usize) {
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|&x, &y| sv[y].total_cmp(&sv[x]));
    let s_max = sv[order[0]];
    let tolerance = r.max(c) as f64 * f64::EPSILON * s_max;
    let k = order
        .iter()
        .take_while(|&&j| s_max > 0.0 && sv[j] > tolerance)
        .count();
    (order, s_max, tolerance, k)
}

/// Jacobi on the columns of `a` (rows > cols): `A V = U diag(s)`, time and memory linear in rows.
fn tall(a: &DMatrix<f64>, scale: f64) -> Result<Svd> {
    let (r, c) = a.shape();
    // Scaled to unit max entry so that squares neither overflow nor underflow.
    let mut cols: Vec<f64> = a.iter().map(|v| v / scale).collect();
    let mut vv = vec![0.0; c * c];
    let mut sv = vec![0.0; c];
    if !jacobi_svd(&mut cols, r, c, &mut vv, &mut sv) {
        return Err(Error::NoConvergence { what: "Jacobi SVD" });
    }
    let (order, s_max, tolerance, k) = ranked(&sv, r, c);
    let keep = &order[..k];
    let u = DMatrix::from_fn(r, k, |i, col| cols[keep[col] * r + i] / sv[keep[col]]);
    let v = DMatrix::from_fn(c, k, |i, col| vv[keep[col] * c + i]);
    Ok(Svd {
        u,
        singular_values: keep.iter().map(|&j| sv[j] * scale).collect(),
        v,
        s_max: s_max * scale,
        tolerance: tolerance * scale,
        null: OnceCell::new(),
    })
}

/// Jacobi on the columns of `A^T` (rows <= cols): all `rows` left singular vectors at once.
fn wide(a: &DMatrix<f64>, scale: f64) -> Result<Svd> {
    let (r, c) = a.shape();
    // Column j of A^T (column-major, c rows) is row j of A.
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
    let (order, s_max, tolerance, k) = ranked(&sv, r, c);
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
        null: OnceCell::from(null),
    })
}

/// An orthonormal basis of the orthogonal complement of the orthonormal columns of `u`
/// (rows x (rows - k)), from the Householder reflections `H_1 .. H_k` that bring `u` to upper
/// triangular form: column `j >= k` of `H_1 ... H_k` is orthogonal to every column of `u`.
fn complement(u: &DMatrix<f64>) -> DMatrix<f64> {
    let (r, k) = u.shape();
    let mut w = u.clone();
    // Reflector j is I - 2 h h^T with h = vs[j] (zero above row j).
    let mut vs: Vec<Vec<f64>> = Vec::with_capacity(k);
    for j in 0..k {
        let norm = sqrt((j..r).map(|i| w[(i, j)] * w[(i, j)]).sum::<f64>());
        let mut h = vec![0.0; r];
        let head = w[(j, j)];
        let alpha = if head > 0.0 { -norm } else { norm };
        for (i, hi) in h.iter_mut().enumerate().skip(j) {
            *hi = w[(i, j)];
        }
        h[j] -= alpha;
        let hn = sqrt(h[j..].iter().map(|x| x * x).sum::<f64>());
        if hn > 0.0 {
            for x in &mut h[j..] {
                *x /= hn;
            }
            for col in j..k {
                let d: f64 = (j..r).map(|i| h[i] * w[(i, col)]).sum();
                for i in j..r {
                    w[(i, col)] -= 2.0 * d * h[i];
                }
            }
        }
        vs.push(h);
    }
    let mut null = DMatrix::zeros(r, r - k);
    for col in 0..r - k {
        let mut e = vec![0.0; r];
        e[k + col] = 1.0;
        for (j, h) in vs.iter().enumerate().rev() {
            let d: f64 = (j..r).map(|i| h[i] * e[i]).sum();
            if d != 0.0 {
                for i in j..r {
                    e[i] -= 2.0 * d * h[i];
                }
            }
        }
        null.column_mut(col).copy_from_slice(&e);
    }
    null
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

    /// An orthonormal basis of the left null space (rows x (rows - rank)). Built on the first
    /// call for a tall matrix: time `rows^2 rank`, memory `rows^2`.
    pub fn left_null_basis(&self) -> &DMatrix<f64> {
        self.null.get_or_init(|| complement(&self.u))
    }

    /// The projection of the columns of `x` (rows x m) onto the left null space,
    /// `x - U (U^T x)`: time and memory linear in the rows.
    pub fn project_out(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let ut_x = self.u.transpose() * x;
        x - &self.u * ut_x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::equations::Equations;
    use crate::layout::Sensor;
    use crate::model::{VariableSet, h_matrix};

    /// The four Fig. 11 layouts, Edwan 2011 and the three-tangential layout at lever arm `l`.
    fn presets(l: f64) -> Vec<Vec<Sensor>> {
        use crate::presets::*;
        [
            TAN2001,
            VAKNIN2016,
            PADGAONKAR1975,
            SON2026_FIG6,
            EDWAN2011,
            TANGENTIAL3,
        ]
        .iter()
        .map(|p| p.sensors(l).unwrap())
        .collect()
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
        // A case nalgebra's SVD gets wrong (see the module docs): A = [J_wdot | J_f] of
        // Fig. 11b at l = 0.3 m.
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

    /// A deterministic pseudo-random rows x cols matrix of rank at most `rank`, entries of size
    /// about `scale`.
    fn low_rank(rows: usize, cols: usize, rank: usize, seed: u64, scale: f64) -> DMatrix<f64> {
        let mut st = seed | 1;
        let mut u = || {
            st ^= st << 13;
            st ^= st >> 7;
            st ^= st << 17;
            ((st >> 11) as f64) / (1u64 << 53) as f64 - 0.5
        };
        let l = DMatrix::from_fn(rows, rank, |_, _| u());
        let r = DMatrix::from_fn(rank, cols, |_, _| u());
        l * r * scale
    }

    fn check_against_reference(a: &DMatrix<f64>) {
        let d = svd(a).unwrap();
        let reference = crate::reference::Svd::of(a);
        let tol = reference.tolerance();
        let rank = reference.s.iter().filter(|&&x| x > tol).count();
        let scale = a.amax();
        assert_eq!(d.rank(), rank);
        for (x, y) in d.singular_values.iter().zip(&reference.s) {
            assert!((x - y).abs() <= 1e-12 * reference.s[0], "{x} vs {y}");
        }
        let k = d.rank();
        let sigma = DMatrix::from_diagonal(&DVector::from_vec(d.singular_values.clone()));
        assert!((&d.u * sigma * d.v.transpose() - a).amax() < 1e-12 * scale);
        assert!((d.u.transpose() * &d.u - DMatrix::identity(k, k)).amax() < 1e-12);
        assert!((d.v.transpose() * &d.v - DMatrix::identity(k, k)).amax() < 1e-12);
        // The projector onto the left null space from the basis and from U agree.
        let x = low_rank(a.nrows(), 3, 3, 99, 1.0);
        let nb = d.left_null_basis();
        assert_eq!(nb.ncols(), a.nrows() - k);
        assert!((nb.transpose() * nb - DMatrix::identity(nb.ncols(), nb.ncols())).amax() < 1e-12);
        assert!((nb.transpose() * a).amax() < 1e-12 * scale);
        let px = d.project_out(&x);
        assert!((nb * (nb.transpose() * &x) - &px).amax() < 1e-12);
        assert!((d.u.transpose() * &px).amax() < 1e-12);
    }

    proptest::proptest! {
        #[test]
        fn tall_and_wide_matrices_match_an_independent_svd(rows in 1usize..40, cols in 1usize..13, rank in 1usize..13, seed in proptest::prelude::any::<u64>(), decades in -100i32..100) {
            let a = low_rank(rows, cols, rank.min(cols), seed, 10f64.powi(decades));
            check_against_reference(&a);
            check_against_reference(&a.transpose());
        }
    }

    #[test]
    fn many_rows_take_linear_time_and_stay_accurate() {
        // 20,000 x 6 of rank 4: the tall path needs 20,000 x 6 numbers, not 20,000^2.
        let a = low_rank(20_000, 6, 4, 7, 0.3);
        let d = svd(&a).unwrap();
        assert_eq!(d.rank(), 4);
        let sigma = DMatrix::from_diagonal(&DVector::from_vec(d.singular_values.clone()));
        assert!((&d.u * sigma * d.v.transpose() - &a).amax() < 1e-12 * a.amax());
        // Jacobi leaves columns orthogonal to `rows eps` (its stopping test), so U is
        // orthonormal, and P A zero, to a few times that.
        let tol = 8.0 * 20_000.0 * f64::EPSILON;
        assert!((d.u.transpose() * &d.u - DMatrix::identity(4, 4)).amax() < tol);
        assert!(d.project_out(&a).amax() < tol * a.amax());
        // And the null basis of a moderately tall one agrees with the projector.
        check_against_reference(&low_rank(300, 6, 5, 11, 2.0));
    }
}
