//! Intervals at rest and array self-calibration (`gfimu_core::calibration`): conversion,
//! shape checks, GIL release.

use std::borrow::Cow;

use gfimu_core::calibration::Vec3;
use gfimu_core::calibration::gauge::{GaugeReference, ScaleGauge};
use gfimu_core::calibration::self_calibration::{
    BoardParameters, Estimate, Recording, Setup, Status, calibrate,
};
use gfimu_core::calibration::static_intervals::{StaticDetector, static_intervals as detect};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{CoreError, invalid};

/// A 2-D float table as one row-major slice and its shape.
fn table<'a>(arr: &'a PyReadonlyArray2<'_, f64>) -> (usize, usize, Cow<'a, [f64]>) {
    let shape = arr.shape();
    let data = match arr.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(arr.as_array().iter().copied().collect()),
    };
    (shape[0], shape[1], data)
}

/// An `(rows, 3)` array as vectors.
fn vec3s(arr: &PyReadonlyArray2<'_, f64>, name: &str, rows: usize) -> PyResult<Vec<Vec3>> {
    let (r, c, data) = table(arr);
    if r != rows || c != 3 {
        return Err(invalid(format!(
            "{name} must have shape ({rows}, 3), got ({r}, {c})"
        )));
    }
    Ok(data
        .chunks_exact(3)
        .map(|v| Vec3::new(v[0], v[1], v[2]))
        .collect())
}

