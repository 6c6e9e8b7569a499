//! Whole recordings: the tracker forward (causal), the Rauch-Tung-Striebel smoother over it
//! (offline), and snapshot maximum likelihood with the sign carried from sample to sample.

use alloc::vec::Vec;

use nalgebra::{Matrix3, Vector3, Vector6};

use super::age::{SampleClocks, StateInformation, aged_gyro_information, check_clocks};
use super::filter::{RateTracker, TrackReport, information, snapshot, snapshot_aged, track_flags};
use super::gyro::{GYRO_LEN, gyro_information};
use super::model::{Matrix6, TrackingModel};
use super::update::GyroInformation;
use crate::error::{Error, Result};
use crate::interrupt::{self, CHECK_EVERY, KeepGoing};

/// Rates of a recording, sample by sample.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RateSeries {
    /// Rate, rad/s.
    pub omega: Vec<[f64; 3]>,
    /// Angular acceleration, rad/s^2.
    pub omega_dot: Vec<[f64; 3]>,
    /// Covariance of the rate, (rad/s)^2, row-major.
    pub covariance: Vec<[[f64; 3]; 3]>,
    /// Post-fit residual per degree of freedom in units of the sample's noise (NaN without
    /// an update).
    pub residual: Vec<f64>,
    /// Noise factor of each sample.
    pub gamma: Vec<f64>,
    /// [`track_flags`] bits.
    pub flags: Vec<u8>,
}

impl RateSeries {
    fn with_capacity(n: usize) -> Self {
        RateSeries {
            omega: Vec::with_capacity(n),
            omega_dot: Vec::with_capacity(n),
            covariance: Vec::with_capacity(n),
            residual: Vec::with_capacity(n),
            gamma: Vec::with_capacity(n),
            flags: Vec::with_capacity(n),
        }
    }

    pub(crate) fn push(
        &mut self,
        x: &Vector6<f64>,
        p: &Matrix6,
        residual: f64,
        gamma: f64,
        flags: u8,
    ) {
        self.omega.push([x[0], x[1], x[2]]);
        self.omega_dot.push([x[3], x[4], x[5]]);
        self.covariance.push(core::array::from_fn(|i| {
            core::array::from_fn(|j| p[(i, j)])
        }));
        self.residual.push(residual);
        self.gamma.push(gamma);
        self.flags.push(flags);
    }
}

/// A recording's samples: `accel` (n x N, row-major, m/s^2, NaN missing), optionally the
/// gyros: their rows ([`super::gyro::gyro_row`]) and readings (n x M, rad/s), and optionally
/// when each channel was sampled ([`Timing`]).
#[derive(Debug, Clone, Copy)]
pub struct Samples<'a> {
    /// Accelerometer outputs.
    pub accel: &'a [f64],
    /// Gyro channel rows and readings, if the gyros are used.
    pub gyro: Option<(&'a [f64], &'a [f64])>,
    /// The channels' clocks and sample ages; `None`: every channel sampled at the record time.
    pub timing: Option<Timing<'a>>,
}

/// Which clock samples each channel and how old each clock's sample is ([`super::age`]).
#[derive(Debug, Clone, Copy)]
pub struct Timing<'a> {
    /// The clock of each accelerometer channel (below `n_clocks`).
    pub accel_clock: &'a [usize],
    /// The clock of each gyro channel; `None`: the gyros are read at the record time.
    pub gyro_clock: Option<&'a [usize]>,
    /// Sample ages, s (n x `n_clocks`, row-major): clock `g`'s sample of record `k` was taken
    /// `ages[k * n_clocks + g]` before the record time.
    pub ages: &'a [f64],
    /// Number of clocks.
    pub n_clocks: usize,
}

impl Samples<'_> {
    pub(crate) fn check(&self, n_channels: usize) -> Result<usize> {
        if n_channels == 0 || self.accel.len() % n_channels != 0 {
            return Err(Error::ShapeMismatch {
                argument: "accel (whole samples of one value per channel)",
                expected: n_channels,
                got: self.accel.len(),
            });
        }
        let n = self.accel.len() / n_channels;
        if let Some((rows, z)) = self.gyro {
            let m = rows.len() / GYRO_LEN;
            if rows.len() % GYRO_LEN != 0 || z.len() != n * m {
                return Err(Error::ShapeMismatch {
                    argument: "gyro (one reading per gyro channel and sample)",
                    expected: n * m,
                    got: z.len(),
                });
            }
        }
        if let Some(t) = &self.timing {
            if t.n_clocks == 0 || t.ages.len() != n * t.n_clocks {
                return Err(Error::ShapeMismatch {
                    argument: "sample_age (one age per clock and sample)",
                    expected: n * t.n_clocks.max(1),
                    got: t.ages.len(),
                });
            }
            if let Some(i) = t.ages.iter().position(|a| !a.is_finite()) {
                return Err(Error::NotFinite {
                    argument: "sample_age",
                    detail: crate::detail!("sample {}, clock {}", i / t.n_clocks, i % t.n_clocks),
                });
            }
            check_clocks(t.accel_clock, t.n_clocks, "accel_clock")?;
            if let (Some(gc), Some((rows, _))) = (t.gyro_clock, self.gyro) {
                if gc.len() != rows.len() / GYRO_LEN {
                    return Err(Error::ShapeMismatch {
                        argument: "gyro_clock (one clock per gyro channel)",
                        expected: rows.len() / GYRO_LEN,
                        got: gc.len(),
                    });
                }
                check_clocks(gc, t.n_clocks, "gyro_clock")?;
            }
        }
        Ok(n)
    }

    /// The gyros' information about `[w; wdot]` at record `k`, the clocks' ages `ages`.
    fn aged_gyro_at(&self, t: &Timing<'_>, k: usize, ages: &[f64]) -> StateInformation {
        match self.gyro {
            Some((rows, z)) => {
                let m = rows.len() / GYRO_LEN;
                let z = &z[k * m..(k + 1) * m];
                match t.gyro_clock {
                    Some(clock) => aged_gyro_information(rows, z, clock, ages).0,
                    None => gyro_information(rows, z).0.into(),
                }
            }
            None => StateInformation::NONE,
        }
    }

    pub(crate) fn gyro_at(&self, k: usize) -> GyroInformation {
        match self.gyro {
            Some((rows, z)) => {
                let m = rows.len() / GYRO_LEN;
                gyro_information(rows, &z[k * m..(k + 1) * m]).0
            }
            None => GyroInformation::NONE,
        }
    }
}

