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

use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, SVector};

use super::array_model::{accel_model, gyro_model};
use super::fisher::{Fisher, GaugedBasis, constrained_covariance};
use super::gauge::{GaugeReference, Gauges, ScaleGauge, constraint_rows, impose};
use super::static_positions::{
    IntervalStatistics, gravity_vector, interval_statistics, multi_position, usable,
};
use super::{Vec3, v3};
use crate::detail;
use crate::error::{Error, Result};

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

/// One row of the least-squares problem: weight, residual, Jacobian in the local block and
/// up to 7 entries in the board parameters.
#[derive(Clone, Copy)]
struct Row<const L: usize> {
    /// Channel: accelerometer j as j, gyro i as n_accel + i.
    tag: usize,
    weight: f64,
    residual: f64,
    local: [f64; L],
    global: [(usize, f64); 7],
    n_global: usize,
}

impl<const L: usize> Row<L> {
    fn new(tag: usize, weight: f64, residual: f64, local: [f64; L]) -> Self {
        Row {
            tag,
            weight,
            residual,
            local,
            global: [(0, 0.0); 7],
            n_global: 0,
        }
    }
    fn push(&mut self, at: Option<usize>, values: &[f64]) {
        if let Some(i) = at {
            for (k, &v) in values.iter().enumerate() {
                self.global[self.n_global] = (i + k, v);
                self.n_global += 1;
            }
        }
    }
}

/// Samples per stacked update of the Schur complement.
const BATCH: usize = 64;

/// Column block of the upper-triangular update.
const GEMM_BLOCK: usize = 32;

/// Accumulates the Schur-complemented normal equations `S d = g` of the board parameters.
struct Normal {
    p: usize,
    s: DMatrix<f64>,
    g: DVector<f64>,
    cost: f64,
    batch: DMatrix<f64>,
    batch_rows: usize,
}

impl Normal {
    fn new(p: usize) -> Self {
        Normal {
            p,
            s: DMatrix::zeros(p, p),
            g: DVector::zeros(p),
            cost: 0.0,
            batch: DMatrix::zeros(BATCH * 9, p),
            batch_rows: 0,
        }
    }

    fn flush(&mut self) {
        if self.batch_rows == 0 {
            return;
        }
        let rows = self.batch.rows(0, self.batch_rows);
        // S -= L^T L for the stacked L = C^-1 V of the eliminated blocks, upper block
        // triangle only (mirrored in `finish`).
        let p = self.p;
        let mut j0 = 0;
        while j0 < p {
            let jw = GEMM_BLOCK.min(p - j0);
            let left = rows.columns(0, j0 + jw);
            let right = rows.columns(j0, jw);
            let mut target = self.s.view_mut((0, j0), (j0 + jw, jw));
            target.gemm_tr(-1.0, &left, &right, 1.0);
            j0 += jw;
        }
        self.batch_rows = 0;
    }

    /// Flush and mirror the upper triangle into the lower one.
    fn finish(&mut self) {
        self.flush();
        for i in 0..self.p {
            for k in 0..i {
                self.s[(i, k)] = self.s[(k, i)];
            }
        }
    }

    /// Add one block of rows sharing the local variables of dimension L, eliminating them.
    fn add_block<const L: usize>(&mut self, rows: &[Row<L>], v: &mut DMatrix<f64>) {
        let p = self.p;
        let mut u = SMatrix::<f64, L, L>::zeros();
        let mut gl = SVector::<f64, L>::zeros();
        v.fill(0.0);
        for r in rows {
            let w = r.weight;
            self.cost += w * r.residual * r.residual;
            let jl = SVector::<f64, L>::from_column_slice(&r.local);
            u += jl * jl.transpose() * w;
            gl += jl * (w * r.residual);
            for a in 0..r.n_global {
                let (i, vi) = r.global[a];
                self.g[i] += w * vi * r.residual;
                for b in 0..r.n_global {
                    let (k, vk) = r.global[b];
                    self.s[(i, k)] += w * vi * vk;
                }
                if L > 0 {
                    for l in 0..L {
                        v[(l, i)] += w * jl[l] * vi;
                    }
                }
            }
        }
        if L == 0 || p == 0 {
            return;
        }
        // Eliminate: S -= V^T U^-1 V, g -= V^T U^-1 gl, with U = C C^T.
        for l in 0..L {
            u[(l, l)] *= 1.0 + 1e-12;
        }
        let Some(ch) = u.cholesky() else {
            return;
        };
        let c = ch.l();
        // y = C^-1 gl
        let y = c.solve_lower_triangular(&gl).unwrap_or_else(SVector::zeros);
        // L = C^-1 V, row by row (forward substitution over the L rows).
        if self.batch_rows + L > self.batch.nrows() {
            self.flush();
        }
        let base = self.batch_rows;
        for l in 0..L {
            for j in 0..p {
                let mut x = v[(l, j)];
                for m in 0..l {
                    x -= c[(l, m)] * self.batch[(base + m, j)];
                }
                self.batch[(base + l, j)] = x / c[(l, l)];
            }
        }
        for l in 0..L {
            for j in 0..p {
                self.g[j] -= self.batch[(base + l, j)] * y[l];
            }
        }
        self.batch_rows += L;
    }
}

/// The data of the problem, prepared from the recording.
struct Problem<'s> {
    setup: &'s Setup,
    n_accel: usize,
    n_gyro: usize,
    /// Static interval statistics.
    stat: IntervalStatistics,
    gstat: IntervalStatistics,
    /// Static weights (K x N), (K x M): count / (sd^2 * factor).
    stat_w: Vec<f64>,
    gstat_w: Vec<f64>,
    /// Dynamic samples (Nd x N), (Nd x M), NaN where unusable; saturation sign of gyros.
    dyn_accel: Vec<f64>,
    dyn_gyro: Vec<f64>,
    dyn_gyro_sat: Vec<i8>,
    dyn_samples: Vec<usize>,
    /// Dynamic weight per channel (1 / variance).
    dyn_accel_w: Vec<f64>,
    dyn_gyro_w: Vec<f64>,
    index: ParameterIndex,
    gauges: Gauges,
    /// Variance factors applied to the static weights so far (per accelerometer channel, and
    /// one for the gyros).
    static_factor: Vec<f64>,
    static_gyro_factor: f64,
    /// Largest dynamic weights: the noise in motion is taken to be at least
    /// [`MIN_DYNAMIC_SD_RATIO`] times the static noise.
    max_accel_w: Vec<f64>,
    max_gyro_w: Vec<f64>,
}

