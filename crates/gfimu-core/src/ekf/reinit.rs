//! Re-initialisation after divergence, and the branch monitor that keeps the estimate on the
//! branch the dynamics support.
//!
//! The algebraic equations measure `q(w)`, and `q(-w) = q(w)`: the rate and its mirror image
//! fit every sample equally (more images when the equations miss cross products, see
//! [`super::EkfConstants::branch_images`]). The differential equations tell them apart: the
//! image `s w` of a trajectory has the derivative `s wdot`, while the tangential
//! accelerometers measure `wdot`. With `Delta` the step of the posterior mean and `v` the step
//! the process model predicts, the correction of the filter's own branch is `r_1 = Delta - v`
//! and that of an image is `r_s = s Delta - v_s` (`v_s` the prediction from the image). Their
//! log-likelihood ratio `(r_1^T W r_1 - r_s^T W r_s) / 2` (`W` the inverse of the diagonal of
//! the prior covariance) is accumulated with a forgetting factor; when it exceeds the evidence threshold the
//! estimate moves to the image. About a constant rate (`wdot = 0`) nothing tells the images
//! apart, and nothing moves.

use super::Real;
use super::precision::rounding_tol;
use nalgebra::{Matrix3, SMatrix, Vector3, Vector6};

use super::constants::{EkfConstants, signs};
use super::model::Algebraic;
use super::small::{chi2_gate, cholesky, dquad, norm2_head, quad};
use super::update::mix;

/// Forgetting factor of the branch evidence per sample.
pub(crate) const BRANCH_FORGETTING: Real = 0.9999;

/// Squared residual of the compressed algebraic equations at `w`.
pub(crate) fn algebraic_cost(alg: &Algebraic, w: &Vector3<Real>) -> Real {
    norm2_head(&(alg.z - alg.rm * quad(w)), alg.p)
}

/// The algebraic solution of this sample near the prior `mu` (the branch from `mu`; gyro
/// axes from `g3`), if it fits the algebraic equations significantly better than `mu` does.
pub(crate) fn reinit_candidate(
    h: &EkfConstants,
    alg: &Algebraic,
    mu: &Vector3<Real>,
    g3: &Vector3<Real>,
    mask: &Vector3<Real>,
) -> Option<Vector3<Real>> {
    let mut starts = [*mu; 5];
    let mut n_starts = 1;
    if mask.iter().all(|&m| m > 0.0) {
        // Quadratic terms from the data where the equations determine them, else from mu.
        let rm = *alg.rm;
        let mut rrt = rm * rm.transpose();
        for i in alg.p..6 {
            rrt[(i, i)] = 1.0;
        }
        let l = cholesky(&rrt, 0.0)?;
        let q_mu = quad(mu);
        let mut t = SMatrix::<Real, 6, 1>::from(alg.z - rm * q_mu);
        l.solve(&mut t);
        let q_hat = q_mu + rm.transpose() * Vector6::from(t);
        // A cross product is determined if its unit vector lies in the row space of rm.
        let mut proj = rm;
        l.solve(&mut proj);
        let proj = rm.transpose() * proj;
        let cross_known = (0..3).all(|i| proj[(i, i)] > 1.0 - rounding_tol(1e-6, 64.0));
        let q: [Real; 6] = q_hat.into();
        let prior: [Real; 3] = (*mu).into();
        starts[1] = Vector3::from(crate::model::omega_from_quadratic(&q, cross_known, &prior));
        n_starts = 2;
    } else {
        // Sign flips of the state axes.
        for flip in 1u8..8 {
            let mut w = *mu;
            let mut ok = true;
            for i in 0..3 {
                if flip & (1 << i) != 0 {
                    if mask[i] == 0.0 {
                        ok = false;
                    }
                    w[i] = -w[i];
                }
            }
            if ok && n_starts < starts.len() {
                starts[n_starts] = w;
                n_starts += 1;
            }
        }
    }
    let mut best = *mu;
    let mut best_cost = Real::INFINITY;
    for s in starts.iter().take(n_starts) {
        let w = gauss_newton(alg, &mix(mask, s, g3), mask);
        let c = algebraic_cost(alg, &w);
        if c < best_cost {
            best_cost = c;
            best = w;
        }
    }
    let old = algebraic_cost(alg, &mix(mask, mu, g3));
    (best_cost.is_finite() && old - best_cost > chi2_gate(alg.p, h.options.nis_gate_z))
        .then_some(best)
}

/// A fixed number of damped Gauss-Newton steps on the algebraic equations over the state axes.
fn gauss_newton(alg: &Algebraic, start: &Vector3<Real>, mask: &Vector3<Real>) -> Vector3<Real> {
    let mut w = *start;
    let mut cost = algebraic_cost(alg, &w);
    let mut damping = 1e-6;
    for _ in 0..8 {
        let res = alg.z - alg.rm * quad(&w);
        let jac = alg.rm * dquad(&w) * Matrix3::from_diagonal(mask);
        let mut n = jac.transpose() * jac;
        let scale = n.trace().max(Real::MIN_POSITIVE);
        for i in 0..3 {
            n[(i, i)] += damping * scale + if mask[i] == 0.0 { 1.0 } else { 0.0 };
        }
        let Some(l) = cholesky(&n, 0.0) else {
            break;
        };
        let mut d = SMatrix::<Real, 3, 1>::from(jac.transpose() * res);
        l.solve(&mut d);
        let trial = w + Vector3::from(d);
        let c = algebraic_cost(alg, &trial);
        if c < cost {
            w = trial;
            cost = c;
            damping = (damping * 0.1).max(rounding_tol(1e-12, 1.0));
        } else {
            damping *= 100.0;
        }
    }
    w
}

/// The mirror image `-w`: every axis flipped.
pub(crate) const MIRROR: u8 = 0b111;

/// The image `s w` of a rate (bit i of `image`: axis i flipped).
#[inline]
pub(crate) fn image_of(image: u8, w: &Vector3<Real>) -> Vector3<Real> {
    let s = signs(image);
    Vector3::new(s[0] * w.x, s[1] * w.y, s[2] * w.z)
}

/// The covariance of the image `s w` given that of `w`.
#[inline]
pub(crate) fn image_covariance(image: u8, p: &Matrix3<Real>) -> Matrix3<Real> {
    let s = signs(image);
    Matrix3::from_fn(|i, j| s[i] * s[j] * p[(i, j)])
}

/// The evidence one sample adds for an image: `(r_1^T W r_1 - r_s^T W r_s) / 2` over the state
/// axes (`mask`), `W` the inverse of the diagonal of the prior covariance `p` (the correlations
/// are left out: the evidence is a score, not a likelihood). `None` if a variance is not
/// positive.
pub(crate) fn evidence_gain(
    p: &Matrix3<Real>,
    mask: &Vector3<Real>,
    own: &Vector3<Real>,
    image: &Vector3<Real>,
) -> Option<Real> {
    let mut s = 0.0;
    for i in 0..3 {
        if mask[i] > 0.0 {
            let v = p[(i, i)];
            if v.is_nan() || v <= 0.0 {
                return None;
            }
            s += (own[i] * own[i] - image[i] * image[i]) / v;
        }
    }
    Some(0.5 * s)
}
