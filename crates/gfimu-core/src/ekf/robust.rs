//! Screening of the channels of a sample, and fault detection and isolation.
//!
//! **Screening.** A sample whose NIS exceeds its chi-square gate is examined channel by
//! channel, in the manner of a receiver-autonomous integrity monitor. *Detection*: if the used
//! channels agree among themselves (the NIS of the update with the prior's covariance widened
//! by [`CHECK_WIDENING`], so that the rate is free to move, is inside the gate), the sample is
//! off the prediction rather than a channel off the others, and no channel is rejected.
//! *Exclusion*: the [`CANDIDATES`] channels with the largest normalised residual beyond the
//! channel gate at the prediction that does not use the sample (Euler, from the last posterior;
//! there a fault cannot hide in the rate) are each left out in turn, and the one whose removal
//! leaves the most consistent rest is rejected (with any candidate exactly as good: two
//! channels that alone measure one angular acceleration cannot be told apart, and go together;
//! the sample's differential equations are then not formed, its algebraic ones are); and so on,
//! at most [`MAX_REJECTED`] channels while the rest keep more algebraic equations than the
//! state has axes. The rejection stands only if the rest is then consistent. A channel's
//! normalised residual is its whitened residual `e_k` of the linear fit of the used channels at
//! the predicted quadratic terms over its standard deviation (`1 - h_k` for unit noise, `h_k`
//! the leverage, plus what the prior's uncertainty adds). Channels between the Huber threshold
//! and the gate get the weight `huber_k / |r|` (Huber's M-estimator: convex, so the weighted
//! update has one solution and cannot create branches; gross errors get the weight 0 at the
//! gate instead of Huber's bounded influence, so that a glitch is rejected rather than
//! absorbed).
//!
//! **Isolation.** A channel rejected `isolate_after` times within `isolate_window` samples is
//! isolated: excluded from every sample until it recovers. Every `monitor_every` samples the
//! normalised residual of each used channel enters a running mean (factor [`MEAN_ALPHA`]); a mean
//! beyond [`BIAS_Z`] of its standard deviation isolates the worst channel (a persistent bias below
//! the gate), if the filter is consistent and a bias of that one channel explains the pattern of
//! all the means (the rate absorbs part of a persistent bias too; the part left unexplained below
//! [`SINGLE_FAULT_MISFIT`], and clearly less than for any other candidate). An isolated channel's
//! residual is its prediction from the others (variance `1 + h_k`); after `readmit_after`
//! consecutive checks inside the Huber threshold whose mean is within 3 of its standard deviations
//! of zero, it is used again. A channel is isolated only when the layout can tell its fault from
//! any other channel's ([`super::EkfModel::isolable`]) and the others still support the filter.
//!
//! **Fault test.** A bias too small for the per-sample gate is absorbed by the rate within a
//! few hundred samples (the posterior residuals shrink, and on a layout with as many algebraic
//! equations as rate axes vanish). `fault_test` acts first, at the prediction of every sample
//! that used every channel: a CUSUM of the NIS excess detects the fault within a few samples,
//! and a GLR on the innovations accumulated meanwhile (linear in the channel faults with the
//! rate known: a fault of channel `k` moves them along its column of the compressed algebraic
//! equations) picks the channel, which is isolated when the pick is clear (an unclear pick keeps
//! the accumulated innovations for the next decision). Channels whose
//! faults leave parallel residuals (`parallel_faults`) have equal GLRs: the pick is clear when
//! it beats every channel the layout tells apart from it, and a clear pick the layout cannot
//! isolate withholds its fault group from every sample for [`WITHHOLD_TIME`] (`withhold`):
//! left in, the fault drives the rate through the differential equations until the residual
//! it leaves at the drifted prediction looks like another channel's, which would then be
//! rejected and isolated. Such channels are rejected together by screening.
//!
//! **Persistent gating.** The fault test needs every channel; a fault that screening gates on
//! every sample is found instead by an exponential count of each channel's gated samples
//! (`persistent_gating`): gated on more than [`PERSISTENT_SHARE`] of the samples of the last
//! [`FAULT_WINDOW`] seconds, the channel has a detected fault, isolated where the layout tells
//! it apart and flagged [`super::flags::FAULT_DETECTED`] otherwise.

use super::Real;
use nalgebra::{Matrix3, Vector3, Vector6};

