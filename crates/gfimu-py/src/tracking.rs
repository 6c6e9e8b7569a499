//! The rate of a recorded array: the tracker, its smoother and snapshot ML over a whole
//! recording (GIL released, Ctrl-C checked).

use gfimu_core::tracking::series::{RateSeries, Samples, plane_mirror, snapshot_series, track};
use gfimu_core::tracking::{NoiseModel, RateTracker, TrackerOptions, TrackingModel, gyro_row};
use numpy::ndarray::{Array1, Array3};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::convert::{rows_array, rows3, table, vec1};
use crate::errors::{CoreError, invalid};
use crate::guard::{Signals, bytes_of, check_memory, guard};

/// The rate of a recording: `omega`, `omega_dot` (n, 3), `covariance` (n, 3, 3), the
/// normalised `residual`, the noise scale `gamma` and the `flags` (n,) of every sample.
#[pyclass(frozen, get_all, name = "RateSeries", module = "gfimu._core")]
pub struct PyRateSeries {
    omega: Py<PyArray2<f64>>,
    omega_dot: Py<PyArray2<f64>>,
    covariance: Py<PyArray3<f64>>,
    residual: Py<PyArray1<f64>>,
    gamma: Py<PyArray1<f64>>,
    flags: Py<PyArray1<u8>>,
}

/// The gyro rows and readings, checked against the number of samples.
fn gyro_table(
    n: usize,
    gyro: Option<&PyReadonlyArray2<'_, f64>>,
    directions: Option<&PyReadonlyArrayDyn<'_, f64>>,
    sd: Option<&PyReadonlyArray1<'_, f64>>,
    range: f64,
) -> PyResult<Option<(Vec<f64>, Vec<f64>)>> {
    let Some(gyro) = gyro else {
        return Ok(None);
    };
    let (Some(directions), Some(sd)) = (directions, sd) else {
        return Err(invalid(
            "gyro readings need gyro_directions and gyro_sd (one per gyro channel)",
        ));
    };
    let (_, dirs) = rows3(directions, "gyro_directions", 1)?;
    let m = dirs.len();
    if gyro.shape()[0] != n {
        return Err(invalid(format!(
            "gyro must have one row per sample ({n}), got shape {:?}",
            gyro.shape()
        )));
    }
    if sd.len() != m {
        return Err(invalid(format!(
            "gyro_sd must have one value per gyro channel ({m}), got {}",
            sd.len()
        )));
    }
    let sd = sd.as_array();
    let mut rows = Vec::with_capacity(m * 5);
    for (j, d) in dirs.iter().enumerate() {
        rows.extend_from_slice(&gyro_row(d, sd[j], range).map_err(CoreError)?);
    }
    Ok(Some((rows, table(gyro, "gyro", m)?.1.into_owned())))
}

/// The model and the channel positions.
type ModelAndPositions = (TrackingModel<Vec<f64>>, Vec<[f64; 3]>);

fn model_of(
    positions: &PyReadonlyArrayDyn<'_, f64>,
    directions: &PyReadonlyArrayDyn<'_, f64>,
    accel_sd: &PyReadonlyArray1<'_, f64>,
) -> PyResult<ModelAndPositions> {
    let (_, pos) = rows3(positions, "positions", 1)?;
    let (_, dir) = rows3(directions, "directions", 1)?;
    let sd = vec1(accel_sd);
    Ok((TrackingModel::new(&pos, &dir, &sd).map_err(CoreError)?, pos))
}

fn series(py: Python<'_>, s: RateSeries) -> PyRateSeries {
    let n = s.omega.len();
    let cov = Array3::from_shape_fn((n, 3, 3), |(k, i, j)| s.covariance[k][i][j]);
    PyRateSeries {
        omega: rows_array(py, &s.omega),
        omega_dot: rows_array(py, &s.omega_dot),
        covariance: cov.into_pyarray(py).unbind(),
        residual: Array1::from(s.residual).into_pyarray(py).unbind(),
        gamma: Array1::from(s.gamma).into_pyarray(py).unbind(),
        flags: Array1::from(s.flags).into_pyarray(py).unbind(),
    }
}

