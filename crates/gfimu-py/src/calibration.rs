//! Intervals at rest and array self-calibration (`gfimu_core::calibration`): conversion,
//! shape checks, GIL release.

use std::borrow::Cow;

use gfimu_core::calibration::Vec3;
use gfimu_core::calibration::gauge::{GaugeReference, ScaleGauge};
use gfimu_core::calibration::self_calibration::{
    BoardParameters, Estimate, Motion, Recording, Setup, Status, calibrate_with,
};
use gfimu_core::calibration::static_intervals::{StaticDetector, static_intervals_with as detect};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::convert::{entries, fixed_rows, row_major, rows_array};
use crate::errors::invalid;
use crate::guard::{Signals, bytes_of, check_memory, g, guard};

/// A 2-D float table (named `name` in errors) as one row-major slice and its shape.
fn table<'a>(
    arr: &'a PyReadonlyArray2<'_, f64>,
    name: &str,
) -> PyResult<(usize, usize, Cow<'a, [f64]>)> {
    let shape = arr.shape();
    Ok((shape[0], shape[1], row_major(arr, name)?))
}

/// An `(rows, 3)` array as vectors.
fn vec3s(arr: &PyReadonlyArray2<'_, f64>, name: &str, rows: usize) -> PyResult<Vec<Vec3>> {
    Ok(fixed_rows::<3>(arr, name, rows)?
        .into_iter()
        .map(Vec3::from)
        .collect())
}

fn indices(arr: &PyReadonlyArray1<'_, i64>, name: &str, len: usize) -> PyResult<Vec<usize>> {
    let v = arr.as_array();
    if v.len() != len {
        return Err(invalid(format!(
            "{name} must have {len} entries, got {}",
            v.len()
        )));
    }
    v.iter()
        .map(|&x| usize::try_from(x).map_err(|_| invalid(format!("{name} must be non-negative"))))
        .collect()
}

fn status_codes(v: &[Status]) -> Vec<u8> {
    v.iter()
        .map(|s| match s {
            Status::Estimated => 0,
            Status::NotIdentifiable => 1,
            Status::Held => 2,
        })
        .collect()
}

fn index_array(v: &[Option<usize>]) -> Vec<i64> {
    v.iter().map(|i| i.map_or(-1, |i| i as i64)).collect()
}

/// The result of the joint self-calibration: the board parameters, their gains, directions and
/// standard deviations with how each came about (0 estimated, 1 not identifiable, 2 held),
/// where each parameter sits in the covariance (-1: not free), the noise and residual
/// summaries, the motion of the dynamic samples and the gauges.
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct SelfCalibration {
    accel_vector: Py<PyArray2<f64>>,
    accel_bias: Py<PyArray1<f64>>,
    position: Py<PyArray2<f64>>,
    gyro_vector: Py<PyArray2<f64>>,
    gyro_bias: Py<PyArray1<f64>>,
    gyro_delay: Py<PyArray1<f64>>,
    accel_gain: Py<PyArray1<f64>>,
    accel_gain_std: Py<PyArray1<f64>>,
    accel_direction: Py<PyArray2<f64>>,
    accel_direction_std: Py<PyArray2<f64>>,
    accel_vector_status: Py<PyArray1<u8>>,
    accel_bias_std: Py<PyArray1<f64>>,
    accel_bias_status: Py<PyArray1<u8>>,
    position_std: Py<PyArray2<f64>>,
    position_status: Py<PyArray1<u8>>,
    gyro_gain: Py<PyArray1<f64>>,
    gyro_gain_std: Py<PyArray1<f64>>,
    gyro_direction: Py<PyArray2<f64>>,
    gyro_direction_std: Py<PyArray2<f64>>,
    gyro_vector_status: Py<PyArray1<u8>>,
    gyro_bias_std: Py<PyArray1<f64>>,
    gyro_bias_status: Py<PyArray1<u8>>,
    gyro_delay_std: Py<PyArray1<f64>>,
    gyro_delay_status: Py<PyArray1<u8>>,
    index_accel_vector: Py<PyArray1<i64>>,
    index_accel_bias: Py<PyArray1<i64>>,
    index_position: Py<PyArray1<i64>>,
    index_gyro_vector: Py<PyArray1<i64>>,
    index_gyro_bias: Py<PyArray1<i64>>,
    index_gyro_delay: Py<PyArray1<i64>>,
    covariance: Py<PyArray2<f64>>,
    identifiable: Py<PyArray1<bool>>,
    null_directions: usize,
    accel_static_sd: Py<PyArray1<f64>>,
    gyro_static_sd: Py<PyArray1<f64>>,
    accel_dynamic_sd: Py<PyArray1<f64>>,
    gyro_dynamic_sd: Py<PyArray1<f64>>,
    static_rms: f64,
    static_gyro_rms: f64,
    dynamic_rms: f64,
    dynamic_gyro_rms: f64,
    static_variance_factor: f64,
    accel_static_factor: Py<PyArray1<f64>>,
    accel_static_rms: Py<PyArray1<f64>>,
    static_forces: Py<PyArray2<f64>>,
    dynamic_samples: Py<PyArray1<i64>>,
    dynamic_omega: Py<PyArray2<f64>>,
    dynamic_omega_dot: Py<PyArray2<f64>>,
    dynamic_specific_force: Py<PyArray2<f64>>,
    gauge_rotation: bool,
    gauge_translation: bool,
    gauge_scale: &'static str,
    iterations: usize,
    converged: bool,
    cost: f64,
}

