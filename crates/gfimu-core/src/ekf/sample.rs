//! One sample's equations (of the channels it uses) and an attempt at its update, with the
//! checks and the branch monitor that decide what the step keeps.

use super::Real;
use nalgebra::{Matrix3, Vector3, Vector6};

use super::constants::EkfConstants;
use super::model::{
    Algebraic, EkfModel, Gram, OwnedAlgebraic, OwnedInput, ProcessInput, SetEquations,
};
use super::options::{Integration, flags};
use super::reinit::{BRANCH_FORGETTING, MIRROR, evidence_gain, image_of, reinit_candidate};
use super::state::{EkfState, MAX_RATE, ZERO_SC, ZERO_SST, restart};
use super::update::{mix, predict, predict_mean, update};

/// A sample's equations: with every channel used, the constant tables; otherwise those of the
/// set of used channels (kept in the filter's [`super::sets::SetCache`], or formed for this
/// sample alone) applied to the sample.
pub(crate) enum Equations<'m> {
    Fast {
        u: Vector3<Real>,
        alg: Algebraic<'m>,
    },
    Gram {
        u: Option<Vector3<Real>>,
        set: &'m SetEquations,
        alg: OwnedAlgebraic,
        /// The fitted coordinates of the linear unknowns (the next sample's reference), when
        /// the sample has more equations than quadratic terms they determine.
        theta: Option<Vector6<Real>>,
    },
    Unusable,
}

impl<'m> Equations<'m> {
    /// The equations of `y`: the fast tables when every channel is used (`set` is then not
    /// looked at), else those of `set`, the set of the used channels (`None`: they do not
    /// support the filter).
    #[inline(always)]
    pub(super) fn of<B: AsRef<[Real]>>(
        model: &'m EkfModel<B>,
        ws: &[Real],
        y: &[Real],
        all_used: bool,
        set: Option<&'m SetEquations>,
    ) -> Self {
        if all_used {
            let (u, alg) = model.fast_pass(y);
            return Equations::Fast { u, alg };
        }
        match set {
            Some(set) => {
                let (u, alg, theta) = model.set_pass(set, y, ws);
                Equations::Gram { u, set, alg, theta }
            }
            None => Equations::Unusable,
        }
    }

    /// Whether the sample gives a process input.
    pub(crate) fn usable(&self) -> bool {
        self.u().is_some()
    }

    #[inline]
    pub(crate) fn u(&self) -> Option<Vector3<Real>> {
        match self {
            Equations::Fast { u, .. } => Some(*u),
            Equations::Gram { u, .. } => *u,
            Equations::Unusable => None,
        }
    }

    pub(crate) fn own_input(&self) -> Option<&OwnedInput> {
        match self {
            Equations::Gram {
                set, u: Some(_), ..
            } => Some(&set.gram.input),
            _ => None,
        }
    }

    pub(crate) fn gram(&self) -> Option<&Gram> {
        match self {
            Equations::Gram { set, .. } => Some(&set.gram),
            _ => None,
        }
    }

    /// The sample's algebraic equations.
    #[inline]
    pub(crate) fn algebraic(&self) -> Option<Algebraic<'_>> {
        match self {
            Equations::Fast { alg, .. } => Some(*alg),
            Equations::Gram { set, alg, .. } => Some(set.gram.algebraic(alg)),
            Equations::Unusable => None,
        }
    }

    /// The process input of this sample, if usable.
    #[inline]
    pub(super) fn input<'a>(&'a self, h: &'a EkfConstants) -> Option<ProcessInput<'a>> {
        match self {
            Equations::Fast { u, .. } => Some(ProcessInput {
                u: *u,
                sc: &h.process_quadratic,
                sst: &h.process_noise,
            }),
            Equations::Gram {
                u: Some(u), set, ..
            } => Some(ProcessInput {
                u: *u,
                sc: &set.gram.input.sc,
                sst: &set.gram.input.sst,
            }),
            Equations::Gram { u: None, .. } | Equations::Unusable => None,
        }
    }
}

/// The posterior of one update.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Posterior {
    pub(super) mu: Vector3<Real>,
    pub(super) p: Matrix3<Real>,
    pub(super) nis: Real,
    pub(super) dof: usize,
}

/// The prediction to this sample and its update with the sample's equations.
pub(crate) struct Attempt {
    pub(super) prior_mu: Vector3<Real>,
    pub(super) prior_p: Matrix3<Real>,
    /// The mean predicted with the same inputs from the mirror image of the last posterior,
    /// where the prediction gave it ([`super::update::predict`]).
    pub(super) mirror_prior: Option<Vector3<Real>>,
    pub(super) post: Option<Posterior>,
    pub(super) flag: u16,
}

