//! Maximum-likelihood snapshot estimation of `(w, wdot, f)` from one sample (Gauss-Newton).
//!
//! With white Gaussian accelerometer noise (sigma_k per sensor) and optional gyros on some
//! axes, the ML estimate minimises
//!
//! ```text
//! ||W (y - A [wdot; f] - C q(w))||^2 + sum_{i in G} (g_i - w_i)^2 / sigma_g,i^2
//! ```
//!
//! (`W = diag(1/sigma_k)`, `A` the `wdot` and `f` columns of H, `C` its quadratic columns).
//! The model is linear in `(wdot, f)`, so they are eliminated exactly (variable projection):
//! with `N` an orthonormal basis of the left null space of `W A` the cost in `w` alone is
//! `||N^T W y - N^T W C q(w)||^2 + gyro terms` — the algebraic equations of Section 2 — and
//! then `[wdot; f] = pinv(W A) W (y - C q(w))` — the differential equations. Gauss-Newton on
//! the three rates uses only 6 x 6 matrices built once per layout, so a sample costs
//! `O(N)` plus a few 3 x 3 solves, without allocation.
//!
//! `q(w) = q(-w)`: without gyros the likelihood cannot tell `w` from `-w` (and, when the
//! layout sees no cross product, from other sign patterns). The estimate is the ML solution
//! closest to the caller's `prior`; [`MlEstimator::estimate_series`] carries it from sample
//! to sample.
//!
//! A gyro reading that is NaN (missing) or at or beyond [`MlOptions::gyro_range`] (saturated)
//! carries no information about its axis: that sample's likelihood leaves it out, as the
//! Cramér-Rao bound does ([`crate::crb`]).
//!
//! ```
//! use gfimu_core::layout::{GyroAxes, Sensor};
//! use gfimu_core::ml::{MlEstimator, MlOptions};
//! use gfimu_core::model::{output, variables};
//! // A triad at the origin and one at 10 cm on each axis (Edwan et al.).
//! let mut sensors = Vec::new();
//! for p in [[0.0; 3], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]] {
//!     for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
//!         sensors.push(Sensor::new(p, d).unwrap());
//!     }
//! }
//! let opts = MlOptions { gyro_range: 30.0, ..MlOptions::default() };
//! let est = MlEstimator::new(&sensors, &[0.01], GyroAxes::parse("z").unwrap(), &[0.0, 0.0, 0.01])
//!     .unwrap()
//!     .with_options(opts)
//!     .unwrap();
//! let x = variables(&[2.0, -1.0, 40.0], &[0.0; 3], &[0.0, 0.0, -9.8]);
//! let y: Vec<f64> = sensors.iter().map(|k| output(k, &x)).collect();
//! // The z gyro reads 30 rad/s (saturated): the rate comes from the accelerometers.
//! let sol = est.estimate(&y, &[0.0, 0.0, 30.0], &[1.0, 0.0, 30.0]).unwrap();
//! assert!((sol.omega[2] - 40.0).abs() < 1e-6 && sol.gyros_used.is_empty() && sol.determined);
//! ```

use alloc::vec::Vec;

use nalgebra::{DMatrix, Matrix3, SMatrix, Vector3, Vector6};

use crate::crb::{check_inputs, sigma_of};
use crate::detail;
use crate::equations::ProjectedEquations;
use crate::error::{Error, Result};
use crate::estimators::Prior;
use crate::interrupt::{self, CHECK_EVERY, KeepGoing};
use crate::layout::{GyroAxes, Sensor};
use crate::model::{VariableSet, omega_from_quadratic, quadratic_terms};
use crate::timing::{SampleAges, centripetal_rate_of_change};

type Matrix6 = SMatrix<f64, 6, 6>;

/// Largest number of Gauss-Newton iterations per start.
pub const MAX_ITERATIONS: u32 = 100;

/// Relative step size at which the iteration has converged.
pub const STEP_TOL: f64 = 1e-12;

/// Eigenvalues of the projected `fdot` normal matrix below this share of its unprojected
/// trace are directions the rigid-body columns explain as well; they are left out.
pub const AGED_RANK_TOL: f64 = 1e-10;

/// Settings of the ML search and of the gyros.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MlOptions {
    /// Largest number of Gauss-Newton iterations per start (at least 1).
    pub max_iterations: u32,
    /// Convergence: a step `|dw| <= step_tol (1 + |w|)` (positive).
    pub step_tol: f64,
    /// Gyro range (rad/s): a reading with `|g| >= gyro_range` is saturated and not used
    /// (positive; infinite for gyros that never saturate).
    pub gyro_range: f64,
}

impl Default for MlOptions {
    fn default() -> Self {
        MlOptions {
            max_iterations: MAX_ITERATIONS,
            step_tol: STEP_TOL,
            gyro_range: f64::INFINITY,
        }
    }
}

impl MlOptions {
    /// # Errors
    /// [`Error::OutOfRange`] naming the field that is out of range.
    pub fn validate(&self) -> Result<()> {
        if self.max_iterations == 0 {
            return Err(Error::OutOfRange {
                argument: "max_iterations",
                requirement: "at least 1",
                value: 0.0,
            });
        }
        if !(self.step_tol.is_finite() && self.step_tol > 0.0) {
            return Err(Error::OutOfRange {
                argument: "tol",
                requirement: "positive and finite",
                value: self.step_tol,
            });
        }
        if self.gyro_range.is_nan() || self.gyro_range <= 0.0 {
            return Err(Error::OutOfRange {
                argument: "gyro_range",
                requirement: "positive (rad/s; infinite for no saturation)",
                value: self.gyro_range,
            });
        }
        Ok(())
    }
}

