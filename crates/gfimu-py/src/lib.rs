//! `gfimu._core`: the native module behind the `gfimu` Python package.
//!
//! Thin glue only: numpy arrays in and out ([`convert`]), shape validation, core errors mapped
//! to `gfimu.GfimuError`, the GIL released around batch work, results as frozen classes. One
//! file per module of `gfimu-core`; numerics live there. Every entry point runs inside
//! [`guard::guard`] (a panic becomes `GfimuError`), checks the memory its input asks for
//! ([`guard::check_memory`]) and lets long work see Ctrl-C ([`guard::Signals`]).

use pyo3::prelude::*;

mod analysis;
mod calibration;
mod convert;
mod crb;
mod design;
mod ekf;
mod errors;
mod estimators;
mod guard;
mod indices;
mod layout;
mod ml;
mod model;
mod nav;
mod presets;
mod sim;
mod timing;
mod tracking;

pub use errors::GfimuError;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("GfimuError", m.py().get_type::<GfimuError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    guard::register(m)?;
    layout::register(m)?;
    model::register(m)?;
    indices::register(m)?;
    analysis::register(m)?;
    crb::register(m)?;
    ml::register(m)?;
    design::register(m)?;
    ekf::register(m)?;
    nav::register(m)?;
    sim::register(m)?;
    tracking::register(m)?;
    timing::register(m)?;
    estimators::register(m)?;
    calibration::register(m)?;
    presets::register(m)?;
    Ok(())
}
