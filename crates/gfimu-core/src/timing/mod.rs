//! When each channel of an array samples: chips on their own clocks.
//!
//! An array of MEMS chips read by one processor at one instant (the record time `t`) does not
//! sample at that instant: each chip runs on its own clock and hands over its newest internal
//! sample, taken some time before. Channels are grouped by the clock that samples them (one
//! clock per chip, `K` clocks); clock `c` holds a sample that is `a_c(t)` old at record time
//! `t`, and a channel of that clock reads its signal at `t - a_c(t)`.
//!
//! ## The model
//! With `P` the chip's internal sample period (s) and the clock's rate offset against the
//! processor's clock expressed as `rate_c` (cycles of `P` per second of record time), the age
//! is a sawtooth
//!
//! ```text
//! a_c(t) = P * frac(phase_c + rate_c * (t - t0) + drift(t)),     0 <= a_c < P
//! ```
//!
//! `phase_c` (cycles) is new at every power-up; `rate_c = -eps_c / P` for a chip clock whose
//! period is `P (1 + eps_c)` of the processor's (the reads fall on whole periods of the
//! processor's clock); `drift(t)` (cycles) is a slow phase drift common to every clock (e.g.
//! the processor's clock against all chips' with temperature), piecewise linear between knots.
//! The rate offsets are properties of the board; a common part of the rates and the drift are
//! not.
//!
//! What the data say about the ages (to first order in `a`): a channel of clock `c` reads
//! `y(t - a_c) = y(t) - a_c * ydot(t)`. With the part of the channels that a common model
//! explains removed (the projection `P_H` onto the complement of the common model `H`: the mean
//! rate for the gyros; the free rigid-body fit `d . (s + W r)` for the accelerometers), the
//! residual of a record is
//!
//! ```text
//! e = P_H y = -sum_c a_c U_c x + noise,     U_c = P_H B_c D
//! ```
//!
//! with `x` the rate of change common to the channels (the angular acceleration for the gyros,
//! the rate of change of the specific force for the accelerometers; three unknowns per record,
//! eliminated), `B_c` the selection of clock `c`'s channels and `D` their directions. The cost
//! of ages `a` in one record is `min_x |e + sum_c a_c U_c x|^2` (variable projection). A common
//! age shift is not seen (it is in `H`) except through where the sawtooth wraps.
//!
//! [`ClockData`] holds the sufficient statistics of that cost; [`fit_clocks`] finds the rates
//! and phases from data where the rate of change has a usable first guess (the gyros: the
//! differenced mean rate; a circular fit of per-record ages, then a search); [`track_clocks`]
//! finds the phases and the drift where the rate offsets are known (e.g. from the gyros of
//! another recording of the board) from any data (the accelerometers alone: a search over the
//! phases, a common rate and a per-window common phase).
//!
//! ## Example
//! ```
//! use gfimu_core::timing::ClockModel;
//! // Two clocks, P = 1 ms, one 0.25 % slow (rate +2.5 cycles/s) and one on time.
//! let m = ClockModel::new(1e-3, 0.0, vec![2.5, 0.0], vec![0.1, 0.75])?;
//! assert!((m.age(0, 0.0) - 0.1e-3).abs() < 1e-15);
//! assert!((m.age(0, 0.2) - 0.6e-3).abs() < 1e-12); // 0.1 + 2.5 * 0.2 = 0.6 cycles
//! assert!((m.age(0, 0.4) - 0.1e-3).abs() < 1e-12); // wrapped: 1.1 cycles
//! assert!((m.age(1, 123.0) - 0.75e-3).abs() < 1e-15);
//! # Ok::<(), gfimu_core::Error>(())
//! ```

use alloc::vec;
use alloc::vec::Vec;

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::detail;
use crate::error::{Error, Result};
use crate::interrupt::{CHECK_EVERY, KeepGoing, check, never};

type Vec3 = Vector3<f64>;
type Mat3 = Matrix3<f64>;

const TAU: f64 = core::f64::consts::TAU;

fn frac(x: f64) -> f64 {
    x - x.floor()
}

/// Wrapped to `[-0.5, 0.5)` cycles.
fn wrap(x: f64) -> f64 {
    x - (x + 0.5).floor()
}

fn positive(value: f64, argument: &'static str) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::OutOfRange {
            argument,
            requirement: "positive and finite",
            value,
        })
    }
}

fn finite_all(v: &[f64], argument: &'static str) -> Result<()> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::NotFinite {
            argument,
            detail: detail!("element {i} = {}", v[i]),
        }),
    }
}

fn shape(argument: &'static str, expected: usize, got: usize) -> Result<()> {
    if expected == got {
        Ok(())
    } else {
        Err(Error::ShapeMismatch {
            argument,
            expected,
            got,
        })
    }
}

/// The sawtooth ages of `K` clocks (see the module docs for the equation).
#[derive(Debug, Clone, PartialEq)]
pub struct ClockModel {
    /// The chips' internal sample period `P`, s.
    pub period: f64,
    /// Reference time of the phases, s.
    pub t0: f64,
    /// Rate of each clock, cycles of `P` per second.
    pub rate: Vec<f64>,
    /// Phase of each clock at `t0`, cycles.
    pub phase: Vec<f64>,
    /// Knot times of the common drift, s (increasing; empty: no drift).
    pub drift_t: Vec<f64>,
    /// The common drift at the knots, cycles (linear between knots, constant beyond).
    pub drift: Vec<f64>,
}

impl ClockModel {
    /// A model without drift.
    ///
    /// # Errors
    /// A period that is not positive, rates and phases of different lengths or not finite.
    pub fn new(period: f64, t0: f64, rate: Vec<f64>, phase: Vec<f64>) -> Result<Self> {
        positive(period, "period")?;
        if !t0.is_finite() {
            return Err(Error::NotFinite {
                argument: "t0",
                detail: detail!("{t0}"),
            });
        }
        shape("phase", rate.len(), phase.len())?;
        finite_all(&rate, "rate")?;
        finite_all(&phase, "phase")?;
        Ok(ClockModel {
            period,
            t0,
            rate,
            phase,
            drift_t: vec![],
            drift: vec![],
        })
    }

    /// The model with a common drift through the knots `(drift_t, drift)`.
    ///
    /// # Errors
    /// Knots of different lengths, not finite, or times not strictly increasing.
    pub fn with_drift(mut self, drift_t: Vec<f64>, drift: Vec<f64>) -> Result<Self> {
        shape("drift", drift_t.len(), drift.len())?;
        finite_all(&drift_t, "drift_t")?;
        finite_all(&drift, "drift")?;
        if let Some(i) = drift_t.windows(2).position(|w| w[1] <= w[0]) {
            return Err(Error::InvalidGeometry {
                argument: "drift_t",
                reason: detail!("must be strictly increasing (element {})", i + 1),
            });
        }
        self.drift_t = drift_t;
        self.drift = drift;
        Ok(self)
    }

    /// Number of clocks `K`.
    pub fn n_clocks(&self) -> usize {
        self.rate.len()
    }