/// One ML estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MlSolution {
    /// Angular rate (rad/s).
    pub omega: [f64; 3],
    /// Angular acceleration (rad/s^2); minimum-norm where the layout does not determine it.
    pub omega_dot: [f64; 3],
    /// Specific force at the origin (m/s^2); minimum-norm where not determined.
    pub f: [f64; 3],
    /// Rate of change of the specific force (m/s^3), fitted with sample ages
    /// ([`MlEstimator::estimate_with_ages`]); zero without them or with every age equal.
    pub f_dot: [f64; 3],
    /// Whether Gauss-Newton met its step tolerance.
    pub converged: bool,
    /// Iterations used (both starts together).
    pub iterations: u32,
    /// The gyro axes whose readings were used (not missing, not saturated).
    pub gyros_used: GyroAxes,
    /// Whether the accelerometers and the gyros used determine every rate axis; when `false`
    /// (a gyro-reduced layout whose gyro was saturated or missing) an undetermined axis
    /// stays near the prior.
    pub determined: bool,
}

impl MlSolution {
    /// A solution of zeros, for output buffers.
    pub const ZERO: MlSolution = MlSolution {
        omega: [0.0; 3],
        omega_dot: [0.0; 3],
        f: [0.0; 3],
        f_dot: [0.0; 3],
        converged: false,
        iterations: 0,
        gyros_used: GyroAxes::NONE,
        determined: false,
    };
}

/// A layout's ML estimator: every layout-dependent matrix, built once.
#[derive(Debug, Clone)]
pub struct MlEstimator {
    n: usize,
    gyro: GyroAxes,
    /// 1 / sigma_g^2 per axis (0 for axes without a gyro).
    gyro_weight: [f64; 3],
    /// Per-sensor whitening 1/sigma_k.
    whitening: Vec<f64>,
    /// `C_w^T N N^T` (6 x N): `b = B (W y)`.
    b: DMatrix<f64>,
    /// `C_w^T N N^T C_w` (6 x 6).
    g: Matrix6,
    /// Moore-Penrose inverse of `g`, for the algebraic starting point.
    g_pinv: Matrix6,
    /// `pinv(W A)` (6 x N) and `pinv(W A) W C` (6 x 6).
    p: DMatrix<f64>,
    pc: Matrix6,
    /// The rows of `W A` (N): the `wdot` and `f` columns of each sensor, whitened.
    a_rows: Vec<[f64; 6]>,
    /// Each sensor's position (m) and direction, for the centripetal term's rate of change.
    geometry: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// Sign patterns `s` with `q(s * w) = q(w)` on every column the layout sees (a gyro
    /// that reads rules out the patterns that flip its axis).
    symmetries: Vec<[f64; 3]>,
    cross_known: bool,
    /// Whether the rates are determined with the gyros of each subset (by bit mask) reading.
    determined: [bool; 8],
    options: MlOptions,
}

/// Jacobian of `q(w)` with respect to `w` (6 x 3).
#[inline]
fn dq_dw(w: &Vector3<f64>) -> SMatrix<f64, 6, 3> {
    crate::model::quadratic_jacobian(&[w.x, w.y, w.z])
}

impl MlEstimator {
    /// The estimator of `sensors` with accelerometer noise `accel_sigma` (m/s^2; one value or one
    /// per sensor) and gyros on `gyro` with noise `gyro_sigma[i]` (rad/s) on axis `i`.
    ///
    /// # Errors
    /// As [`crate::crb::cramer_rao_bound`] for the arguments, and [`Error::RankDeficient`] when
    /// the algebraic equations and gyros cannot determine all three rates at a generic rate
    /// (the likelihood would be flat along some axis).
    pub fn new(
        sensors: &[Sensor],
        accel_sigma: &[f64],
        gyro: GyroAxes,
        gyro_sigma: &[f64; 3],
    ) -> Result<Self> {
        let n = sensors.len();
        check_inputs(n, &[0.0; 3], accel_sigma, gyro, gyro_sigma)?;
        let sig: Vec<f64> = (0..n).map(|k| sigma_of(accel_sigma, k)).collect();
        let eq = ProjectedEquations::new(sensors, VariableSet::LINEAR, Some(&sig))?;
        // C^T N N^T = (P C)^T, P = N N^T the projector onto the left null space of A.
        let b = eq.projected.transpose();
        let gd = &b * &eq.c;
        let g = Matrix6::from_fn(|i, j| 0.5 * (gd[(i, j)] + gd[(j, i)]));
        let pcd = &eq.a_pinv * &eq.c;
        let pc = Matrix6::from_fn(|i, j| pcd[(i, j)]);
        let mut gyro_weight = [0.0; 3];
        for (i, gw) in gyro_weight.iter_mut().enumerate() {
            if gyro.contains_index(i) {
                *gw = 1.0 / (gyro_sigma[i] * gyro_sigma[i]);
            }
        }
        // Pseudo-inverse of g from its eigen-decomposition.
        let eig = nalgebra::linalg::SymmetricEigen::new(g);
        let lmax = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
        let tol = 64.0 * f64::EPSILON * lmax;
        let mut g_pinv = Matrix6::zeros();
        for k in 0..6 {
            let l = eig.eigenvalues[k];
            if l > tol && lmax > 0.0 {
                let v = eig.eigenvectors.column(k);
                g_pinv += v * v.transpose() / l;
            }
        }
        let determined: [bool; 8] = core::array::from_fn(|bits| {
            let used = GyroAxes::from_bits(bits as u8 & gyro.bits());
            rate_rank(&g, &gyro_weight, used) == 3
        });
        let rank = rate_rank(&g, &gyro_weight, gyro);
        if rank < 3 {
            return Err(Error::RankDeficient {
                what: "maximum-likelihood estimation of omega",
                rank,
                expected: 3,
                advice: "the algebraic equations (and gyros) leave a rate axis undetermined; add accelerometers with a centripetal component or a gyro (gfimu.analyze says which axis)",
            });
        }
        let cross = eq.cross_seen();
        let symmetries = crate::ambiguity::sign_patterns(cross);
        let a_rows = (0..n)
            .map(|k| core::array::from_fn(|i| eq.a[(k, i)]))
            .collect();
        let geometry = sensors
            .iter()
            .map(|k| (*k.position(), *k.direction()))
            .collect();
        Ok(MlEstimator {
            n,
            gyro,
            gyro_weight,
            whitening: eq.whitening.clone(),
            b,
            g,
            g_pinv,
            p: eq.a_pinv.clone(),
            pc,
            a_rows,
            geometry,
            symmetries,
            cross_known: cross.iter().all(|&c| c),
            determined,
            options: MlOptions::default(),
        })
    }

