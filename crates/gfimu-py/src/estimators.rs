//! Snapshot least squares, algebraic recovery of w, differential-only integration
//! (`gfimu_core::estimators`).

use std::borrow::Cow;

use gfimu_core::estimators::{AlgebraicRecovery, DifferentialIntegrator, Prior, SnapshotLs};
use gfimu_core::layout::{GyroAxes, Layout};
use gfimu_core::model::N_VARIABLES;
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::convert::{empty, layout_from, parse_gyro_axes, table, vec1};
use crate::errors::{CoreError, invalid};
use crate::guard::{Signals, bytes_of, check_memory, g, guard};

/// The snapshot least-squares solver of a layout: its rank, unknown and identifiable variables,
/// the known columns of H it uses, whether it needs `gyro_dot`, and the covariance (12, 12) for
/// the noise asked (`None` without).
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct LsInfo {
    rank: usize,
    unknowns: Vec<usize>,
    identifiable: Vec<usize>,
    known_columns: Vec<usize>,
    needs_gyro_dot: bool,
    covariance: Option<Py<PyArray2<f64>>>,
}

/// `gyro` / `gyro_dot` as row-major (n, 3) data with n rows.
fn gyro_rows<'a>(
    arr: &'a Option<PyReadonlyArray2<'_, f64>>,
    name: &str,
    n: usize,
) -> PyResult<Option<Cow<'a, [f64]>>> {
    let Some(a) = arr.as_ref() else {
        return Ok(None);
    };
    let (rows, data) = table(a, name, 3)?;
    if rows != n {
        return Err(invalid(format!(
            "{name} must have one row per sample of y: {n} samples, {rows} rows"
        )));
    }
    Ok(Some(data))
}

fn sigmas(accel_sigma: &Option<PyReadonlyArray1<'_, f64>>) -> Option<Vec<f64>> {
    accel_sigma.as_ref().map(vec1)
}

/// Bytes per sensor of a solver (its 12 x N matrices and their decomposition).
const SOLVER_BYTES_PER_SENSOR: usize = 512;

/// The memory of the solver of `n_sensors` and of `n_samples` output rows of `width` values.
fn check_solver_size(n_sensors: usize, n_samples: usize, width: usize) -> PyResult<()> {
    check_memory(
        "positions",
        bytes_of(n_sensors as f64, SOLVER_BYTES_PER_SENSOR),
        &format!("the solver of {} sensors", g(n_sensors as f64)),
    )?;
    check_memory(
        "y",
        bytes_of(n_samples as f64 * width as f64, 8),
        &format!("the estimates of {} samples", g(n_samples as f64)),
    )
}

/// The checked inputs of a snapshot estimator over `y`: its layout, n, the samples row-major,
/// the gyro axes, and the gyro rates and their derivative (n, 3) when given.
struct Inputs<'a> {
    lay: Layout,
    n: usize,
    y: Cow<'a, [f64]>,
    gyro: GyroAxes,
    rates: Option<Cow<'a, [f64]>>,
    dots: Option<Cow<'a, [f64]>>,
}

/// [`Inputs`], with the memory of the solver and of an (n, `width`) output checked.
#[allow(clippy::too_many_arguments)]
fn inputs<'a>(
    positions: &PyReadonlyArrayDyn<'_, f64>,
    directions: &PyReadonlyArrayDyn<'_, f64>,
    y: &'a PyReadonlyArray2<'_, f64>,
    gyro_axes: &str,
    gyro: &'a Option<PyReadonlyArray2<'_, f64>>,
    gyro_dot: &'a Option<PyReadonlyArray2<'_, f64>>,
    width: usize,
) -> PyResult<Inputs<'a>> {
    let lay = layout_from(positions, directions)?;
    let lay_n = lay.len();
    let shape = y.shape();
    if shape[1] != lay_n {
        return Err(invalid(format!(
            "y must have one column per accelerometer: the layout has N = {lay_n}, y has shape ({}, {})",
            shape[0], shape[1]
        )));
    }
    let (n, data) = table(y, "y", lay_n)?;
    let gyro_axes = parse_gyro_axes(gyro_axes)?;
    let rates = gyro_rows(gyro, "gyro", n)?;
    let dots = gyro_rows(gyro_dot, "gyro_dot", n)?;
    check_solver_size(lay_n, n, width)?;
    Ok(Inputs {
        lay,
        n,
        y: data,
        gyro: gyro_axes,
        rates,
        dots,
    })
}

