//! The Gauss-Newton update of the tracker: the posterior of `x = [w; wdot]` given a prior, one
//! sample's channels and, optionally, the gyros.
//!
//! The unknowns of a sample are `x` and the nuisance `theta = [a; s]`: `a` the instantaneous
//! angular acceleration the channels see, which differs from the smooth `wdot` of the state by
//! white noise of standard deviation `wdot_noise` (the motion between the samples that the
//! process model does not follow), and `s` the specific force, free in every sample. The cost
//!
//! ```text
//! (x - x0)^T P0^{-1} (x - x0) + |a - wdot|^2 / wdot_noise^2
//!   + sum_k w_k (y_k - c_k . theta - w^T M_k w)^2 / gamma + (w - w_g)^T L_g (w - w_g)
//! ```
//!
//! (`gamma` the sample's noise factor, `L_g`, `L_g w_g` the gyros' information) is minimised by
//! Gauss-Newton in `x` with `theta` eliminated exactly at every iterate (the `profile` module:
//! the data part is a quadratic form in `[phi(w); wdot]`, formed once per sample); the
//! posterior covariance of `x` is the inverse of the reduced normal matrix at the solution. A
//! step is one 6 x 6 factorisation; no allocation.

use nalgebra::{Matrix3, Vector3, Vector6};

use super::model::Matrix6;
use super::profile::{Normal, SampleProfile};
use crate::ekf::small::cholesky;

/// The gyros' information about `w` in one sample: `L` (3 x 3, (rad/s)^-2) and `L w_g`, and
/// what the saturated channels say.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroInformation {
    /// Information matrix `sum d d^T / sigma^2` over the usable gyro channels.
    pub information: Matrix3<f64>,
    /// `sum d g / sigma^2`.
    pub weighted: Vector3<f64>,
    /// The saturated channels: each rate beyond its range ([`Saturated`]).
    pub saturated: Saturated,
}

impl GyroInformation {
    /// No gyro information.
    pub const NONE: GyroInformation = GyroInformation {
        information: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        weighted: Vector3::new(0.0, 0.0, 0.0),
        saturated: Saturated::NONE,
    };

    /// Whether it says anything ([`says_something`]).
    pub(crate) fn usable(&self) -> bool {
        says_something(
            self.information.as_slice(),
            self.weighted.as_slice(),
            &self.saturated,
        )
    }
}

/// Whether gyro information says anything: finite, non-zero information, or a saturated
/// channel.
pub(crate) fn says_something(information: &[f64], weighted: &[f64], saturated: &Saturated) -> bool {
    (information.iter().any(|&v| v != 0.0)
        && information.iter().all(|v| v.is_finite())
        && weighted.iter().all(|v| v.is_finite()))
        || saturated.len > 0
}

/// Most saturated gyro channels of one sample that enter as bounds; more are left out.
pub const MAX_SATURATED: usize = 32;

/// Saturated gyro channels as one-sided measurements of the state `x = [w; wdot]`.
///
/// A channel that reads at its range `r` (sign `s`) says that its rate is beyond it,
/// `s g . w >= r` (read at age `alpha`: `e . x >= r` with `e = s [g; -alpha g]`), not nothing:
/// on the side the reading excludes the cost gains the censored channel's term
///
/// ```text
/// (r - e . x)^2 / sigma^2   where e . x < r,   0 elsewhere
/// ```
///
/// (the tail of the censored Gaussian likelihood to leading order), so that a rate the
/// accelerometers leave open in sign (`-w`, a planar array's mirror) cannot take the side a
/// clipped gyro rules out. The term is convex and continuously differentiable; Gauss-Newton
/// takes its active rows at every iterate. They steer the estimate only: the posterior
/// covariance is that of the other terms (the estimate moved into the allowed side, its
/// uncertainty kept, as a projection of the estimate onto a constraint does), so that a state
/// held at a bound does not become certain there and the next samples can carry it inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturated {
    /// Per channel `[e (6), 1/sigma^2, r]`.
    pub rows: [[f64; 8]; MAX_SATURATED],
    /// How many rows are in use.
    pub len: usize,
}

