//! Placement design (`gfimu_core::design`): rule-based generation, optimisation, scoring and
//! the layouts of the sweeps.

use gfimu_core::design::{self, Metric, Objective, OptimizeSettings, Requirement, Surface};
use gfimu_core::model::VariableSet;
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use crate::convert::{
    LayoutArrays, SENSOR_BYTES, layout_from, layouts_from, parse_gyro_axes, sensors_arrays,
};
use crate::errors::{CoreError, invalid};
use crate::guard::{Signals, bytes_of, check_memory, g, guard};
use crate::indices::{BatchIndices, batch, batch_bytes};

/// Bytes of one free sensor of the optimiser's search state.
const GENE_BYTES: usize = 64;
/// Largest layout (accelerometers, origin triad included) the `kf` objective is evaluated on:
/// it builds a Kalman filter per candidate, and that build grows as N^3.
const KF_OBJECTIVE_MAX_SENSORS: usize = 256;

/// What the optimiser found: the layout, its objective value, the evaluations it took and the
/// best value after each refinement generation.
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct OptimizedLayout {
    positions: Py<PyArray2<f64>>,
    directions: Py<PyArray2<f64>>,
    value: f64,
    evaluations: usize,
    history: Py<PyArray1<f64>>,
}

/// Rule-based layout of Section 2.2 as (positions, directions).
#[pyfunction]
#[pyo3(signature = (n_rot, l, seed, gyro_axes, include_origin_triad))]
fn rule_based(
    py: Python<'_>,
    n_rot: usize,
    l: f64,
    seed: u64,
    gyro_axes: &str,
    include_origin_triad: bool,
) -> PyResult<LayoutArrays> {
    guard(|| {
        let g = parse_gyro_axes(gyro_axes)?;
        let s = design::rule_based(n_rot, l, seed, g, include_origin_triad).map_err(CoreError)?;
        Ok(sensors_arrays(py, &s))
    })
}

fn objective_from(
    metrics: Vec<String>,
    weights: Vec<f64>,
    nominal_omega: [f64; 3],
    accel_sigma: f64,
    gyro_sigma: f64,
    fs: f64,
) -> PyResult<Objective> {
    if metrics.len() != weights.len() || metrics.is_empty() {
        return Err(invalid("objective: give one weight per metric name"));
    }
    let mut o = Objective::single(Metric::WdotDop);
    o.weights = [0.0; Metric::COUNT];
    for (m, w) in metrics.iter().zip(weights) {
        let metric = Metric::parse(m).map_err(CoreError)?;
        o.weights[metric as usize] += w;
    }
    o.nominal_omega = nominal_omega;
    o.accel_sigma = accel_sigma;
    o.gyro_sigma = gyro_sigma;
    o.fs = fs;
    Ok(o)
}

fn requirement_from(kind: &str, variables: Vec<usize>) -> PyResult<Requirement> {
    let mut r = Requirement::NOTHING;
    for part in kind.split(',').filter(|p| !p.is_empty()) {
        match part {
            "none" => {}
            "full_rank" => r.full_rank = true,
            "all" => r.all = true,
            "variables" => {}
            other => {
                return Err(invalid(format!(
                    "require {other:?} is unknown; valid: none, full_rank, all, or variables/groups"
                )));
            }
        }
    }
    for v in variables {
        if v >= 12 {
            return Err(invalid(format!(
                "require: variable index {v} is not in 0..12"
            )));
        }
        r.variables.0 |= 1 << v;
    }
    Ok(r)
}

/// Optimise a layout. Releases the GIL.
#[pyfunction]
#[pyo3(signature = (n_accel, l, surface, metrics, weights, nominal_omega, accel_sigma, gyro_sigma,
                    require_kind, require_variables, gyro_axes, include_origin_triad, seed, budget, starts, fs = 1000.0))]
