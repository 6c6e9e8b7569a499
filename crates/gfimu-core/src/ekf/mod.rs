//! Extended Kalman filter for the angular rate of a GF-IMU or GR-IMU (the paper's Section
//! 2.3).
//!
//! ## Model
//! Whiten the outputs (`y_k / sigma_k`) and split H into the linear unknowns
//! `A = [J_wdot | J_f]` and the quadratic columns `C`, so that `y = A [wdot; f] + C q(w) + v`
//! with `q(w) = [wy wz, wx wz, wx wy, wx^2, wy^2, wz^2]` and `v` white with unit covariance
//! (see `crate::equations`). With `S` the `wdot` rows of `pinv(A)` and `N` an orthonormal
//! basis of the left null space of `A`:
//!
//! - **process** (the differential equations, Eqs. 25, 34-36, 55-57, 69):
//!   `wdot = S (y - C q(w))`, integrated over one sample (see [`Integration`]), process noise
//!   `Q = q_scale dt^2 S S^T` (the accelerometer noise that passes through `S`);
//! - **measurement** (the algebraic equations, Eqs. 27, 37-39, 58-63, 70):
//!   `z = N^T y = N^T C q(w) + N^T v`, covariance `I`, `dof = N - rank A` equations.
//!
//! `N^T A = 0`, so the two noise terms are independent. The measurement is used in an
//! equivalent compressed form: with `N^T C = U_p Sigma V^T` (rank `p <= 6`),
//! `z' = U_p^T N^T y = R q(w) + v'` (`R = Sigma V^T`, `p x 6`, `cov v' = I`), and the
//! remaining `dof - p` components of `N^T y`, which do not depend on `w`, only enter the NIS.
//!
//! ## State and gyros (GR-IMU, Eqs. 67-70)
//! The filter carries the joint estimate of all three rates. Axes with a gyroscope are not
//! predicted: at every sample their prior is the gyro reading with variance `gyro_sigma^2`
//! (0 for an exact gyro), and the gyro rates enter `q(w)` in both models. The axes without a
//! gyroscope are the filter state. The planar case of Section 3.1 is the GR case with
//! `gyro_axes = "xy"` and zero readings. The angular accelerations of gyro axes are nuisance
//! unknowns kept in `A` (differentiating a gyro would add far more noise than it removes).
//!
//! ## Measurement update
//! A Gaussian (second-order) EKF update: for a quadratic measurement the predicted mean
//! `E[q(w)] = q(mu) + [P_yz, P_xz, P_xy, P_xx, P_yy, P_zz]` and covariance
//! `J P J^T + Sigma_2(P)` are exact for a Gaussian prior, so the update stays consistent near
//! `w = 0`, where a first-order EKF is overconfident ([`EkfOptions::second_order`]; off gives
//! the first-order EKF of Eqs. 40-45). The gain comes from a Cholesky solve with the
//! innovation covariance; the covariance update is the Joseph form
//! `P+ = (I - K H) P (I - K H)^T + K R K^T`, symmetrised. When a bound on the second-order
//! covariance is below [`SECOND_ORDER_NEGLIGIBLE`] of the unit measurement noise (steady
//! state), the same update runs in a 3 x 3 information form (no 6 x 6 factorisation).
//!
//! ## Timing
//! Row `k` of a run is the posterior after sample `k`. The prior of sample 0 is `omega0`,
//! `P0`. From sample `k-1` to `k` the rate is propagated with the differential equations
//! evaluated at `y_{k-1}` and at `y_k` (trapezoid, the default) or at `y_{k-1}` only (Euler, as in
//! Eq. 40), then the algebraic equations of `y_k` update it.
//!
//! ## Bad samples, outliers and faults
//! A channel that is NaN/inf or at or past its range (`|y| >= range`) is dropped for that
//! sample; the differential and algebraic equations are those of the used channels, formed by
//! fixed-size accumulations (no allocation) once for each set of used channels the filter
//! meets and kept ([`sets`]). If the used channels no longer span the range of
//! `A` (or nothing is valid) the sample is not used: the prediction carries on with the last
//! good process input and `hold_q_factor` times the process noise. A missing gyro reading
//! makes its axis a state axis for that sample when the accelerometers determine its angular
//! acceleration (a GR-IMU whose layout is a GF-IMU on its own loses accuracy, not the
//! estimate); otherwise the axis is held.
//!
//! A sample whose NIS exceeds its chi-square gate is screened channel by channel at the
//! prediction that does not use it ([`robust`]): a glitch is rejected (and, repeated, its
//! channel isolated until it recovers), moderate outliers are down-weighted (Huber), and a
//! sample that stays inconsistent beyond `reject_nis_factor` times the gate is not used at
//! all (within a burst of [`robust::REJECT_BURST`] samples: a longer inconsistency is a model
//! error, not a glitch). A layout with no more algebraic equations than rate axes leaves
//! nothing to check one sample with the rate free; its samples are screened at the prediction (the
//! rate known), rejecting only channels whose fault the layout tells apart. A persistent fault
//! below the per-sample gate is found by a CUSUM of the NIS excess and isolated by a GLR on the
//! accumulated innovations ([`robust`]); an alarm that no channel can be isolated for (the layout
//! detects the fault but cannot tell the channel apart, see [`crate::faults`]) sets
//! [`flags::FAULT_DETECTED`] (when the evidence points clearly at a group of channels the layout
//! cannot tell apart, that group is withheld from every sample for a while, so that the fault does
//! not drive the rate; the other channels are not excluded for it), and so does a channel that
//! screening gates on most samples of the last second (the fault test needs every channel; such a
//! channel, rejected, is isolated where the layout tells its fault apart). A prediction that the
//! sample's own process input breaks is replaced by the one without it and the sample screened;
//! with Euler integration a sample off the prediction that agrees with the prediction from its own
//! input had a glitch in the last input, which is then not used. Every step reports [`flags::USED`]
//! or [`flags::HELD`]; the covariance stays symmetric positive definite on the state axes for any
//! finite input, and the NIS is never negative (it is a sum of squares at any size of the
//! innovation).
//!
//! When the NIS exceeds its gate for `reinit_after` samples in a row, the rate is
//! re-initialised from the algebraic solution of the current sample, provided that solution
//! fits the data significantly better than the prediction does. Each re-initialisation
//! doubles the count needed for the next one (a persistent model error, e.g. a large sensor
//! bias, is not divergence); 16 times that many samples in a row inside the gate restore it.
//! The branch monitor ([`reinit`]) moves the estimate to a mirror image (`-w` and the images
//! of [`EkfConstants::branch_images`]) when the process model supports it better.
//!
//! ## Allocation
//! [`EkfModel`] holds fixed-size [`EkfConstants`] and the N-sized tables in any
//! `B: AsRef<[f64]>` (a `Vec` from `EkfModel::new` with `alloc`, or a static array in
//! firmware via [`EkfModel::from_parts`]); [`Ekf`] keeps its per-channel state in a workspace
//! `W` ([`EkfModel::workspace_len`] values; a `Vec` from `Ekf::new`, any mutable slice with
//! [`Ekf::with_workspace`]). [`Ekf::step`] does fixed work and never allocates. The
//! equations of the channel sets left when some channels are dropped, rejected or isolated are
//! kept in a cache of [`sets::SET_CACHE_LEN`] sets inside the filter.
//!
//! ## Cost
//! With `N` accelerometers, `r = rank A <= 6` and `p <= 6` (constants of the layout):
//!
//! - **set-up** (`EkfModel::new`): the SVDs of the whitened `A` and of `N^T C` and the
//!   parity rows of `N^T`: `O(N^3)` time, `O(N^2)` memory for the `(N - r - p) x N` parity
//!   rows, `O(N)` for the rest;
//! - **step**, every channel used: `9 N` products for the process input and the compressed
//!   measurement `z'`, plus the `w`-independent part of the residual, `(N - r - p) N`
//!   products from the parity rows while there are at most 16 of them, else `22 N` from the
//!   residual of the fit on `[U, C]`; then fixed work (3 x 3 and 6 x 6) for the prediction and
//!   the update, whatever `N`: `O(N)` in all;
//! - **step** on a channel set met before: `13 N` products, `28 N` when it has more
//!   equations than `p`, and the same fixed work: `O(N)`. A new set costs `O(N)` more once
//!   (its Gram matrices, `108 N` products, and fixed-size factorisations);
//! - a sample above its NIS gate is screened in `O(N)` per channel it examines
//!   ([`robust::CANDIDATES`] per round), and every `monitor_every` samples the residual check
//!   of every channel costs `O(N)`.
//!
//! With `std`, [`Ekf::step`] (and the residual check) run a copy compiled for the widest SIMD
//! instruction set of the CPU (AVX2 on most x86-64 machines, chosen at run time; the same bits
//! as the portable copy). The branch monitor and the residual check are kept out of line: inlined,
//! they leave the step's registers to spill and its chain of dependent operations longer.
//!
//! ## Example
//! ```
//! # #[cfg(feature = "alloc")] {
//! use gfimu_core::ekf::{Ekf, EkfModel, EkfSpec};
//! use gfimu_core::model::{output, variables};
//! let sensors = gfimu_core::presets::SON2026_FIG6.sensors(1.0)?; // Fig. 6, l = 1 m
//! let sigma = vec![1e-3; 9];
//! let model = EkfModel::new(&sensors, &EkfSpec::new(1000.0, &sigma))?;
//! let w = [3.0, -4.0, 5.0];
//! let mut ekf = Ekf::new(model, [3.2, -3.9, 4.8], 1.0)?;
//! let x = variables(&w, &[0.0; 3], &[0.0, 0.0, 9.81]);
//! let y: Vec<f64> = sensors.iter().map(|s| output(s, &x)).collect();
//! for _ in 0..200 {
//!     ekf.step(&y, &[])?;
//! }
//! let est = ekf.omega();
//! assert!((0..3).all(|i| (est[i] - w[i]).abs() < 1e-6));
//! # }
//! # Ok::<(), gfimu_core::Error>(())
//! ```

#![allow(clippy::needless_range_loop)] // index loops over fixed-size blocks

/// The scalar of this filter (`f32` in `ekf32`, the same source compiled in single precision
/// with the `f32` feature).
pub type Real = f64;

#[cfg(feature = "alloc")]
mod build;
mod constants;
mod filter;
pub mod kf_index;
mod model;
mod options;
mod precision;
pub mod reinit;
pub mod robust;
mod sample;
pub mod sets;
pub(crate) mod small;
mod state;
mod update;

#[cfg(feature = "alloc")]
pub use build::EkfSpec;
pub use constants::{CONSTANTS_LEN, EkfConstants, FAST_LEN, RESIDUAL_LEN, ROW_LEN};
pub use filter::{Ekf, RunOutput, StepReport};
pub use model::EkfModel;
pub use options::{EkfOptions, Integration, flags};
pub use state::{CHANNEL_STATE_LEN, EkfState, STATE_LEN};
pub use update::SECOND_ORDER_NEGLIGIBLE;

/// The constants were called the header in gfimu 0.1.
#[deprecated(since = "0.2.0", note = "renamed to EkfConstants")]
pub type EkfHeader = EkfConstants;

#[cfg(all(test, feature = "alloc"))]
mod tests;
