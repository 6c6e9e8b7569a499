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
//! and, `w_g` being affine in `alpha_g`, each clock's `N_mm,g(w_g)` and `N_mc,g(w_g)` are
//! polynomials in `alpha_g` (of degree 2 and 1) with the clock's constant tensors as
//! coefficients: the sums over the clocks of `alpha_g^k` times those tensors, formed once per
//! sample (`AgeMoments`), give the normal equations at any `x`, so that a Gauss-Newton step
//! costs the same for any number of clocks after one pass over the sample. `fdot` is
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

use nalgebra::{SMatrix, SVector, Vector6};

use super::gyro::GYRO_LEN;
use super::model::{CHANNEL_LEN, Matrix6, Tensors, TrackingModel, sym3};
use super::update::{Phase, Posterior, Saturated};
use crate::ekf::small::{Cholesky, cholesky};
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
    /// The tensors of the channels that read, when some do not.
    total: Tensors,
    higher: HigherMoments,
    moments: AgeMoments,
}

/// The sums over the clocks of `alpha_g^k` times each clock's tensors and sample sums, times
/// `1 / gamma`: the normal equations at any state from a fixed amount of arithmetic.
///
/// With `w_g = w - alpha_g wdot` the clock's `N_mm,g(w_g) = 4 sum_p qs_g[p] f_p(w_g)` has
/// `f_p(w_g) = f_p(w) - alpha_g f'_p(w, wdot) + alpha_g^2 f_p(wdot)` (`f_p(w) = w_j w_l` for
/// the pair `p = (j, l)`, `f'_p` its polarisation `w_j wdot_l + wdot_j w_l`), and
/// `N_mc,g(w_g) = 2 sum_j (w_j - alpha_g wdot_j) T_j,g`. So the age-weighted sums
///
/// ```text
/// M_k = sum_g alpha_g^k N_mm,g(w_g) = 4 sum_p (Q_k f_p(w) - Q_{k+1} f'_p + Q_{k+2} f_p(wdot)),
/// N_k = sum_g alpha_g^k N_mc,g(w_g) = 2 sum_j (w_j T_{k,j} - wdot_j T_{k+1,j}),
/// Q_k = sum_g alpha_g^k qs_g (k <= 4),   T_{k,j} = sum_g alpha_g^k T_j,g (k <= 3),
/// ```
///
/// give the blocks of the module's normal equations, `H_xx = [M_0, -M_1; -M_1, M_2]` and
/// `H_x theta = [N_0, -N_1 S; -N_1, N_2 S]` (`S` the columns of `s`), and with the sample's
/// `Y = sum_g E_g^T (sum w y M)_g E_g`, `c = sum_g A_g^T (sum w y c)_g` the gradient and the
/// cost are products with them:
///
/// ```text
/// v_x = 2 Y x - H_x theta theta - H_xx x / 2,
/// v_theta = c - H_theta theta theta - H_x theta^T x / 2,
/// J = sum w y^2 - 2 theta . c - 2 x^T Y x + theta^T H_theta theta theta + x^T H_x theta theta
///     + x^T H_xx x / 4
/// ```
///
/// (the data parts: `x^T E_g^T N_mm,g(w_g) E_g x = w_g^T N_mm,g(w_g) w_g` and so on, clock by
/// clock).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct AgeMoments {
    /// `Q_k`, `k = 0..=4`, by entry: `q[e][6 k + p]` is `Q_k[e][p]` (as [`Tensors::qs`]), so
    /// that the three moments one `M_k` needs are 18 adjacent values.
    q: [[f64; 30]; 6],
    /// `T_{k,j}` (3 x 6, column-major), `k = 0..=3`, `j = x, y, z`; of `T_3` only the columns
    /// of `s` (entries 9..18) are used.
    t: [[[f64; 18]; 3]; 4],
    /// The data part of the nuisance block, `sum_g A_g^T N_cc,g A_g`.
    htt: Matrix9,
    /// `Y` (6 x 6).
    ym: Matrix6,
    /// `c` (9).
    yc: Vector9,
    /// `sum w y^2`.
    yy: f64,
}

