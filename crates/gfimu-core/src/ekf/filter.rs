//! The filter: construction, one step, and the bookkeeping of screening, fault isolation and
//! the branch monitor.

use super::Real;
use nalgebra::{Matrix3, Vector3};

use super::model::{EkfModel, SetEquations};
use super::options::{Integration, flags};
use super::precision::{rounding_tol, to_f64};
use super::reinit::{image_covariance, image_of};
use super::robust;
use super::sample::{Attempt, Equations, branch_monitor, prior_of, to_rows};
use super::sets::{SetCache, SetKey};
use super::small::cholesky;
use super::state::{
    CHANNEL_STATE_LEN, EkfState, WS_ISOLATED, WS_WEIGHT, clear_workspace, initial_state, nis_gate,
};
use crate::detail;
use crate::error::{Error, Result};
use crate::layout::GyroAxes;

/// Where [`Ekf::run`] writes one row per sample, row-major.
#[derive(Debug)]
pub struct RunOutput<'a> {
    /// Posterior rates (n x 3, rad/s).
    pub omega: &'a mut [Real],
    /// Posterior covariances (n x 3 x 3, (rad/s)^2).
    pub covariance: &'a mut [Real],
    /// Normalised innovation squared (n).
    pub nis: &'a mut [Real],
    /// Degrees of freedom of the NIS (n).
    pub dof: &'a mut [usize],
    /// Status bits ([`flags`]) (n).
    pub flags: &'a mut [u16],
    /// The channels the sample left out, dropped, gated or isolated (n x N).
    pub excluded: &'a mut [bool],
}

/// What one [`Ekf::step`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Posterior rate after this sample (rad/s), all three axes (gyro axes: the gyro reading
    /// refined by the update).
    pub omega: [Real; 3],
    /// Posterior covariance ((rad/s)^2), row-major.
    pub covariance: [[Real; 3]; 3],
    /// Normalised innovation squared of the algebraic equations (NaN without an update).
    pub nis: Real,
    /// Degrees of freedom of the NIS (number of algebraic equations used; 0 without update).
    pub dof: usize,
    /// [`flags`] bits.
    pub flags: u16,
}

/// An extended Kalman filter of the angular rate. See the [module docs](super).
///
/// `B` holds the model's tables, `W` the per-channel workspace ([`EkfModel::workspace_len`]
/// values: weights, isolation and residual statistics); both are `Vec<Real>` with
/// `Ekf::new`, or borrowed / static arrays in firmware ([`Ekf::with_workspace`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Ekf<B, W> {
    model: EkfModel<B>,
    workspace: W,
    state: EkfState,
    /// The equations of the channel sets met (a channel dropped, rejected or isolated).
    sets: SetCache,
    /// The equations of a sample's channels when its set is not kept.
    scratch: Option<SetEquations>,
    omega0: Vector3<Real>,
    p0: Matrix3<Real>,
}

fn check_initial(
    omega0: &[Real; 3],
    p0: &Matrix3<Real>,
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
    let mut block = Matrix3::<Real>::identity();
    for i in 0..3 {
        for j in 0..3 {
            if !gyro.contains_index(i) && !gyro.contains_index(j) {
                block[(i, j)] = p0[(i, j)];
            }
        }
    }
    let asym = (block - block.transpose()).amax();
    if asym > rounding_tol(1e-12, 64.0) * block.amax() || cholesky(&block, 0.0).is_none() {
        return Err(Error::OutOfRange {
            argument: name,
            requirement: "a positive variance or a symmetric positive-definite matrix",
            value: to_f64(p0[(0, 0)]),
        });
    }
    Ok(())
}

#[cfg(feature = "alloc")]
impl<B: AsRef<[Real]>> Ekf<B, alloc::vec::Vec<Real>> {
    /// A filter with prior `omega0` (rad/s; entries of gyro axes are ignored) and initial
    /// covariance `p0 * I` ((rad/s)^2, > 0) on the state axes.
    ///
    /// # Errors
    /// [`Error::NotFinite`] / [`Error::OutOfRange`] for a bad `omega0` or `p0`.
    pub fn new(model: EkfModel<B>, omega0: [Real; 3], p0: Real) -> Result<Self> {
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
        omega0: [Real; 3],
        p0: [[Real; 3]; 3],
    ) -> Result<Self> {
        let ws = alloc::vec![0.0; model.workspace_len()];
        Self::with_workspace_and_covariance(model, ws, omega0, p0)
    }
}

