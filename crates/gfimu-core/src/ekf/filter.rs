//! The filter: state, one step, and the bookkeeping of screening, fault isolation and the
//! branch monitor.

use nalgebra::{Matrix3, Vector3, Vector6};

use super::constants::EkfConstants;
use super::model::{Algebraic, EkfModel, Gram, OwnedAlgebraic, OwnedInput, ProcessInput};
use super::options::{Integration, flags};
use super::reinit::{
    BRANCH_FORGETTING, evidence_gain, image_covariance, image_of, reinit_candidate,
};
use super::robust;
use super::small::{Matrix3x6, chi2_gate, cholesky};
use super::update::{mix, predict, predict_mean, update};
use crate::detail;
use crate::error::{Error, Result};
use crate::layout::GyroAxes;

/// Values per channel in a filter's workspace ([`EkfModel::workspace_len`]).
pub const CHANNEL_STATE_LEN: usize = 6;
/// Offsets in a channel's workspace entry.
pub(crate) const WS_WEIGHT: usize = 0;
pub(crate) const WS_ISOLATED: usize = 1;
pub(crate) const WS_MEAN: usize = 2;
pub(crate) const WS_STRIKES: usize = 3;
pub(crate) const WS_LAST_STRIKE: usize = 4;
pub(crate) const WS_CLEAN: usize = 5;

impl<B: AsRef<[f64]>> EkfModel<B> {
    /// Length of the per-channel workspace a filter of this model needs.
    pub fn workspace_len(&self) -> usize {
        self.constants().n_sensors * CHANNEL_STATE_LEN
    }
}

/// A rate beyond this (rad/s) is a numerical breakdown, not an estimate: the filter starts over.
pub const MAX_RATE: f64 = 1e15;

/// No information (the rate is held constant).
const ZERO_SC: Matrix3x6 = Matrix3x6::new(
    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
);
const ZERO_SST: Matrix3<f64> = Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);

/// The filter's state: the joint posterior of the three rates, the process history and the
/// bookkeeping of divergence, fault isolation and branch evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfState {
    pub(crate) omega: Vector3<f64>,
    pub(crate) covariance: Matrix3<f64>,
    pub(crate) started: bool,
    /// Process input of the last usable sample: `u`, and `sc`, `sst` when they came from the
    /// general path (`input_own`), else the constants'.
    pub(crate) has_input: bool,
    pub(crate) input_u: Vector3<f64>,
    pub(crate) input_own: bool,
    pub(crate) input_sc: Matrix3x6,
    pub(crate) input_sst: Matrix3<f64>,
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
    pub(crate) gate: f64,
    /// Whether some channel's weight is not 1 (the weights are rewritten every sample then).
    pub(crate) weights_dirty: bool,
    /// The last fit of the linear unknowns on the Gram path (coordinates in the orthonormal
    /// basis of range(A)), the reference of the next.
    pub(crate) theta_ref: Vector6<f64>,
    /// The isolation set the workspace weights were last written for.
    pub(crate) weights_generation: u32,
    /// Samples processed.
    pub(crate) time: u64,
    /// Channels isolated now, and a counter of changes of that set.
    pub(crate) n_isolated: usize,
    pub(crate) isolation_generation: u32,
    /// Evidence for each mirror image of the estimate, and the image looked at last.
    pub(crate) branch_evidence: [f64; 7],
    pub(crate) next_image: usize,
    /// Samples until the next residual check of every channel.
    pub(crate) until_monitor: u32,
}