#[allow(clippy::too_many_arguments)]
fn optimize(
    py: Python<'_>,
    n_accel: usize,
    l: f64,
    surface: &str,
    metrics: Vec<String>,
    weights: Vec<f64>,
    nominal_omega: [f64; 3],
    accel_sigma: f64,
    gyro_sigma: f64,
    require_kind: &str,
    require_variables: Vec<usize>,
    gyro_axes: &str,
    include_origin_triad: bool,
    seed: u64,
    budget: usize,
    starts: usize,
    fs: f64,
) -> PyResult<OptimizedLayout> {
    guard(|| {
        let settings = OptimizeSettings {
            n_accel,
            l,
            surface: Surface::parse(surface).map_err(CoreError)?,
            objective: objective_from(
                metrics,
                weights,
                nominal_omega,
                accel_sigma,
                gyro_sigma,
                fs,
            )?,
            requirement: requirement_from(require_kind, require_variables)?,
            gyro: parse_gyro_axes(gyro_axes)?,
            include_origin_triad,
            seed,
            budget,
            starts,
        };
        check_optimize_size(&settings)?;
        let mut signals = Signals::new();
        let r = py.detach(|| design::optimize_with(&settings, &mut || signals.keep_going()));
        let r = signals.result(r)?;
        let (positions, directions) = sensors_arrays(py, &r.sensors);
        Ok(OptimizedLayout {
            positions,
            directions,
            value: r.score.value,
            evaluations: r.evaluations,
            history: Array1::from(r.history).into_pyarray(py).unbind(),
        })
    })
}

/// The memory the optimiser's search state would need, and the size limit of the `kf` objective.
fn check_optimize_size(s: &OptimizeSettings) -> PyResult<()> {
    let n_total = s.n_accel as f64 + if s.include_origin_triad { 3.0 } else { 0.0 };
    if s.objective.weights[Metric::Kf as usize] > 0.0 && n_total > KF_OBJECTIVE_MAX_SENSORS as f64 {
        return Err(invalid(format!(
            "n_accel: the kf objective builds a Kalman filter per candidate, at most {} sensors \
             (origin triad included), got {}",
            KF_OBJECTIVE_MAX_SENSORS,
            g(n_total)
        )));
    }
    // The `starts` best candidates (plus one), the working layouts, the search history.
    let (budget, starts) = (s.budget as f64, s.starts.max(1) as f64);
    let pool = starts.min(budget) + 1.0;
    let bytes = bytes_of(pool * s.n_accel as f64, GENE_BYTES)
        + bytes_of(4.0 * n_total, SENSOR_BYTES.max(GENE_BYTES))
        + bytes_of(budget / 16.0, 8);
    let argument = if pool * (s.n_accel as f64) > budget / 16.0 {
        if starts * 4.0 > s.n_accel as f64 {
            "starts"
        } else {
            "n_accel"
        }
    } else {
        "budget"
    };
    check_memory(
        argument,
        bytes,
        &format!(
            "the search over {} accelerometers with budget {} and {} starts",
            g(s.n_accel as f64),
            g(budget),
            g(starts)
        ),
    )
}

/// Objective values of B layouts ((B, N, 3) arrays); inf where the requirement is missed.
#[pyfunction]
#[pyo3(signature = (positions, directions, metrics, weights, nominal_omega, accel_sigma, gyro_sigma,
                    require_kind, require_variables, gyro_axes, fs = 1000.0))]
#[allow(clippy::too_many_arguments)]
fn score_batch<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    metrics: Vec<String>,
    weights: Vec<f64>,
    nominal_omega: [f64; 3],
    accel_sigma: f64,
    gyro_sigma: f64,
    require_kind: &str,
    require_variables: Vec<usize>,
    gyro_axes: &str,
    fs: f64,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    guard(|| {
        let (b, n, p, d) = layouts_from(&positions, &directions, 8, "the scores")?;
        let objective =
            objective_from(metrics, weights, nominal_omega, accel_sigma, gyro_sigma, fs)?;
        let requirement = requirement_from(require_kind, require_variables)?;
        let g = parse_gyro_axes(gyro_axes)?;
        let mut signals = Signals::new();
        let out = py.detach(|| {
            let mut out = vec![0.0; b];
            design::score_batch_with(
                &p,
                &d,
                n,
                g,
                &objective,
                &requirement,
                &mut out,
                &mut || signals.keep_going(),
            )
            .map(|_| out)
        });
        Ok(Array1::from(signals.result(out)?).into_pyarray(py))
    })
}

