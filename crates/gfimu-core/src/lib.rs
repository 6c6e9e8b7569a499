//! # gfimu-core
//!
//! Numerics for **gyro-free and gyro-reduced inertial measurement units** (GF-IMU, GR-IMU):
//! arrays of single-axis accelerometers that measure the rotation of a rigid body where a
//! gyroscope cannot. It implements Son, Han & Hwang, "Accelerometer Placement of the GF-IMU and
//! GR-IMU for Six-Degree-of-Freedom Motion Estimation and Performance Evaluation", JPNT 15(2),
//! 2026 (equation numbers in the docs refer to it; [`equations_map`] lists where each is
//! implemented and tested, and the paper's typos).
//!
//! ## Frames, units, symbols
//! - Body frame b, origin at the reference point (centre of gravity). SI units: m, s, m/s^2,
//!   rad/s, rad/s^2.
//! - A sensor is a position `r` (m) and a unit sensitive direction `d`; it measures
//!   `y = d . (f + wdot x r + w x (w x r))` (Eqs. 1-2).
//! - The 12 unknowns, in this order everywhere ([`model::VARIABLE_NAMES`]): `wdot_x, wdot_y,
//!   wdot_z` (rad/s^2), `wy_wz, wx_wz, wx_wy`, `wx2, wy2, wz2` (rad^2/s^2), `f_x, f_y, f_z` (m/s^2).
//! - Gyro axes ([`layout::GyroAxes`]) name the axes a GR-IMU measures with gyroscopes.
//!
//! ## Modules
//! - [`layout`]: validated sensors, layouts, gyro-axis sets, per-sensor noise.
//! - [`presets`]: the layouts of the paper's figures and of the literature it reviews.
//! - [`model`]: rows of H (N x 12) and Hanson's J (N x 6).
//! - [`indices`]: the DOPs, condition number, rank and identifiability (Section 4).
//! - `equations` (with `alloc`): differential and algebraic equations (Section 2).
//! - `analysis` (with `alloc`): what a layout can estimate, per axis (Sections 2.1-2.3).
//! - `ambiguity` (with `alloc`): the rates one sample cannot tell apart (`-w`, sign patterns,
//!   the mirror of a planar array).
//! - [`faults`]: which single-channel faults the redundancy detects and isolates (the analysis
//!   with `alloc`; its tolerances, which the filter's isolation uses, without).
//! - [`crb`]: Cramér-Rao bound of snapshot estimates of `(w, wdot, f)`.
//! - `ml` (with `alloc`): Gauss-Newton maximum-likelihood snapshot estimator.
//! - `design` (with `alloc`): rule-based placement, scoring, optimiser, sweep generators.
//! - [`ekf`] (`ekf32` in `f32` with the `f32` feature): the paper's differential-algebraic Kalman filter of the angular rate (Section 2.3:
//!   the differential equations predict, the algebraic ones update; `DifferentialAlgebraicEkf` in
//!   Python) and its steady-state index.
//! - `calibration` (with `std`): recordings of real arrays: intervals at rest, multi-position
//!   and dynamic self-calibration of gains, directions, biases, positions and gyros, with Fisher
//!   standard deviations.
//! - [`nav`]: strapdown integration of rates and specific force into attitude, velocity, position.
//! - [`interrupt`]: the check by which long computations can be stopped (Ctrl-C).
//! - [`linalg`]: fixed-size kernels behind the indices (no allocation).
//! - `sim` (with `alloc`): trajectories, sensor error models (the RBA-500 of Table 3 among them)
//!   and the seeded sample loop.
//! - `svd` (with `alloc`): SVD and left null space of small dense matrices (N x m) by one-sided
//!   Jacobi ([`linalg::jacobi_svd`]); its docs say why not nalgebra's.
//! - `timing` (with `std`): when each chip of an array samples (its own clock): the sawtooth
//!   age model, its fit from gyros and its tracking from accelerometers.
//! - [`tracking`]: the rate of a recorded array: the rate-and-derivative tracker (a Kalman filter
//!   of `[w; wdot]` over every channel, `estimate_rate(rec, "tracker")` in Python; another filter
//!   than [`ekf`]'s), its smoother, snapshot ML, gyros fused where they read.
//! - `estimators` (with `alloc`): snapshot least squares, algebraic recovery of w,
//!   differential-only integration.
//!
//! ## Features
//! - `std` (default): implies `alloc`.
//! - `alloc`: owned `layout::Layout`, N x 12 matrices, batch evaluation.
//! - `f32`: `ekf32`, the Kalman-filter step of [`ekf`] in single precision (for an FPU without
//!   double precision, e.g. a Cortex-M4F); the host and the bindings use the `f64` one.
//! - Without default features the crate is `#![no_std]` and allocation-free (float math from
//!   libm): layouts, H and J, the indices, the Cramér-Rao bound, strapdown navigation and the
//!   Kalman-filter step (with a model built elsewhere and embedded, see [`ekf`]).
//!
//! ## Example
//! ```
//! use gfimu_core::{indices::indices, layout::{GyroAxes, Sensor}};
//! let l = 0.05; // m
//! let mut sensors = vec![];
//! for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
//!     sensors.push(Sensor::new([0.0; 3], d)?); // the origin triad
//! }
//! for (p, d) in [([l, 0.0, 0.0], [0.0, 1.0, 0.0]), ([0.0, l, 0.0], [0.0, 0.0, 1.0]), ([0.0, 0.0, l], [1.0, 0.0, 0.0])] {
//!     sensors.push(Sensor::new(p, d)?); // three tangential accelerometers (Fig. 5)
//! }
//! let ix = indices(&sensors, GyroAxes::NONE)?;
//! assert_eq!(ix.rank, 6);
//! // Each tangential sensor sees wdot_i + (a cross product) together: only f is identifiable.
//! assert_eq!(ix.identifiable.iter().collect::<Vec<_>>(), [9, 10, 11]);
//! # Ok::<(), gfimu_core::Error>(())
//! ```
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(feature = "alloc")]
extern crate alloc;

// The README's example runs as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

#[cfg(feature = "alloc")]
pub mod ambiguity;
#[cfg(feature = "alloc")]
pub mod analysis;
#[cfg(feature = "std")]
pub mod calibration;
pub mod crb;
#[cfg(feature = "alloc")]
pub mod design;
pub mod ekf;
// The files of `ekf`, compiled a second time with `Real = f32`.
#[cfg(any(test, feature = "f32"))]
#[allow(clippy::duplicate_mod)]
#[path = "ekf/single_precision.rs"]
pub mod ekf32;
#[cfg(feature = "alloc")]
pub mod equations;
#[doc = include_str!("equations_map.md")]
pub mod equations_map {}
pub mod error;
#[cfg(feature = "alloc")]
pub mod estimators;
pub mod faults;
pub mod indices;
pub mod interrupt;
pub mod layout;
pub mod linalg;
mod math;
#[cfg(feature = "alloc")]
pub mod ml;
pub mod model;
pub mod nav;
pub mod presets;
#[cfg(test)]
mod reference;
#[cfg(feature = "alloc")]
pub mod sim;
mod simd;
#[cfg(feature = "alloc")]
pub mod svd;
#[cfg(feature = "std")]
pub mod timing;
pub mod tracking;

/// The snapshot estimators under their former name (not all of them least squares).
#[cfg(feature = "alloc")]
#[deprecated(note = "use `gfimu_core::estimators`")]
pub mod ls {
    pub use crate::estimators::{AlgebraicRecovery, DifferentialIntegrator, Prior, SnapshotLs};
}

pub use error::{Error, Result};
