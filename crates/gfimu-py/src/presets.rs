//! The layouts of the paper (`gfimu_core::presets`); `gfimu.presets` adds their sources.

use gfimu_core::presets::{self, Preset};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;

use crate::errors::{CoreError, invalid};
use crate::guard::guard;

/// A preset at a lever arm: its sensor names, positions (m) and unit directions (N, 3).
#[pyclass(frozen, get_all, module = "gfimu._core")]
pub struct PresetLayout {
    name: &'static str,
    gyro_axes: String,
    sensor_names: Vec<&'static str>,
    positions: Py<PyArray2<f64>>,
    directions: Py<PyArray2<f64>>,
}

fn lookup(name: &str) -> PyResult<&'static Preset> {
    presets::find(name).ok_or_else(|| invalid(format!("name: unknown preset {name:?}")))
}

/// The names of the presets, in order.
#[pyfunction]
fn preset_names() -> Vec<&'static str> {
    presets::ALL.iter().map(|p| p.name).collect()
}

/// Preset `name` at lever arm `l` (m); raises for an unknown name or an invalid `l`.
#[pyfunction]
fn preset_layout(py: Python<'_>, name: &str, l: f64) -> PyResult<PresetLayout> {
    guard(|| {
        let p = lookup(name)?;
        // The core's checks of the lever arm and of the sensors it places.
        p.sensors(l).map_err(CoreError)?;
        let positions = Array2::from_shape_fn((p.len(), 3), |(k, j)| p.position(k, l)[j]);
        let directions = Array2::from_shape_fn((p.len(), 3), |(k, j)| p.directions[k][j]);
        Ok(PresetLayout {
            name: p.name,
            gyro_axes: p.gyro_axes.to_string(),
            sensor_names: p.sensor_names.to_vec(),
            positions: positions.into_pyarray(py).unbind(),
            directions: directions.into_pyarray(py).unbind(),
        })
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PresetLayout>()?;
    m.add_function(wrap_pyfunction!(preset_names, m)?)?;
    m.add_function(wrap_pyfunction!(preset_layout, m)?)?;
    Ok(())
}