/// Indices of `count` random layouts (generated and scored in the core).
#[pyfunction]
#[pyo3(signature = (n_accel, l, surface, include_origin_triad, seed, stream, count, gyro_axes))]
#[allow(clippy::too_many_arguments)]
fn random_indices(
    py: Python<'_>,
    n_accel: usize,
    l: f64,
    surface: &str,
    include_origin_triad: bool,
    seed: u64,
    stream: u64,
    count: usize,
    gyro_axes: &str,
) -> PyResult<BatchIndices> {
    guard(|| {
        let surface = Surface::parse(surface).map_err(CoreError)?;
        let g = parse_gyro_axes(gyro_axes)?;
        let n = n_accel.saturating_add(if include_origin_triad { 3 } else { 0 });
        if n == 0 || count == 0 {
            return Err(invalid("n_accel and count must be positive"));
        }
        check_layouts_size(
            if n_accel > count {
                "n_accel"
            } else {
                "n_layouts"
            },
            n,
            count,
            g,
        )?;
        let mut p = vec![[0.0; 3]; n * count];
        let mut d = p.clone();
        let mut signals = Signals::new();
        let r = py.detach(|| {
            design::random_layouts_with(
                n_accel,
                l,
                surface,
                include_origin_triad,
                seed,
                stream,
                &mut p,
                &mut d,
                &mut || signals.keep_going(),
            )
        });
        signals.result(r)?;
        batch(py, &p, &d, n, g, &mut signals)
    })
}

/// Indices of `count` mis-mounted copies of a layout.
#[pyfunction]
#[pyo3(signature = (positions, directions, position_sd, direction_sd, seed, stream, count, gyro_axes))]
#[allow(clippy::too_many_arguments)]
fn tolerance_indices(
    py: Python<'_>,
    positions: PyReadonlyArrayDyn<'_, f64>,
    directions: PyReadonlyArrayDyn<'_, f64>,
    position_sd: f64,
    direction_sd: f64,
    seed: u64,
    stream: u64,
    count: usize,
    gyro_axes: &str,
) -> PyResult<BatchIndices> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let g = parse_gyro_axes(gyro_axes)?;
        if count == 0 {
            return Err(invalid("n_samples must be positive"));
        }
        let n = lay.len();
        check_layouts_size("n_samples", n, count, g)?;
        let mut p = vec![[0.0; 3]; n * count];
        let mut d = p.clone();
        let mut signals = Signals::new();
        let r = py.detach(|| {
            design::perturbed_layouts_with(
                lay.sensors(),
                position_sd,
                direction_sd,
                seed,
                stream,
                &mut p,
                &mut d,
                &mut || signals.keep_going(),
            )
        });
        signals.result(r)?;
        batch(py, &p, &d, n, g, &mut signals)
    })
}

/// The memory of `count` generated layouts of `n` sensors and their indices.
fn check_layouts_size(
    argument: &str,
    n: usize,
    count: usize,
    gyro: gfimu_core::layout::GyroAxes,
) -> PyResult<()> {
    let m = VariableSet::unknown_for(gyro).count();
    let (n, count) = (n as f64, count as f64);
    check_memory(
        argument,
        bytes_of(n * count, 2 * 24 + SENSOR_BYTES) + bytes_of(count, batch_bytes(m)),
        &format!("{} layouts of {} sensors", g(count), g(n)),
    )
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<OptimizedLayout>()?;
    m.add_function(wrap_pyfunction!(rule_based, m)?)?;
    m.add_function(wrap_pyfunction!(optimize, m)?)?;
    m.add_function(wrap_pyfunction!(score_batch, m)?)?;
    m.add_function(wrap_pyfunction!(random_indices, m)?)?;
    m.add_function(wrap_pyfunction!(tolerance_indices, m)?)?;
    m.add("METRIC_NAMES", Metric::NAMES.to_vec())?;
    m.add("SURFACE_NAMES", Surface::NAMES.to_vec())?;
    Ok(())
}