/// The tracker (and, with `smooth`, the smoother) over a recording. `x0` (6,) and `p0` (6, 6)
/// are the initial `[w; wdot]` and its covariance.
#[pyfunction]
#[pyo3(signature = (positions, directions, accel_sd, accel, fs, x0, p0, *, gyro = None, gyro_directions = None, gyro_sd = None, gyro_range = f64::INFINITY, jerk_psd, rate_noise, wdot_noise, noise, noise_gain, noise_floor, noise_per_rate, iterations, smooth))]
#[allow(clippy::too_many_arguments)]
fn track_rates<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    accel_sd: PyReadonlyArray1<'py, f64>,
    accel: PyReadonlyArray2<'py, f64>,
    fs: f64,
    x0: PyReadonlyArray1<'py, f64>,
    p0: PyReadonlyArray2<'py, f64>,
    gyro: Option<PyReadonlyArray2<'py, f64>>,
    gyro_directions: Option<PyReadonlyArrayDyn<'py, f64>>,
    gyro_sd: Option<PyReadonlyArray1<'py, f64>>,
    gyro_range: f64,
    jerk_psd: f64,
    rate_noise: f64,
    wdot_noise: f64,
    noise: &str,
    noise_gain: f64,
    noise_floor: f64,
    noise_per_rate: f64,
    iterations: u32,
    smooth: bool,
) -> PyResult<PyRateSeries> {
    guard(|| {
        let (model, _) = model_of(&positions, &directions, &accel_sd)?;
        let n_ch = model.n_channels();
        let n = accel.shape()[0];
        // The outputs, and with the smoother every sample's prior and posterior.
        let per_sample = (3 + 3 + 9 + 3) * 8 + if smooth { 84 * 8 } else { 0 };
        check_memory(
            "accel",
            bytes_of(n as f64, per_sample),
            &format!("the rates of {n} samples"),
        )?;
        let noise = match noise {
            "static" => NoiseModel::Static,
            "adaptive" => NoiseModel::Adaptive { gain: noise_gain },
            "motion" => NoiseModel::Motion {
                floor: noise_floor,
                per_rate: noise_per_rate,
            },
            other => {
                return Err(invalid(format!(
                    "noise must be 'static', 'adaptive' or 'motion', got {other:?}"
                )));
            }
        };
        let options = TrackerOptions {
            fs,
            jerk_psd,
            rate_noise,
            wdot_noise,
            noise,
            iterations,
        };
        if x0.len() != 6 || p0.shape() != [6, 6] {
            return Err(invalid("x0 must have 6 entries and p0 shape (6, 6)"));
        }
        let xv = x0.as_array();
        let pv = p0.as_array();
        let x0 = core::array::from_fn(|i| xv[i]);
        let p0 = core::array::from_fn(|i| core::array::from_fn(|j| pv[(i, j)]));
        let mut tracker = RateTracker::new(model, options, x0, p0).map_err(CoreError)?;
        let (_, y) = table(&accel, "accel", n_ch)?;
        let g = gyro_table(
            n,
            gyro.as_ref(),
            gyro_directions.as_ref(),
            gyro_sd.as_ref(),
            gyro_range,
        )?;
        let mut signals = Signals::new();
        let out = py.detach(|| {
            let samples = Samples {
                accel: &y,
                gyro: g.as_ref().map(|(r, z)| (r.as_slice(), z.as_slice())),
                timing: None,
            };
            track(&mut tracker, &samples, smooth, &mut || signals.keep_going())
        });
        Ok(series(py, signals.result(out)?))
    })
}

/// Snapshot ML over a recording, the sign carried from `omega0` sample to sample, or each
/// sample started from `guide` (n, 3) (with the mirror image of a near-planar array tried too).
#[pyfunction]
#[pyo3(signature = (positions, directions, accel_sd, accel, fs, omega0, *, gyro = None, gyro_directions = None, gyro_sd = None, gyro_range = f64::INFINITY, guide = None, iterations = 20))]
#[allow(clippy::too_many_arguments)]
fn snapshot_rates<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    accel_sd: PyReadonlyArray1<'py, f64>,
    accel: PyReadonlyArray2<'py, f64>,
    fs: f64,
    omega0: PyReadonlyArray1<'py, f64>,
    gyro: Option<PyReadonlyArray2<'py, f64>>,
    gyro_directions: Option<PyReadonlyArrayDyn<'py, f64>>,
    gyro_sd: Option<PyReadonlyArray1<'py, f64>>,
    gyro_range: f64,
    guide: Option<PyReadonlyArray2<'py, f64>>,
    iterations: u32,
) -> PyResult<PyRateSeries> {
    guard(|| {
        if !(fs.is_finite() && fs > 0.0) {
            return Err(invalid(format!(
                "fs must be positive and finite (Hz), got {fs}"
            )));
        }
        if !(1..=100).contains(&iterations) {
            return Err(invalid(format!(
                "iterations must be between 1 and 100, got {iterations}"
            )));
        }
        let (model, pos) = model_of(&positions, &directions, &accel_sd)?;
        let n_ch = model.n_channels();
        let n = accel.shape()[0];
        check_memory(
            "accel",
            bytes_of(n as f64, 18 * 8),
            &format!("the rates of {n} samples"),
        )?;
        if omega0.len() != 3 {
            return Err(invalid("omega0 must have 3 entries (rad/s)"));
        }
        let w0 = omega0.as_array();
        let w0 = [w0[0], w0[1], w0[2]];
        let (_, y) = table(&accel, "accel", n_ch)?;
        let g = gyro_table(
            n,
            gyro.as_ref(),
            gyro_directions.as_ref(),
            gyro_sd.as_ref(),
            gyro_range,
        )?;
        let images: Vec<_> = plane_mirror(&pos, 0.2).into_iter().collect();
        let guide: Option<Vec<[f64; 3]>> = match &guide {
            Some(gd) => {
                let (_, v) = table(gd, "guide", 3)?;
                Some(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
            }
            None => None,
        };
        let mut signals = Signals::new();
        let out = py.detach(|| {
            let samples = Samples {
                accel: &y,
                gyro: g.as_ref().map(|(r, z)| (r.as_slice(), z.as_slice())),
                timing: None,
            };
            snapshot_series(
                &model,
                &samples,
                w0,
                1.0 / fs,
                &images,
                guide.as_deref(),
                iterations,
                &mut || signals.keep_going(),
            )
        });
        Ok(series(py, signals.result(out)?))
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRateSeries>()?;
    m.add_function(wrap_pyfunction!(track_rates, m)?)?;
    m.add_function(wrap_pyfunction!(snapshot_rates, m)?)?;
    m.add("TRACK_USED", gfimu_core::tracking::track_flags::USED)?;
    m.add("TRACK_DROPPED", gfimu_core::tracking::track_flags::DROPPED)?;
    m.add("TRACK_HELD", gfimu_core::tracking::track_flags::HELD)?;
    m.add("TRACK_GYRO", gfimu_core::tracking::track_flags::GYRO)?;
    Ok(())
}
