//! Channels sampled before the record time: the tracker's measurement model with each
//! channel's sample age.
//!
//! Arrays of several chips, each on its own clock, read every chip at one instant `t`, but each
//! chip's newest sample was taken some time `alpha_g >= 0` before it (its *age*; `g` the clock
//! that samples the channel). To first order in the age a channel reads
//!
//! ```text
//! y_k(t - alpha) = y_k(t) - alpha dy_k/dt,
//! dy_k/dt = d_k . (fdot + d/dt[(Wdot + W^2) r_k]) = d_k . fdot + 2 wdot^T M_k w   (wddot neglected)
//! ```
//!
//! (Eqs. 1-2: `W` the cross-product matrix of `w`, `w^T M_k w = d_k . (w x (w x r_k))`, `fdot`
//! the rate of change of the specific force). The tracker writes the rotational part as the
//! centripetal term at the rate of the sampling instant, `w_g = w - alpha_g wdot`:
//!
//! ```text
//! y_k = b_k . a + d_k . (s - alpha_g fdot) + w_g^T M_k w_g + e_k,    w_g = w - alpha_g wdot,
//! ```
//!
//! which is the linearisation above plus `alpha^2 wdot^T M_k wdot`, the second-order term of
//! the same Taylor series (the rest of that term, `alpha^2 (d . fddot + 2 wddot^T M w) / 2`,
//! is neglected with `wddot`). `wdot` is the state's angular acceleration, `a` the nuisance
//! angular acceleration of the sample (its tangential term's age, `alpha wddot`, is
//! neglected too), `fdot` three more linear nuisance unknowns per sample. A gyro of clock `g`
//! reads `g_j . (w - alpha_g wdot)`.
//!
//! For a clock `g` the model is the one of [`super::model`] with `w -> w_g = E_g x`,
//! `theta -> theta_g = A_g theta` (`x = [w; wdot]`, `theta = [a; s; fdot]`,
//! `E_g = [I, -alpha_g I]`, `A_g = [I, 0, 0; 0, I, -alpha_g I]`), linear maps: the normal
//! equations are the per-clock tensors of [`super::model`] carried through them,
//!
//! ```text
//! H_xx = sum_g E_g^T N_mm,g(w_g) E_g,  H_x theta = sum_g E_g^T N_mc,g(w_g) A_g,
//! H_theta theta = sum_g A_g^T N_cc,g A_g,
//! ```
//!
//! so a Gauss-Newton step costs `O(K)` (`K` clocks) after one pass over the sample. `fdot` is
//! told from `s` by the spread of the ages across the clocks; a weak prior (standard deviation
//! [`FDOT_PRIOR_SD`]) keeps it determined when all the ages are equal. Without ages (all
//! zero) the solution is the one of [`super::update`].
//!
//! **What the ages cost.** For triads (one point per clock, `r_g`), ages that are an affine
//! function of the clocks' positions, `alpha_g = alpha_0 + c . r_g`, make `-alpha_g fdot`
//! equal to `-alpha_0 fdot - (fdot c^T) r_g`: a rank-one matrix that stands in for part of
//! `Wdot + W^2`, so the rate is less determined; the further the ages are from such a
//! pattern, the less the three extra unknowns cost. The neglected terms are of the order
//! `alpha |wddot| |r|` (tangential) and `alpha^2 |fddot|`: on a fast tumble (wddot of several
//! 10^3 rad/s^3) they exceed a quiet sensor's noise, and the estimate is then only as good as
//! the model.
//!
//! ## Example
//! ```
//! use gfimu_core::tracking::age::SampleClocks;
//! use gfimu_core::tracking::TrackingModel;
//! // Four triads, each a chip on its own clock.
//! let mut pos = vec![];
//! let mut dir = vec![];
//! let mut clock = vec![];
//! for (c, p) in [[0.01, 0.01, 0.0], [-0.01, 0.01, 0.0], [0.01, -0.01, 0.0], [-0.01, -0.01, 0.002]]
//!     .into_iter()
//!     .enumerate()
//! {
//!     for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
//!         pos.push(p);
//!         dir.push(d);
//!         clock.push(c);
//!     }
//! }
//! let model = TrackingModel::new(&pos, &dir, &[0.04; 12])?;
//! let clocks = SampleClocks::new(&model, &clock, 4)?;
//! assert_eq!(clocks.n_clocks(), 4);
//! # Ok::<(), gfimu_core::Error>(())
//! ```