impl EkfState {
    /// The process input of the last usable sample.
    fn last_input<'a>(&'a self, h: &'a EkfConstants) -> Option<ProcessInput<'a>> {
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

/// Length of [`EkfState::to_array`].
pub const STATE_LEN: usize = 80;

impl EkfState {
    /// The state as a flat array (to save a filter and carry on later, e.g. a pickle).
    pub fn to_array(&self) -> [f64; STATE_LEN] {
        let mut a = [0.0; STATE_LEN];
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        let mut at = 0;
        let mut put = |src: &[f64]| {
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
            f64::from(self.exceed),
            f64::from(self.within),
            f64::from(self.patience),
            self.gate_dof as f64,
            self.gate,
            f64::from(self.weights_generation),
            self.time as f64,
            self.n_isolated as f64,
            f64::from(self.isolation_generation),
            self.next_image as f64,
            f64::from(self.until_monitor),
        ]);
        a
    }

    /// A state from [`EkfState::to_array`].
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] / [`Error::InvalidGeometry`] when `a` is not such an array.
    pub fn from_array(a: &[f64]) -> Result<Self> {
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
        let count = |v: f64| -> Result<u64> {
            if (0.0..=9.007_199_254_740_992e15).contains(&v) && v == (v as u64) as f64 {
                Ok(v as u64)
            } else {
                Err(bad("a count is not a non-negative integer"))
            }
        };
        let small = |v: f64| -> Result<u32> {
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
        })
    }
}

/// What one [`Ekf::step`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Posterior rate after this sample (rad/s), all three axes (gyro axes: the gyro reading
    /// refined by the update).
    pub omega: [f64; 3],
    /// Posterior covariance ((rad/s)^2), row-major.
    pub covariance: [[f64; 3]; 3],
    /// Normalised innovation squared of the algebraic equations (NaN without an update).
    pub nis: f64,
    /// Degrees of freedom of the NIS (number of algebraic equations used; 0 without update).
    pub dof: usize,
    /// [`flags`] bits.
    pub flags: u8,
}

/// An extended Kalman filter of the angular rate. See the [module docs](super).
///
/// `B` holds the model's tables, `W` the per-channel workspace ([`EkfModel::workspace_len`]
/// values: weights, isolation and residual statistics); both are `Vec<f64>` with
/// `Ekf::new`, or borrowed / static arrays in firmware ([`Ekf::with_workspace`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Ekf<B, W> {
    model: EkfModel<B>,
    workspace: W,
    state: EkfState,
    subset: Subset,
    /// The Gram factors of a sample whose used channels are not the isolation set's.
    scratch: Option<Gram>,
    omega0: Vector3<f64>,
    p0: Matrix3<f64>,
}

/// The equations of the channels left when some are isolated, for the isolation set of
/// `generation`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Subset {
    gram: Option<Gram>,
    generation: u32,
}

const NO_SUBSET: Subset = Subset {
    gram: None,
    generation: u32::MAX,
};

fn check_initial(
    omega0: &[f64; 3],
    p0: &Matrix3<f64>,
    gyro: GyroAxes,
    name: &'static str,
) -> Result<()> {
    for (i, v) in omega0.iter().enumerate() {
        if !v.is_finite() {
            return Err(Error::NotFinite {
                argument: "omega0",
                detail: detail!("component {i} = {v}"),
            });
        }
    }
    if p0.iter().any(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            argument: name,
            detail: "an entry is NaN or infinite".into(),
        });
    }
    // The state block must be symmetric positive definite.
    let mut block = Matrix3::<f64>::identity();
    for i in 0..3 {
        for j in 0..3 {
            if !gyro.contains_index(i) && !gyro.contains_index(j) {
                block[(i, j)] = p0[(i, j)];
            }
        }
    }
    let asym = (block - block.transpose()).amax();
    if asym > 1e-12 * block.amax() || cholesky(&block, 0.0).is_none() {
        return Err(Error::OutOfRange {
            argument: name,
            requirement: "a positive variance or a symmetric positive-definite matrix",
            value: p0[(0, 0)],
        });
    }
    Ok(())
}

#[cfg(feature = "alloc")]
impl<B: AsRef<[f64]>> Ekf<B, alloc::vec::Vec<f64>> {
    /// A filter with prior `omega0` (rad/s; entries of gyro axes are ignored) and initial
    /// covariance `p0 * I` ((rad/s)^2, > 0) on the state axes.
    ///
    /// # Errors
    /// [`Error::NotFinite`] / [`Error::OutOfRange`] for a bad `omega0` or `p0`.
    pub fn new(model: EkfModel<B>, omega0: [f64; 3], p0: f64) -> Result<Self> {
        let ws = alloc::vec![0.0; model.workspace_len()];
        Self::with_workspace(model, ws, omega0, p0)
    }