    /// The common drift at `t`, cycles.
    pub fn drift_at(&self, t: f64) -> f64 {
        let (kt, kd) = (&self.drift_t, &self.drift);
        match kt.len() {
            0 => 0.0,
            _ if t <= kt[0] => kd[0],
            n if t >= kt[n - 1] => kd[n - 1],
            _ => {
                let i = kt.partition_point(|&x| x <= t) - 1;
                let u = (t - kt[i]) / (kt[i + 1] - kt[i]);
                kd[i] + u * (kd[i + 1] - kd[i])
            }
        }
    }

    /// The unwrapped phase of clock `c` at `t`, cycles: `phase_c + rate_c (t - t0) + drift(t)`.
    pub fn cycles(&self, c: usize, t: f64) -> f64 {
        self.phase[c] + self.rate[c] * (t - self.t0) + self.drift_at(t)
    }

    /// The age of clock `c`'s sample at record time `t`, s, in `[0, P)`.
    pub fn age(&self, c: usize, t: f64) -> f64 {
        self.period * frac(self.cycles(c, t))
    }

    /// The ages of every clock at every time, `(n, K)` row-major, s.
    ///
    /// # Errors
    /// `out` of another length than `t.len() * K`.
    pub fn ages_into(&self, t: &[f64], out: &mut [f64]) -> Result<()> {
        let k = self.n_clocks();
        shape("out", t.len() * k, out.len())?;
        for (row, &tt) in out.chunks_exact_mut(k.max(1)).zip(t) {
            let d = self.drift_at(tt);
            for (c, v) in row.iter_mut().enumerate() {
                *v = self.period * frac(self.phase[c] + self.rate[c] * (tt - self.t0) + d);
            }
        }
        Ok(())
    }
}

/// The sufficient statistics of the timing cost of a recording (see the module docs):
/// per record `|e|^2` and `h_c = U_c^T e`, and the constant `Q_cc' = U_c^T U_c'`.
#[derive(Debug, Clone)]
pub struct ClockData {
    k: usize,
    t: Vec<f64>,
    valid: Vec<bool>,
    ee: Vec<f64>,
    h: Vec<Vec3>,
    q: Vec<Mat3>,
    start: Vec<Vec3>,
    ridge: f64,
}