use alloc::vec;
use alloc::vec::Vec;

use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector6};

use super::gyro::GYRO_LEN;
use super::model::{CHANNEL_LEN, Matrix6, SampleSums, Tensors, TrackingModel, sym3};
use super::update::{Phase, Posterior, STEP_TOL, Saturated};
use crate::ekf::small::{Cholesky, cholesky, symmetric};
use crate::error::{Error, Result};

type Vector9 = SVector<f64, 9>;
type Matrix9 = SMatrix<f64, 9, 9>;
type Matrix6x9 = SMatrix<f64, 6, 9>;

/// Standard deviation of the prior on the rate of change of the specific force, m/s^3: far
/// wider than any motion (a hand-held board reaches a few 10^3), it only keeps `fdot`
/// determined when the clocks' ages are equal.
pub const FDOT_PRIOR_SD: f64 = 1e5;

/// Information about the state `x = [w; wdot]` from one sample's gyros: `L` (6 x 6) and
/// `L x_g`; a gyro of age `alpha` reads `g . (w - alpha wdot)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateInformation {
    /// `sum e e^T / sigma^2`, `e = [g; -alpha g]` over the usable gyro channels.
    pub information: Matrix6,
    /// `sum e z / sigma^2`.
    pub weighted: Vector6<f64>,
    /// The saturated channels: each rate beyond its range.
    pub saturated: Saturated,
}

impl StateInformation {
    /// No gyro information.
    pub const NONE: StateInformation = StateInformation {
        information: Matrix6::new(
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            0.0, 0.0,
        ),
        weighted: Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        saturated: Saturated::NONE,
    };

    /// Whether it says anything ([`super::update::says_something`]).
    pub(crate) fn usable(&self) -> bool {
        super::update::says_something(
            self.information.as_slice(),
            self.weighted.as_slice(),
            &self.saturated,
        )
    }
}

impl From<super::update::GyroInformation> for StateInformation {
    /// The information of gyros read at the record time (age 0).
    fn from(g: super::update::GyroInformation) -> Self {
        let mut out = StateInformation::NONE;
        out.information
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&g.information);
        out.weighted.fixed_rows_mut::<3>(0).copy_from(&g.weighted);
        out.saturated = g.saturated;
        out
    }
}

/// The information of one sample `z` of the gyro channels `rows` ([`super::gyro_row`] after
/// [`super::gyro_row`]) of clocks `clock` (one per channel) with ages `ages` (s, one per
/// clock), and how many channels it used (finite and inside the range; a saturated channel
/// enters as a bound, [`Saturated`]).
///
/// # Panics
/// Never for consistent inputs; a clock index beyond `ages` is a caller's error checked by
/// [`check_clocks`].
pub fn aged_gyro_information(
    rows: &[f64],
    z: &[f64],
    clock: &[usize],
    ages: &[f64],
) -> (StateInformation, usize) {
    let mut l = Matrix6::zeros();
    let mut b = Vector6::zeros();
    let mut saturated = Saturated::NONE;
    let mut used = 0;
    for ((row, &v), &g) in rows.chunks_exact(GYRO_LEN).zip(z).zip(clock) {
        if !v.is_finite() {
            continue;
        }
        let alpha = ages[g];
        if v.abs() >= row[4] {
            let s = v.signum();
            let e = Vector6::new(
                s * row[0],
                s * row[1],
                s * row[2],
                -s * alpha * row[0],
                -s * alpha * row[1],
                -s * alpha * row[2],
            );
            saturated.push(&e, row[3], row[4]);
            continue;
        }
        used += 1;
        let e = Vector6::new(
            row[0],
            row[1],
            row[2],
            -alpha * row[0],
            -alpha * row[1],
            -alpha * row[2],
        );
        l += e * e.transpose() * row[3];
        b += e * (v * row[3]);
    }
    (
        StateInformation {
            information: l,
            weighted: b,
            saturated,
        },
        used,
    )
}

