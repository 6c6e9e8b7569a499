//! The layouts of the paper's figures and of the literature it reviews, as constant data.
//!
//! A preset is `N` sensors at positions `l r_k` (`r_k` in units of the lever arm `l`, m) with
//! unit directions `d_k`; every preset takes `l` and includes the origin triad (three sensors at
//! `r = 0` along `e_x, e_y, e_z`) where the paper's figure does. The four layouts of Fig. 11
//! ([`FIG11`], Table 2 order) are those of Table 2; `s = 1 / sqrt(2)`.
//!
//! Sensor names say where a sensor is and which way it measures: `"+x:y"` sits at `+l e_x` and
//! measures along `e_y`; `"O:x"` is the origin sensor along `e_x`; `"+x:y+z"` measures along
//! `(e_y + e_z) / sqrt(2)`.
//!
//! ```
//! use gfimu_core::{indices::indices, layout::GyroAxes, presets};
//! let fig6 = presets::SON2026_FIG6.sensors(1.0)?;
//! let ix = indices(&fig6, GyroAxes::NONE)?;
//! assert_eq!((format!("{:.4}", ix.sq2_dop.unwrap()), format!("{:.2}", ix.cond)), ("2.1213".into(), "4.22".into()));
//! # Ok::<(), gfimu_core::Error>(())
//! ```

use crate::error::{Error, Result};
use crate::layout::{GyroAxes, Sensor};

/// A layout of the paper or of the literature it reviews.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preset {
    /// The name (`"son2026_fig6"`).
    pub name: &'static str,
    /// The axes measured by gyroscopes (GR-IMU presets).
    pub gyro_axes: GyroAxes,
    /// One name per sensor (see the module docs).
    pub sensor_names: &'static [&'static str],
    /// Positions in units of the lever arm `l`.
    pub positions: &'static [[f64; 3]],
    /// Unit sensitive directions.
    pub directions: &'static [[f64; 3]],
}

impl Preset {
    /// Number of sensors N.
    pub const fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the preset has no sensor (none has).
    pub const fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Position of sensor `k` for the lever arm `l` (m).
    pub fn position(&self, k: usize, l: f64) -> [f64; 3] {
        self.positions[k].map(|v| v * l)
    }

    /// `(position, direction)` of every sensor for the lever arm `l` (m), not validated.
    pub fn rows(&self, l: f64) -> impl Iterator<Item = ([f64; 3], [f64; 3])> + '_ {
        (0..self.len()).map(move |k| (self.position(k, l), self.directions[k]))
    }

    /// The validated sensors for the lever arm `l` (m) into `out` (N sensors, no allocation).
    ///
    /// # Errors
    /// [`Error::OutOfRange`] for an `l` that is not positive and finite, [`Error::ShapeMismatch`]
    /// for an `out` of the wrong length, and the errors of [`Sensor::new`] for an `l` so large
    /// that a position is invalid.
    pub fn sensors_into(&self, l: f64, out: &mut [Sensor]) -> Result<()> {
        check_lever_arm(l)?;
        if out.len() != self.len() {
            return Err(Error::ShapeMismatch {
                argument: "out (one per sensor of the preset)",
                expected: self.len(),
                got: out.len(),
            });
        }
        for (k, o) in out.iter_mut().enumerate() {
            *o = Sensor::at_index(self.position(k, l), self.directions[k], k)?;
        }
        Ok(())
    }

    /// The validated sensors for the lever arm `l` (m).
    ///
    /// # Errors
    /// As [`Preset::sensors_into`].
    #[cfg(feature = "alloc")]
    pub fn sensors(&self, l: f64) -> Result<alloc::vec::Vec<Sensor>> {
        check_lever_arm(l)?;
        (0..self.len())
            .map(|k| Sensor::at_index(self.position(k, l), self.directions[k], k))
            .collect()
    }
}

fn check_lever_arm(l: f64) -> Result<()> {
    if l.is_finite() && l > 0.0 {
        Ok(())
    } else {
        Err(Error::OutOfRange {
            argument: "l",
            requirement: "positive and finite (m)",
            value: l,
        })
    }
}