impl ClockData {
    /// The statistics of `n` records of `M` channels.
    ///
    /// * `t` (n) record times, s; `y` (n, M) row-major samples; `valid` (n) which records to use
    ///   (a record with a non-finite sample is left out too);
    /// * `common` (M, q) row-major: the model every channel shares (projected out);
    /// * `directions` (M, 3): along what each channel senses the 3-vector rate of change `x`;
    /// * `clock` (M): the clock of each channel, `0 .. K`;
    /// * `start_from` (q): which column of the common model's coefficients (the first of three)
    ///   differenced over time gives the first guess of `x` (the gyros: the mean rate);
    /// * `ridge`: weight of that first guess against the data when `x` is solved for given the
    ///   ages (noise variance / variance of the guess; 0: the data alone).
    ///
    /// # Errors
    /// Shapes that do not fit, clock indices out of range, non-finite geometry, a common model
    /// that leaves nothing of the channels, fewer than 3 usable records.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        t: &[f64],
        y: &[f64],
        valid: &[bool],
        m: usize,
        common: &[f64],
        q: usize,
        directions: &[f64],
        clock: &[usize],
        start_from: usize,
        ridge: f64,
    ) -> Result<Self> {
        let n = t.len();
        shape("y", n * m, y.len())?;
        shape("valid", n, valid.len())?;
        shape("common", m * q, common.len())?;
        shape("directions", m * 3, directions.len())?;
        shape("clock", m, clock.len())?;
        finite_all(t, "t")?;
        finite_all(common, "common")?;
        finite_all(directions, "directions")?;
        if ridge.is_nan() || ridge < 0.0 {
            return Err(Error::OutOfRange {
                argument: "ridge",
                requirement: "non-negative",
                value: ridge,
            });
        }
        if start_from + 3 > q {
            return Err(Error::OutOfRange {
                argument: "start_from",
                requirement: "the first of three columns of the common model",
                value: start_from as f64,
            });
        }
        let k = clock.iter().max().map_or(0, |&c| c + 1);
        if k == 0 || m == 0 {
            return Err(Error::Unsupported("timing: no channels".into()));
        }
        let h_mat = DMatrix::from_row_slice(m, q, common);
        let pinv = h_mat
            .clone()
            .pseudo_inverse(1e-10)
            .map_err(|_| Error::NoConvergence {
                what: "pseudo-inverse of the common model",
            })?;
        let proj = DMatrix::<f64>::identity(m, m) - &h_mat * &pinv;
        // U_c = P_H B_c D (M x 3 per clock)
        let mut u = vec![DMatrix::<f64>::zeros(m, 3); k];
        for (c, uc) in u.iter_mut().enumerate() {
            let mut bd = DMatrix::<f64>::zeros(m, 3);
            for j in (0..m).filter(|&j| clock[j] == c) {
                for a in 0..3 {
                    bd[(j, a)] = directions[3 * j + a];
                }
            }
            *uc = &proj * bd;
        }
        let mut qm = vec![Mat3::zeros(); k * k];
        let mut scale = 0.0;
        for c in 0..k {
            for d in 0..k {
                let p = u[c].transpose() * &u[d];
                qm[c * k + d] = Mat3::from_iterator(p.iter().copied());
            }
            scale += qm[c * k + c].trace();
        }
        if scale <= 0.0 {
            return Err(Error::Unsupported(
                "timing: the common model explains every channel; no clock can be seen".into(),
            ));
        }
        let mut ee = vec![0.0; n];
        let mut h = vec![Vec3::zeros(); n * k];
        let mut coef = vec![Vec3::zeros(); n];
        let mut ok = vec![false; n];
        // Per record, into buffers made once: `e = P y`, `h_c = U_c^T e` for every clock at
        // once (the U_c^T stacked, 3K x M), and the three coefficients of the first guess.
        let mut ut = DMatrix::<f64>::zeros(3 * k, m);
        for (c, uc) in u.iter().enumerate() {
            ut.view_mut((3 * c, 0), (3, m)).copy_from(&uc.transpose());
        }
        let guess_rows = pinv.rows(start_from, 3).into_owned();
        let mut yk = nalgebra::DVector::<f64>::zeros(m);
        let mut e = nalgebra::DVector::<f64>::zeros(m);
        let mut hk = nalgebra::DVector::<f64>::zeros(3 * k);
        let mut cf = nalgebra::DVector::<f64>::zeros(3);
        for r in 0..n {
            let row = &y[r * m..(r + 1) * m];
            if !valid[r] || !row.iter().all(|v| v.is_finite()) {
                continue;
            }
            ok[r] = true;
            yk.copy_from_slice(row);
            e.gemv(1.0, &proj, &yk, 0.0);
            ee[r] = e.norm_squared();
            hk.gemv(1.0, &ut, &e, 0.0);
            for c in 0..k {
                h[r * k + c] = Vec3::new(hk[3 * c], hk[3 * c + 1], hk[3 * c + 2]);
            }
            cf.gemv(1.0, &guess_rows, &yk, 0.0);
            coef[r] = Vec3::new(cf[0], cf[1], cf[2]);
        }
        if ok.iter().filter(|&&b| b).count() < 3 {
            return Err(Error::Unsupported(
                "timing: fewer than 3 usable records".into(),
            ));
        }
        // First guess of x: central differences of the common coefficients between usable
        // neighbours (zero where a neighbour is missing).
        let mut start = vec![Vec3::zeros(); n];
        for r in 1..n.saturating_sub(1) {
            if ok[r - 1] && ok[r] && ok[r + 1] {
                start[r] = (coef[r + 1] - coef[r - 1]) / (t[r + 1] - t[r - 1]);
            }
        }
        Ok(ClockData {
            k,
            t: t.to_vec(),
            valid: ok,
            ee,
            h,
            q: qm,
            start,
            ridge: ridge.max(1e-12 * scale),
        })
    }

    /// Number of clocks `K`.
    pub fn n_clocks(&self) -> usize {
        self.k
    }

    /// Number of records.
    pub fn n(&self) -> usize {
        self.t.len()
    }

    /// Which records are used.
    pub fn valid(&self) -> &[bool] {
        &self.valid
    }

    /// The normal matrix and right side of `x` in record `r` for ages `a` (K).
    fn normal(&self, r: usize, a: &[f64]) -> (Mat3, Vec3) {
        let k = self.k;
        let mut nm = Mat3::identity() * self.ridge;
        let mut rhs = self.start[r] * self.ridge;
        for c in 0..k {
            rhs -= self.h[r * k + c] * a[c];
            for d in 0..k {
                nm += self.q[c * k + d] * (a[c] * a[d]);
            }
        }
        (nm, rhs)
    }

    /// The cost of record `r` for ages `a` (K), with `x` solved for: `|e + sum a_c U_c x|^2`
    /// (plus the ridge term), and that `x`.
    pub fn record_cost(&self, r: usize, a: &[f64]) -> (f64, Vec3) {
        let (nm, rhs) = self.normal(r, a);
        let x = solve_rate_of_change(nm, &rhs);
        let k = self.k;
        // |e + sum a U x|^2 = ee + 2 x.sum(a h) + x^T (sum a a Q) x
        let ah = self.h[r * k..(r + 1) * k]
            .iter()
            .zip(a)
            .fold(Vec3::zeros(), |s, (h, &ac)| s + h * ac);
        let quad = x.dot(&((nm - Mat3::identity() * self.ridge) * x));
        let d = x - self.start[r];
        (
            self.ee[r] + 2.0 * x.dot(&ah) + quad + self.ridge * d.norm_squared(),
            x,
        )
    }

    /// The rate of change `x` of record `r` for ages `a` (K), as [`ClockData::record_cost`]
    /// solves it.
    fn record_rate_of_change(&self, r: usize, a: &[f64]) -> Vec3 {
        let (nm, rhs) = self.normal(r, a);
        solve_rate_of_change(nm, &rhs)
    }

    /// The summed cost over the usable records for ages `(n, K)` row-major, and without the
    /// timing term (every age equal).
    pub fn cost(&self, ages: &[f64]) -> Result<f64> {
        shape("ages", self.n() * self.k, ages.len())?;
        Ok((0..self.n())
            .filter(|&r| self.valid[r])
            .map(|r| self.record_cost(r, &ages[r * self.k..(r + 1) * self.k]).0)
            .sum())
    }

    /// The residual per degree of freedom of the channels with the ages modelled: `sum |e +
    /// sum a U x|^2` over the usable records (the ridge term left out) / records.
    pub fn residual_power(&self, ages: &[f64]) -> Result<f64> {
        shape("ages", self.n() * self.k, ages.len())?;
        let mut s = 0.0;
        let mut cnt = 0usize;
        for r in (0..self.n()).filter(|&r| self.valid[r]) {
            let a = &ages[r * self.k..(r + 1) * self.k];
            let (c, x) = self.record_cost(r, a);
            s += c - self.ridge * (x - self.start[r]).norm_squared();
            cnt += 1;
        }
        Ok(s / cnt.max(1) as f64)
    }

    /// The residual power per record without the timing term: `sum |e|^2 / records` (what the
    /// common model leaves).
    pub fn residual_power_without(&self) -> f64 {
        let (s, c) = (0..self.n())
            .filter(|&r| self.valid[r])
            .fold((0.0, 0usize), |acc, r| (acc.0 + self.ee[r], acc.1 + 1));
        s / c.max(1) as f64
    }

    /// The rate of change `x` of every record for ages `(n, K)`, `(n, 3)` row-major (zero in
    /// records not used).
    pub fn rate_of_change(&self, ages: &[f64]) -> Result<Vec<f64>> {
        shape("ages", self.n() * self.k, ages.len())?;
        let mut out = vec![0.0; 3 * self.n()];
        for r in (0..self.n()).filter(|&r| self.valid[r]) {
            let x = self.record_rate_of_change(r, &ages[r * self.k..(r + 1) * self.k]);
            out[3 * r..3 * r + 3].copy_from_slice(x.as_slice());
        }
        Ok(out)
    }

    /// The channels `y` (n, M) row-major, sampled at the ages `(n, K)`, moved to the record
    /// time to first order: `y_k(t) = y_k(t - a_c) + a_c d_k . x`, `c` the clock of channel `k`,
    /// `d_k` its direction (`directions`, (M, 3)) and `x` the record's rate of change fitted
    /// with the common model ([`ClockData::rate_of_change`]; for accelerometers the rate of
    /// change of the specific force, what explains most of a chip's age). Records this data
    /// does not use are returned as they are.
    ///
    /// ```text
    /// y_k(t) = y_k(t - a_c) + a_c d_k . x + O(a_c |d/dt (W r_k)|, a_c^2)
    /// ```
    ///
    /// # Errors
    /// Shapes that do not fit these statistics, clocks out of range.
    pub fn at_record_time(
        &self,
        y: &[f64],
        directions: &[f64],
        clock: &[usize],
        ages: &[f64],
    ) -> Result<Vec<f64>> {
        let (n, k) = (self.n(), self.k);
        let m = clock.len();
        shape("y", n * m, y.len())?;
        shape("directions", m * 3, directions.len())?;
        shape("ages", n * k, ages.len())?;
        if let Some(&c) = clock.iter().find(|&&c| c >= k) {
            return Err(Error::OutOfRange {
                argument: "clock",
                requirement: "below the number of clocks",
                value: c as f64,
            });
        }
        let mut out = y.to_vec();
        for r in (0..n).filter(|&r| self.valid[r]) {
            let a = &ages[r * k..(r + 1) * k];
            let x = self.record_rate_of_change(r, a);
            for (j, v) in out[r * m..(r + 1) * m].iter_mut().enumerate() {
                let d = Vec3::new(
                    directions[3 * j],
                    directions[3 * j + 1],
                    directions[3 * j + 2],
                );
                *v += a[clock[j]] * d.dot(&x);
            }
        }
        Ok(out)
    }

    /// Costs over `records` of clock `c` at each of `out.len()` alternatives, clock `c` of
    /// record `i` at age `age_c(i, j)` in alternative `j`, the other clocks at `ages`: the
    /// sums of [`ClockData::record_cost`]. The part of each record's normal equations without
    /// clock `c` is formed once, so an alternative costs a 3 x 3 solve.
    fn clock_costs(
        &self,
        records: &[usize],
        ages: &[f64],
        c: usize,
        age_c: impl Fn(usize, usize) -> f64,
        out: &mut [f64],
    ) {
        let k = self.k;
        out.fill(0.0);
        for (i, &r) in records.iter().enumerate() {
            let a = &ages[r * k..(r + 1) * k];
            let h = &self.h[r * k..(r + 1) * k];
            // nm(a_c) = rest + a_c lin + a_c^2 Q_cc, rhs(a_c) = rhs0 - a_c h_c.
            let mut rest = Mat3::zeros();
            let mut lin = Mat3::zeros();
            let mut ah0 = Vec3::zeros();
            for d in (0..k).filter(|&d| d != c) {
                ah0 += h[d] * a[d];
                lin += (self.q[c * k + d] + self.q[d * k + c]) * a[d];
                for e in (0..k).filter(|&e| e != c) {
                    rest += self.q[d * k + e] * (a[d] * a[e]);
                }
            }
            let qcc = self.q[c * k + c];
            let start = self.start[r];
            for (j, o) in out.iter_mut().enumerate() {
                let ac = age_c(i, j);
                let quad = rest + lin * ac + qcc * (ac * ac);
                let ah = ah0 + h[c] * ac;
                let nm = quad + Mat3::identity() * self.ridge;
                let rhs = start * self.ridge - ah;
                let x = nm.cholesky().map_or(Vec3::zeros(), |ch| ch.solve(&rhs));
                let d = x - start;
                *o += self.ee[r]
                    + 2.0 * x.dot(&ah)
                    + x.dot(&(quad * x))
                    + self.ridge * d.norm_squared();
            }
        }
    }
}

