//! The angular-rate Kalman filter and its steady-state index (`gfimu_core::ekf`).

use gfimu_core::ekf::{Ekf, EkfModel, EkfOptions, EkfSpec, Integration, RunOutput, flags};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use std::sync::{Mutex, PoisonError};

use crate::convert::{fixed, layout_from, matrix_array, matrix3, parse_gyro_axes, row_major, vec1};
use crate::errors::{CoreError, invalid, renamed};
use crate::guard::{Signals, bytes_of, check_memory, guard, interruptible};

/// The name of an integration scheme.
fn integration_name(i: Integration) -> &'static str {
    match i {
        Integration::Trapezoid => "trapezoid",
        Integration::Euler => "euler",
    }
}

/// The filter's default options (the core's [`EkfOptions::default`]); `NAMES` lists them in
/// order, the keyword arguments of `Ekf`.
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct EkfDefaults {
    q_scale: f64,
    hold_q_factor: f64,
    integration: &'static str,
    second_order: bool,
    reinit_after: u32,
    nis_gate_z: f64,
    channel_gate_z: f64,
    huber_k: f64,
    reject_nis_factor: f64,
    isolate_after: u32,
    isolate_window: u32,
    monitor_every: u32,
    readmit_after: u32,
    branch_evidence: f64,
}

#[pymethods]
impl EkfDefaults {
    /// The option names, in order.
    #[classattr]
    const NAMES: [&'static str; 14] = [
        "q_scale",
        "hold_q_factor",
        "integration",
        "second_order",
        "reinit_after",
        "nis_gate_z",
        "channel_gate_z",
        "huber_k",
        "reject_nis_factor",
        "isolate_after",
        "isolate_window",
        "monitor_every",
        "readmit_after",
        "branch_evidence",
    ];
}

/// A run of the filter: `omega` (n, 3), `covariance` (n, 3, 3), `nis`, `dof`, `flags` (n, u16) and
/// the channels each sample left out, `excluded` (n, N).
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct EkfRun {
    omega: Py<PyArray2<f64>>,
    covariance: Py<PyArray3<f64>>,
    nis: Py<PyArray1<f64>>,
    dof: Py<PyArray1<i64>>,
    flags: Py<PyArray1<u16>>,
    excluded: Py<PyArray2<bool>>,
}

/// The sizes of a filter's model.
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct EkfInfo {
    n_sensors: usize,
    dof: usize,
    rank_a: usize,
    algebraic_rank: usize,
    gyro_axes: String,
}

/// The steady state of the filter at a nominal rate (the KF index): `std` (3,), `posterior` and
/// `prior` (3, 3).
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct KfIndex {
    std: Py<PyArray1<f64>>,
    posterior: Py<PyArray2<f64>>,
    prior: Py<PyArray2<f64>>,
    converged: bool,
    iterations: usize,
}

/// The filter's options: the core defaults ([`EkfOptions::default`]), with what the caller
/// gave.
#[derive(Default)]
pub(crate) struct OptionArgs<'a> {
    pub q_scale: Option<f64>,
    pub hold_q_factor: Option<f64>,
    pub integration: Option<&'a str>,
    pub second_order: Option<bool>,
    pub reinit_after: Option<u32>,
    pub nis_gate_z: Option<f64>,
    pub channel_gate_z: Option<f64>,
    pub huber_k: Option<f64>,
    pub reject_nis_factor: Option<f64>,
    pub isolate_after: Option<u32>,
    pub isolate_window: Option<u32>,
    pub monitor_every: Option<u32>,
    pub readmit_after: Option<u32>,
    pub branch_evidence: Option<f64>,
}

impl OptionArgs<'_> {
    pub(crate) fn build(&self) -> PyResult<EkfOptions> {
        let d = EkfOptions::default();
        let integration = match self.integration {
            None => d.integration,
            Some("trapezoid") => Integration::Trapezoid,
            Some("euler") => Integration::Euler,
            Some(other) => {
                return Err(invalid(format!(
                    "integration must be 'trapezoid' or 'euler', got {other:?}"
                )));
            }
        };
        let o = EkfOptions {
            q_scale: self.q_scale.unwrap_or(d.q_scale),
            hold_q_factor: self.hold_q_factor.unwrap_or(d.hold_q_factor),
            integration,
            second_order: self.second_order.unwrap_or(d.second_order),
            reinit_after: self.reinit_after.unwrap_or(d.reinit_after),
            nis_gate_z: self.nis_gate_z.unwrap_or(d.nis_gate_z),
            channel_gate_z: self.channel_gate_z.unwrap_or(d.channel_gate_z),
            huber_k: self.huber_k.unwrap_or(d.huber_k),
            reject_nis_factor: self.reject_nis_factor.unwrap_or(d.reject_nis_factor),
            isolate_after: self.isolate_after.unwrap_or(d.isolate_after),
            isolate_window: self.isolate_window.unwrap_or(d.isolate_window),
            monitor_every: self.monitor_every.unwrap_or(d.monitor_every),
            readmit_after: self.readmit_after.unwrap_or(d.readmit_after),
            branch_evidence: self.branch_evidence.unwrap_or(d.branch_evidence),
        };
        o.validate().map_err(CoreError)?;
        Ok(o)
    }
}

