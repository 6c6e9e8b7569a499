//! Joint maximum-likelihood self-calibration of an accelerometer array and its gyros.
//!
//! Implements the method of H. Carlsson, I. Skog and J. Jaldén, "Self-Calibration of Inertial
//! Sensor Arrays", IEEE Sensors Journal 21(6):8451-8463, 2021: the board parameters (per
//! channel sensing vector and bias, per group position, per gyro channel sensing vector and
//! bias) are estimated jointly with the motion of every sample from a multi-position static
//! phase and a dynamic phase, by maximum likelihood (the model is in [`super`]). Added here:
//! missing and saturated samples (left out), the delay of the gyro stream (`tau`, first order),
//! variance components (the noise of each channel in motion and the spread of the static
//! means are estimated with the parameters) and the Fisher information of the result.
//!
//! The cost is `sum W e^2` over static interval means (weight = samples / noise variance) and
//! dynamic samples. Where the paper alternates between blocks of variables, this solver takes
//! Levenberg-Marquardt steps in all board parameters at once, with each sample's motion
//! `(w, a, s)` (and each orientation's gravity vector) eliminated by the Schur complement, and
//! re-optimises the motion of every sample after each step (so the cost is a function of the
//! board parameters alone and decreases at every accepted step). The gauges of
//! [`super::gauge`] are kept exactly. At the optimum the Schur complement is the Fisher
//! information of the board parameters with the motion unknown; [`super::fisher`] turns it
//! into the covariance.
//!
//! A dynamic sample enters only when its gyros (valid or saturated) see every axis: a
//! saturated gyro gives the sign of its rate but no value, so that rate comes from the
//! accelerometers.
//!
//! ```
//! use gfimu_core::calibration::Vec3;
//! use gfimu_core::calibration::gauge::{GaugeReference, ScaleGauge};
//! use gfimu_core::calibration::self_calibration::*;
//! // One triad with biases (0.1, -0.2, 0.3) m/s^2 at rest in 12 orientations, 20 samples each
//! // (a little alternating "noise" so the noise level is not zero). Each orientation gives 3
//! // equations for 2 unknowns (its gravity direction), so the 9 parameters of a triad (its
//! // rotation is the gauge) need at least 9 orientations; with fewer, every parameter is
//! // reported as not identifiable.
//! let bias = [0.1, -0.2, 0.3];
//! let (mut accel, mut intervals) = (vec![], vec![]);
//! for m in 0..12 {
//!     let a = m as f64 * 0.9;
//!     let f = Vec3::new(a.cos(), a.sin(), 0.8 * (1.7 * a).cos()).normalize() * 9.81;
//!     for i in 0..20 {
//!         let e = if i % 2 == 0 { 1e-3 } else { -1e-3 };
//!         for j in 0..3 {
//!             accel.push(f[j] + bias[j] + e);
//!         }
//!     }
//!     intervals.push((20 * m, 20 * m + 20));
//! }
//! let axes = vec![Vec3::x(), Vec3::y(), Vec3::z()];
//! let setup = Setup {
//!     intervals,
//!     accel_group: vec![0, 0, 0],
//!     gyro_delay_group: vec![],
//!     start: BoardParameters {
//!         accel_vector: axes.clone(),
//!         accel_bias: vec![0.0; 3],
//!         position: vec![Vec3::zeros()],
//!         gyro_vector: vec![],
//!         gyro_bias: vec![],
//!         gyro_delay: vec![],
//!     },
//!     reference: GaugeReference {
//!         accel_direction: axes,
//!         position: vec![Vec3::zeros()],
//!         gyro_vector: vec![],
//!         position_class: vec![0],
//!     },
//!     estimate: Estimate { accel_vector: true, position: false, gyro_vector: false, gyro_delay: false, dynamic: false },
//!     scale_gauge: ScaleGauge::GyroGain,
//!     gravity: 9.81,
//!     max_iterations: 50,
//!     tolerance: 1e-12,
//!     variance_rounds: 1,
//!     min_rich_samples: 0,
//! };
//! let rec = Recording { accel: &accel, n_accel: 3, accel_range: f64::INFINITY, gyro: &[], n_gyro: 0, gyro_range: f64::INFINITY };
//! let cal = calibrate(&rec, &setup)?;
//! assert!(cal.fisher.identifiable.iter().all(|&x| x));
//! for j in 0..3 {
//!     assert!((cal.parameters.accel_bias[j] - bias[j]).abs() < 1e-9);
//!     assert!((cal.parameters.accel_vector[j].norm() - 1.0).abs() < 1e-9); // unit gains
//! }
//! # Ok::<(), gfimu_core::Error>(())
//! ```