/// Options of [`fit_clocks`] and [`track_clocks`].
#[derive(Debug, Clone, PartialEq)]
pub struct ClockOptions {
    /// The chips' internal sample period `P`, s.
    pub period: f64,
    /// Rates searched by [`fit_clocks`], cycles/s: `rate_min ..= rate_max` in steps of `rate_step`.
    pub rate_min: f64,
    /// See `rate_min`.
    pub rate_max: f64,
    /// See `rate_min`.
    pub rate_step: f64,
    /// Length of the windows of the drift (a common phase per window), s.
    pub window: f64,
    /// Rounds of the circular fit in [`fit_clocks`].
    pub rounds: usize,
    /// Half-width of the common rates searched by [`track_clocks`] around the given one, cycles/s.
    pub common_rate_span: f64,
}

impl Default for ClockOptions {
    fn default() -> Self {
        ClockOptions {
            period: 1e-3,
            rate_min: -5.0,
            rate_max: 5.0,
            rate_step: 0.002,
            window: 4.0,
            rounds: 4,
            common_rate_span: 0.2,
        }
    }
}

impl ClockOptions {
    fn check(&self) -> Result<()> {
        positive(self.period, "period")?;
        positive(self.rate_step, "rate_step")?;
        positive(self.window, "window")?;
        if !(self.rate_min.is_finite()
            && self.rate_max.is_finite()
            && self.rate_max > self.rate_min)
        {
            return Err(Error::OutOfRange {
                argument: "rate_max",
                requirement: "finite and above rate_min",
                value: self.rate_max,
            });
        }
        if !(self.common_rate_span.is_finite() && self.common_rate_span >= 0.0) {
            return Err(Error::OutOfRange {
                argument: "common_rate_span",
                requirement: "non-negative and finite",
                value: self.common_rate_span,
            });
        }
        Ok(())
    }
}

/// Clocks fitted to a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct ClockFit {
    /// The fitted model (rates, phases at `t0`, common drift).
    pub model: ClockModel,
    /// Standard deviation of each rate, cycles/s (from the scatter of the per-window phases
    /// about the model).
    pub rate_std: Vec<f64>,
    /// Standard deviation of each phase at `t0`, cycles.
    pub phase_std: Vec<f64>,
    /// Centre of each window, s.
    pub window_t: Vec<f64>,
    /// Phase of each clock in each window less the model's, cycles, `(windows, K)` row-major
    /// (NaN for a window without usable records).
    pub window_phase: Vec<f64>,
    /// Residual power per record with the fitted ages and without the timing term (see
    /// [`ClockData::residual_power`] and [`ClockData::residual_power_without`]).
    pub residual: (f64, f64),
    /// Records used.
    pub records: usize,
}

fn model_ages(model: &ClockModel, t: &[f64]) -> Vec<f64> {
    let mut a = vec![0.0; t.len() * model.n_clocks()];
    // Shapes agree by construction.
    let _ = model.ages_into(t, &mut a);
    a
}

/// The windows of the usable records: `(centre, records)`.
fn windows(data: &ClockData, length: f64) -> Vec<(f64, Vec<usize>)> {
    let mut out: Vec<(f64, Vec<usize>)> = vec![];
    let used: Vec<usize> = (0..data.n()).filter(|&r| data.valid[r]).collect();
    if used.is_empty() {
        return out;
    }
    let t0 = data.t[used[0]];
    for &r in &used {
        let w = ((data.t[r] - t0) / length).floor() as usize;
        while out.len() <= w {
            let c = t0 + (out.len() as f64 + 0.5) * length;
            out.push((c, vec![]));
        }
        out[w].1.push(r);
    }
    out.retain(|(_, rs)| rs.len() >= 3);
    out
}

/// One-dimensional search of the phase offset of clock `c` in `records`: the offset in
/// `centre - span ..= centre + span` cycles (steps of `step`) with the least cost, refined by
/// a parabola.
#[allow(clippy::too_many_arguments)]
fn search_offset(
    data: &ClockData,
    model: &ClockModel,
    ages: &[f64],
    c: usize,
    records: &[usize],
    centre: f64,
    span: f64,
    step: f64,
) -> f64 {
    let steps = (span / step).round() as i64;
    let mut costs = vec![0.0; (2 * steps + 1) as usize];
    let offset = |j: usize| centre + (j as i64 - steps) as f64 * step;
    data.clock_costs(
        records,
        ages,
        c,
        |i, j| model.period * frac(model.cycles(c, data.t[records[i]]) + offset(j)),
        &mut costs,
    );
    let j = costs
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(j, _)| j);
    let mut off = offset(j);
    if j > 0 && j + 1 < costs.len() {
        let (a, b, cc) = (costs[j - 1], costs[j], costs[j + 1]);
        let den = a - 2.0 * b + cc;
        if den > 0.0 {
            off += 0.5 * step * (a - cc) / den;
        }
    }
    off
}