/// The default options (for the Python layer's signatures and docs).
#[pyfunction]
fn ekf_default_options() -> PyResult<EkfDefaults> {
    guard(|| {
        let o = EkfOptions::default();
        Ok(EkfDefaults {
            q_scale: o.q_scale,
            hold_q_factor: o.hold_q_factor,
            integration: integration_name(o.integration),
            second_order: o.second_order,
            reinit_after: o.reinit_after,
            nis_gate_z: o.nis_gate_z,
            channel_gate_z: o.channel_gate_z,
            huber_k: o.huber_k,
            reject_nis_factor: o.reject_nis_factor,
            isolate_after: o.isolate_after,
            isolate_window: o.isolate_window,
            monitor_every: o.monitor_every,
            readmit_after: o.readmit_after,
            branch_evidence: o.branch_evidence,
        })
    })
}

/// Largest layout the filter is built for: its constant tables grow as N^2 and their
/// construction as N^3 (about 2.5 s at N = 1000 on a 2020s x86 core).
pub const MAX_SENSORS: usize = 1024;

/// Layouts up to this size build on the calling thread (in about 10 ms at most).
const INLINE_BUILD_SENSORS: usize = 160;

/// Build the core model (shapes validated here, values by the core); a large one on a worker
/// thread, so that Ctrl-C interrupts a long build.
#[allow(clippy::too_many_arguments)]
pub(crate) fn model_from(
    py: Python<'_>,
    positions: &PyReadonlyArrayDyn<'_, f64>,
    directions: &PyReadonlyArrayDyn<'_, f64>,
    fs: f64,
    accel_sigma: &PyReadonlyArray1<'_, f64>,
    accel_range: Option<&PyReadonlyArray1<'_, f64>>,
    gyro_axes: &str,
    gyro_sigma: Option<&PyReadonlyArray1<'_, f64>>,
    options: EkfOptions,
) -> PyResult<EkfModel<Vec<f64>>> {
    let lay = layout_from(positions, directions)?;
    let n = lay.len();
    if n > MAX_SENSORS {
        return Err(invalid(format!(
            "positions: the Kalman filter takes at most {MAX_SENSORS} accelerometers (its model \
             grows as N^2 and its construction as N^3), got {n}"
        )));
    }
    check_memory(
        "positions",
        bytes_of(n as f64 * (n as f64 + 64.0), 4 * 8),
        &format!("the Kalman-filter model of {n} sensors"),
    )?;
    let gyro = parse_gyro_axes(gyro_axes)?;
    let sigma = vec1(accel_sigma);
    let range = accel_range.map(vec1);
    let gsig = gyro_sigma.map(vec1);
    let build = move || {
        let spec = EkfSpec {
            fs,
            accel_sigma: &sigma,
            accel_range: range.as_deref(),
            gyro_axes: gyro,
            gyro_sigma: gsig.as_deref(),
            options,
        };
        EkfModel::new(lay.sensors(), &spec)
    };
    // Small layouts build in milliseconds: no thread for them.
    let model = if n <= INLINE_BUILD_SENSORS {
        build()
    } else {
        interruptible(py, build)?
    };
    Ok(model.map_err(CoreError)?)
}

type Filter = Ekf<Vec<f64>, Vec<f64>>;

/// The filter (thin wrapper of `gfimu_core::ekf::Ekf`); use `gfimu.Ekf`.
///
/// One filter may be shared by threads: its calls take turns (each holds the filter's lock
/// while it runs).
#[pyclass(name = "Ekf", module = "gfimu._core", frozen)]
pub struct PyEkf {
    inner: Mutex<Filter>,
}

impl PyEkf {
    /// `f` on the filter, under its lock. The lock is taken without the GIL: a call of another
    /// thread that holds it releases the GIL while it runs and takes the GIL back to check for
    /// Ctrl-C, so waiting for it with the GIL held would deadlock.
    fn with<T: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut Filter) -> T + Send) -> T {
        py.detach(|| {
            // A panic inside a call (a bug, reported as a GfimuError) leaves the filter as it
            // was when the panic happened; later calls still work on it.
            let mut filter = self.inner.lock().unwrap_or_else(PoisonError::into_inner);
            f(&mut filter)
        })
    }
}

