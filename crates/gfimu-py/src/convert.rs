//! numpy <-> core conversions with shape checks, shared by every binding.

use std::borrow::Cow;

use gfimu_core::layout::{GyroAxes, Layout, Sensor};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray2, PyArrayDyn, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::{CoreError, invalid};
use crate::guard::{bytes_of, check_memory, g};

/// Bytes of one validated core sensor (position and unit direction).
pub const SENSOR_BYTES: usize = std::mem::size_of::<Sensor>();

/// A gyro-axis string ("", "x", "yz", ...) as core `GyroAxes`; `GfimuError` for a bad one.
pub fn parse_gyro_axes(text: &str) -> PyResult<GyroAxes> {
    Ok(GyroAxes::parse(text).map_err(CoreError)?)
}

/// Rows of an `(..., 3)` float64 array as `[f64; 3]`, with the leading shape.
pub fn rows3(
    arr: &PyReadonlyArrayDyn<'_, f64>,
    name: &str,
    leading_dims: usize,
) -> PyResult<(Vec<usize>, Vec<[f64; 3]>)> {
    let shape = arr.shape().to_vec();
    if shape.len() != leading_dims + 1 || shape[leading_dims] != 3 {
        let want = match leading_dims {
            1 => "(N, 3)",
            2 => "(B, N, 3)",
            _ => "(..., 3)",
        };
        return Err(invalid(format!(
            "{name} must have shape {want}, got {shape:?}"
        )));
    }
    let count: f64 = shape[..leading_dims].iter().map(|&d| d as f64).product();
    check_memory(
        name,
        bytes_of(count, 24),
        &format!("a copy of its {} rows", g(count)),
    )?;
    if let Ok(flat) = arr.as_slice() {
        let rows = flat.chunks_exact(3).map(|r| [r[0], r[1], r[2]]).collect();
        return Ok((shape[..leading_dims].to_vec(), rows));
    }
    // Lanes along the last axis in logical order: no intermediate contiguous copy of a
    // strided or broadcast array. Millions of them take seconds: Ctrl-C is checked (the GIL is
    // held, so that is a flag read) every ROWS_PER_SIGNAL_CHECK rows.
    const ROWS_PER_SIGNAL_CHECK: usize = 1 << 16;
    let view = arr.as_array();
    let last = numpy::ndarray::Axis(leading_dims);
    let mut rows = Vec::with_capacity(count as usize);
    for (k, r) in view.lanes(last).into_iter().enumerate() {
        if k % ROWS_PER_SIGNAL_CHECK == 0 {
            arr.py().check_signals()?;
        }
        rows.push([r[0], r[1], r[2]]);
    }
    Ok((shape[..leading_dims].to_vec(), rows))
}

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

/// B layouts of N sensors given as (B, N, 3) `positions` and `directions`: the rows, layout
/// after layout, with B and N. `bytes_per_layout` is what the caller computes per layout (its
/// outputs), checked against the memory limit with the copies.
pub type Layouts = (usize, usize, Vec<[f64; 3]>, Vec<[f64; 3]>);

/// See [`Layouts`]; `what` names the computation in a memory error.
pub fn layouts_from(
    positions: &PyReadonlyArrayDyn<'_, f64>,
    directions: &PyReadonlyArrayDyn<'_, f64>,
    bytes_per_layout: usize,
    what: &str,
) -> PyResult<Layouts> {
    if let [b, n, 3] = positions.shape() {
        let (b, n) = (*b as f64, *n as f64);
        // Positions and directions copied, the validated sensors, the outputs.
        let bytes = bytes_of(b * n, 2 * 24 + SENSOR_BYTES) + bytes_of(b, bytes_per_layout);
        check_memory(
            "positions",
            bytes,
            &format!("{what} of {} layouts of {} sensors", g(b), g(n)),
        )?;
    }
    let (lp, p) = rows3(positions, "positions", 2)?;
    let (ld, d) = rows3(directions, "directions", 2)?;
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
    Ok((b, n, p, d))
}

/// Positions and directions, (N, 3) each.
pub type LayoutArrays = (Py<PyArray2<f64>>, Py<PyArray2<f64>>);

/// The positions and directions of `sensors` as (N, 3) arrays.
pub fn sensors_arrays(py: Python<'_>, sensors: &[Sensor]) -> LayoutArrays {
    let p = Array2::from_shape_fn((sensors.len(), 3), |(k, j)| sensors[k].position()[j]);
    let d = Array2::from_shape_fn((sensors.len(), 3), |(k, j)| sensors[k].direction()[j]);
    (p.into_pyarray(py).unbind(), d.into_pyarray(py).unbind())
}

