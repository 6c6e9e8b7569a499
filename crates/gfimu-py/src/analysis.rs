//! What a layout can estimate (`gfimu_core::analysis`); `gfimu.analyze` words it.

use gfimu_core::analysis;
use numpy::PyReadonlyArrayDyn;
use pyo3::prelude::*;

use crate::convert::{layout_from, parse_gyro_axes};
use crate::errors::CoreError;
use crate::guard::{bytes_of, check_memory, g, guard};

/// Bytes per sensor of the analysis: a dozen N x 6 matrices and the coefficient lists.
pub const ANALYSIS_BYTES_PER_SENSOR: usize = 1024;

/// A differential equation `wdot_axis = sum_k a_k y_k - sum_j b_j q_j - sum_g c_g wdot_g`.
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct DifferentialEquation {
    axis: usize,
    sensor_coefficients: Vec<f64>,
    quadratic_coefficients: Vec<f64>,
    known_coefficients: Vec<f64>,
}

/// An algebraic equation `sum_k a_k y_k = sum_j b_j q_j + sum_g c_g wdot_g`.
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct AlgebraicEquation {
    sensor_coefficients: Vec<f64>,
    quadratic_coefficients: Vec<f64>,
    known_coefficients: Vec<f64>,
}

/// The least-squares plane of the positions: unit `normal`, RMS `thickness` and `extent` (m),
/// and whether the positions lie in it (`exact`).
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct Plane {
    normal: [f64; 3],
    thickness: f64,
    extent: f64,
    exact: bool,
}

/// The Section 2 analysis of a layout; `axes` holds (gyro, differential, algebraic) per axis;
/// `images` the 3 x 3 maps of the rate one sample cannot tell from `w`; the faults' per-channel
/// `detectable` and `isolable`.
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct LayoutAnalysis {
    gyro_axes: String,
    n_sensors: usize,
    n_rotation: usize,
    unknowns: Vec<usize>,
    rank: usize,
    identifiable: Vec<usize>,
    linear_rank: usize,
    linear_identifiable: Vec<usize>,
    differential: Vec<Py<DifferentialEquation>>,
    algebraic: Vec<Py<AlgebraicEquation>>,
    algebraic_checks: usize,
    observable_rank: usize,
    axes: Vec<(bool, bool, bool)>,
    kalman_filter: bool,
    null_directions: Vec<Vec<f64>>,
    plane: Option<Py<Plane>>,
    images: Vec<[[f64; 3]; 3]>,
    redundancy: usize,
    detectable: Vec<bool>,
    isolable: Vec<bool>,
    snapshot_redundancy: usize,
}

/// The Section 2 analysis of one layout.
#[pyfunction]
#[pyo3(signature = (positions, directions, gyro_axes = ""))]
fn analyze_layout(
    py: Python<'_>,
    positions: PyReadonlyArrayDyn<'_, f64>,
    directions: PyReadonlyArrayDyn<'_, f64>,
    gyro_axes: &str,
) -> PyResult<LayoutAnalysis> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let gyro = parse_gyro_axes(gyro_axes)?;
        check_memory(
            "positions",
            bytes_of(lay.len() as f64, ANALYSIS_BYTES_PER_SENSOR),
            &format!("the analysis of {} sensors", g(lay.len() as f64)),
        )?;
        let a = analysis::analyze(lay.sensors(), gyro).map_err(CoreError)?;
        let differential = a
            .differential
            .iter()
            .map(|e| {
                Py::new(
                    py,
                    DifferentialEquation {
                        axis: e.axis,
                        sensor_coefficients: e.sensor_coefficients.clone(),
                        quadratic_coefficients: e.quadratic_coefficients.to_vec(),
                        known_coefficients: e.known_coefficients.to_vec(),
                    },
                )
            })
            .collect::<PyResult<_>>()?;
        let algebraic = a
            .algebraic
            .iter()
            .map(|e| {
                Py::new(
                    py,
                    AlgebraicEquation {
                        sensor_coefficients: e.sensor_coefficients.clone(),
                        quadratic_coefficients: e.quadratic_coefficients.to_vec(),
                        known_coefficients: e.known_coefficients.to_vec(),
                    },
                )
            })
            .collect::<PyResult<_>>()?;
        let plane = a
            .plane
            .map(|p| {
                Py::new(
                    py,
                    Plane {
                        normal: p.normal,
                        thickness: p.thickness,
                        extent: p.extent,
                        exact: p.is_exact(),
                    },
                )
            })
            .transpose()?;
        Ok(LayoutAnalysis {
            gyro_axes: a.gyro.to_string(),
            n_sensors: a.n_sensors,
            n_rotation: a.n_rotation,
            unknowns: a.unknowns.iter().collect(),
            rank: a.rank,
            identifiable: a.identifiable.iter().collect(),
            linear_rank: a.linear_rank,
            linear_identifiable: a.linear_identifiable.iter().collect(),
            differential,
            algebraic,
            algebraic_checks: a.algebraic_checks,
            observable_rank: a.observable_rank,
            axes: a
                .axes
                .iter()
                .map(|x| (x.gyro, x.differential, x.algebraic))
                .collect(),
            kalman_filter: a.kalman_filter,
            null_directions: a.null_directions.iter().map(|v| v.to_vec()).collect(),
            plane,
            images: a
                .images
                .iter()
                .map(|m| core::array::from_fn(|r| core::array::from_fn(|c| m[(r, c)])))
                .collect(),
            redundancy: a.faults.redundancy,
            detectable: a.faults.detectable,
            isolable: a.faults.isolable,
            snapshot_redundancy: a.snapshot_redundancy,
        })
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<DifferentialEquation>()?;
    m.add_class::<AlgebraicEquation>()?;
    m.add_class::<Plane>()?;
    m.add_class::<LayoutAnalysis>()?;
    m.add_function(wrap_pyfunction!(analyze_layout, m)?)?;
    Ok(())
}