    /// A filter with a full initial covariance `p0` ((rad/s)^2; the block of the state axes
    /// must be symmetric positive definite; rows of gyro axes are ignored).
    ///
    /// # Errors
    /// As `Ekf::new`.
    pub fn with_covariance(
        model: EkfModel<B>,
        omega0: [f64; 3],
        p0: [[f64; 3]; 3],
    ) -> Result<Self> {
        let ws = alloc::vec![0.0; model.workspace_len()];
        Self::with_workspace_and_covariance(model, ws, omega0, p0)
    }
}

impl<B: AsRef<[f64]>, W: AsRef<[f64]> + AsMut<[f64]>> Ekf<B, W> {
    /// As `Ekf::new`, with the per-channel workspace in `workspace`
    /// ([`EkfModel::workspace_len`] values; its contents are overwritten).
    ///
    /// # Errors
    /// As `Ekf::new`, and [`Error::ShapeMismatch`] for a workspace of the wrong length.
    pub fn with_workspace(
        model: EkfModel<B>,
        workspace: W,
        omega0: [f64; 3],
        p0: f64,
    ) -> Result<Self> {
        if !(p0.is_finite() && p0 > 0.0) {
            return Err(Error::OutOfRange {
                argument: "p0",
                requirement: "positive and finite",
                value: p0,
            });
        }
        Self::with_workspace_and_covariance(
            model,
            workspace,
            omega0,
            [[p0, 0.0, 0.0], [0.0, p0, 0.0], [0.0, 0.0, p0]],
        )
    }

    /// As `Ekf::with_covariance`, with the per-channel workspace in `workspace`.
    ///
    /// # Errors
    /// As [`Ekf::with_workspace`].
    pub fn with_workspace_and_covariance(
        model: EkfModel<B>,
        mut workspace: W,
        omega0: [f64; 3],
        p0: [[f64; 3]; 3],
    ) -> Result<Self> {
        if workspace.as_ref().len() != model.workspace_len() {
            return Err(Error::ShapeMismatch {
                argument: "workspace",
                expected: model.workspace_len(),
                got: workspace.as_ref().len(),
            });
        }
        let p = Matrix3::from_fn(|i, j| p0[i][j]);
        check_initial(&omega0, &p, model.constants().gyro_axes, "p0")?;
        let mask = model.constants().state_mask();
        let p = Matrix3::from_fn(|i, j| p[(i, j)] * mask[i] * mask[j]);
        let omega0 = Vector3::from(omega0);
        clear_workspace(workspace.as_mut());
        Ok(Ekf {
            state: initial_state(&omega0, &p, model.constants().options.reinit_after),
            model,
            workspace,
            subset: NO_SUBSET,
            scratch: None,
            omega0,
            p0: p,
        })
    }

    /// The model.
    pub fn model(&self) -> &EkfModel<B> {
        &self.model
    }

    /// The current state.
    pub fn state(&self) -> &EkfState {
        &self.state
    }

    /// Current estimate of the rate (rad/s).
    pub fn omega(&self) -> [f64; 3] {
        self.state.omega.into()
    }

    /// Current covariance ((rad/s)^2).
    pub fn covariance(&self) -> [[f64; 3]; 3] {
        to_rows(&self.state.covariance)
    }

    /// Whether channel `k` was left out of the last sample (dropped, gated or isolated).
    pub fn excluded(&self, k: usize) -> bool {
        self.workspace.as_ref()[k * CHANNEL_STATE_LEN + WS_WEIGHT] <= 0.0
    }

    /// The weight channel `k` had in the last sample: 1 used, 0 excluded, in between
    /// down-weighted by screening.
    pub fn channel_weight(&self, k: usize) -> f64 {
        self.workspace.as_ref()[k * CHANNEL_STATE_LEN + WS_WEIGHT]
    }

    /// Whether channel `k` is isolated (excluded until its residuals are consistent again).
    pub fn isolated(&self, k: usize) -> bool {
        self.workspace.as_ref()[k * CHANNEL_STATE_LEN + WS_ISOLATED] > 0.5
    }