/// Run the tracker over `samples`; with `smooth`, follow it by the Rauch-Tung-Striebel
/// smoother. `keep_going` is asked every [`CHECK_EVERY`] samples (false stops with
/// [`Error::Interrupted`]).
///
/// # Errors
/// [`Error::ShapeMismatch`] for samples that do not fit the model, [`Error::Interrupted`].
pub fn track<B: AsRef<[f64]>>(
    tracker: &mut RateTracker<B>,
    samples: &Samples<'_>,
    smooth: bool,
    keep_going: KeepGoing<'_>,
) -> Result<RateSeries> {
    let n_ch = tracker.model().n_channels();
    let n = samples.check(n_ch)?;
    let mut reports: Vec<TrackReport> = Vec::with_capacity(if smooth { n } else { 0 });
    let mut out = RateSeries::with_capacity(n);
    let mut clocks = match &samples.timing {
        Some(t) => Some(SampleClocks::new(
            tracker.model(),
            t.accel_clock,
            t.n_clocks,
        )?),
        None => None,
    };
    for k in 0..n {
        if k % CHECK_EVERY == 0 {
            interrupt::check(keep_going)?;
        }
        let y = &samples.accel[k * n_ch..(k + 1) * n_ch];
        let r = match (&samples.timing, clocks.as_mut()) {
            (Some(t), Some(c)) => {
                let ages = &t.ages[k * t.n_clocks..(k + 1) * t.n_clocks];
                tracker.step_aged(y, &samples.aged_gyro_at(t, k, ages), c, ages)?
            }
            _ => tracker.step(y, &samples.gyro_at(k))?,
        };
        out.push(&r.posterior, &r.covariance, r.residual, r.gamma, r.flags);
        if smooth {
            reports.push(r);
        }
    }
    if smooth {
        let (f, _) = tracker.transition();
        smooth_backward(&reports, &f, keep_going, |k, x, p| out.set(k, x, p))?;
    }
    Ok(out)
}

/// The Rauch-Tung-Striebel backward pass over the filter's `reports` (transition `f`):
/// `C = P_k F^T (P^-_{k+1})^{-1}`, `x_k^s = x_k + C (x_{k+1}^s - x^-_{k+1})`,
/// `P_k^s = P_k + C (P_{k+1}^s - P^-_{k+1}) C^T`, handed to `each(k, x_k^s, P_k^s)` from the
/// last-but-one sample back to the first (a prior that cannot be inverted restarts the pass
/// at the filtered estimate).
pub(crate) fn smooth_backward(
    reports: &[TrackReport],
    f: &Matrix6,
    keep_going: KeepGoing<'_>,
    mut each: impl FnMut(usize, &Vector6<f64>, &Matrix6),
) -> Result<()> {
    let Some(last) = reports.last() else {
        return Ok(());
    };
    let (mut xs, mut ps) = (last.posterior, last.covariance);
    for k in (0..reports.len() - 1).rev() {
        if k % CHECK_EVERY == 0 {
            interrupt::check(keep_going)?;
        }
        let (now, next) = (&reports[k], &reports[k + 1]);
        if let Some(inv) = information(&next.prior_covariance) {
            let c = now.covariance * f.transpose() * inv;
            xs = now.posterior + c * (xs - next.prior);
            ps = crate::ekf::small::symmetric(
                &(now.covariance + c * (ps - next.prior_covariance) * c.transpose()),
            );
        } else {
            xs = now.posterior;
            ps = now.covariance;
        }
        each(k, &xs, &ps);
    }
    Ok(())
}

