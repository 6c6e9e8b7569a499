//! Sample timing of chips on their own clocks (`gfimu_core::timing`).

use gfimu_core::timing::{self, ClockData, ClockFit, ClockModel, ClockOptions};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::convert::{fixed_rows, row_major, vec1};
use crate::errors::{CoreError, invalid};
use crate::guard::{Signals, bytes_of, check_memory, g, guard};

/// Clocks fitted to a recording: the model (period, t0, rate, phase, drift knots), the
/// standard deviations, the per-window phases and the residual power with and without ages.
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct ClockFitResult {
    period: f64,
    t0: f64,
    rate: Py<PyArray1<f64>>,
    phase: Py<PyArray1<f64>>,
    drift_t: Py<PyArray1<f64>>,
    drift: Py<PyArray1<f64>>,
    rate_std: Py<PyArray1<f64>>,
    phase_std: Py<PyArray1<f64>>,
    window_t: Py<PyArray1<f64>>,
    window_phase: Py<PyArray2<f64>>,
    residual: f64,
    residual_without: f64,
    records: usize,
}

fn result(py: Python<'_>, f: ClockFit) -> ClockFitResult {
    let k = f.model.n_clocks();
    let nw = f.window_t.len();
    ClockFitResult {
        period: f.model.period,
        t0: f.model.t0,
        rate: f.model.rate.into_pyarray(py).unbind(),
        phase: f.model.phase.into_pyarray(py).unbind(),
        drift_t: f.model.drift_t.into_pyarray(py).unbind(),
        drift: f.model.drift.into_pyarray(py).unbind(),
        rate_std: f.rate_std.into_pyarray(py).unbind(),
        phase_std: f.phase_std.into_pyarray(py).unbind(),
        window_t: f.window_t.into_pyarray(py).unbind(),
        window_phase: Array2::from_shape_vec((nw, k), f.window_phase)
            .unwrap_or_else(|_| Array2::zeros((nw, k)))
            .into_pyarray(py)
            .unbind(),
        residual: f.residual.0,
        residual_without: f.residual.1,
        records: f.records,
    }
}