/// The moments of degree at least one, and those of the sample sums, as they are accumulated
/// over the clocks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HigherMoments {
    /// `q[e][6 (k - 1) + p]`, `k = 1..=4`.
    q: [[f64; 24]; 6],
    /// `T_{k,j}`, `k = 1..=3` (of `T_3` entries 9..18).
    t: [[[f64; 18]; 3]; 3],
    /// `sum_g alpha_g N_cc,g[:, s]` (6 x 3, column-major) and `sum_g alpha_g^2 N_cc,g[s, s]`.
    g1: [f64; 18],
    g2: [f64; 9],
    /// `sum_g alpha_g^k (sum w y M)_g`, `k = 0..=2`; `sum_g alpha_g^k (sum w y c)_g` for
    /// `k = 0` (six entries) and `k = 1` (the three rows of `s`); `sum w y^2`.
    ym: [[f64; 6]; 3],
    yc: [f64; 9],
    yy: f64,
}

impl HigherMoments {
    const ZERO: HigherMoments = HigherMoments {
        q: [[0.0; 24]; 6],
        t: [[[0.0; 18]; 3]; 3],
        g1: [0.0; 18],
        g2: [0.0; 9],
        ym: [[0.0; 6]; 3],
        yc: [0.0; 9],
        yy: 0.0,
    };

    /// The moments of one clock (tensors `t`, sums `r`, age `alpha`, times `scale`), written
    /// (`ADD = false`) or added.
    #[inline(always)]
    fn fold<const ADD: bool>(&mut self, t: &Tensors, r: &[f64; 13], alpha: f64, scale: f64) {
        #[inline(always)]
        fn put<const ADD: bool>(v: &mut f64, x: f64) {
            if ADD { *v += x } else { *v = x }
        }
        let mut power = [scale; 5];
        for k in 1..5 {
            power[k] = power[k - 1] * alpha;
        }
        for (dst, src) in self.q.iter_mut().zip(&t.qs) {
            for k in 0..4 {
                for p in 0..6 {
                    put::<ADD>(&mut dst[6 * k + p], power[k + 1] * src[p]);
                }
            }
        }
        for (k, tk) in self.t.iter_mut().enumerate() {
            let from = if k == 2 { 9 } else { 0 };
            for (dst, src) in tk.iter_mut().zip(&t.t) {
                let src = src.as_slice();
                for e in from..18 {
                    put::<ADD>(&mut dst[e], power[k + 1] * src[e]);
                }
            }
        }
        let n = t.ncc.as_slice();
        for e in 0..18 {
            put::<ADD>(&mut self.g1[e], power[1] * n[18 + e]);
        }
        for j in 0..3 {
            for i in 0..3 {
                put::<ADD>(&mut self.g2[3 * j + i], power[2] * n[6 * (3 + j) + 3 + i]);
            }
        }
        put::<ADD>(&mut self.yy, power[0] * r[0]);
        for i in 0..6 {
            put::<ADD>(&mut self.yc[i], power[0] * r[1 + i]);
            for (y, &a) in self.ym.iter_mut().zip(&power) {
                put::<ADD>(&mut y[i], a * r[7 + i]);
            }
        }
        for i in 0..3 {
            put::<ADD>(&mut self.yc[6 + i], power[1] * r[4 + i]);
        }
    }
}

impl AgeMoments {
    const ZERO: AgeMoments = AgeMoments {
        q: [[0.0; 30]; 6],
        t: [[[0.0; 18]; 3]; 4],
        htt: Matrix9::from_array_storage(nalgebra::ArrayStorage([[0.0; 9]; 9])),
        ym: Matrix6::from_array_storage(nalgebra::ArrayStorage([[0.0; 6]; 6])),
        yc: Vector9::from_array_storage(nalgebra::ArrayStorage([[0.0; 9]; 1])),
        yy: 0.0,
    };

