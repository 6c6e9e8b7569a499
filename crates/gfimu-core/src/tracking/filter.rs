//! The tracker: a Kalman filter of `x = [w; wdot]` for recorded arrays at any sample rate.
//!
//! **Process.** `w` and `wdot` follow a constant-angular-acceleration model driven by white
//! angular jerk (power spectral density `jerk_psd`, (rad/s^3)^2/Hz), plus white noise of
//! `rate_noise` rad/s per sample on `w` (the motion between two samples that a polynomial does
//! not follow):
//!
//! ```text
//! x_k = F x_{k-1} + q,   F = [I, dt I; 0, I],
//! Q = jerk_psd [dt^3/3 I, dt^2/2 I; dt^2/2 I, dt I] + rate_noise^2 [I, 0; 0, 0].
//! ```
//!
//! **Measurement.** Every accelerometer channel of the sample, with the specific force and the
//! instantaneous angular acceleration as nuisance unknowns ([`super::update`]); the gyros,
//! where they read, as direct measurements of `w` ([`super::gyro`]). The channels' noise is
//! their static noise times a factor `gamma >= 1` ([`NoiseModel`]): moving boards are noisier
//! than boards at rest (vibration, timing).
//!
//! **Sign.** The channels cannot tell `w` from `-w` (and, for a planar array, from the mirror
//! image across its plane), the process model can: the estimate keeps the branch of its
//! initial state (a rest, or a start the gyros know) through the motion.

use nalgebra::{Vector3, Vector6};

use super::model::{Matrix6, SampleSums, TrackingModel};
use super::profile::SampleProfile;
use super::update::{GyroInformation, Posterior, UpdateSetup, update};
use crate::ekf::small::cholesky;
use crate::error::{Error, Result};

/// How the channels' noise follows the motion: their variance is `gamma` times the static
/// variance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoiseModel {
    /// `gamma = 1`: the static noise throughout.
    Static,
    /// `gamma` follows the residuals: `gamma <- max(1, (1 - gain) gamma + gain r)`, `r` the
    /// sample's post-fit residual energy per degree of freedom in units of the static noise
    /// (`0 < gain <= 1`).
    Adaptive {
        /// Weight of each new sample.
        gain: f64,
    },
    /// Noise standard deviation `floor + per_rate |w|` (m/s^2), with the static noise as a
    /// lower bound: `gamma = max(1, ((floor + per_rate |w|) / sigma)^2)`, `sigma` the channels'
    /// RMS static noise.
    Motion {
        /// m/s^2.
        floor: f64,
        /// m/s^2 per rad/s.
        per_rate: f64,
    },
}

/// Tuning of the tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerOptions {
    /// Sample rate, Hz.
    pub fs: f64,
    /// Power spectral density of the angular jerk, (rad/s^3)^2/Hz.
    pub jerk_psd: f64,
    /// White noise on the rate, rad/s per sample.
    pub rate_noise: f64,
    /// Standard deviation of the instantaneous angular acceleration about the state's,
    /// rad/s^2.
    pub wdot_noise: f64,
    /// The channels' noise.
    pub noise: NoiseModel,
    /// Gauss-Newton iterations per sample (at most).
    pub iterations: u32,
}

impl TrackerOptions {
    /// Check the options.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] naming the option.
    pub fn validate(&self) -> Result<()> {
        let check = |ok: bool, argument: &'static str, requirement: &'static str, value: f64| {
            if ok {
                Ok(())
            } else {
                Err(Error::OutOfRange {
                    argument,
                    requirement,
                    value,
                })
            }
        };
        let positive = |v: f64| v.is_finite() && v > 0.0;
        check(positive(self.fs), "fs", "positive and finite (Hz)", self.fs)?;
        check(
            self.jerk_psd.is_finite() && self.jerk_psd >= 0.0,
            "jerk_psd",
            "finite and >= 0 ((rad/s^3)^2/Hz)",
            self.jerk_psd,
        )?;
        check(
            self.rate_noise.is_finite() && self.rate_noise >= 0.0,
            "rate_noise",
            "finite and >= 0 (rad/s)",
            self.rate_noise,
        )?;
        check(
            positive(self.wdot_noise) && self.wdot_noise >= 1e-6,
            "wdot_noise",
            "finite and >= 1e-6 (rad/s^2)",
            self.wdot_noise,
        )?;
        check(
            (1..=100).contains(&self.iterations),
            "iterations",
            "between 1 and 100",
            f64::from(self.iterations),
        )?;
        match self.noise {
            NoiseModel::Static => Ok(()),
            NoiseModel::Adaptive { gain } => {
                check(gain > 0.0 && gain <= 1.0, "noise_gain", "in (0, 1]", gain)
            }
            NoiseModel::Motion { floor, per_rate } => {
                check(
                    floor.is_finite() && floor >= 0.0,
                    "noise_floor",
                    "finite and >= 0 (m/s^2)",
                    floor,
                )?;
                check(
                    per_rate.is_finite() && per_rate >= 0.0,
                    "noise_per_rate",
                    "finite and >= 0 (m/s^2 per rad/s)",
                    per_rate,
                )
            }
        }
    }
}