fn clocks(clock: &PyReadonlyArray1<'_, i64>, m: usize) -> PyResult<Vec<usize>> {
    let c = clock.as_array();
    if c.len() != m {
        return Err(invalid(format!(
            "clock must have {m} entries (one per channel), got {}",
            c.len()
        )));
    }
    c.iter()
        .map(|&v| {
            usize::try_from(v).map_err(|_| invalid(format!("clock indices must be >= 0, got {v}")))
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn data(
    t: &PyReadonlyArray1<'_, f64>,
    y: &PyReadonlyArray2<'_, f64>,
    valid: &PyReadonlyArray1<'_, bool>,
    common: &PyReadonlyArray2<'_, f64>,
    directions: &PyReadonlyArray2<'_, f64>,
    clock: &PyReadonlyArray1<'_, i64>,
    start_from: usize,
    ridge: f64,
) -> PyResult<ClockData> {
    let (n, m) = (y.shape()[0], y.shape()[1]);
    let q = common.shape()[1];
    if common.shape()[0] != m || directions.shape() != [m, 3] {
        return Err(invalid(format!(
            "common must have shape ({m}, q) and directions ({m}, 3), got {:?} and {:?}",
            common.shape(),
            directions.shape()
        )));
    }
    check_memory(
        "y",
        bytes_of(n as f64, (m + 3 * 8 + 8) * 8),
        &format!("the timing statistics of {} records", g(n as f64)),
    )?;
    let cl = clocks(clock, m)?;
    let valid: Vec<bool> = valid.as_array().iter().copied().collect();
    ClockData::new(
        &vec1(t),
        &row_major(y, "y")?,
        &valid,
        m,
        &row_major(common, "common")?,
        q,
        &row_major(directions, "directions")?,
        &cl,
        start_from,
        ridge,
    )
    .map_err(|e| CoreError(e).into())
}

/// Fits rates and phases (and the drift) of the clocks; see `gfimu_core::timing::fit_clocks`.
/// Releases the GIL; Ctrl-C stops it.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (t, y, valid, common, directions, clock, start_from, ridge, period, rate_min, rate_max, rate_step, window, rounds))]
fn fit_clocks(
    py: Python<'_>,
    t: PyReadonlyArray1<'_, f64>,
    y: PyReadonlyArray2<'_, f64>,
    valid: PyReadonlyArray1<'_, bool>,
    common: PyReadonlyArray2<'_, f64>,
    directions: PyReadonlyArray2<'_, f64>,
    clock: PyReadonlyArray1<'_, i64>,
    start_from: usize,
    ridge: f64,
    period: f64,
    rate_min: f64,
    rate_max: f64,
    rate_step: f64,
    window: f64,
    rounds: usize,
) -> PyResult<ClockFitResult> {
    guard(|| {
        let d = data(
            &t,
            &y,
            &valid,
            &common,
            &directions,
            &clock,
            start_from,
            ridge,
        )?;
        let opts = ClockOptions {
            period,
            rate_min,
            rate_max,
            rate_step,
            window,
            rounds,
            ..ClockOptions::default()
        };
        let mut signals = Signals::new();
        let r = py.detach(|| timing::fit_clocks_with(&d, &opts, &mut || signals.keep_going()));
        let f = signals.result(r)?;
        Ok(result(py, f))
    })
}

/// Tracks phases and drift from known rate offsets; see `gfimu_core::timing::track_clocks`.
/// Releases the GIL; Ctrl-C stops it.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (t, y, valid, common, directions, clock, ridge, offsets, common_rate, period, window, common_rate_span))]
fn track_clocks(
    py: Python<'_>,
    t: PyReadonlyArray1<'_, f64>,
    y: PyReadonlyArray2<'_, f64>,
    valid: PyReadonlyArray1<'_, bool>,
    common: PyReadonlyArray2<'_, f64>,
    directions: PyReadonlyArray2<'_, f64>,
    clock: PyReadonlyArray1<'_, i64>,
    ridge: f64,
    offsets: PyReadonlyArray1<'_, f64>,
    common_rate: f64,
    period: f64,
    window: f64,
    common_rate_span: f64,
) -> PyResult<ClockFitResult> {
    guard(|| {
        let d = data(&t, &y, &valid, &common, &directions, &clock, 0, ridge)?;
        let opts = ClockOptions {
            period,
            window,
            common_rate_span,
            ..ClockOptions::default()
        };
        let off = vec1(&offsets);
        let mut signals = Signals::new();
        let r = py.detach(|| {
            timing::track_clocks_with(&d, &off, common_rate, &opts, &mut || signals.keep_going())
        });
        let f = signals.result(r)?;
        Ok(result(py, f))
    })
}

/// The residual power per record of data with the given ages `(n, K)` and without the timing
/// term: `(with, without)`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (t, y, valid, common, directions, clock, start_from, ridge, ages))]
fn clock_residuals(
    py: Python<'_>,
    t: PyReadonlyArray1<'_, f64>,
    y: PyReadonlyArray2<'_, f64>,
    valid: PyReadonlyArray1<'_, bool>,
    common: PyReadonlyArray2<'_, f64>,
    directions: PyReadonlyArray2<'_, f64>,
    clock: PyReadonlyArray1<'_, i64>,
    start_from: usize,
    ridge: f64,
    ages: PyReadonlyArray2<'_, f64>,
) -> PyResult<(f64, f64)> {
    guard(|| {
        let d = data(
            &t,
            &y,
            &valid,
            &common,
            &directions,
            &clock,
            start_from,
            ridge,
        )?;
        let a = row_major(&ages, "ages")?;
        let with = py.detach(|| d.residual_power(&a)).map_err(CoreError)?;
        Ok((with, d.residual_power_without()))
    })
}

/// The channels `y` moved to the record time with the ages `(n, K)`, `(n, M)`; see
/// `gfimu_core::timing::ClockData::at_record_time`. Releases the GIL.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (t, y, valid, common, directions, clock, start_from, ridge, ages))]
fn clock_at_record_time<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    y: PyReadonlyArray2<'py, f64>,
    valid: PyReadonlyArray1<'py, bool>,
    common: PyReadonlyArray2<'py, f64>,
    directions: PyReadonlyArray2<'py, f64>,
    clock: PyReadonlyArray1<'py, i64>,
    start_from: usize,
    ridge: f64,
    ages: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    guard(|| {
        let d = data(
            &t,
            &y,
            &valid,
            &common,
            &directions,
            &clock,
            start_from,
            ridge,
        )?;
        let (yv, dirs, a) = (
            row_major(&y, "y")?,
            row_major(&directions, "directions")?,
            row_major(&ages, "ages")?,
        );
        let cl = clocks(&clock, y.shape()[1])?;
        let out = py
            .detach(|| d.at_record_time(&yv, &dirs, &cl, &a))
            .map_err(CoreError)?;
        Ok(Array2::from_shape_vec((y.shape()[0], y.shape()[1]), out)
            .map_err(|e| invalid(e.to_string()))?
            .into_pyarray(py))
    })
}

/// Each channel's rotational rate of change `(n, M)`, m/s^3; see
/// `gfimu_core::timing::rotational_rate_of_change`.
#[pyfunction]
fn rotational_rate_of_change<'py>(
    py: Python<'py>,
    positions: PyReadonlyArray2<'py, f64>,
    directions: PyReadonlyArray2<'py, f64>,
    omega: PyReadonlyArray2<'py, f64>,
    omega_dot: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    guard(|| {
        let m = positions.shape()[0];
        let n = omega.shape()[0];
        let pos = fixed_rows::<3>(&positions, "positions", m)?;
        let dirs = fixed_rows::<3>(&directions, "directions", m)?;
        let (w, wd) = (
            row_major(&omega, "omega")?,
            row_major(&omega_dot, "omega_dot")?,
        );
        if omega.shape() != [n, 3] || omega_dot.shape() != [n, 3] {
            return Err(invalid(format!(
                "omega and omega_dot must have shape ({n}, 3), got {:?} and {:?}",
                omega.shape(),
                omega_dot.shape()
            )));
        }
        check_memory(
            "omega",
            bytes_of(n as f64, m * 8),
            &format!("the rates of change of {} samples", g(n as f64)),
        )?;
        let out = py
            .detach(|| timing::rotational_rate_of_change(&pos, &dirs, &w, &wd))
            .map_err(CoreError)?;
        Ok(Array2::from_shape_vec((n, m), out)
            .map_err(|e| invalid(e.to_string()))?
            .into_pyarray(py))
    })
}

/// The ages `(n, K)` of the sawtooth model at times `t`, s.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn clock_ages<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    period: f64,
    t0: f64,
    rate: PyReadonlyArray1<'py, f64>,
    phase: PyReadonlyArray1<'py, f64>,
    drift_t: PyReadonlyArray1<'py, f64>,
    drift: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    guard(|| {
        let model = ClockModel::new(period, t0, vec1(&rate), vec1(&phase))
            .and_then(|m| m.with_drift(vec1(&drift_t), vec1(&drift)))
            .map_err(CoreError)?;
        let (n, k) = (t.len(), model.n_clocks());
        check_memory(
            "t",
            bytes_of(n as f64, (k + 1) * 8),
            &format!("the ages at {} times", g(n as f64)),
        )?;
        let tv = vec1(&t);
        let mut out = vec![0.0; n * k];
        model.ages_into(&tv, &mut out).map_err(CoreError)?;
        Ok(Array2::from_shape_vec((n, k), out)
            .map_err(|e| invalid(e.to_string()))?
            .into_pyarray(py))
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ClockFitResult>()?;
    m.add_function(wrap_pyfunction!(fit_clocks, m)?)?;
    m.add_function(wrap_pyfunction!(track_clocks, m)?)?;
    m.add_function(wrap_pyfunction!(clock_residuals, m)?)?;
    m.add_function(wrap_pyfunction!(clock_ages, m)?)?;
    m.add_function(wrap_pyfunction!(clock_at_record_time, m)?)?;
    m.add_function(wrap_pyfunction!(rotational_rate_of_change, m)?)?;
    Ok(())
}
