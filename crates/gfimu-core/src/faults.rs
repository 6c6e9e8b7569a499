//! Fault detection and isolation: which accelerometer faults the redundancy of a layout shows.
//!
//! With the rate known (a filter's prediction), the whitened outputs are `y = A x + C q(w) + v`
//! with `x = [wdot_u; f]` free (Eqs. 1-2). A fault of size `b` on channel `k` adds `b e_k`; what
//! the outputs can show of it is its residual `b P e_k`, `P = I - A A^+` the projector onto the
//! left null space of `A` (the algebraic equations, Eqs. 13 and 37-39, are `N^T y` with
//! `P = N N^T`). Channel `k` is
//!
//! ```text
//! detectable  iff  P_kk > 0                              (its fault leaves a residual)
//! isolable    iff  |P_kj| < sqrt(P_kk P_jj) for all j != k   (no other fault looks the same)
//! ```
//!
//! and the redundancy is `N - rank A` (the number of algebraic equations). A snapshot that also
//! estimates the rate has `N - rank H` parity equations instead. The robust Kalman filter
//! ([`crate::ekf`]) excludes only isolable channels.
//!
//! ```
//! use gfimu_core::faults::fault_capability;
//! use gfimu_core::layout::{GyroAxes, Sensor};
//! // A triad at the origin and one on each axis at 10 cm: 12 channels, rank A = 6.
//! let mut s = Vec::new();
//! for p in [[0.0; 3], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]] {
//!     for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
//!         s.push(Sensor::new(p, d).unwrap());
//!     }
//! }
//! let f = fault_capability(&s, GyroAxes::NONE).unwrap();
//! assert_eq!(f.redundancy, 6);
//! assert!(f.detectable.iter().all(|&d| d));
//! ```

#[cfg(feature = "alloc")]
use alloc::vec::Vec;

#[cfg(feature = "alloc")]
use crate::equations::ProjectedEquations;
#[cfg(feature = "alloc")]
use crate::error::Result;
#[cfg(feature = "alloc")]
use crate::layout::{GyroAxes, Sensor};
#[cfg(feature = "alloc")]
use crate::model::VariableSet;

/// Residual share (`P_kk`) at or below which a channel's fault leaves no residual.
pub const DETECTABLE_TOL: f64 = 1e-9;

/// Relative margin by which two fault residuals must differ in direction to be told apart.
pub const ISOLATION_MARGIN: f64 = 1e-6;

/// Channel count above which `isolable_channels` skips the pairwise check (quadratic in N)
/// and calls every detectable channel isolable.
#[cfg(feature = "alloc")]
pub const ISOLATION_CHECK_LIMIT: usize = 4096;

#[cfg(feature = "alloc")]
/// What the redundancy of a layout shows of single-channel faults (see the module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FaultCapability {
    /// `N - rank A`: independent residuals with the rate known.
    pub redundancy: usize,
    /// Per channel: a fault leaves a residual.
    pub detectable: Vec<bool>,
    /// Per channel: a fault can be told from a fault of any other channel.
    pub isolable: Vec<bool>,
}

#[cfg(feature = "alloc")]
/// Isolable channels from the hat matrix `A A^+` of the whitened outputs, given entry by entry
/// (`hat(k, j)`; `P = I - hat`).
pub fn isolable_channels(n: usize, hat: impl Fn(usize, usize) -> f64) -> Vec<bool> {
    let diag: Vec<f64> = (0..n).map(|k| 1.0 - hat(k, k)).collect();
    (0..n)
        .map(|k| {
            if diag[k] <= DETECTABLE_TOL {
                return false;
            }
            if n > ISOLATION_CHECK_LIMIT {
                return true;
            }
            (0..n).filter(|&j| j != k).all(|j| {
                let pkj = -hat(k, j);
                pkj.abs() < (1.0 - ISOLATION_MARGIN) * crate::math::sqrt(diag[k] * diag[j].max(0.0))
            })
        })
        .collect()
}

#[cfg(feature = "alloc")]
/// The fault capability of `sensors` with gyros on `gyro` (equal noise on every channel).
///
/// # Errors
/// As [`ProjectedEquations::new`].
pub fn fault_capability(sensors: &[Sensor], gyro: GyroAxes) -> Result<FaultCapability> {
    let eq = ProjectedEquations::new(sensors, VariableSet::linear_unknowns(gyro), None)?;
    Ok(fault_capability_of(&eq))
}

#[cfg(feature = "alloc")]
/// The fault capability of the equations `eq` (their `A` and its pseudo-inverse, with the
/// linear unknowns of the rate known: [`VariableSet::linear_unknowns`]).
pub fn fault_capability_of(eq: &ProjectedEquations) -> FaultCapability {
    let n = eq.a.nrows();
    let hat = |k: usize, j: usize| -> f64 {
        (0..eq.a.ncols())
            .map(|c| eq.a[(k, c)] * eq.a_pinv[(c, j)])
            .sum()
    };
    let detectable = (0..n).map(|k| 1.0 - hat(k, k) > DETECTABLE_TOL).collect();
    FaultCapability {
        redundancy: n - eq.a_rank,
        detectable,
        isolable: isolable_channels(n, hat),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triads(points: &[[f64; 3]]) -> Vec<Sensor> {
        let mut s = Vec::new();
        for &p in points {
            for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
                s.push(Sensor::new(p, d).unwrap());
            }
        }
        s
    }

    #[test]
    fn matches_the_projector_computed_directly() {
        let s = triads(&[
            [0.0; 3],
            [0.1, 0.0, 0.0],
            [0.0, 0.1, 0.0],
            [0.0, 0.0, 0.1],
            [0.05, 0.05, 0.0],
        ]);
        let p = crate::reference::residual_projector(&s);
        let f = fault_capability(&s, GyroAxes::NONE).unwrap();
        assert_eq!(f.redundancy, s.len() - 6);
        for k in 0..s.len() {
            assert_eq!(f.detectable[k], p[(k, k)] > DETECTABLE_TOL);
            let parallel = (0..s.len()).filter(|&j| j != k).any(|j| {
                p[(k, j)].abs() >= (1.0 - ISOLATION_MARGIN) * (p[(k, k)] * p[(j, j)]).sqrt()
            });
            assert_eq!(f.isolable[k], f.detectable[k] && !parallel, "channel {k}");
        }
    }

    #[test]
    fn one_redundant_equation_detects_but_cannot_isolate() {
        // A triad and three tangential channels (rank A = 6, no redundancy) detect nothing.
        let mut s = triads(&[[0.0; 3]]);
        for (p, d) in [
            ([0.1, 0.0, 0.0], [0.0, 1.0, 0.0]),
            ([0.0, 0.1, 0.0], [0.0, 0.0, 1.0]),
            ([0.0, 0.0, 0.1], [1.0, 0.0, 0.0]),
        ] {
            s.push(Sensor::new(p, d).unwrap());
        }
        let f = fault_capability(&s, GyroAxes::NONE).unwrap();
        assert_eq!(f.redundancy, 0);
        assert!(f.detectable.iter().all(|&d| !d));
        // One more channel: a single residual, so every fault looks like every other one.
        s.push(Sensor::new([0.0, 0.1, 0.0], [1.0, 0.0, 0.0]).unwrap());
        let f = fault_capability(&s, GyroAxes::NONE).unwrap();
        assert_eq!(f.redundancy, 1);
        assert!(f.detectable.iter().filter(|&&d| d).count() >= 2);
        assert!(f.isolable.iter().all(|&i| !i));
    }
}
