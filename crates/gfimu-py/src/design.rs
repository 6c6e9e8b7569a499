//! Placement design: analysis, Cramér-Rao bound, ML estimation, rule-based generation,
//! optimisation and sweep generators. Conversion and GIL release only; numerics in the core.

use gfimu_core::analysis::{self, Analysis};
use gfimu_core::crb::{self, N_PARAMS};
use gfimu_core::design::{self, Metric, Objective, OptimizeSettings, Requirement, Surface};
use gfimu_core::indices::{self, Indices};
use gfimu_core::layout::{GyroAxes, Sensor};
use gfimu_core::ml::MlEstimator;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert::{parse_gyro_axes, rows3};
use crate::errors::{CoreError, invalid};
use crate::guard::{Signals, bytes_of, check_memory, g, guard};
use crate::layout::{SENSOR_BYTES, layout_from};

/// Bytes per sensor of the analysis: a dozen N x 6 matrices and the coefficient lists.
const ANALYSIS_BYTES_PER_SENSOR: usize = 1024;
/// Bytes of one free sensor of the optimiser's search state.
const GENE_BYTES: usize = 64;
/// Largest layout (accelerometers, origin triad included) the `kf` objective is evaluated on:
/// it builds a Kalman filter per candidate, and that build grows as N^3.
const KF_OBJECTIVE_MAX_SENSORS: usize = 256;

/// A float array of shape (rows, cols) (or (cols,) as one row when `allow_1d`), row-major.
fn table(
    arr: &PyReadonlyArrayDyn<'_, f64>,
    name: &str,
    cols: usize,
) -> PyResult<(usize, Vec<f64>)> {
    let shape = arr.shape().to_vec();
    let rows = match shape.as_slice() {
        [c] if *c == cols => 1,
        [r, c] if *c == cols => *r,
        _ => {
            return Err(invalid(format!(
                "{name} must have shape ({cols},) or (n, {cols}), got {shape:?}"
            )));
        }
    };
    check_memory(
        name,
        bytes_of(rows as f64 * cols as f64, 8),
        &format!("a copy of its {} rows", g(rows as f64)),
    )?;
    let view = arr.as_array();
    let data: Vec<f64> = view.iter().copied().collect();
    Ok((rows, data))
}

fn vector(arr: &PyReadonlyArrayDyn<'_, f64>) -> Vec<f64> {
    arr.as_array().iter().copied().collect()
}

fn gyro_sigma3(gyro_sigma: &PyReadonlyArrayDyn<'_, f64>) -> PyResult<[f64; 3]> {
    let v = vector(gyro_sigma);
    if v.len() != 3 {
        return Err(invalid("gyro_sigma must hold one value per axis x, y, z"));
    }
    Ok([v[0], v[1], v[2]])
}

// -- analysis --------------------------------------------------------------------------------

fn analysis_dict<'py>(py: Python<'py>, a: &Analysis) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("gyro_axes", a.gyro.to_string())?;
    d.set_item("n_sensors", a.n_sensors)?;
    d.set_item("n_rotation", a.n_rotation)?;
    d.set_item("unknowns", a.unknowns.iter().collect::<Vec<_>>())?;
    d.set_item("rank", a.rank)?;
    d.set_item("identifiable", a.identifiable.iter().collect::<Vec<_>>())?;
    d.set_item("linear_rank", a.linear_rank)?;
    d.set_item(
        "linear_identifiable",
        a.linear_identifiable.iter().collect::<Vec<_>>(),
    )?;
    let diff = PyList::empty(py);
    for e in &a.differential {
        let x = PyDict::new(py);
        x.set_item("axis", e.axis)?;
        x.set_item("sensor_coefficients", e.sensor_coefficients.clone())?;
        x.set_item("quadratic_coefficients", e.quadratic_coefficients.to_vec())?;
        x.set_item("known_coefficients", e.known_coefficients.to_vec())?;
        diff.append(x)?;
    }
    d.set_item("differential", diff)?;
    let alg = PyList::empty(py);
    for e in &a.algebraic {
        let x = PyDict::new(py);
        x.set_item("sensor_coefficients", e.sensor_coefficients.clone())?;
        x.set_item("quadratic_coefficients", e.quadratic_coefficients.to_vec())?;
        x.set_item("known_coefficients", e.known_coefficients.to_vec())?;
        alg.append(x)?;
    }
    d.set_item("algebraic", alg)?;
    d.set_item("algebraic_checks", a.algebraic_checks)?;
    d.set_item("observable_rank", a.observable_rank)?;
    let axes = PyList::empty(py);
    for ax in &a.axes {
        axes.append((ax.gyro, ax.differential, ax.algebraic))?;
    }
    d.set_item("axes", axes)?;
    d.set_item("kalman_filter", a.kalman_filter)?;
    Ok(d)
}