use super::constants::ROW_A;
use super::model::{Algebraic, ChannelFit, EkfModel, Gram};
use super::precision::rounding_tol;
use super::sample::Equations;
use super::small::{chi2_gate, norm2_head};
use super::state::{
    CHANNEL_STATE_LEN, EkfState, WS_CLEAN, WS_GATED, WS_ISOLATED, WS_LAST_GATED, WS_LAST_STRIKE,
    WS_MEAN, WS_STRIKES, WS_WEIGHT,
};
use super::update::{reference_q, update};
use crate::math::{self, Float};

/// A sample beyond `reject_nis_factor` times the gate is rejected as a whole only within a
/// burst of this many inconsistent samples in a row: beyond it the inconsistency is a model
/// error (a bias on every channel, a diverged filter), which the updates and the divergence
/// check deal with, not a glitch.
pub const REJECT_BURST: u32 = 3;
/// A sample whose NIS exceeds this many times the gate is never used, burst or not (the
/// divergence check re-initialises a filter that stays that far off).
pub const ABSURD_NIS: Real = 1e6;
/// At most this many channels are rejected in one sample.
pub const MAX_REJECTED: usize = 3;
/// Factor of the running mean of a channel's normalised residual.
pub const MEAN_ALPHA: Real = 0.125;
/// A running mean beyond this many of its standard deviations isolates the channel.
pub const BIAS_Z: Real = 6.0;
/// The part of the running means' energy a single channel's bias may leave unexplained for that
/// channel to be isolated on its mean.
pub const SINGLE_FAULT_MISFIT: Real = 0.25;
/// The prior covariance is widened by this factor for the consistency checks of screening.
pub const CHECK_WIDENING: Real = 100.0;
/// Channels examined for exclusion in each round of screening.
pub const CANDIDATES: usize = 3;
/// Normalised residuals within this relative tolerance of the worst one are ties (1e-6 in
/// double precision, 64 unit roundoffs in single).
const TIE: Real = rounding_tol(1e-6, 64.0);
/// Residual variances below this (for unit noise) cannot be checked: the channel's residual
/// is reproduced by the fit of the others (a leverage of 1).
const MIN_RESIDUAL_VARIANCE: Real = rounding_tol(1e-9, 64.0);

/// What screening did to one sample.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Screening {
    rejected: [usize; MAX_REJECTED],
    n_rejected: usize,
    n_weighted: usize,
}

impl Screening {
    pub(crate) fn changed(&self) -> bool {
        self.n_rejected + self.n_weighted > 0
    }

    pub(crate) fn rejected(&self) -> &[usize] {
        &self.rejected[..self.n_rejected]
    }
}

#[inline]
fn weight_of(ws: &[Real], k: usize) -> Real {
    ws[k * CHANNEL_STATE_LEN + WS_WEIGHT]
}

/// The linear fit of the used channels of `y` at `(mu, p)` with the current weights. `None`
/// if the used channels do not determine the equations.
/// `known`: the Gram factors of the current weights, if already at hand.
fn fit_at<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    ws: &[Real],
    y: &[Real],
    all_used: bool,
    known: Option<&Gram>,
    mu: &Vector3<Real>,
    p: &Matrix3<Real>,
) -> Option<ChannelFit> {
    let h = model.constants();
    let computed;
    let gram = match (all_used, known) {
        (true, _) => None,
        (false, Some(g)) => Some(g),
        (false, None) => {
            computed = model.gram(|k| weight_of(ws, k))?;
            Some(&computed)
        }
    };
    Some(model.channel_fit(gram, y, |k| weight_of(ws, k), reference_q(h, mu, p)))
}

/// The normalised residual of channel `k` (`None` if it has no data or cannot be checked).
#[inline(always)]
fn normalised<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    fit: &ChannelFit,
    ws: &[Real],
    k: usize,
    v: Real,
    mu: &Vector3<Real>,
    p: &Matrix3<Real>,
) -> Option<Real> {
    if !model.channel_ok(k, v) {
        return None;
    }
    let (e, var) = model.channel_residual(fit, k, v, weight_of(ws, k) > 0.0, mu, p);
    (var > MIN_RESIDUAL_VARIANCE && e.is_finite()).then(|| e / math::sqrt(var))
}

