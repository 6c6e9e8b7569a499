//! Sensors, layouts and gyro-axis sets: validated geometry of an accelerometer array.
//!
//! A [`Sensor`] is a single-axis accelerometer at position `r` (m, body frame, origin at the
//! reference point) with unit sensitive direction `d`. A layout is a slice of sensors
//! (`&[Sensor]`, available without `alloc`) or an owned `Layout` (with `alloc`).

use nalgebra::{Matrix3, Vector3};

use crate::detail;
use crate::error::{Error, Result};
use crate::math;

/// Directions with a norm below this are rejected.
pub const MIN_DIRECTION_NORM: f64 = 1e-9;

/// Largest accepted position component (m). Beyond it the squares in `H^T H` could overflow;
/// no rigid body is a million kilometres across.
pub const MAX_POSITION: f64 = 1e9;

/// One single-axis accelerometer: where it sits and which way it measures.
///
/// ```
/// use gfimu_core::layout::Sensor;
/// let s = Sensor::new([0.05, 0.0, 0.0], [0.0, 2.0, 0.0]).unwrap();
/// assert_eq!(s.direction().y, 1.0); // directions are normalised
/// assert!(Sensor::new([0.0; 3], [0.0; 3]).is_err()); // a zero direction is not a sensor
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    position: Vector3<f64>,
    direction: Vector3<f64>,
}

impl Sensor {
    /// A sensor at `position` (m) measuring along `direction` (any non-zero length; normalised).
    ///
    /// # Errors
    /// [`Error::NotFinite`] for NaN/inf components, [`Error::InvalidGeometry`] for a direction
    /// shorter than [`MIN_DIRECTION_NORM`] or a position component beyond [`MAX_POSITION`].
    pub fn new(position: [f64; 3], direction: [f64; 3]) -> Result<Self> {
        Self::checked(position, direction, 0, false)
    }

    /// As [`Sensor::new`], but error messages name sensor `index` of a layout.
    pub fn at_index(position: [f64; 3], direction: [f64; 3], index: usize) -> Result<Self> {
        Self::checked(position, direction, index, true)
    }

    fn checked(
        position: [f64; 3],
        direction: [f64; 3],
        index: usize,
        indexed: bool,
    ) -> Result<Self> {
        let which = |i: usize| {
            if indexed {
                detail!("sensor {index}, component {i}")
            } else {
                detail!("component {i}")
            }
        };
        for (i, v) in position.iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::NotFinite {
                    argument: "positions",
                    detail: detail!("{}: {v}", which(i)),
                });
            }
            if v.abs() > MAX_POSITION {
                return Err(Error::InvalidGeometry {
                    argument: "positions",
                    reason: detail!(
                        "{} is {} m, beyond the accepted {MAX_POSITION:e} m",
                        which(i),
                        crate::error::G(*v)
                    ),
                });
            }
        }
        for (i, v) in direction.iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::NotFinite {
                    argument: "directions",
                    detail: detail!("{}: {v}", which(i)),
                });
            }
        }
        let d = Vector3::from(direction);
        // Scale before squaring so that huge or tiny components neither overflow nor underflow.
        let scale = d.amax();
        let norm = if scale > 0.0 {
            scale * math::sqrt((d / scale).norm_squared())
        } else {
            0.0
        };
        if norm < MIN_DIRECTION_NORM {
            let at = if indexed {
                detail!("sensor {index}")
            } else {
                detail!("the sensor")
            };
            return Err(Error::InvalidGeometry {
                argument: "directions",
                reason: detail!(
                    "{at} has a direction of norm {norm:e}; a sensing direction needs norm >= {MIN_DIRECTION_NORM:e}"
                ),
            });
        }
        Ok(Sensor {
            position: Vector3::from(position),
            // The norm itself may overflow (components near f64::MAX); its scaled form does not.
            direction: (d / scale) / math::sqrt((d / scale).norm_squared()),
        })
    }

    /// Position `r` in m (body frame).
    pub fn position(&self) -> &Vector3<f64> {
        &self.position
    }

    /// Unit sensitive direction `d`.
    pub fn direction(&self) -> &Vector3<f64> {
        &self.direction
    }

    /// This sensor after the rigid rotation `rotation` (a proper orthogonal matrix) of the body
    /// about the origin: `r -> R r`, `d -> R d`.
    pub fn rotated(&self, rotation: &Matrix3<f64>) -> Sensor {
        let d = rotation * self.direction;
        Sensor {
            position: rotation * self.position,
            direction: d / d.norm(),
        }
    }

    /// This sensor with its position scaled by `factor` (direction unchanged).
    pub fn scaled(&self, factor: f64) -> Sensor {
        Sensor {
            position: self.position * factor,
            direction: self.direction,
        }
    }
}