    /// The per-channel workspace (weights of the last sample, isolation, residual statistics).
    pub fn workspace(&self) -> &[f64] {
        self.workspace.as_ref()
    }

    /// Carry on from a state and workspace saved with [`EkfState::to_array`] and
    /// [`Ekf::workspace`] from a filter of the same model.
    ///
    /// # Errors
    /// As [`EkfState::from_array`]; [`Error::ShapeMismatch`] / [`Error::InvalidGeometry`] for
    /// a workspace of the wrong length or contents, or a state that does not fit the model.
    pub fn restore(&mut self, state: &[f64], workspace: &[f64]) -> Result<()> {
        let s = EkfState::from_array(state)?;
        let ws = self.workspace.as_mut();
        if workspace.len() != ws.len() {
            return Err(Error::ShapeMismatch {
                argument: "workspace",
                expected: ws.len(),
                got: workspace.len(),
            });
        }
        let isolated = workspace
            .chunks_exact(CHANNEL_STATE_LEN)
            .filter(|e| e[WS_ISOLATED] > 0.5)
            .count();
        if workspace.iter().any(|v| v.is_nan())
            || isolated != s.n_isolated
            || s.next_image >= self.model.constants().n_images.max(1)
        {
            return Err(Error::InvalidGeometry {
                argument: "workspace",
                reason: "it does not belong to this filter's state and model".into(),
            });
        }
        ws.copy_from_slice(workspace);
        self.state = s;
        self.subset = NO_SUBSET;
        self.scratch = None;
        Ok(())
    }

    /// Back to the initial state (prior `omega0`, `p0`, no history, no channel isolated).
    pub fn reset(&mut self) {
        self.state = initial_state(
            &self.omega0,
            &self.p0,
            self.model.constants().options.reinit_after,
        );
        clear_workspace(self.workspace.as_mut());
        self.subset = NO_SUBSET;
    }

    /// Replace the estimate: the next sample's prior is `omega`, `covariance` (as for
    /// `Ekf::with_covariance`); the process history is kept.
    ///
    /// # Errors
    /// As `Ekf::with_covariance`, naming `covariance`.
    pub fn set_state(&mut self, omega: [f64; 3], covariance: [[f64; 3]; 3]) -> Result<()> {
        let p = Matrix3::from_fn(|i, j| covariance[i][j]);
        check_initial(&omega, &p, self.model.constants().gyro_axes, "covariance").map_err(|e| {
            match e {
                Error::NotFinite {
                    argument: "omega0",
                    detail,
                } => Error::NotFinite {
                    argument: "omega",
                    detail,
                },
                other => other,
            }
        })?;
        let mask = self.model.constants().state_mask();
        self.state.omega = Vector3::from(omega);
        self.state.covariance = Matrix3::from_fn(|i, j| p[(i, j)] * mask[i] * mask[j]);
        self.state.started = false;
        self.state.exceed = 0;
        self.state.branch_evidence = [0.0; 7];
        Ok(())
    }