/// Sums of squared dynamic residuals per channel and their degrees of freedom.
struct DynamicResiduals {
    accel_ss: Vec<f64>,
    accel_dof: Vec<f64>,
    accel_count: Vec<f64>,
    gyro_ss: Vec<f64>,
    gyro_dof: Vec<f64>,
    gyro_count: Vec<f64>,
}

fn check(cond: bool, argument: &'static str, reason: crate::error::Detail) -> Result<()> {
    if cond {
        Ok(())
    } else {
        Err(Error::InvalidGeometry { argument, reason })
    }
}

impl<'s> Problem<'s> {
    fn static_rows(
        &self,
        m: usize,
        p: &BoardParameters,
        f: &Vec3,
        basis: &(Vec3, Vec3),
        out: &mut Vec<Row<2>>,
    ) {
        let n = self.n_accel;
        out.clear();
        for j in 0..n {
            let w = self.stat_w[m * n + j];
            let y = self.stat.means[m * n + j];
            if w <= 0.0 || !y.is_finite() {
                continue;
            }
            let k = &p.accel_vector[j];
            let e = y - k.dot(f) - p.accel_bias[j];
            let mut row = Row::new(j, w, e, [k.dot(&basis.0), k.dot(&basis.1)]);
            row.push(self.index.accel_vector[j], &[f.x, f.y, f.z]);
            row.push(self.index.accel_bias[j], &[1.0]);
            out.push(row);
        }
    }

    fn static_gyro_rows(&self, m: usize, p: &BoardParameters, out: &mut Vec<Row<0>>) {
        let g = self.n_gyro;
        out.clear();
        for i in 0..g {
            let w = self.gstat_w[m * g + i];
            let y = self.gstat.means[m * g + i];
            if w <= 0.0 || !y.is_finite() {
                continue;
            }
            let mut row = Row::new(self.n_accel + i, w, y - p.gyro_bias[i], []);
            row.push(self.index.gyro_bias[i], &[1.0]);
            out.push(row);
        }
    }

    fn dynamic_rows(&self, d: usize, p: &BoardParameters, x: &Motion, out: &mut Vec<Row<9>>) {
        let (n, g) = (self.n_accel, self.n_gyro);
        out.clear();
        for j in 0..n {
            let y = self.dyn_accel[d * n + j];
            if !y.is_finite() {
                continue;
            }
            let r = &p.position[self.setup.accel_group[j]];
            let m = accel_model(&p.accel_vector[j], &x.w, &x.a, &x.s, r);
            let e = y - m.value - p.accel_bias[j];
            let mut loc = [0.0; 9];
            loc[..3].copy_from_slice(m.d_w.as_slice());
            loc[3..6].copy_from_slice(m.d_a.as_slice());
            loc[6..].copy_from_slice(m.d_s.as_slice());
            let mut row = Row::new(j, self.dyn_accel_w[j], e, loc);
            row.push(self.index.accel_vector[j], m.force.as_slice());
            row.push(self.index.accel_bias[j], &[1.0]);
            row.push(
                self.index.position[self.setup.accel_group[j]],
                m.d_r.as_slice(),
            );
            out.push(row);
        }
        for i in 0..g {
            let y = self.dyn_gyro[d * g + i];
            if !y.is_finite() {
                continue;
            }
            let q = self.setup.gyro_delay_group[i];
            let m = gyro_model(&p.gyro_vector[i], &x.w, &x.a, p.gyro_delay[q]);
            let e = y - m.value - p.gyro_bias[i];
            let mut loc = [0.0; 9];
            loc[..3].copy_from_slice(m.d_w.as_slice());
            loc[3..6].copy_from_slice(m.d_a.as_slice());
            let mut row = Row::new(n + i, self.dyn_gyro_w[i], e, loc);
            row.push(self.index.gyro_vector[i], m.rate.as_slice());
            row.push(self.index.gyro_bias[i], &[1.0]);
            row.push(self.index.gyro_delay[q], &[m.d_tau]);
            out.push(row);
        }
    }

    fn sample_cost(rows: &[Row<9>]) -> f64 {
        rows.iter()
            .map(|r| r.weight * r.residual * r.residual)
            .sum()
    }

    /// Re-optimise every local block given the board parameters.
    fn refine_locals(&self, p: &BoardParameters, forces: &mut [Vec3], motion: &mut [Motion]) {
        let n = self.n_accel;
        let mut y = vec![0.0; n];
        for (m, f) in forces.iter_mut().enumerate() {
            for j in 0..n {
                y[j] = self.stat.means[m * n + j] - p.accel_bias[j];
            }
            if let Some(nf) = gravity_vector(
                &p.accel_vector,
                &y,
                &self.stat_w[m * n..(m + 1) * n],
                self.setup.gravity,
            ) {
                *f = nf;
            }
        }
        let mut rows = Vec::with_capacity(self.n_accel + self.n_gyro);
        for (d, x) in motion.iter_mut().enumerate() {
            self.refine_sample(d, p, x, &mut rows);
        }
    }

    fn refine_sample(&self, d: usize, p: &BoardParameters, x: &mut Motion, rows: &mut Vec<Row<9>>) {
        self.dynamic_rows(d, p, x, rows);
        let mut cost = Self::sample_cost(rows);
        for _ in 0..30 {
            let mut u = SMatrix::<f64, 9, 9>::zeros();
            let mut gl = SVector::<f64, 9>::zeros();
            for r in rows.iter() {
                let jl = SVector::<f64, 9>::from_column_slice(&r.local);
                u += jl * jl.transpose() * r.weight;
                gl += jl * (r.weight * r.residual);
            }
            for l in 0..9 {
                u[(l, l)] *= 1.0 + 1e-12;
            }
            let Some(ch) = u.cholesky() else {
                return;
            };
            let step = ch.solve(&gl);
            let mut t = 1.0;
            let mut accepted = false;
            for _ in 0..8 {
                let cand = Motion {
                    w: x.w + Vec3::new(step[0], step[1], step[2]) * t,
                    a: x.a + Vec3::new(step[3], step[4], step[5]) * t,
                    s: x.s + Vec3::new(step[6], step[7], step[8]) * t,
                };
                self.dynamic_rows(d, p, &cand, rows);
                let c = Self::sample_cost(rows);
                if c <= cost {
                    let dec = cost - c;
                    *x = cand;
                    cost = c;
                    accepted = true;
                    if dec <= 1e-13 * (1.0 + c) {
                        return;
                    }
                    break;
                }
                t *= 0.5;
            }
            if !accepted {
                self.dynamic_rows(d, p, x, rows);
                return;
            }
        }
    }