/// Screen one sample at the prior `(mu, p)` that does not use it; sets the workspace weights.
#[allow(clippy::too_many_arguments)]
pub(crate) fn screen<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    ws: &mut [Real],
    y: &[Real],
    eqs: &Equations<'_>,
    mu: &Vector3<Real>,
    p: &Matrix3<Real>,
    state_axes: usize,
    theta_ref: &Vector6<Real>,
) -> Screening {
    let h = model.constants();
    let o = &h.options;
    let mut out = Screening {
        rejected: [0; MAX_REJECTED],
        n_rejected: 0,
        n_weighted: 0,
    };
    // With more algebraic equations than the state has axes the checks free the rate (the
    // prior widened); with no more, a sample cannot be checked with the rate free, and the
    // checks are at the prediction itself: the parity residual with the rate known, whose
    // redundancy `N - rank A` is what [`crate::faults`] reports isolable.
    let rate_free = eqs.algebraic().is_some_and(|a| a.dof > state_axes);
    let (cov, min_dof) = if rate_free {
        (p * CHECK_WIDENING, state_axes)
    } else {
        (*p, 0)
    };
    // The NIS of the channels with the current weights (over its gate), or `None` when they
    // keep no more equations than `min_dof`.
    let check = |ws: &[Real]| -> Option<Real> {
        let g = model
            .gram(|k| weight_of(ws, k))
            .filter(|g| g.dof > min_dof)?;
        let (_, own, _) = model.gram_pass(&g, y, ws, &reference_q(h, mu, &cov), theta_ref);
        let alg = g.algebraic(&own);
        let gate = chi2_gate(alg.dof, o.nis_gate_z);
        update(h, mu, &cov, &alg).map(|(_, _, nis)| nis / gate)
    };
    // Detection: the used channels agree among themselves (with the rate free to move): the
    // sample is off the prediction, not a channel off the others.
    if eqs.algebraic().is_none() || check(ws).is_none_or(|r| r <= 1.0) {
        return screen_huber(model, ws, y, eqs, mu, p, out);
    }
    let mut all_used = matches!(eqs, Equations::Fast { .. });
    let mut consistent = false;
    while out.n_rejected < MAX_REJECTED && !consistent {
        // Candidates: the channels that look worst from the prediction (a fault cannot hide
        // in the rate there).
        let Some(fit) = fit_at(model, ws, y, all_used, None, mu, p) else {
            break;
        };
        let mut cand: [(usize, Real); CANDIDATES] = [(usize::MAX, 0.0); CANDIDATES];
        for (k, &v) in y.iter().enumerate() {
            // With the rate known only a fault the layout tells apart from any other channel's
            // is rejected (else the prediction's own error would be put on some channel).
            if weight_of(ws, k) <= 0.0 || !(rate_free || model.isolable(k)) {
                continue;
            }
            if let Some(r) = normalised(model, &fit, ws, k, v, mu, p).map(Real::abs)
                && r > o.channel_gate_z
                && r > cand[CANDIDATES - 1].1
            {
                cand[CANDIDATES - 1] = (k, r);
                cand.sort_unstable_by(|a, b| b.1.total_cmp(&a.1));
            }
        }
        // Exclusion: the candidate whose removal leaves the others consistent, best first.
        let mut ratios = [Real::INFINITY; CANDIDATES];
        for (c, &(k, _)) in cand.iter().enumerate() {
            if k == usize::MAX {
                continue;
            }
            ws[k * CHANNEL_STATE_LEN + WS_WEIGHT] = 0.0;
            ratios[c] = check(ws).unwrap_or(Real::INFINITY);
            ws[k * CHANNEL_STATE_LEN + WS_WEIGHT] = 1.0;
        }
        let best = ratios.iter().copied().fold(Real::INFINITY, Real::min);
        if !best.is_finite() {
            break;
        }
        // Candidates whose removal is exactly as good cannot be told apart, and neither can
        // channels whose faults leave parallel residuals (a pair that alone measures one
        // angular acceleration; decided by the geometry, which rounding cannot tip at any size
        // of the fault): they go together.
        let mut n_group = 0;
        let mut group = [0usize; MAX_REJECTED];
        let mut add = |k: usize, group: &mut [usize; MAX_REJECTED]| {
            if !group[..n_group].contains(&k) && n_group < MAX_REJECTED {
                group[n_group] = k;
                n_group += 1;
            }
        };
        for (c, &(k, _)) in cand.iter().enumerate() {
            if k != usize::MAX && ratios[c] <= best * (1.0 + TIE) + TIE {
                add(k, &mut group);
                if !model.isolable(k) {
                    for j in 0..y.len() {
                        if j != k && weight_of(ws, j) > 0.0 && parallel_faults(model, k, j) {
                            add(j, &mut group);
                        }
                    }
                }
            }
        }
        if out.n_rejected + n_group > MAX_REJECTED {
            break;
        }
        for &k in &group[..n_group] {
            ws[k * CHANNEL_STATE_LEN + WS_WEIGHT] = 0.0;
        }
        if n_group > 1 && check(ws).is_none() {
            for &k in &group[..n_group] {
                ws[k * CHANNEL_STATE_LEN + WS_WEIGHT] = 1.0;
            }
            break;
        }
        out.rejected[out.n_rejected..out.n_rejected + n_group].copy_from_slice(&group[..n_group]);
        out.n_rejected += n_group;
        all_used = false;
        consistent = check(ws).is_some_and(|r| r <= 1.0);
    }
    if out.n_rejected > 0 && !consistent {
        // The rejection stands only if the other channels are then consistent.
        for &k in &out.rejected[..out.n_rejected] {
            ws[k * CHANNEL_STATE_LEN + WS_WEIGHT] = 1.0;
        }
        out.n_rejected = 0;
        return out;
    }
    screen_huber(model, ws, y, eqs, mu, p, out)
}

