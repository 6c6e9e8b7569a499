//! Indices of many layouts at once (with `alloc`).

use super::*;
use alloc::vec::Vec;

/// Receives the indices of layout `b` of a batch.
pub trait BatchSink {
    /// Called once per layout, in order.
    fn put(&mut self, b: usize, ix: &Indices);
}

impl<F: FnMut(usize, &Indices)> BatchSink for F {
    fn put(&mut self, b: usize, ix: &Indices) {
        self(b, ix)
    }
}

/// Indices of B layouts of `n_sensors` sensors each; `positions` and `directions` hold
/// `B * n_sensors` rows, layout after layout. Every input is validated before any result is
/// produced, so on error `sink` has not been called.
///
/// # Errors
/// As [`Sensor::new`] (the message names the layout and sensor), [`Error::ShapeMismatch`] when
/// the row counts do not fit `n_sensors`.
pub fn indices_batch(
    positions: &[[f64; 3]],
    directions: &[[f64; 3]],
    n_sensors: usize,
    gyro: GyroAxes,
    sink: &mut impl BatchSink,
) -> Result<()> {
    indices_batch_with(
        positions,
        directions,
        n_sensors,
        gyro,
        sink,
        &mut crate::interrupt::never(),
    )
}

/// [`indices_batch`], calling `keep_going` every [`crate::interrupt::CHECK_EVERY`] sensors
/// while validating and every as many layouts while evaluating.
///
/// # Errors
/// As [`indices_batch`], and [`Error::Interrupted`] when `keep_going` returns `false`.
pub fn indices_batch_with(
    positions: &[[f64; 3]],
    directions: &[[f64; 3]],
    n_sensors: usize,
    gyro: GyroAxes,
    sink: &mut impl BatchSink,
    keep_going: crate::interrupt::KeepGoing<'_>,
) -> Result<()> {
    use crate::interrupt::{CHECK_EVERY, check};
    let sensors = batch_sensors(positions, directions, n_sensors, keep_going)?;
    for (b, layout) in sensors.chunks_exact(n_sensors).enumerate() {
        if b % CHECK_EVERY == 0 {
            check(keep_going)?;
        }
        let ix = indices(layout, gyro)?;
        sink.put(b, &ix);
    }
    Ok(())
}

/// The sensors of a batch of layouts of `n_sensors` each (`positions` / `directions` row by
/// row, layout after layout), checked; an invalid sensor is named with its layout.
///
/// # Errors
/// [`Error::InvalidGeometry`] for `n_sensors == 0` or an invalid sensor;
/// [`Error::ShapeMismatch`] for buffers that do not hold whole layouts;
/// [`Error::Interrupted`].
pub(crate) fn batch_sensors(
    positions: &[[f64; 3]],
    directions: &[[f64; 3]],
    n_sensors: usize,
    keep_going: crate::interrupt::KeepGoing<'_>,
) -> Result<Vec<Sensor>> {
    use crate::interrupt::{CHECK_EVERY, check};
    if n_sensors == 0 {
        return Err(Error::InvalidGeometry {
            argument: "positions",
            reason: "a layout needs at least one sensor".into(),
        });
    }
    if directions.len() != positions.len() {
        return Err(Error::ShapeMismatch {
            argument: "directions (one per position)",
            expected: positions.len(),
            got: directions.len(),
        });
    }
    if positions.len() % n_sensors != 0 {
        return Err(Error::ShapeMismatch {
            argument: "positions (rows, a multiple of n_sensors)",
            expected: n_sensors,
            got: positions.len(),
        });
    }
    let mut sensors = Vec::with_capacity(positions.len());
    for (i, (p, d)) in positions.iter().zip(directions).enumerate() {
        if i % CHECK_EVERY == 0 {
            check(keep_going)?;
        }
        let s =
            Sensor::at_index(*p, *d, i % n_sensors).map_err(|e| e.at("layout", i / n_sensors))?;
        sensors.push(s);
    }
    Ok(sensors)
}