/// A body axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// Body x.
    X = 0,
    /// Body y.
    Y = 1,
    /// Body z.
    Z = 2,
}

/// A set of body axes on which a gyroscope measures the angular rate (GR-IMU); empty for a GF-IMU.
///
/// ```
/// use gfimu_core::layout::{Axis, GyroAxes};
/// let g = GyroAxes::parse("zy").unwrap();
/// assert!(g.contains(Axis::Y) && g.contains(Axis::Z) && !g.contains(Axis::X));
/// assert_eq!(g.to_string(), "yz");
/// assert!(GyroAxes::parse("xx").is_err() && GyroAxes::parse("w").is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct GyroAxes(u8);

impl GyroAxes {
    /// No gyroscopes (a GF-IMU).
    pub const NONE: GyroAxes = GyroAxes(0);

    /// Parse a string of distinct axis letters (`"x"`, `"yz"`, ...; case-insensitive; `""` for none).
    ///
    /// # Errors
    /// [`Error::InvalidGyroAxes`] for an unknown letter or a repeated axis.
    pub fn parse(text: &str) -> Result<Self> {
        let mut mask = 0u8;
        for ch in text.chars() {
            let bit = match ch {
                'x' | 'X' => 1,
                'y' | 'Y' => 2,
                'z' | 'Z' => 4,
                _ => {
                    return Err(Error::InvalidGyroAxes {
                        reason: detail!("unknown axis {ch:?} in {text:?}"),
                    });
                }
            };
            if mask & bit != 0 {
                return Err(Error::InvalidGyroAxes {
                    reason: detail!("axis {ch:?} repeated in {text:?}"),
                });
            }
            mask |= bit;
        }
        Ok(GyroAxes(mask))
    }

    /// The set from a bit mask (bit 0 = x, 1 = y, 2 = z); higher bits are ignored.
    pub const fn from_bits(bits: u8) -> Self {
        GyroAxes(bits & 7)
    }

    /// Bit mask, bit 0 = x.
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// Whether axis `axis` has a gyroscope.
    pub const fn contains(self, axis: Axis) -> bool {
        self.0 & (1 << axis as u8) != 0
    }

    /// Whether axis index `i` (0 = x) has a gyroscope.
    pub const fn contains_index(self, i: usize) -> bool {
        i < 3 && self.0 & (1 << i) != 0
    }

    /// Number of gyro axes.
    pub const fn count(self) -> usize {
        self.0.count_ones() as usize
    }

    /// Whether there are no gyros.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The axes whose gyro reads at `rates` (rad/s, x, y, z): a gyro axis whose rate is finite
    /// and `|rate| < range`. NaN (missing) and `|rate| >= range` (saturated) do not read.
    ///
    /// ```
    /// use gfimu_core::layout::GyroAxes;
    /// let xyz = GyroAxes::parse("xyz").unwrap();
    /// assert_eq!(xyz.reading(&[1.0, f64::NAN, -40.0], 34.9), GyroAxes::parse("x").unwrap());
    /// ```
    #[inline]
    pub fn reading(self, rates: &[f64; 3], range: f64) -> GyroAxes {
        let mut bits = 0u8;
        for (i, g) in rates.iter().enumerate() {
            if self.contains_index(i) && g.abs() < range {
                bits |= 1 << i;
            }
        }
        GyroAxes(bits)
    }
}

