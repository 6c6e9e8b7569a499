//! The filter's state: the posterior of the rates, the process history and the bookkeeping of
//! divergence, fault isolation and branch evidence; its flat form ([`EkfState::to_array`]) and
//! the per-channel workspace.

use super::Real;
use nalgebra::{Matrix3, Vector3, Vector6};

use super::constants::EkfConstants;
use super::model::{EkfModel, ProcessInput};
use super::small::{Matrix3x6, chi2_gate};
use crate::detail;
use crate::error::{Error, Result};

/// Values per channel in a filter's workspace ([`EkfModel::workspace_len`]).
pub const CHANNEL_STATE_LEN: usize = 8;
/// Offsets in a channel's workspace entry.
pub(crate) const WS_WEIGHT: usize = 0;
pub(crate) const WS_ISOLATED: usize = 1;
pub(crate) const WS_MEAN: usize = 2;
pub(crate) const WS_STRIKES: usize = 3;
pub(crate) const WS_LAST_STRIKE: usize = 4;
pub(crate) const WS_CLEAN: usize = 5;
/// The channel's rejections by screening, counted in an exponential window of
/// [`super::robust::FAULT_WINDOW`] seconds (samples).
pub(crate) const WS_GATED: usize = 6;
/// The sample clock at the channel's last gating by screening.
pub(crate) const WS_LAST_GATED: usize = 7;
/// The time of the last strike of a channel that has none (-1e300 in double precision, -inf in
/// single).
const LONG_AGO: Real = LONG_AGO_F64 as Real;
const LONG_AGO_F64: f64 = -1e300;

impl<B: AsRef<[Real]>> EkfModel<B> {
    /// Length of the per-channel workspace a filter of this model needs.
    pub fn workspace_len(&self) -> usize {
        self.constants().n_sensors * CHANNEL_STATE_LEN
    }
}

/// A rate beyond this (rad/s) is a numerical breakdown, not an estimate: the filter starts over.
pub const MAX_RATE: Real = 1e15;

/// No information (the rate is held constant).
pub(super) const ZERO_SC: Matrix3x6 = Matrix3x6::new(
    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
);
pub(super) const ZERO_SST: Matrix3<Real> =
    Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);

/// The filter's state: the joint posterior of the three rates, the process history and the
/// bookkeeping of divergence, fault isolation and branch evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfState {
    pub(crate) omega: Vector3<Real>,
    pub(crate) covariance: Matrix3<Real>,
    pub(crate) started: bool,
    /// Process input of the last usable sample: `u`, and `sc`, `sst` when they came from the
    /// general path (`input_own`), else the constants'.
    pub(crate) has_input: bool,
    pub(crate) input_u: Vector3<Real>,
    pub(crate) input_own: bool,
    pub(crate) input_sc: Matrix3x6,
    pub(crate) input_sst: Matrix3<Real>,
    pub(crate) previous_fresh: bool,
    /// Consecutive samples with the NIS above / below the gate.
    pub(crate) exceed: u32,
    pub(crate) within: u32,
    /// Exceedances needed to try a re-initialisation: `reinit_after`, doubled after each
    /// re-initialisation (persistent model error such as a sensor bias is not divergence), back
    /// to `reinit_after` after 16 times as many samples in a row inside the gate.
    pub(crate) patience: u32,
    /// The NIS gate of `gate_dof` degrees of freedom.
    pub(crate) gate_dof: usize,
    pub(crate) gate: Real,
    /// Whether some channel's weight is not 1 (the weights are rewritten every sample then).
    pub(crate) weights_dirty: bool,
    /// The last fit of the linear unknowns on the Gram path (coordinates in the orthonormal
    /// basis of range(A)), the reference of the next.
    pub(crate) theta_ref: Vector6<Real>,
    /// The isolation set the workspace weights were last written for.
    pub(crate) weights_generation: u32,
    /// Samples processed.
    pub(crate) time: u64,
    /// Channels isolated now, and a counter of changes of that set.
    pub(crate) n_isolated: usize,
    pub(crate) isolation_generation: u32,
    /// Evidence for each mirror image of the estimate, and the image looked at last.
    pub(crate) branch_evidence: [Real; 7],
    pub(crate) next_image: usize,
    /// Samples until the next residual check of every channel.
    pub(crate) until_monitor: u32,
    /// The fault test (see [`super::robust`]): the CUSUM of the NIS excess, and the
    /// sum and number of the innovations since it last left zero.
    pub(crate) cusum: Real,
    pub(crate) fault_sum: Vector6<Real>,
    pub(crate) fault_n: u32,
    /// A fault the fault test found but the layout cannot isolate: the channel it picked,
    /// whose fault group ([`super::robust::withheld`]) is left out of every sample before
    /// `withheld_until` (the sample clock).
    pub(crate) withheld: Option<usize>,
    pub(crate) withheld_until: u64,
}