/// `Ok` when every entry of `clock` is below `n_clocks`, else [`Error::OutOfRange`] naming
/// `argument`.
pub fn check_clocks(clock: &[usize], n_clocks: usize, argument: &'static str) -> Result<()> {
    match clock.iter().find(|&&c| c >= n_clocks) {
        None => Ok(()),
        Some(&c) => Err(Error::OutOfRange {
            argument,
            requirement: "clock indices below the number of clocks (the columns of sample_age)",
            value: c as f64,
        }),
    }
}

/// The channels' clocks and their tensors, with the scratch of one sample (built once; a
/// step allocates nothing).
#[derive(Debug, Clone, PartialEq)]
pub struct SampleClocks {
    clock: Vec<usize>,
    all: Vec<Tensors>,
    subset: Vec<Tensors>,
    raw: Vec<[f64; 13]>,
    sums: Vec<SampleSums>,
}

impl SampleClocks {
    /// The clocks `clock` (one per channel of `model`, each below `n_clocks`).
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for a `clock` of another length, [`Error::OutOfRange`] for a
    /// clock index `>= n_clocks` or no clock at all.
    pub fn new<B: AsRef<[f64]>>(
        model: &TrackingModel<B>,
        clock: &[usize],
        n_clocks: usize,
    ) -> Result<Self> {
        if clock.len() != model.n_channels() {
            return Err(Error::ShapeMismatch {
                argument: "accel_clock (one clock per accelerometer channel)",
                expected: model.n_channels(),
                got: clock.len(),
            });
        }
        if n_clocks == 0 {
            return Err(Error::OutOfRange {
                argument: "sample_age",
                requirement: "at least one clock (column)",
                value: 0.0,
            });
        }
        check_clocks(clock, n_clocks, "accel_clock")?;
        let all: Vec<Tensors> = (0..n_clocks)
            .map(|g| model.tensors(|k| clock[k] == g))
            .collect();
        let zero = SampleSums {
            yc: Vector6::zeros(),
            ym: Matrix3::zeros(),
            yy: 0.0,
        };
        Ok(SampleClocks {
            clock: clock.to_vec(),
            subset: all.clone(),
            all,
            raw: vec![[0.0; 13]; n_clocks],
            sums: vec![zero; n_clocks],
        })
    }

    /// Number of clocks.
    pub fn n_clocks(&self) -> usize {
        self.all.len()
    }

    /// The clock of each channel.
    pub fn clock(&self) -> &[usize] {
        &self.clock
    }

    /// Fill the per-clock sums of `y` (and the tensors of the channels that read, when some
    /// do not); whether every channel read.
    fn prepare<B: AsRef<[f64]>>(&mut self, model: &TrackingModel<B>, y: &[f64]) -> bool {
        for r in self.raw.iter_mut() {
            *r = [0.0; 13];
        }
        let mut complete = true;
        for ((row, &v), &g) in model
            .table()
            .chunks_exact(CHANNEL_LEN)
            .zip(y)
            .zip(&self.clock)
        {
            if !v.is_finite() {
                complete = false;
                continue;
            }
            let acc = &mut self.raw[g];
            let wy = row[0] * v;
            acc[0] += wy * v;
            for i in 0..6 {
                acc[1 + i] += wy * row[1 + i];
                acc[7 + i] += wy * row[7 + i];
            }
        }
        for (s, r) in self.sums.iter_mut().zip(&self.raw) {
            *s = SampleSums {
                yc: Vector6::from_column_slice(&r[1..7]),
                ym: sym3(&r[7..13]),
                yy: r[0],
            };
        }
        if !complete {
            let clock = &self.clock;
            for (g, t) in self.subset.iter_mut().enumerate() {
                *t = model.tensors(|k| clock[k] == g && y[k].is_finite());
            }
        }
        complete
    }

    /// The setup of one sample `y` with the clocks' ages `ages` (s).
    pub(crate) fn setup<'a, B: AsRef<[f64]>>(
        &'a mut self,
        model: &TrackingModel<B>,
        y: &[f64],
        ages: &'a [f64],
        options: AgedOptions<'a>,
    ) -> AgedSetup<'a> {
        let complete = self.prepare(model, y);
        AgedSetup {
            groups: if complete { &self.all } else { &self.subset },
            sums: &self.sums,
            ages,
            options,
        }
    }
}