    /// The estimator with `options` instead of the defaults.
    ///
    /// # Errors
    /// As [`MlOptions::validate`].
    pub fn with_options(mut self, options: MlOptions) -> Result<Self> {
        options.validate()?;
        self.options = options;
        Ok(self)
    }

    /// The options in use.
    pub fn options(&self) -> &MlOptions {
        &self.options
    }

    /// Number of sensors.
    pub fn n_sensors(&self) -> usize {
        self.n
    }

    /// The gyro axes of the estimator.
    pub fn gyro_axes(&self) -> GyroAxes {
        self.gyro
    }

    /// Cost (up to a constant) at `w`, with gyro weights `gw` (0 on an axis not used).
    #[inline]
    fn cost(
        g: &Matrix6,
        w: &Vector3<f64>,
        bvec: &Vector6<f64>,
        gyro: &[f64; 3],
        gw: &[f64; 3],
    ) -> f64 {
        let q = Vector6::from(quadratic_terms(&[w.x, w.y, w.z]));
        let mut c = q.dot(&(g * q)) - 2.0 * q.dot(bvec);
        for i in 0..3 {
            if gw[i] > 0.0 {
                c += gw[i] * (gyro[i] - w[i]) * (gyro[i] - w[i]);
            }
        }
        c
    }

    /// Gauss-Newton with step halving from `start` on the cost with the matrix `g` (`G`, or
    /// its aged form); returns the rate, cost, converged, iterations.
    fn gauss_newton(
        &self,
        g: &Matrix6,
        start: Vector3<f64>,
        bvec: &Vector6<f64>,
        gyro: &[f64; 3],
        gw: &[f64; 3],
    ) -> (Vector3<f64>, f64, bool, u32) {
        let mut w = start;
        let mut c = Self::cost(g, &w, bvec, gyro, gw);
        for it in 1..=self.options.max_iterations {
            let q = Vector6::from(quadratic_terms(&[w.x, w.y, w.z]));
            let jq = dq_dw(&w);
            let mut m: Matrix3<f64> = jq.transpose() * g * jq;
            let mut rhs: Vector3<f64> = jq.transpose() * (bvec - g * q);
            for i in 0..3 {
                if gw[i] > 0.0 {
                    m[(i, i)] += gw[i];
                    rhs[i] += gw[i] * (gyro[i] - w[i]);
                }
            }
            // A tiny Levenberg term keeps the solve defined where the Jacobian is singular.
            let damp = 1e-14 * m.trace().abs() + f64::MIN_POSITIVE;
            for i in 0..3 {
                m[(i, i)] += damp;
            }
            let Some(step) = m.cholesky().map(|ch| ch.solve(&rhs)) else {
                return (w, c, false, it);
            };
            let mut alpha = 1.0;
            let mut accepted = false;
            for _ in 0..30 {
                let cand = w + step * alpha;
                let cc = Self::cost(g, &cand, bvec, gyro, gw);
                if cc <= c {
                    w = cand;
                    c = cc;
                    accepted = true;
                    break;
                }
                alpha *= 0.5;
            }
            let size = (step * alpha).norm();
            if !accepted || size <= self.options.step_tol * (1.0 + w.norm()) {
                return (w, c, true, it);
            }
        }
        (w, c, false, self.options.max_iterations)
    }

    /// The ML estimate from accelerometer outputs `y` (m/s^2, one per sensor), gyro outputs
    /// `gyro[i]` (rad/s, read for gyro axes only; NaN or saturated: not used) and `prior`
    /// (rad/s), which starts the search and picks among equally likely sign patterns.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for a wrong `y` length, [`Error::NotFinite`] for a non-finite
    /// `y` or `prior`, or an infinite gyro reading.
    pub fn estimate(&self, y: &[f64], gyro: &[f64; 3], prior: &[f64; 3]) -> Result<MlSolution> {
        self.check_sample(y, gyro, prior)?;
        Ok(self.solve(y, None, gyro, prior))
    }

