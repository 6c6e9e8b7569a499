//! The rule-based placement of Section 2.2 (Fig. 1).

use alloc::vec::Vec;

use nalgebra::Vector3;
use rand::RngExt;

use super::sampling::{on_circle, rng_for, unit3};
use super::{check_lever_arm, origin_triad};
use crate::detail;
use crate::error::{Error, Result};
use crate::layout::{GyroAxes, Sensor};

/// The rule-based placement of Section 2.2 (Fig. 1), drawn at random.
///
/// For every axis without a gyro (all three for a GF-IMU) the plane normal to it (xy for z,
/// yz for x, zx for y) gets `per_plane = n_rot / (number of such axes)` accelerometers on its
/// circle of radius `l` (m): the 1st anywhere with any direction, the 2nd anywhere with a
/// different direction, the 3rd with the direction normal to the plane. With the origin triad
/// (first, when `include_origin_triad`) a GF-IMU draw has rank `3 + n_rot` with probability one.
///
/// ```
/// use gfimu_core::{design::rule_based, indices::indices, layout::GyroAxes};
/// let s = rule_based(6, 0.05, 7, GyroAxes::NONE, true).unwrap();
/// assert_eq!((s.len(), indices(&s, GyroAxes::NONE).unwrap().rank), (9, 9));
/// ```
///
/// # Errors
/// [`Error::Unsupported`] for an `n_rot` the rule does not define (the message lists the valid
/// ones) or gyros on all three axes; [`Error::OutOfRange`] for a non-positive `l`.
pub fn rule_based(
    n_rot: usize,
    l: f64,
    seed: u64,
    gyro: GyroAxes,
    include_origin_triad: bool,
) -> Result<Vec<Sensor>> {
    check_lever_arm(l)?;
    let axes: Vec<usize> = (0..3).filter(|&i| !gyro.contains_index(i)).collect();
    if axes.is_empty() {
        return Err(Error::Unsupported(
            "n_rot: with gyros on x, y and z no rotation accelerometers are needed".into(),
        ));
    }
    let k = axes.len();
    if n_rot == 0 || n_rot % k != 0 || n_rot / k > 3 {
        return Err(Error::Unsupported(detail!(
            "n_rot = {n_rot} is not covered by the rule of Fig. 1 for gyro axes \"{}\"; valid: {}, {}, {}",
            gyro,
            k,
            2 * k,
            3 * k
        )));
    }
    let per_plane = n_rot / k;
    let mut rng = rng_for(seed, 0);
    let mut out = Vec::with_capacity(n_rot + 3);
    if include_origin_triad {
        out.extend(origin_triad());
    }
    // Sensors are listed round by round: the 1st of every plane, then the 2nd, then the 3rd.
    let mut first_dir = [Vector3::zeros(); 3];
    for round in 0..per_plane {
        for &axis in &axes {
            let angle = rng.random_range(0.0..core::f64::consts::TAU);
            let pos = on_circle(axis, angle, l);
            let dir = match round {
                0 => {
                    let d = unit3(&mut rng);
                    first_dir[axis] = d;
                    d
                }
                1 => loop {
                    let d = unit3(&mut rng);
                    // "Different direction": not parallel to the first one of the plane.
                    if d.cross(&first_dir[axis]).norm() > 0.1 {
                        break d;
                    }
                },
                _ => {
                    let mut d = Vector3::zeros();
                    d[axis] = 1.0;
                    d
                }
            };
            out.push(Sensor::new(pos, dir.into())?);
        }
    }
    Ok(out)
}
