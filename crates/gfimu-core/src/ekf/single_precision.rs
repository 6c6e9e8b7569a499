//! The filter of [`crate::ekf`] in single precision (`f32`), for processors whose FPU has no
//! double precision (a Cortex-M4F): the same source compiled with `Real = f32`.
//!
//! The set-up stays on a host in double precision (`ekf::EkfModel::new`, with `alloc`); its
//! constants and tables are rounded to `f32` (`EkfModel::from_f64` with `alloc`, or
//! [`EkfConstants::from_array`] and [`EkfModel::from_parts`] on arrays converted elsewhere) and
//! the step runs on them with no allocation, as in double precision. The tolerances that
//! depend on the precision are multiples of `f32::EPSILON` here (see the constants' docs); the
//! update keeps the covariance symmetric positive definite on the state axes (Joseph form,
//! symmetrised) and the NIS a non-negative sum of squares. The rates follow the double
//! precision filter's to within `1e-4` relative (this module's tests, on random spins of a
//! 12-channel layout; 4e-7 on the recorded spin `scripts/embedded.sh` runs on the firmware). Saved states ([`EkfState::to_array`]) hold the
//! sample count exactly up to `2^24` samples.
//!
//! ## Example
//! ```
//! # #[cfg(feature = "alloc")] {
//! use gfimu_core::{ekf, ekf32};
//! use gfimu_core::model::{output, variables};
//! let sensors = gfimu_core::presets::EDWAN2011.sensors(0.05)?;
//! let sigma = vec![4e-2; 12];
//! let model = ekf::EkfModel::new(&sensors, &ekf::EkfSpec::new(1000.0, &sigma))?;
//! let mut filter = ekf32::Ekf::new(ekf32::EkfModel::from_f64(&model)?, [3.1, -3.9, 5.0], 0.1)?;
//! let x = variables(&[3.0, -4.0, 5.0], &[0.0; 3], &[0.0, 0.0, 9.81]);
//! let y: Vec<f32> = sensors.iter().map(|s| output(s, &x) as f32).collect();
//! for _ in 0..200 {
//!     filter.step(&y, &[])?;
//! }
//! let w = filter.omega();
//! assert!((w[0] - 3.0).abs() < 1e-3 && (w[1] + 4.0).abs() < 1e-3 && (w[2] - 5.0).abs() < 1e-3);
//! # }
//! # Ok::<(), gfimu_core::Error>(())
//! ```

#![allow(clippy::needless_range_loop)] // index loops over fixed-size blocks

/// The scalar of this filter.
pub type Real = f32;

mod constants;
mod filter;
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

pub use constants::{CONSTANTS_LEN, EkfConstants, FAST_LEN, RESIDUAL_LEN, ROW_LEN};
pub use filter::{Ekf, RunOutput, StepReport};
pub use model::EkfModel;
pub use options::{EkfOptions, Integration, flags};
pub use state::{CHANNEL_STATE_LEN, EkfState, STATE_LEN};
pub use update::SECOND_ORDER_NEGLIGIBLE;

#[cfg(feature = "alloc")]
impl EkfModel<alloc::vec::Vec<f32>> {
    /// The double-precision model `model` rounded to single precision: its constants
    /// ([`crate::ekf::EkfConstants::to_array`]) and tables, entry by entry.
    ///
    /// # Errors
    /// [`crate::Error::NotFinite`] when an entry (other than a range) overflows `f32`, as
    /// [`EkfModel::from_parts`].
    pub fn from_f64<B: AsRef<[f64]>>(model: &crate::ekf::EkfModel<B>) -> crate::Result<Self> {
        let constants: alloc::vec::Vec<f32> = model
            .constants()
            .to_array()
            .iter()
            .map(|&v| v as f32)
            .collect();
        let tables = model.tables().iter().map(|&v| v as f32).collect();
        EkfModel::from_parts(EkfConstants::from_array(&constants)?, tables)
    }
}

#[cfg(all(test, feature = "alloc"))]
#[path = "f32_tests.rs"]
mod tests;