    /// The ML estimate of a sample whose accelerometers were sampled `ages` (s, one record of
    /// [`SampleAges`]: per sensor, or per clock with the clock of each sensor) before the record
    /// time; otherwise as [`MlEstimator::estimate`]. The estimate is of the record time.
    ///
    /// A sensor sampled `a` earlier reads, to first order (Eqs. (1)-(2) differentiated),
    ///
    /// ```text
    /// y_k(t - a_k) = y_k(t) - a_k d_k . (fdot + d/dt[(Wdot + W^2) r_k])
    /// ```
    ///
    /// `fdot` (the rate of change of the specific force, m/s^3) is three more linear unknowns,
    /// eliminated with `wdot` and `f`; the centripetal term's rate of change
    /// ([`crate::timing::centripetal_rate_of_change`]) is taken at a first estimate of
    /// `(w, wdot)` and moved to the record time as [`crate::timing::ClockData::at_record_time`]
    /// does, then the sample is solved again from that estimate. The tangential term's rate of
    /// change, `a_k d_k . (wddot x r_k)`, and the second order are left out. `fdot` is told
    /// from `f` by the spread of the ages: with every age equal it is not determined
    /// ([`MlSolution::f_dot`] is then zero) and the estimate is of the rate at `t - a`
    /// corrected only by the centripetal term. With every age zero the result is
    /// [`MlEstimator::estimate`]'s, bit for bit. [`MlSolution::determined`] is the layout's
    /// (ages that are an affine function of the positions make `fdot` stand in for part of
    /// the rate's equations; the estimate is then less determined than it says).
    ///
    /// # Errors
    /// As [`MlEstimator::estimate`]; as [`SampleAges::check`] for `ages` (the argument named).
    ///
    /// # Example
    /// ```
    /// use gfimu_core::layout::GyroAxes;
    /// use gfimu_core::ml::MlEstimator;
    /// use gfimu_core::timing::SampleAges;
    /// let sensors = gfimu_core::presets::EDWAN2011.sensors(0.1)?;
    /// let est = MlEstimator::new(&sensors, &[0.01], GyroAxes::NONE, &[0.0; 3])?;
    /// // Four triads, one clock each; the ages (s) of the four clocks.
    /// let clock: Vec<usize> = (0..12).map(|k| k / 3).collect();
    /// let ages = SampleAges::PerClock { ages: &[0.1e-3, 0.4e-3, 0.7e-3, 0.9e-3], clock: &clock };
    /// let y = vec![0.0; 12];
    /// let sol = est.estimate_with_ages(&y, ages, &[0.0; 3], &[0.0, 0.0, 1.0])?;
    /// assert!(sol.omega.iter().all(|w| w.abs() < 1e-9));
    /// # Ok::<(), gfimu_core::Error>(())
    /// ```
    pub fn estimate_with_ages(
        &self,
        y: &[f64],
        ages: SampleAges<'_>,
        gyro: &[f64; 3],
        prior: &[f64; 3],
    ) -> Result<MlSolution> {
        self.check_sample(y, gyro, prior)?;
        ages.check(1, self.n)?;
        Ok(self.solve(y, Some(ages), gyro, prior))
    }