    fn cost(&self, p: &BoardParameters, forces: &[Vec3], motion: &[Motion]) -> f64 {
        let mut c = 0.0;
        let mut srows = Vec::new();
        let mut grows = Vec::new();
        let mut drows = Vec::new();
        for (m, f) in forces.iter().enumerate() {
            self.static_rows(m, p, f, &tangent(f), &mut srows);
            c += srows
                .iter()
                .map(|r| r.weight * r.residual * r.residual)
                .sum::<f64>();
            self.static_gyro_rows(m, p, &mut grows);
            c += grows
                .iter()
                .map(|r| r.weight * r.residual * r.residual)
                .sum::<f64>();
        }
        for (d, x) in motion.iter().enumerate() {
            self.dynamic_rows(d, p, x, &mut drows);
            c += Self::sample_cost(&drows);
        }
        c
    }

    fn normal_equations(&self, p: &BoardParameters, forces: &[Vec3], motion: &[Motion]) -> Normal {
        let np = self.index.len;
        let mut ne = Normal::new(np);
        let mut v2 = DMatrix::zeros(2, np);
        let mut v9 = DMatrix::zeros(9, np);
        let mut v0 = DMatrix::zeros(0, np);
        let mut srows = Vec::new();
        let mut grows = Vec::new();
        let mut drows = Vec::new();
        for (m, f) in forces.iter().enumerate() {
            self.static_rows(m, p, f, &tangent(f), &mut srows);
            ne.add_block(&srows, &mut v2);
            self.static_gyro_rows(m, p, &mut grows);
            ne.add_block(&grows, &mut v0);
        }
        for (d, x) in motion.iter().enumerate() {
            self.dynamic_rows(d, p, x, &mut drows);
            ne.add_block(&drows, &mut v9);
        }
        ne.finish();
        ne
    }

    fn apply_step(&self, p: &BoardParameters, delta: &DVector<f64>) -> BoardParameters {
        let mut q = p.clone();
        let ix = &self.index;
        let add3 = |v: &mut Vec3, i: Option<usize>| {
            if let Some(i) = i {
                *v += Vec3::new(delta[i], delta[i + 1], delta[i + 2]);
            }
        };
        let add1 = |v: &mut f64, i: Option<usize>| {
            if let Some(i) = i {
                *v += delta[i];
            }
        };
        for (v, &i) in q.accel_vector.iter_mut().zip(&ix.accel_vector) {
            add3(v, i);
        }
        for (v, &i) in q.accel_bias.iter_mut().zip(&ix.accel_bias) {
            add1(v, i);
        }
        for (v, &i) in q.position.iter_mut().zip(&ix.position) {
            add3(v, i);
        }
        for (v, &i) in q.gyro_vector.iter_mut().zip(&ix.gyro_vector) {
            add3(v, i);
        }
        for (v, &i) in q.gyro_bias.iter_mut().zip(&ix.gyro_bias) {
            add1(v, i);
        }
        for (v, &i) in q.gyro_delay.iter_mut().zip(&ix.gyro_delay) {
            add1(v, i);
        }
        q
    }

    /// Unweighted dynamic residuals per channel, with their degrees of freedom: each row
    /// counts `1 - h` with `h = w j^T U^-1 j` its leverage on the sample's own motion.
    fn dynamic_residuals(&self, p: &BoardParameters, motion: &[Motion]) -> DynamicResiduals {
        let (n, g) = (self.n_accel, self.n_gyro);
        let mut r = DynamicResiduals {
            accel_ss: vec![0.0; n],
            accel_dof: vec![0.0; n],
            accel_count: vec![0.0; n],
            gyro_ss: vec![0.0; g],
            gyro_dof: vec![0.0; g],
            gyro_count: vec![0.0; g],
        };
        let mut rows = Vec::with_capacity(n + g);
        for (d, x) in motion.iter().enumerate() {
            self.dynamic_rows(d, p, x, &mut rows);
            let mut u = SMatrix::<f64, 9, 9>::zeros();
            for row in &rows {
                let jl = SVector::<f64, 9>::from_column_slice(&row.local);
                u += jl * jl.transpose() * row.weight;
            }
            for l in 0..9 {
                u[(l, l)] *= 1.0 + 1e-12;
            }
            let ch = u.cholesky();
            for row in &rows {
                let lev = match &ch {
                    Some(ch) => {
                        let jl = SVector::<f64, 9>::from_column_slice(&row.local);
                        (row.weight * jl.dot(&ch.solve(&jl))).clamp(0.0, 1.0)
                    }
                    None => 1.0,
                };
                let e2 = row.residual * row.residual;
                if row.tag < n {
                    r.accel_ss[row.tag] += e2;
                    r.accel_dof[row.tag] += 1.0 - lev;
                    r.accel_count[row.tag] += 1.0;
                } else {
                    let i = row.tag - n;
                    r.gyro_ss[i] += e2;
                    r.gyro_dof[i] += 1.0 - lev;
                    r.gyro_count[i] += 1.0;
                }
            }
        }
        r
    }

