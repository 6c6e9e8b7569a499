//! What a layout can estimate (the paper's Sections 2.1-2.3), as data.
//!
//! With gyros on the axes `G` (none for a GF-IMU), write the outputs as (see [`crate::equations::Equations`])
//!
//! ```text
//! y = A [wdot_u; f] + C q(w) + K wdot_G        (u: the axes without a gyro)
//! ```
//!
//! - **Differential equations** (process model): `wdot_i = S_i (y - C q(w) - K wdot_G)` for
//!   every `wdot_i` that `A` identifies (Eqs. 11, 25, 34-36, 55-57, 69).
//! - **Algebraic equations** (measurement model): `N^T y = N^T C q(w) + N^T K wdot_G`, with `N`
//!   the left null space of `A` (Eqs. 13, 27, 37-39, 58-63, 70). Only quadratic terms that
//!   involve an axis without a gyro carry information about the unknown rates; their number of
//!   independent equations is `rank(N^T C_u)`. Everything here is computed from `P C`
//!   (`P = N N^T`, see [`ProjectedEquations`]), so the analysis is linear in the number of
//!   sensors.
//! - **Local observability** of the unknown rates from the algebraic equations: the rank of
//!   the Jacobian `N^T C dq/dw_u` at generic rates (three fixed, "random" rate vectors with
//!   random gyro rates; the generic rank is attained with probability one). At `w = 0` the
//!   Jacobian vanishes: rates near zero are weakly observable and the filter leans on the
//!   process model there.
//! - A **Kalman filter** can estimate the unknown rates when every unknown axis has a
//!   differential equation and the algebraic equations observe every unknown axis
//!   (Section 2.3).

use alloc::vec::Vec;

use nalgebra::{DMatrix, Matrix3};

use crate::ambiguity::{Plane, plane_of, rate_images};
use crate::equations::ProjectedEquations;
use crate::error::Result;
use crate::faults::{FaultCapability, fault_capability_of};
use crate::indices::{IDENTIFIABLE_TOL, indices};
use crate::layout::{GyroAxes, Sensor};
use crate::model::{ALGEBRAIC_RANK_TOL, N_VARIABLES, VariableSet, h_row};

pub use crate::model::QUADRATIC_AXES;

/// Coefficients below this (relative to the largest of an equation) are printed as zero.
pub const COEFFICIENT_TOL: f64 = 1e-9;

/// One differential equation `wdot_i = sum_k a_k y_k + sum_j b_j q_j + sum_g c_g wdot_g`.
#[derive(Debug, Clone, PartialEq)]
pub struct DifferentialEquation {
    /// The axis `i` (0 = x).
    pub axis: usize,
    /// Coefficients `a_k` of the outputs (one per sensor; 1/m for a lever arm in m).
    pub sensor_coefficients: Vec<f64>,
    /// Coefficients `b_j` of the six quadratic terms (dimensionless).
    pub quadratic_coefficients: [f64; 6],
    /// Coefficients of the gyro-measured angular accelerations `wdot_x, wdot_y, wdot_z`
    /// (0 for axes without a gyro).
    pub known_coefficients: [f64; 3],
}

/// One algebraic equation `sum_k a_k y_k = sum_j b_j q_j + sum_g c_g wdot_g`, scaled so that its
/// leading informative quadratic term has coefficient 1 (reduced row-echelon form).
#[derive(Debug, Clone, PartialEq)]
pub struct AlgebraicEquation {
    /// Coefficients `a_k` of the outputs (1/m).
    pub sensor_coefficients: Vec<f64>,
    /// Coefficients `b_j` of the six quadratic terms.
    pub quadratic_coefficients: [f64; 6],
    /// Coefficients of the gyro-measured angular accelerations.
    pub known_coefficients: [f64; 3],
}