    fn check_sample(&self, y: &[f64], gyro: &[f64; 3], prior: &[f64; 3]) -> Result<()> {
        if y.len() != self.n {
            return Err(Error::ShapeMismatch {
                argument: "y (one value per sensor)",
                expected: self.n,
                got: y.len(),
            });
        }
        if let Some((k, v)) = y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NotFinite {
                argument: "y",
                detail: detail!("sensor {k}: {v}"),
            });
        }
        for (i, x) in prior.iter().enumerate() {
            if !x.is_finite() {
                return Err(Error::NotFinite {
                    argument: "omega_prior",
                    detail: detail!("component {i}: {x}"),
                });
            }
        }
        for (i, x) in gyro.iter().enumerate() {
            if self.gyro.contains_index(i) && x.is_infinite() {
                return Err(Error::NotFinite {
                    argument: "gyro",
                    detail: detail!("component {i}: {x} (NaN marks a missing reading)"),
                });
            }
        }
        Ok(())
    }

    /// `b = C^T P W y` and `pinv(W A) W y` of the outputs `y` moved by `shift(k)` (m/s^2).
    #[inline]
    fn projections(&self, y: &[f64], shift: impl Fn(usize) -> f64) -> (Vector6<f64>, Vector6<f64>) {
        let mut bvec = Vector6::zeros();
        let mut lin = Vector6::zeros();
        for (k, (&yk, &wk)) in y.iter().zip(&self.whitening).enumerate() {
            let yw = (yk + shift(k)) * wk;
            for i in 0..6 {
                bvec[i] += self.b[(i, k)] * yw;
                lin[i] += self.p[(i, k)] * yw;
            }
        }
        (bvec, lin)
    }

    /// The sample's ML estimate (inputs checked).
    fn solve(
        &self,
        y: &[f64],
        ages: Option<SampleAges<'_>>,
        gyro: &[f64; 3],
        prior: &[f64; 3],
    ) -> MlSolution {
        let used = self.gyro.reading(gyro, self.options.gyro_range);
        let gw: [f64; 3] = core::array::from_fn(|i| {
            if used.contains_index(i) {
                self.gyro_weight[i]
            } else {
                0.0
            }
        });
        let aged = ages.and_then(|a| AgedSystem::new(self, a));
        let Some((aged, ages)) = aged.zip(ages) else {
            let (bvec, lin) = self.projections(y, |_| 0.0);
            let (best, converged, iterations) =
                self.search(&self.g, &bvec, gyro, &gw, used, prior, None);
            let q = Vector6::from(quadratic_terms(&[best.x, best.y, best.z]));
            let x = lin - self.pc * q;
            return MlSolution {
                omega: best.into(),
                omega_dot: [x[0], x[1], x[2]],
                f: [x[3], x[4], x[5]],
                f_dot: [0.0; 3],
                converged,
                iterations,
                gyros_used: used,
                determined: self.determined[used.bits() as usize],
            };
        };
        // Pass 1: fdot eliminated, the centripetal term's rate of change left out.
        let (bvec, lin) = self.projections(y, |_| 0.0);
        let (b1, ey1) = aged.right_side(self, ages, (&bvec, &lin), y, |_| 0.0);
        let (w1, _, it1) = self.search(&aged.g, &b1, gyro, &gw, used, prior, None);
        let (wdot1, _, _) = aged.linear(self, &lin, &ey1, &w1);
        // Pass 2: the outputs moved by a_k d_k . d/dt(W^2 r_k) at the first estimate.
        let shift = |k: usize| {
            let (r, d) = &self.geometry[k];
            ages.channel(k) * centripetal_rate_of_change(r, d, &w1, &wdot1)
        };
        let (bvec, lin) = self.projections(y, shift);
        let (b2, ey2) = aged.right_side(self, ages, (&bvec, &lin), y, shift);
        let (best, converged, it2) = self.search(&aged.g, &b2, gyro, &gw, used, prior, Some(w1));
        let (wdot, f, f_dot) = aged.linear(self, &lin, &ey2, &best);
        MlSolution {
            omega: best.into(),
            omega_dot: wdot.into(),
            f: f.into(),
            f_dot: f_dot.into(),
            converged,
            iterations: it1 + it2,
            gyros_used: used,
            determined: self.determined[used.bits() as usize],
        }
    }

    /// Gauss-Newton on the cost with `g` and `bvec` from the prior (gyro axes from the gyros)
    /// and from the algebraic solution, or from `start` alone when given; the best of them
    /// with, among equally likely sign patterns, the one closest to the prior. Returns the
    /// rate, converged and iterations.
    #[allow(clippy::too_many_arguments)]
    fn search(
        &self,
        g: &Matrix6,
        bvec: &Vector6<f64>,
        gyro: &[f64; 3],
        gw: &[f64; 3],
        used: GyroAxes,
        prior: &[f64; 3],
        start: Option<Vector3<f64>>,
    ) -> (Vector3<f64>, bool, u32) {
        let (w, converged, iterations) = if let Some(s) = start {
            let (w, _, ok, it) = self.gauss_newton(g, s, bvec, gyro, gw);
            (w, ok, it)
        } else {
            // Start 1: the prior (gyro axes from the gyros). Start 2: the algebraic solution
            // (of `G`, the estimator's; a starting point for the aged cost too).
            let mut p = Vector3::from(*prior);
            for i in 0..3 {
                if used.contains_index(i) {
                    p[i] = gyro[i];
                }
            }
            let q0 = self.g_pinv * bvec;
            let q0a: [f64; 6] = core::array::from_fn(|i| q0[i]);
            let mut w0 = Vector3::from(omega_from_quadratic(&q0a, self.cross_known, &p.into()));
            for i in 0..3 {
                if used.contains_index(i) {
                    w0[i] = gyro[i];
                }
            }
            let (wa, ca, oka, ia) = self.gauss_newton(g, p, bvec, gyro, gw);
            let (wb, cb, okb, ib) = self.gauss_newton(g, w0, bvec, gyro, gw);
            let (w, converged) = if cb < ca { (wb, okb) } else { (wa, oka) };
            (w, converged, ia + ib)
        };
        // Among equally likely sign patterns, the one closest to the prior.
        let mut best = w;
        let mut best_agree = f64::NEG_INFINITY;
        for s in &self.symmetries {
            if (0..3).any(|i| used.contains_index(i) && s[i] < 0.0) {
                continue;
            }
            let cand = Vector3::new(s[0] * w.x, s[1] * w.y, s[2] * w.z);
            let agree = cand.dot(&Vector3::from(*prior));
            if agree > best_agree {
                best_agree = agree;
                best = cand;
            }
        }
        (best, converged, iterations)
    }

    /// The ML estimates of `out.len()` samples: `y` holds them row by row (`N` values each),
    /// `gyro` three values per sample (ignored without gyros; may then be empty), and `prior`
    /// either one rate per sample ([`Prior::PerSample`]) or the first sample's, each later
    /// sample then taking the previous estimate ([`Prior::Tracking`], which carries the sign of
    /// a gyro-free array through the motion). Calls `keep_going` every
    /// [`crate::interrupt::CHECK_EVERY`] samples. Allocates nothing.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for inconsistent lengths; as [`MlEstimator::estimate`], with
    /// the sample's row in the message; [`Error::Interrupted`].
    pub fn estimate_series(
        &self,
        y: &[f64],
        gyro: &[f64],
        prior: Prior<'_>,
        out: &mut [MlSolution],
        keep_going: KeepGoing<'_>,
    ) -> Result<()> {
        self.series(y, None, gyro, prior, out, keep_going)
    }

    /// [`MlEstimator::estimate_series`] with the sample ages of every sample: `ages` holds
    /// `out.len()` records ([`SampleAges`], `(n, N)` per sensor or `(n, K)` per clock, s);
    /// each sample as [`MlEstimator::estimate_with_ages`]. Allocates nothing.
    ///
    /// # Errors
    /// As [`MlEstimator::estimate_series`]; as [`SampleAges::check`] for `ages`.
    pub fn estimate_series_with_ages(
        &self,
        y: &[f64],
        ages: SampleAges<'_>,
        gyro: &[f64],
        prior: Prior<'_>,
        out: &mut [MlSolution],
        keep_going: KeepGoing<'_>,
    ) -> Result<()> {
        self.series(y, Some(ages), gyro, prior, out, keep_going)
    }

    fn series(
        &self,
        y: &[f64],
        ages: Option<SampleAges<'_>>,
        gyro: &[f64],
        prior: Prior<'_>,
        out: &mut [MlSolution],
        keep_going: KeepGoing<'_>,
    ) -> Result<()> {
        let n = out.len();
        let gyro_width = if self.gyro.is_empty() && gyro.is_empty() {
            0
        } else {
            3
        };
        let prior_len = match prior {
            Prior::PerSample(p) => p.len(),
            Prior::Tracking(_) => 3 * n,
        };
        crate::error::check_rows(
            n,
            &[
                ("y (samples x sensors)", y.len(), self.n),
                ("gyro (3 per sample)", gyro.len(), gyro_width),
                ("omega_prior (n, 3)", prior_len, 3),
            ],
        )?;
        if let Some(a) = ages {
            a.check(n, self.n)?;
        }
        let age_width = ages.map_or(0, |a| a.width(n, self.n));
        let mut last = match prior {
            Prior::Tracking(p) => p,
            Prior::PerSample(_) => [0.0; 3],
        };
        for i in 0..n {
            if i % CHECK_EVERY == 0 && i > 0 {
                interrupt::check(keep_going)?;
            }
            let p: [f64; 3] = match prior {
                Prior::Tracking(_) => last,
                Prior::PerSample(p) => core::array::from_fn(|a| p[3 * i + a]),
            };
            let g: [f64; 3] = if gyro.is_empty() {
                [f64::NAN; 3]
            } else {
                core::array::from_fn(|a| gyro[3 * i + a])
            };
            let yi = &y[i * self.n..(i + 1) * self.n];
            self.check_sample(yi, &g, &p).map_err(|e| e.at("row", i))?;
            let sol = self.solve(yi, ages.map(|a| a.record(i, age_width)), &g, &p);
            last = sol.omega;
            out[i] = sol;
        }
        Ok(())
    }
}

