//! Layouts, H and J, and the placement indices.

use gfimu_core::indices::{self, Indices};
use gfimu_core::layout::Layout;
use gfimu_core::model::{self, N_VARIABLES};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{parse_gyro_axes, rows3};
use crate::errors::{CoreError, invalid};
use crate::guard::{Signals, bytes_of, check_memory, g, guard};

/// Bytes of one validated core sensor (position and unit direction).
pub const SENSOR_BYTES: usize = std::mem::size_of::<gfimu_core::layout::Sensor>();

/// Validate `positions` and `directions` ((N, 3) each) into a core layout.
pub fn layout_from(
    positions: &PyReadonlyArrayDyn<'_, f64>,
    directions: &PyReadonlyArrayDyn<'_, f64>,
) -> PyResult<Layout> {
    if let [n, 3] = positions.shape() {
        // Two copies of the rows and the validated sensors.
        let n = *n as f64;
        check_memory(
            "positions",
            bytes_of(n, 2 * 24 + SENSOR_BYTES),
            &format!("a layout of {} sensors", g(n)),
        )?;
    }
    let (np, p) = rows3(positions, "positions", 1)?;
    let (nd, d) = rows3(directions, "directions", 1)?;
    if np != nd {
        return Err(invalid(format!(
            "directions must have one row per position: {} positions, {} directions",
            np[0], nd[0]
        )));
    }
    Ok(Layout::from_arrays(&p, &d).map_err(CoreError)?)
}

/// Validated unit directions (N, 3) of a layout (raises for invalid input).
#[pyfunction]
fn normalized_directions<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let out = Array2::from_shape_fn((lay.len(), 3), |(k, j)| lay.sensors()[k].direction()[j]);
        Ok(out.into_pyarray(py))
    })
}

/// H (N, 12), Eq. 73.
#[pyfunction]
fn h_matrix<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        check_memory(
            "positions",
            bytes_of(lay.len() as f64, N_VARIABLES * 8),
            "H (N x 12)",
        )?;
        let out = Array2::from_shape_fn((lay.len(), N_VARIABLES), |(k, j)| {
            model::h_row(&lay.sensors()[k])[j]
        });
        Ok(out.into_pyarray(py))
    })
}

/// Hanson's J (N, 6), Eq. 71.
#[pyfunction]
fn j_matrix<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        check_memory("positions", bytes_of(lay.len() as f64, 6 * 8), "J (N x 6)")?;
        let out =
            Array2::from_shape_fn((lay.len(), 6), |(k, j)| model::j_row(&lay.sensors()[k])[j]);
        Ok(out.into_pyarray(py))
    })
}

fn indices_dict<'py>(py: Python<'py>, ix: &Indices) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("wdot_dop", ix.wdot_dop)?;
    d.set_item("sq1_dop", ix.sq1_dop)?;
    d.set_item("sq2_dop", ix.sq2_dop)?;
    d.set_item("f_dop", ix.f_dop)?;
    d.set_item("cond", ix.cond)?;
    d.set_item("rank", ix.rank)?;
    let unknown: Vec<usize> = ix.unknowns.iter().collect();
    let cov = Array2::from_shape_fn((unknown.len(), unknown.len()), |(a, b)| {
        ix.covariance[unknown[a]][unknown[b]]
    });
    let identifiable = Array1::from_iter(unknown.iter().map(|&i| ix.identifiable.contains(i)));
    d.set_item("unknowns", unknown)?;
    d.set_item("covariance", cov.into_pyarray(py))?;
    d.set_item("identifiable", identifiable.into_pyarray(py))?;
    Ok(d)
}

/// Extended indices of one layout (Section 4) as a dict; the Python layer wraps it.
#[pyfunction]
#[pyo3(signature = (positions, directions, gyro_axes = ""))]
fn layout_indices<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    gyro_axes: &str,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let gyro = parse_gyro_axes(gyro_axes)?;
        let ix = indices::indices(lay.sensors(), gyro).map_err(CoreError)?;
        indices_dict(py, &ix)
    })
}