/// The weights of one aged update besides the sample.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AgedOptions<'a> {
    /// `1 / gamma`.
    pub(crate) scale: f64,
    /// `1 / wdot_noise^2`.
    pub(crate) nuisance: f64,
    pub(crate) gyro: &'a StateInformation,
    pub(crate) iterations: u32,
    pub(crate) damping: f64,
}

/// One sample's per-clock tensors and sums, ages and weights.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AgedSetup<'a> {
    groups: &'a [Tensors],
    sums: &'a [SampleSums],
    ages: &'a [f64],
    options: AgedOptions<'a>,
}

/// `theta_g = [a; s - alpha fdot]`.
#[inline]
fn clock_theta(theta: &Vector9, alpha: f64) -> Vector6<f64> {
    Vector6::new(
        theta[0],
        theta[1],
        theta[2],
        theta[3] - alpha * theta[6],
        theta[4] - alpha * theta[7],
        theta[5] - alpha * theta[8],
    )
}

impl AgedSetup<'_> {
    /// The nuisance block `H_theta theta` (constant within a sample).
    pub(crate) fn nuisance_block(&self) -> Matrix9 {
        let o = &self.options;
        let mut h = Matrix9::zeros();
        for (t, &alpha) in self.groups.iter().zip(self.ages) {
            let n = t.ncc * o.scale;
            for i in 0..6 {
                for j in 0..6 {
                    h[(i, j)] += n[(i, j)];
                }
                for j in 0..3 {
                    let v = -alpha * n[(i, 3 + j)];
                    h[(i, 6 + j)] += v;
                    h[(6 + j, i)] += v;
                }
            }
            for i in 0..3 {
                for j in 0..3 {
                    h[(6 + i, 6 + j)] += alpha * alpha * n[(3 + i, 3 + j)];
                }
            }
        }
        let prior = 1.0 / (FDOT_PRIOR_SD * FDOT_PRIOR_SD);
        for i in 0..3 {
            h[(i, i)] += o.nuisance;
            h[(6 + i, 6 + i)] += prior;
        }
        h
    }

    /// The data part of the cost at `x`, `theta`, in units of the sample's noise.
    pub(crate) fn data_cost(&self, x: &Vector6<f64>, theta: &Vector9) -> f64 {
        let w = Vector3::new(x[0], x[1], x[2]);
        let u = Vector3::new(x[3], x[4], x[5]);
        let mut j = 0.0;
        for ((t, s), &alpha) in self.groups.iter().zip(self.sums).zip(self.ages) {
            j += t.cost(s, &(w - u * alpha), &clock_theta(theta, alpha));
        }
        (j * self.options.scale).max(0.0)
    }

    /// The normal equations at `x`, `theta`: `(H_xx, H_x theta, v_x, v_theta)`.
    pub(crate) fn normal(
        &self,
        prior_info: &Matrix6,
        x0: &Vector6<f64>,
        x: &Vector6<f64>,
        theta: &Vector9,
    ) -> (Matrix6, Matrix6x9, Vector6<f64>, Vector9) {
        let o = &self.options;
        let w = Vector3::new(x[0], x[1], x[2]);
        let u = Vector3::new(x[3], x[4], x[5]);
        let mut hxx = prior_info + o.gyro.information;
        let mut hxt = Matrix6x9::zeros();
        let mut vx = o.gyro.weighted - o.gyro.information * x - prior_info * (x - x0);
        let mut vt = Vector9::zeros();
        for ((t, s), &alpha) in self.groups.iter().zip(self.sums).zip(self.ages) {
            let wg = w - u * alpha;
            let tg = clock_theta(theta, alpha);
            let nmc = t.nmc(&wg) * o.scale;
            let nmm = t.nmm(&wg) * o.scale;
            let vw = s.ym * wg * (2.0 * o.scale) - nmc * tg - nmm * wg * 0.5;
            let vtg = s.yc * o.scale - t.ncc * tg * o.scale - nmc.transpose() * wg * 0.5;
            for i in 0..3 {
                vx[i] += vw[i];
                vx[3 + i] -= alpha * vw[i];
            }
            for i in 0..6 {
                vt[i] += vtg[i];
            }
            for i in 0..3 {
                vt[6 + i] -= alpha * vtg[3 + i];
            }
            for i in 0..3 {
                for j in 0..3 {
                    let m = nmm[(i, j)];
                    hxx[(i, j)] += m;
                    hxx[(i, 3 + j)] -= alpha * m;
                    hxx[(3 + i, j)] -= alpha * m;
                    hxx[(3 + i, 3 + j)] += alpha * alpha * m;
                }
                for j in 0..6 {
                    let m = nmc[(i, j)];
                    hxt[(i, j)] += m;
                    hxt[(3 + i, j)] -= alpha * m;
                }
                for j in 0..3 {
                    let m = -alpha * nmc[(i, 3 + j)];
                    hxt[(i, 6 + j)] += m;
                    hxt[(3 + i, 6 + j)] -= alpha * m;
                }
            }
        }
        // The tie of the sample's angular acceleration to the state's, and the prior on fdot.
        let nu = o.nuisance;
        let prior = 1.0 / (FDOT_PRIOR_SD * FDOT_PRIOR_SD);
        for i in 0..3 {
            let d = (theta[i] - u[i]) * nu;
            vx[3 + i] += d;
            vt[i] -= d;
            vt[6 + i] -= prior * theta[6 + i];
            hxx[(3 + i, 3 + i)] += nu;
            hxt[(3 + i, i)] -= nu;
        }
        if o.damping > 0.0 {
            for i in 0..3 {
                hxx[(i, i)] += o.damping * hxx[(i, i)].abs().max(1e-300);
            }
        }
        (hxx, hxt, vx, vt)
    }
}