/// The fault test's slack: the CUSUM adds `NIS - (1 + CUSUM_SLACK) dof` per sample.
pub const CUSUM_SLACK: Real = 1.0;
/// The CUSUM at which the fault test decides (a fault is detected).
pub const CUSUM_ALARM: Real = 40.0;
/// The GLR of the likeliest channel must exceed that of any other by this much to isolate it.
pub const GLR_MARGIN: Real = 25.0;
/// ... and explain at least this share of the accumulated innovations.
pub const GLR_SHARE: Real = 0.75;

/// What [`fault_test`] found at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FaultAlarm {
    /// No alarm.
    None,
    /// An alarm, and the channel that explains it was isolated.
    Isolated,
    /// An alarm that no channel could be isolated for: the pick was unclear, or the layout
    /// detects the fault of the likeliest channel but cannot tell it from another's, or the
    /// other channels would not support the filter ([`super::flags::FAULT_DETECTED`]).
    Unattributed,
    /// An alarm the layout cannot isolate whose fault group the pick is clear for: the group is
    /// withheld ([`withhold`]; [`super::flags::FAULT_DETECTED`]).
    Withheld,
}

/// The fault test of a sample that used every channel, at its prediction `(mu, p)`: a CUSUM of the
/// NIS excess over `(1 + CUSUM_SLACK) dof` detects a persistent fault too small for the per-sample
/// gate; while it is above `dof` the whitened innovations `nu = z' - R q(mu)` accumulate (their sum
/// is cleared when it returns to zero, and when an alarm is attributed; an alarm whose pick is
/// unclear keeps it and restarts the CUSUM from `dof`). At [`CUSUM_ALARM`] the channel whose column
/// `c_k` of the compressed algebraic equations best explains their sum is the likeliest fault (the
/// GLR of a bias of channel `k` over `n` samples is `(c_k . sum nu)^2 / (n |c_k|^2)`, the
/// innovation being linear in the channel faults with the rate known): the pick is clear when its
/// GLR exceeds that of every channel the layout tells apart from it by [`GLR_MARGIN`] and explains
/// [`GLR_SHARE`] of the sum. A clear pick is isolated (if the layout can tell its fault apart,
/// [`EkfModel::isolable`], and the others still support the filter), else its fault group is
/// withheld (`withhold`). Returns what the test found.
#[inline(always)]
pub(crate) fn fault_test<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    ws: &mut [Real],
    state: &mut EkfState,
    nis: Real,
    alg: &Algebraic<'_>,
    mu: &Vector3<Real>,
    p: &Matrix3<Real>,
) -> FaultAlarm {
    // A clean filter's sample stops here (the CUSUM at zero and the NIS inside its reference).
    if state.cusum == 0.0 && nis <= (1.0 + CUSUM_SLACK) * alg.dof as Real {
        return FaultAlarm::None;
    }
    fault_evidence(model, ws, state, nis, alg, mu, p)
}