/// Bits of [`TrackReport::flags`]. Every step sets [`USED`](track_flags::USED) or
/// [`HELD`](track_flags::HELD).
pub mod track_flags {
    /// The sample updated the estimate.
    pub const USED: u8 = 1;
    /// At least one channel was missing (NaN, or saturated and set NaN by the caller).
    pub const DROPPED: u8 = 2;
    /// The sample did not update the estimate (too few channels, or the update broke down):
    /// the prediction carries on.
    pub const HELD: u8 = 4;
    /// Gyro information entered the update.
    pub const GYRO: u8 = 8;
}

/// What one [`RateTracker::step`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackReport {
    /// Prior of the sample, `[w; wdot]`, and its covariance.
    pub prior: Vector6<f64>,
    /// Prior covariance.
    pub prior_covariance: Matrix6,
    /// Posterior of the sample.
    pub posterior: Vector6<f64>,
    /// Posterior covariance ((rad/s)^2, rad^2/s^3, (rad/s^2)^2).
    pub covariance: Matrix6,
    /// The sample's post-fit residual energy per degree of freedom, in units of its noise
    /// (about 1 when the noise model fits; NaN without an update).
    pub residual: f64,
    /// The noise factor `gamma` used for the sample.
    pub gamma: f64,
    /// [`track_flags`] bits.
    pub flags: u8,
}

/// The tracker over the channels of a [`TrackingModel`].
#[derive(Debug, Clone, PartialEq)]
pub struct RateTracker<B> {
    model: TrackingModel<B>,
    options: TrackerOptions,
    f: Matrix6,
    q: Matrix6,
    x: Vector6<f64>,
    p: Matrix6,
    x0: Vector6<f64>,
    p0: Matrix6,
    gamma: f64,
    started: bool,
}

/// The process noise of one sample interval.
pub(crate) fn process_noise(o: &TrackerOptions) -> (Matrix6, Matrix6) {
    let dt = 1.0 / o.fs;
    let mut f = Matrix6::identity();
    let mut q = Matrix6::zeros();
    for i in 0..3 {
        f[(i, 3 + i)] = dt;
        q[(i, i)] = o.jerk_psd * dt * dt * dt / 3.0 + o.rate_noise * o.rate_noise;
        q[(i, 3 + i)] = o.jerk_psd * dt * dt / 2.0;
        q[(3 + i, i)] = q[(i, 3 + i)];
        q[(3 + i, 3 + i)] = o.jerk_psd * dt;
    }
    (f, q)
}

impl<B: AsRef<[f64]>> RateTracker<B> {
    /// A tracker starting at `omega0` (rad/s), `omega_dot0` (rad/s^2) with covariance `p0`
    /// (6 x 6, row-major, symmetric positive definite).
    ///
    /// # Errors
    /// [`Error::OutOfRange`] for bad options, [`Error::NotFinite`] / [`Error::OutOfRange`] for
    /// a bad initial state.
    pub fn new(
        model: TrackingModel<B>,
        options: TrackerOptions,
        x0: [f64; 6],
        p0: [[f64; 6]; 6],
    ) -> Result<Self> {
        options.validate()?;
        let x0 = Vector6::from(x0);
        let p0 = Matrix6::from_fn(|i, j| p0[i][j]);
        if !x0.iter().all(|v| v.is_finite()) {
            return Err(Error::NotFinite {
                argument: "omega0",
                detail: "the initial state has a NaN or infinite entry".into(),
            });
        }
        if (p0 - p0.transpose()).amax() > 1e-12 * p0.amax() || cholesky(&p0, 0.0).is_none() {
            return Err(Error::OutOfRange {
                argument: "p0",
                requirement: "a symmetric positive-definite covariance",
                value: p0[(0, 0)],
            });
        }
        let (f, q) = process_noise(&options);
        Ok(RateTracker {
            model,
            options,
            f,
            q,
            x: x0,
            p: p0,
            x0,
            p0,
            gamma: 1.0,
            started: false,
        })
    }