    /// Process one sample: `y` (N accelerometer outputs, m/s^2, NaN for a missing channel)
    /// and `gyro` (one reading per gyro axis in x, y, z order, rad/s; empty for a GF-IMU).
    ///
    /// Fixed work, no allocation.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for wrong lengths (the only error; bad values are handled as
    /// described in the module docs).
    pub fn step(&mut self, y: &[f64], gyro: &[f64]) -> Result<StepReport> {
        let Ekf {
            model,
            workspace,
            state,
            subset,
            scratch,
            omega0,
            p0,
        } = self;
        let h = model.constants();
        let o = &h.options;
        if y.len() != h.n_sensors {
            return Err(Error::ShapeMismatch {
                argument: "y (one value per accelerometer)",
                expected: h.n_sensors,
                got: y.len(),
            });
        }
        if gyro.len() != h.gyro_axes.count() {
            return Err(Error::ShapeMismatch {
                argument: "gyro (one value per gyro axis)",
                expected: h.gyro_axes.count(),
                got: gyro.len(),
            });
        }
        let ws = workspace.as_mut();
        state.time += 1;
        let mut flag = 0u8;

        // Gyro readings in axis order. A missing one makes its axis a state axis for this
        // sample when the accelerometers determine its angular acceleration; else it is held.
        let mut g3 = state.omega;
        let mut mask = h.state_mask();
        let mut gyro_missing = false;
        if !h.gyro_axes.is_empty() {
            let mut j = 0;
            for axis in 0..3 {
                if h.gyro_axes.contains_index(axis) {
                    let v = gyro[j];
                    j += 1;
                    if v.is_finite() {
                        g3[axis] = v;
                    } else {
                        gyro_missing = true;
                        if h.wdot_determined(axis) {
                            mask[axis] = 1.0;
                        }
                    }
                }
            }
        }
        if gyro_missing {
            flag |= flags::GYRO_MISSING;
        }

        // The channels of this sample: dropped (NaN/inf, past the range) and isolated ones
        // get weight 0.
        let n_dropped = y
            .iter()
            .enumerate()
            .filter(|&(k, &v)| !model.channel_ok(k, v))
            .count();
        if n_dropped > 0
            || state.weights_dirty
            || state.weights_generation != state.isolation_generation
        {
            for (k, &v) in y.iter().enumerate() {
                let e = &mut ws[k * CHANNEL_STATE_LEN..(k + 1) * CHANNEL_STATE_LEN];
                e[WS_WEIGHT] = if model.channel_ok(k, v) && e[WS_ISOLATED] < 0.5 {
                    1.0
                } else {
                    0.0
                };
            }
            state.weights_dirty = n_dropped > 0;
            state.weights_generation = state.isolation_generation;
        }
        if n_dropped > 0 {
            flag |= flags::DROPPED;
        }
        if state.n_isolated > 0 {
            flag |= flags::ISOLATED;
        }

        // This sample's equations.
        if n_dropped == 0 && state.n_isolated > 0 && subset.generation != state.isolation_generation
        {
            subset.gram = model.gram(|k| ws[k * CHANNEL_STATE_LEN + WS_WEIGHT]);
            subset.generation = state.isolation_generation;
        }
        // A second slot for the factors of a screened sample (the first may hold the sample's own).
        let mut rescreened: Option<Gram> = None;
        let mut eqs = Equations::of(model, ws, y, n_dropped, state, subset, scratch);
        let mut attempt = Attempt::run(model, state, &eqs, &mask, &g3, omega0, p0);
        flag |= attempt.flag;

        // Screening: a sample above the NIS gate is looked at channel by channel.
        if let Some(post) = attempt.post
            && post.nis > nis_gate(state, post.dof, o.nis_gate_z)
        {
            let (mu_e, p_e) = prior_of(model, state, &mask, &g3, None, Integration::Euler, p0);
            let state_axes = mask.iter().filter(|&&m| m > 0.0).count();
            let screening = robust::screen(
                model,
                ws,
                y,
                &eqs,
                &mu_e,
                &p_e,
                state_axes,
                &state.theta_ref,
            );
            if screening.changed() {
                flag |= flags::GATED;
                state.weights_dirty = true;
                eqs = Equations::weighted(model, ws, y, state, &mut rescreened);
                attempt = Attempt::run(model, state, &eqs, &mask, &g3, omega0, p0);
                flag |= attempt.flag;
                for &k in screening.rejected() {
                    robust::strike(model, ws, state, k, state.time);
                }
            }
        }

        // A sample whose NIS stays far outside the gate, or whose update broke down, does not
        // update: the prediction carries on without it.
        let mut nis = f64::NAN;
        let mut dof = 0;
        let mut used = false;
        let (mut mu, mut p);
        let fresh;
        match attempt.post {
            Some(post)
                if post.nis <= o.reject_nis_factor * nis_gate(state, post.dof, o.nis_gate_z)
                    || (state.exceed >= robust::REJECT_BURST
                        && post.nis
                            <= robust::ABSURD_NIS * nis_gate(state, post.dof, o.nis_gate_z)) =>
            {
                mu = post.mu;
                p = post.p;
                nis = post.nis;
                dof = post.dof;
                used = true;
                fresh = eqs.usable();
                flag |= flags::USED;
            }
            other => {
                if other.is_some() {
                    flag |= flags::GATED;
                    state.exceed = state.exceed.saturating_add(1);
                    state.within = 0;
                }
                let held = prior_of(model, state, &mask, &g3, None, o.integration, p0);
                mu = held.0;
                p = held.1;
                fresh = false;
                flag |= flags::HELD;
            }
        }
        if used {
            if nis > nis_gate(state, dof, o.nis_gate_z) {
                state.exceed = state.exceed.saturating_add(1);
                state.within = 0;
            } else {
                state.exceed = 0;
                state.within = state.within.saturating_add(1);
                if state.within >= state.patience.saturating_mul(16) {
                    state.patience = o.reinit_after;
                }
            }
        }

        // The branch the dynamics support.
        // Not for a diverged filter: that is the divergence check's (a filter on a mirror image
        // is mildly inconsistent, by the differential equations).
        if used
            && nis <= o.reject_nis_factor * nis_gate(state, dof, o.nis_gate_z)
            && !gyro_missing
            && attempt.flag & flags::REINIT == 0
            && h.n_images > 0
            && o.branch_evidence.is_finite()
            && state.started
        {
            if let Some(image) = branch_monitor(model, state, &eqs, &attempt, &mu, &mask, &g3) {
                mu = image_of(image, &mu);
                p = image_covariance(image, &p);
                state.branch_evidence = [0.0; 7];
                flag |= flags::REINIT;
            }
        }

        // Residual statistics of every channel, and recovery of isolated ones.
        state.until_monitor = state.until_monitor.saturating_sub(1);
        if used && o.isolate_after > 0 && state.until_monitor == 0 {
            state.until_monitor = o.monitor_every;
            let consistent = nis <= nis_gate(state, dof, o.nis_gate_z) && state.exceed == 0;
            robust::monitor(model, ws, state, y, &eqs, &mu, &p, consistent);
        }

        state.omega = mu;
        state.covariance = p;
        state.started = true;
        if used && let Equations::Gram { theta, .. } = &eqs {
            state.theta_ref = *theta;
        }
        if fresh {
            if let Some(u) = eqs.u() {
                state.has_input = true;
                state.input_u = u;
                state.input_own = eqs.own_input().is_some();
                if let Some(inp) = eqs.own_input() {
                    state.input_sc = inp.sc;
                    state.input_sst = inp.sst;
                }
            }
        }
        state.previous_fresh = fresh;
        if state.n_isolated > 0 {
            flag |= flags::ISOLATED;
        }
        Ok(StepReport {
            omega: mu.into(),
            covariance: to_rows(&p),
            nis,
            dof,
            flags: flag,
        })
    }
}

