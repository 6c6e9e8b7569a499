//! Maximum-likelihood snapshot estimates (`gfimu_core::ml`).

use gfimu_core::ml::{MlBatch, MlEstimator};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use crate::analysis::ANALYSIS_BYTES_PER_SENSOR;
use crate::convert::{flat, layout_from, parse_gyro_axes, table_or_row};
use crate::crb::gyro_sigma3;
use crate::errors::invalid;
use crate::guard::{Signals, bytes_of, check_memory, g, guard};

/// ML estimates of n samples: `omega`, `omega_dot`, `f` (n, 3), `converged` and `iterations`
/// (n,).
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct MlEstimates {
    omega: Py<PyArray2<f64>>,
    omega_dot: Py<PyArray2<f64>>,
    f: Py<PyArray2<f64>>,
    converged: Py<PyArray1<bool>>,
    iterations: Py<PyArray1<u32>>,
}

/// ML snapshot estimates of n samples. Releases the GIL.
#[pyfunction]
#[pyo3(signature = (positions, directions, y, omega_prior, accel_sigma, gyro_axes, gyro, gyro_sigma))]
#[allow(clippy::too_many_arguments)]
fn estimate_ml(
    py: Python<'_>,
    positions: PyReadonlyArrayDyn<'_, f64>,
    directions: PyReadonlyArrayDyn<'_, f64>,
    y: PyReadonlyArrayDyn<'_, f64>,
    omega_prior: PyReadonlyArrayDyn<'_, f64>,
    accel_sigma: PyReadonlyArrayDyn<'_, f64>,
    gyro_axes: &str,
    gyro: PyReadonlyArrayDyn<'_, f64>,
    gyro_sigma: PyReadonlyArrayDyn<'_, f64>,
) -> PyResult<MlEstimates> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let gyro_axes = parse_gyro_axes(gyro_axes)?;
        let n_s = lay.len();
        let (n, ys) = table_or_row(&y, "y", n_s)?;
        let (np_, priors) = table_or_row(&omega_prior, "omega_prior", 3)?;
        let (ng, gyros) = table_or_row(&gyro, "gyro", 3)?;
        if np_ != n || ng != n {
            return Err(invalid(format!(
                "omega_prior and gyro must have one row per sample of y: {n} samples, {np_} priors, {ng} gyro rows"
            )));
        }
        let sig = flat(&accel_sigma);
        let gs = gyro_sigma3(&gyro_sigma)?;
        // The estimator (a few 6 x N matrices) and the outputs.
        check_memory(
            "positions",
            bytes_of(n_s as f64, ANALYSIS_BYTES_PER_SENSOR),
            &format!("the ML estimator of {} sensors", g(n_s as f64)),
        )?;
        check_memory(
            "y",
            bytes_of(n as f64, 9 * 8 + 1 + 4),
            &format!("the estimates of {} samples", g(n as f64)),
        )?;
        let mut omega = Array2::<f64>::zeros((n, 3));
        let mut omega_dot = Array2::<f64>::zeros((n, 3));
        let mut f = Array2::<f64>::zeros((n, 3));
        let mut converged = Array1::<bool>::from_elem(n, false);
        let mut iterations = Array1::<u32>::zeros(n);
        let mut signals = Signals::new();
        let result = py.detach(|| {
            let est = MlEstimator::new(lay.sensors(), &sig, gyro_axes, &gs)?;
            let out = MlBatch {
                omega: omega.as_slice_mut().unwrap_or(&mut []),
                omega_dot: omega_dot.as_slice_mut().unwrap_or(&mut []),
                f: f.as_slice_mut().unwrap_or(&mut []),
                converged: converged.as_slice_mut().unwrap_or(&mut []),
                iterations: iterations.as_slice_mut().unwrap_or(&mut []),
            };
            est.estimate_batch(&ys, &gyros, &priors, out, &mut || signals.keep_going())
        });
        signals.result(result)?;
        Ok(MlEstimates {
            omega: omega.into_pyarray(py).unbind(),
            omega_dot: omega_dot.into_pyarray(py).unbind(),
            f: f.into_pyarray(py).unbind(),
            converged: converged.into_pyarray(py).unbind(),
            iterations: iterations.into_pyarray(py).unbind(),
        })
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<MlEstimates>()?;
    m.add_function(wrap_pyfunction!(estimate_ml, m)?)?;
    Ok(())
}
