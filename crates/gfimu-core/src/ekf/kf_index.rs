//! Kalman-filter performance index (the paper's future work): the steady-state
//! posterior covariance of the filter at a nominal constant rate.
//!
//! At a constant rate `w` (`wdot = 0`, noise-free process input `u = S C q(w)`) the filter's
//! covariance recursion is the Riccati equation of its linearisation at `w`:
//! `P- = F P+ F^T + Q` (+ gyro terms), `P+ = (I - K H) P- (I - K H)^T + K K^T`, with the
//! same `F`, `Q`, `H` as [`super::Ekf::step`] (first order: the second-order terms scale with
//! `P^2` and vanish in steady state). This module iterates exactly that recursion (the filter's
//! own `predict`/`update`, the mean held at `w`) from `P = 0` until it stops changing. The result is the accuracy the filter settles to at `w`,
//! per axis, in rad/s: a placement index that accounts for both the differential and the
//! algebraic equations, the noise, the sample rate and the rate itself. An axis whose variance
//! keeps growing (unobservable at `w`, e.g. `w = 0`, or Fig. 6 spinning about one axis) has no
//! steady state: its index is infinite.

use nalgebra::{Matrix3, Vector3};

use super::model::{Algebraic, EkfModel, ProcessInput};
use super::small::quad;
use super::update::{predict, update};
use crate::detail;
use crate::error::{Error, Result};

/// The steady state of the filter's Riccati equation at a nominal rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KfIndex {
    /// Steady-state posterior standard deviation of each rate axis (rad/s); `inf` for an axis
    /// without a steady state; the gyro's own for a gyro axis.
    pub std: [f64; 3],
    /// Steady-state posterior covariance ((rad/s)^2), after an update.
    pub posterior: [[f64; 3]; 3],
    /// Steady-state prior covariance ((rad/s)^2), after a prediction.
    pub prior: [[f64; 3]; 3],
    /// Whether every axis converged.
    pub converged: bool,
    /// Iterations (samples) used.
    pub iterations: usize,
}

/// Relative change per iteration below which an axis has converged.
const TOL: f64 = 1e-13;
/// Variance ((rad/s)^2) beyond which an axis is taken to have no steady state.
const UNBOUNDED: f64 = 1e12;
/// Variance at which the iteration stops (an unobservable, unstable axis grows exponentially;
/// the others get the time to converge).
const STOP: f64 = 1e100;

/// The KF index of `model` at the nominal rate `omega` (rad/s, all three axes: gyro axes take
/// it as their reading), iterating at most `max_iterations` samples.
///
/// # Errors
/// [`Error::NotFinite`] for a non-finite `omega`, [`Error::OutOfRange`] for
/// `max_iterations == 0`.
pub fn kf_index<B: AsRef<[f64]>>(
    model: &EkfModel<B>,
    omega: [f64; 3],
    max_iterations: usize,
) -> Result<KfIndex> {
    kf_index_with(model, omega, max_iterations, &mut crate::interrupt::never())
}

/// [`kf_index`], calling `keep_going` every [`crate::interrupt::CHECK_EVERY`] iterations.
///
/// # Errors
/// As [`kf_index`], and [`Error::Interrupted`] when `keep_going` returns `false`.
pub fn kf_index_with<B: AsRef<[f64]>>(
    model: &EkfModel<B>,
    omega: [f64; 3],
    max_iterations: usize,
    keep_going: crate::interrupt::KeepGoing<'_>,
) -> Result<KfIndex> {
    for (i, v) in omega.iter().enumerate() {
        if !v.is_finite() {
            return Err(Error::NotFinite {
                argument: "omega",
                detail: detail!("component {i} = {v}"),
            });
        }
    }
    if max_iterations == 0 {
        return Err(Error::OutOfRange {
            argument: "max_iterations",
            requirement: "at least 1",
            value: 0.0,
        });
    }
    let mut first_order = *model.constants();
    first_order.options.second_order = false;
    let h = &first_order;
    let w = Vector3::from(omega);
    let q = quad(&w);
    let input = ProcessInput {
        u: h.process_quadratic * q,
        sc: &h.process_quadratic,
        sst: &h.process_noise,
    };
    let alg = Algebraic {
        z: h.algebraic * q,
        rm: &h.algebraic,
        mq: &h.algebraic_information,
        m_bound: h.algebraic_bound,
        p: h.algebraic_rank,
        e2: 0.0,
        dof: h.dof,
    };
    let mask = h.state_mask();
    let gyro_var = Matrix3::from_diagonal(&h.gyro_variance);
    // Start from the prior P = 0 on the state axes (the gyros' own variance on theirs): the
    // recursion then increases towards its fixed point.
    let mut prior = gyro_var;
    let mut post = prior;
    let mut converged_axes = [false; 3];
    let mut iterations = 0;
    while iterations < max_iterations {
        if iterations % crate::interrupt::CHECK_EVERY == 0 {
            crate::interrupt::check(keep_going)?;
        }
        iterations += 1;
        let Some((_, p_post, _)) = update(h, &w, &prior, &alg) else {
            break;
        };
        let (_, p_prior, _) = predict(
            h,
            h.options.integration,
            &w,
            &p_post,
            &input,
            &input,
            &w,
            &mask,
            1.0,
        );
        let mut all = true;
        let mut blown = false;
        for i in 0..3 {
            let (new, old) = (p_post[(i, i)], post[(i, i)]);
            if !new.is_finite() || new > STOP {
                blown = true;
            }
            converged_axes[i] = (new - old).abs() <= TOL * new.abs() || new == old;
            all &= converged_axes[i] || new > UNBOUNDED;
        }
        post = p_post;
        prior = p_prior;
        if blown || (all && iterations > 2) {
            break;
        }
    }
    let std = core::array::from_fn(|i| {
        let v = post[(i, i)];
        if converged_axes[i] && v.is_finite() && v <= UNBOUNDED {
            crate::math::sqrt(v.max(0.0))
        } else {
            f64::INFINITY
        }
    });
    let rows = |m: &Matrix3<f64>| -> [[f64; 3]; 3] {
        core::array::from_fn(|i| core::array::from_fn(|j| m[(i, j)]))
    };
    Ok(KfIndex {
        std,
        posterior: rows(&post),
        prior: rows(&prior),
        converged: std.iter().all(|s| s.is_finite()),
        iterations,
    })
}