    /// The model.
    pub fn model(&self) -> &TrackingModel<B> {
        &self.model
    }

    /// The options.
    pub fn options(&self) -> &TrackerOptions {
        &self.options
    }

    /// The state transition `F` and process noise `Q` of one sample interval.
    pub fn transition(&self) -> (Matrix6, Matrix6) {
        (self.f, self.q)
    }

    /// Back to the initial state.
    pub fn reset(&mut self) {
        self.x = self.x0;
        self.p = self.p0;
        self.gamma = 1.0;
        self.started = false;
    }

    /// The noise factor of the sample with prior rate `w`.
    fn gamma_for(&self, w: &Vector3<f64>) -> f64 {
        match self.options.noise {
            NoiseModel::Static => 1.0,
            NoiseModel::Adaptive { .. } => self.gamma,
            NoiseModel::Motion { floor, per_rate } => {
                let sd = floor + per_rate * w.norm();
                let r = sd / self.model.rms_sigma();
                (r * r).max(1.0)
            }
        }
    }

    /// Process one sample: `y` (one value per channel, m/s^2, NaN for a missing one) and the
    /// gyros' information about it. Fixed work, no allocation.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for a `y` of the wrong length.
    pub fn step(&mut self, y: &[f64], gyro: &GyroInformation) -> Result<TrackReport> {
        self.step_with_sums(y, gyro).map(|(report, _, _)| report)
    }

    /// [`RateTracker::step`], with the sample's sums over its finite channels and how many
    /// channels are finite (for what else looks at the sample).
    pub(crate) fn step_with_sums(
        &mut self,
        y: &[f64],
        gyro: &GyroInformation,
    ) -> Result<(TrackReport, SampleSums, usize)> {
        self.check_sample(y)?;
        let (prior, prior_p) = self.predict();
        let gyro_used = gyro.usable();
        let gyro = if gyro_used {
            gyro
        } else {
            &GyroInformation::NONE
        };
        let n_used = y.iter().filter(|v| v.is_finite()).count();
        let gamma = self.gamma_for(&Vector3::new(prior[0], prior[1], prior[2]));
        let n = self.model.n_channels();
        let sums = if n_used == n {
            self.model.sums(y, |_| true)
        } else {
            self.model.sums(y, |k| y[k].is_finite())
        };
        let post = if n_used >= 10 {
            let mut scratch = None;
            let nu = 1.0 / (self.options.wdot_noise * self.options.wdot_noise);
            self.model
                .eliminated(n_used == n, |k| y[k].is_finite(), &mut scratch)
                .and_then(|channels| SampleProfile::new(channels, &sums, 1.0 / gamma, nu))
                .and_then(|profile| {
                    let setup = UpdateSetup {
                        profile: &profile,
                        gyro,
                        iterations: self.options.iterations,
                        damping: 0.0,
                        step_tol: super::update::FILTER_STEP_TOL,
                    };
                    information(&prior_p).and_then(|info| update(&setup, &prior, &info, &prior))
                })
        } else {
            None
        };
        let report = self.finish(prior, prior_p, post, gamma, n_used, 9, gyro_used);
        Ok((report, sums, n_used))
    }

