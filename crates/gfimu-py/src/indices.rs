//! The placement indices (`gfimu_core::indices`): of one layout, and of many at once.

use gfimu_core::indices::{self, Indices};
use gfimu_core::layout::GyroAxes;
use gfimu_core::model::VariableSet;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use crate::convert::{layout_from, layouts_from, parse_gyro_axes};
use crate::errors::CoreError;
use crate::guard::{Signals, guard};

/// The extended indices of one layout (Section 4); `gfimu.indices` wraps them.
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct LayoutIndices {
    wdot_dop: Option<f64>,
    sq1_dop: Option<f64>,
    sq2_dop: Option<f64>,
    f_dop: f64,
    cond: f64,
    rank: usize,
    /// The unknown variables (indices into VARIABLES).
    unknowns: Vec<usize>,
    /// `pinv(H^T H)` over the unknowns (m, m).
    covariance: Py<PyArray2<f64>>,
    /// Whether each unknown is identifiable (m,).
    identifiable: Py<PyArray1<bool>>,
}

/// Hanson's indices of one layout.
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct HansonIndices {
    wdot_dop: f64,
    f_dop: f64,
    cond: f64,
    rank: usize,
}

/// The indices of B layouts: `dops` (4, B) with NaN for a group without unknowns, `cond`,
/// `rank` and `gdop` (B,), the variances and identifiability of the unknowns (B, m).
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct BatchIndices {
    dops: Py<PyArray2<f64>>,
    cond: Py<PyArray1<f64>>,
    rank: Py<PyArray1<i64>>,
    gdop: Py<PyArray1<f64>>,
    variances: Py<PyArray2<f64>>,
    identifiable: Py<PyArray2<bool>>,
    unknowns: Vec<usize>,
}

/// Bytes of the outputs of one layout of a batch with `m` unknowns.
pub fn batch_bytes(m: usize) -> usize {
    7 * 8 + m * 9
}

/// The indices of the B layouts of `n` sensors in `positions` / `directions` (rows layout
/// after layout), computed without the GIL.
pub fn batch(
    py: Python<'_>,
    positions: &[[f64; 3]],
    directions: &[[f64; 3]],
    n: usize,
    gyro: GyroAxes,
    signals: &mut Signals,
) -> PyResult<BatchIndices> {
    let b = positions.len() / n.max(1);
    let unknown: Vec<usize> = VariableSet::unknown_for(gyro).iter().collect();
    let m = unknown.len();
    let result = py.detach(|| {
        let mut dops = Array2::<f64>::from_elem((4, b), f64::NAN);
        let mut cond = Array1::<f64>::zeros(b);
        let mut rank = Array1::<i64>::zeros(b);
        let mut gdop = Array1::<f64>::zeros(b);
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
            gdop[k] = ix.gdop();
            for (a, &i) in unknown.iter().enumerate() {
                variances[(k, a)] = ix.covariance[i][i].max(0.0);
                identifiable[(k, a)] = ix.identifiable.contains(i);
            }
        };
        indices::indices_batch_with(positions, directions, n, gyro, &mut sink, &mut || {
            signals.keep_going()
        })
        .map(|_| (dops, cond, rank, gdop, variances, identifiable))
    });
    let (dops, cond, rank, gdop, variances, identifiable) = signals.result(result)?;
    Ok(BatchIndices {
        dops: dops.into_pyarray(py).unbind(),
        cond: cond.into_pyarray(py).unbind(),
        rank: rank.into_pyarray(py).unbind(),
        gdop: gdop.into_pyarray(py).unbind(),
        variances: variances.into_pyarray(py).unbind(),
        identifiable: identifiable.into_pyarray(py).unbind(),
        unknowns: unknown,
    })
}

/// Extended indices of one layout (Section 4).
#[pyfunction]
#[pyo3(signature = (positions, directions, gyro_axes = ""))]
fn layout_indices<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    directions: PyReadonlyArrayDyn<'py, f64>,
    gyro_axes: &str,
) -> PyResult<LayoutIndices> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let gyro = parse_gyro_axes(gyro_axes)?;
        let ix = indices::indices(lay.sensors(), gyro).map_err(CoreError)?;
        let unknown: Vec<usize> = ix.unknowns.iter().collect();
        let cov = Array2::from_shape_fn((unknown.len(), unknown.len()), |(a, b)| {
            ix.covariance[unknown[a]][unknown[b]]
        });
        let identifiable = Array1::from_iter(unknown.iter().map(|&i| ix.identifiable.contains(i)));
        Ok(LayoutIndices {
            wdot_dop: ix.wdot_dop,
            sq1_dop: ix.sq1_dop,
            sq2_dop: ix.sq2_dop,
            f_dop: ix.f_dop,
            cond: ix.cond,
            rank: ix.rank,
            unknowns: unknown,
            covariance: cov.into_pyarray(py).unbind(),
            identifiable: identifiable.into_pyarray(py).unbind(),
        })
    })
}

/// Hanson's indices of one layout.
#[pyfunction]
fn layout_hanson_indices(
    positions: PyReadonlyArrayDyn<'_, f64>,
    directions: PyReadonlyArrayDyn<'_, f64>,
) -> PyResult<HansonIndices> {
    guard(|| {
        let lay = layout_from(&positions, &directions)?;
        let h = indices::hanson_indices(lay.sensors()).map_err(CoreError)?;
        Ok(HansonIndices {
            wdot_dop: h.wdot_dop,
            f_dop: h.f_dop,
            cond: h.cond,
            rank: h.rank,
        })
    })
}

/// Indices of B layouts given as (B, N, 3) arrays. Releases the GIL.
#[pyfunction]
#[pyo3(signature = (positions, directions, gyro_axes = ""))]
fn batch_indices(
    py: Python<'_>,
    positions: PyReadonlyArrayDyn<'_, f64>,
    directions: PyReadonlyArrayDyn<'_, f64>,
    gyro_axes: &str,
) -> PyResult<BatchIndices> {
    guard(|| {
        let gyro = parse_gyro_axes(gyro_axes)?;
        let m = VariableSet::unknown_for(gyro).count();
        let (_, n, p, d) = layouts_from(&positions, &directions, batch_bytes(m), "the indices")?;
        batch(py, &p, &d, n, gyro, &mut Signals::new())
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<LayoutIndices>()?;
    m.add_class::<HansonIndices>()?;
    m.add_class::<BatchIndices>()?;
    m.add_function(wrap_pyfunction!(layout_indices, m)?)?;
    m.add_function(wrap_pyfunction!(layout_hanson_indices, m)?)?;
    m.add_function(wrap_pyfunction!(batch_indices, m)?)?;
    Ok(())
}