/// What one body axis gets from the layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AxisReport {
    /// A gyro measures this axis.
    pub gyro: bool,
    /// A differential equation for `wdot_i` exists.
    pub differential: bool,
    /// The algebraic equations (locally, at a generic rate) observe `w_i`.
    pub algebraic: bool,
}

/// The Section 2 analysis of a layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    /// Gyro axes.
    pub gyro: GyroAxes,
    /// Number of sensors.
    pub n_sensors: usize,
    /// Sensors that see rotation (a non-zero `wdot` or quadratic coefficient in H).
    pub n_rotation: usize,
    /// Variables unknown for this gyro set ([`VariableSet::unknown_for`]).
    pub unknowns: VariableSet,
    /// Rank of H over the unknowns (least squares on the variables, Section 4).
    pub rank: usize,
    /// Unknown variables least squares determines.
    pub identifiable: VariableSet,
    /// Rank of `A` (the linear unknowns `wdot_u` and `f`).
    pub linear_rank: usize,
    /// The linear unknowns that `A` determines with the quadratic terms treated as known.
    pub linear_identifiable: VariableSet,
    /// Differential equations, one per identified `wdot_i` of an axis without a gyro.
    pub differential: Vec<DifferentialEquation>,
    /// A basis of the informative algebraic equations (reduced row-echelon form).
    pub algebraic: Vec<AlgebraicEquation>,
    /// Algebraic equations that involve only gyro-known terms (consistency checks).
    pub algebraic_checks: usize,
    /// Generic rank of the algebraic Jacobian with respect to the unknown rates.
    pub observable_rank: usize,
    /// Per axis x, y, z.
    pub axes: [AxisReport; 3],
    /// Whether a Kalman filter can estimate every unknown rate (Section 2.3).
    pub kalman_filter: bool,
    /// Combinations of the unknown variables that snapshot least squares cannot see: a basis
    /// of the null space of H in reduced row-echelon form (variable order of
    /// [`crate::model::VARIABLE_NAMES`]; zero for the known variables). Empty at full rank.
    pub null_directions: Vec<[f64; N_VARIABLES]>,
    /// The least-squares plane of the positions (`None` when they do not span one).
    pub plane: Option<Plane>,
    /// The rate images one sample cannot tell from `w` (see [`crate::ambiguity`]): `-I` without
    /// gyros, the sign patterns of unseen cross products, the mirror of a planar array.
    pub images: Vec<Matrix3<f64>>,
    /// Single-channel faults the redundancy shows with the rate known (a filter's).
    pub faults: FaultCapability,
    /// Parity equations of a snapshot that also estimates the rate: `N - rank H`.
    pub snapshot_redundancy: usize,
}

impl Analysis {
    /// Number of independent informative algebraic equations.
    pub fn algebraic_rank(&self) -> usize {
        self.algebraic.len()
    }

    /// The axes without a gyro.
    pub fn unknown_axes(&self) -> impl Iterator<Item = usize> + '_ {
        (0..3).filter(|&i| !self.gyro.contains_index(i))
    }
}

/// Numerical rank and orthonormal row-space basis (rows) of a matrix, from its SVD. Singular
/// values at or below `ALGEBRAIC_RANK_TOL * scale` count as zero: `scale` is the size of the matrix
/// *before* projection (a projected matrix that should vanish holds only round-off).
fn row_space(m: &DMatrix<f64>, scale: f64) -> (usize, DMatrix<f64>) {
    let cols = m.ncols();
    let Ok(d) = crate::svd::svd(m) else {
        return (0, DMatrix::zeros(0, cols));
    };
    let floor = ALGEBRAIC_RANK_TOL * scale;
    let keep = d.singular_values.iter().take_while(|&&s| s > floor).count();
    let basis = DMatrix::from_fn(keep, cols, |r, c| d.v[(c, r)]);
    (keep, basis)
}