// Index loops over small fixed-size blocks read more clearly than iterator chains.
#![allow(clippy::needless_range_loop)]

use alloc::vec;
use alloc::vec::Vec;

use super::fisher::{Fisher, GaugedBasis, constrained_covariance};
use super::gauge::{GaugeReference, Gauges, ScaleGauge, constraint_rows, impose};
use super::{Vec3, v3};
use crate::error::Result;
use crate::interrupt::{self, KeepGoing};

mod normal;
mod prepare;
mod problem;
mod summary;
#[cfg(test)]
mod tests;

use prepare::{Prepared, prepare};
use problem::{Problem, median};
pub use summary::{Status, Summary, gain_direction, vectors};

/// Fewest dynamic samples for the dynamic phase to be used.
pub const MIN_DYNAMIC_SAMPLES: usize = 100;

/// Smallest ratio of the estimated static variance of the interval means to the one their
/// sample noise predicts.
pub const MIN_VARIANCE_FACTOR: f64 = 0.25;

/// Relative change of every noise standard deviation below which the variance components
/// have settled.
pub const VARIANCE_TOL: f64 = 0.01;

/// Smallest ratio of a channel's noise in motion to its noise at rest.
pub const MIN_DYNAMIC_SD_RATIO: f64 = 0.5;

/// Ratio of the centripetal acceleration to the static accelerometer noise that makes a
/// dynamic sample "rich" (see [`Setup::min_rich_samples`]).
pub const RICH_SNR: f64 = 10.0;

/// Fewest rows of data for a dynamic parameter (position, gyro vector, delay) to be free.
pub const MIN_ROWS: usize = 20;

/// The board parameters of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardParameters {
    /// Sensing vector (gain x unit direction) of each accelerometer channel.
    pub accel_vector: Vec<Vec3>,
    /// Bias of each accelerometer channel, m/s^2.
    pub accel_bias: Vec<f64>,
    /// Position of each group of accelerometer channels, m.
    pub position: Vec<Vec3>,
    /// Sensing vector of each gyro channel.
    pub gyro_vector: Vec<Vec3>,
    /// Bias of each gyro channel, rad/s.
    pub gyro_bias: Vec<f64>,
    /// Delay of each gyro delay group behind the accelerometers, s.
    pub gyro_delay: Vec<f64>,
}

/// The motion of one dynamic sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Angular rate, rad/s.
    pub w: Vec3,
    /// Angular acceleration, rad/s^2.
    pub a: Vec3,
    /// Specific force at the origin, m/s^2.
    pub s: Vec3,
}

/// Where each free parameter sits in the parameter vector (`None`: held fixed).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ParameterIndex {
    /// First of the 3 entries of each accelerometer sensing vector.
    pub accel_vector: Vec<Option<usize>>,
    /// Each accelerometer bias.
    pub accel_bias: Vec<Option<usize>>,
    /// First of the 3 entries of each group position.
    pub position: Vec<Option<usize>>,
    /// First of the 3 entries of each gyro sensing vector.
    pub gyro_vector: Vec<Option<usize>>,
    /// Each gyro bias.
    pub gyro_bias: Vec<Option<usize>>,
    /// Each gyro delay.
    pub gyro_delay: Vec<Option<usize>>,
    /// Number of free parameters.
    pub len: usize,
}

/// What the fit estimates; the rest is held at [`Setup::start`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Estimate {
    /// Accelerometer sensing vectors (gains and directions); needs static orientations
    /// spanning three dimensions.
    pub accel_vector: bool,
    /// Positions (needs the dynamic phase).
    pub position: bool,
    /// Gyro sensing vectors (needs the dynamic phase).
    pub gyro_vector: bool,
    /// Gyro delays (needs the dynamic phase).
    pub gyro_delay: bool,
    /// Use the samples outside the static intervals (needs gyros).
    pub dynamic: bool,
}