/// Least-squares line through per-window phases: per clock `(slope, intercept at t0)` and the
/// common residual per window (the drift, with zero mean and zero slope), and per clock the
/// standard deviations of the slope and intercept from the scatter about line and drift.
#[allow(clippy::type_complexity)]
fn lines(
    window_t: &[f64],
    phase: &[f64],
    k: usize,
    t0: f64,
) -> (Vec<(f64, f64, f64, f64)>, Vec<f64>) {
    let nw = window_t.len();
    let mut fits = vec![];
    let mut all_pts = vec![];
    let mut resid = vec![f64::NAN; nw * k];
    for c in 0..k {
        let pts: Vec<(f64, f64)> = (0..nw)
            .filter(|&w| phase[w * k + c].is_finite())
            .map(|w| (window_t[w] - t0, phase[w * k + c]))
            .collect();
        let m = pts.len() as f64;
        let (tb, pb) = pts
            .iter()
            .fold((0.0, 0.0), |s, p| (s.0 + p.0 / m, s.1 + p.1 / m));
        let stt: f64 = pts.iter().map(|p| (p.0 - tb).powi(2)).sum();
        let slope = if stt > 0.0 {
            pts.iter().map(|p| (p.0 - tb) * (p.1 - pb)).sum::<f64>() / stt
        } else {
            0.0
        };
        let icpt = pb - slope * tb;
        for w in 0..nw {
            if phase[w * k + c].is_finite() {
                resid[w * k + c] = phase[w * k + c] - icpt - slope * (window_t[w] - t0);
            }
        }
        fits.push((slope, icpt, stt, m));
        all_pts.push(pts);
    }
    let drift: Vec<f64> = (0..nw)
        .map(|w| {
            let v: Vec<f64> = (0..k)
                .map(|c| resid[w * k + c])
                .filter(|x| x.is_finite())
                .collect();
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        })
        .collect();
    let mut out = vec![];
    for (c, (&(slope, icpt, stt, m), pts)) in fits.iter().zip(&all_pts).enumerate() {
        let ss: f64 = (0..nw)
            .filter(|&w| resid[w * k + c].is_finite())
            .map(|w| (resid[w * k + c] - drift[w]).powi(2))
            .sum();
        let sd = if m > 2.0 {
            (ss / (m - 2.0)).sqrt()
        } else {
            f64::NAN
        };
        let (tb, _) = pts.iter().fold((0.0, 0.0), |s, p| (s.0 + p.0 / m, 0.0));
        let rate_sd = if stt > 0.0 { sd / stt.sqrt() } else { f64::NAN };
        let icpt_sd = if stt > 0.0 {
            sd * (1.0 / m + tb * tb / stt).sqrt()
        } else {
            f64::NAN
        };
        out.push((slope, icpt, rate_sd, icpt_sd));
    }
    (out, drift)
}

/// `x` from the normal equations of a record (zero where they are singular).
fn solve_rate_of_change(nm: Mat3, rhs: &Vec3) -> Vec3 {
    nm.cholesky().map_or(Vec3::zeros(), |ch| ch.solve(rhs))
}

/// Refines `model` per window: each clock's phase offset in each window (a local search),
/// then per clock a line (rate and phase) and the common drift through the windows' offsets;
/// the standard deviations from the scatter about the line and drift.
fn refine(
    data: &ClockData,
    mut model: ClockModel,
    opts: &ClockOptions,
    span: f64,
    keep_going: KeepGoing<'_>,
) -> Result<ClockFit> {
    let k = data.k;
    let wins = windows(data, opts.window);
    let nw = wins.len();
    let mut phase = vec![f64::NAN; nw * k];
    for _ in 0..2 {
        let ages = model_ages(&model, &data.t);
        for (w, (_, recs)) in wins.iter().enumerate() {
            check(keep_going)?;
            let mut local = ages.clone();
            for _sweep in 0..2 {
                for c in 0..k {
                    let off = search_offset(data, &model, &local, c, recs, 0.0, span, span / 20.0);
                    phase[w * k + c] = off;
                    for &r in recs {
                        local[r * k + c] = model.period * frac(model.cycles(c, data.t[r]) + off);
                    }
                }
            }
        }
        let wt: Vec<f64> = wins.iter().map(|w| w.0).collect();
        let (fits, drift) = lines(&wt, &phase, k, model.t0);
        for (c, f) in fits.iter().enumerate() {
            model.rate[c] += f.0;
            model.phase[c] = frac(model.phase[c] + f.1);
        }
        let old: Vec<f64> = wt.iter().map(|&t| model.drift_at(t)).collect();
        let new: Vec<f64> = old.iter().zip(&drift).map(|(a, b)| a + b).collect();
        model.drift_t = wt.clone();
        model.drift = new;
    }
    // The scatter of the last round's offsets about its lines and drift.
    let wt: Vec<f64> = wins.iter().map(|w| w.0).collect();
    let (fits, _) = lines(&wt, &phase, k, model.t0);
    let ages = model_ages(&model, &data.t);
    let records = data.valid.iter().filter(|&&b| b).count();
    let window_phase = phase;
    Ok(ClockFit {
        rate_std: fits.iter().map(|f| f.2).collect(),
        phase_std: fits.iter().map(|f| f.3).collect(),
        residual: (
            data.residual_power(&ages).unwrap_or(f64::NAN),
            data.residual_power_without(),
        ),
        window_t: wt,
        window_phase,
        model,
        records,
    })
}

/// Fits the clocks' rates and phases (and the drift) to data whose first guess of the rate of
/// change is usable (the gyros), with no prior knowledge of the clocks.
///
/// Rounds of: per clock, from the other clocks' current ages and the current `x`, one age per
/// record (least squares, weight `|U_c x|^2`); a circular fit `max_rate |sum_r w_r exp(2 pi i
/// (age_r / P - rate t_r))|` (over the whole rate grid in the first round, near the current
/// rate after), whose angle is the phase; then `x` again from the new ages. Last, a search per
/// window ([`ClockOptions::window`]) of each clock's phase offset, a line per clock through
/// them and the common drift.
///
/// # Errors
/// Bad options; no usable record.
pub fn fit_clocks(data: &ClockData, opts: &ClockOptions) -> Result<ClockFit> {
    fit_clocks_with(data, opts, &mut never())
}

/// [`fit_clocks`], calling `keep_going` between slices of the work ([`crate::interrupt`]).
///
/// # Errors
/// As [`fit_clocks`]; [`Error::Interrupted`] when `keep_going` says stop.
pub fn fit_clocks_with(
    data: &ClockData,
    opts: &ClockOptions,
    keep_going: KeepGoing<'_>,
) -> Result<ClockFit> {
    opts.check()?;
    let k = data.k;
    let n = data.n();
    let p = opts.period;
    let used: Vec<usize> = (0..n).filter(|&r| data.valid[r]).collect();
    let t0 = data.t[used[0]];
    let mut model = ClockModel::new(p, t0, vec![0.0; k], vec![0.5; k])?;
    let mut ages = vec![0.5 * p; n * k];
    let mut x: Vec<Vec3> = data.start.clone();
    let n_rates = ((opts.rate_max - opts.rate_min) / opts.rate_step).floor() as usize + 1;
    let mut obs = vec![0.0; used.len()];
    let mut wt = vec![0.0; used.len()];
    for round in 0..opts.rounds.max(1) {
        for c in 0..k {
            for (i, &r) in used.iter().enumerate() {
                let xr = x[r];
                let qcc = xr.dot(&(data.q[c * k + c] * xr));
                let mut lin = xr.dot(&data.h[r * k + c]);
                for d in (0..k).filter(|&d| d != c) {
                    lin += ages[r * k + d] * xr.dot(&(data.q[c * k + d] * xr));
                }
                if qcc > 0.0 {
                    obs[i] = -lin / qcc;
                    wt[i] = qcc;
                } else {
                    obs[i] = 0.0;
                    wt[i] = 0.0;
                }
            }
            let (lo, step, count) = if round == 0 {
                (opts.rate_min, opts.rate_step, n_rates)
            } else {
                let fine = opts.rate_step / 20.0;
                (model.rate[c] - 20.0 * fine, fine, 41)
            };
            let (rate, phase) = circular_fit(
                &data.t,
                &used,
                &obs,
                &wt,
                (p, t0),
                (lo, step, count),
                keep_going,
            )?;
            model.rate[c] = rate;
            model.phase[c] = phase;
            for &r in &used {
                ages[r * k + c] = model.age(c, data.t[r]);
            }
        }
        for &r in &used {
            x[r] = data.record_rate_of_change(r, &ages[r * k..(r + 1) * k]);
        }
    }
    refine(data, model, opts, 0.25, keep_going)
}