    /// The moments of the clocks' tensors `groups` (which sum to `total`) and sums `raw`
    /// (`[sum w y^2, sum w y c, sum w y M]` per clock) with ages `ages`, times `scale`.
    fn fill(
        &mut self,
        h: &mut HigherMoments,
        total: &Tensors,
        groups: &[Tensors],
        raw: &[[f64; 13]],
        ages: &[f64],
        scale: f64,
    ) {
        // The first clock's terms written, the others' added (no entry is zeroed first).
        h.fold::<false>(&groups[0], &raw[0], ages[0], scale);
        for ((t, r), &alpha) in groups.iter().zip(raw).zip(ages).skip(1) {
            h.fold::<true>(t, r, alpha, scale);
        }
        // The zeroth moments are the sums over all clocks.
        for (dst, (src, hq)) in self.q.iter_mut().zip(total.qs.iter().zip(&h.q)) {
            for p in 0..6 {
                dst[p] = scale * src[p];
            }
            dst[6..].copy_from_slice(hq);
        }
        for j in 0..3 {
            for (e, v) in self.t[0][j].iter_mut().enumerate() {
                *v = scale * total.t[j].as_slice()[e];
            }
            for k in 0..3 {
                self.t[k + 1][j] = h.t[k][j];
            }
        }
        // A_g^T N_cc A_g = [N_cc, -alpha N_cc S; -alpha S^T N_cc, alpha^2 S^T N_cc S].
        for j in 0..6 {
            for i in 0..6 {
                self.htt[(i, j)] = scale * total.ncc[(i, j)];
            }
        }
        for j in 0..3 {
            for i in 0..6 {
                let v = -h.g1[6 * j + i];
                self.htt[(i, 6 + j)] = v;
                self.htt[(6 + j, i)] = v;
            }
            for i in 0..3 {
                self.htt[(6 + i, 6 + j)] = h.g2[3 * j + i];
            }
        }
        self.yy = h.yy;
        let (y0, y1, y2) = (sym3(&h.ym[0]), sym3(&h.ym[1]), sym3(&h.ym[2]));
        for j in 0..3 {
            for i in 0..3 {
                self.ym[(i, j)] = y0[(i, j)];
                self.ym[(i, 3 + j)] = -y1[(i, j)];
                self.ym[(3 + i, j)] = -y1[(i, j)];
                self.ym[(3 + i, 3 + j)] = y2[(i, j)];
            }
        }
        for i in 0..6 {
            self.yc[i] = h.yc[i];
        }
        for i in 0..3 {
            self.yc[6 + i] = -h.yc[6 + i];
        }
    }

    /// The data blocks at `x`: `(H_xx, H_x theta)` (the type's docs).
    #[inline]
    fn blocks(&self, x: &Vector6<f64>) -> (Matrix6, Matrix6x9) {
        let (w, u) = (&x.as_slice()[..3], &x.as_slice()[3..]);
        // f_p(w), -f'_p(w, wdot) and f_p(wdot): the terms of f_p(w_g) by power of alpha.
        let f = [
            w[0] * w[0],
            w[1] * w[1],
            w[2] * w[2],
            w[1] * w[2],
            w[0] * w[2],
            w[0] * w[1],
            -2.0 * w[0] * u[0],
            -2.0 * w[1] * u[1],
            -2.0 * w[2] * u[2],
            -(w[1] * u[2] + u[1] * w[2]),
            -(w[0] * u[2] + u[0] * w[2]),
            -(w[0] * u[1] + u[0] * w[1]),
            u[0] * u[0],
            u[1] * u[1],
            u[2] * u[2],
            u[1] * u[2],
            u[0] * u[2],
            u[0] * u[1],
        ];
        let mut e = [[0.0; 6]; 3];
        for (i, q) in self.q.iter().enumerate() {
            for (k, ek) in e.iter_mut().enumerate() {
                let mut s = 0.0;
                for (a, b) in q[6 * k..6 * k + 18].iter().zip(&f) {
                    s += a * b;
                }
                ek[i] = 4.0 * s;
            }
        }
        let mut n = [[0.0; 18]; 3];
        for (k, nk) in n.iter_mut().enumerate() {
            let (t0, t1) = (&self.t[k], &self.t[k + 1]);
            let from = if k == 2 { 9 } else { 0 };
            for i in from..18 {
                nk[i] = 2.0
                    * (w[0] * t0[0][i] + w[1] * t0[1][i] + w[2] * t0[2][i]
                        - u[0] * t1[0][i]
                        - u[1] * t1[1][i]
                        - u[2] * t1[2][i]);
            }
        }
        let m = [sym3(&e[0]), sym3(&e[1]), sym3(&e[2])];
        let mut hxx = Matrix6::zeros();
        let mut hxt = Matrix6x9::zeros();
        for j in 0..3 {
            for i in 0..3 {
                hxx[(i, j)] = m[0][(i, j)];
                hxx[(i, 3 + j)] = -m[1][(i, j)];
                hxx[(3 + i, j)] = -m[1][(i, j)];
                hxx[(3 + i, 3 + j)] = m[2][(i, j)];
                hxt[(i, 6 + j)] = -n[1][3 * (3 + j) + i];
                hxt[(3 + i, 6 + j)] = n[2][3 * (3 + j) + i];
            }
        }
        for j in 0..6 {
            for i in 0..3 {
                hxt[(i, j)] = n[0][3 * j + i];
                hxt[(3 + i, j)] = -n[1][3 * j + i];
            }
        }
        (hxx, hxt)
    }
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
        Ok(SampleClocks {
            clock: clock.to_vec(),
            subset: all.clone(),
            all,
            raw: vec![[0.0; 13]; n_clocks],
            total: *model.all(),
            higher: HigherMoments::ZERO,
            moments: AgeMoments::ZERO,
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
        if !complete {
            let clock = &self.clock;
            for (g, t) in self.subset.iter_mut().enumerate() {
                *t = model.tensors(|k| clock[k] == g && y[k].is_finite());
            }
            self.total = model.tensors(|k| y[k].is_finite());
        }
        complete
    }

    /// The setup of one sample `y` with the clocks' ages `ages` (s): the clocks folded into
    /// the moments of their ages ([`AgeMoments`]), once per sample.
    pub(crate) fn setup<'a, B: AsRef<[f64]>>(
        &'a mut self,
        model: &TrackingModel<B>,
        y: &[f64],
        ages: &[f64],
        options: AgedOptions<'a>,
    ) -> AgedSetup<'a> {
        let complete = self.prepare(model, y);
        let (total, groups) = if complete {
            (model.all(), &self.all)
        } else {
            (&self.total, &self.subset)
        };
        self.moments.fill(
            &mut self.higher,
            total,
            groups,
            &self.raw,
            ages,
            options.scale,
        );
        AgedSetup {
            moments: &self.moments,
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
    /// The step that ends the iteration ([`super::update::FILTER_STEP_TOL`],
    /// [`super::update::STEP_TOL`]).
    pub(crate) step_tol: f64,
}

/// One sample's moments of the ages ([`AgeMoments`]) and weights.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AgedSetup<'a> {
    moments: &'a AgeMoments,
    options: AgedOptions<'a>,
}

