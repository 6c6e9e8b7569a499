//! numpy <-> core conversions with shape checks.

use gfimu_core::layout::GyroAxes;
use numpy::{PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::{CoreError, invalid};
use crate::guard::{bytes_of, check_memory, g};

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
    // Lanes along the last axis in logical order: no intermediate contiguous copy of a
    // strided or broadcast array.
    let view = arr.as_array();
    let last = numpy::ndarray::Axis(leading_dims);
    let rows = view
        .lanes(last)
        .into_iter()
        .map(|r| [r[0], r[1], r[2]])
        .collect();
    Ok((shape[..leading_dims].to_vec(), rows))
}