/// A sample's equations: with every channel used, the constant tables; otherwise the Gram
/// factors of the used channels (kept while only isolated channels are left out) and the
/// sample's process input (if the used channels determine it) and algebraic equations.
pub(crate) enum Equations<'m> {
    Fast {
        u: Vector3<f64>,
        alg: Algebraic<'m>,
    },
    Gram {
        u: Option<Vector3<f64>>,
        gram: &'m Gram,
        alg: OwnedAlgebraic,
        /// The fitted coordinates of the linear unknowns (the next sample's reference).
        theta: Vector6<f64>,
    },
    Unusable,
}

impl<'m> Equations<'m> {
    /// The equations of `y`: the fast tables, the isolation set's cached Gram factors, or
    /// this sample's own (computed into `scratch`).
    #[allow(clippy::too_many_arguments)]
    fn of<B: AsRef<[f64]>>(
        model: &'m EkfModel<B>,
        ws: &[f64],
        y: &[f64],
        n_dropped: usize,
        state: &EkfState,
        subset: &'m Subset,
        scratch: &'m mut Option<Gram>,
    ) -> Self {
        let h = model.constants();
        if n_dropped == h.n_sensors {
            return Equations::Unusable;
        }
        if n_dropped == 0 && state.n_isolated == 0 {
            let (u, alg) = model.fast_pass(y);
            return Equations::Fast { u, alg };
        }
        if n_dropped == 0 {
            return match &subset.gram {
                Some(gram) => Self::with(model, ws, y, state, gram),
                None => Equations::Unusable,
            };
        }
        Self::weighted(model, ws, y, state, scratch)
    }

