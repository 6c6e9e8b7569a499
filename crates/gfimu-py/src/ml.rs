//! Maximum-likelihood snapshot estimates (`gfimu_core::ml`).

use gfimu_core::estimators::Prior;
use gfimu_core::ml::{MlEstimator, MlOptions, MlSolution};
use gfimu_core::timing::SampleAges;
use numpy::ndarray::{Array1, Array2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::analysis::ANALYSIS_BYTES_PER_SENSOR;
use crate::convert::{flat, gyro_sigma3, layout_from, parse_gyro_axes, row_major, table_or_row};
use crate::errors::{CoreError, invalid};
use crate::guard::{Signals, bytes_of, check_memory, g, guard};

/// ML estimates of n samples: `omega`, `omega_dot`, `f`, `f_dot` (n, 3), `converged`,
/// `iterations`, `determined` (n,) and `gyros_used` (n, 3).
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct MlEstimates {
    omega: Py<PyArray2<f64>>,
    omega_dot: Py<PyArray2<f64>>,
    f: Py<PyArray2<f64>>,
    f_dot: Py<PyArray2<f64>>,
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
    /// sample starting from the previous estimate; with `ages` (n, N) each sensor's sample age
    /// (s), or (n, K) each clock's with `clock` (N,) the clock of each sensor
    /// (`MlEstimator::estimate_series_with_ages`). Releases the GIL.
    #[pyo3(signature = (y, gyro, omega_prior, carry_sign, ages=None, clock=None))]
    #[allow(clippy::too_many_arguments)]
    fn estimate(
        &self,
        py: Python<'_>,
        y: PyReadonlyArrayDyn<'_, f64>,
        gyro: PyReadonlyArrayDyn<'_, f64>,
        omega_prior: PyReadonlyArrayDyn<'_, f64>,
        carry_sign: bool,
        ages: Option<PyReadonlyArray2<'_, f64>>,
        clock: Option<PyReadonlyArray1<'_, i64>>,
    ) -> PyResult<MlEstimates> {
        guard(|| {
            let (n, ys) = table_or_row(&y, "y", self.n)?;
            let age_table = match &ages {
                None if clock.is_some() => {
                    return Err(invalid(
                        "clock was given without ages (the clock of each sensor indexes the columns of ages)",
                    ));
                }
                None => None,
                Some(a) => {
                    if a.shape()[0] != n {
                        return Err(invalid(format!(
                            "ages must have one row per sample of y: {n} samples, {} rows",
                            a.shape()[0]
                        )));
                    }
                    Some(row_major(a, "ages")?)
                }
            };
            let clocks: Option<Vec<usize>> = match &clock {
                None => None,
                Some(c) => Some(
                    c.as_array()
                        .iter()
                        .map(|&v| {
                            usize::try_from(v)
                                .map_err(|_| invalid(format!("clock: clock index {v} is negative")))
                        })
                        .collect::<PyResult<_>>()?,
                ),
            };
            let sample_ages = match (&age_table, &clocks) {
                (None, _) => None,
                (Some(a), None) => Some(SampleAges::PerChannel(a)),
                (Some(a), Some(c)) => Some(SampleAges::PerClock { ages: a, clock: c }),
            };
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
                bytes_of(n as f64, size_of::<MlSolution>() + 14 * 8 + 5),
                &format!("the estimates of {} samples", g(n as f64)),
            )?;
            let mut out = vec![MlSolution::ZERO; n];
            let mut signals = Signals::new();
            let result = py.detach(|| match sample_ages {
                None => self
                    .inner
                    .estimate_series(&ys, &gyros, prior, &mut out, &mut || signals.keep_going()),
                Some(a) => self.inner.estimate_series_with_ages(
                    &ys,
                    a,
                    &gyros,
                    prior,
                    &mut out,
                    &mut || signals.keep_going(),
                ),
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
                f_dot: rows(|s| s.f_dot),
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