/// [`fault_test`] past its early exit: the CUSUM, the innovations and the decision.
#[inline(never)]
fn fault_evidence<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    ws: &mut [Real],
    state: &mut EkfState,
    nis: Real,
    alg: &Algebraic<'_>,
    mu: &Vector3<Real>,
    p: &Matrix3<Real>,
) -> FaultAlarm {
    let h = model.constants();
    let dof = alg.dof as Real;
    let reference = (1.0 + CUSUM_SLACK) * dof;
    state.cusum = (state.cusum + nis - reference).max(0.0);
    if state.cusum.is_nan() || state.cusum <= 0.0 {
        state.cusum = 0.0;
        state.fault_n = 0;
        state.fault_sum = Vector6::zeros();
        return FaultAlarm::None;
    }
    // The innovations accumulate once the CUSUM holds more than one sample's share of evidence
    // (a clean filter rarely gets there, so its step does not pay for them).
    if state.cusum <= dof {
        return FaultAlarm::None;
    }
    let nu = alg.z - alg.rm * reference_q(h, mu, p);
    state.fault_sum += nu;
    state.fault_n = state.fault_n.saturating_add(1);
    if state.cusum < CUSUM_ALARM {
        return FaultAlarm::None;
    }
    let n = state.fault_n as Real;
    let sum = state.fault_sum;
    let total = norm2_head(&sum, alg.p) / n;
    // The GLR of a bias of channel `k` (`None` for a channel not used or without a column).
    let glr = |k: usize| -> Option<Real> {
        let e = k * CHANNEL_STATE_LEN;
        if ws[e + WS_WEIGHT] < 1.0 || ws[e + WS_ISOLATED] > 0.5 {
            return None;
        }
        let c = model.compressed_column(k);
        let cc: Real = c.iter().map(|v| v * v).sum();
        if cc.is_nan() || cc <= 0.0 {
            return None;
        }
        let cs: Real = c.iter().zip(sum.iter()).map(|(a, b)| a * b).sum();
        Some(cs * cs / (n * cc))
    };
    let mut best: (usize, Real) = (usize::MAX, 0.0);
    for k in 0..h.n_sensors {
        if let Some(t) = glr(k)
            && t > best.1
        {
            best = (k, t);
        }
    }
    // The runner-up is the likeliest channel the layout tells apart from the likeliest one:
    // channels whose faults leave parallel residuals have equal GLRs and are one explanation.
    let mut second: Real = 0.0;
    if best.0 != usize::MAX {
        for j in 0..h.n_sensors {
            if j != best.0
                && !parallel_faults(model, best.0, j)
                && let Some(t) = glr(j)
            {
                second = second.max(t);
            }
        }
    }
    let clear = best.0 != usize::MAX && best.1 - second > GLR_MARGIN && best.1 >= GLR_SHARE * total;
    if !clear {
        // Not told apart yet: the innovations keep accumulating (the margin of a persistent
        // fault grows with their number) toward the next decision, the CUSUM counting again
        // from one sample's share; it clears them when it returns to zero.
        state.cusum = dof;
        return FaultAlarm::Unattributed;
    }
    state.cusum = 0.0;
    state.fault_n = 0;
    state.fault_sum = Vector6::zeros();
    if isolate(model, ws, state, best.0) {
        FaultAlarm::Isolated
    } else if withhold(model, ws, state, best.0) {
        FaultAlarm::Withheld
    } else {
        FaultAlarm::Unattributed
    }
}

/// How long (s) the fault group of a fault the layout detects but cannot isolate is withheld
/// (`withhold`) after the fault test picked it; a fault that persists is picked again within
/// a few samples of the group's return.
pub const WITHHOLD_TIME: Real = 0.25;

/// Whether channel `k` belongs to the withheld fault group: the channel the fault test picked
/// and those whose faults leave residuals parallel to its own (the layout cannot tell them
/// apart, [`parallel_faults`]).
pub(crate) fn withheld<B: AsRef<[Real]>>(model: &EkfModel<B>, state: &EkfState, k: usize) -> bool {
    state
        .withheld
        .is_some_and(|j| j == k || parallel_faults(model, j, k))
}

/// Withhold the fault group of channel `k` (`k` and the channels whose faults the layout cannot
/// tell from its own) from every sample for [`WITHHOLD_TIME`]: its fault is detected and the
/// group is where it lies, but not which channel of the group has it. Left in, the fault would
/// drive the rate through the differential equations until the residual it leaves at the
/// drifted prediction looked like another channel's. Only if the fault is detectable and the
/// other channels keep more algebraic equations than the state has axes (the samples are then
/// still screened with the rate free). Returns whether the group is withheld.
fn withhold<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    ws: &mut [Real],
    state: &mut EkfState,
    k: usize,
) -> bool {
    let h = model.constants();
    let in_group = |j: usize| j == k || parallel_faults(model, k, j);
    let state_axes = h.state_mask().iter().filter(|&&m| m > 0.0).count();
    let isolated = |j: usize| ws[j * CHANNEL_STATE_LEN + WS_ISOLATED] > 0.5;
    let keeps = model
        .gram(|j| if in_group(j) || isolated(j) { 0.0 } else { 1.0 })
        .is_some_and(|g| g.dof > state_axes);
    if !keeps || state.withheld.is_some() {
        return false;
    }
    state.withheld = Some(k);
    // At least one sample (the cast saturates for a tiny `dt`).
    let samples = (WITHHOLD_TIME / h.dt) as u64 + 1;
    state.withheld_until = state.time.saturating_add(samples);
    for j in (0..h.n_sensors).filter(|&j| in_group(j)) {
        ws[j * CHANNEL_STATE_LEN + WS_WEIGHT] = 0.0;
    }
    state.isolation_generation = state.isolation_generation.wrapping_add(1);
    true
}

