//! Strapdown navigation (`gfimu_core::nav`).

use gfimu_core::nav;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::convert::{fixed, fixed_rows, rows_array, vec1};
use crate::errors::{CoreError, renamed};
use crate::guard::{bytes_of, check_memory, g, guard};

/// Strapdown navigation: attitude quaternions `q` (n, 4), velocity `v` and position `p` (n, 3).
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct Navigation {
    q: Py<PyArray2<f64>>,
    v: Py<PyArray2<f64>>,
    p: Py<PyArray2<f64>>,
}

/// Strapdown integration. Releases the GIL.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn strapdown(
    py: Python<'_>,
    t: PyReadonlyArray1<'_, f64>,
    omega: PyReadonlyArray2<'_, f64>,
    f: PyReadonlyArray2<'_, f64>,
    q0: PyReadonlyArray1<'_, f64>,
    v0: PyReadonlyArray1<'_, f64>,
    p0: PyReadonlyArray1<'_, f64>,
    gravity: PyReadonlyArray1<'_, f64>,
) -> PyResult<Navigation> {
    guard(|| {
        let n = t.len();
        // Copies of t, omega and f; q, v, p twice (the core's rows and the arrays).
        check_memory(
            "t",
            bytes_of(n as f64, (1 + 3 + 3 + 2 * (4 + 3 + 3)) * 8),
            &format!("the navigation of {} samples", g(n as f64)),
        )?;
        let tv = vec1(&t);
        let w = fixed_rows::<3>(&omega, "omega", n)?;
        let fv = fixed_rows::<3>(&f, "f", n)?;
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
        Ok(Navigation {
            q: Array2::from_shape_fn((n, 4), |(k, i)| q[k][i])
                .into_pyarray(py)
                .unbind(),
            v: rows_array(py, &v),
            p: rows_array(py, &p),
        })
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
        let (qa, qb) = (
            fixed_rows::<4>(&a, "q", n)?,
            fixed_rows::<4>(&b, "q_ref", n)?,
        );
        let mut out = vec![0.0; n];
        // The core calls the two histories a and b: name them as `gfimu.nav.attitude_error`.
        py.detach(|| nav::attitude_errors(&qa, &qb, &mut out))
            .map_err(|e| CoreError(renamed(renamed(e, "a", "q"), "b", "q_ref")))?;
        Ok(Array1::from(out).into_pyarray(py))
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Navigation>()?;
    m.add_function(wrap_pyfunction!(strapdown, m)?)?;
    m.add_function(wrap_pyfunction!(attitude_errors, m)?)?;
    m.add("STANDARD_GRAVITY", nav::STANDARD_GRAVITY)?;
    Ok(())
}