/// Reduced row-echelon form of the rows of `m` (full row rank), pivots in column order.
fn rref(mut m: DMatrix<f64>) -> DMatrix<f64> {
    let (rows, cols) = m.shape();
    let mut r = 0;
    for c in 0..cols {
        if r == rows {
            break;
        }
        let (piv, val) = (r..rows)
            .map(|i| (i, m[(i, c)].abs()))
            .fold((r, -1.0), |a, b| if b.1 > a.1 { b } else { a });
        if val <= 1e-9 {
            continue;
        }
        m.swap_rows(r, piv);
        let p = m[(r, c)];
        for j in 0..cols {
            m[(r, j)] /= p;
        }
        for i in 0..rows {
            if i != r {
                let f = m[(i, c)];
                if f != 0.0 {
                    for j in 0..cols {
                        let v = m[(r, j)];
                        m[(i, j)] -= f * v;
                    }
                }
            }
        }
        r += 1;
    }
    m.map(|v| if v.abs() < COEFFICIENT_TOL { 0.0 } else { v })
}

/// The Section 2 analysis of `sensors` with gyros on `gyro`.
///
/// ```
/// use gfimu_core::{analysis::analyze, layout::GyroAxes, presets};
/// // Origin triad + one tangential accelerometer per plane (Fig. 5 type).
/// let s = presets::TANGENTIAL3.sensors(1.0).unwrap();
/// let a = analyze(&s, GyroAxes::NONE).unwrap();
/// assert_eq!((a.differential.len(), a.algebraic_rank()), (3, 0));
/// assert!(!a.kalman_filter);
/// ```
///
/// # Errors
/// As [`ProjectedEquations::new`] and [`indices`].
pub fn analyze(sensors: &[Sensor], gyro: GyroAxes) -> Result<Analysis> {
    let n = sensors.len();
    let ix = indices(sensors, gyro)?;
    let eq = ProjectedEquations::new(sensors, VariableSet::linear_unknowns(gyro), None)?;
    let n_rotation = sensors
        .iter()
        .filter(|s| {
            let h = h_row(s);
            h[..9]
                .iter()
                .any(|v| v.abs() > 1e-12 * (1.0 + s.position().norm()))
        })
        .count();

    // Differential equations.
    let (vars, s_rows) = eq.differential_rows();
    let s_c = &s_rows * &eq.c;
    let s_k = &s_rows * &eq.k;
    let known: Vec<usize> = eq.known.iter().collect();
    let mut differential = Vec::new();
    for (r, &var) in vars.iter().enumerate() {
        if !eq.a_identifiable.contains(var) {
            continue;
        }
        let mut known_coefficients = [0.0; 3];
        for (j, &kv) in known.iter().enumerate() {
            known_coefficients[kv] = -s_k[(r, j)];
        }
        differential.push(DifferentialEquation {
            axis: var,
            sensor_coefficients: (0..n).map(|k| s_rows[(r, k)] * eq.whitening[k]).collect(),
            quadratic_coefficients: core::array::from_fn(|j| -s_c[(r, j)]),
            known_coefficients,
        });
    }
    for d in &mut differential {
        clean(&mut d.sensor_coefficients);
        clean(&mut d.quadratic_coefficients);
        clean(&mut d.known_coefficients);
    }

    // Algebraic equations: split the quadratic terms into informative and gyro-known ones.
    let informative: Vec<usize> = (0..6)
        .filter(|&j| {
            let (a, b) = QUADRATIC_AXES[j];
            !gyro.contains_index(a) || !gyro.contains_index(b)
        })
        .collect();
    // P C (N x 6) in place of N^T C ((N - rank A) x 6): the same Gram matrix, so the same
    // singular values, rank and row space (see `ProjectedEquations`).
    let nt_c = &eq.projected;
    let nt_cu = DMatrix::from_fn(nt_c.nrows(), informative.len(), |r, j| {
        nt_c[(r, informative[j])]
    });
    let c_scale = eq.c.norm();
    let (alg_rank, basis_u) = row_space(&nt_cu, c_scale);
    let mut algebraic = Vec::new();
    if alg_rank > 0 {
        let echelon = rref(basis_u.clone());
        // The output combination a in the left null space of A with C_u^T a = row, of minimum
        // norm: a = M (M^T M)^+ row with M = P C_u ((M^T M)^+ on the row space); this is
        // N t for the minimum-norm t with (N^T C_u)^T t = row.
        let basis = basis_u;
        let gram = nt_cu.transpose() * &nt_cu;
        let g_r = &basis * &gram * basis.transpose();
        let g_inv = g_r
            .try_inverse()
            .unwrap_or_else(|| DMatrix::zeros(basis.nrows(), basis.nrows()));
        let pinv = &nt_cu * basis.transpose() * g_inv * &basis;
        for r in 0..echelon.nrows() {
            let row = echelon.row(r).transpose();
            let a = &pinv * row;
            let full_q = nt_c.transpose() * &a;
            let kq = eq.k.transpose() * &a;
            let mut known_coefficients = [0.0; 3];
            for (j, &kv) in known.iter().enumerate() {
                known_coefficients[kv] = -kq[j];
            }
            let mut e = AlgebraicEquation {
                sensor_coefficients: (0..n).map(|k| a[k] * eq.whitening[k]).collect(),
                quadratic_coefficients: core::array::from_fn(|j| full_q[j]),
                known_coefficients,
            };
            clean(&mut e.sensor_coefficients);
            clean(&mut e.quadratic_coefficients);
            clean(&mut e.known_coefficients);
            algebraic.push(e);
        }
    }

    // Local observability of the unknown rates from the algebraic equations.
    let unknown_axes: Vec<usize> = (0..3).filter(|&i| !gyro.contains_index(i)).collect();
    let probes = [
        [0.8147, -0.9058, 0.1270],
        [-0.3162, 0.9134, 0.6324],
        [0.0975, 0.2785, -0.5469],
    ];
    let mut observable_rank = 0;
    let mut observed = [false; 3];
    if !unknown_axes.is_empty() && nt_c.nrows() > 0 {
        for w in probes {
            let jac = nt_c * dq_dw(&w);
            let ju = DMatrix::from_fn(jac.nrows(), unknown_axes.len(), |r, c| {
                jac[(r, unknown_axes[c])]
            });
            let w_norm = crate::math::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
            let (rank, basis) = row_space(&ju, c_scale * w_norm);
            if rank >= observable_rank {
                observable_rank = rank;
                for (c, &ax) in unknown_axes.iter().enumerate() {
                    let w2: f64 = (0..basis.nrows())
                        .map(|r| basis[(r, c)] * basis[(r, c)])
                        .sum();
                    observed[ax] |= w2 >= 1.0 - IDENTIFIABLE_TOL;
                }
            }
        }
    }
    let positions: Vec<[f64; 3]> = sensors.iter().map(|s| (*s.position()).into()).collect();
    let plane = plane_of(&positions);
    let images = rate_images(
        eq.cross_seen(),
        gyro,
        plane.filter(Plane::is_exact).map(|p| p.normal),
    );
    let axes: [AxisReport; 3] = core::array::from_fn(|i| AxisReport {
        gyro: gyro.contains_index(i),
        differential: differential.iter().any(|d| d.axis == i),
        algebraic: observed[i],
    });
    let kalman_filter = !unknown_axes.is_empty()
        && unknown_axes
            .iter()
            .all(|&i| axes[i].differential && axes[i].algebraic);
    Ok(Analysis {
        gyro,
        n_sensors: n,
        n_rotation,
        unknowns: ix.unknowns,
        rank: ix.rank,
        identifiable: ix.identifiable,
        linear_rank: eq.a_rank,
        linear_identifiable: eq.a_identifiable,
        differential,
        algebraic_checks: eq.algebraic_rank.saturating_sub(alg_rank),
        algebraic,
        observable_rank,
        axes,
        kalman_filter,
        null_directions: null_directions(
            sensors,
            &ix.unknowns.iter().collect::<Vec<_>>(),
            ix.rank,
        )?,
        plane,
        images,
        faults: fault_capability_of(&eq),
        snapshot_redundancy: n.saturating_sub(ix.rank),
    })
}

