//! H and Hanson's J (`gfimu_core::model`).

use gfimu_core::model::{self, N_VARIABLES};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use crate::convert::layout_from;
use crate::guard::{bytes_of, check_memory, guard};

/// H (N, 12), Eq. 73.
#[pyfunction]
fn h_matrix<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        check_memory(
            "positions",
            bytes_of(lay.len() as f64, N_VARIABLES * 8),
            "H (N x 12)",
        )?;
        let out = Array2::from_shape_fn((lay.len(), N_VARIABLES), |(k, j)| {
            model::h_row(&lay.sensors()[k])[j]
        });
        Ok(out.into_pyarray(py))
    })
}

/// Hanson's J (N, 6), Eq. 71.
#[pyfunction]
fn j_matrix<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        check_memory("positions", bytes_of(lay.len() as f64, 6 * 8), "J (N x 6)")?;
        let out =
            Array2::from_shape_fn((lay.len(), 6), |(k, j)| model::j_row(&lay.sensors()[k])[j]);
        Ok(out.into_pyarray(py))
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(h_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(j_matrix, m)?)?;
    m.add("VARIABLES", model::VARIABLE_NAMES.to_vec())?;
    Ok(())
}
