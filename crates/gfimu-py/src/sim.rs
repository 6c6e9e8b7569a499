//! Trajectories and the simulator (`gfimu_core::sim`).

use gfimu_core::model::N_VARIABLES;
use gfimu_core::sim::{
    self, AccelErrors, AngleProfile, GyroErrors, Motion, SampledMotion, SimConfig, SimOutput,
    Trajectory,
};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArray1,
    PyReadonlyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::convert::{empty, layout_from, parse_gyro_axes, rows_array, rows3, vec1};
use crate::errors::{CoreError, invalid};
use crate::guard::{Signals, bytes_of, check_memory, guard};

/// Column order of the accelerometer error table passed by the Python layer (one row per sensor).
pub const ACCEL_FIELDS: [&str; 17] = [
    "bias",
    "bias_sd",
    "vrw",
    "bias_instability",
    "bias_instability_tau",
    "scale_factor",
    "scale_factor_sd",
    "misalignment_x",
    "misalignment_y",
    "misalignment_z",
    "misalignment_sd",
    "position_error_x",
    "position_error_y",
    "position_error_z",
    "position_error_sd",
    "quantization",
    "range",
];

/// Column order of the gyro error table (one row per axis x, y, z).
pub const GYRO_FIELDS: [&str; 4] = ["arw", "bias", "bias_sd", "range"];

/// The exact motion of a trajectory at given times: `omega`, `omega_dot`, `f` (n, 3), and the
/// times it is defined between.
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct TrajectoryMotion {
    omega: Py<PyArray2<f64>>,
    omega_dot: Py<PyArray2<f64>>,
    f: Py<PyArray2<f64>>,
    start: f64,
    end: f64,
}

/// A simulated run: the samples (`t`, `y`, `truth`, `omega`, `gyro` or None) and the sensor
/// errors drawn for it.
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct SimulatedRun {
    t: Py<PyArrayDyn<f64>>,
    y: Py<PyArrayDyn<f64>>,
    truth: Py<PyArrayDyn<f64>>,
    omega: Py<PyArrayDyn<f64>>,
    gyro: Option<Py<PyArrayDyn<f64>>>,
    positions: Py<PyArray2<f64>>,
    directions: Py<PyArray2<f64>>,
    bias: Py<PyArray1<f64>>,
    scale_factor: Py<PyArray1<f64>>,
    white_sd: Py<PyArray1<f64>>,
    gyro_bias: Py<PyArray1<f64>>,
}

fn profile(p: &[f64]) -> AngleProfile {
    AngleProfile {
        offset: p[0],
        rate: p[1],
        amplitude: p[2],
        frequency: p[3],
        phase: p[4],
    }
}

fn want(kind: &str, params: &[f64], n: usize) -> PyResult<()> {
    if params.len() == n {
        Ok(())
    } else {
        Err(invalid(format!(
            "trajectory {kind:?} takes {n} parameters, got {}",
            params.len()
        )))
    }
}

/// The arrays `(t, omega, omega_dot, f)` of a sampled trajectory.
type Samples<'py> = Option<(
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArrayDyn<'py, f64>,
    PyReadonlyArrayDyn<'py, f64>,
    PyReadonlyArrayDyn<'py, f64>,
)>;

/// A core trajectory from the Python description: `kind`, flat `params`, and for `"sampled"`
/// the arrays `(t, omega, omega_dot, f)`.
pub fn trajectory_from(kind: &str, params: &[f64], samples: Samples<'_>) -> PyResult<Trajectory> {
    let v3 = |p: &[f64]| [p[0], p[1], p[2]];
    let traj = match kind {
        "stationary" => {
            want(kind, params, 3)?;
            Trajectory::stationary(v3(params))
        }
        "spin" => {
            want(kind, params, 7)?;
            Trajectory::spin(params[0], v3(&params[1..4]), v3(&params[4..7]))
        }
        "coning" => {
            want(kind, params, 3)?;
            Trajectory::coning(params[0], params[1], params[2])
        }
        "euler" => {
            want(kind, params, 19)?;
            Trajectory::euler(
                profile(&params[0..5]),
                profile(&params[5..10]),
                profile(&params[10..15]),
                v3(&params[15..18]),
                params[18],
            )
        }
        "sampled" => {
            let Some((t, w, wd, f)) = samples else {
                return Err(invalid("a sampled trajectory needs its arrays"));
            };
            let t = vec1(&t);
            let (_, w) = rows3(&w, "omega", 1)?;
            let (_, wd) = rows3(&wd, "omega_dot", 1)?;
            let (_, f) = rows3(&f, "f", 1)?;
            SampledMotion::new(t, w, wd, f).map(Trajectory::Sampled)
        }
        other => return Err(invalid(format!("unknown trajectory kind {other:?}"))),
    };
    Ok(traj.map_err(CoreError)?)
}

/// Exact motion of a trajectory at times `t`.
#[pyfunction]
#[pyo3(signature = (kind, params, t, samples = None))]
fn trajectory_motion<'py>(
    py: Python<'py>,
    kind: &str,
    params: Vec<f64>,
    t: PyReadonlyArray1<'py, f64>,
    samples: Samples<'py>,
) -> PyResult<TrajectoryMotion> {
    guard(|| {
        let traj = trajectory_from(kind, &params, samples)?;
        let t = t.as_array();
        let n = t.len();
        check_memory(
            "t",
            bytes_of(n as f64, 9 * 8),
            &format!("the motion at {} times", crate::guard::g(n as f64)),
        )?;
        let times: Vec<f64> = t.iter().copied().collect();
        let mut motion = vec![Motion::default(); n];
        py.detach(|| traj.motions(&times, &mut motion))
            .map_err(CoreError)?;
        let rows = |pick: fn(&Motion) -> [f64; 3]| {
            Array2::from_shape_fn((n, 3), |(i, j)| pick(&motion[i])[j])
                .into_pyarray(py)
                .unbind()
        };
        Ok(TrajectoryMotion {
            omega: rows(|m| m.omega),
            omega_dot: rows(|m| m.omega_dot),
            f: rows(|m| m.f),
            start: traj.start_time(),
            end: traj.end_time(),
        })
    })
}