/// The part of one sample's aged model that depends on the ages alone: the `fdot` columns
/// `E = W diag(beta) D` (`beta_k = (a_k - mean a) / scale`, so that `f` absorbs the mean age),
/// projected onto the left null space of `W A` (`P = I - W A pinv(W A)`), and the cost matrix
/// with them eliminated (nested variable projection):
///
/// ```text
/// E_h = E^T P E,   B_E = C^T P E,   G_a = G - B_E pinv(E_h) B_E^T
/// ```
struct AgedSystem {
    /// `G_a` (6 x 6).
    g: Matrix6,
    /// `B_E` (6 x 3).
    be: SMatrix<f64, 6, 3>,
    /// `pinv(W A) E` (6 x 3).
    pe: SMatrix<f64, 6, 3>,
    /// `A^T E`, rows of `W A` against `E` (6 x 3).
    ae: SMatrix<f64, 6, 3>,
    /// `pinv(E_h)` (3 x 3).
    eh_pinv: Matrix3<f64>,
    /// Mean age and the scale of `beta` (s).
    mean: f64,
    scale: f64,
}

impl AgedSystem {
    /// `None` when every age is equal (the `fdot` columns are then `f`'s) and zero (nothing
    /// to move).
    fn new(est: &MlEstimator, ages: SampleAges<'_>) -> Option<Self> {
        let n = est.n;
        let mean = (0..n).map(|k| ages.channel(k)).sum::<f64>() / n as f64;
        let scale = (0..n)
            .map(|k| (ages.channel(k) - mean).abs())
            .fold(0.0, f64::max);
        if scale == 0.0 && mean == 0.0 {
            return None;
        }
        let mut ee = Matrix3::zeros();
        let mut ae = SMatrix::<f64, 6, 3>::zeros();
        let mut pe = SMatrix::<f64, 6, 3>::zeros();
        let mut be = SMatrix::<f64, 6, 3>::zeros();
        if scale > 0.0 {
            for k in 0..n {
                let e = est.geometry[k].1 * (est.whitening[k] * (ages.channel(k) - mean) / scale);
                ee += e * e.transpose();
                for i in 0..6 {
                    for j in 0..3 {
                        ae[(i, j)] += est.a_rows[k][i] * e[j];
                        pe[(i, j)] += est.p[(i, k)] * e[j];
                        be[(i, j)] += est.b[(i, k)] * e[j];
                    }
                }
            }
        }
        let eh = ee - ae.transpose() * pe;
        let eh = (eh + eh.transpose()) * 0.5;
        let eig = nalgebra::linalg::SymmetricEigen::new(eh);
        // fdot directions that the rigid-body columns explain as well are left out.
        let tol = AGED_RANK_TOL * ee.trace();
        let mut eh_pinv = Matrix3::zeros();
        for k in 0..3 {
            let l = eig.eigenvalues[k];
            if l > tol && l > 0.0 {
                let v = eig.eigenvectors.column(k);
                eh_pinv += v * v.transpose() / l;
            }
        }
        let ga = est.g - be * eh_pinv * be.transpose();
        Some(AgedSystem {
            g: (ga + ga.transpose()) * 0.5,
            be,
            pe,
            ae,
            eh_pinv,
            mean,
            scale,
        })
    }

    /// The aged cost's right side `C^T P' W y' = b - B_E pinv(E_h) E^T P W y'` and
    /// `E^T P W y'` for the outputs `y` moved by `shift(k)` (`y'`), from `b` and
    /// `lin = pinv(W A) W y'`.
    fn right_side(
        &self,
        est: &MlEstimator,
        ages: SampleAges<'_>,
        (bvec, lin): (&Vector6<f64>, &Vector6<f64>),
        y: &[f64],
        shift: impl Fn(usize) -> f64,
    ) -> (Vector6<f64>, Vector3<f64>) {
        let mut ey = Vector3::zeros();
        if self.scale > 0.0 {
            for (k, (&yk, &wk)) in y.iter().zip(&est.whitening).enumerate() {
                let beta = (ages.channel(k) - self.mean) / self.scale;
                ey += est.geometry[k].1 * (wk * wk * beta * (yk + shift(k)));
            }
        }
        let ey = ey - self.ae.transpose() * lin;
        (bvec - self.be * (self.eh_pinv * ey), ey)
    }

    /// `(wdot, f, fdot)` at the rate `w` (rad/s^2, m/s^2, m/s^3), from `lin` and `E^T P W y'`
    /// of [`AgedSystem::right_side`]: `phi = pinv(E_h) (E^T P W y' - B_E^T q(w))`,
    /// `[wdot; f'] = lin - pinv(W A) W C q(w) - pinv(W A) E phi`, `fdot = -phi / scale`,
    /// `f = f' + mean(a) fdot`.
    fn linear(
        &self,
        est: &MlEstimator,
        lin: &Vector6<f64>,
        ey: &Vector3<f64>,
        w: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let q = Vector6::from(quadratic_terms(&[w.x, w.y, w.z]));
        let phi = self.eh_pinv * (ey - self.be.transpose() * q);
        let x = lin - est.pc * q - self.pe * phi;
        let f_dot = if self.scale > 0.0 {
            -phi / self.scale
        } else {
            Vector3::zeros()
        };
        let f = Vector3::new(x[3], x[4], x[5]) + f_dot * self.mean;
        (Vector3::new(x[0], x[1], x[2]), f, f_dot)
    }
}

