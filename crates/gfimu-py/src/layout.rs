//! Layouts and gyro-axis sets (`gfimu_core::layout`).

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use crate::convert::{layout_from, parse_gyro_axes};
use crate::guard::guard;

/// Validated unit directions (N, 3) of a layout (raises for invalid input).
#[pyfunction]
fn normalized_directions<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let out = Array2::from_shape_fn((lay.len(), 3), |(k, j)| lay.sensors()[k].direction()[j]);
        Ok(out.into_pyarray(py))
    })
}

/// Parse a gyro-axis string into its canonical form ("zy" -> "yz"); raises for invalid ones.
#[pyfunction]
fn canonical_gyro_axes(gyro_axes: &str) -> PyResult<String> {
    guard(|| Ok(parse_gyro_axes(gyro_axes)?.to_string()))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(normalized_directions, m)?)?;
    m.add_function(wrap_pyfunction!(canonical_gyro_axes, m)?)?;
    Ok(())
}