/// Intervals at rest as a `(K, 2)` array of half-open sample ranges. Releases the GIL;
/// Ctrl-C stops it.
#[pyfunction]
#[pyo3(signature = (accel, accel_range, gyro, gyro_range, *, window, threshold, floor_quantile, min_length, margin))]
#[allow(clippy::too_many_arguments)]
fn static_intervals<'py>(
    py: Python<'py>,
    accel: PyReadonlyArray2<'py, f64>,
    accel_range: f64,
    gyro: Option<PyReadonlyArray2<'py, f64>>,
    gyro_range: f64,
    window: usize,
    threshold: f64,
    floor_quantile: f64,
    min_length: usize,
    margin: usize,
) -> PyResult<Bound<'py, numpy::PyArray2<i64>>> {
    guard(|| {
        static_intervals_checked(
            py,
            &accel,
            accel_range,
            gyro.as_ref(),
            gyro_range,
            &StaticDetector {
                window,
                threshold,
                floor_quantile,
                min_length,
                margin,
            },
        )
    })
}

fn static_intervals_checked<'py>(
    py: Python<'py>,
    accel: &PyReadonlyArray2<'py, f64>,
    accel_range: f64,
    gyro: Option<&PyReadonlyArray2<'py, f64>>,
    gyro_range: f64,
    det: &StaticDetector,
) -> PyResult<Bound<'py, numpy::PyArray2<i64>>> {
    let (n, na, a) = table(accel, "accel")?;
    let gy = gyro.map(|g| table(g, "gyro")).transpose()?;
    if let Some((ng, _, _)) = &gy
        && *ng != n
    {
        return Err(invalid(format!(
            "gyro must have one row per accelerometer sample: {n} samples, {ng} rows"
        )));
    }
    let mut signals = Signals::new();
    let result = py.detach(|| {
        detect(
            &a,
            na,
            accel_range,
            gy.as_ref().map(|(_, m, d)| (d.as_ref(), *m, gyro_range)),
            det,
            &mut || signals.keep_going(),
        )
    });
    let iv = signals.result(result)?;
    Ok(Array2::from_shape_fn((iv.len(), 2), |(i, k)| {
        if k == 0 {
            iv[i].0 as i64
        } else {
            iv[i].1 as i64
        }
    })
    .into_pyarray(py))
}

