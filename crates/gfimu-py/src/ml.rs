//! Maximum-likelihood snapshot estimates (`gfimu_core::ml`).

use gfimu_core::estimators::Prior;
use gfimu_core::ml::{MlEstimator, MlOptions, MlSolution};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::analysis::ANALYSIS_BYTES_PER_SENSOR;
use crate::convert::{flat, gyro_sigma3, layout_from, parse_gyro_axes, table_or_row};
use crate::errors::{CoreError, invalid};
use crate::guard::{Signals, bytes_of, check_memory, g, guard};

/// ML estimates of n samples: `omega`, `omega_dot`, `f` (n, 3), `converged`, `iterations`,
/// `determined` (n,) and `gyros_used` (n, 3).
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct MlEstimates {
    omega: Py<PyArray2<f64>>,
    omega_dot: Py<PyArray2<f64>>,
    f: Py<PyArray2<f64>>,
    converged: Py<PyArray1<bool>>,
    iterations: Py<PyArray1<u32>>,
    determined: Py<PyArray1<bool>>,
    gyros_used: Py<PyArray2<bool>>,
}

/// The ML estimator of one layout, built once (`gfimu_core::ml::MlEstimator`).
#[pyclass(frozen, name = "MlEstimator", module = "gfimu._core")]
pub struct PyMlEstimator {
    inner: MlEstimator,
    n: usize,
}

#[pymethods]
impl PyMlEstimator {
    #[new]
    #[pyo3(signature = (positions, directions, accel_sigma, gyro_axes, gyro_sigma, max_iterations, step_tol, gyro_range))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        positions: PyReadonlyArrayDyn<'_, f64>,
        directions: PyReadonlyArrayDyn<'_, f64>,
        accel_sigma: PyReadonlyArrayDyn<'_, f64>,
        gyro_axes: &str,
        gyro_sigma: PyReadonlyArrayDyn<'_, f64>,
        max_iterations: u32,
        step_tol: f64,
        gyro_range: f64,
    ) -> PyResult<Self> {
        guard(|| {
            let lay = layout_from(&positions, &directions)?;
            let gyro = parse_gyro_axes(gyro_axes)?;
            let sig = flat(&accel_sigma);
            let gs = gyro_sigma3(&gyro_sigma)?;
            let n = lay.len();
            // The estimator holds a few 6 x N matrices.
            check_memory(
                "positions",
                bytes_of(n as f64, ANALYSIS_BYTES_PER_SENSOR),
                &format!("the ML estimator of {} sensors", g(n as f64)),
            )?;
            let options = MlOptions {
                max_iterations,
                step_tol,
                gyro_range,
            };
            let inner = py
                .detach(|| MlEstimator::new(lay.sensors(), &sig, gyro, &gs)?.with_options(options))
                .map_err(CoreError)?;
            Ok(PyMlEstimator { inner, n })
        })
    }

    /// Estimates of the n samples `y` (n, N) with the gyro rates `gyro` (n, 3; NaN missing) and
    /// the prior `omega_prior`: (n, 3), or with `carry_sign` the first sample's (3,), each later
    /// sample starting from the previous estimate. Releases the GIL.
    #[pyo3(signature = (y, gyro, omega_prior, carry_sign))]
    fn estimate(
        &self,
        py: Python<'_>,
        y: PyReadonlyArrayDyn<'_, f64>,
        gyro: PyReadonlyArrayDyn<'_, f64>,
        omega_prior: PyReadonlyArrayDyn<'_, f64>,
        carry_sign: bool,
    ) -> PyResult<MlEstimates> {
        guard(|| {
            let (n, ys) = table_or_row(&y, "y", self.n)?;
            let (ng, gyros) = table_or_row(&gyro, "gyro", 3)?;
            if ng != n {
                return Err(invalid(format!(
                    "gyro must have one row per sample of y: {n} samples, {ng} gyro rows"
                )));
            }
            let (rows, priors) = table_or_row(&omega_prior, "omega_prior", 3)?;
            let prior = if carry_sign {
                if omega_prior.ndim() != 1 {
                    return Err(invalid(
                        "omega_prior must have shape (3,) with carry_sign (the first sample's)",
                    ));
                }
                Prior::Tracking([priors[0], priors[1], priors[2]])
            } else {
                if rows != n {
                    return Err(invalid(format!(
                        "omega_prior must have one row per sample: {n} samples, {rows} rows"
                    )));
                }
                Prior::PerSample(&priors)
            };
            check_memory(
                "y",
                bytes_of(n as f64, size_of::<MlSolution>() + 11 * 8 + 5),
                &format!("the estimates of {} samples", g(n as f64)),
            )?;
            let mut out = vec![MlSolution::ZERO; n];
            let mut signals = Signals::new();
            let result = py.detach(|| {
                self.inner
                    .estimate_series(&ys, &gyros, prior, &mut out, &mut || signals.keep_going())
            });
            signals.result(result)?;
            let rows = |pick: fn(&MlSolution) -> [f64; 3]| {
                Array2::from_shape_fn((n, 3), |(i, a)| pick(&out[i])[a])
                    .into_pyarray(py)
                    .unbind()
            };
            Ok(MlEstimates {
                omega: rows(|s| s.omega),
                omega_dot: rows(|s| s.omega_dot),
                f: rows(|s| s.f),
                converged: Array1::from_iter(out.iter().map(|s| s.converged))
                    .into_pyarray(py)
                    .unbind(),
                iterations: Array1::from_iter(out.iter().map(|s| s.iterations))
                    .into_pyarray(py)
                    .unbind(),
                determined: Array1::from_iter(out.iter().map(|s| s.determined))
                    .into_pyarray(py)
                    .unbind(),
                gyros_used: Array2::from_shape_fn((n, 3), |(i, a)| {
                    out[i].gyros_used.contains_index(a)
                })
                .into_pyarray(py)
                .unbind(),
            })
        })
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<MlEstimates>()?;
    m.add_class::<PyMlEstimator>()?;
    Ok(())
}