/// The preset called `name`, if any.
pub fn find(name: &str) -> Option<&'static Preset> {
    ALL.iter().copied().find(|p| p.name == name)
}

// Unit vectors, and the diagonal directions 1/sqrt(2) (e_i +- e_j). The division is the one
// `(e_i + e_j) / sqrt(2)` rounds to (not `FRAC_1_SQRT_2`, one ulp larger).
const O: [f64; 3] = [0.0; 3];
const X: [f64; 3] = [1.0, 0.0, 0.0];
const Y: [f64; 3] = [0.0, 1.0, 0.0];
const Z: [f64; 3] = [0.0, 0.0, 1.0];
const NX: [f64; 3] = [-1.0, 0.0, 0.0];
const NY: [f64; 3] = [0.0, -1.0, 0.0];
const NZ: [f64; 3] = [0.0, 0.0, -1.0];
const S: f64 = 1.0 / core::f64::consts::SQRT_2;

const TRIAD_NAMES: [&str; 3] = ["O:x", "O:y", "O:z"];

/// The origin triad: three accelerometers at `r = 0` along `e_x, e_y, e_z`, the first three
/// sensors of most presets (not a preset of its own: [`GR_FIG9`] is it with gyros on y and z).
pub const ORIGIN_TRIAD: Preset = Preset {
    name: "origin_triad",
    gyro_axes: GyroAxes::NONE,
    sensor_names: &TRIAD_NAMES,
    positions: &[O, O, O],
    directions: &[X, Y, Z],
};

/// Tan et al. 2001 (the cube of Chen et al. 1994), Fig. 11a / Fig. 8b: the origin triad and six
/// accelerometers at the centres of the faces of a cube of half-side `l`, measuring at 45 deg
/// in the face plane.
pub const TAN2001: Preset = Preset {
    name: "tan2001",
    gyro_axes: GyroAxes::NONE,
    sensor_names: &[
        TRIAD_NAMES[0],
        TRIAD_NAMES[1],
        TRIAD_NAMES[2],
        "+x:y+z",
        "-x:y-z",
        "+y:x+z",
        "-y:-x+z",
        "+z:x+y",
        "-z:x-y",
    ],
    positions: &[O, O, O, X, NX, Y, NY, Z, NZ],
    directions: &[
        X,
        Y,
        Z,
        [0.0, S, S],
        [0.0, S, -S],
        [S, 0.0, S],
        [-S, 0.0, S],
        [S, S, 0.0],
        [S, -S, 0.0],
    ],
};

/// Vaknin & Klein 2016, Fig. 11b / Fig. 8c: tangential pairs on opposite sides of each axis
/// (H of rank 6).
pub const VAKNIN2016: Preset = Preset {
    name: "vaknin2016",
    gyro_axes: GyroAxes::NONE,
    sensor_names: &[
        TRIAD_NAMES[0],
        TRIAD_NAMES[1],
        TRIAD_NAMES[2],
        "+x:y",
        "-x:y",
        "+y:z",
        "-y:z",
        "+z:x",
        "-z:x",
    ],
    positions: &[O, O, O, X, NX, Y, NY, Z, NZ],
    directions: &[X, Y, Z, Y, Y, Z, Z, X, X],
};

/// Padgaonkar, Krieger & King 1975, Fig. 11c / Fig. 8d: two tangential accelerometers at `+l`
/// on each axis.
pub const PADGAONKAR1975: Preset = Preset {
    name: "padgaonkar1975",
    gyro_axes: GyroAxes::NONE,
    sensor_names: &[
        TRIAD_NAMES[0],
        TRIAD_NAMES[1],
        TRIAD_NAMES[2],
        "+x:y",
        "+x:z",
        "+y:x",
        "+y:z",
        "+z:x",
        "+z:y",
    ],
    positions: &[O, O, O, X, X, Y, Y, Z, Z],
    directions: &[X, Y, Z, Y, Z, X, Z, X, Y],
};