/// The problem: structure of the board, starting values and settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// Intervals at rest, half-open sample ranges.
    pub intervals: Vec<(usize, usize)>,
    /// Position group of each accelerometer channel.
    pub accel_group: Vec<usize>,
    /// Delay group of each gyro channel.
    pub gyro_delay_group: Vec<usize>,
    /// Starting values (and the values of everything not estimated).
    pub start: BoardParameters,
    /// What the gauges are fixed against.
    pub reference: GaugeReference,
    /// What is estimated.
    pub estimate: Estimate,
    /// How the scale gauge is fixed.
    pub scale_gauge: ScaleGauge,
    /// Magnitude of gravity, m/s^2.
    pub gravity: f64,
    /// Largest number of Levenberg-Marquardt iterations per round.
    pub max_iterations: usize,
    /// Relative decrease of the cost at which a round has converged.
    pub tolerance: f64,
    /// Fewest "rich" dynamic samples for the dynamic phase to be used: samples whose
    /// centripetal acceleration at the RMS radius of the positions, `|w|^2 r_rms`, exceeds
    /// [`RICH_SNR`] times the median static noise of the accelerometers (0: any motion with
    /// gyros is used). Slow turns between static orientations barely determine positions.
    pub min_rich_samples: usize,
    /// Largest number of estimates of the noise variances: the first (dynamic channels only)
    /// from the starting point, the others (all) between Levenberg-Marquardt iterations; the
    /// fit has converged once no standard deviation changes by more than [`VARIANCE_TOL`].
    /// With 1 the static weights are the samples over the pooled noise variance.
    pub variance_rounds: usize,
}

/// A recording: row-major `(n, n_accel)` accelerometer and `(n, n_gyro)` gyro tables.
#[derive(Debug, Clone, Copy)]
pub struct Recording<'a> {
    /// Accelerometer samples, m/s^2 (non-finite: missing).
    pub accel: &'a [f64],
    /// Accelerometer channels.
    pub n_accel: usize,
    /// `|value| >= accel_range` is saturated.
    pub accel_range: f64,
    /// Gyro samples, rad/s, or an empty slice.
    pub gyro: &'a [f64],
    /// Gyro channels (0 without gyros).
    pub n_gyro: usize,
    /// `|value| >= gyro_range` is saturated.
    pub gyro_range: f64,
}

/// The result of [`calibrate`].
#[derive(Debug, Clone)]
pub struct Calibration {
    /// Estimated (and fixed) board parameters.
    pub parameters: BoardParameters,
    /// Which parameters were free, and where they sit in `fisher`.
    pub index: ParameterIndex,
    /// Covariance and identifiability of the free parameters.
    pub fisher: Fisher,
    /// Gauges that were fixed.
    pub gauges: Gauges,
    /// Static noise standard deviation of each accelerometer channel, m/s^2.
    pub accel_static_sd: Vec<f64>,
    /// Static noise standard deviation of each gyro channel, rad/s.
    pub gyro_static_sd: Vec<f64>,
    /// Residual standard deviation of each accelerometer channel in the dynamic phase
    /// (NaN without one), m/s^2.
    pub accel_dynamic_sd: Vec<f64>,
    /// Residual standard deviation of each gyro channel in the dynamic phase, rad/s.
    pub gyro_dynamic_sd: Vec<f64>,
    /// RMS of the accelerometer residuals of the static interval means, m/s^2.
    pub static_rms: f64,
    /// RMS of the gyro residuals of the static interval means, rad/s.
    pub static_gyro_rms: f64,
    /// RMS of the accelerometer residuals in the dynamic phase, m/s^2.
    pub dynamic_rms: f64,
    /// RMS of the gyro residuals in the dynamic phase, rad/s.
    pub dynamic_gyro_rms: f64,
    /// Ratio of the variance of the static residuals to the noise of the interval means, the
    /// median over the channels.
    pub static_variance_factor: f64,
    /// That ratio per accelerometer channel.
    pub accel_static_factor: Vec<f64>,
    /// RMS of each accelerometer channel's static residuals, m/s^2.
    pub accel_static_rms: Vec<f64>,
    /// Gravity vector (specific force) of each static interval.
    pub static_forces: Vec<Vec3>,
    /// Sample indices of the dynamic phase used.
    pub dynamic_samples: Vec<usize>,
    /// Motion estimated at each of them.
    pub motion: Vec<Motion>,
    /// Levenberg-Marquardt iterations, all rounds.
    pub iterations: usize,
    /// Whether the last round met its tolerance.
    pub converged: bool,
    /// Final cost (weighted sum of squares).
    pub cost: f64,
}