/// A basis of the null space of H restricted to the variables `vars` (with `rank` the rank of
/// H found by [`indices`]), in reduced row-echelon form. The columns are scaled to unit norm
/// for the decomposition, so lever arms of any size are treated alike.
fn null_directions(
    sensors: &[Sensor],
    vars: &[usize],
    rank: usize,
) -> Result<Vec<[f64; N_VARIABLES]>> {
    let m = vars.len();
    if rank >= m {
        return Ok(Vec::new());
    }
    let rows: Vec<[f64; N_VARIABLES]> = sensors.iter().map(h_row).collect();
    let scale: Vec<f64> = vars
        .iter()
        .map(|&v| {
            let s = crate::math::sqrt(rows.iter().map(|r| r[v] * r[v]).sum::<f64>());
            if s > 0.0 { s } else { 1.0 }
        })
        .collect();
    let h = DMatrix::from_fn(rows.len(), m, |k, j| rows[k][vars[j]] / scale[j]);
    let d = crate::svd::svd(&h)?;
    let keep = rank.min(d.v.ncols());
    let b = d.v.columns(0, keep);
    let projector = DMatrix::<f64>::identity(m, m) - b * b.transpose();
    let spanning = DMatrix::from_fn(m, m, |i, j| projector[(i, j)] / scale[j]);
    let echelon = rref(spanning);
    Ok((0..echelon.nrows())
        .filter(|&r| echelon.row(r).amax() > 1e-9)
        .map(|r| {
            let mut v = [0.0; N_VARIABLES];
            for (j, &var) in vars.iter().enumerate() {
                v[var] = echelon[(r, j)];
            }
            v
        })
        .collect())
}