/// Section 2 analysis of one layout as a dict; the Python layer words it.
#[pyfunction]
#[pyo3(signature = (positions, directions, gyro_axes = ""))]
fn analyze_layout<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    gyro_axes: &str,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let gyro = parse_gyro_axes(gyro_axes)?;
        check_memory(
            "positions",
            bytes_of(lay.len() as f64, ANALYSIS_BYTES_PER_SENSOR),
            &format!("the analysis of {} sensors", g(lay.len() as f64)),
        )?;
        let a = analysis::analyze(lay.sensors(), gyro).map_err(CoreError)?;
        analysis_dict(py, &a)
    })
}

// -- Cramér-Rao bound and ML ---------------------------------------------------------------------

/// CRB at M rates ((M, 3) or (3,)): covariance (M, 9, 9) and estimable (M, 9). Releases the GIL.
#[pyfunction]
#[pyo3(signature = (positions, directions, omega, accel_sigma, gyro_axes, gyro_sigma))]
fn cramer_rao<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    omega: PyReadonlyArrayDyn<'py, f64>,
    accel_sigma: PyReadonlyArrayDyn<'py, f64>,
    gyro_axes: &str,
    gyro_sigma: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let gyro = parse_gyro_axes(gyro_axes)?;
        let (m, w) = table(&omega, "omega", 3)?;
        let sig = vector(&accel_sigma);
        let gs = gyro_sigma3(&gyro_sigma)?;
        check_memory(
            "omega",
            bytes_of(m as f64, N_PARAMS * N_PARAMS * 8 + N_PARAMS),
            &format!("the bounds at {} rates", g(m as f64)),
        )?;
        let sensors = lay.sensors().to_vec();
        let mut signals = Signals::new();
        let result = py.detach(|| {
            let mut cov = Array3::<f64>::zeros((m, N_PARAMS, N_PARAMS));
            let mut est = Array2::<bool>::from_elem((m, N_PARAMS), false);
            for i in 0..m {
                if !signals.keep_going() {
                    return Err(gfimu_core::Error::Interrupted);
                }
                let wi = [w[3 * i], w[3 * i + 1], w[3 * i + 2]];
                let b = crb::cramer_rao_bound(&sensors, &wi, &sig, gyro, &gs)
                    .map_err(|e| if m > 1 { prefix_row(e, i) } else { e })?;
                for a in 0..N_PARAMS {
                    est[(i, a)] = b.estimable[a];
                    for c in 0..N_PARAMS {
                        cov[(i, a, c)] = b.covariance[(a, c)];
                    }
                }
            }
            Ok::<_, gfimu_core::Error>((cov, est))
        });
        let (cov, est) = signals.result(result)?;
        let d = PyDict::new(py);
        d.set_item("covariance", cov.into_pyarray(py))?;
        d.set_item("estimable", est.into_pyarray(py))?;
        Ok(d)
    })
}

fn prefix_row(e: gfimu_core::Error, row: usize) -> gfimu_core::Error {
    match e {
        gfimu_core::Error::NotFinite { argument, detail } => gfimu_core::Error::NotFinite {
            argument,
            detail: gfimu_core::detail!("row {row}, {detail}"),
        },
        other => other,
    }
}