    /// Re-estimate the variance components from the residuals (the static ones only with
    /// `with_static`); returns the largest relative change of a standard deviation.
    fn reestimate_variances(
        &mut self,
        p: &BoardParameters,
        forces: &[Vec3],
        motion: &[Motion],
        with_static: bool,
    ) -> f64 {
        let (n, g) = (self.n_accel, self.n_gyro);
        let mut change: f64 = 0.0;
        let mut rel = |old_w: f64, new_w: f64| {
            change = change.max(((old_w / new_w).sqrt() - 1.0).abs());
        };
        // Static: one variance factor per accelerometer channel (the spread of its interval
        // means against the noise they should have; each orientation's 2 unknowns are shared
        // by the channels that see it).
        let kk = if with_static { forces.len() } else { 0 };
        let mut chi = vec![0.0; n];
        let mut dof = vec![0.0; n];
        let mut srows = Vec::new();
        for (m, f) in forces.iter().enumerate().take(kk) {
            self.static_rows(m, p, f, &tangent(f), &mut srows);
            let share = 2.0 / srows.len().max(1) as f64;
            for r in &srows {
                chi[r.tag] += r.weight * r.residual * r.residual;
                dof[r.tag] += 1.0 - share;
            }
        }
        for j in 0..n {
            let params = if self.index.accel_vector[j].is_some() {
                4.0
            } else {
                1.0
            };
            let d = dof[j] - params;
            if d >= 1.0 && chi[j] > 0.0 {
                let factor = (self.static_factor[j] * chi[j] / d).max(MIN_VARIANCE_FACTOR);
                let ratio = factor / self.static_factor[j];
                rel(1.0, 1.0 / ratio);
                for m in 0..kk {
                    self.stat_w[m * n + j] /= ratio;
                }
                self.static_factor[j] = factor;
            }
        }
        let mut gchi = 0.0;
        let mut gcount = 0usize;
        let mut grows = Vec::new();
        for m in 0..kk {
            self.static_gyro_rows(m, p, &mut grows);
            for r in &grows {
                gchi += r.weight * r.residual * r.residual;
                gcount += 1;
            }
        }
        let gdof = gcount as f64 - g as f64;
        if gdof >= 1.0 && gchi > 0.0 {
            let factor = (self.static_gyro_factor * gchi / gdof).max(MIN_VARIANCE_FACTOR);
            let ratio = factor / self.static_gyro_factor;
            for w in self.gstat_w.iter_mut() {
                *w /= ratio;
            }
            self.static_gyro_factor = factor;
        }
        // Dynamic: per channel, each row counting 1 - its leverage.
        if !motion.is_empty() {
            let res = self.dynamic_residuals(p, motion);
            for j in 0..n {
                let dof = res.accel_dof[j] - 4.0;
                if dof >= 1.0 && res.accel_ss[j] > 0.0 {
                    let w = (dof / res.accel_ss[j]).min(self.max_accel_w[j]);
                    rel(self.dyn_accel_w[j], w);
                    self.dyn_accel_w[j] = w;
                }
            }
            for i in 0..g {
                let dof = res.gyro_dof[i] - 4.0;
                if dof >= 1.0 && res.gyro_ss[i] > 0.0 {
                    let w = (dof / res.gyro_ss[i]).min(self.max_gyro_w[i]);
                    rel(self.dyn_gyro_w[i], w);
                    self.dyn_gyro_w[i] = w;
                }
            }
        }
        change
    }
}

fn median(v: &[f64]) -> f64 {
    let mut w: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if w.is_empty() {
        return f64::NAN;
    }
    w.sort_by(|a, b| a.total_cmp(b));
    let k = w.len() / 2;
    if w.len() % 2 == 1 {
        w[k]
    } else {
        0.5 * (w[k - 1] + w[k])
    }
}

/// An orthonormal basis of the plane perpendicular to `f`.
fn tangent(f: &Vec3) -> (Vec3, Vec3) {
    let u = f.normalize();
    let pick = if u.x.abs() < 0.6 {
        Vec3::x()
    } else if u.y.abs() < 0.6 {
        Vec3::y()
    } else {
        Vec3::z()
    };
    let e1 = (pick - u * u.dot(&pick)).normalize();
    (e1, u.cross(&e1))
}

/// The initial motion of a dynamic sample: `w` from the gyros (a saturated gyro at its
/// clipped value, the sign it gives), `a` and `s` zero.
fn initial_rate(
    p: &BoardParameters,
    y: &[f64],
    sat: &[i8],
    range: f64,
    prev: Option<&Vec3>,
) -> Option<Vec3> {
    let mut a = Matrix3::zeros();
    let mut c = Vec3::zeros();
    for i in 0..y.len() {
        let k = &p.gyro_vector[i];
        let v = if y[i].is_finite() {
            y[i] - p.gyro_bias[i]
        } else if sat[i] != 0 {
            sat[i] as f64 * range - p.gyro_bias[i]
        } else {
            continue;
        };
        a += k * k.transpose();
        c += k * v;
    }
    let w = a.cholesky()?.solve(&c);
    // Where a saturated gyro limits the value, keep the larger magnitude of the previous
    // estimate (same sign): the rate is at least the clipped value.
    let Some(prev) = prev else {
        return Some(w);
    };
    let mut w = w;
    for i in 0..y.len() {
        if sat[i] != 0 {
            let k = p.gyro_vector[i].normalize();
            let now = k.dot(&w);
            let before = k.dot(prev);
            if before.signum() == now.signum() && before.abs() > now.abs() {
                w += k * (before - now);
            }
        }
    }
    Some(w)
}

/// A prepared problem with its starting point.
struct Prepared<'s> {
    prob: Problem<'s>,
    params: BoardParameters,
    forces: Vec<Vec3>,
    motion: Vec<Motion>,
}