impl RateSeries {
    pub(crate) fn set(&mut self, k: usize, x: &Vector6<f64>, p: &Matrix6) {
        self.omega[k] = [x[0], x[1], x[2]];
        self.omega_dot[k] = [x[3], x[4], x[5]];
        self.covariance[k] = core::array::from_fn(|i| core::array::from_fn(|j| p[(i, j)]));
    }
}

/// Snapshot maximum likelihood of every sample, the branch carried from sample to sample: each
/// sample starts from `guide[k]` when given (the causal tracker's estimate, say, which then
/// picks the branch), else from the last estimate moved on by its angular acceleration (`dt`
/// s) and from that start's `images` (mirror images the channels cannot, or can hardly, tell
/// apart), keeping the best fit; a fit equal to within rounding to the fit of `-w` (always the
/// same) takes the sign closer to the start.
///
/// # Errors
/// As [`track`].
#[allow(clippy::too_many_arguments)]
pub fn snapshot_series<B: AsRef<[f64]>>(
    model: &TrackingModel<B>,
    samples: &Samples<'_>,
    omega0: [f64; 3],
    dt: f64,
    images: &[Matrix3<f64>],
    guide: Option<&[[f64; 3]]>,
    iterations: u32,
    keep_going: KeepGoing<'_>,
) -> Result<RateSeries> {
    let n_ch = model.n_channels();
    let n = samples.check(n_ch)?;
    if let Some(g) = guide
        && g.len() != n
    {
        return Err(Error::ShapeMismatch {
            argument: "guide (one rate per sample)",
            expected: n,
            got: g.len(),
        });
    }
    let mut out = RateSeries::with_capacity(n);
    let mut last = Vector6::new(omega0[0], omega0[1], omega0[2], 0.0, 0.0, 0.0);
    let mut clocks = match &samples.timing {
        Some(t) => Some(SampleClocks::new(model, t.accel_clock, t.n_clocks)?),
        None => None,
    };
    for k in 0..n {
        if k % CHECK_EVERY == 0 {
            interrupt::check(keep_going)?;
        }
        let y = &samples.accel[k * n_ch..(k + 1) * n_ch];
        let gyro = samples.gyro_at(k);
        let aged = match (&samples.timing, clocks.as_mut()) {
            (Some(t), Some(c)) => {
                let ages = &t.ages[k * t.n_clocks..(k + 1) * t.n_clocks];
                Some((samples.aged_gyro_at(t, k, ages), c, ages))
            }
            _ => None,
        };
        let mut aged = aged;
        let mut solve = |start: &Vector6<f64>| match aged.as_mut() {
            Some((g, c, ages)) => snapshot_aged(model, y, g, c, ages, start, iterations),
            None => snapshot(model, y, &gyro, start, iterations),
        };
        let w_last = Vector3::new(last[0], last[1], last[2]);
        let a_last = Vector3::new(last[3], last[4], last[5]);
        let start_w = match guide {
            Some(g) => Vector3::from(g[k]),
            None => w_last + a_last * dt,
        };
        let start = Vector6::new(
            start_w.x, start_w.y, start_w.z, a_last.x, a_last.y, a_last.z,
        );
        let mut best: Option<(Vector6<f64>, Matrix6, f64)> = solve(&start)?;
        // A guide knows the branch; without one, look at the images too.
        let looked_at: &[Matrix3<f64>] = if guide.is_some() { &[] } else { images };
        for image in looked_at {
            let iw = image * start_w;
            let s = Vector6::new(iw.x, iw.y, iw.z, a_last.x, a_last.y, a_last.z);
            if let Some(c) = solve(&s)? {
                let better = match &best {
                    None => true,
                    Some(b) => c.2 + 1e-9 * (1.0 + b.2) < b.2,
                };
                if better {
                    best = Some(c);
                }
            }
        }
        match best {
            Some((mut x, p, res)) => {
                // -w fits exactly as well: the sign closer to the start.
                let w = Vector3::new(x[0], x[1], x[2]);
                if (w + start_w).norm() < (w - start_w).norm() {
                    x[0] = -x[0];
                    x[1] = -x[1];
                    x[2] = -x[2];
                    // With sample ages -w fits only nearly as well (w - alpha wdot is not
                    // odd in w alone): the solution from the flipped start.
                    if samples.timing.is_some() {
                        let flipped = Vector6::new(x[0], x[1], x[2], -x[3], -x[4], -x[5]);
                        if let Some(c) = solve(&flipped)? {
                            x = c.0;
                        }
                    }
                }
                out.push(&x, &p, res, 1.0, track_flags::USED);
                last = x;
            }
            None => {
                let p = Matrix6::from_diagonal_element(f64::INFINITY);
                out.push(&start, &p, f64::NAN, 1.0, track_flags::HELD);
            }
        }
    }
    Ok(out)
}

/// The mirror image of a near-planar array: the reflection across the plane of its positions
/// ([`crate::ambiguity::plane_of`]) when their spread across the plane is below `ratio` times
/// the spread within it.
pub fn plane_mirror(positions: &[[f64; 3]], ratio: f64) -> Option<Matrix3<f64>> {
    crate::ambiguity::plane_of(positions)
        .filter(|p| p.thickness < ratio * p.extent)
        .map(|p| crate::ambiguity::mirror(&p.normal))
}