/// End the withholding of a fault group ([`withhold`]) whose time is up. Returns whether a
/// group is still withheld.
#[inline(always)]
pub(crate) fn withholding(state: &mut EkfState) -> bool {
    state.withheld.is_some() && still_withheld(state)
}

#[cold]
#[inline(never)]
fn still_withheld(state: &mut EkfState) -> bool {
    if state.time < state.withheld_until {
        return true;
    }
    state.withheld = None;
    state.isolation_generation = state.isolation_generation.wrapping_add(1);
    false
}

/// The persistent-gating test's window (s): a channel gated by screening (rejected or
/// down-weighted) on more than [`PERSISTENT_SHARE`] of the samples of the last `FAULT_WINDOW`
/// seconds (an exponential window: each gating counts `exp(-age / FAULT_WINDOW)`) has a
/// detected fault (`persistent_gating`).
pub const FAULT_WINDOW: Real = 1.0;
/// The share of the samples of [`FAULT_WINDOW`] above which a channel gated on them is gated
/// persistently.
pub const PERSISTENT_SHARE: Real = 0.5;

/// `time` on the clock of the strikes (see [`STRIKE_CLOCK`]).
fn clock(time: u64) -> Real {
    (time % STRIKE_CLOCK) as Real
}

/// Samples from `then` to `now` on the clock of the strikes (one wrap allowed).
fn since(now: Real, then: Real) -> Real {
    let d = now - then;
    if d < 0.0 { d + STRIKE_CLOCK as Real } else { d }
}

/// Whether faults of channels `k` and `j` leave parallel residuals with every channel used:
/// `|P_kj| >= sqrt(P_kk P_jj)` (to [`crate::faults::ISOLATION_MARGIN`]) for the residual
/// projector `P = I - U U^T`, `U` the orthonormal basis of range(A) in the row table. Parallel
/// there, they are parallel for every set of channels that holds both.
pub(crate) fn parallel_faults<B: AsRef<[Real]>>(model: &EkfModel<B>, k: usize, j: usize) -> bool {
    let (a, b) = (
        &model.row(k)[ROW_A..ROW_A + 6],
        &model.row(j)[ROW_A..ROW_A + 6],
    );
    let dot = |u: &[Real], v: &[Real]| u.iter().zip(v).map(|(x, y)| x * y).sum::<Real>();
    let (pkk, pjj, pkj) = (1.0 - dot(a, a), 1.0 - dot(b, b), -dot(a, b));
    // The tables' rows `a` carry rounding errors of a few unit roundoffs: the tolerances of
    // `crate::faults` in double precision, multiples of the unit roundoff in single.
    const DETECTABLE_TOL: Real = rounding_tol(crate::faults::DETECTABLE_TOL as Real, 64.0);
    const ISOLATION_MARGIN: Real = rounding_tol(crate::faults::ISOLATION_MARGIN as Real, 256.0);
    pkk > DETECTABLE_TOL
        && pjj > DETECTABLE_TOL
        && pkj.abs() >= (1.0 - ISOLATION_MARGIN) * math::sqrt(pkk * pjj)
}

/// Huber weights, at the prediction, for the used channels between the threshold and the
/// gate.
fn screen_huber<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    ws: &mut [Real],
    y: &[Real],
    eqs: &Equations<'_>,
    mu: &Vector3<Real>,
    p: &Matrix3<Real>,
    mut out: Screening,
) -> Screening {
    let o = &model.constants().options;
    let all_used = out.n_rejected == 0 && matches!(eqs, Equations::Fast { .. });
    if let Some(fit) = fit_at(model, ws, y, all_used, None, mu, p) {
        for (k, &v) in y.iter().enumerate() {
            if weight_of(ws, k) > 0.0
                && let Some(r) = normalised(model, &fit, ws, k, v, mu, p)
                && r.abs() > o.huber_k
            {
                ws[k * CHANNEL_STATE_LEN + WS_WEIGHT] = o.huber_k / r.abs();
                out.n_weighted += 1;
            }
        }
    }
    out
}

/// The period of the sample clock of the strikes: `2^24` samples in single precision, `2^53` in
/// double (integers below it are exact in `Real`).
const STRIKE_CLOCK: u64 = 1 << Real::MANTISSA_DIGITS;

