//! Core errors as Python exceptions.

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

create_exception!(
    gfimu,
    GfimuError,
    PyValueError,
    "Invalid input to gfimu. A ValueError whose message names the argument and the problem."
);

/// A core error on its way to Python (the orphan rule forbids `From<Error> for PyErr` here).
pub struct CoreError(pub gfimu_core::Error);

impl From<gfimu_core::Error> for CoreError {
    fn from(e: gfimu_core::Error) -> Self {
        CoreError(e)
    }
}

impl From<CoreError> for PyErr {
    fn from(e: CoreError) -> PyErr {
        GfimuError::new_err(e.0.to_string())
    }
}

/// A `GfimuError` with a message.
pub fn invalid(msg: impl Into<String>) -> PyErr {
    GfimuError::new_err(msg.into())
}

/// `e` with its argument `from` called `to` (a core check shared by two entry points names the
/// argument of one of them).
pub fn renamed(e: gfimu_core::Error, from: &str, to: &'static str) -> gfimu_core::Error {
    use gfimu_core::Error as E;
    let fix = |a: &'static str| if a == from { to } else { a };
    match e {
        E::NotFinite { argument, detail } => E::NotFinite {
            argument: fix(argument),
            detail,
        },
        E::OutOfRange {
            argument,
            requirement,
            value,
        } => E::OutOfRange {
            argument: fix(argument),
            requirement,
            value,
        },
        E::InvalidGeometry { argument, reason } => E::InvalidGeometry {
            argument: fix(argument),
            reason,
        },
        E::ShapeMismatch {
            argument,
            expected,
            got,
        } => E::ShapeMismatch {
            argument: fix(argument),
            expected,
            got,
        },
        other => other,
    }
}