fn vector(arr: &PyReadonlyArray1<'_, f64>, name: &str, len: usize) -> PyResult<Vec<f64>> {
    let v = arr.as_array().to_vec();
    if v.len() != len {
        return Err(invalid(format!(
            "{name} must have {len} entries, got {}",
            v.len()
        )));
    }
    Ok(v)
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

fn rows(v: &[Vec3]) -> Array2<f64> {
    Array2::from_shape_fn((v.len(), 3), |(i, k)| v[i][k])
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

/// Intervals at rest as a `(K, 2)` array of half-open sample ranges. Releases the GIL.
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
    let (n, na, a) = table(&accel);
    let g = gyro.as_ref().map(table);
    if let Some((ng, _, _)) = &g
        && *ng != n
    {
        return Err(invalid(format!(
            "gyro must have one row per accelerometer sample: {n} samples, {ng} rows"
        )));
    }
    let det = StaticDetector {
        window,
        threshold,
        floor_quantile,
        min_length,
        margin,
    };
    let iv = py
        .detach(|| {
            detect(
                &a,
                na,
                accel_range,
                g.as_ref().map(|(_, m, d)| (d.as_ref(), *m, gyro_range)),
                &det,
            )
        })
        .map_err(CoreError)?;
    Ok(Array2::from_shape_fn((iv.len(), 2), |(i, k)| {
        if k == 0 {
            iv[i].0 as i64
        } else {
            iv[i].1 as i64
        }
    })
    .into_pyarray(py))
}

/// Joint ML self-calibration; returns a dict of parameters, standard deviations, statuses,
/// noise and residual summaries. Releases the GIL.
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
) -> PyResult<Bound<'py, PyDict>> {
    let (n_samples, na, a) = table(&accel);
    let (gn, ng, gdata) = match gyro.as_ref() {
        Some(gy) => table(gy),
        None => (n_samples, 0, Cow::Owned(Vec::new())),
    };
    if gn != n_samples {
        return Err(invalid(format!(
            "gyro must have one row per accelerometer sample: {n_samples} samples, {gn} rows"
        )));
    }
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
        accel_bias: vector(&accel_bias, "accel_bias", na)?,
        position: vec3s(&position, "position", n_groups)?,
        gyro_vector: vec3s(&gyro_vector, "gyro_vector", ng)?,
        gyro_bias: vector(&gyro_bias, "gyro_bias", ng)?,
        gyro_delay: vector(&gyro_delay, "gyro_delay", n_delay)?,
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
    let cal = py.detach(|| calibrate(&rec, &setup)).map_err(CoreError)?;
    let sm = cal.summary(&estimate);
    let p = &cal.parameters;
    let d = PyDict::new(py);
    d.set_item("accel_vector", rows(&p.accel_vector).into_pyarray(py))?;
    d.set_item("accel_bias", p.accel_bias.clone().into_pyarray(py))?;
    d.set_item("position", rows(&p.position).into_pyarray(py))?;
    d.set_item("gyro_vector", rows(&p.gyro_vector).into_pyarray(py))?;
    d.set_item("gyro_bias", p.gyro_bias.clone().into_pyarray(py))?;
    d.set_item("gyro_delay", p.gyro_delay.clone().into_pyarray(py))?;
    d.set_item("accel_gain", sm.accel_gain.into_pyarray(py))?;
    d.set_item("accel_gain_std", sm.accel_gain_std.into_pyarray(py))?;
    d.set_item(
        "accel_direction",
        rows(&sm.accel_direction).into_pyarray(py),
    )?;
    d.set_item(
        "accel_direction_std",
        rows(&sm.accel_direction_std).into_pyarray(py),
    )?;
    d.set_item(
        "accel_vector_status",
        status_codes(&sm.accel_vector_status).into_pyarray(py),
    )?;
    d.set_item("accel_bias_std", sm.accel_bias_std.into_pyarray(py))?;
    d.set_item(
        "accel_bias_status",
        status_codes(&sm.accel_bias_status).into_pyarray(py),
    )?;
    d.set_item("position_std", rows(&sm.position_std).into_pyarray(py))?;
    d.set_item(
        "position_status",
        status_codes(&sm.position_status).into_pyarray(py),
    )?;
    d.set_item("gyro_gain", sm.gyro_gain.into_pyarray(py))?;
    d.set_item("gyro_gain_std", sm.gyro_gain_std.into_pyarray(py))?;
    d.set_item("gyro_direction", rows(&sm.gyro_direction).into_pyarray(py))?;
    d.set_item(
        "gyro_direction_std",
        rows(&sm.gyro_direction_std).into_pyarray(py),
    )?;
    d.set_item(
        "gyro_vector_status",
        status_codes(&sm.gyro_vector_status).into_pyarray(py),
    )?;
    d.set_item("gyro_bias_std", sm.gyro_bias_std.into_pyarray(py))?;
    d.set_item(
        "gyro_bias_status",
        status_codes(&sm.gyro_bias_status).into_pyarray(py),
    )?;
    d.set_item("gyro_delay_std", sm.gyro_delay_std.into_pyarray(py))?;
    d.set_item(
        "gyro_delay_status",
        status_codes(&sm.gyro_delay_status).into_pyarray(py),
    )?;
    let ix = &cal.index;
    d.set_item(
        "index_accel_vector",
        index_array(&ix.accel_vector).into_pyarray(py),
    )?;
    d.set_item(
        "index_accel_bias",
        index_array(&ix.accel_bias).into_pyarray(py),
    )?;
    d.set_item("index_position", index_array(&ix.position).into_pyarray(py))?;
    d.set_item(
        "index_gyro_vector",
        index_array(&ix.gyro_vector).into_pyarray(py),
    )?;
    d.set_item(
        "index_gyro_bias",
        index_array(&ix.gyro_bias).into_pyarray(py),
    )?;
    d.set_item(
        "index_gyro_delay",
        index_array(&ix.gyro_delay).into_pyarray(py),
    )?;
    let np = ix.len;
    let cov = &cal.fisher.covariance;
    d.set_item(
        "covariance",
        Array2::from_shape_fn((np, np), |(i, k)| cov[(i, k)]).into_pyarray(py),
    )?;
    d.set_item(
        "identifiable",
        cal.fisher.identifiable.clone().into_pyarray(py),
    )?;
    d.set_item("null_directions", cal.fisher.null_directions)?;
    d.set_item("accel_static_sd", cal.accel_static_sd.into_pyarray(py))?;
    d.set_item("gyro_static_sd", cal.gyro_static_sd.into_pyarray(py))?;
    d.set_item("accel_dynamic_sd", cal.accel_dynamic_sd.into_pyarray(py))?;
    d.set_item("gyro_dynamic_sd", cal.gyro_dynamic_sd.into_pyarray(py))?;
    d.set_item("static_rms", cal.static_rms)?;
    d.set_item("static_gyro_rms", cal.static_gyro_rms)?;
    d.set_item("dynamic_rms", cal.dynamic_rms)?;
    d.set_item("dynamic_gyro_rms", cal.dynamic_gyro_rms)?;
    d.set_item("static_variance_factor", cal.static_variance_factor)?;
    d.set_item(
        "accel_static_factor",
        cal.accel_static_factor.clone().into_pyarray(py),
    )?;
    d.set_item(
        "accel_static_rms",
        cal.accel_static_rms.clone().into_pyarray(py),
    )?;
    d.set_item("static_forces", rows(&cal.static_forces).into_pyarray(py))?;
    d.set_item(
        "dynamic_samples",
        cal.dynamic_samples
            .iter()
            .map(|&i| i as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    let w: Vec<Vec3> = cal.motion.iter().map(|m| m.w).collect();
    let wd: Vec<Vec3> = cal.motion.iter().map(|m| m.a).collect();
    let sf: Vec<Vec3> = cal.motion.iter().map(|m| m.s).collect();
    d.set_item("dynamic_omega", rows(&w).into_pyarray(py))?;
    d.set_item("dynamic_omega_dot", rows(&wd).into_pyarray(py))?;
    d.set_item("dynamic_specific_force", rows(&sf).into_pyarray(py))?;
    d.set_item("gauge_rotation", cal.gauges.rotation)?;
    d.set_item("gauge_translation", cal.gauges.translation)?;
    d.set_item(
        "gauge_scale",
        match cal.gauges.scale {
            Some(ScaleGauge::GyroGain) => "gyro",
            Some(ScaleGauge::Positions) => "positions",
            None => "",
        },
    )?;
    d.set_item("iterations", cal.iterations)?;
    d.set_item("converged", cal.converged)?;
    d.set_item("cost", cal.cost)?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(static_intervals, m)?)?;
    m.add_function(wrap_pyfunction!(self_calibrate, m)?)?;
    Ok(())
}