/// Hanson's indices of one layout as a dict.
#[pyfunction]
fn layout_hanson_indices<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let h = indices::hanson_indices(lay.sensors()).map_err(CoreError)?;
        let d = PyDict::new(py);
        d.set_item("wdot_dop", h.wdot_dop)?;
        d.set_item("f_dop", h.f_dop)?;
        d.set_item("cond", h.cond)?;
        d.set_item("rank", h.rank)?;
        Ok(d)
    })
}

/// Indices of B layouts given as (B, N, 3) arrays; arrays out. Releases the GIL.
#[pyfunction]
#[pyo3(signature = (positions, directions, gyro_axes = ""))]
fn batch_indices<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    gyro_axes: &str,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let gyro = parse_gyro_axes(gyro_axes)?;
        let unknown: Vec<usize> = model::VariableSet::unknown_for(gyro).iter().collect();
        let m = unknown.len();
        if let [b, n, 3] = positions.shape() {
            let (b, n) = (*b as f64, *n as f64);
            // Positions and directions copied, the validated sensors, the outputs.
            let bytes = bytes_of(b * n, 2 * 24 + SENSOR_BYTES) + bytes_of(b, 6 * 8 + m * 9);
            check_memory(
                "positions",
                bytes,
                &format!("the indices of {} layouts of {} sensors", g(b), g(n)),
            )?;
        }
        let (lp, p) = rows3(&positions, "positions", 2)?;
        let (ld, d) = rows3(&directions, "directions", 2)?;
        if lp != ld {
            return Err(invalid(format!(
                "directions must have the shape of positions: {:?} vs {:?}",
                [ld[0], ld[1], 3],
                [lp[0], lp[1], 3]
            )));
        }
        let (b, n) = (lp[0], lp[1]);
        if b == 0 {
            return Err(invalid("positions: the batch is empty (B = 0)"));
        }
        let mut signals = Signals::new();
        let result = py.detach(|| {
            let mut dops = Array2::<f64>::from_elem((4, b), f64::NAN);
            let mut cond = Array1::<f64>::zeros(b);
            let mut rank = Array1::<i64>::zeros(b);
            let mut variances = Array2::<f64>::zeros((b, m));
            let mut identifiable = Array2::<bool>::from_elem((b, m), false);
            let mut sink = |k: usize, ix: &Indices| {
                for (g, v) in [ix.wdot_dop, ix.sq1_dop, ix.sq2_dop, Some(ix.f_dop)]
                    .into_iter()
                    .enumerate()
                {
                    dops[(g, k)] = v.unwrap_or(f64::NAN);
                }
                cond[k] = ix.cond;
                rank[k] = ix.rank as i64;
                for (a, &i) in unknown.iter().enumerate() {
                    variances[(k, a)] = ix.covariance[i][i].max(0.0);
                    identifiable[(k, a)] = ix.identifiable.contains(i);
                }
            };
            indices::indices_batch_with(&p, &d, n, gyro, &mut sink, &mut || signals.keep_going())
                .map(|_| (dops, cond, rank, variances, identifiable))
        });
        let (dops, cond, rank, variances, identifiable) = signals.result(result)?;
        let out = PyDict::new(py);
        out.set_item("dops", dops.into_pyarray(py))?;
        out.set_item("cond", cond.into_pyarray(py))?;
        out.set_item("rank", rank.into_pyarray(py))?;
        out.set_item("variances", variances.into_pyarray(py))?;
        out.set_item("identifiable", identifiable.into_pyarray(py))?;
        out.set_item("unknowns", unknown)?;
        Ok(out)
    })
}

/// Parse a gyro-axis string into its canonical form ("zy" -> "yz"); raises for invalid ones.
#[pyfunction]
fn canonical_gyro_axes(gyro_axes: &str) -> PyResult<String> {
    guard(|| Ok(parse_gyro_axes(gyro_axes)?.to_string()))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(normalized_directions, m)?)?;
    m.add_function(wrap_pyfunction!(h_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(j_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(layout_indices, m)?)?;
    m.add_function(wrap_pyfunction!(layout_hanson_indices, m)?)?;
    m.add_function(wrap_pyfunction!(batch_indices, m)?)?;
    m.add_function(wrap_pyfunction!(canonical_gyro_axes, m)?)?;
    m.add("VARIABLES", model::VARIABLE_NAMES.to_vec())?;
    Ok(())
}