impl Saturated {
    /// No saturated channel.
    pub const NONE: Saturated = Saturated {
        rows: [[0.0; 8]; MAX_SATURATED],
        len: 0,
    };

    /// Add channel `e . x >= bound` of weight `1/sigma^2` (ignored when full or not finite).
    pub fn push(&mut self, e: &Vector6<f64>, weight: f64, bound: f64) {
        if self.len < MAX_SATURATED
            && e.iter().all(|v| v.is_finite())
            && weight.is_finite()
            && bound.is_finite()
        {
            let r = &mut self.rows[self.len];
            r[..6].copy_from_slice(e.as_slice());
            r[6] = weight;
            r[7] = bound;
            self.len += 1;
        }
    }

    /// The rows of the channels that the state `x` puts on the excluded side: their normal
    /// matrix and gradient (minus half the cost's derivative), `None` when there are none.
    pub fn active(&self, x: &Vector6<f64>) -> Option<(Matrix6, Vector6<f64>)> {
        let mut out: Option<(Matrix6, Vector6<f64>)> = None;
        for r in &self.rows[..self.len] {
            let e = Vector6::from_column_slice(&r[..6]);
            let short = r[7] - e.dot(x);
            if short > 0.0 {
                let (h, v) = out.get_or_insert((Matrix6::zeros(), Vector6::zeros()));
                *h += e * e.transpose() * r[6];
                *v += e * (r[6] * short);
            }
        }
        out
    }

    /// Reflect the rate of `x` through the plane of each channel whose bound it puts on the
    /// wrong side of zero, `w <- w - 2 (g . w) g` for `s g . w < 0` (`g` the channel's unit
    /// direction, each channel against the rate the ones before it left): the image the
    /// channels allow of a rate whose sign they rule out (a rate and its mirror differ in the
    /// sign of one component).
    pub fn reflect(&self, x: &mut Vector6<f64>) {
        for r in &self.rows[..self.len] {
            let g = Vector3::new(r[0], r[1], r[2]);
            let n2 = g.norm_squared();
            let w = Vector3::new(x[0], x[1], x[2]);
            let along = g.dot(&w);
            if along < 0.0 && n2 > 0.0 {
                let w = w - g * (2.0 * along / n2);
                x.fixed_rows_mut::<3>(0).copy_from(&w);
            }
        }
    }
}

/// What one update needs besides the prior.
#[derive(Debug, Clone, Copy)]
pub(crate) struct UpdateSetup<'a> {
    /// The sample's channels with the nuisance eliminated.
    pub(crate) profile: &'a SampleProfile<'a>,
    pub(crate) gyro: &'a GyroInformation,
    pub(crate) iterations: u32,
    /// Levenberg-Marquardt damping relative to the diagonal of the rate block (0 in the
    /// filter, whose prior regularises the step).
    pub(crate) damping: f64,
    /// The step that ends the iteration ([`FILTER_STEP_TOL`], [`STEP_TOL`]).
    pub(crate) step_tol: f64,
}

/// The result of an update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Posterior {
    pub(crate) x: Vector6<f64>,
    pub(crate) covariance: Matrix6,
    /// The data part of the cost at the solution, in units of the sample's noise.
    pub(crate) residual: f64,
}