impl<B: AsRef<[Real]>, W: AsRef<[Real]> + AsMut<[Real]>> Ekf<B, W> {
    /// As `Ekf::new`, with the per-channel workspace in `workspace`
    /// ([`EkfModel::workspace_len`] values; its contents are overwritten).
    ///
    /// # Errors
    /// As `Ekf::new`, and [`Error::ShapeMismatch`] for a workspace of the wrong length.
    pub fn with_workspace(
        model: EkfModel<B>,
        workspace: W,
        omega0: [Real; 3],
        p0: Real,
    ) -> Result<Self> {
        if !(p0.is_finite() && p0 > 0.0) {
            return Err(Error::OutOfRange {
                argument: "p0",
                requirement: "positive and finite",
                value: to_f64(p0),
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
        omega0: [Real; 3],
        p0: [[Real; 3]; 3],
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
            sets: SetCache::EMPTY,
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
    pub fn omega(&self) -> [Real; 3] {
        self.state.omega.into()
    }

    /// Current covariance ((rad/s)^2).
    pub fn covariance(&self) -> [[Real; 3]; 3] {
        to_rows(&self.state.covariance)
    }

    /// Whether channel `k` was left out of the last sample (dropped, gated or isolated).
    pub fn excluded(&self, k: usize) -> bool {
        self.workspace.as_ref()[k * CHANNEL_STATE_LEN + WS_WEIGHT] <= 0.0
    }

    /// The weight channel `k` had in the last sample: 1 used, 0 excluded, in between
    /// down-weighted by screening.
    pub fn channel_weight(&self, k: usize) -> Real {
        self.workspace.as_ref()[k * CHANNEL_STATE_LEN + WS_WEIGHT]
    }

    /// Whether channel `k` is isolated (excluded until its residuals are consistent again).
    pub fn isolated(&self, k: usize) -> bool {
        self.workspace.as_ref()[k * CHANNEL_STATE_LEN + WS_ISOLATED] > 0.5
    }

    /// The per-channel workspace (weights of the last sample, isolation, residual statistics).
    pub fn workspace(&self) -> &[Real] {
        self.workspace.as_ref()
    }

    /// Carry on from a state and workspace saved with [`EkfState::to_array`] and
    /// [`Ekf::workspace`] from a filter of the same model.
    ///
    /// # Errors
    /// As [`EkfState::from_array`]; [`Error::ShapeMismatch`] / [`Error::InvalidGeometry`] for
    /// a workspace of the wrong length or contents, or a state that does not fit the model.
    pub fn restore(&mut self, state: &[Real], workspace: &[Real]) -> Result<()> {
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
            || s.withheld
                .is_some_and(|k| k >= self.model.constants().n_sensors)
            || s.next_image >= self.model.constants().n_images.max(1)
        {
            return Err(Error::InvalidGeometry {
                argument: "workspace",
                reason: "it does not belong to this filter's state and model".into(),
            });
        }
        ws.copy_from_slice(workspace);
        self.state = s;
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
    }

    /// Replace the estimate: the next sample's prior is `omega`, `covariance` (as for
    /// `Ekf::with_covariance`); the process history is kept.
    ///
    /// # Errors
    /// As `Ekf::with_covariance`, naming `covariance`.
    pub fn set_state(&mut self, omega: [Real; 3], covariance: [[Real; 3]; 3]) -> Result<()> {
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

    /// [`Ekf::step`] over `n` samples, `y` (n x N) and `gyro` (n x G, the gyro axes in x, y, z
    /// order), row-major, writing one row per sample into `out`; `keep_going` is called every
    /// [`crate::interrupt::CHECK_EVERY`] samples. No allocation. Interrupted, the filter holds
    /// the state after the last sample it processed.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for buffers that do not hold n rows, else as [`Ekf::step`], and
    /// [`Error::Interrupted`] when `keep_going` returns `false`.
    pub fn run(
        &mut self,
        y: &[Real],
        gyro: &[Real],
        out: RunOutput<'_>,
        keep_going: crate::interrupt::KeepGoing<'_>,
    ) -> Result<()> {
        let h = self.model.constants();
        let (n_sensors, g) = (h.n_sensors(), h.gyro_axes().count());
        let n = y.len() / n_sensors.max(1);
        crate::error::check_rows(
            n,
            &[
                ("y (n, N)", y.len(), n_sensors),
                ("gyro (n, G)", gyro.len(), g),
                ("omega (n, 3)", out.omega.len(), 3),
                ("covariance (n, 3, 3)", out.covariance.len(), 9),
                ("nis (n)", out.nis.len(), 1),
                ("dof (n)", out.dof.len(), 1),
                ("flags (n)", out.flags.len(), 1),
                ("excluded (n, N)", out.excluded.len(), n_sensors),
            ],
        )?;
        for k in 0..n {
            if k % crate::interrupt::CHECK_EVERY == 0 {
                crate::interrupt::check(keep_going)?;
            }
            let r = self.step(
                &y[k * n_sensors..(k + 1) * n_sensors],
                &gyro[k * g..(k + 1) * g],
            )?;
            out.omega[3 * k..3 * k + 3].copy_from_slice(&r.omega);
            for (i, row) in r.covariance.iter().enumerate() {
                out.covariance[9 * k + 3 * i..9 * k + 3 * i + 3].copy_from_slice(row);
            }
            out.nis[k] = r.nis;
            out.dof[k] = r.dof;
            out.flags[k] = r.flags;
            let excluded = &mut out.excluded[k * n_sensors..(k + 1) * n_sensors];
            for (j, e) in excluded.iter_mut().enumerate() {
                *e = r.flags & flags::EXCLUDING != 0 && self.excluded(j);
            }
        }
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
    pub fn step(&mut self, y: &[Real], gyro: &[Real]) -> Result<StepReport> {
        crate::simd::widest(
            #[inline(always)]
            || self.step_inline(y, gyro),
        )
    }

    /// [`Ekf::step`], inlined into its caller (compiled for the caller's instruction set).
    #[inline(always)]
    fn step_inline(&mut self, y: &[Real], gyro: &[Real]) -> Result<StepReport> {
        let Ekf {
            model,
            workspace,
            state,
            sets,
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
        let mut flag = 0u16;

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

        // The channels of this sample: dropped (NaN/inf, past the range), isolated and withheld
        // ones get weight 0.
        let withholding = robust::withholding(state);
        let n_dropped = model.dropped_count(y);
        if n_dropped > 0
            || state.weights_dirty
            || state.weights_generation != state.isolation_generation
        {
            for (e, ok) in ws
                .chunks_exact_mut(CHANNEL_STATE_LEN)
                .zip(model.outputs_ok(y))
            {
                e[WS_WEIGHT] = if ok && e[WS_ISOLATED] < 0.5 { 1.0 } else { 0.0 };
            }
            if withholding {
                for k in (0..y.len()).filter(|&k| robust::withheld(model, state, k)) {
                    ws[k * CHANNEL_STATE_LEN + WS_WEIGHT] = 0.0;
                }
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

        // This sample's equations: every channel, or a set of them (kept in the cache when its
        // key fits, else formed into `scratch` for this sample).
        let all_used = n_dropped == 0 && state.n_isolated == 0 && !withholding;
        let set = if all_used || n_dropped == h.n_sensors {
            None
        } else if let Some(key) = SetKey::of(ws) {
            let i = sets.slot(model, &key, ws, state.time);
            sets.get(i)
        } else {
            *scratch = model
                .gram(|k| ws[k * CHANNEL_STATE_LEN + WS_WEIGHT])
                .map(SetEquations::new);
            scratch.as_ref()
        };
        let mut eqs = Equations::of(model, ws, y, all_used, set);
        // A set screening leaves, to keep once this sample no longer looks at it, and a slot
        // for its equations if they are not kept (`scratch` may hold the sample's own).
        let mut rescreened: Option<SetEquations> = None;
        let mut to_keep: Option<SetKey> = None;
        let mut attempt = Attempt::run(model, state, &eqs, &mask, &g3, omega0, p0);
        flag |= attempt.flag;

        // Euler: a sample off the prediction that agrees with the prediction from its own
        // input instead of the last sample's had a glitch in that input (see
        // `Attempt::with_own_input`): the glitch does not drive the estimate.
        let mut own_input = false;
        if o.integration == Integration::Euler
            && attempt.flag & flags::REINIT == 0
            && let Some(post) = attempt.post
            && post.nis > nis_gate(state, post.dof, o.nis_gate_z)
            && let Some(alt) = Attempt::with_own_input(model, state, &eqs, &mask, &g3)
            && let Some(alt_post) = alt.post
            && alt_post.nis <= nis_gate(state, alt_post.dof, o.nis_gate_z)
        {
            attempt = alt;
            own_input = true;
            // The last sample's input is screened out.
            flag |= flags::GATED;
        }

        // Screening: a sample above the NIS gate is looked at channel by channel.
        if let Some(post) = attempt.post
            && post.nis > nis_gate(state, post.dof, o.nis_gate_z)
        {
            let (mu_e, p_e, _) = prior_of(model, state, &mask, &g3, None, Integration::Euler, p0);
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
                let key = SetKey::of(ws);
                let set = match key.as_ref().and_then(|k| sets.find(k)) {
                    Some(i) => sets.get(i),
                    None => {
                        rescreened = model
                            .gram(|k| ws[k * CHANNEL_STATE_LEN + WS_WEIGHT])
                            .map(SetEquations::new);
                        to_keep = key;
                        rescreened.as_ref()
                    }
                };
                eqs = Equations::of(model, ws, y, false, set);
                attempt = Attempt::run(model, state, &eqs, &mask, &g3, omega0, p0);
                flag |= attempt.flag;
                for &k in screening.rejected() {
                    robust::strike(model, ws, state, k, state.time);
                }
                if robust::persistent_gating(model, ws, state, y) {
                    flag |= flags::FAULT_DETECTED;
                }
            }
        }

        // A sample whose NIS stays far outside the gate, or whose update broke down, does not
        // update: the prediction carries on without it.
        let mut nis = Real::NAN;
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

        // The fault test of a sample that used every channel.
        if used
            && o.isolate_after > 0
            && let Equations::Fast { alg, .. } = &eqs
        {
            let alarm = robust::fault_test(
                model,
                ws,
                state,
                nis,
                alg,
                &attempt.prior_mu,
                &attempt.prior_p,
            );
            if matches!(
                alarm,
                robust::FaultAlarm::Unattributed | robust::FaultAlarm::Withheld
            ) {
                flag |= flags::FAULT_DETECTED;
            }
        }

        // The branch the dynamics support.
        // Not for a diverged filter: that is the divergence check's (a filter on a mirror image
        // is mildly inconsistent, by the differential equations).
        if used
            && nis <= o.reject_nis_factor * nis_gate(state, dof, o.nis_gate_z)
            && !gyro_missing
            && attempt.flag & flags::REINIT == 0
            && !own_input
            && h.n_images > 0
            && o.branch_evidence.is_finite()
            && state.started
        {
            if let Some(image) = branch_monitor(model, state, &eqs, &attempt, &mu, &mask, &g3) {
                move_to_image(image, &mut mu, &mut p, state);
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
        if used
            && let Equations::Gram {
                theta: Some(theta), ..
            } = &eqs
        {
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
        if let Some(key) = to_keep {
            sets.insert(&key, rescreened, state.time);
        }
        if state.n_isolated > 0 {
            flag |= flags::ISOLATED;
        }
        if withholding {
            flag |= flags::FAULT_DETECTED;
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

/// The estimate moved to its image `image` by the branch monitor. Out of line and cold: the
/// monitor's decision is then a branch (predicted not taken), not a select that would make the
/// next sample's prediction wait for the monitor's evidence.
#[cold]
#[inline(never)]
fn move_to_image(image: u8, mu: &mut Vector3<Real>, p: &mut Matrix3<Real>, state: &mut EkfState) {
    *mu = image_of(image, mu);
    *p = image_covariance(image, p);
    state.branch_evidence = [0.0; 7];
}