    /// The equations of the channels with the workspace's weights (Gram factors computed into
    /// `scratch`).
    pub(crate) fn weighted<B: AsRef<[f64]>>(
        model: &'m EkfModel<B>,
        ws: &[f64],
        y: &[f64],
        state: &EkfState,
        scratch: &'m mut Option<Gram>,
    ) -> Self {
        *scratch = model.gram(|k| ws[k * CHANNEL_STATE_LEN + WS_WEIGHT]);
        match scratch {
            Some(gram) => Self::with(model, ws, y, state, gram),
            None => Equations::Unusable,
        }
    }

    fn with<B: AsRef<[f64]>>(
        model: &EkfModel<B>,
        ws: &[f64],
        y: &[f64],
        state: &EkfState,
        gram: &'m Gram,
    ) -> Self {
        // Residuals about the last estimate's quadratic terms and the last fit.
        let q_ref = super::small::quad(&state.omega);
        let (u, alg, theta) = model.gram_pass(gram, y, ws, &q_ref, &state.theta_ref);
        Equations::Gram {
            u,
            gram,
            alg,
            theta,
        }
    }

    /// Whether the sample gives a process input.
    pub(crate) fn usable(&self) -> bool {
        self.u().is_some()
    }

    pub(crate) fn u(&self) -> Option<Vector3<f64>> {
        match self {
            Equations::Fast { u, .. } => Some(*u),
            Equations::Gram { u, .. } => *u,
            Equations::Unusable => None,
        }
    }

    pub(crate) fn own_input(&self) -> Option<&OwnedInput> {
        match self {
            Equations::Gram {
                gram, u: Some(_), ..
            } => Some(&gram.input),
            _ => None,
        }
    }

    pub(crate) fn gram(&self) -> Option<&Gram> {
        match self {
            Equations::Gram { gram, .. } => Some(gram),
            _ => None,
        }
    }

    /// The sample's algebraic equations.
    pub(crate) fn algebraic(&self) -> Option<Algebraic<'_>> {
        match self {
            Equations::Fast { alg, .. } => Some(*alg),
            Equations::Gram { gram, alg, .. } => Some(gram.algebraic(alg)),
            Equations::Unusable => None,
        }
    }

    /// The process input of this sample, if usable.
    fn input<'a>(&'a self, h: &'a EkfConstants) -> Option<ProcessInput<'a>> {
        match self {
            Equations::Fast { u, .. } => Some(ProcessInput {
                u: *u,
                sc: &h.process_quadratic,
                sst: &h.process_noise,
            }),
            Equations::Gram {
                u: Some(u), gram, ..
            } => Some(ProcessInput {
                u: *u,
                sc: &gram.input.sc,
                sst: &gram.input.sst,
            }),
            Equations::Gram { u: None, .. } | Equations::Unusable => None,
        }
    }
}

/// The posterior of one update.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Posterior {
    mu: Vector3<f64>,
    p: Matrix3<f64>,
    nis: f64,
    dof: usize,
}

/// The prediction to this sample and its update with the sample's equations.
pub(crate) struct Attempt {
    prior_mu: Vector3<f64>,
    prior_p: Matrix3<f64>,
    post: Option<Posterior>,
    flag: u8,
}

impl Attempt {
    #[allow(clippy::too_many_arguments)]
    fn run<B: AsRef<[f64]>>(
        model: &EkfModel<B>,
        state: &mut EkfState,
        eqs: &Equations<'_>,
        mask: &Vector3<f64>,
        g3: &Vector3<f64>,
        omega0: &Vector3<f64>,
        p0: &Matrix3<f64>,
    ) -> Attempt {
        let h = model.constants();
        let mut flag = 0;
        let now = eqs.input(h);
        if now.is_none() {
            flag |= flags::INPUT_HELD;
        }
        let (mut mu, mut p) = prior_of(model, state, mask, g3, now, h.options.integration, p0);
        if !(mu.iter().all(|v| v.is_finite() && v.abs() <= MAX_RATE) && covariance_ok(&p, mask)) {
            // Numerical breakdown (only with absurd inputs): start over (the channels'
            // bookkeeping stays).
            restart(state, omega0, p0, h.options.reinit_after);
            mu = *omega0;
            p = *p0;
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
                    nis,
                    dof: alg.dof,
                });
        }
        Attempt {
            prior_mu,
            prior_p,
            post,
            flag,
        }
    }
}