    /// [`RateTracker::step`] for channels sampled before the record time
    /// ([`super::age`]): `clocks` says which clock samples each channel, `ages` (s, one per
    /// clock) how long before the record time each clock's sample was taken, and `gyro` is the
    /// gyros' information about `[w; wdot]` ([`super::age::aged_gyro_information`]). All-zero
    /// ages give the estimate of [`RateTracker::step`]. No allocation.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for a `y` of the wrong length, `clocks` of another model or
    /// `ages` of another number of clocks; [`Error::NotFinite`] for an age that is not finite.
    #[cfg(feature = "alloc")]
    pub fn step_aged(
        &mut self,
        y: &[f64],
        gyro: &super::age::StateInformation,
        clocks: &mut super::age::SampleClocks,
        ages: &[f64],
    ) -> Result<TrackReport> {
        self.check_sample(y)?;
        check_timing(clocks, ages, self.model.n_channels())?;
        let (prior, prior_p) = self.predict();
        let gyro_used = gyro.usable();
        let gyro = if gyro_used {
            gyro
        } else {
            &super::age::StateInformation::NONE
        };
        let n_used = y.iter().filter(|v| v.is_finite()).count();
        let gamma = self.gamma_for(&Vector3::new(prior[0], prior[1], prior[2]));
        let post = if n_used >= 10 {
            let options = super::age::AgedOptions {
                scale: 1.0 / gamma,
                nuisance: 1.0 / (self.options.wdot_noise * self.options.wdot_noise),
                gyro,
                iterations: self.options.iterations,
                damping: 0.0,
                step_tol: super::update::FILTER_STEP_TOL,
            };
            let setup = clocks.setup(&self.model, y, ages, options);
            information(&prior_p)
                .and_then(|info| super::age::update_aged(&setup, &prior, &info, &prior))
        } else {
            None
        };
        Ok(self.finish(prior, prior_p, post, gamma, n_used, 12, gyro_used))
    }

    fn check_sample(&self, y: &[f64]) -> Result<()> {
        let n = self.model.n_channels();
        if y.len() != n {
            return Err(Error::ShapeMismatch {
                argument: "accel (one value per channel)",
                expected: n,
                got: y.len(),
            });
        }
        Ok(())
    }

    /// The prior of the next sample: `F x`, `F P F^T + Q` with `F = [I, dt I; 0, I]` applied
    /// as row and column operations (the products' arithmetic without their zero terms).
    fn predict(&self) -> (Vector6<f64>, Matrix6) {
        if self.started {
            let dt = self.f[(0, 3)];
            let mut x = self.x;
            let mut fp = self.p;
            for i in 0..3 {
                x[i] += dt * self.x[3 + i];
                for j in 0..6 {
                    fp[(i, j)] += dt * self.p[(3 + i, j)];
                }
            }
            let mut fpf = fp;
            for j in 0..3 {
                for i in 0..6 {
                    fpf[(i, j)] += dt * fp[(i, 3 + j)];
                }
            }
            (x, crate::ekf::small::symmetric(&(fpf + self.q)))
        } else {
            (self.x, self.p)
        }
    }

    /// Take the sample's posterior (or hold the prior without one); `unknowns` per sample
    /// set the residual's degrees of freedom.
    #[allow(clippy::too_many_arguments)]
    fn finish(
        &mut self,
        prior: Vector6<f64>,
        prior_p: Matrix6,
        post: Option<Posterior>,
        gamma: f64,
        n_used: usize,
        unknowns: usize,
        gyro_used: bool,
    ) -> TrackReport {
        let mut flags = if gyro_used { track_flags::GYRO } else { 0 };
        if n_used < self.model.n_channels() {
            flags |= track_flags::DROPPED;
        }
        let report = match post {
            Some(Posterior {
                x,
                covariance,
                residual,
                ..
            }) => {
                flags |= track_flags::USED;
                let dof = n_used.saturating_sub(unknowns).max(1) as f64;
                let r = residual / dof;
                if let NoiseModel::Adaptive { gain } = self.options.noise {
                    self.gamma = ((1.0 - gain) * self.gamma + gain * r * gamma).max(1.0);
                }
                self.x = x;
                self.p = covariance;
                TrackReport {
                    prior,
                    prior_covariance: prior_p,
                    posterior: x,
                    covariance,
                    residual: r,
                    gamma,
                    flags,
                }
            }
            None => {
                flags |= track_flags::HELD;
                self.x = prior;
                self.p = prior_p;
                TrackReport {
                    prior,
                    prior_covariance: prior_p,
                    posterior: prior,
                    covariance: prior_p,
                    residual: f64::NAN,
                    gamma,
                    flags,
                }
            }
        };
        self.started = true;
        report
    }
}