/// Calibrate the board from one recording.
///
/// # Errors
/// [`crate::Error::ShapeMismatch`] for tables or setup vectors of the wrong size,
/// [`crate::Error::OutOfRange`] for settings, [`crate::Error::InvalidGeometry`] when the
/// recording has neither intervals at rest nor a usable dynamic phase.
pub fn calibrate(rec: &Recording<'_>, setup: &Setup) -> Result<Calibration> {
    calibrate_with(rec, setup, &mut interrupt::never())
}

/// [`calibrate`] that calls `keep_going` every few dozen dynamic samples of each pass over
/// the recording (see [`crate::interrupt`]).
///
/// # Errors
/// Those of [`calibrate`], and [`crate::Error::Interrupted`] when `keep_going` says stop.
pub fn calibrate_with(
    rec: &Recording<'_>,
    setup: &Setup,
    keep_going: KeepGoing<'_>,
) -> Result<Calibration> {
    let Prepared {
        mut prob,
        mut params,
        mut forces,
        mut motion,
    } = prepare(rec, setup, keep_going)?;
    let (n, g) = (prob.n_accel, prob.n_gyro);
    let (iterations, converged) = levenberg_marquardt(
        &mut prob,
        &mut params,
        &mut forces,
        &mut motion,
        setup.max_iterations,
        setup.tolerance,
        setup.variance_rounds.max(1),
        keep_going,
    )?;
    let factor = median(&prob.static_factor);

    // --- Fisher information at the optimum ---
    let ne = prob.normal_equations(&params, &forces, &motion, keep_going)?;
    let c = constraint_rows(&prob.gauges, &setup.reference, &prob.index, &params);
    let fisher = constrained_covariance(&ne.s, &c);

    // --- residual summaries (unweighted) ---
    let (mut ss, mut cnt) = (0.0, 0usize);
    let mut ss_ch = vec![0.0; n];
    let mut cnt_ch = vec![0usize; n];
    for (m, f) in forces.iter().enumerate() {
        for j in 0..n {
            let y = prob.stat.means[m * n + j];
            if prob.stat_w[m * n + j] > 0.0 && y.is_finite() {
                let e = y - params.accel_vector[j].dot(f) - params.accel_bias[j];
                ss += e * e;
                cnt += 1;
                ss_ch[j] += e * e;
                cnt_ch[j] += 1;
            }
        }
    }
    let (mut gss, mut gcnt) = (0.0, 0usize);
    for m in 0..forces.len() {
        for i in 0..g {
            let y = prob.gstat.means[m * g + i];
            if prob.gstat_w[m * g + i] > 0.0 && y.is_finite() {
                let e = y - params.gyro_bias[i];
                gss += e * e;
                gcnt += 1;
            }
        }
    }
    let res = prob.dynamic_residuals(&params, &motion, keep_going)?;
    let rms = |s: f64, c: f64| if c > 0.0 { (s / c).sqrt() } else { f64::NAN };
    let sum = |v: &[f64]| v.iter().sum::<f64>();
    let accel_dynamic_sd = (0..n)
        .map(|j| {
            if res.accel_count[j] > 0.0 {
                1.0 / prob.dyn_accel_w[j].sqrt()
            } else {
                f64::NAN
            }
        })
        .collect();
    let gyro_dynamic_sd = (0..g)
        .map(|i| {
            if res.gyro_count[i] > 0.0 {
                1.0 / prob.dyn_gyro_w[i].sqrt()
            } else {
                f64::NAN
            }
        })
        .collect();
    // The cost at the optimum, accumulated by the normal equations above.
    let cost = ne.cost;
    Ok(Calibration {
        parameters: params,
        index: prob.index.clone(),
        fisher,
        gauges: prob.gauges,
        accel_static_sd: prob.stat.pooled_sd.clone(),
        gyro_static_sd: prob.gstat.pooled_sd.clone(),
        accel_dynamic_sd,
        gyro_dynamic_sd,
        static_rms: rms(ss, cnt as f64),
        static_gyro_rms: rms(gss, gcnt as f64),
        dynamic_rms: rms(sum(&res.accel_ss), sum(&res.accel_count)),
        dynamic_gyro_rms: rms(sum(&res.gyro_ss), sum(&res.gyro_count)),
        static_variance_factor: factor,
        accel_static_factor: prob.static_factor.clone(),
        accel_static_rms: (0..n).map(|j| rms(ss_ch[j], cnt_ch[j] as f64)).collect(),
        static_forces: forces,
        dynamic_samples: prob.dyn_samples.clone(),
        motion,
        iterations,
        converged,
        cost,
    })
}