/// The paper's Fig. 6 (Fig. 11d): a centripetal and a tangential accelerometer at `+l` on each
/// axis, with both differential (Eqs. 34-36) and algebraic (Eqs. 37-39) equations.
pub const SON2026_FIG6: Preset = Preset {
    name: "son2026_fig6",
    gyro_axes: GyroAxes::NONE,
    sensor_names: &[
        TRIAD_NAMES[0],
        TRIAD_NAMES[1],
        TRIAD_NAMES[2],
        "+x:-x",
        "+x:y",
        "+y:-y",
        "+y:z",
        "+z:x",
        "+z:-z",
    ],
    positions: &[O, O, O, X, X, Y, Y, Z, Z],
    directions: &[X, Y, Z, NX, Y, NY, Z, X, NZ],
};

/// Edwan, Knedlik & Loffeld 2011, Fig. 7 / Fig. 8e: the origin triad and a triad at `+l` on
/// each axis, 12 accelerometers, H of full rank (Eqs. 46-66).
pub const EDWAN2011: Preset = Preset {
    name: "edwan2011",
    gyro_axes: GyroAxes::NONE,
    sensor_names: &[
        TRIAD_NAMES[0],
        TRIAD_NAMES[1],
        TRIAD_NAMES[2],
        "+x:x",
        "+x:y",
        "+x:z",
        "+y:x",
        "+y:y",
        "+y:z",
        "+z:x",
        "+z:y",
        "+z:z",
    ],
    positions: &[O, O, O, X, X, X, Y, Y, Y, Z, Z, Z],
    directions: &[X, Y, Z, X, Y, Z, X, Y, Z, X, Y, Z],
};

/// The three-tangential layout of Schuler et al. 1967 type (Fig. 5 / Fig. 8a): one tangential
/// accelerometer per plane, differential equations only (Eq. 25).
pub const TANGENTIAL3: Preset = Preset {
    name: "tangential3",
    gyro_axes: GyroAxes::NONE,
    sensor_names: &[
        TRIAD_NAMES[0],
        TRIAD_NAMES[1],
        TRIAD_NAMES[2],
        "+x:y",
        "+y:z",
        "+z:x",
    ],
    positions: &[O, O, O, X, Y, Z],
    directions: &[X, Y, Z, Y, Z, X],
};

/// The planar GF-IMU of Fig. 3 (Section 3.1): two sensors at the origin, a tangential and a
/// centripetal one at `+l e_x`; motion in the xy plane (gyro axes `xy` state `w_x = w_y = 0`).
pub const PLANAR2D: Preset = Preset {
    name: "planar2d",
    gyro_axes: GyroAxes::from_bits(0b011),
    sensor_names: &[TRIAD_NAMES[0], TRIAD_NAMES[1], "+x:y", "+x:-x"],
    positions: &[O, O, X, X],
    directions: &[X, Y, Y, NX],
};

/// The GR-IMU of Fig. 9: the origin triad, gyros on y and z.
pub const GR_FIG9: Preset = Preset {
    name: "gr_fig9",
    gyro_axes: GyroAxes::from_bits(0b110),
    ..ORIGIN_TRIAD
};

/// The GR-IMU of Fig. 10a: gyros on y and z, a tangential accelerometer at `+l e_y` along `e_z`
/// (Eq. 67 as corrected, see the [errata](crate::equations_map)).
pub const GR_FIG10A: Preset = Preset {
    name: "gr_fig10a",
    gyro_axes: GyroAxes::from_bits(0b110),
    sensor_names: &[TRIAD_NAMES[0], TRIAD_NAMES[1], TRIAD_NAMES[2], "+y:z"],
    positions: &[O, O, O, Y],
    directions: &[X, Y, Z, Z],
};