/// `clocks` fit a model of `n` channels and `ages` has one finite value per clock.
#[cfg(feature = "alloc")]
fn check_timing(clocks: &super::age::SampleClocks, ages: &[f64], n: usize) -> Result<()> {
    if clocks.clock().len() != n {
        return Err(Error::ShapeMismatch {
            argument: "accel_clock (one clock per accelerometer channel)",
            expected: n,
            got: clocks.clock().len(),
        });
    }
    if ages.len() != clocks.n_clocks() {
        return Err(Error::ShapeMismatch {
            argument: "sample_age (one age per clock)",
            expected: clocks.n_clocks(),
            got: ages.len(),
        });
    }
    if let Some(i) = ages.iter().position(|a| !a.is_finite()) {
        return Err(Error::NotFinite {
            argument: "sample_age",
            detail: crate::detail!("clock {i}"),
        });
    }
    Ok(())
}

/// `P^{-1}` of a symmetric positive-definite 6 x 6 matrix.
pub(crate) fn information(p: &Matrix6) -> Option<Matrix6> {
    Some(cholesky(p, 0.0)?.inverse())
}

/// The snapshot maximum-likelihood solution of one sample near `start` (`[w; wdot]`): no prior,
/// `wdot_noise` only linking the reported angular acceleration to the channels'.
///
/// # Errors
/// As [`RateTracker::step`]; `None` inside when the sample has fewer than ten channels or the
/// iteration breaks down.
pub fn snapshot<B: AsRef<[f64]>>(
    model: &TrackingModel<B>,
    y: &[f64],
    gyro: &GyroInformation,
    start: &Vector6<f64>,
    iterations: u32,
) -> Result<Option<(Vector6<f64>, Matrix6, f64)>> {
    let n = model.n_channels();
    if y.len() != n {
        return Err(Error::ShapeMismatch {
            argument: "accel (one value per channel)",
            expected: n,
            got: y.len(),
        });
    }
    let n_used = y.iter().filter(|v| v.is_finite()).count();
    if n_used < 10 {
        return Ok(None);
    }
    let sums = model.sums(y, |k| y[k].is_finite());
    let mut scratch = None;
    let Some(channels) = model.eliminated(n_used == n, |k| y[k].is_finite(), &mut scratch) else {
        return Ok(None);
    };
    // The reported wdot is the channels' own: a tie far tighter than what they tell of it.
    let nu = 1e6 * (1.0 + channels.trace_aa());
    let Some(profile) = SampleProfile::new(channels, &sums, 1.0, nu) else {
        return Ok(None);
    };
    let setup = UpdateSetup {
        profile: &profile,
        gyro,
        iterations,
        damping: 1e-9,
        step_tol: super::update::STEP_TOL,
    };
    Ok(update(&setup, start, &Matrix6::zeros(), start)
        .map(|p| (p.x, p.covariance, p.residual / (n_used - 9) as f64)))
}

/// [`snapshot`] for channels sampled before the record time ([`super::age`]; see
/// [`RateTracker::step_aged`] for `gyro`, `clocks` and `ages`).
///
/// # Errors
/// As [`RateTracker::step_aged`].
#[cfg(feature = "alloc")]
pub fn snapshot_aged<B: AsRef<[f64]>>(
    model: &TrackingModel<B>,
    y: &[f64],
    gyro: &super::age::StateInformation,
    clocks: &mut super::age::SampleClocks,
    ages: &[f64],
    start: &Vector6<f64>,
    iterations: u32,
) -> Result<Option<(Vector6<f64>, Matrix6, f64)>> {
    let n = model.n_channels();
    if y.len() != n {
        return Err(Error::ShapeMismatch {
            argument: "accel (one value per channel)",
            expected: n,
            got: y.len(),
        });
    }
    check_timing(clocks, ages, n)?;
    let n_used = y.iter().filter(|v| v.is_finite()).count();
    if n_used < 10 {
        return Ok(None);
    }
    let trace: f64 = {
        let t = if n_used == n {
            *model.all()
        } else {
            model.tensors(|k| y[k].is_finite())
        };
        (0..3).map(|i| t.ncc[(i, i)]).sum()
    };
    let gyro = if gyro.usable() {
        gyro
    } else {
        &super::age::StateInformation::NONE
    };
    let options = super::age::AgedOptions {
        scale: 1.0,
        nuisance: 1e6 * (1.0 + trace),
        gyro,
        iterations,
        damping: 1e-9,
        step_tol: super::update::STEP_TOL,
    };
    let setup = clocks.setup(model, y, ages, options);
    let dof = n_used.saturating_sub(12).max(1) as f64;
    Ok(
        super::age::update_aged(&setup, start, &Matrix6::zeros(), start)
            .map(|p| (p.x, p.covariance, p.residual / dof)),
    )
}