/// Minimise the cost from the prior `(x0, p0_info = P0^{-1})`, starting at `start`.
pub(crate) fn update(
    s: &UpdateSetup<'_>,
    x0: &Vector6<f64>,
    prior_info: &Matrix6,
    start: &Vector6<f64>,
) -> Option<Posterior> {
    let mut x = *start;
    let mut factor = None;
    let mut free = None;
    let gyro = s.gyro;
    let mut phase = Phase::new(s.iterations);
    while phase.next(|| gyro.saturated.active(&x).is_some()) {
        if phase.entered_bounds() {
            gyro.saturated.reflect(&mut x);
        }
        let Normal { mut h, mut v } = s.profile.normal(&x);
        // The prior and the gyros' information about w.
        h += prior_info;
        v -= prior_info * (x - x0);
        let w = Vector3::new(x[0], x[1], x[2]);
        let g = gyro.weighted - gyro.information * w;
        for i in 0..3 {
            v[i] += g[i];
            for j in 0..3 {
                h[(i, j)] += gyro.information[(i, j)];
            }
        }
        if s.damping > 0.0 {
            for i in 0..3 {
                h[(i, i)] += s.damping * h[(i, i)].abs().max(1e-300);
            }
        }
        free = None;
        if let Some((hb, vb)) = phase.bounded.then(|| gyro.saturated.active(&x)).flatten() {
            free = Some(h);
            h += hb;
            v += vb;
        }
        let c = cholesky(&h, 0.0)?;
        let mut dx = nalgebra::SMatrix::<f64, 6, 1>::from(v);
        c.solve(&mut dx);
        let dx = Vector6::from(dx);
        x += dx;
        factor = Some(c);
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        // The step's size in units of the posterior's uncertainty (dx^T H dx = dx^T v): the
        // cost would fall by half of it.
        if dx.dot(&v) <= s.step_tol {
            phase.converged();
        }
    }
    // The covariance from the last normal matrix (the step after it was below the tolerance,
    // or the iterations ran out), without the saturated channels' bounds.
    let cov = match free {
        Some(h) => cholesky(&h, 0.0)?.inverse(),
        None => factor?.inverse(),
    };
    Some(Posterior {
        x,
        covariance: cov,
        residual: s.profile.data_cost(&x),
    })
}

/// The iterations of an update: up to `iterations` Gauss-Newton steps without the saturated
/// gyros' bounds ([`Saturated`]), then, only where the estimate they reach breaks a bound, up
/// to as many with them, from the estimate reflected onto the side of zero the channels allow
/// ([`Saturated::reflect`]): a projection of the free estimate onto what the bounds allow. A
/// free estimate on the allowed side is not moved.
pub(crate) struct Phase {
    iterations: u32,
    left: u32,
    pub(crate) bounded: bool,
    entered: bool,
}

impl Phase {
    pub(crate) fn new(iterations: u32) -> Self {
        let iterations = iterations.max(1);
        Phase {
            iterations,
            left: iterations,
            bounded: false,
            entered: false,
        }
    }

    /// Whether the steps with the bounds start now (true once).
    pub(crate) fn entered_bounds(&mut self) -> bool {
        core::mem::take(&mut self.entered)
    }

    /// Whether to take another step; `breaks_a_bound` says whether the estimate breaks one.
    pub(crate) fn next(&mut self, breaks_a_bound: impl FnOnce() -> bool) -> bool {
        if self.left == 0 {
            if self.bounded || !breaks_a_bound() {
                return false;
            }
            self.bounded = true;
            self.entered = true;
            self.left = self.iterations;
        }
        self.left -= 1;
        true
    }

    /// The steps have converged: this phase ends.
    pub(crate) fn converged(&mut self) {
        self.left = 0;
    }
}

/// A Gauss-Newton step whose squared size in units of the posterior covariance is below this
/// ends the iteration (the step is a small fraction of a standard deviation): the snapshot
/// solution's tolerance.
pub const STEP_TOL: f64 = 1e-6;

/// The same for the tracker's update, whose iteration starts at the prediction: a step of
/// `dx^T H dx` below this is at most a hundredth of a posterior standard deviation, and what
/// the next one would add is of the order of its square (the iteration converges
/// quadratically where the channels fit). On hand-like motion at 62.5 Hz the steps from the
/// prediction are about `1e-2..3e-1`, `1e-5..1e-4`, `1e-9..1e-7` in these units: the second
/// ends the iteration, where [`STEP_TOL`] took a third.
pub const FILTER_STEP_TOL: f64 = 1e-4;