impl EkfState {
    /// The process input of the last usable sample.
    #[inline]
    pub(super) fn last_input<'a>(&'a self, h: &'a EkfConstants) -> Option<ProcessInput<'a>> {
        self.has_input.then_some(if self.input_own {
            ProcessInput {
                u: self.input_u,
                sc: &self.input_sc,
                sst: &self.input_sst,
            }
        } else {
            ProcessInput {
                u: self.input_u,
                sc: &h.process_quadratic,
                sst: &h.process_noise,
            }
        })
    }
}

/// The largest count a saved state holds (`2^53`, where f64 still counts by ones).
const MAX_COUNT: Real = (1u64 << 53) as Real;

/// Length of [`EkfState::to_array`].
pub const STATE_LEN: usize = 90;

impl EkfState {
    /// The state as a flat array (to save a filter and carry on later, e.g. a pickle).
    pub fn to_array(&self) -> [Real; STATE_LEN] {
        let mut a = [0.0; STATE_LEN];
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        let mut at = 0;
        let mut put = |src: &[Real]| {
            a[at..at + src.len()].copy_from_slice(src);
            at += src.len();
        };
        put(self.omega.as_slice());
        put(self.covariance.as_slice());
        put(self.input_u.as_slice());
        put(self.input_sc.as_slice());
        put(self.input_sst.as_slice());
        put(self.theta_ref.as_slice());
        put(&self.branch_evidence);
        put(&[
            flag(self.started),
            flag(self.has_input),
            flag(self.input_own),
            flag(self.previous_fresh),
            flag(self.weights_dirty),
            self.exceed as Real,
            self.within as Real,
            self.patience as Real,
            self.gate_dof as Real,
            self.gate,
            self.weights_generation as Real,
            self.time as Real,
            self.n_isolated as Real,
            self.isolation_generation as Real,
            self.next_image as Real,
            self.until_monitor as Real,
        ]);
        put(self.fault_sum.as_slice());
        put(&[self.cusum, self.fault_n as Real]);
        put(&[
            self.withheld.map_or(0.0, |k| (k + 1) as Real),
            self.withheld_until as Real,
        ]);
        a
    }