impl Attempt {
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn run<B: AsRef<[Real]>>(
        model: &EkfModel<B>,
        state: &mut EkfState,
        eqs: &Equations<'_>,
        mask: &Vector3<Real>,
        g3: &Vector3<Real>,
        omega0: &Vector3<Real>,
        p0: &Matrix3<Real>,
    ) -> Attempt {
        let h = model.constants();
        let mut flag = 0;
        let now = eqs.input(h);
        if now.is_none() {
            flag |= flags::INPUT_HELD;
        }
        let sound = |mu: &Vector3<Real>, p: &Matrix3<Real>| {
            mu.iter().all(|v| v.is_finite() && v.abs() <= MAX_RATE) && covariance_ok(p, mask)
        };
        let (mut mu, mut p, mut mirror) =
            prior_of(model, state, mask, g3, now, h.options.integration, p0);
        // A prediction that this sample's own input breaks is the sample's fault, not the
        // filter's: the prediction without it stands, and the sample is screened (its NIS is
        // infinite) or not used.
        let mut input_breaks = false;
        let mut ok = sound(&mu, &p);
        if !ok && now.is_some() {
            let (m, c, _) = prior_of(model, state, mask, g3, None, h.options.integration, p0);
            if sound(&m, &c) {
                (mu, p, mirror) = (m, c, None);
                input_breaks = true;
                ok = true;
            }
        }
        if !ok {
            // Numerical breakdown (only with absurd inputs): start over (the channels'
            // bookkeeping stays).
            restart(state, omega0, p0, h.options.reinit_after);
            mu = *omega0;
            p = *p0;
            mirror = None;
            flag |= flags::REINIT;
        }
        let (prior_mu, prior_p) = (mu, p);
        let alg = eqs.algebraic();
        let mut post = None;
        if let Some(alg) = alg.filter(|a| a.p > 0 && a.dof > 0) {
            if h.options.reinit_after > 0 && state.exceed >= state.patience {
                state.exceed = 0;
                if let Some(w) = reinit_candidate(h, &alg, &mu, g3, mask) {
                    state.patience = state.patience.saturating_mul(2).min(1 << 24);
                    mu = w;
                    p = *p0;
                    for i in 0..3 {
                        if mask[i] == 0.0 {
                            p[(i, i)] = h.gyro_variance[i];
                        }
                    }
                    flag |= flags::REINIT;
                }
            }
            post = update(h, &mu, &p, &alg)
                .filter(|(_, c, _)| covariance_ok(c, mask))
                .map(|(m, c, nis)| Posterior {
                    mu: m,
                    p: c,
                    nis: if input_breaks { Real::INFINITY } else { nis },
                    dof: alg.dof,
                });
        }
        Attempt {
            prior_mu,
            prior_p,
            mirror_prior: mirror,
            post,
            flag,
        }
    }
}

impl Attempt {
    /// Euler only: the prediction of this sample with its own process input in place of the
    /// last sample's, and its update. The Euler prediction rests on the last sample's input
    /// alone, and a glitch there on a channel that only the differential equations see (its
    /// fault leaves no residual in its own sample's algebraic equations) shows only here,
    /// as a sample off the prediction. `None` without an input or a sound prediction.
    pub(super) fn with_own_input<B: AsRef<[Real]>>(
        model: &EkfModel<B>,
        state: &EkfState,
        eqs: &Equations<'_>,
        mask: &Vector3<Real>,
        g3: &Vector3<Real>,
    ) -> Option<Attempt> {
        let h = model.constants();
        let now = eqs.input(h)?;
        if !state.started {
            return None;
        }
        let (mu, p, _) = predict(
            h,
            Integration::Euler,
            &state.omega,
            &state.covariance,
            &now,
            &now,
            g3,
            mask,
            h.options.hold_q_factor,
        );
        if !(mu.iter().all(|v| v.is_finite() && v.abs() <= MAX_RATE) && covariance_ok(&p, mask)) {
            return None;
        }
        let alg = eqs.algebraic().filter(|a| a.p > 0 && a.dof > 0)?;
        let post = update(h, &mu, &p, &alg)
            .filter(|(_, c, _)| covariance_ok(c, mask))
            .map(|(m, c, nis)| Posterior {
                mu: m,
                p: c,
                nis,
                dof: alg.dof,
            })?;
        Some(Attempt {
            prior_mu: mu,
            prior_p: p,
            mirror_prior: None,
            post: Some(post),
            flag: 0,
        })
    }
}