/// Snapshot least squares of the 12 variables, (n, 12), on `threads` threads (0: one per CPU).
/// Releases the GIL.
#[pyfunction]
#[pyo3(signature = (positions, directions, y, gyro_axes = "", gyro = None, gyro_dot = None, accel_sigma = None, threads = 1))]
#[allow(clippy::too_many_arguments)]
fn estimate_ls<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    y: PyReadonlyArray2<'py, f64>,
    gyro_axes: &str,
    gyro: Option<PyReadonlyArray2<'py, f64>>,
    gyro_dot: Option<PyReadonlyArray2<'py, f64>>,
    accel_sigma: Option<PyReadonlyArray1<'py, f64>>,
    threads: usize,
) -> PyResult<Bound<'py, numpy::PyArrayDyn<f64>>> {
    guard(|| {
        let Inputs {
            lay,
            n,
            y: yd,
            gyro: g,
            rates: gd,
            dots: gdd,
        } = inputs(
            &positions,
            &directions,
            &y,
            gyro_axes,
            &gyro,
            &gyro_dot,
            N_VARIABLES,
        )?;
        let ls = SnapshotLs::new(lay.sensors(), g, sigmas(&accel_sigma).as_deref())
            .map_err(CoreError)?;
        let threads = if threads == 0 {
            std::thread::available_parallelism().map_or(1, |t| t.get())
        } else {
            threads
        };
        let out = empty(py, &[n, N_VARIABLES])?;
        {
            let mut ow = out.readwrite();
            let o = ow.as_slice_mut()?;
            // Blocks of samples with a look at the signals in between; every sample is the same
            // dot products whatever the blocks, so the result does not depend on them.
            let block = (1usize << 16).saturating_mul(threads.clamp(1, 64));
            let n_s = lay.len();
            let mut signals = Signals::new();
            let r = py.detach(|| {
                let mut start = 0;
                while start < n {
                    if !signals.keep_going() {
                        return Err(gfimu_core::Error::Interrupted);
                    }
                    let end = n.min(start + block);
                    let (gs, gds) = (gd.as_deref(), gdd.as_deref());
                    ls.solve_parallel(
                        &yd[start * n_s..end * n_s],
                        gs.map(|b| &b[start * 3..end * 3]),
                        gds.map(|b| &b[start * 3..end * 3]),
                        &mut o[start * N_VARIABLES..end * N_VARIABLES],
                        threads,
                    )?;
                    start = end;
                }
                Ok(())
            });
            signals.result(r)?;
        }
        Ok(out)
    })
}

/// The snapshot LS solver of a layout: its matrix, rank, identifiability and the covariance for
/// per-sensor noise `noise_sigma`.
#[pyfunction]
#[pyo3(signature = (positions, directions, gyro_axes = "", accel_sigma = None, noise_sigma = None))]
fn ls_info(
    py: Python<'_>,
    positions: PyReadonlyArrayDyn<'_, f64>,
    directions: PyReadonlyArrayDyn<'_, f64>,
    gyro_axes: &str,
    accel_sigma: Option<PyReadonlyArray1<'_, f64>>,
    noise_sigma: Option<PyReadonlyArray1<'_, f64>>,
) -> PyResult<LsInfo> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let g = parse_gyro_axes(gyro_axes)?;
        check_solver_size(lay.len(), 0, 0)?;
        let ls = SnapshotLs::new(lay.sensors(), g, sigmas(&accel_sigma).as_deref())
            .map_err(CoreError)?;
        let covariance = match noise_sigma {
            Some(s) => {
                let cov = ls.covariance(&vec1(&s)).map_err(CoreError)?;
                let cov = Array2::from_shape_fn((N_VARIABLES, N_VARIABLES), |(i, j)| cov[i][j]);
                Some(cov.into_pyarray(py).unbind())
            }
            None => None,
        };
        Ok(LsInfo {
            rank: ls.rank(),
            unknowns: ls.unknowns().iter().collect(),
            identifiable: ls.identifiable().iter().collect(),
            known_columns: ls.known_columns().to_vec(),
            needs_gyro_dot: ls.needs_gyro_dot(),
            covariance,
        })
    })
}

