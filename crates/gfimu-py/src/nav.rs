//! Strapdown navigation.

use gfimu_core::nav;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{CoreError, invalid};
use crate::guard::{bytes_of, check_memory, g, guard};

fn rows<const C: usize>(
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

fn fixed<const C: usize>(arr: &PyReadonlyArray1<'_, f64>, name: &str) -> PyResult<[f64; C]> {
    if arr.len() != C {
        return Err(invalid(format!(
            "{name} must have {C} entries, got {}",
            arr.len()
        )));
    }
    let v = arr.as_array();
    Ok(core::array::from_fn(|i| v[i]))
}

/// Strapdown integration; dict of q (n, 4), v (n, 3), p (n, 3). Releases the GIL.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn strapdown<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    omega: PyReadonlyArray2<'py, f64>,
    f: PyReadonlyArray2<'py, f64>,
    q0: PyReadonlyArray1<'py, f64>,
    v0: PyReadonlyArray1<'py, f64>,
    p0: PyReadonlyArray1<'py, f64>,
    gravity: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let n = t.len();
        // Copies of t, omega and f; q, v, p twice (the core's rows and the arrays).
        check_memory(
            "t",
            bytes_of(n as f64, (1 + 3 + 3 + 2 * (4 + 3 + 3)) * 8),
            &format!("the navigation of {} samples", g(n as f64)),
        )?;
        let tv: Vec<f64> = t.as_array().iter().copied().collect();
        let w = rows::<3>(&omega, "omega", n)?;
        let fv = rows::<3>(&f, "f", n)?;
        let (q0, v0, p0, g) = (
            fixed::<4>(&q0, "q0")?,
            fixed::<3>(&v0, "v0")?,
            fixed::<3>(&p0, "p0")?,
            fixed::<3>(&gravity, "gravity")?,
        );
        let (q, v, p) = py
            .detach(|| {
                let (mut q, mut v, mut p) =
                    (vec![[0.0; 4]; n], vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
                nav::strapdown(&tv, &w, &fv, q0, v0, p0, g, &mut q, &mut v, &mut p)
                    .map(|_| (q, v, p))
            })
            .map_err(CoreError)?;
        let d = PyDict::new(py);
        d.set_item(
            "q",
            Array2::from_shape_fn((n, 4), |(k, i)| q[k][i]).into_pyarray(py),
        )?;
        d.set_item(
            "v",
            Array2::from_shape_fn((n, 3), |(k, i)| v[k][i]).into_pyarray(py),
        )?;
        d.set_item(
            "p",
            Array2::from_shape_fn((n, 3), |(k, i)| p[k][i]).into_pyarray(py),
        )?;
        Ok(d)
    })
}

/// Rotation angle (rad) between the attitudes of two (n, 4) quaternion arrays, row by row.
#[pyfunction]
fn attitude_errors<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    guard(|| {
        let n = a.shape()[0];
        check_memory(
            "q",
            bytes_of(n as f64, (4 + 4 + 1 + 1) * 8),
            &format!("the errors of {} attitudes", g(n as f64)),
        )?;
        let (qa, qb) = (rows::<4>(&a, "a", n)?, rows::<4>(&b, "b", n)?);
        let out = qa
            .iter()
            .zip(&qb)
            .map(|(x, y)| nav::attitude_error(*x, *y))
            .collect::<gfimu_core::Result<Vec<f64>>>()
            .map_err(CoreError)?;
        Ok(Array1::from(out).into_pyarray(py))
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(strapdown, m)?)?;
    m.add_function(wrap_pyfunction!(attitude_errors, m)?)?;
    m.add("STANDARD_GRAVITY", nav::STANDARD_GRAVITY)?;
    Ok(())
}