/// Whether the state block of `p` is positive definite (its leading principal minors, in the
/// order of the axes) and the rest finite.
#[inline(always)]
pub(super) fn covariance_ok(p: &Matrix3<Real>, mask: &Vector3<Real>) -> bool {
    // Every entry looked at (no early exit: the loop compiles to a few vector compares).
    if !p.iter().fold(true, |ok, v| ok & v.is_finite()) {
        return false;
    }
    // The gyro axes' rows and columns replaced by those of the identity: the leading minors
    // are then those of the state block (a unit pivot for each gyro axis).
    let m = if mask.iter().all(|&m| m > 0.0) {
        *p
    } else {
        Matrix3::from_fn(|i, j| {
            if mask[i] > 0.0 && mask[j] > 0.0 {
                p[(i, j)]
            } else if i == j {
                1.0
            } else {
                0.0
            }
        })
    };
    let d1 = m[(0, 0)];
    let d2 = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    let d3 = m[(0, 0)] * (m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(2, 1)])
        - m[(0, 1)] * (m[(1, 0)] * m[(2, 2)] - m[(1, 2)] * m[(2, 0)])
        + m[(0, 2)] * (m[(1, 0)] * m[(2, 1)] - m[(1, 1)] * m[(2, 0)]);
    d1 > 0.0 && d2 > 0.0 && d3 > 0.0
}

/// The prior of this sample: the posterior of the last one predicted with the process input
/// of the last usable sample and `now` (this sample's, `None` if unusable or not to be used),
/// and the mean predicted from the last posterior's mirror image where the prediction gives it
/// ([`predict`]).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn prior_of<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    state: &EkfState,
    mask: &Vector3<Real>,
    g3: &Vector3<Real>,
    now: Option<ProcessInput<'_>>,
    integration: Integration,
    p0: &Matrix3<Real>,
) -> (Vector3<Real>, Matrix3<Real>, Option<Vector3<Real>>) {
    let h = model.constants();
    if !state.started {
        let mu = mix(mask, &state.omega, g3);
        let mut p = state.covariance;
        for i in 0..3 {
            if mask[i] == 0.0 {
                for k in 0..3 {
                    p[(i, k)] = 0.0;
                    p[(k, i)] = 0.0;
                }
                p[(i, i)] = h.gyro_variance[i];
            } else if p[(i, i)] == 0.0 {
                // A gyro axis whose reading went missing before the first sample.
                p[(i, i)] = p0[(i, i)].max(1.0);
            }
        }
        return (mu, p, None);
    }
    let last = state.last_input(h);
    let zero = ProcessInput {
        u: Vector3::zeros(),
        sc: &ZERO_SC,
        sst: &ZERO_SST,
    };
    let fresh = now.is_some();
    let in0 = last.or(now).unwrap_or(zero);
    let in1 = now.unwrap_or(in0);
    let q_factor = if fresh && state.previous_fresh {
        1.0
    } else {
        h.options.hold_q_factor
    };
    predict(
        h,
        integration,
        &state.omega,
        &state.covariance,
        &in0,
        &in1,
        g3,
        mask,
        q_factor,
    )
}

/// The evidence for the mirror images of the estimate from this sample (see
/// [`super::reinit`]): the image to move to, if one has enough.
#[inline(never)]
pub(super) fn branch_monitor<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    state: &mut EkfState,
    eqs: &Equations<'_>,
    attempt: &Attempt,
    mu_post: &Vector3<Real>,
    mask: &Vector3<Real>,
    g3: &Vector3<Real>,
) -> Option<u8> {
    let h = model.constants();
    let now = eqs.input(h)?;
    let i = if state.next_image + 1 >= h.n_images {
        0
    } else {
        state.next_image + 1
    };
    let image = h.branch_images[i];
    let v = match attempt.mirror_prior {
        Some(v) if image == MIRROR => v,
        _ => predict_mean(
            h,
            &image_of(image, &state.omega),
            &state.last_input(h).unwrap_or(now),
            &now,
            g3,
            mask,
        ),
    };
    state.next_image = i;
    let gain = evidence_gain(
        &attempt.prior_p,
        mask,
        &(mu_post - attempt.prior_mu),
        &(image_of(image, mu_post) - v),
    )?;
    let e = &mut state.branch_evidence[i];
    *e = (BRANCH_FORGETTING * *e + gain).max(-h.options.branch_evidence);
    (*e > h.options.branch_evidence && e.is_finite()).then_some(image)
}

pub(crate) fn to_rows(p: &Matrix3<Real>) -> [[Real; 3]; 3] {
    [
        [p[(0, 0)], p[(0, 1)], p[(0, 2)]],
        [p[(1, 0)], p[(1, 1)], p[(1, 2)]],
        [p[(2, 0)], p[(2, 1)], p[(2, 2)]],
    ]
}