fn dq_dw(w: &[f64; 3]) -> DMatrix<f64> {
    let m = crate::model::quadratic_jacobian(w);
    DMatrix::from_fn(6, 3, |r, c| m[(r, c)])
}

/// Zero coefficients that are round-off relative to the largest.
fn clean(v: &mut [f64]) {
    let m = v.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    for x in v.iter_mut() {
        if x.abs() <= COEFFICIENT_TOL * m.max(1.0) {
            *x = 0.0;
        }
    }
}

/// Relative tolerance of [`is_identity`]: a few hundred round-offs of the sums' terms.
pub const IDENTITY_TOL: f64 = 1e-12;

/// Whether `coefficients` (one per sensor) and `quadratic` describe an identity of the
/// measurement model: `sum_k a_k y_k = sum_j b_j q_j` for every motion, i.e.
/// `a^T H` has no linear part and quadratic part `b` (used to check the paper's equations).
pub fn is_identity(
    sensors: &[Sensor],
    coefficients: &[f64],
    linear_target: &[f64; N_VARIABLES],
) -> bool {
    let mut acc = [0.0; N_VARIABLES];
    for (s, a) in sensors.iter().zip(coefficients) {
        let h = h_row(s);
        for j in 0..N_VARIABLES {
            acc[j] += a * h[j];
        }
    }
    // Round-off in the sums grows with the size of their terms, sum_k |a_k h_kj|.
    let mut size = [0.0; N_VARIABLES];
    for (s, a) in sensors.iter().zip(coefficients) {
        for (z, h) in size.iter_mut().zip(h_row(s)) {
            *z += (a * h).abs();
        }
    }
    acc.iter()
        .zip(linear_target)
        .zip(size)
        .all(|((a, b), z)| (a - b).abs() <= IDENTITY_TOL * (1.0 + z))
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::presets;

    fn s(p: [f64; 3], d: [f64; 3]) -> Sensor {
        Sensor::new(p, d).unwrap()
    }

    #[test]
    fn fig6_gives_eqs_34_to_39() {
        let lay = presets::SON2026_FIG6.sensors(0.5).unwrap();
        let a = analyze(&lay, GyroAxes::NONE).unwrap();
        assert_eq!(a.differential.len(), 3);
        assert_eq!(a.algebraic_rank(), 3);
        assert!(a.kalman_filter);
        // The algebraic equations are the squares, one each (Eqs. 37-39).
        for (r, e) in a.algebraic.iter().enumerate() {
            let mut want = [0.0; 6];
            want[3 + r] = 1.0;
            for j in 0..6 {
                assert!(
                    (e.quadratic_coefficients[j] - want[j]).abs() < 1e-12,
                    "{e:?}"
                );
            }
            let mut target = [0.0; N_VARIABLES];
            target[6 + r] = 1.0;
            assert!(is_identity(&lay, &e.sensor_coefficients, &target));
        }
        // Every differential equation is an identity: a^T H = e_wdot_i - b^T (quadratic part).
        for d in &a.differential {
            let mut target = [0.0; N_VARIABLES];
            target[d.axis] = 1.0;
            for j in 0..6 {
                target[3 + j] = -d.quadratic_coefficients[j];
            }
            assert!(is_identity(&lay, &d.sensor_coefficients, &target));
        }
    }

    #[test]
    fn gyro_reduced_fig10_rows() {
        let l = 0.3;
        let g = GyroAxes::parse("yz").unwrap();
        let a_lay = presets::GR_FIG10A.sensors(l).unwrap();
        let b_lay = presets::GR_FIG10B.sensors(l).unwrap();
        let both = presets::GR_FIG10.sensors(l).unwrap();
        let a = analyze(&a_lay, g).unwrap();
        assert!(a.axes[0].differential && !a.axes[0].algebraic && !a.kalman_filter);
        let b = analyze(&b_lay, g).unwrap();
        assert!(!b.axes[0].differential && b.axes[0].algebraic && !b.kalman_filter);
        assert_eq!(b.algebraic_rank(), 1);
        let c = analyze(&both, g).unwrap();
        assert!(c.kalman_filter);
    }

    fn random_layout(n: usize, seed: u64) -> Vec<Sensor> {
        let mut st = seed | 1;
        let mut u = || {
            st ^= st << 13;
            st ^= st >> 7;
            st ^= st << 17;
            ((st >> 11) as f64) / (1u64 << 53) as f64 - 0.5
        };
        (0..n)
            .map(|_| {
                let p = [u() * 0.2, u() * 0.2, u() * 0.2];
                let d = [u() + 0.6, u(), u()];
                s(p, d)
            })
            .collect()
    }

    proptest::proptest! {
        #[test]
        fn equations_of_random_layouts_are_identities_and_counts_match_the_null_basis(n in 3usize..80, seed in proptest::prelude::any::<u64>(), g in 0u8..4) {
            let gyro = GyroAxes::parse(["", "x", "yz", "z"][g as usize]).unwrap();
            let lay = random_layout(n, seed);
            let a = analyze(&lay, gyro).unwrap();
            // Every algebraic equation: a^T H has no linear part and the quadratic part b,
            // known wdot columns as stated.
            for e in &a.algebraic {
                let mut target = [0.0; N_VARIABLES];
                target[3..9].copy_from_slice(&e.quadratic_coefficients);
                for i in 0..3 {
                    target[i] = -e.known_coefficients[i];
                }
                proptest::prop_assert!(is_identity(&lay, &e.sensor_coefficients, &target), "{e:?}");
            }
            for d in &a.differential {
                let mut target = [0.0; N_VARIABLES];
                target[d.axis] = 1.0;
                for j in 0..6 {
                    target[3 + j] = -d.quadratic_coefficients[j];
                }
                for i in 0..3 {
                    target[i] -= d.known_coefficients[i];
                }
                proptest::prop_assert!(is_identity(&lay, &d.sensor_coefficients, &target), "{d:?}");
            }
            // The number of informative algebraic equations from the explicit basis N.
            let unknown_wdot = VariableSet(0b111 & !(gyro.bits() as u16));
            let eq = crate::equations::Equations::new(&lay, VariableSet(unknown_wdot.0 | (0b111 << 9)), None).unwrap();
            let informative: Vec<usize> = (0..6)
                .filter(|&j| !gyro.contains_index(QUADRATIC_AXES[j].0) || !gyro.contains_index(QUADRATIC_AXES[j].1))
                .collect();
            let ntcu = DMatrix::from_fn(eq.algebraic.nrows(), informative.len(), |r, j| eq.algebraic[(r, informative[j])]);
            let (rank, _) = row_space(&ntcu, eq.c.norm());
            proptest::prop_assert_eq!(rank, a.algebraic_rank());
        }
    }

    #[test]
    fn five_thousand_sensors_are_analysed() {
        // Linear in N: 5,000 sensors need a few N x 6 matrices.
        let lay = random_layout(5000, 3);
        let a = analyze(&lay, GyroAxes::NONE).unwrap();
        assert_eq!((a.differential.len(), a.algebraic_rank()), (3, 6));
        assert!(a.kalman_filter);
        for e in &a.algebraic {
            let mut target = [0.0; N_VARIABLES];
            target[3..9].copy_from_slice(&e.quadratic_coefficients);
            assert!(is_identity(&lay, &e.sensor_coefficients, &target));
        }
    }

    /// What of the outputs at `w` no `wdot` of the axes without a gyro and no `f` explain
    /// (a least-squares fit), with a gyro axis' `wdot` fixed at 0.
    fn unexplained(sensors: &[Sensor], gyro: GyroAxes, w: [f64; 3]) -> Vec<f64> {
        let cols: Vec<usize> = (0..3)
            .filter(|&i| !gyro.contains_index(i))
            .chain(9..12)
            .collect();
        let a = DMatrix::from_fn(sensors.len(), cols.len(), |k, c| {
            h_row(&sensors[k])[cols[c]]
        });
        let y = nalgebra::DVector::from_iterator(
            sensors.len(),
            sensors.iter().map(|k| {
                crate::model::output(k, &crate::model::variables(&w, &[0.0; 3], &[0.0; 3]))
            }),
        );
        let d = crate::svd::svd(&a).unwrap();
        let fit = &d.u * (d.u.transpose() * &y);
        (y - fit).iter().copied().collect()
    }

    /// Every reported image fits as well as `w`; every other sign pattern does not.
    fn check_images(sensors: &[Sensor], gyro: GyroAxes, images: &[Matrix3<f64>]) {
        let w = [1.3, -0.7, 2.1];
        let base = unexplained(sensors, gyro, w);
        let gap = |m: &Matrix3<f64>| -> f64 {
            let mw: [f64; 3] = (m * nalgebra::Vector3::from(w)).into();
            unexplained(sensors, gyro, mw)
                .iter()
                .zip(&base)
                .map(|(a, b)| (a - b).abs())
                .sum()
        };
        for m in images {
            assert!(gap(m) < 1e-9, "{m}");
        }
        for bits in 1..8u8 {
            let m = Matrix3::from_diagonal(&nalgebra::Vector3::from_fn(|i, _| {
                if bits & (1 << i) != 0 { -1.0 } else { 1.0 }
            }));
            let keeps_gyro = (0..3).all(|i| !gyro.contains_index(i) || m[(i, i)] > 0.0);
            if keeps_gyro && !images.contains(&m) {
                assert!(gap(&m) > 1e-6, "{m} fits but is not reported");
            }
        }
    }

    #[test]
    fn images_and_faults_of_fig6() {
        let lay = presets::SON2026_FIG6.sensors(0.5).unwrap();
        // Squares only: every sign pattern fits.
        let a = analyze(&lay, GyroAxes::NONE).unwrap();
        assert_eq!(a.images.len(), 7);
        check_images(&lay, GyroAxes::NONE, &a.images);
        assert!(a.plane.is_some_and(|p| !p.is_exact()));
        // rank H = 9 of 12: the three cross products are not seen.
        assert_eq!(a.null_directions.len(), 3);
        // With the rate known, a fault of channel k leaves the residual P e_k, P = I - A A^+
        // (A: the columns of wdot and f, full column rank here): N - rank A = 3 residuals.
        assert_eq!((a.faults.redundancy, a.snapshot_redundancy), (3, 0));
        let cols = [0, 1, 2, 9, 10, 11];
        let big_a = DMatrix::from_fn(9, 6, |k, c| h_row(&lay[k])[cols[c]]);
        let ata = (big_a.transpose() * &big_a).try_inverse().unwrap();
        let p = DMatrix::identity(9, 9) - &big_a * ata * big_a.transpose();
        // Isolable: detectable, and its residual direction is no other channel's.
        let unit = |k: usize| p.column(k) / p.column(k).norm();
        for k in 0..9 {
            let detectable = p.column(k).norm() > 1e-9;
            assert_eq!(a.faults.detectable[k], detectable, "channel {k}");
            let alone = detectable
                && (0..9).all(|j| {
                    j == k || p.column(j).norm() <= 1e-9 || unit(j).dot(&unit(k)).abs() < 1.0 - 1e-9
                });
            assert_eq!(a.faults.isolable[k], alone, "channel {k}");
        }
        for g in ["x", "yz", "xyz"] {
            let gyro = GyroAxes::parse(g).unwrap();
            let a = analyze(&lay, gyro).unwrap();
            check_images(&lay, gyro, &a.images);
        }
    }

    #[test]
    fn a_planar_array_has_its_mirror_and_null_directions() {
        // In the plane z = 0, directions in the plane and along z.
        let mut lay = Vec::new();
        for p in [
            [0.1, 0.0, 0.0],
            [0.0, 0.1, 0.0],
            [-0.1, 0.0, 0.0],
            [0.0, -0.1, 0.0],
            [0.0; 3],
        ] {
            for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
                lay.push(s(p, d));
            }
        }
        let a = analyze(&lay, GyroAxes::NONE).unwrap();
        assert!(
            a.plane
                .is_some_and(|p| p.is_exact() && p.normal == [0.0, 0.0, 1.0])
        );
        // Besides -I: the mirror (wx, wy, -wz) and its negative.
        assert_eq!(a.images.len(), 3);
        assert!(
            a.images
                .contains(&Matrix3::from_diagonal(&nalgebra::Vector3::new(
                    1.0, 1.0, -1.0
                )))
        );
        check_images(&lay, GyroAxes::NONE, &a.images);
        assert_eq!(a.null_directions.len(), 12 - a.rank);
        for v in &a.null_directions {
            let norm: f64 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!(norm >= 1.0);
            for k in &lay {
                let h = h_row(k);
                let hv: f64 = (0..N_VARIABLES).map(|j| h[j] * v[j]).sum();
                assert!(hv.abs() < 1e-9 * norm, "{hv}");
            }
        }
        // A triad and one on each axis at 10 cm: rank 12, nothing unseen, only -I.
        let edwan = presets::EDWAN2011.sensors(0.1).unwrap();
        let a = analyze(&edwan, GyroAxes::NONE).unwrap();
        assert_eq!(a.rank, 12);
        assert!(a.null_directions.is_empty());
        assert_eq!(a.images, alloc::vec![-Matrix3::identity()]);
    }
}