impl core::fmt::Display for GyroAxes {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        for (i, c) in ["x", "y", "z"].iter().enumerate() {
            if self.contains_index(i) {
                f.write_str(c)?;
            }
        }
        Ok(())
    }
}

/// Validate `positions` and `directions` (equal lengths, at least one sensor) into `out`,
/// a caller-provided buffer of the same length (no allocation).
///
/// # Errors
/// As [`Sensor::new`], plus [`Error::ShapeMismatch`] for unequal or wrong lengths and
/// [`Error::InvalidGeometry`] for an empty layout.
pub fn sensors_into(
    positions: &[[f64; 3]],
    directions: &[[f64; 3]],
    out: &mut [Sensor],
) -> Result<()> {
    check_lengths(positions.len(), directions.len())?;
    if out.len() != positions.len() {
        return Err(Error::ShapeMismatch {
            argument: "out",
            expected: positions.len(),
            got: out.len(),
        });
    }
    for (k, ((p, d), o)) in positions
        .iter()
        .zip(directions)
        .zip(out.iter_mut())
        .enumerate()
    {
        *o = Sensor::at_index(*p, *d, k)?;
    }
    Ok(())
}

/// Accepted range of the noise standard deviations of the filters: whitening by `1 / sigma`
/// neither overflows nor underflows their Gram matrices.
pub const SIGMA_RANGE: (f64, f64) = (1e-100, 1e100);

/// How [`check_sigmas`] reads per-sensor noise standard deviations: what each user accepts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SigmaRule {
    /// The argument the errors name.
    pub argument: &'static str,
    /// It with the length it must have, named for a wrong length.
    pub length: &'static str,
    /// One value may stand for every sensor.
    pub one_for_all: bool,
    /// Zero is accepted (an exact sensor).
    pub zero: bool,
    /// Finite values outside this range are refused, with its requirement.
    pub range: Option<(f64, f64, &'static str)>,
}

impl SigmaRule {
    /// Row weights `1 / sigma` (least squares, the equations): any positive finite value.
    pub const WEIGHTS: SigmaRule = SigmaRule {
        argument: "accel_sigma",
        length: "accel_sigma (one per sensor)",
        one_for_all: false,
        zero: false,
        range: None,
    };
    /// The Cramér-Rao bound and the ML estimator: one value for all sensors or one per sensor.
    pub const ONE_OR_PER_SENSOR: SigmaRule = SigmaRule {
        argument: "accel_sigma",
        length: "accel_sigma (one value, or one per sensor)",
        one_for_all: true,
        ..SigmaRule::WEIGHTS
    };
    /// The noise a covariance is computed for: zero (an exact sensor) allowed.
    pub const NOISE_SD: SigmaRule = SigmaRule {
        argument: "accel_sd",
        length: "accel_sd (one per sensor)",
        one_for_all: false,
        zero: true,
        range: None,
    };
    /// The Kalman filter of the rate: within [`SIGMA_RANGE`].
    pub const FILTER: SigmaRule = SigmaRule {
        range: Some((
            SIGMA_RANGE.0,
            SIGMA_RANGE.1,
            "between 1e-100 and 1e100 (m/s^2 per sample)",
        )),
        ..SigmaRule::WEIGHTS
    };
    /// The tracker of a recording (its argument is `accel_sd`): within [`SIGMA_RANGE`].
    pub const TRACKER: SigmaRule = SigmaRule {
        argument: "accel_sd",
        length: "accel_sd (one per sensor)",
        ..SigmaRule::FILTER
    };
    /// The noise of a gyro channel in the rate tracker (rad/s per sample).
    pub const TRACKER_GYRO: SigmaRule = SigmaRule {
        argument: "gyro_sd",
        length: "gyro_sd (one per gyro channel)",
        range: Some((
            SIGMA_RANGE.0,
            SIGMA_RANGE.1,
            "between 1e-100 and 1e100 (rad/s per sample)",
        )),
        ..SigmaRule::WEIGHTS
    };
}

