//! Gyro channels as information about the rate.
//!
//! Gyro channel `j` (unit direction `g_j`, noise `sigma_j` rad/s per sample) reads
//! `z_j = g_j . w + e_j`. The usable channels of a sample (finite, and inside the range:
//! `|z_j| < range_j`, a saturated gyro says nothing) give the information
//! `L = sum g_j g_j^T / sigma_j^2` and `L w_g = sum g_j z_j / sigma_j^2` about `w`; axes that
//! every usable channel misses stay unknown (`L` singular there), which is what a saturated
//! axis needs: the accelerometers carry it. A saturated channel (`|z_j| >= range_j`, finite)
//! still says on which side of its range the rate is, `sign(z_j) g_j . w >= range_j`: a
//! one-sided bound ([`super::update::Saturated`]).

use nalgebra::{Matrix3, Vector3, Vector6};

use super::update::{GyroInformation, Saturated};
use crate::detail;
use crate::error::{Error, Result};

/// Values per gyro channel: unit direction (3), `1/sigma^2`, range.
pub const GYRO_LEN: usize = 5;

/// One gyro channel's row: `[g (3), 1/sigma^2, range]`.
///
/// # Errors
/// [`Error::InvalidGeometry`] for a zero or non-finite direction, [`Error::OutOfRange`] for a
/// noise outside `[1e-100, 1e100]` rad/s or a range that is not positive.
pub fn gyro_row(direction: &[f64; 3], sigma: f64, range: f64) -> Result<[f64; GYRO_LEN]> {
    let d = Vector3::from(*direction);
    let norm = d.norm();
    if !(norm.is_finite() && norm > 1e-9) {
        return Err(Error::InvalidGeometry {
            argument: "gyro_directions",
            reason: detail!("a gyro channel needs a finite, non-zero direction"),
        });
    }
    crate::layout::check_sigma(sigma, &crate::layout::SigmaRule::TRACKER_GYRO)?;
    if range.is_nan() || range <= 0.0 {
        return Err(Error::OutOfRange {
            argument: "gyro_range",
            requirement: "positive (rad/s; inf for unlimited)",
            value: range,
        });
    }
    let d = d / norm;
    Ok([d.x, d.y, d.z, 1.0 / (sigma * sigma), range])
}

/// The information of one sample `z` (one reading per channel of `rows`, [`gyro_row`] after
/// [`gyro_row`]), and how many channels it used (read inside their range).
pub fn gyro_information(rows: &[f64], z: &[f64]) -> (GyroInformation, usize) {
    let mut l = Matrix3::<f64>::zeros();
    let mut b = Vector3::<f64>::zeros();
    let mut saturated = Saturated::NONE;
    let mut used = 0;
    for (row, &v) in rows.chunks_exact(GYRO_LEN).zip(z) {
        if !v.is_finite() {
            continue;
        }
        if v.abs() >= row[4] {
            let s = v.signum();
            let e = Vector6::new(s * row[0], s * row[1], s * row[2], 0.0, 0.0, 0.0);
            saturated.push(&e, row[3], row[4]);
            continue;
        }
        used += 1;
        let g = Vector3::new(row[0], row[1], row[2]);
        l += g * g.transpose() * row[3];
        b += g * (v * row[3]);
    }
    (
        GyroInformation {
            information: l,
            weighted: b,
            saturated,
        },
        used,
    )
}