/// `argmax_rate |sum_i w_i exp(2 pi i (obs_i / P - rate (t_r - t0)))|` over `count` rates from
/// `lo` in steps of `step` (`grid = (lo, step, count)`, `p, t0 = clock`), and the phase
/// (cycles) at the best rate.
fn circular_fit(
    t: &[f64],
    used: &[usize],
    obs: &[f64],
    wt: &[f64],
    (p, t0): (f64, f64),
    (lo, step, count): (f64, f64, usize),
    keep_going: KeepGoing<'_>,
) -> Result<(f64, f64)> {
    // z_i rotated by exp(-2 pi i lo dt) and stepped by exp(-2 pi i step dt) per rate.
    let z: Vec<(f64, f64)> = used
        .iter()
        .enumerate()
        .map(|(i, &r)| {
            let a = TAU * (obs[i] / p - lo * (t[r] - t0));
            (wt[i] * a.cos(), wt[i] * a.sin())
        })
        .collect();
    let rot: Vec<(f64, f64)> = used
        .iter()
        .map(|&r| {
            let a = -TAU * step * (t[r] - t0);
            (a.cos(), a.sin())
        })
        .collect();
    let mut cur = z;
    let mut best = (f64::NEG_INFINITY, 0.0, 0.0);
    // Rates per check of `keep_going`: about `CHECK_EVERY^2` record rotations (a millisecond).
    let every = (CHECK_EVERY * CHECK_EVERY / used.len().max(1)).max(1);
    for j in 0..count {
        if j % every == 0 {
            check(keep_going)?;
        }
        let (mut sr, mut si) = (0.0, 0.0);
        for v in &cur {
            sr += v.0;
            si += v.1;
        }
        let mag = sr * sr + si * si;
        if mag > best.0 {
            best = (mag, lo + j as f64 * step, si.atan2(sr) / TAU);
        }
        for (v, r) in cur.iter_mut().zip(&rot) {
            *v = (v.0 * r.0 - v.1 * r.1, v.0 * r.1 + v.1 * r.0);
        }
    }
    Ok((best.1, frac(best.2)))
}

/// Tracks the clocks where their rate offsets are known (e.g. from the gyros of another
/// recording of the board), from any data (the accelerometers alone), window by window
/// ([`ClockOptions::window`]):
///
/// 1. an anchor, a window of much motion (the largest residual power of the common model)
///    with its neighbours: the rates `offsets + common`, the common rate searched within
///    [`ClockOptions::common_rate_span`] of `common_rate` in steps of [`COMMON_RATE_STEP`],
///    the phases searched (each clock in turn over a grid of 32 phases, from every clock at
///    phase 0, three sweeps);
/// 2. outward from the anchor, window by window, the offsets of every clock's phase from that
///    model, predicted by a line through the last four windows' offsets, then a shift common
///    to all searched over the whole cycle, then each clock within a quarter cycle of it: a
///    recording's rate offsets differ from the given ones by up to a few hundredths of a cycle
///    per second, whole cycles over a minute, and its common rate by tenths;
/// 3. per clock a line (its own rate and phase) and the common drift through the windows'
///    offsets, refined as in [`fit_clocks`].
///
/// Of the [`ANCHORS`] windows of the most motion tried as the anchor, the fit with the least
/// residual is kept (a search from one anchor can settle in a wrong minimum).
///
/// # Errors
/// Bad options, offsets of another length than the clocks, or no usable record.
pub fn track_clocks(
    data: &ClockData,
    offsets: &[f64],
    common_rate: f64,
    opts: &ClockOptions,
) -> Result<ClockFit> {
    track_clocks_with(data, offsets, common_rate, opts, &mut never())
}

/// [`track_clocks`], calling `keep_going` between slices of the work ([`crate::interrupt`]).
///
/// # Errors
/// As [`track_clocks`]; [`Error::Interrupted`] when `keep_going` says stop.
pub fn track_clocks_with(
    data: &ClockData,
    offsets: &[f64],
    common_rate: f64,
    opts: &ClockOptions,
    keep_going: KeepGoing<'_>,
) -> Result<ClockFit> {
    opts.check()?;
    let k = data.k;
    shape("offsets", k, offsets.len())?;
    finite_all(offsets, "offsets")?;
    if !common_rate.is_finite() {
        return Err(Error::NotFinite {
            argument: "common_rate",
            detail: detail!("{common_rate}"),
        });
    }
    let wins = windows(data, opts.window);
    let motion = |recs: &[usize]| recs.iter().map(|&r| data.ee[r]).sum::<f64>() / recs.len() as f64;
    let mut by_motion: Vec<usize> = (0..wins.len()).collect();
    by_motion.sort_by(|&a, &b| motion(&wins[b].1).total_cmp(&motion(&wins[a].1)));
    let mut best: Option<ClockFit> = None;
    for &anchor in by_motion.iter().take(ANCHORS) {
        let fit = track_from(
            data,
            &wins,
            anchor,
            (offsets, common_rate),
            opts,
            keep_going,
        )?;
        if best.as_ref().is_none_or(|b| fit.residual.0 < b.residual.0) {
            best = Some(fit);
        }
    }
    best.ok_or(Error::Unsupported("timing: no usable record".into()))
}

/// How many windows of the most motion [`track_clocks`] tries as the anchor.
pub const ANCHORS: usize = 3;