/// Levenberg-Marquardt on the board parameters with the locals re-optimised after each
/// step, and the noise variances re-estimated after accepted steps (at most `reweights`
/// times; the reference cost is reset at the new weights). Returns (iterations, converged):
/// converged when the relative decrease of the cost is below `tolerance` at settled weights.
#[allow(clippy::too_many_arguments)]
fn levenberg_marquardt(
    prob: &mut Problem<'_>,
    params: &mut BoardParameters,
    forces: &mut Vec<Vec3>,
    motion: &mut Vec<Motion>,
    max_iterations: usize,
    tolerance: f64,
    reweights: usize,
    keep_going: KeepGoing<'_>,
) -> Result<(usize, bool)> {
    if prob.index.len == 0 {
        return Ok((0, true));
    }
    let mut cost = prob.cost(params, forces, motion, keep_going)?;
    let mut lambda = 1e-4;
    let mut reweights_left = reweights.saturating_sub(1);
    let mut settled = reweights_left == 0;
    for it in 0..max_iterations {
        interrupt::check(keep_going)?;
        let ne = prob.normal_equations(params, forces, motion, keep_going)?;
        let c = constraint_rows(&prob.gauges, &prob.setup.reference, &prob.index, params);
        let basis = GaugedBasis::new(&ne.s, &c);
        let small_step = loop {
            let Some(delta) = basis.step(&ne.s, &ne.g, lambda) else {
                lambda *= 10.0;
                if lambda > 1e10 {
                    return Ok((it + 1, false));
                }
                continue;
            };
            // Size of the step in units of each parameter's information scale.
            let scaled = (0..delta.len())
                .map(|i| (delta[i] / basis.scale[i]).abs())
                .fold(0.0, f64::max);
            let mut p2 = prob.apply_step(params, &delta);
            let mut f2 = forces.clone();
            let mut m2 = motion.clone();
            impose(
                &prob.gauges,
                &prob.setup.reference,
                &prob.index,
                &mut p2,
                &mut f2,
                &mut m2,
            );
            prob.refine_locals(&p2, &mut f2, &mut m2, keep_going)?;
            let c2 = prob.cost(&p2, &f2, &m2, keep_going)?;
            if c2 <= cost {
                let dec = cost - c2;
                *params = p2;
                *forces = f2;
                *motion = m2;
                cost = c2;
                lambda = (lambda / 10.0).max(1e-12);
                break dec <= tolerance * cost || scaled < 1e-6;
            }
            if scaled < 1e-6 {
                break true;
            }
            lambda *= 10.0;
            if lambda > 1e10 {
                return Ok((it + 1, false));
            }
        };
        if small_step && settled {
            return Ok((it + 1, true));
        }
        if reweights_left > 0 {
            reweights_left -= 1;
            let change = prob.reestimate_variances(params, forces, motion, true, keep_going)?;
            prob.refine_locals(params, forces, motion, keep_going)?;
            cost = prob.cost(params, forces, motion, keep_going)?;
            settled = change < VARIANCE_TOL || reweights_left == 0;
        } else {
            settled = true;
        }
    }
    Ok((max_iterations, false))
}
