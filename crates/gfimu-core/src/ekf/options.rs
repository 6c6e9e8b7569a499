//! Tuning of the filter: everything that does not depend on the layout, and the status bits
//! of a step.

use super::Real;
use super::precision::to_f64;
use crate::error::{Error, Result};

/// How the differential equation is integrated from one sample to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integration {
    /// `w_k = w_{k-1} + dt f(w_{k-1}, y_{k-1})`, the paper's Eq. 40 form. First order: lags on
    /// fast time-varying motion (coning).
    Euler,
    /// Heun's trapezoid `w_k = w_{k-1} + dt/2 (f(w_{k-1}, y_{k-1}) + f(w~, y_k))`,
    /// `w~` the Euler predictor. Second order; the default.
    Trapezoid,
}

/// Tuning of the filter (everything that does not depend on the layout).
///
/// The defaults ([`EkfOptions::default`]) are the single source of the filter's defaults: the
/// Python bindings and the KF index read them from here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfOptions {
    /// Multiplier of the process noise `dt^2 S S^T` (> 0).
    pub q_scale: Real,
    /// Multiplier of the process noise for predictions that use a held (stale) input (>= 1).
    pub hold_q_factor: Real,
    /// Integration of the differential equation.
    pub integration: Integration,
    /// Second-order (Gaussian) measurement update; `false` gives the first-order EKF.
    pub second_order: bool,
    /// Re-initialise from the algebraic solution after this many consecutive samples whose
    /// NIS exceeds the gate; 0 disables divergence detection.
    pub reinit_after: u32,
    /// The NIS gate in standard deviations of a normal (Wilson-Hilferty chi-square quantile;
    /// 4 is about the 0.99997 quantile). A sample above it is screened channel by channel.
    pub nis_gate_z: Real,
    /// Gate of one channel's normalised residual, in standard deviations (> 0): a channel
    /// beyond it is rejected for the sample.
    pub channel_gate_z: Real,
    /// Huber threshold of the normalised residual (> 0, at most `channel_gate_z`): in a
    /// screened sample, a channel between this and the gate gets the weight `huber_k / |r|`.
    pub huber_k: Real,
    /// A sample whose NIS stays above `reject_nis_factor` times the gate after screening is
    /// rejected as a whole (>= 1): the prediction carries on without it.
    pub reject_nis_factor: Real,
    /// A channel rejected this many times within `isolate_window` samples is isolated
    /// (excluded until it recovers); 0 disables fault isolation.
    pub isolate_after: u32,
    /// The window of `isolate_after`, in samples (>= 1).
    pub isolate_window: u32,
    /// Every this many samples (>= 1) the residual of every channel enters its running mean
    /// (a persistent bias below the gate is isolated from it), and an isolated channel is
    /// checked for recovery.
    pub monitor_every: u32,
    /// Consecutive consistent checks after which an isolated channel is re-admitted (>= 1).
    pub readmit_after: u32,
    /// Evidence (log-likelihood ratio, > 0) at which the branch monitor moves the estimate to
    /// a mirror image of it that the process model supports better; `inf` disables it.
    pub branch_evidence: Real,
}

impl Default for EkfOptions {
    fn default() -> Self {
        EkfOptions {
            q_scale: 1.0,
            hold_q_factor: 100.0,
            integration: Integration::Trapezoid,
            second_order: true,
            reinit_after: 20,
            nis_gate_z: 4.0,
            channel_gate_z: 5.0,
            huber_k: 2.5,
            reject_nis_factor: 10.0,
            isolate_after: 3,
            isolate_window: 20,
            monitor_every: 32,
            readmit_after: 8,
            branch_evidence: 30.0,
        }
    }
}