/// Whether the state block of `p` is positive definite (its leading principal minors, in the
/// order of the axes) and the rest finite.
fn covariance_ok(p: &Matrix3<f64>, mask: &Vector3<f64>) -> bool {
    if !p.iter().all(|v| v.is_finite()) {
        return false;
    }
    let mut idx = [0usize; 3];
    let mut n = 0;
    for i in 0..3 {
        if mask[i] > 0.0 {
            idx[n] = i;
            n += 1;
        }
    }
    let m = |a: usize, b: usize| p[(idx[a], idx[b])];
    let d1 = n < 1 || m(0, 0) > 0.0;
    let d2 = n < 2 || m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0) > 0.0;
    let d3 = n < 3 || {
        let det = m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1))
            - m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0))
            + m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0));
        det > 0.0
    };
    d1 && d2 && d3
}

/// The prior of this sample: the posterior of the last one predicted with the process input
/// of the last usable sample and `now` (this sample's, `None` if unusable or not to be used).
#[allow(clippy::too_many_arguments)]
fn prior_of<B: AsRef<[f64]>>(
    model: &EkfModel<B>,
    state: &EkfState,
    mask: &Vector3<f64>,
    g3: &Vector3<f64>,
    now: Option<ProcessInput<'_>>,
    integration: Integration,
    p0: &Matrix3<f64>,
) -> (Vector3<f64>, Matrix3<f64>) {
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
        return (mu, p);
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
fn branch_monitor<B: AsRef<[f64]>>(
    model: &EkfModel<B>,
    state: &mut EkfState,
    eqs: &Equations<'_>,
    attempt: &Attempt,
    mu_post: &Vector3<f64>,
    mask: &Vector3<f64>,
    g3: &Vector3<f64>,
) -> Option<u8> {
    let h = model.constants();
    let now = eqs.input(h)?;
    let i = if state.next_image + 1 >= h.n_images {
        0
    } else {
        state.next_image + 1
    };
    let image = h.branch_images[i];
    let from = image_of(image, &state.omega);
    let v = predict_mean(
        h,
        &from,
        &state.last_input(h).unwrap_or(now),
        &now,
        g3,
        mask,
    );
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

pub(crate) fn to_rows(p: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [p[(0, 0)], p[(0, 1)], p[(0, 2)]],
        [p[(1, 0)], p[(1, 1)], p[(1, 2)]],
        [p[(2, 0)], p[(2, 1)], p[(2, 2)]],
    ]
}

fn clear_workspace(ws: &mut [f64]) {
    for e in ws.chunks_exact_mut(CHANNEL_STATE_LEN) {
        e.fill(0.0);
        e[WS_WEIGHT] = 1.0;
        e[WS_LAST_STRIKE] = -1e300;
    }
}

/// The NIS gate of `dof` degrees of freedom (kept for the last `dof` asked).
fn nis_gate(state: &mut EkfState, dof: usize, z: f64) -> f64 {
    if dof != state.gate_dof {
        state.gate_dof = dof;
        state.gate = chi2_gate(dof, z);
    }
    state.gate
}

/// The initial rate state, keeping the channels' bookkeeping.
fn restart(state: &mut EkfState, omega0: &Vector3<f64>, p0: &Matrix3<f64>, patience: u32) {
    let fresh = initial_state(omega0, p0, patience);
    *state = EkfState {
        time: state.time,
        n_isolated: state.n_isolated,
        isolation_generation: state.isolation_generation,
        ..fresh
    };
}

fn initial_state(omega0: &Vector3<f64>, p0: &Matrix3<f64>, patience: u32) -> EkfState {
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
    }
}