/// [`track_clocks`] from the window `anchor`.
fn track_from(
    data: &ClockData,
    wins: &[(f64, Vec<usize>)],
    anchor: usize,
    (offsets, common_rate): (&[f64], f64),
    opts: &ClockOptions,
    keep_going: KeepGoing<'_>,
) -> Result<ClockFit> {
    let k = data.k;
    let p = opts.period;
    let t0 = wins[anchor].0;
    let block: Vec<usize> = wins[anchor.saturating_sub(1)..(anchor + 2).min(wins.len())]
        .iter()
        .flat_map(|w| w.1.iter().copied())
        .step_by(2)
        .collect();
    let model = anchor_model(data, &block, (offsets, common_rate), t0, opts, keep_going)?;

    // Each window's offsets, outward from the anchor.
    let nw = wins.len();
    let mut phase = vec![f64::NAN; nw * k];
    // Only a window's own records are read by its searches: they are set in `local` and put
    // back afterwards.
    let base = model_ages(&model, &data.t);
    let mut local = base.clone();
    let order = (anchor..nw).chain((0..anchor).rev());
    for w in order {
        check(keep_going)?;
        let step_dir: isize = if w >= anchor { -1 } else { 1 };
        let mut centre = vec![0.0; k];
        for (c, cen) in centre.iter_mut().enumerate() {
            *cen = predicted_offset(wins, &phase, k, c, w, step_dir);
        }
        // A common shift first (over the whole cycle: the prediction's common rate may be
        // off), then each clock near it.
        let shift = common_shift(data, &model, &wins[w].1, &centre);
        for (c, cen) in centre.iter_mut().enumerate() {
            *cen += shift;
            for &r in &wins[w].1 {
                local[r * k + c] = p * frac(model.cycles(c, data.t[r]) + *cen);
            }
        }
        for _sweep in 0..2 {
            for c in 0..k {
                let off =
                    search_offset(data, &model, &local, c, &wins[w].1, centre[c], 0.25, 0.0125);
                phase[w * k + c] = off;
                for &r in &wins[w].1 {
                    local[r * k + c] = p * frac(model.cycles(c, data.t[r]) + off);
                }
            }
        }
        for &r in &wins[w].1 {
            local[r * k..(r + 1) * k].copy_from_slice(&base[r * k..(r + 1) * k]);
        }
    }
    let wt: Vec<f64> = wins.iter().map(|w| w.0).collect();
    let (fits, drift) = lines(&wt, &phase, k, t0);
    let mut model = model;
    for (c, f) in fits.iter().enumerate() {
        model.rate[c] += f.0;
        model.phase[c] = frac(model.phase[c] + f.1);
    }
    model.drift_t = wt;
    model.drift = drift;
    refine(data, model, opts, 0.25, keep_going)
}

/// The shift in `-0.5 .. 0.5` cycles (a grid of 40, refined by a parabola) common to every
/// clock's offset `centre` with the least cost over `records`.
fn common_shift(data: &ClockData, model: &ClockModel, records: &[usize], centre: &[f64]) -> f64 {
    let k = data.k;
    let grid = 40usize;
    let mut a = vec![0.0; k];
    let costs: Vec<f64> = (0..grid)
        .map(|g| {
            let shift = g as f64 / grid as f64 - 0.5;
            records
                .iter()
                .map(|&r| {
                    for (c, v) in a.iter_mut().enumerate() {
                        *v = model.period * frac(model.cycles(c, data.t[r]) + centre[c] + shift);
                    }
                    data.record_cost(r, &a).0
                })
                .sum()
        })
        .collect();
    let j = costs
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))
        .map_or(0, |(j, _)| j);
    let (lo, hi) = (costs[(j + grid - 1) % grid], costs[(j + 1) % grid]);
    let den = lo - 2.0 * costs[j] + hi;
    let frac_step = if den > 0.0 {
        0.5 * (lo - hi) / den
    } else {
        0.0
    };
    (j as f64 + frac_step) / grid as f64 - 0.5
}

/// The step of the common rates [`track_clocks`] searches, cycles/s.
pub const COMMON_RATE_STEP: f64 = 0.02;

/// The model of the anchor `records`: rates `offsets + common`, the common rate and the
/// phases at `t0` searched (see [`track_clocks`]).
fn anchor_model(
    data: &ClockData,
    records: &[usize],
    (offsets, common_rate): (&[f64], f64),
    t0: f64,
    opts: &ClockOptions,
    keep_going: KeepGoing<'_>,
) -> Result<ClockModel> {
    let k = data.k;
    let p = opts.period;
    let grid = 32usize;
    let n_common = if opts.common_rate_span > 0.0 {
        (2.0 * opts.common_rate_span / COMMON_RATE_STEP).round() as usize + 1
    } else {
        1
    };
    let mut best: Option<(f64, ClockModel)> = None;
    let mut costs = vec![0.0; grid];
    for jr in 0..n_common {
        check(keep_going)?;
        let cr = common_rate - opts.common_rate_span + jr as f64 * COMMON_RATE_STEP;
        let rates: Vec<f64> = offsets.iter().map(|o| o + cr).collect();
        let mut model = ClockModel::new(p, t0, rates, vec![0.0; k])?;
        let mut ages = model_ages(&model, &data.t);
        let mut cost = f64::INFINITY;
        for _sweep in 0..3 {
            for c in 0..k {
                let rate = model.rate[c];
                data.clock_costs(
                    records,
                    &ages,
                    c,
                    |i, g| p * frac(g as f64 / grid as f64 + rate * (data.t[records[i]] - t0)),
                    &mut costs,
                );
                let g = costs
                    .iter()
                    .enumerate()
                    .min_by(|a, b| a.1.total_cmp(b.1))
                    .map_or(0, |(g, _)| g);
                let bc = (costs[g], g as f64 / grid as f64);
                model.phase[c] = bc.1;
                cost = bc.0;
                for &r in records {
                    ages[r * k + c] = model.age(c, data.t[r]);
                }
            }
        }
        if best.as_ref().is_none_or(|b| cost < b.0) {
            best = Some((cost, model));
        }
    }
    best.map(|b| b.1)
        .ok_or(Error::Unsupported("timing: no usable record".into()))
}

/// The offset of clock `c` in window `w` predicted from the windows already tracked on the
/// side `step` (-1: earlier, +1: later): a line through up to four of them, their value if one,
/// 0 if none.
fn predicted_offset(
    wins: &[(f64, Vec<usize>)],
    phase: &[f64],
    k: usize,
    c: usize,
    w: usize,
    step: isize,
) -> f64 {
    let pts: Vec<(f64, f64)> = (1..=4)
        .map(|i| w as isize + step * i)
        .take_while(|&j| j >= 0 && (j as usize) < wins.len())
        .map(|j| (wins[j as usize].0, phase[j as usize * k + c]))
        .take_while(|p| p.1.is_finite())
        .collect();
    match pts.len() {
        0 => 0.0,
        1 => pts[0].1,
        m => {
            let m = m as f64;
            let (tb, pb) = pts
                .iter()
                .fold((0.0, 0.0), |s, q| (s.0 + q.0 / m, s.1 + q.1 / m));
            let stt: f64 = pts.iter().map(|q| (q.0 - tb).powi(2)).sum();
            let slope = pts.iter().map(|q| (q.0 - tb) * (q.1 - pb)).sum::<f64>() / stt;
            pb + slope * (wins[w].0 - tb)
        }
    }
}