/// Validate, compute the statistics, choose the free parameters and gauges, and start.
fn prepare<'s>(rec: &Recording<'_>, setup: &'s Setup) -> Result<Prepared<'s>> {
    let n = rec.n_accel;
    let g = rec.n_gyro;
    if n == 0 || rec.accel.len() % n != 0 {
        return Err(Error::ShapeMismatch {
            argument: "accel (a multiple of the channel count)",
            expected: n,
            got: rec.accel.len(),
        });
    }
    let ns = rec.accel.len() / n;
    if rec.gyro.len() != ns * g {
        return Err(Error::ShapeMismatch {
            argument: "gyro (one row per accelerometer sample)",
            expected: ns * g,
            got: rec.gyro.len(),
        });
    }
    let st = &setup.start;
    let n_groups = st.position.len();
    let n_delay = st.gyro_delay.len();
    for (name, got, want) in [
        ("start.accel_vector", st.accel_vector.len(), n),
        ("start.accel_bias", st.accel_bias.len(), n),
        ("accel_group", setup.accel_group.len(), n),
        (
            "reference.accel_direction",
            setup.reference.accel_direction.len(),
            n,
        ),
        ("start.gyro_vector", st.gyro_vector.len(), g),
        ("start.gyro_bias", st.gyro_bias.len(), g),
        ("gyro_delay_group", setup.gyro_delay_group.len(), g),
        (
            "reference.gyro_vector",
            setup.reference.gyro_vector.len(),
            g,
        ),
        (
            "reference.position",
            setup.reference.position.len(),
            n_groups,
        ),
        (
            "reference.position_class",
            setup.reference.position_class.len(),
            n_groups,
        ),
    ] {
        if got != want {
            return Err(Error::ShapeMismatch {
                argument: name,
                expected: want,
                got,
            });
        }
    }
    check(
        setup.accel_group.iter().all(|&q| q < n_groups),
        "accel_group",
        detail!("a group index is not below the {} positions", n_groups),
    )?;
    check(
        setup.gyro_delay_group.iter().all(|&q| q < n_delay),
        "gyro_delay_group",
        detail!("a group index is not below the {} delays", n_delay),
    )?;
    if !(setup.gravity > 0.0 && setup.gravity.is_finite()) {
        return Err(Error::OutOfRange {
            argument: "gravity",
            requirement: "positive and finite",
            value: setup.gravity,
        });
    }
    for &(a, b) in &setup.intervals {
        check(
            a < b && b <= ns,
            "intervals",
            detail!("({a}, {b}) is not a non-empty range of the {ns} samples"),
        )?;
    }
    let finite_start = st
        .accel_vector
        .iter()
        .chain(&st.position)
        .chain(&st.gyro_vector)
        .all(|v| v.iter().all(|x| x.is_finite()))
        && st
            .accel_bias
            .iter()
            .chain(&st.gyro_bias)
            .chain(&st.gyro_delay)
            .all(|x| x.is_finite());
    check(
        finite_start,
        "start",
        detail!("starting values must be finite"),
    )?;

    // --- static statistics ---
    let stat = interval_statistics(rec.accel, n, rec.accel_range, &setup.intervals);
    let gstat = interval_statistics(rec.gyro, g, rec.gyro_range, &setup.intervals);
    let kk = setup.intervals.len();
    let fallback = |sd: &[f64]| -> f64 {
        let mut v: Vec<f64> = sd
            .iter()
            .copied()
            .filter(|x| x.is_finite() && *x > 0.0)
            .collect();
        v.sort_by(|a, b| a.total_cmp(b));
        v.get(v.len() / 2).copied().unwrap_or(1.0)
    };
    let asd_fb = fallback(&stat.pooled_sd);
    let gsd_fb = fallback(&gstat.pooled_sd);
    let asd: Vec<f64> = stat
        .pooled_sd
        .iter()
        .map(|&s| if s.is_finite() && s > 0.0 { s } else { asd_fb })
        .collect();
    let gsd: Vec<f64> = gstat
        .pooled_sd
        .iter()
        .map(|&s| if s.is_finite() && s > 0.0 { s } else { gsd_fb })
        .collect();
    let stat_w: Vec<f64> = (0..kk * n)
        .map(|i| stat.counts[i] / (asd[i % n] * asd[i % n]))
        .collect();
    let gstat_w: Vec<f64> = (0..kk * g)
        .map(|i| gstat.counts[i] / (gsd[i % g] * gsd[i % g]))
        .collect();

    // Do the static orientations span three dimensions? (rough: unit mean of all channels'
    // readings is not available without directions, so use the start's vectors)
    let mut start = st.clone();
    let orient_ok = {
        let mut dirs = Vec::new();
        for m in 0..kk {
            let y: Vec<f64> = (0..n)
                .map(|j| stat.means[m * n + j] - start.accel_bias[j])
                .collect();
            if let Some(f) =
                gravity_vector(&start.accel_vector, &y, &stat_w[m * n..(m + 1) * n], 1.0)
            {
                dirs.push(f);
            }
        }
        let mut a = Matrix3::zeros();
        for d in &dirs {
            a += d * d.transpose();
        }
        let e = a.symmetric_eigen().eigenvalues;
        dirs.len() >= 6 && e.min() > 0.05 * e.max()
    };
    let estimate_accel_vector = setup.estimate.accel_vector && orient_ok;
    let used_static: Vec<usize> = (0..n)
        .map(|j| (0..kk).filter(|&m| stat_w[m * n + j] > 0.0).count())
        .collect();
    if kk > 0 {
        let free_vec: Vec<bool> = (0..n)
            .map(|j| estimate_accel_vector && used_static[j] >= 4)
            .collect();
        let mp = multi_position(
            &stat.means,
            &stat_w,
            n,
            &start.accel_vector,
            &start.accel_bias,
            &free_vec,
            setup.gravity,
            300,
            1e-12,
        );
        start.accel_vector = mp.vector;
        start.accel_bias = mp.bias;
        for i in 0..g {
            let (mut sw, mut swy) = (0.0, 0.0);
            for m in 0..kk {
                let w = gstat_w[m * g + i];
                if w > 0.0 {
                    sw += w;
                    swy += w * gstat.means[m * g + i];
                }
            }
            if sw > 0.0 {
                start.gyro_bias[i] = swy / sw;
            }
        }
    }

    // --- dynamic samples ---
    let mut in_static = vec![false; ns];
    for &(a, b) in &setup.intervals {
        in_static[a..b].iter_mut().for_each(|x| *x = true);
    }
    let mut dyn_samples = Vec::new();
    let mut dyn_accel = Vec::new();
    let mut dyn_gyro = Vec::new();
    let mut dyn_gyro_sat = Vec::new();
    if setup.estimate.dynamic && g > 0 {
        for t in 0..ns {
            if in_static[t] {
                continue;
            }
            let arow = &rec.accel[t * n..(t + 1) * n];
            let grow = &rec.gyro[t * g..(t + 1) * g];
            if !arow.iter().any(|&v| usable(v, rec.accel_range)) {
                continue;
            }
            let mut cover = Matrix3::zeros();
            for i in 0..g {
                let v = grow[i];
                if usable(v, rec.gyro_range) || (v.is_finite() && v.abs() >= rec.gyro_range) {
                    let k = start.gyro_vector[i].normalize();
                    cover += k * k.transpose();
                }
            }
            let e = cover.symmetric_eigen().eigenvalues;
            if e.min() < 0.05 * e.max().max(1e-300) {
                continue;
            }
            dyn_samples.push(t);
            for &v in arow {
                dyn_accel.push(if usable(v, rec.accel_range) {
                    v
                } else {
                    f64::NAN
                });
            }
            for &v in grow {
                let sat = v.is_finite() && v.abs() >= rec.gyro_range;
                dyn_gyro.push(if usable(v, rec.gyro_range) {
                    v
                } else {
                    f64::NAN
                });
                dyn_gyro_sat.push(if sat { v.signum() as i8 } else { 0 });
            }
        }
        // Enough fast motion? (rates from the gyros at the starting values)
        let r_rms = {
            let m = st.position.iter().fold(Vec3::zeros(), |a, b| a + b) / n_groups.max(1) as f64;
            (st.position
                .iter()
                .map(|r| (r - m).norm_squared())
                .sum::<f64>()
                / n_groups.max(1) as f64)
                .sqrt()
        };
        let noise = median(&asd);
        let mut rich = 0usize;
        for d in 0..dyn_samples.len() {
            if let Some(w) = initial_rate(
                &start,
                &dyn_gyro[d * g..(d + 1) * g],
                &dyn_gyro_sat[d * g..(d + 1) * g],
                rec.gyro_range,
                None,
            ) && w.norm_squared() * r_rms > RICH_SNR * noise
            {
                rich += 1;
            }
        }
        if dyn_samples.len() < MIN_DYNAMIC_SAMPLES || rich < setup.min_rich_samples {
            dyn_samples.clear();
            dyn_accel.clear();
            dyn_gyro.clear();
            dyn_gyro_sat.clear();
        }
    }
    let nd = dyn_samples.len();
    let dynamic = nd > 0;
    if kk == 0 && !dynamic {
        return Err(Error::InvalidGeometry {
            argument: "recording",
            reason: detail!("no interval at rest and no usable dynamic phase to calibrate from"),
        });
    }

    // --- free parameters ---
    let rows_accel: Vec<usize> = (0..n)
        .map(|j| {
            (0..nd)
                .filter(|&d| dyn_accel[d * n + j].is_finite())
                .count()
        })
        .collect();
    let rows_gyro: Vec<usize> = (0..g)
        .map(|i| (0..nd).filter(|&d| dyn_gyro[d * g + i].is_finite()).count())
        .collect();
    let mut index = ParameterIndex::default();
    let mut next = 0usize;
    let mut take = |free: bool, size: usize| -> Option<usize> {
        if free {
            let at = next;
            next += size;
            Some(at)
        } else {
            None
        }
    };
    for j in 0..n {
        index
            .accel_vector
            .push(take(estimate_accel_vector && used_static[j] >= 4, 3));
        index
            .accel_bias
            .push(take(used_static[j] > 0 || rows_accel[j] >= MIN_ROWS, 1));
    }
    for q in 0..n_groups {
        let rows: usize = (0..n)
            .filter(|&j| setup.accel_group[j] == q)
            .map(|j| rows_accel[j])
            .sum();
        index.position.push(take(
            dynamic && setup.estimate.position && rows >= MIN_ROWS,
            3,
        ));
    }
    let used_static_gyro: Vec<usize> = (0..g)
        .map(|i| (0..kk).filter(|&m| gstat_w[m * g + i] > 0.0).count())
        .collect();
    for i in 0..g {
        index.gyro_vector.push(take(
            dynamic && setup.estimate.gyro_vector && rows_gyro[i] >= MIN_ROWS,
            3,
        ));
        index
            .gyro_bias
            .push(take(used_static_gyro[i] > 0 || rows_gyro[i] >= MIN_ROWS, 1));
    }
    for q in 0..n_delay {
        let rows: usize = (0..g)
            .filter(|&i| setup.gyro_delay_group[i] == q)
            .map(|i| rows_gyro[i])
            .sum();
        index.gyro_delay.push(take(
            dynamic && setup.estimate.gyro_delay && rows >= MIN_ROWS,
            1,
        ));
    }
    index.len = next;

    // --- gauges: a freedom exists when every parameter it moves and the data use is free ---
    let accel_used_free =
        (0..n).all(|j| used_static[j] + rows_accel[j] == 0 || index.accel_vector[j].is_some());
    let pos_used: Vec<bool> = (0..n_groups)
        .map(|q| {
            (0..n)
                .filter(|&j| setup.accel_group[j] == q)
                .any(|j| rows_accel[j] > 0)
        })
        .collect();
    let pos_used_free = (0..n_groups).all(|q| !pos_used[q] || index.position[q].is_some());
    let gyro_used_free = (0..g).all(|i| rows_gyro[i] == 0 || index.gyro_vector[i].is_some());
    let any_pos = index.position.iter().any(|i| i.is_some());
    let any_gyro_vec = index.gyro_vector.iter().any(|i| i.is_some());
    let delay_ok =
        (0..n_delay).all(|q| index.gyro_delay[q].is_some() || start.gyro_delay[q] == 0.0);
    // One origin condition per position class when every class keeps a free group, else one
    // for all groups.
    let n_classes = setup.reference.n_classes();
    let every_class_free = (0..n_classes).all(|k| {
        (0..n_groups).any(|q| setup.reference.position_class[q] == k && index.position[q].is_some())
    });
    let gauges = Gauges {
        classes: if every_class_free { n_classes } else { 1 },
        rotation: estimate_accel_vector
            && accel_used_free
            && (!dynamic || (pos_used_free && gyro_used_free)),
        translation: dynamic && any_pos && pos_used_free,
        scale: if dynamic && any_pos && pos_used_free && any_gyro_vec && gyro_used_free && delay_ok
        {
            Some(setup.scale_gauge)
        } else {
            None
        },
    };

    let mut prob = Problem {
        setup,
        n_accel: n,
        n_gyro: g,
        stat,
        gstat,
        stat_w,
        gstat_w,
        dyn_accel,
        dyn_gyro,
        dyn_gyro_sat,
        dyn_samples,
        dyn_accel_w: asd.iter().map(|s| 1.0 / (s * s)).collect(),
        dyn_gyro_w: gsd.iter().map(|s| 1.0 / (s * s)).collect(),
        index,
        gauges,
        static_factor: vec![1.0; n],
        static_gyro_factor: 1.0,
        max_accel_w: asd
            .iter()
            .map(|s| 1.0 / (MIN_DYNAMIC_SD_RATIO * s).powi(2))
            .collect(),
        max_gyro_w: gsd
            .iter()
            .map(|s| 1.0 / (MIN_DYNAMIC_SD_RATIO * s).powi(2))
            .collect(),
    };

    // --- initial locals ---
    let mut params = start;
    let mut forces = vec![Vec3::zeros(); kk];
    let mut motion = vec![Motion::default(); nd];
    {
        let mut prev: Option<Vec3> = None;
        for d in 0..nd {
            let w = initial_rate(
                &params,
                &prob.dyn_gyro[d * g..(d + 1) * g],
                &prob.dyn_gyro_sat[d * g..(d + 1) * g],
                rec.gyro_range,
                prev.as_ref(),
            )
            .unwrap_or_else(Vec3::zeros);
            motion[d].w = w;
            prev = Some(w);
        }
    }
    prob.refine_locals(&params, &mut forces, &mut motion);
    // The starting motion used the static noise for every channel: re-weight before fitting.
    prob.reestimate_variances(&params, &forces, &motion, false);
    impose(
        &prob.gauges,
        &setup.reference,
        &prob.index,
        &mut params,
        &mut forces,
        &mut motion,
    );
    prob.refine_locals(&params, &mut forces, &mut motion);

    Ok(Prepared {
        prob,
        params,
        forces,
        motion,
    })
}

