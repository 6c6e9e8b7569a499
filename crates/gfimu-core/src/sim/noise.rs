//! Sensor error models (SI units) and the seeded random streams that drive them.
//!
//! Accelerometer `k` with nominal position `r` and direction `d` outputs (Eqs. 1-2 with the
//! errors of a real sensor)
//!
//! ```text
//! y = Q( sat( (1 + s) d'.(f + wdot x r' + w x (w x r')) + b + b_gm(t) + v ) )
//! d' = R(m) d          (misalignment: small rotation vector m, rad)
//! r' = r + dr          (position error, m)
//! s                    scale-factor error (dimensionless; 1e-3 = 1000 ppm)
//! b                    constant bias (m/s^2), fixed plus drawn once per run
//! b_gm                 bias instability, first-order Gauss-Markov:
//!                      b_{k+1} = phi b_k + sigma sqrt(1 - phi^2) n_k, phi = exp(-1/(fs tau)),
//!                      b_0 ~ N(0, sigma^2) (stationary from the start)
//! v                    white noise, sd per sample = VRW sqrt(fs) (VRW in m/s/sqrt(s))
//! sat                  clip to [-range, range];  Q: round to the nearest multiple of the step
//! ```
//!
//! Gyro axis `i` outputs `sat(w_i + b + v)`, v white with sd `ARW sqrt(fs)` (ARW in rad/sqrt(s)).
//!
//! **Seeds.** Every error source of every sensor draws from its own stream, a
//! `Xoshiro256PlusPlus` seeded from `(seed, sensor, source)` through SplitMix64 (see
//! [`stream`]). So the same seed gives the same samples on every run and platform; sensor `k`'s
//! noise does not depend on how many sensors the layout has; and switching one error source on
//! or off leaves the others' samples unchanged.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::SeedableRng;

use crate::error::{Error, Result};
use crate::layout::MAX_POSITION;

/// Error parameters of one accelerometer. `Default` is a perfect sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelErrors {
    /// Fixed bias (m/s^2).
    pub bias: f64,
    /// Standard deviation of a bias drawn once per run (m/s^2).
    pub bias_sd: f64,
    /// Velocity random walk (m/s/sqrt(s)); white noise of sd `vrw * sqrt(fs)` per sample.
    pub vrw: f64,
    /// Bias instability: steady-state sd of the Gauss-Markov bias (m/s^2).
    pub bias_instability: f64,
    /// Correlation time of the Gauss-Markov bias (s).
    pub bias_instability_tau: f64,
    /// Fixed scale-factor error (dimensionless).
    pub scale_factor: f64,
    /// Standard deviation of a scale-factor error drawn once per run.
    pub scale_factor_sd: f64,
    /// Fixed misalignment of the sensing direction: a rotation vector (rad).
    pub misalignment: [f64; 3],
    /// Standard deviation (rad) of a misalignment drawn once per run, per axis perpendicular to d.
    pub misalignment_sd: f64,
    /// Fixed error of the sensor position (m).
    pub position_error: [f64; 3],
    /// Standard deviation (m, per axis) of a position error drawn once per run.
    pub position_error_sd: f64,
    /// Quantisation step (m/s^2); 0 for none.
    pub quantization: f64,
    /// Full-scale range (m/s^2): outputs are clipped to `[-range, range]`; `inf` for none.
    pub range: f64,
}

impl Default for AccelErrors {
    fn default() -> Self {
        AccelErrors {
            bias: 0.0,
            bias_sd: 0.0,
            vrw: 0.0,
            bias_instability: 0.0,
            bias_instability_tau: 1.0,
            scale_factor: 0.0,
            scale_factor_sd: 0.0,
            misalignment: [0.0; 3],
            misalignment_sd: 0.0,
            position_error: [0.0; 3],
            position_error_sd: 0.0,
            quantization: 0.0,
            range: f64::INFINITY,
        }
    }
}

fn non_negative(argument: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::OutOfRange {
            argument,
            requirement: "non-negative and finite",
            value,
        })
    }
}

fn finite(argument: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().find(|v| !v.is_finite()) {
        None => Ok(()),
        Some(&value) => Err(Error::OutOfRange {
            argument,
            requirement: "finite",
            value,
        }),
    }
}

fn positive_range(argument: &'static str, value: f64) -> Result<()> {
    if value > 0.0 {
        Ok(())
    } else {
        Err(Error::OutOfRange {
            argument,
            requirement: "positive (inf for no saturation)",
            value,
        })
    }
}