/// The GR-IMU of Fig. 10b: gyros on y and z, a centripetal accelerometer at `+l e_y` along
/// `e_y` (Eq. 68).
pub const GR_FIG10B: Preset = Preset {
    name: "gr_fig10b",
    gyro_axes: GyroAxes::from_bits(0b110),
    sensor_names: &[TRIAD_NAMES[0], TRIAD_NAMES[1], TRIAD_NAMES[2], "+y:y"],
    positions: &[O, O, O, Y],
    directions: &[X, Y, Z, Y],
};

/// The GR-IMU of Figs. 10a and 10b together (Eqs. 67-70): both kinds of equation for the x rate.
pub const GR_FIG10: Preset = Preset {
    name: "gr_fig10",
    gyro_axes: GyroAxes::from_bits(0b110),
    sensor_names: &[
        TRIAD_NAMES[0],
        TRIAD_NAMES[1],
        TRIAD_NAMES[2],
        "+y:z",
        "+y:y",
    ],
    positions: &[O, O, O, Y, Y],
    directions: &[X, Y, Z, Z, Y],
};

/// Every preset, in the order the Python package lists them.
pub const ALL: [&Preset; 11] = [
    &TAN2001,
    &VAKNIN2016,
    &PADGAONKAR1975,
    &SON2026_FIG6,
    &EDWAN2011,
    &TANGENTIAL3,
    &PLANAR2D,
    &GR_FIG9,
    &GR_FIG10A,
    &GR_FIG10B,
    &GR_FIG10,
];

/// The four layouts of the paper's Fig. 11 (a-d), in Table 2 order.
pub const FIG11: [&Preset; 4] = [&TAN2001, &VAKNIN2016, &PADGAONKAR1975, &SON2026_FIG6];

#[cfg(test)]
mod tests {
    use super::*;

    /// The vector a name part spells: "x" -> e_x, "-y" -> -e_y, "y-z" -> (e_y - e_z)/sqrt(2).
    fn spelled(spec: &str) -> [f64; 3] {
        let (mut v, mut sign, mut count) = ([0.0f64; 3], 1.0, 0);
        for ch in spec.chars() {
            match ch {
                '+' => sign = 1.0,
                '-' => sign = -1.0,
                axis => {
                    v["xyz".find(axis).unwrap()] += sign;
                    sign = 1.0;
                    count += 1;
                }
            }
        }
        v.map(|c| c / (count as f64).sqrt())
    }

    #[test]
    fn every_sensor_sits_and_points_where_its_name_says() {
        for p in ALL.iter().chain([&&ORIGIN_TRIAD]) {
            assert_eq!(p.sensor_names.len(), p.len(), "{}", p.name);
            assert_eq!(p.directions.len(), p.len(), "{}", p.name);
            for (k, name) in p.sensor_names.iter().enumerate() {
                let (at, along) = name.split_once(':').unwrap();
                let want = if at == "O" { [0.0; 3] } else { spelled(at) };
                assert_eq!(p.positions[k], want, "{} {name}", p.name);
                assert_eq!(p.directions[k], spelled(along), "{} {name}", p.name);
            }
        }
    }

    #[test]
    fn names_are_unique_and_found() {
        for (i, p) in ALL.iter().enumerate() {
            assert_eq!(find(p.name), Some(*p));
            assert!(ALL[..i].iter().all(|q| q.name != p.name));
        }
        assert_eq!(find("nope"), None);
    }

    #[test]
    fn sensors_scale_with_the_lever_arm_and_refuse_a_bad_one() {
        let s = EDWAN2011.sensors(0.25).unwrap();
        assert_eq!(s.len(), 12);
        assert_eq!(s[4].position().as_slice(), &[0.25, 0.0, 0.0]);
        assert_eq!(s[4].direction().as_slice(), &[0.0, 1.0, 0.0]);
        for l in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(EDWAN2011.sensors(l).is_err());
        }
        let mut buf = [Sensor::new([0.0; 3], [1.0, 0.0, 0.0]).unwrap(); 3];
        GR_FIG9.sensors_into(2.0, &mut buf).unwrap();
        assert!(TAN2001.sensors_into(1.0, &mut buf).is_err());
    }
}
