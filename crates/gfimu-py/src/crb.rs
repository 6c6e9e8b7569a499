//! The Cramér-Rao bound of snapshot estimates (`gfimu_core::crb`).

use gfimu_core::crb::{self, N_PARAMS};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use crate::convert::{flat, gyro_sigma3, layout_from, parse_gyro_axes, table_or_row};
use crate::guard::{Signals, bytes_of, check_memory, g, guard};

/// The bounds at M rates: `covariance` (M, 9, 9) and `estimable` (M, 9).
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct CramerRaoBounds {
    covariance: Py<PyArray3<f64>>,
    estimable: Py<PyArray2<bool>>,
}

/// CRB at M rates ((M, 3) or (3,)), a gyro saturated at `gyro_range` left out. Releases the GIL.
#[pyfunction]
#[pyo3(signature = (positions, directions, omega, accel_sigma, gyro_axes, gyro_sigma, gyro_range))]
#[allow(clippy::too_many_arguments)]
fn cramer_rao(
    py: Python<'_>,
    positions: PyReadonlyArrayDyn<'_, f64>,
    directions: PyReadonlyArrayDyn<'_, f64>,
    omega: PyReadonlyArrayDyn<'_, f64>,
    accel_sigma: PyReadonlyArrayDyn<'_, f64>,
    gyro_axes: &str,
    gyro_sigma: PyReadonlyArrayDyn<'_, f64>,
    gyro_range: f64,
) -> PyResult<CramerRaoBounds> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let gyro = parse_gyro_axes(gyro_axes)?;
        let (m, w) = table_or_row(&omega, "omega", 3)?;
        let sig = flat(&accel_sigma);
        let gs = gyro_sigma3(&gyro_sigma)?;
        check_memory(
            "omega",
            bytes_of(m as f64, N_PARAMS * N_PARAMS * 8 + N_PARAMS),
            &format!("the bounds at {} rates", g(m as f64)),
        )?;
        let mut cov = Array3::<f64>::zeros((m, N_PARAMS, N_PARAMS));
        let mut est = Array2::<bool>::from_elem((m, N_PARAMS), false);
        let mut signals = Signals::new();
        let result = py.detach(|| {
            crb::cramer_rao_bound_batch(
                lay.sensors(),
                &w,
                &sig,
                gyro,
                &gs,
                gyro_range,
                cov.as_slice_mut().unwrap_or(&mut []),
                est.as_slice_mut().unwrap_or(&mut []),
                &mut || signals.keep_going(),
            )
        });
        signals.result(result)?;
        Ok(CramerRaoBounds {
            covariance: cov.into_pyarray(py).unbind(),
            estimable: est.into_pyarray(py).unbind(),
        })
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<CramerRaoBounds>()?;
    m.add_function(wrap_pyfunction!(cramer_rao, m)?)?;
    m.add("CRB_PARAMETERS", crb::PARAM_NAMES.to_vec())?;
    Ok(())
}