/// The rate of change of each channel's rotational term, `(n, M)` row-major, m/s^3:
///
/// ```text
/// d_k . d/dt [w x (w x r_k)] = d_k . (wdot x (w x r_k) + w x (wdot x r_k))
/// ```
///
/// (the tangential term's, `d_k . (wddot x r_k)`, left out), at the rates `omega` and their
/// derivatives `omega_dot` (`(n, 3)` each, rad/s and rad/s^2; a non-finite row gives 0): what
/// [`ClockData::at_record_time`] does not fit, to be moved first when an estimate of the motion
/// is known.
///
/// # Errors
/// Shapes that do not fit.
///
/// # Example
/// ```
/// use gfimu_core::timing::rotational_rate_of_change;
/// // Spinning at 10 rad/s about z, speeding up at 100 rad/s^2: a radial channel at 1 cm.
/// let v = rotational_rate_of_change(&[[0.01, 0.0, 0.0]], &[[1.0, 0.0, 0.0]], &[0.0, 0.0, 10.0], &[0.0, 0.0, 100.0])?;
/// assert!((v[0] - (-2.0 * 100.0 * 10.0 * 0.01)).abs() < 1e-12); // d/dt (-w^2 r) = -2 w wdot r
/// # Ok::<(), gfimu_core::Error>(())
/// ```
pub fn rotational_rate_of_change(
    positions: &[[f64; 3]],
    directions: &[[f64; 3]],
    omega: &[f64],
    omega_dot: &[f64],
) -> Result<Vec<f64>> {
    let m = positions.len();
    shape("directions", m, directions.len())?;
    let n = omega.len() / 3;
    shape("omega", 3 * n, omega.len())?;
    shape("omega_dot", 3 * n, omega_dot.len())?;
    let mut out = vec![0.0; n * m];
    for r in 0..n {
        let w = Vec3::new(omega[3 * r], omega[3 * r + 1], omega[3 * r + 2]);
        let wd = Vec3::new(omega_dot[3 * r], omega_dot[3 * r + 1], omega_dot[3 * r + 2]);
        if !(w.iter().chain(wd.iter()).all(|v| v.is_finite())) {
            continue;
        }
        for (j, v) in out[r * m..(r + 1) * m].iter_mut().enumerate() {
            *v = centripetal_rate_of_change(
                &Vec3::from(positions[j]),
                &Vec3::from(directions[j]),
                &w,
                &wd,
            );
        }
    }
    Ok(out)
}

/// The rate of change of one channel's centripetal term (m/s^3), the summand of
/// [`rotational_rate_of_change`]: a channel at `position` (m) along `direction` at the rate
/// `omega` (rad/s) with angular acceleration `omega_dot` (rad/s^2),
///
/// ```text
/// d . d/dt [w x (w x r)] = d . (wdot x (w x r) + w x (wdot x r))
/// ```
///
/// # Example
/// ```
/// use gfimu_core::timing::centripetal_rate_of_change;
/// use nalgebra::Vector3;
/// let v = centripetal_rate_of_change(
///     &Vector3::new(0.01, 0.0, 0.0),
///     &Vector3::x(),
///     &Vector3::new(0.0, 0.0, 10.0),
///     &Vector3::new(0.0, 0.0, 100.0),
/// );
/// assert!((v + 2.0 * 100.0 * 10.0 * 0.01).abs() < 1e-12);
/// ```
#[inline]
pub fn centripetal_rate_of_change(
    position: &Vec3,
    direction: &Vec3,
    omega: &Vec3,
    omega_dot: &Vec3,
) -> f64 {
    direction
        .dot(&(omega_dot.cross(&omega.cross(position)) + omega.cross(&omega_dot.cross(position))))
}

/// The sample ages of the channels of `n` records, s (`>= 0`: a channel of age `a` read its
/// signal at `t - a`), row-major: one age per channel, or one per clock with the clock of
/// each channel.
///
/// # Example
/// ```
/// use gfimu_core::timing::SampleAges;
/// // Two clocks, four channels; one record.
/// let ages = SampleAges::PerClock { ages: &[0.2e-3, 0.9e-3], clock: &[0, 0, 1, 1] };
/// ages.check(1, 4)?;
/// assert_eq!(ages.width(1, 4), 2);
/// assert_eq!(ages.record(0, 2).channel(2), 0.9e-3);
/// # Ok::<(), gfimu_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SampleAges<'a> {
    /// `(n, M)`: each channel's age.
    PerChannel(&'a [f64]),
    /// `ages` `(n, K)`: each clock's age; `clock` (M): the clock of each channel, `0 .. K`.
    PerClock {
        /// Each clock's age per record, s.
        ages: &'a [f64],
        /// The clock of each channel.
        clock: &'a [usize],
    },
}

impl<'a> SampleAges<'a> {
    /// Checks the ages of `records` records of `channels` channels: the shapes, the clock
    /// indices, and every age finite and non-negative.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] naming `ages` or `clock`, [`Error::OutOfRange`] for a clock
    /// index without a column of `ages` or a negative age, [`Error::NotFinite`] naming `ages`.
    pub fn check(&self, records: usize, channels: usize) -> Result<()> {
        let values = match *self {
            SampleAges::PerChannel(a) => {
                shape("ages (records x channels)", records * channels, a.len())?;
                a
            }
            SampleAges::PerClock { ages, clock } => {
                shape("clock (one per channel)", channels, clock.len())?;
                let k = ages.len().checked_div(records).unwrap_or(0);
                shape("ages (records x clocks)", records * k, ages.len())?;
                if let Some(&c) = clock.iter().find(|&&c| c >= k) {
                    return Err(Error::OutOfRange {
                        argument: "clock",
                        requirement: "below the number of clocks (the columns of ages)",
                        value: c as f64,
                    });
                }
                ages
            }
        };
        if let Some(i) = values.iter().position(|a| !a.is_finite()) {
            return Err(Error::NotFinite {
                argument: "ages",
                detail: detail!("element {i} = {}", values[i]),
            });
        }
        if let Some(&a) = values.iter().find(|&&a| a < 0.0) {
            return Err(Error::OutOfRange {
                argument: "ages",
                requirement: "non-negative (s before the record time)",
                value: a,
            });
        }
        Ok(())
    }

    /// The ages of record `r` of records holding `width` values each (`M` per channel, `K`
    /// per clock; [`SampleAges::width`]).
    pub fn record(&self, r: usize, width: usize) -> SampleAges<'a> {
        match *self {
            SampleAges::PerChannel(a) => SampleAges::PerChannel(&a[r * width..(r + 1) * width]),
            SampleAges::PerClock { ages, clock } => SampleAges::PerClock {
                ages: &ages[r * width..(r + 1) * width],
                clock,
            },
        }
    }

    /// Values per record of `records` records of `channels` channels (after
    /// [`SampleAges::check`]).
    pub fn width(&self, records: usize, channels: usize) -> usize {
        match *self {
            SampleAges::PerChannel(_) => channels,
            SampleAges::PerClock { ages, .. } => ages.len() / records.max(1),
        }
    }

    /// The age of channel `k` in a one-record value, s.
    #[inline]
    pub fn channel(&self, k: usize) -> f64 {
        match *self {
            SampleAges::PerChannel(a) => a[k],
            SampleAges::PerClock { ages, clock } => ages[clock[k]],
        }
    }
}

/// The circular difference of two ages, s, in `[-P/2, P/2)`.
pub fn age_difference(a: f64, b: f64, period: f64) -> f64 {
    period * wrap((a - b) / period)
}

#[cfg(test)]
mod tests;