#[pymethods]
impl PyEkf {
    #[new]
    #[pyo3(signature = (positions, directions, fs, accel_sigma, omega0, p0, *, gyro_axes = "", gyro_sigma = None, accel_range = None, q_scale = None, hold_q_factor = None, integration = None, second_order = None, reinit_after = None, nis_gate_z = None, channel_gate_z = None, huber_k = None, reject_nis_factor = None, isolate_after = None, isolate_window = None, monitor_every = None, readmit_after = None, branch_evidence = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        positions: PyReadonlyArrayDyn<'_, f64>,
        directions: PyReadonlyArrayDyn<'_, f64>,
        fs: f64,
        accel_sigma: PyReadonlyArray1<'_, f64>,
        omega0: PyReadonlyArray1<'_, f64>,
        p0: PyReadonlyArray2<'_, f64>,
        gyro_axes: &str,
        gyro_sigma: Option<PyReadonlyArray1<'_, f64>>,
        accel_range: Option<PyReadonlyArray1<'_, f64>>,
        q_scale: Option<f64>,
        hold_q_factor: Option<f64>,
        integration: Option<&str>,
        second_order: Option<bool>,
        reinit_after: Option<u32>,
        nis_gate_z: Option<f64>,
        channel_gate_z: Option<f64>,
        huber_k: Option<f64>,
        reject_nis_factor: Option<f64>,
        isolate_after: Option<u32>,
        isolate_window: Option<u32>,
        monitor_every: Option<u32>,
        readmit_after: Option<u32>,
        branch_evidence: Option<f64>,
    ) -> PyResult<Self> {
        guard(|| {
            let opts = OptionArgs {
                q_scale,
                hold_q_factor,
                integration,
                second_order,
                reinit_after,
                nis_gate_z,
                channel_gate_z,
                huber_k,
                reject_nis_factor,
                isolate_after,
                isolate_window,
                monitor_every,
                readmit_after,
                branch_evidence,
            }
            .build()?;
            let model = model_from(
                py,
                &positions,
                &directions,
                fs,
                &accel_sigma,
                accel_range.as_ref(),
                gyro_axes,
                gyro_sigma.as_ref(),
                opts,
            )?;
            let w0 = fixed::<3>(&omega0, "omega0")?;
            let p = matrix3(&p0, "p0")?;
            let inner = Ekf::with_covariance(model, w0, p).map_err(CoreError)?;
            Ok(PyEkf {
                inner: Mutex::new(inner),
            })
        })
    }

    /// Run over `y` (n, N) and `gyro` (n, G). Releases the GIL.
    #[pyo3(signature = (y, gyro = None))]
    fn run(
        &self,
        py: Python<'_>,
        y: PyReadonlyArray2<'_, f64>,
        gyro: Option<PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<EkfRun> {
        guard(|| {
            let h = self.with(py, |f| *f.model().constants());
            let (n, width) = (y.shape()[0], y.shape()[1]);
            if width != h.n_sensors() {
                return Err(invalid(format!(
                    "y must have one column per accelerometer: shape (n, {}), got {:?}",
                    h.n_sensors(),
                    y.shape()
                )));
            }
            let g = h.gyro_axes().count();
            match &gyro {
                Some(arr) if arr.shape() != [n, g] => {
                    return Err(invalid(format!(
                        "gyro must have shape ({n}, {g}) (one column per gyro axis), got {:?}",
                        arr.shape()
                    )));
                }
                None if g > 0 => {
                    return Err(invalid(format!(
                        "gyro data is required: the filter has gyro axes {:?}",
                        h.gyro_axes().to_string()
                    )));
                }
                _ => {}
            }
            // The outputs, and contiguous copies of inputs that are not.
            check_memory(
                "y",
                bytes_of(n as f64, (3 + 9 + 1 + 1) * 8 + 2 + width),
                &format!("the estimates of {n} samples"),
            )?;
            let ys = row_major(&y, "y")?;
            let gs = gyro.as_ref().map(|a| row_major(a, "gyro")).transpose()?;
            let mut omega = Array2::<f64>::zeros((n, 3));
            let mut cov = Array3::<f64>::zeros((n, 3, 3));
            let mut nis = Array1::<f64>::zeros(n);
            let mut dof = vec![0usize; n];
            let mut flag = Array1::<u16>::zeros(n);
            let mut excluded = Array2::<bool>::from_elem((n, width), false);
            let mut signals = Signals::new();
            let result = self.with(py, |inner| {
                let out = RunOutput {
                    omega: omega.as_slice_mut().unwrap_or(&mut []),
                    covariance: cov.as_slice_mut().unwrap_or(&mut []),
                    nis: nis.as_slice_mut().unwrap_or(&mut []),
                    dof: &mut dof,
                    flags: flag.as_slice_mut().unwrap_or(&mut []),
                    excluded: excluded.as_slice_mut().unwrap_or(&mut []),
                };
                inner.run(&ys, gs.as_deref().unwrap_or(&[]), out, &mut || {
                    signals.keep_going()
                })
            });
            signals.result(result)?;
            Ok(EkfRun {
                omega: omega.into_pyarray(py).unbind(),
                covariance: cov.into_pyarray(py).unbind(),
                nis: nis.into_pyarray(py).unbind(),
                dof: Array1::from_iter(dof.iter().map(|&d| d as i64))
                    .into_pyarray(py)
                    .unbind(),
                flags: flag.into_pyarray(py).unbind(),
                excluded: excluded.into_pyarray(py).unbind(),
            })
        })
    }

    /// One sample: returns (omega (3,), covariance (3, 3), nis, dof, flags, excluded (N,)).
    #[pyo3(signature = (y, gyro = None))]
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        y: PyReadonlyArray1<'py, f64>,
        gyro: Option<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<(
        Bound<'py, numpy::PyArray1<f64>>,
        Bound<'py, numpy::PyArray2<f64>>,
        f64,
        usize,
        u16,
        Bound<'py, numpy::PyArray1<bool>>,
    )> {
        guard(|| {
            let h = self.with(py, |f| *f.model().constants());
            if y.len() != h.n_sensors() {
                return Err(invalid(format!(
                    "y must have one value per accelerometer ({}), got {}",
                    h.n_sensors(),
                    y.len()
                )));
            }
            let g = h.gyro_axes().count();
            let gv = match &gyro {
                Some(arr) => vec1(arr),
                None if g > 0 => {
                    return Err(invalid(format!(
                        "gyro data is required: the filter has gyro axes {:?}",
                        h.gyro_axes().to_string()
                    )));
                }
                None => Vec::new(),
            };
            if gv.len() != g {
                return Err(invalid(format!(
                    "gyro must have {g} values (one per gyro axis), got {}",
                    gv.len()
                )));
            }
            let yv = vec1(&y);
            let (r, excluded) = self.with(py, |f| {
                let r = f.step(&yv, &gv);
                let excluded: Vec<bool> = (0..h.n_sensors()).map(|j| f.excluded(j)).collect();
                (r, excluded)
            });
            let r = r.map_err(CoreError)?;
            let cov = Array2::from_shape_fn((3, 3), |(i, j)| r.covariance[i][j]);
            Ok((
                Array1::from(r.omega.to_vec()).into_pyarray(py),
                cov.into_pyarray(py),
                r.nis,
                r.dof,
                r.flags,
                Array1::from(excluded).into_pyarray(py),
            ))
        })
    }

    /// (omega (3,), covariance (3, 3)) of the current estimate.
    #[allow(clippy::type_complexity)]
    fn state<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, numpy::PyArray1<f64>>,
        Bound<'py, numpy::PyArray2<f64>>,
    )> {
        guard(|| {
            let (w, c) = self.with(py, |f| (f.omega(), f.covariance()));
            Ok((
                Array1::from(w.to_vec()).into_pyarray(py),
                Array2::from_shape_fn((3, 3), |(i, j)| c[i][j]).into_pyarray(py),
            ))
        })
    }

    /// Replace the estimate (the next sample's prior).
    fn set_state(
        &self,
        py: Python<'_>,
        omega: PyReadonlyArray1<'_, f64>,
        covariance: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<()> {
        guard(|| {
            let w = fixed::<3>(&omega, "omega")?;
            let p = matrix3(&covariance, "covariance")?;
            // The core's check is the constructor's: name this method's arguments.
            let named = |e| CoreError(renamed(renamed(e, "p0", "covariance"), "omega0", "omega"));
            Ok(self.with(py, |f| f.set_state(w, p)).map_err(named)?)
        })
    }

    /// An independent copy (same model, same state).
    fn copy(&self, py: Python<'_>) -> PyResult<Self> {
        guard(|| {
            Ok(PyEkf {
                inner: Mutex::new(self.with(py, |f| f.clone())),
            })
        })
    }

    /// (state (STATE_LEN,), workspace (N * CHANNEL_STATE_LEN,)): everything a filter of the
    /// same model needs to carry on (see `restore`).
    #[allow(clippy::type_complexity)]
    fn export_state<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, numpy::PyArray1<f64>>,
        Bound<'py, numpy::PyArray1<f64>>,
    )> {
        guard(|| {
            let (state, workspace) = self.with(py, |f| {
                (f.state().to_array().to_vec(), f.workspace().to_vec())
            });
            Ok((
                Array1::from(state).into_pyarray(py),
                Array1::from(workspace).into_pyarray(py),
            ))
        })
    }

    /// Carry on from `export_state` of a filter of the same model.
    fn restore(
        &self,
        py: Python<'_>,
        state: PyReadonlyArray1<'_, f64>,
        workspace: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<()> {
        guard(|| {
            let (s, w) = (vec1(&state), vec1(&workspace));
            Ok(self.with(py, |f| f.restore(&s, &w)).map_err(CoreError)?)
        })
    }

    /// Back to the initial state.
    fn reset(&self, py: Python<'_>) -> PyResult<()> {
        guard(|| {
            self.with(py, |f| f.reset());
            Ok(())
        })
    }

    /// Sizes of the model.
    fn info(&self, py: Python<'_>) -> PyResult<EkfInfo> {
        guard(|| {
            let h = self.with(py, |f| *f.model().constants());
            Ok(EkfInfo {
                n_sensors: h.n_sensors(),
                dof: h.dof(),
                rank_a: h.rank_a(),
                algebraic_rank: h.algebraic_rank(),
                gyro_axes: h.gyro_axes().to_string(),
            })
        })
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEkf>()?;
    m.add_class::<EkfDefaults>()?;
    m.add_class::<EkfRun>()?;
    m.add_class::<EkfInfo>()?;
    m.add_class::<KfIndex>()?;
    m.add("EKF_USED", flags::USED)?;
    m.add("EKF_DROPPED", flags::DROPPED)?;
    m.add("EKF_HELD", flags::HELD)?;
    m.add("EKF_REINIT", flags::REINIT)?;
    m.add("EKF_GYRO_MISSING", flags::GYRO_MISSING)?;
    m.add("EKF_GATED", flags::GATED)?;
    m.add("EKF_ISOLATED", flags::ISOLATED)?;
    m.add("EKF_INPUT_HELD", flags::INPUT_HELD)?;
    m.add("EKF_FAULT_DETECTED", flags::FAULT_DETECTED)?;
    m.add_function(wrap_pyfunction!(ekf_default_options, m)?)?;
    register_index(m)
}

/// Steady-state posterior of the filter at a nominal rate (the KF index).
#[pyfunction]
#[pyo3(signature = (positions, directions, fs, accel_sigma, omega, *, gyro_axes = "", gyro_sigma = None, q_scale = 1.0, integration = "trapezoid", max_iterations = 1_000_000))]
#[allow(clippy::too_many_arguments)]
fn kf_index(
    py: Python<'_>,
    positions: PyReadonlyArrayDyn<'_, f64>,
    directions: PyReadonlyArrayDyn<'_, f64>,
    fs: f64,
    accel_sigma: PyReadonlyArray1<'_, f64>,
    omega: PyReadonlyArray1<'_, f64>,
    gyro_axes: &str,
    gyro_sigma: Option<PyReadonlyArray1<'_, f64>>,
    q_scale: f64,
    integration: &str,
    max_iterations: usize,
) -> PyResult<KfIndex> {
    guard(|| {
        // The index is the first-order filter's steady state whatever the options say
        // (`kf_index` sets that); only the process noise and the integration matter.
        let opts = OptionArgs {
            q_scale: Some(q_scale),
            integration: Some(integration),
            ..OptionArgs::default()
        }
        .build()?;
        let model = model_from(
            py,
            &positions,
            &directions,
            fs,
            &accel_sigma,
            None,
            gyro_axes,
            gyro_sigma.as_ref(),
            opts,
        )?;
        let w = fixed::<3>(&omega, "omega")?;
        let mut signals = Signals::new();
        let ix = py.detach(|| {
            gfimu_core::ekf::kf_index::kf_index_with(&model, w, max_iterations, &mut || {
                signals.keep_going()
            })
        });
        let ix = signals.result(ix)?;
        Ok(KfIndex {
            std: Array1::from(ix.std.to_vec()).into_pyarray(py).unbind(),
            posterior: matrix_array(py, &ix.posterior),
            prior: matrix_array(py, &ix.prior),
            converged: ix.converged,
            iterations: ix.iterations,
        })
    })
}

pub fn register_index(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(kf_index, m)?)?;
    Ok(())
}
