//! Placement indices (Section 4): DOPs and condition numbers of H (and of Hanson's J).
//!
//! For the columns of H that are unknown (all 12 for a GF-IMU, fewer with gyros:
//! [`VariableSet::unknown_for`]):
//!
//! ```text
//! P        = pinv(H^T H)                                  (Eq. 76, Moore-Penrose)
//! wdot_dop = sqrt(P_00 + P_11 + P_22)                     (Eq. 77; 78-80 likewise for the
//! cond     = s_max / s_min over the min(N, m) singular    other groups; Eqs. 82-84 for GR-IMU)
//!            values of H, inf if s_min <= max(N, m) eps s_max   (Eq. 81)
//! ```
//!
//! A variable whose column of H is zero gets variance 0 and is not identifiable; a DOP whose
//! group has no unknown variable (GR-IMU) is `None`. Hanson's indices are the same computation
//! on the columns of J (`wdot` and `f`).
//!
//! Numerics (the paths of the private `paths` module): a Cholesky fast path on the
//! column-equilibrated Gram matrix when that is well conditioned (relative error below about
//! 2e-8, see [`FAST_PATH_MAX_SCALED_COND`]), a Givens-QR path for tall blocks too
//! ill-conditioned for it, a path on `H H^T` for wide blocks, otherwise an SVD of H (Givens QR,
//! then one-sided Jacobi); see [`crate::linalg`].

// Index loops over small fixed-size buffers read more clearly than iterator chains here.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::layout::{GyroAxes, Sensor};
use crate::linalg::{MAX_DIM, Square, ZERO};
use crate::math::sqrt;
use crate::model::{Group, N_VARIABLES, VariableSet, h_row};
use paths::{exact_path, fast_path_tall, fast_path_wide, qr_path_tall};

/// Largest bound on the condition number of the column-equilibrated `H^T H` for which the
/// Gram (Cholesky) path is used: its results then have a relative error below about
/// `1e8 eps = 2e-8`. Beyond it an SVD of H is used.
pub const FAST_PATH_MAX_SCALED_COND: f64 = 1e8;

/// Relative accuracy asked of the smallest eigenvalue of `H^T H` when it is taken from the
/// tridiagonalisation of `H^T H` itself (else it comes from the largest eigenvalue of the inverse).
const SMALLEST_EIGENVALUE_REL_TOL: f64 = 1e-7;

/// A variable counts as identifiable when at least this fraction of its unit vector lies in the
/// row space of H (1 minus the tolerance).
pub const IDENTIFIABLE_TOL: f64 = 1e-8;

/// Indices of a layout for the extended model (all 12 variables or the GR-IMU reduction).
#[derive(Debug, Clone, PartialEq)]
pub struct Indices {
    /// The variables that are unknown (estimated from the accelerometers).
    pub unknowns: VariableSet,
    /// `sqrt(sum var(wdot_i))` over unknown `wdot_i` (Eqs. 77, 82); `None` if none is unknown.
    pub wdot_dop: Option<f64>,
    /// Cross-product group `omega_SQ1` (Eqs. 78, 83).
    pub sq1_dop: Option<f64>,
    /// Squares group `omega_SQ2` (Eqs. 79, 84).
    pub sq2_dop: Option<f64>,
    /// Specific force at the origin (Eq. 80). Always present.
    pub f_dop: f64,
    /// Condition number of H over its unknown columns (Eq. 81); `inf` when rank deficient.
    pub cond: f64,
    /// Numerical rank of H over its unknown columns.
    pub rank: usize,
    /// The unknown variables whose value the layout determines (row space of H).
    pub identifiable: VariableSet,
    /// `pinv(H^T H)` for unit accelerometer noise, indexed by the 12 variables; rows and
    /// columns of known (gyro) variables are zero.
    pub covariance: [[f64; N_VARIABLES]; N_VARIABLES],
}

impl Indices {
    /// The DOP of a group, `None` if the group has no unknown variable.
    pub fn dop(&self, group: Group) -> Option<f64> {
        match group {
            Group::AngularAcceleration => self.wdot_dop,
            Group::CrossProducts => self.sq1_dop,
            Group::Squares => self.sq2_dop,
            Group::SpecificForce => Some(self.f_dop),
        }
    }