/// Calibrate the board from one recording.
///
/// # Errors
/// [`Error::ShapeMismatch`] for tables or setup vectors of the wrong size,
/// [`Error::OutOfRange`] for settings, [`Error::InvalidGeometry`] when the recording has
/// neither intervals at rest nor a usable dynamic phase.
pub fn calibrate(rec: &Recording<'_>, setup: &Setup) -> Result<Calibration> {
    let Prepared {
        mut prob,
        mut params,
        mut forces,
        mut motion,
    } = prepare(rec, setup)?;
    let (n, g) = (prob.n_accel, prob.n_gyro);
    let (iterations, converged) = levenberg_marquardt(
        &mut prob,
        &mut params,
        &mut forces,
        &mut motion,
        setup.max_iterations,
        setup.tolerance,
        setup.variance_rounds.max(1),
    );
    let factor = median(&prob.static_factor);

    // --- Fisher information at the optimum ---
    let ne = prob.normal_equations(&params, &forces, &motion);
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
    let res = prob.dynamic_residuals(&params, &motion);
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
    let cost = prob.cost(&params, &forces, &motion);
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
fn levenberg_marquardt(
    prob: &mut Problem<'_>,
    params: &mut BoardParameters,
    forces: &mut Vec<Vec3>,
    motion: &mut Vec<Motion>,
    max_iterations: usize,
    tolerance: f64,
    reweights: usize,
) -> (usize, bool) {
    if prob.index.len == 0 {
        return (0, true);
    }
    let mut cost = prob.cost(params, forces, motion);
    let mut lambda = 1e-4;
    let mut reweights_left = reweights.saturating_sub(1);
    let mut settled = reweights_left == 0;
    for it in 0..max_iterations {
        let ne = prob.normal_equations(params, forces, motion);
        let c = constraint_rows(&prob.gauges, &prob.setup.reference, &prob.index, params);
        let basis = GaugedBasis::new(&ne.s, &c);
        let small_step = loop {
            let Some(delta) = basis.step(&ne.s, &ne.g, lambda) else {
                lambda *= 10.0;
                if lambda > 1e10 {
                    return (it + 1, false);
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
            prob.refine_locals(&p2, &mut f2, &mut m2);
            let c2 = prob.cost(&p2, &f2, &m2);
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
                return (it + 1, false);
            }
        };
        if small_step && settled {
            return (it + 1, true);
        }
        if reweights_left > 0 {
            reweights_left -= 1;
            let change = prob.reestimate_variances(params, forces, motion, true);
            prob.refine_locals(params, forces, motion);
            cost = prob.cost(params, forces, motion);
            settled = change < VARIANCE_TOL || reweights_left == 0;
        } else {
            settled = true;
        }
    }
    (max_iterations, false)
}

/// How a parameter of the result came about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Estimated from this recording (with a standard deviation).
    Estimated,
    /// The recording cannot determine it: the starting value (nominal or prior) is kept.
    NotIdentifiable,
    /// Not estimated, as requested: the starting value is kept.
    Held,
}

/// The board parameters per channel as gains, unit directions and biases, with standard
/// deviations (NaN unless [`Status::Estimated`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Gain `|k_j|` of each accelerometer channel.
    pub accel_gain: Vec<f64>,
    /// Standard deviation of the gain.
    pub accel_gain_std: Vec<f64>,
    /// Unit direction `k_j / |k_j|`.
    pub accel_direction: Vec<Vec3>,
    /// Standard deviation of each component of the direction.
    pub accel_direction_std: Vec<Vec3>,
    /// Status of gain and direction.
    pub accel_vector_status: Vec<Status>,
    /// Standard deviation of the bias.
    pub accel_bias_std: Vec<f64>,
    /// Status of the bias.
    pub accel_bias_status: Vec<Status>,
    /// Standard deviation of each coordinate of each group position.
    pub position_std: Vec<Vec3>,
    /// Status of each group position.
    pub position_status: Vec<Status>,
    /// Gain of each gyro channel.
    pub gyro_gain: Vec<f64>,
    /// Its standard deviation.
    pub gyro_gain_std: Vec<f64>,
    /// Unit direction of each gyro channel.
    pub gyro_direction: Vec<Vec3>,
    /// Standard deviation of each component.
    pub gyro_direction_std: Vec<Vec3>,
    /// Status of gyro gain and direction.
    pub gyro_vector_status: Vec<Status>,
    /// Standard deviation of each gyro bias.
    pub gyro_bias_std: Vec<f64>,
    /// Status of each gyro bias.
    pub gyro_bias_status: Vec<Status>,
    /// Standard deviation of each gyro delay.
    pub gyro_delay_std: Vec<f64>,
    /// Status of each gyro delay.
    pub gyro_delay_status: Vec<Status>,
}

