//! numpy <-> core conversions with shape checks.

use gfimu_core::layout::GyroAxes;
use numpy::{PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::{CoreError, invalid};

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
    let view = arr.as_array();
    let rows = view
        .as_standard_layout()
        .as_slice()
        .map(|s| s.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
        .unwrap_or_default();
    Ok((shape[..leading_dims].to_vec(), rows))
}