    /// Standard deviation of variable `i` for unit accelerometer noise (0 for known ones).
    pub fn std(&self, i: usize) -> f64 {
        sqrt(self.covariance[i][i].max(0.0))
    }

    /// The total DOP `sqrt(trace P)` over the unknown variables.
    pub fn gdop(&self) -> f64 {
        sqrt(
            self.unknowns
                .iter()
                .map(|i| self.covariance[i][i].max(0.0))
                .sum::<f64>(),
        )
    }
}

/// Hanson's indices on J = [ (r x d)^T , d^T ] (Eqs. 71-72, Hanson 2005).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HansonIndices {
    /// `sqrt(trace)` of the `wdot` block of `pinv(J^T J)`.
    pub wdot_dop: f64,
    /// `sqrt(trace)` of the `f` block.
    pub f_dop: f64,
    /// Condition number of J; `inf` when rank deficient.
    pub cond: f64,
    /// Numerical rank of J.
    pub rank: usize,
}

/// What the column-subset computation yields.
#[derive(Debug, Clone)]
struct ColumnStats {
    cov: Square,
    cond: f64,
    rank: usize,
    identifiable: VariableSet,
}

/// The extended indices of a layout with gyroscopes on `gyro` (empty for a GF-IMU).
///
/// ```
/// use gfimu_core::{indices::indices, layout::GyroAxes, presets};
/// // Padgaonkar et al. (1975) with the origin triad, l = 1 m: Table 2, row c.
/// let s = presets::PADGAONKAR1975.sensors(1.0).unwrap();
/// let ix = indices(&s, GyroAxes::NONE).unwrap();
/// assert!((ix.wdot_dop.unwrap() - 3f64.sqrt()).abs() < 1e-12);
/// assert_eq!(ix.sq2_dop, Some(0.0));
/// assert_eq!((ix.rank, format!("{:.2}", ix.cond)), (9, "3.23".into()));
/// ```
///
/// # Errors
/// [`Error::InvalidGeometry`] for an empty layout; [`Error::NoConvergence`] only for numerically
/// pathological input (validated sensors never cause it in practice).
pub fn indices(sensors: &[Sensor], gyro: GyroAxes) -> Result<Indices> {
    let unknowns = VariableSet::unknown_for(gyro);
    let stats = dispatch_column_stats(sensors, unknowns)?;
    let group_dop = |g: Group| {
        let cols = g.columns().and(unknowns);
        (cols.count() > 0).then(|| sqrt(cols.iter().map(|i| stats.cov[i][i].max(0.0)).sum::<f64>()))
    };
    let mut covariance = [[0.0; N_VARIABLES]; N_VARIABLES];
    for (dst, src) in covariance.iter_mut().zip(stats.cov.iter()) {
        dst.copy_from_slice(&src[..N_VARIABLES]);
    }
    Ok(Indices {
        unknowns,
        wdot_dop: group_dop(Group::AngularAcceleration),
        sq1_dop: group_dop(Group::CrossProducts),
        sq2_dop: group_dop(Group::Squares),
        f_dop: group_dop(Group::SpecificForce).unwrap_or(0.0),
        cond: stats.cond,
        rank: stats.rank,
        identifiable: stats.identifiable,
        covariance,
    })
}

/// Hanson's indices of a layout (J only: the quadratic terms are ignored, as in Hanson 2005).
///
/// # Errors
/// As [`indices`].
pub fn hanson_indices(sensors: &[Sensor]) -> Result<HansonIndices> {
    let stats = dispatch_column_stats(sensors, VariableSet::LINEAR)?;
    let trace = |g: Group| {
        sqrt(
            g.columns()
                .iter()
                .map(|i| stats.cov[i][i].max(0.0))
                .sum::<f64>(),
        )
    };
    Ok(HansonIndices {
        wdot_dop: trace(Group::AngularAcceleration),
        f_dop: trace(Group::SpecificForce),
        cond: stats.cond,
        rank: stats.rank,
    })
}

