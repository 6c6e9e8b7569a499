//! Calibration of an accelerometer array (and its gyroscopes) from a recording.
//!
//! The measurement model of one recording, per accelerometer channel `j` (position group
//! `p(j)`) and gyro channel `i` (delay group `q(i)`):
//!
//! ```text
//! at rest, orientation m:   ybar_mj = k_j . f_m + b_j,        |f_m| = gravity
//!                           ybar_mi = b^g_i                   (Earth rate neglected)
//! in motion, sample n:      y_nj = k_j . (s_n + a_n x r_p + w_n x (w_n x r_p)) + b_j
//!                           y_ni = k^g_i . (w_n - tau_q a_n) + b^g_i
//! ```
//!
//! `k_j = gain_j d_j` is the sensing vector (gain times unit direction, misalignment included),
//! `b_j` the bias, `r_p` the position; `w_n, a_n = wdot_n, s_n` are the angular rate, angular
//! acceleration and specific force at the origin of sample n; `tau_q` is the delay of the gyro
//! stream behind the accelerometers (first order in `tau`). Every noise is white and Gaussian;
//! a non-finite or saturated sample is missing.
//!
//! Modules:
//! - [`array_model`]: the model of one channel and its Jacobians;
//! - [`static_intervals`]: automatic detection of the intervals at rest;
//! - [`static_positions`]: interval statistics, the gravity vector of an orientation and the
//!   multi-position calibration that starts the joint fit;
//! - [`gauge`]: the rotation, origin and scale the data cannot fix, and how they are fixed;
//! - [`fisher`]: covariance of the board parameters from the Fisher information, with the gauge
//!   constraints, and the parameters that are not identifiable;
//! - [`self_calibration`]: the joint maximum-likelihood fit of board parameters and motion
//!   (Carlsson, Skog & Jaldén, "Self-Calibration of Inertial Sensor Arrays", IEEE Sensors J.
//!   21(6), 2021), by Levenberg-Marquardt with the motion eliminated per sample (Schur
//!   complement).

pub mod array_model;
pub mod fisher;
pub mod gauge;
pub mod self_calibration;
pub mod static_intervals;
pub mod static_positions;

/// A 3-vector.
pub type Vec3 = nalgebra::Vector3<f64>;

#[inline]
pub(crate) fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}