/// Check the noise standard deviation of one sensor by `rule`.
///
/// # Errors
/// [`Error::OutOfRange`] naming `rule.argument`: a value that is not finite, negative, zero
/// unless `rule.zero`, or outside `rule.range`.
pub fn check_sigma(value: f64, rule: &SigmaRule) -> Result<()> {
    let (ok, requirement) = if rule.zero {
        (value.is_finite() && value >= 0.0, "non-negative and finite")
    } else {
        (value.is_finite() && value > 0.0, "positive and finite")
    };
    let (ok, requirement) = match rule.range {
        Some((lo, hi, within)) if ok && !(lo..=hi).contains(&value) => (false, within),
        _ => (ok, requirement),
    };
    if ok {
        Ok(())
    } else {
        Err(Error::OutOfRange {
            argument: rule.argument,
            requirement,
            value,
        })
    }
}

/// Check the noise standard deviations `sigmas` of `n` sensors by `rule`: the one validator
/// of per-sensor noise in the crate.
///
/// ```
/// use gfimu_core::layout::{SigmaRule, check_sigmas};
/// assert!(check_sigmas(&[0.1, 0.2], 2, &SigmaRule::WEIGHTS).is_ok());
/// assert!(check_sigmas(&[0.1], 2, &SigmaRule::ONE_OR_PER_SENSOR).is_ok());
/// assert!(check_sigmas(&[0.0, 0.2], 2, &SigmaRule::NOISE_SD).is_ok());
/// let e = check_sigmas(&[1e-300, 0.2], 2, &SigmaRule::FILTER).unwrap_err();
/// assert_eq!(e.to_string(), "accel_sigma must be between 1e-100 and 1e100 (m/s^2 per sample), got 1e-300");
/// ```
///
/// # Errors
/// [`Error::ShapeMismatch`] naming `rule.length` for a wrong length, else as [`check_sigma`].
pub fn check_sigmas(sigmas: &[f64], n: usize, rule: &SigmaRule) -> Result<()> {
    if sigmas.len() != n && !(rule.one_for_all && sigmas.len() == 1) {
        return Err(Error::ShapeMismatch {
            argument: rule.length,
            expected: n,
            got: sigmas.len(),
        });
    }
    sigmas.iter().try_for_each(|&v| check_sigma(v, rule))
}

fn check_lengths(n_positions: usize, n_directions: usize) -> Result<()> {
    if n_positions != n_directions {
        return Err(Error::ShapeMismatch {
            argument: "directions (one per position)",
            expected: n_positions,
            got: n_directions,
        });
    }
    if n_positions == 0 {
        return Err(Error::InvalidGeometry {
            argument: "positions",
            reason: "a layout needs at least one sensor".into(),
        });
    }
    Ok(())
}

#[cfg(feature = "alloc")]
pub use owned::Layout;

#[cfg(feature = "alloc")]
mod owned {
    use super::*;
    use alloc::vec::Vec;

    /// An owned, validated, non-empty accelerometer layout.
    ///
    /// ```
    /// use gfimu_core::layout::Layout;
    /// let lay = Layout::from_arrays(&[[0.0; 3], [1.0, 0.0, 0.0]], &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]).unwrap();
    /// assert_eq!(lay.len(), 2);
    /// ```
    #[derive(Debug, Clone, PartialEq)]
    pub struct Layout {
        sensors: Vec<Sensor>,
    }

    impl Layout {
        /// A layout from validated sensors.
        ///
        /// # Errors
        /// [`Error::InvalidGeometry`] when `sensors` is empty.
        pub fn new(sensors: Vec<Sensor>) -> Result<Self> {
            check_lengths(sensors.len(), sensors.len())?;
            Ok(Layout { sensors })
        }

        /// A layout from positions (m) and directions (normalised), one pair per sensor.
        ///
        /// # Errors
        /// As [`sensors_into`].
        pub fn from_arrays(positions: &[[f64; 3]], directions: &[[f64; 3]]) -> Result<Self> {
            check_lengths(positions.len(), directions.len())?;
            let sensors = positions
                .iter()
                .zip(directions)
                .enumerate()
                .map(|(k, (p, d))| Sensor::at_index(*p, *d, k))
                .collect::<Result<Vec<_>>>()?;
            Ok(Layout { sensors })
        }