impl AgedSetup<'_> {
    /// The nuisance block `H_theta theta` (constant within a sample).
    pub(crate) fn nuisance_block(&self) -> Matrix9 {
        let mut h = self.moments.htt;
        let prior = 1.0 / (FDOT_PRIOR_SD * FDOT_PRIOR_SD);
        for i in 0..3 {
            h[(i, i)] += self.options.nuisance;
            h[(6 + i, 6 + i)] += prior;
        }
        h
    }

    /// The data part of the cost at `x`, `theta`, in units of the sample's noise.
    pub(crate) fn data_cost(&self, x: &Vector6<f64>, theta: &Vector9) -> f64 {
        let m = self.moments;
        let (hxx, hxt) = m.blocks(x);
        let j = m.yy - 2.0 * theta.dot(&m.yc) - 2.0 * x.dot(&(m.ym * x))
            + theta.dot(&(m.htt * theta))
            + x.dot(&(hxt * theta))
            + 0.25 * x.dot(&(hxx * x));
        j.max(0.0)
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
        let m = self.moments;
        let (data, mut hxt) = m.blocks(x);
        let mut hxx = prior_info + o.gyro.information + data;
        let mut vx = o.gyro.weighted - o.gyro.information * x - prior_info * (x - x0)
            + m.ym * x * 2.0
            - hxt * theta
            - data * x * 0.5;
        let mut vt = m.yc - m.htt * theta - hxt.transpose() * x * 0.5;
        // The tie of the sample's angular acceleration to the state's, and the prior on fdot.
        let nu = o.nuisance;
        let prior = 1.0 / (FDOT_PRIOR_SD * FDOT_PRIOR_SD);
        for i in 0..3 {
            let d = (theta[i] - x[3 + i]) * nu;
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
        // With K = L L^T, G = L^{-1} H_theta x and g = L^{-1} v_theta: the reduced system is
        // H_xx - G^T G, v_x - G^T g, and the nuisance step L^{-T} (g - G dx).
        let mut gc: SMatrix<f64, 9, 6> = hxt.transpose();
        k.solve_lower(&mut gc);
        let mut gv = vt;
        k.solve_lower(&mut gv);
        let mut h = hxx;
        for j in 0..6 {
            for i in j..6 {
                let e = hxx[(i, j)] - gc.column(i).dot(&gc.column(j));
                h[(i, j)] = e;
                h[(j, i)] = e;
            }
        }
        let mut v = vx - gc.transpose() * gv;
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
        let mut dt = gv - gc * dx;
        k.solve_lower_transpose(&mut dt);
        x += dx;
        theta += dt;
        factor = Some(c);
        if !(x.iter().all(|v| v.is_finite()) && theta.iter().all(|v| v.is_finite())) {
            return None;
        }
        if dx.dot(&v) <= s.options.step_tol {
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