impl Calibration {
    fn block3(&self, at: Option<usize>) -> Option<Matrix3<f64>> {
        let i = at?;
        let c = &self.fisher.covariance;
        if !(0..3).all(|a| self.fisher.identifiable[i + a]) {
            return None;
        }
        Some(Matrix3::from_fn(|a, b| c[(i + a, i + b)]))
    }

    fn var1(&self, at: Option<usize>) -> Option<f64> {
        let i = at?;
        self.fisher.identifiable[i].then(|| self.fisher.covariance[(i, i)])
    }

    fn status(&self, at: Option<usize>, size: usize, requested: bool) -> Status {
        match at {
            Some(i) if (0..size).all(|a| self.fisher.identifiable[i + a]) => Status::Estimated,
            Some(_) => Status::NotIdentifiable,
            None if requested => Status::NotIdentifiable,
            None => Status::Held,
        }
    }

    /// Gains, directions and standard deviations per channel; `estimate` is what was asked
    /// for (to tell [`Status::Held`] from [`Status::NotIdentifiable`]).
    pub fn summary(&self, estimate: &Estimate) -> Summary {
        let p = &self.parameters;
        let ix = &self.index;
        let nan3 = Vec3::repeat(f64::NAN);
        let vec_part = |k: &Vec3, cov: Option<Matrix3<f64>>| -> (f64, f64, Vec3, Vec3) {
            let cov = cov.unwrap_or_else(|| Matrix3::from_element(f64::NAN));
            let (gain, d, vg, cd) = gain_direction(k, &cov);
            let dstd = Vec3::new(cd[(0, 0)].sqrt(), cd[(1, 1)].sqrt(), cd[(2, 2)].sqrt());
            (gain, vg.sqrt(), d, dstd)
        };
        let mut s = Summary {
            accel_gain: vec![],
            accel_gain_std: vec![],
            accel_direction: vec![],
            accel_direction_std: vec![],
            accel_vector_status: vec![],
            accel_bias_std: vec![],
            accel_bias_status: vec![],
            position_std: vec![],
            position_status: vec![],
            gyro_gain: vec![],
            gyro_gain_std: vec![],
            gyro_direction: vec![],
            gyro_direction_std: vec![],
            gyro_vector_status: vec![],
            gyro_bias_std: vec![],
            gyro_bias_status: vec![],
            gyro_delay_std: vec![],
            gyro_delay_status: vec![],
        };
        for j in 0..p.accel_vector.len() {
            let (g, gs, d, ds) = vec_part(&p.accel_vector[j], self.block3(ix.accel_vector[j]));
            s.accel_gain.push(g);
            s.accel_gain_std.push(gs);
            s.accel_direction.push(d);
            s.accel_direction_std.push(ds);
            s.accel_vector_status
                .push(self.status(ix.accel_vector[j], 3, estimate.accel_vector));
            s.accel_bias_std
                .push(self.var1(ix.accel_bias[j]).map_or(f64::NAN, f64::sqrt));
            s.accel_bias_status
                .push(self.status(ix.accel_bias[j], 1, true));
        }
        for q in 0..p.position.len() {
            let c = self.block3(ix.position[q]);
            s.position_std.push(c.map_or(nan3, |c| {
                Vec3::new(c[(0, 0)].sqrt(), c[(1, 1)].sqrt(), c[(2, 2)].sqrt())
            }));
            s.position_status.push(self.status(
                ix.position[q],
                3,
                estimate.position && estimate.dynamic,
            ));
        }
        for i in 0..p.gyro_vector.len() {
            let (g, gs, d, ds) = vec_part(&p.gyro_vector[i], self.block3(ix.gyro_vector[i]));
            s.gyro_gain.push(g);
            s.gyro_gain_std.push(gs);
            s.gyro_direction.push(d);
            s.gyro_direction_std.push(ds);
            s.gyro_vector_status.push(self.status(
                ix.gyro_vector[i],
                3,
                estimate.gyro_vector && estimate.dynamic,
            ));
            s.gyro_bias_std
                .push(self.var1(ix.gyro_bias[i]).map_or(f64::NAN, f64::sqrt));
            s.gyro_bias_status
                .push(self.status(ix.gyro_bias[i], 1, true));
        }
        for q in 0..p.gyro_delay.len() {
            s.gyro_delay_std
                .push(self.var1(ix.gyro_delay[q]).map_or(f64::NAN, f64::sqrt));
            s.gyro_delay_status.push(self.status(
                ix.gyro_delay[q],
                1,
                estimate.gyro_delay && estimate.dynamic,
            ));
        }
        s
    }
}

/// Unit direction and gain of a sensing vector, and their covariance from that of `k`.
///
/// `gain = |k|`, `d = k / |k|`: `var(gain) = d^T S d`, `cov(d) = P S P / |k|^2` with
/// `P = I - d d^T` (first order).
pub fn gain_direction(k: &Vec3, cov: &Matrix3<f64>) -> (f64, Vec3, f64, Matrix3<f64>) {
    let gain = k.norm();
    let d = k / gain;
    let pm = Matrix3::identity() - d * d.transpose();
    let var_gain = (d.transpose() * cov * d)[(0, 0)];
    (gain, d, var_gain, pm * cov * pm / (gain * gain))
}

/// `[f64; 3]` rows to vectors.
pub fn vectors(rows: &[[f64; 3]]) -> Vec<Vec3> {
    rows.iter().map(|r| v3(*r)).collect()
}

#[cfg(test)]
mod tests;
