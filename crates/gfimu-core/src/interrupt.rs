//! Cooperative interruption of long computations.
//!
//! The long loops of the crate (the optimiser, the layout generators of the sweeps, the
//! simulator, the KF index) have a `_with` form that takes a [`KeepGoing`] check and calls it
//! after every slice of work ([`CHECK_EVERY`] samples or iterations, or one candidate layout):
//! when it returns `false` the computation stops with [`Error::Interrupted`] and its outputs
//! are unspecified. A binding uses it to honour Ctrl-C; the plain forms never stop.
//!
//! ```
//! use gfimu_core::interrupt::check;
//! let mut calls = 0;
//! let mut stop_at_three = || { calls += 1; calls < 3 };
//! assert!(check(&mut stop_at_three).is_ok());
//! assert!(check(&mut stop_at_three).is_ok());
//! assert_eq!(check(&mut stop_at_three), Err(gfimu_core::Error::Interrupted));
//! ```

use crate::error::{Error, Result};

/// A check called between slices of a long computation; `false` stops it.
pub type KeepGoing<'a> = &'a mut dyn FnMut() -> bool;

/// Samples or iterations between two calls of a [`KeepGoing`] check in per-sample loops
/// (a few hundred microseconds of work at most).
pub const CHECK_EVERY: usize = 1024;

/// `Err(Error::Interrupted)` when `keep_going` says stop.
///
/// # Errors
/// [`Error::Interrupted`].
#[inline]
pub fn check(keep_going: KeepGoing<'_>) -> Result<()> {
    if keep_going() {
        Ok(())
    } else {
        Err(Error::Interrupted)
    }
}

/// A check that never stops (what the plain forms pass).
pub fn never() -> impl FnMut() -> bool {
    || true
}