impl EkfOptions {
    /// Check the ranges of the options.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] naming the option.
    pub fn validate(&self) -> Result<()> {
        let check = |ok: bool, argument: &'static str, requirement: &'static str, value: Real| {
            if ok {
                Ok(())
            } else {
                Err(Error::OutOfRange {
                    argument,
                    requirement,
                    value: to_f64(value),
                })
            }
        };
        let positive = |v: Real| v.is_finite() && v > 0.0;
        check(
            positive(self.q_scale),
            "q_scale",
            "positive and finite",
            self.q_scale,
        )?;
        check(
            positive(self.nis_gate_z),
            "nis_gate_z",
            "positive and finite",
            self.nis_gate_z,
        )?;
        check(
            self.hold_q_factor.is_finite() && self.hold_q_factor >= 1.0,
            "hold_q_factor",
            "finite and >= 1",
            self.hold_q_factor,
        )?;
        check(
            positive(self.channel_gate_z),
            "channel_gate_z",
            "positive and finite",
            self.channel_gate_z,
        )?;
        check(
            positive(self.huber_k) && self.huber_k <= self.channel_gate_z,
            "huber_k",
            "positive and at most channel_gate_z",
            self.huber_k,
        )?;
        check(
            self.reject_nis_factor >= 1.0 && !self.reject_nis_factor.is_nan(),
            "reject_nis_factor",
            ">= 1 (inf never rejects a whole sample)",
            self.reject_nis_factor,
        )?;
        check(
            self.isolate_window >= 1,
            "isolate_window",
            "at least 1 sample",
            self.isolate_window as Real,
        )?;
        check(
            self.monitor_every >= 1,
            "monitor_every",
            "at least 1 sample",
            self.monitor_every as Real,
        )?;
        check(
            self.readmit_after >= 1,
            "readmit_after",
            "at least 1 check",
            self.readmit_after as Real,
        )?;
        check(
            self.branch_evidence > 0.0,
            "branch_evidence",
            "positive (inf disables the branch monitor)",
            self.branch_evidence,
        )
    }
}

/// Bits of [`super::StepReport::flags`] (a `u16`). Every step sets [`flags::USED`] or [`flags::HELD`].
pub mod flags {
    /// The sample's algebraic equations updated the estimate.
    pub const USED: u16 = 1;
    /// At least one channel was dropped (NaN/inf or past its range).
    pub const DROPPED: u16 = 2;
    /// The sample did not update the estimate: the prediction carried on from the last good
    /// data with inflated process noise.
    pub const HELD: u16 = 4;
    /// The estimate was re-initialised at this sample (from the algebraic solution, to a
    /// mirror image the process model supports, or from the initial state after a numerical
    /// breakdown).
    pub const REINIT: u16 = 8;
    /// A gyro reading was not finite: its axis was estimated from the accelerometers (or held
    /// when they do not determine it).
    pub const GYRO_MISSING: u16 = 16;
    /// Screening rejected or down-weighted at least one channel, or rejected the sample, or
    /// (Euler integration) rejected the last sample's input: the prediction from this sample's
    /// own input fitted where the one from the last sample's did not.
    pub const GATED: u16 = 32;
    /// At least one channel is isolated (excluded until it is consistent again).
    pub const ISOLATED: u16 = 64;
    /// The sample's differential equations could not be formed (the channels that determine
    /// an angular acceleration were left out): the prediction used the last good input with
    /// inflated process noise.
    pub const INPUT_HELD: u16 = 128;
    /// A persistent fault that no channel could be isolated for: the fault test (the CUSUM of
    /// the NIS excess) alarmed, or screening gated a channel on most samples of the last second
    /// (persistent gating), and the layout's parity space detects the fault
    /// but does not tell its channel apart from another (`faults::isolable` false,
    /// `faults::detectable` true), or the other channels would not support the filter. Also
    /// every sample that withholds the fault group of such a fault (the channels the layout
    /// cannot tell apart from the one the fault test picked; see [`super::super::robust`]).
    pub const FAULT_DETECTED: u16 = 256;
    /// The flags of a sample that left a channel out (dropped, gated, isolated, or withheld
    /// with a detected fault the layout cannot isolate).
    pub const EXCLUDING: u16 = DROPPED | GATED | ISOLATED | FAULT_DETECTED;
}
