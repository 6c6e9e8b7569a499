//! `gfimu._core`: the native module behind the `gfimu` Python package.
//!
//! Thin glue only: numpy arrays in and out, shape validation, core errors mapped to
//! `gfimu.GfimuError`, the GIL released around batch work. Numerics live in `gfimu-core`.
//! Every entry point runs inside [`guard::guard`] (a panic becomes `GfimuError`), checks the
//! memory its input asks for ([`guard::check_memory`]) and lets long work see Ctrl-C
//! ([`guard::Signals`]).

use pyo3::prelude::*;

mod calibration;
mod convert;
mod design;
mod ekf;
mod errors;
mod guard;
mod layout;
mod ls;
mod nav;
mod sim;
mod tracking;

pub use errors::GfimuError;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("GfimuError", m.py().get_type::<GfimuError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    guard::register(m)?;
    layout::register(m)?;
    design::register(m)?;
    ekf::register(m)?;
    nav::register(m)?;
    sim::register(m)?;
    tracking::register(m)?;
    ls::register(m)?;
    calibration::register(m)?;
    Ok(())
}