/// Joint ML self-calibration. Releases the GIL; Ctrl-C stops it.
#[pyfunction]
#[pyo3(signature = (
    accel, accel_range, gyro, gyro_range, intervals, accel_group, gyro_delay_group,
    accel_vector, accel_bias, position, gyro_vector, gyro_bias, gyro_delay,
    reference_directions, reference_positions, reference_gyro_vectors, position_class,
    *, estimate_accel_vector, estimate_position, estimate_gyro_vector, estimate_gyro_delay,
    dynamic, min_rich_samples, scale_gauge, gravity, max_iterations, tolerance, variance_rounds
))]
#[allow(clippy::too_many_arguments)]
fn self_calibrate<'py>(
    py: Python<'py>,
    accel: PyReadonlyArray2<'py, f64>,
    accel_range: f64,
    gyro: Option<PyReadonlyArray2<'py, f64>>,
    gyro_range: f64,
    intervals: PyReadonlyArray2<'py, i64>,
    accel_group: PyReadonlyArray1<'py, i64>,
    gyro_delay_group: PyReadonlyArray1<'py, i64>,
    accel_vector: PyReadonlyArray2<'py, f64>,
    accel_bias: PyReadonlyArray1<'py, f64>,
    position: PyReadonlyArray2<'py, f64>,
    gyro_vector: PyReadonlyArray2<'py, f64>,
    gyro_bias: PyReadonlyArray1<'py, f64>,
    gyro_delay: PyReadonlyArray1<'py, f64>,
    reference_directions: PyReadonlyArray2<'py, f64>,
    reference_positions: PyReadonlyArray2<'py, f64>,
    reference_gyro_vectors: PyReadonlyArray2<'py, f64>,
    position_class: PyReadonlyArray1<'py, i64>,
    estimate_accel_vector: bool,
    estimate_position: bool,
    estimate_gyro_vector: bool,
    estimate_gyro_delay: bool,
    dynamic: bool,
    min_rich_samples: usize,
    scale_gauge: &str,
    gravity: f64,
    max_iterations: usize,
    tolerance: f64,
    variance_rounds: usize,
) -> PyResult<SelfCalibration> {
    guard(|| {
        let (n_samples, na, a) = table(&accel, "accel")?;
        let (gn, ng, gdata) = match gyro.as_ref() {
            Some(gy) => table(gy, "gyro")?,
            None => (n_samples, 0, Cow::Owned(Vec::new())),
        };
        if gn != n_samples {
            return Err(invalid(format!(
                "gyro must have one row per accelerometer sample: {n_samples} samples, {gn} rows"
            )));
        }
        // The normal equations of the parameters (a few p x p matrices) and the per-sample
        // buffers of the motion and the residuals.
        let n_params = 4 * (na + ng) + 3 * position.shape()[0] + gyro_delay.as_array().len();
        check_memory(
            "accel",
            bytes_of((n_params * n_params) as f64, 4 * 8)
                + bytes_of(n_samples as f64, (na + ng + 9) * 4 * 8),
            &format!(
                "the calibration of {} parameters over {} samples",
                g(n_params as f64),
                g(n_samples as f64)
            ),
        )?;
        let iv_shape = intervals.shape();
        if iv_shape[1] != 2 {
            return Err(invalid("intervals must have shape (K, 2)"));
        }
        let iv: Vec<(usize, usize)> = intervals
            .as_array()
            .rows()
            .into_iter()
            .map(|r| {
                let ok = r[0] >= 0 && r[1] >= 0;
                ok.then(|| (r[0] as usize, r[1] as usize))
                    .ok_or_else(|| invalid("intervals must be non-negative sample indices"))
            })
            .collect::<PyResult<_>>()?;
        let groups = indices(&accel_group, "accel_group", na)?;
        let delay_groups = indices(&gyro_delay_group, "gyro_delay_group", ng)?;
        let n_groups = position.shape()[0];
        let n_delay = gyro_delay.as_array().len();
        let start = BoardParameters {
            accel_vector: vec3s(&accel_vector, "accel_vector", na)?,
            accel_bias: entries(&accel_bias, "accel_bias", na)?,
            position: vec3s(&position, "position", n_groups)?,
            gyro_vector: vec3s(&gyro_vector, "gyro_vector", ng)?,
            gyro_bias: entries(&gyro_bias, "gyro_bias", ng)?,
            gyro_delay: entries(&gyro_delay, "gyro_delay", n_delay)?,
        };
        let reference = GaugeReference {
            accel_direction: vec3s(&reference_directions, "reference_directions", na)?,
            position: vec3s(&reference_positions, "reference_positions", n_groups)?,
            gyro_vector: vec3s(&reference_gyro_vectors, "reference_gyro_vectors", ng)?,
            position_class: indices(&position_class, "position_class", n_groups)?,
        };
        let scale_gauge = match scale_gauge {
            "gyro" => ScaleGauge::GyroGain,
            "positions" => ScaleGauge::Positions,
            other => {
                return Err(invalid(format!(
                    "scale_gauge must be 'gyro' or 'positions', got {other:?}"
                )));
            }
        };
        let estimate = Estimate {
            accel_vector: estimate_accel_vector,
            position: estimate_position,
            gyro_vector: estimate_gyro_vector,
            gyro_delay: estimate_gyro_delay,
            dynamic,
        };
        let setup = Setup {
            intervals: iv,
            accel_group: groups,
            gyro_delay_group: delay_groups,
            start,
            reference,
            estimate,
            scale_gauge,
            gravity,
            max_iterations,
            tolerance,
            variance_rounds,
            min_rich_samples,
        };
        let rec = Recording {
            accel: &a,
            n_accel: na,
            accel_range,
            gyro: &gdata,
            n_gyro: ng,
            gyro_range,
        };
        let mut signals = Signals::new();
        let result = py.detach(|| calibrate_with(&rec, &setup, &mut || signals.keep_going()));
        let cal = signals.result(result)?;
        let sm = cal.summary(&estimate);
        let p = &cal.parameters;
        let ix = &cal.index;
        let np = ix.len;
        let cov = &cal.fisher.covariance;
        let motion = |f: fn(&Motion) -> Vec3| -> Vec<Vec3> { cal.motion.iter().map(f).collect() };
        let arr = |v: &[f64]| v.to_vec().into_pyarray(py).unbind();
        let codes = |v: &[Status]| status_codes(v).into_pyarray(py).unbind();
        let at = |v: &[Option<usize>]| index_array(v).into_pyarray(py).unbind();
        Ok(SelfCalibration {
            accel_vector: rows_array(py, &p.accel_vector),
            accel_bias: arr(&p.accel_bias),
            position: rows_array(py, &p.position),
            gyro_vector: rows_array(py, &p.gyro_vector),
            gyro_bias: arr(&p.gyro_bias),
            gyro_delay: arr(&p.gyro_delay),
            accel_gain: arr(&sm.accel_gain),
            accel_gain_std: arr(&sm.accel_gain_std),
            accel_direction: rows_array(py, &sm.accel_direction),
            accel_direction_std: rows_array(py, &sm.accel_direction_std),
            accel_vector_status: codes(&sm.accel_vector_status),
            accel_bias_std: arr(&sm.accel_bias_std),
            accel_bias_status: codes(&sm.accel_bias_status),
            position_std: rows_array(py, &sm.position_std),
            position_status: codes(&sm.position_status),
            gyro_gain: arr(&sm.gyro_gain),
            gyro_gain_std: arr(&sm.gyro_gain_std),
            gyro_direction: rows_array(py, &sm.gyro_direction),
            gyro_direction_std: rows_array(py, &sm.gyro_direction_std),
            gyro_vector_status: codes(&sm.gyro_vector_status),
            gyro_bias_std: arr(&sm.gyro_bias_std),
            gyro_bias_status: codes(&sm.gyro_bias_status),
            gyro_delay_std: arr(&sm.gyro_delay_std),
            gyro_delay_status: codes(&sm.gyro_delay_status),
            index_accel_vector: at(&ix.accel_vector),
            index_accel_bias: at(&ix.accel_bias),
            index_position: at(&ix.position),
            index_gyro_vector: at(&ix.gyro_vector),
            index_gyro_bias: at(&ix.gyro_bias),
            index_gyro_delay: at(&ix.gyro_delay),
            covariance: Array2::from_shape_fn((np, np), |(i, k)| cov[(i, k)])
                .into_pyarray(py)
                .unbind(),
            identifiable: cal.fisher.identifiable.clone().into_pyarray(py).unbind(),
            null_directions: cal.fisher.null_directions,
            accel_static_sd: arr(&cal.accel_static_sd),
            gyro_static_sd: arr(&cal.gyro_static_sd),
            accel_dynamic_sd: arr(&cal.accel_dynamic_sd),
            gyro_dynamic_sd: arr(&cal.gyro_dynamic_sd),
            static_rms: cal.static_rms,
            static_gyro_rms: cal.static_gyro_rms,
            dynamic_rms: cal.dynamic_rms,
            dynamic_gyro_rms: cal.dynamic_gyro_rms,
            static_variance_factor: cal.static_variance_factor,
            accel_static_factor: arr(&cal.accel_static_factor),
            accel_static_rms: arr(&cal.accel_static_rms),
            static_forces: rows_array(py, &cal.static_forces),
            dynamic_samples: cal
                .dynamic_samples
                .iter()
                .map(|&i| i as i64)
                .collect::<Vec<_>>()
                .into_pyarray(py)
                .unbind(),
            dynamic_omega: rows_array(py, &motion(|m| m.w)),
            dynamic_omega_dot: rows_array(py, &motion(|m| m.a)),
            dynamic_specific_force: rows_array(py, &motion(|m| m.s)),
            gauge_rotation: cal.gauges.rotation,
            gauge_translation: cal.gauges.translation,
            gauge_scale: match cal.gauges.scale {
                Some(ScaleGauge::GyroGain) => "gyro",
                Some(ScaleGauge::Positions) => "positions",
                None => "",
            },
            iterations: cal.iterations,
            converged: cal.converged,
            cost: cal.cost,
        })
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<SelfCalibration>()?;
    m.add_function(wrap_pyfunction!(static_intervals, m)?)?;
    m.add_function(wrap_pyfunction!(self_calibrate, m)?)?;
    Ok(())
}