impl AccelErrors {
    /// Check every parameter: standard deviations and steps non-negative and finite, a positive
    /// correlation time when the Gauss-Markov bias is on, a positive range, a scale factor > -1.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] naming the parameter.
    pub fn validate(&self) -> Result<()> {
        finite("noise.bias", &[self.bias])?;
        non_negative("noise.bias_sd", self.bias_sd)?;
        non_negative("noise.vrw", self.vrw)?;
        non_negative("noise.bias_instability", self.bias_instability)?;
        if self.bias_instability > 0.0
            && !(self.bias_instability_tau > 0.0 && self.bias_instability_tau.is_finite())
        {
            return Err(Error::OutOfRange {
                argument: "noise.bias_instability_tau",
                requirement: "positive and finite (s)",
                value: self.bias_instability_tau,
            });
        }
        finite("noise.scale_factor", &[self.scale_factor])?;
        if self.scale_factor <= -1.0 {
            return Err(Error::OutOfRange {
                argument: "noise.scale_factor",
                requirement: "greater than -1",
                value: self.scale_factor,
            });
        }
        non_negative("noise.scale_factor_sd", self.scale_factor_sd)?;
        finite("noise.misalignment", &self.misalignment)?;
        non_negative("noise.misalignment_sd", self.misalignment_sd)?;
        finite("noise.position_error", &self.position_error)?;
        if let Some(&value) = self.position_error.iter().find(|v| v.abs() > MAX_POSITION) {
            return Err(Error::OutOfRange {
                argument: "noise.position_error",
                requirement: "within the accepted position range (1e9 m)",
                value,
            });
        }
        non_negative("noise.position_error_sd", self.position_error_sd)?;
        non_negative("noise.quantization", self.quantization)?;
        positive_range("noise.range", self.range)
    }

    /// White-noise standard deviation per sample (m/s^2) at sampling rate `fs` (Hz).
    pub fn white_sd(&self, fs: f64) -> f64 {
        self.vrw * super::fmath::sqrt(fs)
    }
}

/// Error parameters of one gyroscope axis. `Default` is a perfect gyro.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroErrors {
    /// Angle random walk (rad/sqrt(s)); white noise of sd `arw * sqrt(fs)` per sample.
    pub arw: f64,
    /// Fixed bias (rad/s).
    pub bias: f64,
    /// Standard deviation of a bias drawn once per run (rad/s).
    pub bias_sd: f64,
    /// Full-scale range (rad/s): outputs clipped to `[-range, range]`; `inf` for none.
    pub range: f64,
}

impl Default for GyroErrors {
    fn default() -> Self {
        GyroErrors {
            arw: 0.0,
            bias: 0.0,
            bias_sd: 0.0,
            range: f64::INFINITY,
        }
    }
}

impl GyroErrors {
    /// Check every parameter.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] naming the parameter.
    pub fn validate(&self) -> Result<()> {
        non_negative("gyro_noise.arw", self.arw)?;
        finite("gyro_noise.bias", &[self.bias])?;
        non_negative("gyro_noise.bias_sd", self.bias_sd)?;
        positive_range("gyro_noise.range", self.range)
    }
}

/// Which sensor family a stream belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Accelerometer `index` of the layout.
    Accel = 0,
    /// Gyro on axis `index` (0 = x).
    Gyro = 1,
}

/// Which error source of a sensor a stream feeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The constants drawn once per run, in this order: bias, scale factor, two misalignment
    /// components, three position-error components (accelerometers); bias (gyros).
    PerRun = 0,
    /// White noise (VRW / ARW), one draw per sample.
    White = 1,
    /// Gauss-Markov bias instability: the initial value, then one draw per sample.
    GaussMarkov = 2,
}

/// SplitMix64 finaliser (Steele, Lea & Flood 2014): the state advanced by the golden gamma
/// `0x9E37_79B9_7F4A_7C15`, then mixed. The one seed mixer of the crate (noise streams, the
/// design's random streams, the benchmarks' inputs).
pub const fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The random stream of error `source` of sensor `index` of `family` for run `seed`:
/// `Xoshiro256PlusPlus::seed_from_u64(splitmix64(seed ^ splitmix64(tag)))` with
/// `tag = family << 56 | index << 8 | source`.
pub fn stream(seed: u64, family: Family, index: usize, source: Source) -> Xoshiro256PlusPlus {
    let tag = ((family as u64) << 56) | ((index as u64) << 8) | source as u64;
    Xoshiro256PlusPlus::seed_from_u64(splitmix64(seed ^ splitmix64(tag)))
}

/// A standard normal draw.
#[inline]
pub fn normal(rng: &mut impl Rng) -> f64 {
    StandardNormal.sample(rng)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let draw =
            |s: &mut Xoshiro256PlusPlus| (0..4).map(|_| normal(s)).collect::<alloc::vec::Vec<_>>();
        let a = draw(&mut stream(7, Family::Accel, 3, Source::White));
        assert_eq!(a, draw(&mut stream(7, Family::Accel, 3, Source::White)));
        for other in [
            stream(8, Family::Accel, 3, Source::White),
            stream(7, Family::Accel, 4, Source::White),
            stream(7, Family::Gyro, 3, Source::White),
            stream(7, Family::Accel, 3, Source::GaussMarkov),
        ] {
            let mut o = other;
            assert_ne!(a, draw(&mut o));
        }
    }

    #[test]
    fn validation_names_the_parameter() {
        let bad = AccelErrors {
            vrw: -1.0,
            ..Default::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("noise.vrw")
        );
        let bad = AccelErrors {
            bias_instability: 1e-3,
            bias_instability_tau: 0.0,
            ..Default::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("tau"));
        let bad = AccelErrors {
            range: 0.0,
            ..Default::default()
        };
        assert!(bad.validate().is_err());
        assert!(AccelErrors::default().validate().is_ok());
        let bad = GyroErrors {
            arw: f64::NAN,
            ..Default::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("gyro_noise.arw")
        );
    }
}