/// Count a rejection of channel `k` at sample `time`; isolate it after `isolate_after` within
/// the window.
pub(crate) fn strike<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    ws: &mut [Real],
    state: &mut EkfState,
    k: usize,
    time: u64,
) {
    let o = &model.constants().options;
    if o.isolate_after == 0 {
        return;
    }
    let e = k * CHANNEL_STATE_LEN;
    // The time modulo 2^(mantissa digits), so that it is exact in `Real` (the wrap is never
    // met in double precision; in single precision it comes after 2^24 samples).
    let t = clock(time);
    let age = since(t, ws[e + WS_LAST_STRIKE]);
    if age > o.isolate_window as Real {
        ws[e + WS_STRIKES] = 1.0;
    } else {
        ws[e + WS_STRIKES] += 1.0;
    }
    ws[e + WS_LAST_STRIKE] = t;
    if ws[e + WS_STRIKES] >= o.isolate_after as Real {
        isolate(model, ws, state, k);
    }
}

/// Count the channels screening gated in this sample (rejected or down-weighted, not dropped
/// or isolated) in an exponential window of [`FAULT_WINDOW`] seconds,
/// `g <- g exp(-age dt / FAULT_WINDOW) + 1` (`age` in samples since the last gating). A channel
/// gated on more than [`PERSISTENT_SHARE`] of the window's samples (`g dt > PERSISTENT_SHARE
/// FAULT_WINDOW`) has a detected fault: a rejected one is isolated where the layout tells its
/// fault apart; otherwise the fault is unattributed. Returns whether a fault is unattributed
/// (the sample is flagged [`super::flags::FAULT_DETECTED`]).
pub(crate) fn persistent_gating<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    ws: &mut [Real],
    state: &mut EkfState,
    y: &[Real],
) -> bool {
    let h = model.constants();
    if h.options.isolate_after == 0 {
        return false;
    }
    let t = clock(state.time);
    let mut unattributed = false;
    for (k, &v) in y.iter().enumerate() {
        let e = k * CHANNEL_STATE_LEN;
        let w = ws[e + WS_WEIGHT];
        if w >= 1.0
            || ws[e + WS_ISOLATED] > 0.5
            || !model.channel_ok(k, v)
            || withheld(model, state, k)
        {
            continue;
        }
        let decay = (-since(t, ws[e + WS_LAST_GATED]) * h.dt / FAULT_WINDOW).exponential();
        let gated = ws[e + WS_GATED] * decay + 1.0;
        ws[e + WS_GATED] = gated;
        ws[e + WS_LAST_GATED] = t;
        if gated * h.dt <= PERSISTENT_SHARE * FAULT_WINDOW {
            continue;
        }
        let rejected = w <= 0.0;
        if rejected && isolate(model, ws, state, k) {
            continue;
        }
        unattributed = true;
    }
    unattributed
}

/// Isolate channel `k` if the layout can tell its fault apart and the other channels still
/// support the filter.
fn isolate<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    ws: &mut [Real],
    state: &mut EkfState,
    k: usize,
) -> bool {
    let e = k * CHANNEL_STATE_LEN;
    if ws[e + WS_ISOLATED] > 0.5 || !model.isolable(k) {
        return false;
    }
    let keeps = model
        .gram(|j| {
            if j == k || ws[j * CHANNEL_STATE_LEN + WS_ISOLATED] > 0.5 {
                0.0
            } else {
                1.0
            }
        })
        .is_some();
    if !keeps {
        return false;
    }
    ws[e + WS_ISOLATED] = 1.0;
    ws[e + WS_WEIGHT] = 0.0;
    ws[e + WS_MEAN] = 0.0;
    ws[e + WS_CLEAN] = 0.0;
    ws[e + WS_GATED] = 0.0;
    state.n_isolated += 1;
    state.isolation_generation = state.isolation_generation.wrapping_add(1);
    true
}

fn readmit(ws: &mut [Real], state: &mut EkfState, k: usize) {
    let e = k * CHANNEL_STATE_LEN;
    ws[e + WS_ISOLATED] = 0.0;
    ws[e + WS_MEAN] = 0.0;
    ws[e + WS_STRIKES] = 0.0;
    ws[e + WS_CLEAN] = 0.0;
    state.n_isolated -= 1;
    state.isolation_generation = state.isolation_generation.wrapping_add(1);
}