fn accel_table(table: &PyReadonlyArray2<'_, f64>, n: usize) -> PyResult<Vec<AccelErrors>> {
    let shape = table.shape();
    if shape != [n, ACCEL_FIELDS.len()] {
        return Err(invalid(format!(
            "noise table must have shape ({n}, {}), got {shape:?}",
            ACCEL_FIELDS.len()
        )));
    }
    let a = table.as_array();
    Ok((0..n)
        .map(|k| {
            let r = |j: usize| a[(k, j)];
            AccelErrors {
                bias: r(0),
                bias_sd: r(1),
                vrw: r(2),
                bias_instability: r(3),
                bias_instability_tau: r(4),
                scale_factor: r(5),
                scale_factor_sd: r(6),
                misalignment: [r(7), r(8), r(9)],
                misalignment_sd: r(10),
                position_error: [r(11), r(12), r(13)],
                position_error_sd: r(14),
                quantization: r(15),
                range: r(16),
            }
        })
        .collect())
}

fn gyro_table(table: Option<PyReadonlyArray2<'_, f64>>) -> PyResult<[GyroErrors; 3]> {
    let Some(table) = table else {
        return Ok(Default::default());
    };
    let shape = table.shape();
    if shape != [3, GYRO_FIELDS.len()] {
        return Err(invalid(format!(
            "gyro noise table must have shape (3, {}), got {shape:?}",
            GYRO_FIELDS.len()
        )));
    }
    let a = table.as_array();
    Ok(core::array::from_fn(|i| GyroErrors {
        arw: a[(i, 0)],
        bias: a[(i, 1)],
        bias_sd: a[(i, 2)],
        range: a[(i, 3)],
    }))
}

/// Simulate a layout on a trajectory; the whole sample loop runs in Rust without the GIL.
#[pyfunction]
#[pyo3(signature = (positions, directions, kind, params, samples, fs, n_samples, seed, accel = None, gyro_axes = "", gyro = None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    kind: &str,
    params: Vec<f64>,
    samples: Samples<'py>,
    fs: f64,
    n_samples: usize,
    seed: u64,
    accel: Option<PyReadonlyArray2<'py, f64>>,
    gyro_axes: &str,
    gyro: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<SimulatedRun> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let n_sensors = lay.len();
        let traj = trajectory_from(kind, &params, samples)?;
        let accel = accel.map(|a| accel_table(&a, n_sensors)).transpose()?;
        let gyro_axes = parse_gyro_axes(gyro_axes)?;
        let gyro = gyro_table(gyro)?;
        let width = 1 + n_sensors + N_VARIABLES + 3 + if gyro_axes.is_empty() { 0 } else { 3 };
        check_memory(
            "duration",
            bytes_of(n_samples as f64 * width as f64, 8),
            &format!(
                "{} samples of {} values",
                crate::guard::g(n_samples as f64),
                width
            ),
        )?;
        let cfg = SimConfig {
            fs,
            n_samples,
            seed,
            accel: accel.as_deref(),
            gyro_axes,
            gyro,
        };
        let t = empty(py, &[n_samples])?;
        let y = empty(py, &[n_samples, n_sensors])?;
        let truth = empty(py, &[n_samples, N_VARIABLES])?;
        let omega = empty(py, &[n_samples, 3])?;
        let g = if gyro_axes.is_empty() {
            None
        } else {
            Some(empty(py, &[n_samples, 3])?)
        };
        let real = {
            let (mut tw, mut yw, mut xw, mut ww) = (
                t.readwrite(),
                y.readwrite(),
                truth.readwrite(),
                omega.readwrite(),
            );
            let mut gw = g.as_ref().map(|a| a.readwrite());
            let out = SimOutput {
                t: tw.as_slice_mut()?,
                y: yw.as_slice_mut()?,
                truth: xw.as_slice_mut()?,
                omega: ww.as_slice_mut()?,
                gyro: match gw.as_mut() {
                    Some(a) => Some(a.as_slice_mut()?),
                    None => None,
                },
            };
            let sensors = lay.sensors();
            let mut signals = Signals::new();
            let r = py.detach(|| {
                sim::simulate_with(sensors, &traj, &cfg, out, &mut || signals.keep_going())
            });
            signals.result(r)?
        };
        Ok(SimulatedRun {
            t: t.unbind(),
            y: y.unbind(),
            truth: truth.unbind(),
            omega: omega.unbind(),
            gyro: g.map(Bound::unbind),
            positions: rows_array(py, &real.positions),
            directions: rows_array(py, &real.directions),
            bias: real.bias.into_pyarray(py).unbind(),
            scale_factor: real.scale_factor.into_pyarray(py).unbind(),
            white_sd: real.white_sd.into_pyarray(py).unbind(),
            gyro_bias: real.gyro_bias.to_vec().into_pyarray(py).unbind(),
        })
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<TrajectoryMotion>()?;
    m.add_class::<SimulatedRun>()?;
    m.add_function(wrap_pyfunction!(trajectory_motion, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add("ACCEL_ERROR_FIELDS", ACCEL_FIELDS.to_vec())?;
    m.add("GYRO_ERROR_FIELDS", GYRO_FIELDS.to_vec())?;
    Ok(())
}