/// ML snapshot estimates of n samples. Releases the GIL.
#[pyfunction]
#[pyo3(signature = (positions, directions, y, omega_prior, accel_sigma, gyro_axes, gyro, gyro_sigma))]
#[allow(clippy::too_many_arguments)]
fn estimate_ml<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    y: PyReadonlyArrayDyn<'py, f64>,
    omega_prior: PyReadonlyArrayDyn<'py, f64>,
    accel_sigma: PyReadonlyArrayDyn<'py, f64>,
    gyro_axes: &str,
    gyro: PyReadonlyArrayDyn<'py, f64>,
    gyro_sigma: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let g = parse_gyro_axes(gyro_axes)?;
        let n_s = lay.len();
        let (n, ys) = table(&y, "y", n_s)?;
        let (np_, priors) = table(&omega_prior, "omega_prior", 3)?;
        let (ng, gyros) = table(&gyro, "gyro", 3)?;
        if np_ != n || ng != n {
            return Err(invalid(format!(
                "omega_prior and gyro must have one row per sample of y: {n} samples, {np_} priors, {ng} gyro rows"
            )));
        }
        let sig = vector(&accel_sigma);
        let gs = gyro_sigma3(&gyro_sigma)?;
        // The estimator (a few 6 x N matrices) and the outputs.
        check_memory(
            "positions",
            bytes_of(n_s as f64, ANALYSIS_BYTES_PER_SENSOR),
            &format!(
                "the ML estimator of {} sensors",
                crate::guard::g(n_s as f64)
            ),
        )?;
        check_memory(
            "y",
            bytes_of(n as f64, 9 * 8 + 1 + 4),
            &format!("the estimates of {} samples", crate::guard::g(n as f64)),
        )?;
        let sensors = lay.sensors().to_vec();
        let mut signals = Signals::new();
        let result = py.detach(|| {
            let est = MlEstimator::new(&sensors, &sig, g, &gs)?;
            let mut omega = Array2::<f64>::zeros((n, 3));
            let mut omega_dot = Array2::<f64>::zeros((n, 3));
            let mut f = Array2::<f64>::zeros((n, 3));
            let mut converged = Array1::<bool>::from_elem(n, false);
            let mut iterations = Array1::<u32>::zeros(n);
            for i in 0..n {
                if i % 256 == 0 && !signals.keep_going() {
                    return Err(gfimu_core::Error::Interrupted);
                }
                let p = [priors[3 * i], priors[3 * i + 1], priors[3 * i + 2]];
                let gr = [gyros[3 * i], gyros[3 * i + 1], gyros[3 * i + 2]];
                let s = est
                    .estimate(&ys[i * n_s..(i + 1) * n_s], &gr, &p)
                    .map_err(|e| prefix_row(e, i))?;
                for a in 0..3 {
                    omega[(i, a)] = s.omega[a];
                    omega_dot[(i, a)] = s.omega_dot[a];
                    f[(i, a)] = s.f[a];
                }
                converged[i] = s.converged;
                iterations[i] = s.iterations;
            }
            Ok::<_, gfimu_core::Error>((omega, omega_dot, f, converged, iterations))
        });
        let (omega, omega_dot, f, converged, iterations) = signals.result(result)?;
        let d = PyDict::new(py);
        d.set_item("omega", omega.into_pyarray(py))?;
        d.set_item("omega_dot", omega_dot.into_pyarray(py))?;
        d.set_item("f", f.into_pyarray(py))?;
        d.set_item("converged", converged.into_pyarray(py))?;
        d.set_item("iterations", iterations.into_pyarray(py))?;
        Ok(d)
    })
}

// -- generation, scoring, optimisation -------------------------------------------------------

fn sensors_arrays<'py>(
    py: Python<'py>,
    sensors: &[Sensor],
) -> (
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, numpy::PyArray2<f64>>,
) {
    let p = Array2::from_shape_fn((sensors.len(), 3), |(k, j)| sensors[k].position()[j]);
    let d = Array2::from_shape_fn((sensors.len(), 3), |(k, j)| sensors[k].direction()[j]);
    (p.into_pyarray(py), d.into_pyarray(py))
}

/// Rule-based layout of Section 2.2 as (positions, directions).
#[pyfunction]
#[pyo3(signature = (n_rot, l, seed, gyro_axes, include_origin_triad))]
#[allow(clippy::type_complexity)]
fn rule_based<'py>(
    py: Python<'py>,
    n_rot: usize,
    l: f64,
    seed: u64,
    gyro_axes: &str,
    include_origin_triad: bool,
) -> PyResult<(
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, numpy::PyArray2<f64>>,
)> {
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

/// Optimise a layout; returns a dict. Releases the GIL.
#[pyfunction]
#[pyo3(signature = (n_accel, l, surface, metrics, weights, nominal_omega, accel_sigma, gyro_sigma,
                    require_kind, require_variables, gyro_axes, include_origin_triad, seed, budget, starts, fs = 1000.0))]
#[allow(clippy::too_many_arguments)]
fn optimize<'py>(
    py: Python<'py>,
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
) -> PyResult<Bound<'py, PyDict>> {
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
        let d = PyDict::new(py);
        let (p, dirs) = sensors_arrays(py, &r.sensors);
        d.set_item("positions", p)?;
        d.set_item("directions", dirs)?;
        d.set_item("value", r.score.value)?;
        d.set_item("evaluations", r.evaluations)?;
        d.set_item("history", Array1::from(r.history).into_pyarray(py))?;
        Ok(d)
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
        if let [b, n, 3] = positions.shape() {
            let (b, n) = (*b as f64, *n as f64);
            check_memory(
                "positions",
                bytes_of(b * n, 2 * 24 + SENSOR_BYTES) + bytes_of(b, 8),
                &format!("the scores of {} layouts of {} sensors", g(b), g(n)),
            )?;
        }
        let (lp, p) = rows3(&positions, "positions", 2)?;
        let (ld, d) = rows3(&directions, "directions", 2)?;
        if lp != ld {
            return Err(invalid("directions must have the shape of positions"));
        }
        let (b, n) = (lp[0], lp[1]);
        if b == 0 || n == 0 {
            return Err(invalid("positions: the batch is empty"));
        }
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

