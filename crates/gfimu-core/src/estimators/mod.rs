//! Snapshot estimators of the rate from one sample of the array at a time.
//!
//! **Least squares** ([`SnapshotLs`]). With gyros on the axes G the variables split into
//! unknowns `u` ([`crate::model::VariableSet::unknown_for`]) and knowns `k` (computed from the gyro rates, and
//! `wdot_G` from their derivative); the known columns move to the measured side:
//!
//! ```text
//! y = H_u u + H_k k + v      =>   u_hat = pinv(W H_u) W (y - H_k k)      (W = diag(1/sigma))
//! ```
//!
//! `pinv` is the Moore-Penrose inverse with the rank tolerance of Eq. (81),
//! `max(N, m) eps s_max`: the minimum-norm solution, so a variable the layout cannot separate
//! (Fig. 11b) gets the minimum-norm share and a zero column gets 0. Unweighted (`W = I`) this
//! is `pinv(H) y` of the paper's Table 4, whose error covariance is `sigma^2 pinv(H^T H)` (Eq. 76).
//!
//! **Algebraic recovery** ([`AlgebraicRecovery`]). `w` from the estimated quadratic terms by
//! [`crate::model::omega_from_quadratic`]: magnitudes from the squares, relative signs from the
//! cross products, the global sign from a prior (the previous estimate when tracking). Not a
//! least-squares estimate of `w`: the algebra of the quadratic terms of one.
//!
//! **Differential-only integration** ([`DifferentialIntegrator`]). Forward Euler on the
//! differential equations of [`crate::equations::Equations`] (Eqs. 25, 34-36):
//! `w_{k+1} = w_k + dt S (W y_k - C q(w_k) - K wdot_known)`. Noise integrates into a random walk
//! and the quadratic feedback makes errors grow: a baseline, not an estimator to use.
//!
//! Modules: `snapshot_ls` (the solver), `simd` (its batch kernel, with `std`), `algebraic`,
//! `differential`.

use crate::detail;
use crate::error::{Error, Result};
use crate::layout::{GyroAxes, Sensor};
use crate::model::QUADRATIC_AXES;

mod algebraic;
mod differential;
#[cfg(feature = "std")]
mod simd;
mod snapshot_ls;
#[cfg(test)]
mod tests;

pub use algebraic::{AlgebraicRecovery, Prior};
pub use differential::DifferentialIntegrator;
pub use snapshot_ls::SnapshotLs;

/// What a known (gyro) variable is computed from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum KnownFrom {
    /// `wdot_i` from the derivative of gyro axis i.
    GyroDot(usize),
    /// A product of two gyro rates (a square when equal).
    Gyro(usize, usize),
    /// A product of a gyro rate and a rate that is not measured: not computable per sample.
    Mixed,
}

fn known_from(var: usize, gyro: GyroAxes) -> KnownFrom {
    if var < 3 {
        return KnownFrom::GyroDot(var);
    }
    let (a, b) = QUADRATIC_AXES[var - 3];
    if gyro.contains_index(a) && gyro.contains_index(b) {
        KnownFrom::Gyro(a, b)
    } else {
        KnownFrom::Mixed
    }
}

fn check_sensors(sensors: &[Sensor]) -> Result<()> {
    if sensors.is_empty() {
        return Err(Error::InvalidGeometry {
            argument: "positions",
            reason: "a layout needs at least one sensor".into(),
        });
    }
    Ok(())
}

/// Number of samples in a row-major buffer of `width` columns.
fn rows(argument: &'static str, len: usize, width: usize) -> Result<usize> {
    if len % width != 0 {
        return Err(Error::InvalidGeometry {
            argument,
            reason: detail!("{len} values are not a whole number of rows of {width}"),
        });
    }
    Ok(len / width)
}

fn check_buffer(argument: &'static str, got: usize, n: usize, width: usize) -> Result<()> {
    crate::error::check_rows(n, &[(argument, got, width)])
}

/// The gyro rates (n x 3) the gyro axes `gyro` need (`None` without gyro axes).
fn gyro_rates(gyro: GyroAxes, n: usize, rates: Option<&[f64]>) -> Result<Option<&[f64]>> {
    if gyro.is_empty() {
        return Ok(None);
    }
    let g = rates.ok_or(Error::InvalidGeometry {
        argument: "gyro",
        reason: detail!("gyro_axes = {gyro:?} names gyros, so their rates (n, 3) are needed"),
    })?;
    check_buffer("gyro (n, 3)", g.len(), n, 3)?;
    Ok(Some(g))
}

/// The derivative of the gyro rates (n x 3) when given, checked; an error naming `reason` when
/// it is needed and missing.
fn gyro_dots<'a>(
    n: usize,
    dots: Option<&'a [f64]>,
    needed: bool,
    reason: &'static str,
) -> Result<Option<&'a [f64]>> {
    match dots {
        Some(d) => check_buffer("gyro_dot (n, 3)", d.len(), n, 3).map(|_| Some(d)),
        None if needed => Err(Error::InvalidGeometry {
            argument: "gyro_dot",
            reason: reason.into(),
        }),
        None => Ok(None),
    }
}

/// Gyro rates and their derivative as checked row-major (n x 3) buffers.
type GyroData<'a> = (Option<&'a [f64]>, Option<&'a [f64]>);