/// The periodic residual check at the posterior `(mu, p)` of a used sample: running means of
/// the used channels (isolating a persistent bias), recovery of the isolated ones.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
pub(crate) fn monitor<B: AsRef<[Real]>>(
    model: &EkfModel<B>,
    ws: &mut [Real],
    state: &mut EkfState,
    y: &[Real],
    eqs: &Equations<'_>,
    mu: &Vector3<Real>,
    p: &Matrix3<Real>,
    consistent: bool,
) {
    // Compiled for the widest SIMD of the CPU (the periodic check of every channel).
    crate::simd::widest(
        #[inline(always)]
        || {
            let o = model.constants().options;
            let sd = math::sqrt(MEAN_ALPHA / (2.0 - MEAN_ALPHA));
            let all_used = matches!(eqs, Equations::Fast { .. });
            let Some(fit) = fit_at(model, ws, y, all_used, eqs.gram(), mu, p) else {
                return;
            };
            let mut worst: (usize, Real) = (usize::MAX, 0.0);
            for (k, &v) in y.iter().enumerate() {
                let e = k * CHANNEL_STATE_LEN;
                let used = ws[e + WS_WEIGHT] > 0.0;
                if used && ws[e + WS_WEIGHT] < 1.0 {
                    continue;
                }
                let Some(r) = normalised(model, &fit, ws, k, v, mu, p) else {
                    continue;
                };
                if ws[e + WS_ISOLATED] > 0.5 {
                    // Recovery: a streak of checks inside the Huber threshold whose mean is unbiased.
                    if r.abs() <= o.huber_k {
                        let n = ws[e + WS_CLEAN] + 1.0;
                        let mean = ws[e + WS_MEAN] + (r - ws[e + WS_MEAN]) / n;
                        ws[e + WS_CLEAN] = n;
                        ws[e + WS_MEAN] = mean;
                        if n >= o.readmit_after as Real && mean.abs() * math::sqrt(n) <= 3.0 {
                            readmit(ws, state, k);
                        }
                    } else {
                        ws[e + WS_CLEAN] = 0.0;
                        ws[e + WS_MEAN] = 0.0;
                    }
                } else if used {
                    let mean = (1.0 - MEAN_ALPHA) * ws[e + WS_MEAN] + MEAN_ALPHA * r;
                    ws[e + WS_MEAN] = mean;
                    if mean.abs() > worst.1 {
                        worst = (k, mean.abs());
                    }
                }
            }
            // Isolate on a mean only for the one channel whose bias explains the pattern of the means
            // (of the worst few; a tie, e.g. a pair that alone measures one angular acceleration,
            // isolates nothing): with the rate fitted too in a consistent filter that has more
            // algebraic equations than state axes, else with the rate known (the parity residual
            // of [`crate::faults`], a GLR: a bias `b` of channel `k` moves the normalised mean of
            // channel `j` by `b P_jk / sqrt(P_jj)`, and the channel whose column best explains the
            // means is the likeliest).
            if worst.1 <= BIAS_Z * sd {
                return;
            }
            let state_axes = model
                .constants()
                .state_mask()
                .iter()
                .filter(|&&m| m > 0.0)
                .count();
            let rate_free = consistent && eqs.algebraic().is_some_and(|a| a.dof > state_axes);
            let mut cand: [(usize, Real); CANDIDATES] = [(usize::MAX, 0.0); CANDIDATES];
            for k in 0..y.len() {
                let e = k * CHANNEL_STATE_LEN;
                let m = ws[e + WS_MEAN].abs();
                if ws[e + WS_WEIGHT] >= 1.0
                    && ws[e + WS_ISOLATED] < 0.5
                    && m > cand[CANDIDATES - 1].1
                {
                    cand[CANDIDATES - 1] = (k, m);
                    cand.sort_unstable_by(|a, b| b.1.total_cmp(&a.1));
                }
            }
            let mask = if rate_free {
                model.constants().state_mask()
            } else {
                Vector3::zeros()
            };
            let used = |j: usize| {
                let e = j * CHANNEL_STATE_LEN;
                ws[e + WS_WEIGHT] >= 1.0 && ws[e + WS_ISOLATED] < 0.5
            };
            let mean = |j: usize| ws[j * CHANNEL_STATE_LEN + WS_MEAN];
            let mut best = (usize::MAX, Real::INFINITY);
            let mut next = Real::INFINITY;
            for &(k, _) in cand.iter().filter(|c| c.0 != usize::MAX) {
                let f = model.fault_pattern_misfit(&fit, k, mu, &mask, used, mean);
                if f < best.1 {
                    next = best.1;
                    best = (k, f);
                } else {
                    next = next.min(f);
                }
            }
            if best.1 <= SINGLE_FAULT_MISFIT && next > 1.5 * best.1 {
                isolate(model, ws, state, best.0);
            }
        },
    )
}