/// Rows of three values as an (n, 3) array.
pub fn rows_array<V: std::ops::Index<usize, Output = f64>>(
    py: Python<'_>,
    rows: &[V],
) -> Py<PyArray2<f64>> {
    Array2::from_shape_fn((rows.len(), 3), |(k, j)| rows[k][j])
        .into_pyarray(py)
        .unbind()
}

/// A 3 x 3 matrix given as rows, as an array.
pub fn matrix_array(py: Python<'_>, m: &[[f64; 3]; 3]) -> Py<PyArray2<f64>> {
    rows_array(py, m)
}

/// A float array of any shape, flattened in logical order.
pub fn flat(arr: &PyReadonlyArrayDyn<'_, f64>) -> Vec<f64> {
    arr.as_array().iter().copied().collect()
}

/// A 1-D float array as a vector.
pub fn vec1(arr: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    arr.as_array().iter().copied().collect()
}

/// A 1-D float array of exactly `len` entries.
pub fn entries(arr: &PyReadonlyArray1<'_, f64>, name: &str, len: usize) -> PyResult<Vec<f64>> {
    if arr.len() != len {
        return Err(invalid(format!(
            "{name} must have {len} entries, got {}",
            arr.len()
        )));
    }
    Ok(vec1(arr))
}

/// A 1-D float array of exactly `C` entries.
pub fn fixed<const C: usize>(arr: &PyReadonlyArray1<'_, f64>, name: &str) -> PyResult<[f64; C]> {
    let v = entries(arr, name, C)?;
    Ok(core::array::from_fn(|i| v[i]))
}

/// A (3, 3) float array as rows.
pub fn matrix3(arr: &PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<[[f64; 3]; 3]> {
    if arr.shape() != [3, 3] {
        return Err(invalid(format!(
            "{name} must have shape (3, 3), got {:?}",
            arr.shape()
        )));
    }
    let v = arr.as_array();
    Ok(core::array::from_fn(|i| {
        core::array::from_fn(|j| v[(i, j)])
    }))
}

/// An (n, C) float array as rows of `C` values.
pub fn fixed_rows<const C: usize>(
    arr: &PyReadonlyArray2<'_, f64>,
    name: &str,
    n: usize,
) -> PyResult<Vec<[f64; C]>> {
    if arr.shape() != [n, C] {
        return Err(invalid(format!(
            "{name} must have shape ({n}, {C}), got {:?}",
            arr.shape()
        )));
    }
    let v = arr.as_array();
    Ok((0..n)
        .map(|k| core::array::from_fn(|i| v[(k, i)]))
        .collect())
}

/// The values of a 2-D float array, row-major: borrowed when it is C-contiguous, else a copy
/// (checked against the memory limit).
pub fn row_major<'a>(arr: &'a PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<Cow<'a, [f64]>> {
    Ok(match arr.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => {
            let n = arr.len() as f64;
            check_memory(
                name,
                bytes_of(n, 8),
                &format!("a contiguous copy of its {} values", g(n)),
            )?;
            Cow::Owned(arr.as_array().iter().copied().collect())
        }
    })
}

/// An (n, `width`) float array row-major (see [`row_major`]), with n.
pub fn table<'a>(
    arr: &'a PyReadonlyArray2<'_, f64>,
    name: &str,
    width: usize,
) -> PyResult<(usize, Cow<'a, [f64]>)> {
    let shape = arr.shape();
    if shape[1] != width {
        return Err(invalid(format!(
            "{name} must have shape (n, {width}), got ({}, {})",
            shape[0], shape[1]
        )));
    }
    Ok((shape[0], row_major(arr, name)?))
}

/// A float array of shape (n, `cols`), or (`cols`,) as one row, as n and its values row-major.
pub fn table_or_row(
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
    Ok((rows, flat(arr)))
}

/// A new uninitialised float64 array from `numpy.empty` (a failed allocation is a MemoryError,
/// never a panic).
pub fn empty<'py>(py: Python<'py>, shape: &[usize]) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let np = py.import("numpy")?;
    let arr = np.getattr("empty")?.call1((shape.to_vec(),))?;
    Ok(arr.cast_into::<PyArrayDyn<f64>>()?)
}

/// The gyro noise of the axes x, y, z.
pub fn gyro_sigma3(gyro_sigma: &PyReadonlyArrayDyn<'_, f64>) -> PyResult<[f64; 3]> {
    let v = flat(gyro_sigma);
    if v.len() != 3 {
        return Err(invalid("gyro_sigma must hold one value per axis x, y, z"));
    }
    Ok([v[0], v[1], v[2]])
}