/// Minimise the aged cost (the one of [`super::update`] with the model above) from the prior
/// `(x0, prior_info = P0^{-1})`, starting at `start`; `theta` eliminated by its Schur
/// complement. No allocation.
pub(crate) fn update_aged(
    s: &AgedSetup<'_>,
    x0: &Vector6<f64>,
    prior_info: &Matrix6,
    start: &Vector6<f64>,
) -> Option<Posterior> {
    let k: Cholesky<9> = cholesky(&s.nuisance_block(), 0.0)?;
    let mut x = *start;
    let mut theta = Vector9::zeros();
    theta[0] = x[3];
    theta[1] = x[4];
    theta[2] = x[5];
    let mut factor = None;
    let mut free = None;
    let saturated = &s.options.gyro.saturated;
    let mut phase = Phase::new(s.options.iterations);
    while phase.next(|| saturated.active(&x).is_some()) {
        if phase.entered_bounds() {
            saturated.reflect(&mut x);
        }
        let (hxx, hxt, vx, vt) = s.normal(prior_info, x0, &x, &theta);
        // K^{-1} H_theta x and K^{-1} v_theta.
        let mut kc: SMatrix<f64, 9, 6> = hxt.transpose();
        k.solve(&mut kc);
        let mut kv = vt;
        k.solve(&mut kv);
        let mut h = symmetric(&(hxx - hxt * kc));
        let mut v = vx - hxt * kv;
        // The saturated gyros' bounds (rows in `x` only) steer the step, not the covariance.
        free = None;
        if let Some((hb, vb)) = phase.bounded.then(|| saturated.active(&x)).flatten() {
            free = Some(h);
            h += hb;
            v += vb;
        }
        let c = cholesky(&h, 0.0)?;
        let mut dx = v;
        c.solve(&mut dx);
        let mut dt = vt - hxt.transpose() * dx;
        k.solve(&mut dt);
        x += dx;
        theta += dt;
        factor = Some(c);
        if !(x.iter().all(|v| v.is_finite()) && theta.iter().all(|v| v.is_finite())) {
            return None;
        }
        if dx.dot(&v) <= STEP_TOL {
            phase.converged();
        }
    }
    let cov = match free {
        Some(h) => cholesky(&h, 0.0)?.inverse(),
        None => factor?.inverse(),
    };
    Some(Posterior {
        x,
        covariance: cov,
        residual: s.data_cost(&x, &theta),
    })
}