/// Rank of the Gauss-Newton normal matrix of `w` (`Q^T G Q` plus the weights of the gyros
/// `used`) at a few generic rates: 3 when the rates are locally identifiable.
fn rate_rank(g: &Matrix6, gyro_weight: &[f64; 3], used: GyroAxes) -> usize {
    let probes = [
        Vector3::new(0.8147, -0.9058, 0.1270),
        Vector3::new(-0.3162, 0.9134, 0.6324),
        Vector3::new(0.0975, 0.2785, -0.5469),
    ];
    let mut rank = 0;
    for w in probes {
        let q = dq_dw(&w);
        let mut m: Matrix3<f64> = q.transpose() * g * q;
        for i in 0..3 {
            if used.contains_index(i) {
                m[(i, i)] += gyro_weight[i];
            }
        }
        let sv = m.symmetric_eigenvalues();
        let smax = sv.iter().copied().fold(0.0, f64::max);
        let r = sv
            .iter()
            .filter(|&&v| smax > 0.0 && v > 1e-10 * smax)
            .count();
        rank = rank.max(r);
    }
    rank
}

#[cfg(test)]
#[path = "ml/age_tests.rs"]
#[allow(clippy::needless_range_loop)]
mod age_tests;

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::model::{output, variables};

    fn edwan(l: f64) -> Vec<Sensor> {
        crate::presets::EDWAN2011.sensors(l).unwrap()
    }

    #[test]
    fn noise_free_samples_are_recovered_exactly() {
        let s = edwan(0.1);
        let est = MlEstimator::new(&s, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap();
        for (w, wd, f) in [
            ([3.0, -1.0, 0.5], [0.2, 0.3, -0.1], [0.0, 0.1, -9.8]),
            ([0.0, 0.0, 20.0], [1.0, 0.0, 0.0], [1.0, 2.0, 3.0]),
        ] {
            let x = variables(&w, &wd, &f);
            let y: Vec<f64> = s.iter().map(|k| output(k, &x)).collect();
            let prior = [w[0] + 0.3, w[1] - 0.2, w[2] + 0.1];
            let sol = est.estimate(&y, &[0.0; 3], &prior).unwrap();
            assert!(sol.converged);
            for i in 0..3 {
                assert!(
                    (sol.omega[i] - w[i]).abs() < 1e-7,
                    "{:?} vs {:?}",
                    sol.omega,
                    w
                );
                assert!((sol.omega_dot[i] - wd[i]).abs() < 1e-6);
                assert!((sol.f[i] - f[i]).abs() < 1e-8);
            }
            // The sign comes from the prior.
            let neg = est
                .estimate(&y, &[0.0; 3], &[-prior[0], -prior[1], -prior[2]])
                .unwrap();
            for i in 0..3 {
                assert!((neg.omega[i] + w[i]).abs() < 1e-7);
            }
        }
    }

    #[test]
    fn layouts_without_algebraic_equations_are_refused() {
        let s = crate::presets::TANGENTIAL3.sensors(0.1).unwrap();
        let e = MlEstimator::new(&s, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap_err();
        assert!(matches!(e, Error::RankDeficient { .. }), "{e}");
        // With gyros on every axis it is fine.
        assert!(MlEstimator::new(&s, &[0.01], GyroAxes::parse("xyz").unwrap(), &[0.01; 3]).is_ok());
    }

    #[test]
    fn bad_samples_are_named() {
        let s = edwan(0.1);
        let est = MlEstimator::new(&s, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap();
        let mut y = vec![0.0; 12];
        y[4] = f64::NAN;
        let e = est.estimate(&y, &[0.0; 3], &[1.0, 0.0, 0.0]).unwrap_err();
        assert!(e.to_string().contains("sensor 4"), "{e}");
        assert!(est.estimate(&y[..5], &[0.0; 3], &[1.0, 0.0, 0.0]).is_err());
        let e = est
            .estimate(&[0.0; 12], &[0.0; 3], &[f64::NAN, 0.0, 0.0])
            .unwrap_err();
        assert!(e.to_string().contains("omega_prior"), "{e}");
    }

    fn sample(
        s: &[Sensor],
        w: [f64; 3],
        wd: [f64; 3],
        f: [f64; 3],
        noise: f64,
        seed: u64,
    ) -> Vec<f64> {
        let x = variables(&w, &wd, &f);
        let mut state = seed;
        s.iter()
            .map(|k| {
                // A small deterministic perturbation (SplitMix64-like), so the ML is not exact.
                state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
                let u = ((state >> 11) as f64) / ((1u64 << 53) as f64) - 0.5;
                output(k, &x) + noise * u
            })
            .collect()
    }

    #[test]
    fn a_missing_or_saturated_gyro_is_the_estimator_without_it() {
        let s = edwan(0.1);
        let z = GyroAxes::parse("z").unwrap();
        let with = MlEstimator::new(&s, &[0.01], z, &[0.0, 0.0, 0.02])
            .unwrap()
            .with_options(MlOptions {
                gyro_range: 30.0,
                ..MlOptions::default()
            })
            .unwrap();
        let without = MlEstimator::new(&s, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap();
        let w = [3.0, -2.0, 35.0];
        let y = sample(&s, w, [1.0, 2.0, -3.0], [0.1, 0.2, -9.8], 0.05, 7);
        let prior = [2.5, -1.5, 33.0];
        let reference = without.estimate(&y, &[0.0; 3], &prior).unwrap();
        for reading in [f64::NAN, 30.0, -31.0] {
            let sol = with.estimate(&y, &[0.0, 0.0, reading], &prior).unwrap();
            assert!(sol.gyros_used.is_empty() && sol.determined);
            assert_eq!(sol.omega, reference.omega);
            assert_eq!(sol.omega_dot, reference.omega_dot);
        }
        // Below the range the gyro reads, and pulls the z rate towards it.
        let sol = with.estimate(&y, &[0.0, 0.0, 29.0], &prior).unwrap();
        assert_eq!(sol.gyros_used, z);
        assert!((sol.omega[2] - 29.0).abs() < (reference.omega[2] - 29.0).abs());
        // An infinite reading is an error, not a missing one.
        let e = with
            .estimate(&y, &[0.0, 0.0, f64::INFINITY], &prior)
            .unwrap_err();
        assert!(e.to_string().contains("gyro"), "{e}");
    }

    #[test]
    fn a_gyro_reduced_layout_without_its_gyro_is_flagged_undetermined() {
        // Six accelerometers with no algebraic equation: the gyros supply the rate.
        let mut s = edwan(0.1)[..3].to_vec();
        for (p, d) in [
            ([0.1, 0.0, 0.0], [0.0, 1.0, 0.0]),
            ([0.0, 0.1, 0.0], [0.0, 0.0, 1.0]),
            ([0.0, 0.0, 0.1], [1.0, 0.0, 0.0]),
        ] {
            s.push(Sensor::new(p, d).unwrap());
        }
        let xyz = GyroAxes::parse("xyz").unwrap();
        let est = MlEstimator::new(&s, &[0.01], xyz, &[0.01; 3]).unwrap();
        let y = sample(&s, [1.0, 2.0, 3.0], [0.0; 3], [0.0, 0.0, -9.8], 0.0, 1);
        let read = est.estimate(&y, &[1.0, 2.0, 3.0], &[0.0; 3]).unwrap();
        assert!(read.determined && read.gyros_used == xyz);
        assert!((0..3).all(|a| (read.omega[a] - [1.0, 2.0, 3.0][a]).abs() < 1e-9));
        let lost = est.estimate(&y, &[f64::NAN; 3], &[1.0, 2.0, 3.0]).unwrap();
        assert!(!lost.determined && lost.gyros_used.is_empty());
        let one_lost = est
            .estimate(&y, &[1.0, f64::NAN, 3.0], &[1.0, 2.0, 3.0])
            .unwrap();
        assert_eq!(one_lost.gyros_used, GyroAxes::parse("xz").unwrap());
    }

    #[test]
    fn options_are_validated_and_obeyed() {
        let s = edwan(0.1);
        let est = MlEstimator::new(&s, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap();
        for (opts, name) in [
            (
                MlOptions {
                    max_iterations: 0,
                    ..MlOptions::default()
                },
                "max_iterations",
            ),
            (
                MlOptions {
                    step_tol: 0.0,
                    ..MlOptions::default()
                },
                "tol",
            ),
            (
                MlOptions {
                    step_tol: f64::NAN,
                    ..MlOptions::default()
                },
                "tol",
            ),
            (
                MlOptions {
                    gyro_range: f64::NAN,
                    ..MlOptions::default()
                },
                "gyro_range",
            ),
            (
                MlOptions {
                    gyro_range: -1.0,
                    ..MlOptions::default()
                },
                "gyro_range",
            ),
        ] {
            let e = est.clone().with_options(opts).unwrap_err();
            assert!(e.to_string().starts_with(name), "{e}");
        }
        let y = sample(
            &s,
            [3.0, -1.0, 0.5],
            [0.2, 0.3, -0.1],
            [0.0, 0.1, -9.8],
            0.02,
            3,
        );
        let one = est
            .clone()
            .with_options(MlOptions {
                max_iterations: 1,
                ..MlOptions::default()
            })
            .unwrap();
        let sol = one.estimate(&y, &[0.0; 3], &[2.0, 0.0, 1.0]).unwrap();
        assert!(sol.iterations <= 2);
        let full = est.estimate(&y, &[0.0; 3], &[2.0, 0.0, 1.0]).unwrap();
        assert!(full.converged && full.iterations > sol.iterations);
    }

    #[test]
    fn a_series_carries_the_sign_and_equals_sample_by_sample() {
        let s = edwan(0.1);
        let est = MlEstimator::new(&s, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap();
        // A rate that turns through the axes, never through zero.
        let n = 40;
        let mut y = Vec::new();
        let mut truth = Vec::new();
        for i in 0..n {
            let a = 0.1 * i as f64;
            let w = [10.0 * a.cos(), 10.0 * a.sin(), 3.0];
            truth.push(w);
            y.extend(sample(&s, w, [0.0; 3], [0.0, 0.0, -9.8], 0.01, i as u64));
        }
        let mut out = vec![MlSolution::ZERO; n];
        est.estimate_series(
            &y,
            &[],
            Prior::Tracking([9.0, 1.0, 2.0]),
            &mut out,
            &mut interrupt::never(),
        )
        .unwrap();
        let mut prior = [9.0, 1.0, 2.0];
        for i in 0..n {
            let one = est
                .estimate(&y[i * 12..(i + 1) * 12], &[0.0; 3], &prior)
                .unwrap();
            assert_eq!(one, out[i]);
            prior = one.omega;
            let err: f64 = (0..3).map(|a| (one.omega[a] - truth[i][a]).powi(2)).sum();
            assert!(
                err.sqrt() < 0.1,
                "sample {i}: {:?} vs {:?}",
                one.omega,
                truth[i]
            );
        }
        // With the same prior for every sample, that prior picks the sign; here it is the true one only
        // while the rate agrees with it.
        let mut fixed = vec![MlSolution::ZERO; n];
        est.estimate_series(
            &y,
            &[],
            Prior::PerSample(&[9.0, 1.0, 2.0].repeat(n)),
            &mut fixed,
            &mut interrupt::never(),
        )
        .unwrap();
        let flipped = (0..n).filter(|&i| fixed[i].omega[2] < 0.0).count();
        assert!(flipped > 0);
        // Shapes and rows are checked.
        let e = est
            .estimate_series(
                &y[..100],
                &[],
                Prior::Tracking([0.0; 3]),
                &mut out,
                &mut interrupt::never(),
            )
            .unwrap_err();
        assert!(matches!(e, Error::ShapeMismatch { .. }));
        let mut bad = y.clone();
        bad[5 * 12 + 3] = f64::NAN;
        let e = est
            .estimate_series(
                &bad,
                &[],
                Prior::Tracking([1.0; 3]),
                &mut out,
                &mut interrupt::never(),
            )
            .unwrap_err();
        assert!(e.to_string().contains("row 5, sensor 3"), "{e}");
    }
}