        /// The sensors, in order.
        pub fn sensors(&self) -> &[Sensor] {
            &self.sensors
        }

        /// Number of accelerometers N.
        pub fn len(&self) -> usize {
            self.sensors.len()
        }

        /// Always false: a layout has at least one sensor.
        pub fn is_empty(&self) -> bool {
            false
        }

        /// The layout after a rigid rotation of the body (see [`Sensor::rotated`]).
        pub fn rotated(&self, rotation: &Matrix3<f64>) -> Layout {
            Layout {
                sensors: self.sensors.iter().map(|s| s.rotated(rotation)).collect(),
            }
        }

        /// The layout with every lever arm scaled by `factor`.
        pub fn scaled(&self, factor: f64) -> Layout {
            Layout {
                sensors: self.sensors.iter().map(|s| s.scaled(factor)).collect(),
            }
        }
    }

    impl AsRef<[Sensor]> for Layout {
        fn as_ref(&self) -> &[Sensor] {
            &self.sensors
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_are_normalised_even_when_huge_or_tiny() {
        for scale in [1e-8, 1.0, 1e300] {
            let s = Sensor::new([0.0; 3], [3.0 * scale, 4.0 * scale, 0.0]).unwrap();
            assert!((s.direction() - Vector3::new(0.6, 0.8, 0.0)).norm() < 1e-15);
        }
        // Components so large that the norm itself overflows (a hypothesis draw).
        let s = Sensor::new([0.0; 3], [1.03789862e308; 3]).unwrap();
        assert!((s.direction() - Vector3::repeat(1.0 / 3f64.sqrt())).norm() < 1e-15);
        let s = Sensor::new([0.0; 3], [f64::MAX, -f64::MAX, 0.0]).unwrap();
        assert!((s.direction() - Vector3::new(1.0, -1.0, 0.0) / 2f64.sqrt()).norm() < 1e-15);
    }

    #[test]
    fn bad_sensors_are_refused_with_the_argument_named() {
        let e = Sensor::at_index([0.0, f64::NAN, 0.0], [1.0, 0.0, 0.0], 4).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("positions is not finite (sensor 4, component 1"),
            "{e}"
        );
        let e = Sensor::new([0.0; 3], [1e-12, 0.0, 0.0]).unwrap_err();
        assert!(e.to_string().contains("directions"), "{e}");
        let e = Sensor::new([0.0; 3], [f64::INFINITY, 0.0, 0.0]).unwrap_err();
        assert!(matches!(
            e,
            Error::NotFinite {
                argument: "directions",
                ..
            }
        ));
        assert!(Sensor::new([2e9, 0.0, 0.0], [1.0, 0.0, 0.0]).is_err());
    }

    #[test]
    fn lengths_must_match_and_be_non_empty() {
        let mut buf = [Sensor::new([0.0; 3], [1.0, 0.0, 0.0]).unwrap(); 1];
        assert!(matches!(
            sensors_into(&[[0.0; 3]], &[], &mut buf[..0]),
            Err(Error::ShapeMismatch { .. })
        ));
        assert!(matches!(
            sensors_into(&[], &[], &mut buf[..0]),
            Err(Error::InvalidGeometry { .. })
        ));
        sensors_into(&[[0.0; 3]], &[[0.0, 0.0, 5.0]], &mut buf).unwrap();
        assert_eq!(buf[0].direction().z, 1.0);
    }

    #[test]
    fn gyro_axes_parse_and_print() {
        assert_eq!(GyroAxes::parse("").unwrap(), GyroAxes::NONE);
        assert_eq!(GyroAxes::parse("ZX").unwrap().to_string(), "xz");
        assert_eq!(GyroAxes::parse("xyz").unwrap().count(), 3);
        assert!(GyroAxes::parse("x y").is_err());
    }
}