/// [`column_stats`] compiled for the widest SIMD instruction set of the CPU it runs on
/// ([`crate::simd::widest`]: AVX2 on most x86-64 machines), so that the fixed-size kernels of
/// [`crate::linalg`], inlined into it, are vectorised four-wide.
fn dispatch_column_stats(sensors: &[Sensor], columns: VariableSet) -> Result<ColumnStats> {
    crate::simd::widest(
        #[inline(always)]
        || column_stats(sensors, columns),
    )
}

/// pinv of the Gram matrix, condition number, rank and identifiability of the sub-matrix of H
/// made of the columns in `columns`; results indexed by the 12 variables.
#[inline(always)]
fn column_stats(sensors: &[Sensor], columns: VariableSet) -> Result<ColumnStats> {
    let n = sensors.len();
    if n == 0 {
        return Err(Error::InvalidGeometry {
            argument: "positions",
            reason: "a layout needs at least one sensor".into(),
        });
    }
    let mut sel = [0usize; MAX_DIM];
    let m = columns.iter().fold(0, |k, c| {
        sel[k] = c;
        k + 1
    });
    let mut stats = ColumnStats {
        cov: ZERO,
        cond: f64::INFINITY,
        rank: 0,
        identifiable: VariableSet(0),
    };
    if m == 0 {
        return Ok(stats);
    }

    // One pass: the Gram matrix of the selected columns, as rank-one updates of whole 12-wide
    // rows (the unused columns of `hs` are zero), which vectorise.
    let mut gram = ZERO;
    for s in sensors {
        let h = h_row(s);
        let mut hs = [0.0; MAX_DIM];
        for a in 0..m {
            hs[a] = h[sel[a]];
        }
        for (row, &ha) in gram[..m].iter_mut().zip(&hs) {
            for (g, hb) in row.iter_mut().zip(&hs) {
                *g += ha * hb;
            }
        }
    }
    if gram.iter().flatten().any(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            argument: "H^T H",
            detail: "the layout's coordinates overflow; rescale them".into(),
        });
    }

    // Zero columns: variance 0, not identifiable, no part in the rank (what Table 2 shows).
    let tol_factor = n.max(m) as f64 * f64::EPSILON;
    let max_norm = sqrt((0..m).map(|a| gram[a][a]).fold(0.0, f64::max));
    let mut nz = [0usize; MAX_DIM]; // positions (within `sel`) of the non-zero columns
    let mut mnz = 0;
    for a in 0..m {
        if sqrt(gram[a][a]) > tol_factor * max_norm {
            nz[mnz] = a;
            mnz += 1;
        }
    }
    if mnz == 0 {
        return Ok(stats);
    }
    let mut g = ZERO;
    for i in 0..mnz {
        for j in i..mnz {
            let v = gram[nz[i]][nz[j]];
            g[i][j] = v;
            g[j][i] = v;
        }
    }
    // H (N x m) has min(N, m) singular values; its non-zero part min(N, mnz). Any surplus is 0.
    let surplus_zero = n.min(m) > n.min(mnz);

    let fast = if n >= mnz {
        fast_path_tall(&g, mnz, surplus_zero, &sel, &nz, &mut stats)
            || qr_path_tall(
                sensors,
                &g,
                mnz,
                surplus_zero,
                tol_factor,
                &sel,
                &nz,
                &mut stats,
            )
    } else {
        fast_path_wide(sensors, mnz, &sel, &nz, &mut stats)
    };
    if !fast {
        exact_path(
            sensors,
            mnz,
            surplus_zero,
            tol_factor,
            &sel,
            &nz,
            &mut stats,
        )?;
    }
    Ok(stats)
}

#[cfg(feature = "alloc")]
mod batch;
mod paths;
#[cfg(test)]
mod tests;

#[cfg(feature = "alloc")]
pub(crate) use batch::batch_sensors;
#[cfg(feature = "alloc")]
pub use batch::{BatchSink, indices_batch, indices_batch_with};