    /// A state from [`EkfState::to_array`].
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] / [`Error::InvalidGeometry`] when `a` is not such an array.
    pub fn from_array(a: &[Real]) -> Result<Self> {
        if a.len() != STATE_LEN {
            return Err(Error::ShapeMismatch {
                argument: "state",
                expected: STATE_LEN,
                got: a.len(),
            });
        }
        let bad = |why: &str| Error::InvalidGeometry {
            argument: "state",
            reason: detail!("not a gfimu EKF state: {why}"),
        };
        if a.iter().any(|v| !v.is_finite()) {
            return Err(bad("non-finite entries"));
        }
        let count = |v: Real| -> Result<u64> {
            if (0.0..=MAX_COUNT).contains(&v) && v == (v as u64) as Real {
                Ok(v as u64)
            } else {
                Err(bad("a count is not a non-negative integer"))
            }
        };
        let small = |v: Real| -> Result<u32> {
            u32::try_from(count(v)?).map_err(|_| bad("a count is too large"))
        };
        let mut at = 0;
        let mut take = |len: usize| {
            let s = &a[at..at + len];
            at += len;
            s
        };
        let omega = Vector3::from_column_slice(take(3));
        let covariance = Matrix3::from_column_slice(take(9));
        let input_u = Vector3::from_column_slice(take(3));
        let input_sc = Matrix3x6::from_column_slice(take(18));
        let input_sst = Matrix3::from_column_slice(take(9));
        let theta_ref = Vector6::from_column_slice(take(6));
        let mut branch_evidence = [0.0; 7];
        branch_evidence.copy_from_slice(take(7));
        let t = take(16);
        let fault_sum = Vector6::from_column_slice(take(6));
        let f = take(2);
        let held = take(2);
        if f[0] < 0.0 {
            return Err(bad("the fault test's sum is negative"));
        }
        let next_image = count(t[14])? as usize;
        if next_image >= 7 {
            return Err(bad("the image index is out of range"));
        }
        Ok(EkfState {
            omega,
            covariance,
            started: t[0] != 0.0,
            has_input: t[1] != 0.0,
            input_u,
            input_own: t[2] != 0.0,
            input_sc,
            input_sst,
            previous_fresh: t[3] != 0.0,
            exceed: small(t[5])?,
            within: small(t[6])?,
            patience: small(t[7])?,
            gate_dof: count(t[8])? as usize,
            gate: t[9],
            weights_dirty: t[4] != 0.0,
            theta_ref,
            weights_generation: small(t[10])?,
            time: count(t[11])?,
            n_isolated: count(t[12])? as usize,
            isolation_generation: small(t[13])?,
            branch_evidence,
            next_image,
            until_monitor: small(t[15])?,
            cusum: f[0],
            fault_sum,
            fault_n: small(f[1])?,
            withheld: match count(held[0])? {
                0 => None,
                k => Some(k as usize - 1),
            },
            withheld_until: count(held[1])?,
        })
    }
}

/// Every channel used with weight 1, no strike, no running residual.
pub(super) fn clear_workspace(ws: &mut [Real]) {
    for e in ws.chunks_exact_mut(CHANNEL_STATE_LEN) {
        e.fill(0.0);
        e[WS_WEIGHT] = 1.0;
        e[WS_LAST_STRIKE] = LONG_AGO;
        e[WS_LAST_GATED] = LONG_AGO;
    }
}

/// The NIS gate of `dof` degrees of freedom (kept for the last `dof` asked).
#[inline]
pub(super) fn nis_gate(state: &mut EkfState, dof: usize, z: Real) -> Real {
    if dof != state.gate_dof {
        state.gate_dof = dof;
        state.gate = chi2_gate(dof, z);
    }
    state.gate
}

/// The initial rate state, keeping the channels' bookkeeping.
pub(super) fn restart(
    state: &mut EkfState,
    omega0: &Vector3<Real>,
    p0: &Matrix3<Real>,
    patience: u32,
) {
    let fresh = initial_state(omega0, p0, patience);
    *state = EkfState {
        time: state.time,
        n_isolated: state.n_isolated,
        isolation_generation: state.isolation_generation,
        withheld: state.withheld,
        withheld_until: state.withheld_until,
        ..fresh
    };
}

pub(super) fn initial_state(omega0: &Vector3<Real>, p0: &Matrix3<Real>, patience: u32) -> EkfState {
    EkfState {
        omega: *omega0,
        covariance: *p0,
        started: false,
        has_input: false,
        input_u: Vector3::zeros(),
        input_own: false,
        input_sc: ZERO_SC,
        input_sst: ZERO_SST,
        previous_fresh: false,
        exceed: 0,
        within: 0,
        patience,
        gate_dof: 0,
        gate: 0.0,
        weights_dirty: true,
        theta_ref: Vector6::zeros(),
        weights_generation: u32::MAX,
        time: 0,
        n_isolated: 0,
        isolation_generation: 0,
        branch_evidence: [0.0; 7],
        next_image: 0,
        until_monitor: 0,
        cusum: 0.0,
        fault_sum: Vector6::zeros(),
        fault_n: 0,
        withheld: None,
        withheld_until: 0,
    }
}