/// Indices of `count` layouts into arrays (dops (4, B) with NaN for absent groups, cond, rank,
/// gdop).
fn indices_arrays<'py>(
    py: Python<'py>,
    positions: &[[f64; 3]],
    directions: &[[f64; 3]],
    n: usize,
    gyro: GyroAxes,
    signals: &mut Signals,
) -> PyResult<Bound<'py, PyDict>> {
    let b = positions.len() / n;
    let result = py.detach(|| {
        let mut dops = Array2::<f64>::from_elem((4, b), f64::NAN);
        let mut cond = Array1::<f64>::zeros(b);
        let mut gdop = Array1::<f64>::zeros(b);
        let mut rank = Array1::<i64>::zeros(b);
        let mut sink = |k: usize, ix: &Indices| {
            for (g, v) in [ix.wdot_dop, ix.sq1_dop, ix.sq2_dop, Some(ix.f_dop)]
                .into_iter()
                .enumerate()
            {
                dops[(g, k)] = v.unwrap_or(f64::NAN);
            }
            cond[k] = ix.cond;
            rank[k] = ix.rank as i64;
            gdop[k] = ix
                .unknowns
                .iter()
                .map(|i| ix.covariance[i][i].max(0.0))
                .sum::<f64>()
                .sqrt();
        };
        indices::indices_batch_with(positions, directions, n, gyro, &mut sink, &mut || {
            signals.keep_going()
        })
        .map(|_| (dops, cond, rank, gdop))
    });
    let (dops, cond, rank, gdop) = signals.result(result)?;
    let d = PyDict::new(py);
    d.set_item("dops", dops.into_pyarray(py))?;
    d.set_item("cond", cond.into_pyarray(py))?;
    d.set_item("rank", rank.into_pyarray(py))?;
    d.set_item("gdop", gdop.into_pyarray(py))?;
    Ok(d)
}

/// Indices of `count` random layouts (generated and scored in the core).
#[pyfunction]
#[pyo3(signature = (n_accel, l, surface, include_origin_triad, seed, stream, count, gyro_axes))]
#[allow(clippy::too_many_arguments)]
fn random_indices<'py>(
    py: Python<'py>,
    n_accel: usize,
    l: f64,
    surface: &str,
    include_origin_triad: bool,
    seed: u64,
    stream: u64,
    count: usize,
    gyro_axes: &str,
) -> PyResult<Bound<'py, PyDict>> {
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
        indices_arrays(py, &p, &d, n, g, &mut signals)
    })
}

/// Indices of `count` mis-mounted copies of a layout.
#[pyfunction]
#[pyo3(signature = (positions, directions, position_sd, direction_sd, seed, stream, count, gyro_axes))]
#[allow(clippy::too_many_arguments)]
fn tolerance_indices<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    position_sd: f64,
    direction_sd: f64,
    seed: u64,
    stream: u64,
    count: usize,
    gyro_axes: &str,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let g = parse_gyro_axes(gyro_axes)?;
        if count == 0 {
            return Err(invalid("n_samples must be positive"));
        }
        let n = lay.len();
        check_layouts_size("n_samples", n, count)?;
        let mut p = vec![[0.0; 3]; n * count];
        let mut d = p.clone();
        let sensors = lay.sensors().to_vec();
        let mut signals = Signals::new();
        let r = py.detach(|| {
            design::perturbed_layouts_with(
                &sensors,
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
        indices_arrays(py, &p, &d, n, g, &mut signals)
    })
}

/// The memory of `count` generated layouts of `n` sensors and their indices.
fn check_layouts_size(argument: &str, n: usize, count: usize) -> PyResult<()> {
    let (n, count) = (n as f64, count as f64);
    check_memory(
        argument,
        bytes_of(n * count, 2 * 24 + SENSOR_BYTES) + bytes_of(count, 7 * 8),
        &format!("{} layouts of {} sensors", g(count), g(n)),
    )
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(analyze_layout, m)?)?;
    m.add_function(wrap_pyfunction!(cramer_rao, m)?)?;
    m.add_function(wrap_pyfunction!(estimate_ml, m)?)?;
    m.add_function(wrap_pyfunction!(rule_based, m)?)?;
    m.add_function(wrap_pyfunction!(optimize, m)?)?;
    m.add_function(wrap_pyfunction!(score_batch, m)?)?;
    m.add_function(wrap_pyfunction!(random_indices, m)?)?;
    m.add_function(wrap_pyfunction!(tolerance_indices, m)?)?;
    m.add("DESIGN_METRICS", Metric::NAMES.to_vec())?;
    m.add("DESIGN_SURFACES", Surface::NAMES.to_vec())?;
    m.add("CRB_PARAMETERS", crb::PARAM_NAMES.to_vec())?;
    Ok(())
}
