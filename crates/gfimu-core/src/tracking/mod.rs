//! Angular rate of a recorded accelerometer array: a Kalman filter of the rate and its
//! derivative over all channels, its smoother, and snapshot maximum likelihood, with gyros
//! fused where they read and ignored where they saturate.
//!
//! The paper's filter ([`crate::ekf`]) takes the angular acceleration from the tangential
//! accelerometers of each sample and integrates it; that needs a sample rate at which the
//! motion is smooth from one sample to the next. Real boards (a hand-held array at 62.5 Hz, say)
//! move too fast for that, and their channels are noisier in motion than at rest. This module
//! keeps `[w; wdot]` in the state, uses every channel of a sample as a measurement with the
//! specific force and the instantaneous angular acceleration as nuisance unknowns, lets the
//! noise follow the motion, and iterates the update to convergence (Gauss-Newton), so that the
//! quadratic measurement is linearised at the posterior, not at the prior.
//!
//! - [`model`]: the channels, and the sufficient statistics that make a Gauss-Newton step `O(1)`
//!   after one pass over the sample.
//! - `profile`: one sample's cost with the nuisance eliminated, a quadratic form in the
//!   products of the rate and the angular acceleration.
//! - [`update`]: the Gauss-Newton update with the nuisance eliminated.
//! - [`filter`]: the causal tracker ([`RateTracker`]) and the snapshot solution.
//! - [`gyro`]: gyro channels as information about `w`.
//! - `age` (with `alloc`): channels sampled before the record time (each chip on its own
//!   clock): the measurement model with every clock's sample age.
//! - `series` (with `alloc`): whole recordings, the smoother, and ML with the sign carried.
//! - `images` (with `alloc`): the image of the rate (`-w`, a planar array's mirror) chosen
//!   over a window, causally at a fixed delay or over the whole record.
//!
//! ## Example
//! ```
//! # #[cfg(feature = "alloc")] {
//! use gfimu_core::tracking::{NoiseModel, RateTracker, TrackerOptions, TrackingModel, GyroInformation};
//! // Eight triads on the corners of a 2 cm cube, 0.04 m/s^2 noise.
//! let mut pos = vec![];
//! let mut dir = vec![];
//! for c in 0..8 {
//!     let p = [0.01 * if c & 1 == 0 { -1.0 } else { 1.0 }, 0.01 * if c & 2 == 0 { -1.0 } else { 1.0 },
//!              0.01 * if c & 4 == 0 { -1.0 } else { 1.0 }];
//!     for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
//!         pos.push(p);
//!         dir.push(d);
//!     }
//! }
//! let model = TrackingModel::new(&pos, &dir, &[0.04; 24])?;
//! let w = [2.0f64, -3.0, 4.0];
//! let y: Vec<f64> = pos.iter().zip(&dir).map(|(r, d)| {
//!     // d . (w x (w x r)) + d . (0, 0, -9.81)
//!     let wr = w[0] * r[0] + w[1] * r[1] + w[2] * r[2];
//!     let w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
//!     (0..3).map(|i| d[i] * (w[i] * wr - w2 * r[i])).sum::<f64>() - 9.81 * d[2]
//! }).collect();
//! let options = TrackerOptions { fs: 100.0, jerk_psd: 1e3, rate_noise: 0.1, wdot_noise: 10.0,
//!     noise: NoiseModel::Static, iterations: 5 };
//! let mut p0 = [[0.0; 6]; 6];
//! for i in 0..6 { p0[i][i] = 1.0; }
//! let mut tracker = RateTracker::new(model, options, [2.5, -2.5, 3.5, 0.0, 0.0, 0.0], p0)?;
//! let mut last = None;
//! for _ in 0..50 {
//!     last = Some(tracker.step(&y, &GyroInformation::NONE)?);
//! }
//! let x = last.unwrap().posterior;
//! assert!((0..3).all(|i| (x[i] - w[i]).abs() < 1e-6));
//! # }
//! # Ok::<(), gfimu_core::Error>(())
//! ```

#[cfg(feature = "alloc")]
pub mod age;
pub mod filter;
pub mod gyro;
#[cfg(feature = "alloc")]
pub mod images;
pub mod model;
pub(crate) mod profile;
#[cfg(feature = "alloc")]
pub mod series;
pub mod update;

pub use filter::{NoiseModel, RateTracker, TrackReport, TrackerOptions, snapshot, track_flags};
pub use gyro::{GYRO_LEN, gyro_information, gyro_row};
pub use model::{CHANNEL_LEN, TrackingModel, channel_row};
pub use update::{GyroInformation, MAX_SATURATED, Saturated};

#[cfg(all(test, feature = "alloc"))]
mod age_tests;
#[cfg(all(test, feature = "alloc"))]
mod tests;