/// Algebraic recovery of w (n, 3) from the LS quadratic terms; `omega_prior` (3,) tracks,
/// (n, 3) gives one prior per sample. Releases the GIL.
#[pyfunction]
#[pyo3(signature = (positions, directions, y, omega_prior, gyro_axes = "", gyro = None, gyro_dot = None, accel_sigma = None))]
#[allow(clippy::too_many_arguments)]
fn recover_omega<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    y: PyReadonlyArray2<'py, f64>,
    omega_prior: PyReadonlyArrayDyn<'py, f64>,
    gyro_axes: &str,
    gyro: Option<PyReadonlyArray2<'py, f64>>,
    gyro_dot: Option<PyReadonlyArray2<'py, f64>>,
    accel_sigma: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<Bound<'py, numpy::PyArrayDyn<f64>>> {
    guard(|| {
        let Inputs {
            lay,
            n,
            y: yd,
            gyro: g,
            rates: gd,
            dots: gdd,
        } = inputs(&positions, &directions, &y, gyro_axes, &gyro, &gyro_dot, 3)?;
        check_memory(
            "omega_prior",
            bytes_of(omega_prior.len() as f64, 8),
            "a copy of the priors",
        )?;
        let prior_data: Vec<f64> = omega_prior.as_array().iter().copied().collect();
        let prior = match omega_prior.shape() {
            [3] => Prior::Tracking([prior_data[0], prior_data[1], prior_data[2]]),
            [rows, 3] if *rows == n => Prior::PerSample(&prior_data),
            other => {
                return Err(invalid(format!(
                    "omega_prior must have shape (3,) or (n, 3) = ({n}, 3), got {other:?}"
                )));
            }
        };
        let ls = SnapshotLs::new(lay.sensors(), g, sigmas(&accel_sigma).as_deref())
            .map_err(CoreError)?;
        let rec = AlgebraicRecovery::new(ls).map_err(CoreError)?;
        let out = empty(py, &[n, 3])?;
        {
            let mut ow = out.readwrite();
            let o = ow.as_slice_mut()?;
            py.detach(|| rec.recover(&yd, gd.as_deref(), gdd.as_deref(), prior, o))
                .map_err(CoreError)?;
        }
        Ok(out)
    })
}

/// Differential-only integration of w (n, 3) from `omega0`. Releases the GIL.
#[pyfunction]
#[pyo3(signature = (positions, directions, y, fs, omega0, gyro_axes = "", gyro = None, gyro_dot = None, accel_sigma = None))]
#[allow(clippy::too_many_arguments)]
fn integrate_differential<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    y: PyReadonlyArray2<'py, f64>,
    fs: f64,
    omega0: [f64; 3],
    gyro_axes: &str,
    gyro: Option<PyReadonlyArray2<'py, f64>>,
    gyro_dot: Option<PyReadonlyArray2<'py, f64>>,
    accel_sigma: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<Bound<'py, numpy::PyArrayDyn<f64>>> {
    guard(|| {
        let Inputs {
            lay,
            n,
            y: yd,
            gyro: g,
            rates: gd,
            dots: gdd,
        } = inputs(&positions, &directions, &y, gyro_axes, &gyro, &gyro_dot, 3)?;
        let di = DifferentialIntegrator::new(lay.sensors(), g, sigmas(&accel_sigma).as_deref())
            .map_err(CoreError)?;
        let out = empty(py, &[n, 3])?;
        {
            let mut ow = out.readwrite();
            let o = ow.as_slice_mut()?;
            py.detach(|| di.integrate(&yd, fs, omega0, gd.as_deref(), gdd.as_deref(), o))
                .map_err(CoreError)?;
        }
        Ok(out)
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<LsInfo>()?;
    m.add_function(wrap_pyfunction!(estimate_ls, m)?)?;
    m.add_function(wrap_pyfunction!(ls_info, m)?)?;
    m.add_function(wrap_pyfunction!(recover_omega, m)?)?;
    m.add_function(wrap_pyfunction!(integrate_differential, m)?)?;
    Ok(())
}
