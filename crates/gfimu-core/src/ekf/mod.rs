//! Extended Kalman filter for the angular rate of a GF-IMU or GR-IMU (DESIGN §7.4, the
//! paper's Section 2.3).
//!
//! ## Model
//! Whiten the outputs (`y_k / sigma_k`) and split H into the linear unknowns
//! `A = [J_wdot | J_f]` and the quadratic columns `C`, so that `y = A [wdot; f] + C q(w) + v`
//! with `q(w) = [wy wz, wx wz, wx wy, wx^2, wy^2, wz^2]` and `v` white with unit covariance
//! (see `crate::equations`). With `S` the `wdot` rows of `pinv(A)` and `N` an orthonormal
//! basis of the left null space of `A`:
//!
//! - **process** (the differential equations, Eqs. 25, 34-36, 55-57, 69):
//!   `wdot = S (y - C q(w))`, integrated over one sample (see [`Integration`]), process noise
//!   `Q = q_scale dt^2 S S^T` (the accelerometer noise that passes through `S`);
//! - **measurement** (the algebraic equations, Eqs. 27, 37-39, 58-63, 70):
//!   `z = N^T y = N^T C q(w) + N^T v`, covariance `I`, `dof = N - rank A` equations.
//!
//! `N^T A = 0`, so the two noise terms are independent. The measurement is used in an
//! equivalent compressed form: with `N^T C = U_p Sigma V^T` (rank `p <= 6`),
//! `z' = U_p^T N^T y = R q(w) + v'` (`R = Sigma V^T`, `p x 6`, `cov v' = I`), and the
//! remaining `dof - p` components of `N^T y`, which do not depend on `w`, only enter the NIS.
//!
//! ## State and gyros (GR-IMU, Eqs. 67-70)
//! The filter carries the joint estimate of all three rates. Axes with a gyroscope are not
//! predicted: at every sample their prior is the gyro reading with variance `gyro_sigma^2`
//! (0 for an exact gyro), and the gyro rates enter `q(w)` in both models. The axes without a
//! gyroscope are the filter state. The planar case of Section 3.1 is the GR case with
//! `gyro_axes = "xy"` and zero readings. The angular accelerations of gyro axes are nuisance
//! unknowns kept in `A` (differentiating a gyro would add far more noise than it removes).
//!
//! ## Measurement update
//! A Gaussian (second-order) EKF update: for a quadratic measurement the predicted mean
//! `E[q(w)] = q(mu) + [P_yz, P_xz, P_xy, P_xx, P_yy, P_zz]` and covariance
//! `J P J^T + Sigma_2(P)` are exact for a Gaussian prior, so the update stays consistent near
//! `w = 0`, where a first-order EKF is overconfident ([`EkfOptions::second_order`]; off gives
//! the first-order EKF of DESIGN §7.4). The gain comes from a Cholesky solve with the
//! innovation covariance; the covariance update is the Joseph form
//! `P+ = (I - K H) P (I - K H)^T + K R K^T`, symmetrised. When a bound on the second-order
//! covariance is below [`SECOND_ORDER_NEGLIGIBLE`] of the unit measurement noise (steady
//! state), the same update runs in a 3 x 3 information form (no 6 x 6 factorisation).
//!
//! ## Timing
//! Row `k` of a run is the posterior after sample `k`. The prior of sample 0 is `omega0`,
//! `P0`. From sample `k-1` to `k` the rate is propagated with the differential equations
//! evaluated at `y_{k-1}` and at `y_k` (trapezoid, the default) or at `y_{k-1}` only (Euler,
//! DESIGN §7.4), then the algebraic equations of `y_k` update it.
//!
//! ## Bad samples
//! A channel that is NaN/inf or at or past its range (`|y| >= range`) is dropped for that
//! sample; the differential and algebraic equations are rebuilt for the valid channels by
//! fixed-size accumulations (no allocation). If the valid channels no longer span the range
//! of `A` (or a gyro reading is not finite, or nothing is valid) the sample is not used: the
//! prediction carries on with the last good process input and `hold_q_factor` times the
//! process noise, and the report says so ([`flags`]). When the NIS exceeds its chi-square gate
//! for `reinit_after` samples in a row, the rate is re-initialised from the algebraic solution
//! of the current sample (sign from the prediction), provided that solution fits the data
//! significantly better than the prediction does. Each re-initialisation doubles the count
//! needed for the next one (a persistent model error, e.g. a large sensor bias, is not
//! divergence); 16 times that many samples in a row inside the gate restore it.
//!
//! ## Allocation
//! [`EkfModel`] holds a fixed-size [`EkfHeader`] and the N-sized tables in any
//! `B: AsRef<[f64]>` (a `Vec` from `EkfModel::new` with `alloc`, or a static array in
//! firmware via [`EkfModel::from_parts`]). [`Ekf::step`] does fixed work and never allocates.
//!
//! ## Example
//! ```
//! # #[cfg(feature = "alloc")] {
//! use gfimu_core::ekf::{Ekf, EkfModel, EkfSpec};
//! use gfimu_core::layout::{GyroAxes, Sensor};
//! use gfimu_core::model::{output, variables};
//! let l = 1.0;
//! let spec = [([0.0; 3], [1.0, 0.0, 0.0]), ([0.0; 3], [0.0, 1.0, 0.0]), ([0.0; 3], [0.0, 0.0, 1.0]),
//!     ([l, 0.0, 0.0], [-1.0, 0.0, 0.0]), ([l, 0.0, 0.0], [0.0, 1.0, 0.0]),
//!     ([0.0, l, 0.0], [0.0, -1.0, 0.0]), ([0.0, l, 0.0], [0.0, 0.0, 1.0]),
//!     ([0.0, 0.0, l], [1.0, 0.0, 0.0]), ([0.0, 0.0, l], [0.0, 0.0, -1.0])]; // Fig. 6
//! let sensors: Vec<Sensor> = spec.iter().map(|(p, d)| Sensor::new(*p, *d).unwrap()).collect();
//! let sigma = vec![1e-3; 9];
//! let model = EkfModel::new(&sensors, &EkfSpec::new(1000.0, &sigma))?;
//! let w = [3.0, -4.0, 5.0];
//! let mut ekf = Ekf::new(model, [3.2, -3.9, 4.8], 1.0)?;
//! let x = variables(&w, &[0.0; 3], &[0.0, 0.0, 9.81]);
//! let y: Vec<f64> = sensors.iter().map(|s| output(s, &x)).collect();
//! for _ in 0..200 {
//!     ekf.step(&y, &[])?;
//! }
//! let est = ekf.omega();
//! assert!((0..3).all(|i| (est[i] - w[i]).abs() < 1e-6));
//! # }
//! # Ok::<(), gfimu_core::Error>(())
//! ```

#![allow(clippy::needless_range_loop)] // index loops over fixed-size blocks

#[cfg(feature = "alloc")]
mod build;
pub mod kf_index;
pub(crate) mod small;

#[cfg(feature = "alloc")]
pub use build::EkfSpec;

use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};

use crate::detail;
use crate::error::{Error, Result};
use crate::layout::GyroAxes;
use small::{
    Cholesky, Matrix3x6, chi2_gate, cholesky, dquad, norm2_head, quad, quad_bias, quadratic_form,
    symmetric,
};

/// Values per sensor in the row table: `1/sigma`, range, `a` (6), `c` (6).
pub const ROW_LEN: usize = 14;
/// Values per sensor in the fast table: `S` column (3) and compressed measurement column (6),
/// both multiplied by `1/sigma`.
pub const FAST_LEN: usize = 9;
/// Length of [`EkfHeader::to_array`].
pub const HEADER_LEN: usize = 160;

/// Smallest pivot accepted in the Gram matrix of the valid channels (it is the identity when
/// all channels are valid): below it the valid channels no longer span the range of `A`.
const MIN_GRAM_PIVOT: f64 = 1e-8;
/// Relative pivot tolerance of the rank-revealing factor of the algebraic information.
const ALGEBRAIC_RANK_TOL: f64 = 1e-10; // = crate::equations::ALGEBRAIC_RANK_TOL (no alloc here)

/// How the differential equation is integrated from one sample to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integration {
    /// `w_k = w_{k-1} + dt f(w_{k-1}, y_{k-1})` (DESIGN §7.4). First order: lags on fast
    /// time-varying motion (coning).
    Euler,
    /// Heun's trapezoid `w_k = w_{k-1} + dt/2 (f(w_{k-1}, y_{k-1}) + f(w~, y_k))`,
    /// `w~` the Euler predictor. Second order; the default.
    Trapezoid,
}

/// Tuning of the filter (everything that does not depend on the layout).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfOptions {
    /// Multiplier of the process noise `dt^2 S S^T` (> 0).
    pub q_scale: f64,
    /// Multiplier of the process noise for predictions that use a held (stale) input (>= 1).
    pub hold_q_factor: f64,
    /// Integration of the differential equation.
    pub integration: Integration,
    /// Second-order (Gaussian) measurement update; `false` gives the first-order EKF.
    pub second_order: bool,
    /// Re-initialise from the algebraic solution after this many consecutive samples whose
    /// NIS exceeds the gate; 0 disables divergence detection.
    pub reinit_after: u32,
    /// The NIS gate in standard deviations of a normal (Wilson-Hilferty chi-square quantile;
    /// 4 is about the 0.99997 quantile).
    pub nis_gate_z: f64,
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
        }
    }
}

impl EkfOptions {
    /// Check the ranges of the options.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] naming the option.
    pub fn validate(&self) -> Result<()> {
        let positive = |v: f64, argument: &'static str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::OutOfRange {
                    argument,
                    requirement: "positive and finite",
                    value: v,
                })
            }
        };
        positive(self.q_scale, "q_scale")?;
        positive(self.nis_gate_z, "nis_gate_z")?;
        if !(self.hold_q_factor.is_finite() && self.hold_q_factor >= 1.0) {
            return Err(Error::OutOfRange {
                argument: "hold_q_factor",
                requirement: "finite and >= 1",
                value: self.hold_q_factor,
            });
        }
        Ok(())
    }
}

/// Bits of [`StepReport::flags`].
pub mod flags {
    /// The sample's algebraic equations updated the estimate.
    pub const USED: u8 = 1;
    /// At least one channel was dropped (NaN/inf or past its range).
    pub const DROPPED: u8 = 2;
    /// The sample could not be used: the prediction carried on from the last good data with
    /// inflated process noise.
    pub const HELD: u8 = 4;
    /// The estimate was re-initialised at this sample (from the algebraic solution, or from
    /// the initial state after a numerical breakdown).
    pub const REINIT: u8 = 8;
    /// A gyro reading was not finite (the last one was held).
    pub const GYRO_MISSING: u8 = 16;
}

/// The layout-dependent constants of a filter (fixed size).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfHeader {
    pub(crate) n: usize,
    pub(crate) rank_a: usize,
    pub(crate) dof: usize,
    pub(crate) p: usize,
    pub(crate) extra: usize,
    pub(crate) gyro: GyroAxes,
    pub(crate) dt: f64,
    pub(crate) gyro_var: Vector3<f64>,
    /// Angular accelerations of the state axes from the coordinates of the linear fit in the
    /// orthonormal basis of range(A) (zero rows for gyro axes).
    pub(crate) es: Matrix3x6,
    /// `U^T C`: quadratic columns in the basis of range(A) (rows beyond rank A zero).
    pub(crate) guq: Matrix6<f64>,
    /// `S C` (zero rows for gyro axes).
    pub(crate) sc: Matrix3x6,
    /// `S S^T` (zero rows/columns for gyro axes).
    pub(crate) sst: Matrix3<f64>,
    /// `R` of the compressed measurement `z' = R q(w) + v'` (rows beyond p zero).
    pub(crate) rm: Matrix6<f64>,
    /// `R^T R` (derived from `rm`).
    pub(crate) mq: Matrix6<f64>,
    /// Gershgorin bound on the largest eigenvalue of `mq` (derived).
    pub(crate) m_bound: f64,
    pub(crate) options: EkfOptions,
}

impl EkfHeader {
    /// Number of accelerometers N.
    pub fn n_sensors(&self) -> usize {
        self.n
    }

    /// Number of algebraic equations `N - rank A` with every channel valid.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Rank of `A` (linear unknowns the layout spans).
    pub fn rank_a(&self) -> usize {
        self.rank_a
    }

    /// Rank `p` of the algebraic equations in the quadratic terms, `rank(N^T C)`.
    pub fn algebraic_rank(&self) -> usize {
        self.p
    }

    /// The gyro axes.
    pub fn gyro_axes(&self) -> GyroAxes {
        self.gyro
    }

    /// Sample interval (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The tuning options.
    pub fn options(&self) -> &EkfOptions {
        &self.options
    }

    /// Length of the tables this header describes.
    pub fn tables_len(&self) -> usize {
        self.n * (ROW_LEN + FAST_LEN) + self.extra * self.n
    }

    /// Fill the derived matrices.
    pub(crate) fn with_derived(mut self) -> Self {
        self.mq = symmetric(&(self.rm.transpose() * self.rm));
        self.m_bound = small::gershgorin(&self.mq);
        self
    }

    fn state_mask(&self) -> Vector3<f64> {
        Vector3::from_fn(|i, _| {
            if self.gyro.contains_index(i) {
                0.0
            } else {
                1.0
            }
        })
    }

    /// The header as a flat array (for firmware that embeds a precomputed filter).
    pub fn to_array(&self) -> [f64; HEADER_LEN] {
        let mut a = [0.0; HEADER_LEN];
        let o = &self.options;
        let head = [
            1.0, // format version
            self.n as f64,
            self.rank_a as f64,
            self.dof as f64,
            self.p as f64,
            self.extra as f64,
            self.gyro.bits() as f64,
            self.dt,
            o.q_scale,
            o.hold_q_factor,
            match o.integration {
                Integration::Euler => 0.0,
                Integration::Trapezoid => 1.0,
            },
            if o.second_order { 1.0 } else { 0.0 },
            o.reinit_after as f64,
            o.nis_gate_z,
        ];
        a[..head.len()].copy_from_slice(&head);
        let mut at = 16;
        for src in [
            self.gyro_var.as_slice(),
            self.es.as_slice(),
            self.guq.as_slice(),
            self.sc.as_slice(),
            self.sst.as_slice(),
            self.rm.as_slice(),
        ] {
            a[at..at + src.len()].copy_from_slice(src);
            at += src.len();
        }
        a
    }

    /// A header from [`EkfHeader::to_array`].
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] / [`Error::InvalidGeometry`] when `a` is not such an array.
    pub fn from_array(a: &[f64]) -> Result<Self> {
        if a.len() != HEADER_LEN {
            return Err(Error::ShapeMismatch {
                argument: "header",
                expected: HEADER_LEN,
                got: a.len(),
            });
        }
        let bad = |why: &str| Error::InvalidGeometry {
            argument: "header",
            reason: detail!("not a gfimu EKF header: {why}"),
        };
        if a[0] != 1.0 || a.iter().any(|v| !v.is_finite()) {
            return Err(bad("wrong version or non-finite entries"));
        }
        let count = |v: f64| -> Result<usize> {
            if (0.0..=1e9).contains(&v) && v == (v as u64) as f64 {
                Ok(v as usize)
            } else {
                Err(bad("a count is not a non-negative integer"))
            }
        };
        let (n, rank_a, dof, p, extra) = (
            count(a[1])?,
            count(a[2])?,
            count(a[3])?,
            count(a[4])?,
            count(a[5])?,
        );
        if n == 0 || rank_a > 6 || p > 6 || rank_a + dof != n || p + extra != dof {
            return Err(bad("inconsistent sizes"));
        }
        let options = EkfOptions {
            q_scale: a[8],
            hold_q_factor: a[9],
            integration: if a[10] == 0.0 {
                Integration::Euler
            } else {
                Integration::Trapezoid
            },
            second_order: a[11] != 0.0,
            reinit_after: count(a[12])?.min(u32::MAX as usize) as u32,
            nis_gate_z: a[13],
        };
        options.validate()?;
        if a[7] <= 0.0 {
            return Err(bad("dt must be positive"));
        }
        let mut at = 16;
        let mut take = |len: usize| {
            let s = &a[at..at + len];
            at += len;
            s
        };
        Ok(EkfHeader {
            n,
            rank_a,
            dof,
            p,
            extra,
            gyro: GyroAxes::from_bits(count(a[6])? as u8),
            dt: a[7],
            gyro_var: Vector3::from_column_slice(take(3)),
            es: Matrix3x6::from_column_slice(take(18)),
            guq: Matrix6::from_column_slice(take(36)),
            sc: Matrix3x6::from_column_slice(take(18)),
            sst: Matrix3::from_column_slice(take(9)),
            rm: Matrix6::from_column_slice(take(36)),
            mq: Matrix6::zeros(),
            m_bound: 0.0,
            options,
        }
        .with_derived())
    }
}

/// The constants of a filter: a fixed-size header and the N-sized tables in `B`.
///
/// Tables, all for whitened rows: per sensor `[1/sigma, range, a (6), c (6)]` with `a` the
/// sensor's row of an orthonormal basis of range(A) and `c` its row of `C`; then per sensor
/// the fast column `[S (3), U_p^T N^T (6)]` times `1/sigma`; then the `dof - p` rows of the
/// rest of `N^T` (row-major, times `1/sigma`).
#[derive(Debug, Clone, PartialEq)]
pub struct EkfModel<B> {
    header: EkfHeader,
    tables: B,
}

impl<B: AsRef<[f64]>> EkfModel<B> {
    /// A model from a header and its tables (e.g. exported from a model built with `alloc`
    /// and embedded in firmware).
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] if `tables` does not have [`EkfHeader::tables_len`] entries,
    /// [`Error::NotFinite`] if one is not finite.
    pub fn from_parts(header: EkfHeader, tables: B) -> Result<Self> {
        let t = tables.as_ref();
        if t.len() != header.tables_len() {
            return Err(Error::ShapeMismatch {
                argument: "tables",
                expected: header.tables_len(),
                got: t.len(),
            });
        }
        // Ranges may be +inf; everything else must be finite.
        for (i, v) in t.iter().enumerate() {
            let is_range = i < header.n * ROW_LEN && i % ROW_LEN == 1;
            if v.is_nan() || (!is_range && v.is_infinite()) {
                return Err(Error::NotFinite {
                    argument: "tables",
                    detail: detail!("entry {i} = {v}"),
                });
            }
        }
        Ok(EkfModel { header, tables })
    }

    /// The fixed-size constants.
    pub fn header(&self) -> &EkfHeader {
        &self.header
    }

    /// The N-sized tables.
    pub fn tables(&self) -> &[f64] {
        self.tables.as_ref()
    }

    fn rows(&self) -> &[f64] {
        &self.tables.as_ref()[..self.header.n * ROW_LEN]
    }

    fn fast(&self) -> &[f64] {
        let n = self.header.n;
        &self.tables.as_ref()[n * ROW_LEN..n * (ROW_LEN + FAST_LEN)]
    }

    fn extra_rows(&self) -> &[f64] {
        let n = self.header.n;
        &self.tables.as_ref()[n * (ROW_LEN + FAST_LEN)..]
    }

    /// Whether channel `k` with output `v` is used.
    #[inline]
    fn channel_ok(&self, k: usize, v: f64) -> bool {
        v.is_finite() && v.abs() < self.rows()[k * ROW_LEN + 1]
    }
}

/// The input of the differential equation from one sample: `wdot = u - sc q(w)`,
/// noise covariance `sst` of `u` (state axes; zero rows for gyro axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ProcessInput<'a> {
    pub(crate) u: Vector3<f64>,
    pub(crate) sc: &'a Matrix3x6,
    pub(crate) sst: &'a Matrix3<f64>,
}

/// The matrices of a [`ProcessInput`] from the valid channels of one sample (general path).
#[derive(Debug, Clone, Copy, PartialEq)]
struct OwnedInput {
    sc: Matrix3x6,
    sst: Matrix3<f64>,
}

/// No information (the rate is held constant).
const ZERO_SC: Matrix3x6 = Matrix3x6::new(
    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
);
const ZERO_SST: Matrix3<f64> = Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);

/// A sample's compressed algebraic equations: `z = rm q(w) + v`, `cov v = I` (first `p`
/// rows), plus the `w`-independent part `e2` of the squared residual and the `dof`;
/// `mq = rm^T rm` and `m_bound >= |mq|_2` (Gershgorin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Algebraic<'a> {
    pub(crate) z: Vector6<f64>,
    pub(crate) rm: &'a Matrix6<f64>,
    pub(crate) mq: &'a Matrix6<f64>,
    pub(crate) m_bound: f64,
    pub(crate) p: usize,
    pub(crate) e2: f64,
    pub(crate) dof: usize,
}

/// The matrices of [`Algebraic`] for the valid channels of one sample (general path).
struct OwnedAlgebraic {
    z: Vector6<f64>,
    rm: Matrix6<f64>,
    mq: Matrix6<f64>,
    p: usize,
    e2: f64,
    dof: usize,
}

impl OwnedAlgebraic {
    fn view(&self) -> Algebraic<'_> {
        Algebraic {
            z: self.z,
            rm: &self.rm,
            mq: &self.mq,
            m_bound: small::gershgorin(&self.mq),
            p: self.p,
            e2: self.e2,
            dof: self.dof,
        }
    }
}

/// The Gram matrices of the valid channels (pass 1 of the general path).
struct Gram {
    l: Cholesky<6>,
    m: Matrix6<f64>,
    n_valid: usize,
}

/// The filter's state: the joint posterior of the three rates and the process history.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfState {
    omega: Vector3<f64>,
    covariance: Matrix3<f64>,
    started: bool,
    /// Process input of the last usable sample: `u`, and `sc`, `sst` when they came from the
    /// general path (`input_own`), else the header's.
    has_input: bool,
    input_u: Vector3<f64>,
    input_own: bool,
    input_sc: Matrix3x6,
    input_sst: Matrix3<f64>,
    previous_fresh: bool,
    /// Consecutive samples with the NIS above / below the gate.
    exceed: u32,
    within: u32,
    /// Exceedances needed to try a re-initialisation: `reinit_after`, doubled after each
    /// re-initialisation (persistent model error such as a sensor bias is not divergence), back
    /// to `reinit_after` after 16 times as many samples in a row inside the gate.
    patience: u32,
    gate_dof: usize,
    gate: f64,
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

/// An extended Kalman filter of the angular rate. See the [module docs](self).
#[derive(Debug, Clone, PartialEq)]
pub struct Ekf<B> {
    model: EkfModel<B>,
    state: EkfState,
    omega0: Vector3<f64>,
    p0: Matrix3<f64>,
}

fn check_initial(omega0: &[f64; 3], p0: &Matrix3<f64>, gyro: GyroAxes) -> Result<()> {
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
            argument: "p0",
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
            argument: "p0",
            requirement: "a positive variance or a symmetric positive-definite matrix",
            value: p0[(0, 0)],
        });
    }
    Ok(())
}

impl<B: AsRef<[f64]>> Ekf<B> {
    /// A filter with prior `omega0` (rad/s; entries of gyro axes are ignored) and initial
    /// covariance `p0 * I` ((rad/s)^2, > 0) on the state axes.
    ///
    /// # Errors
    /// [`Error::NotFinite`] / [`Error::OutOfRange`] for a bad `omega0` or `p0`.
    pub fn new(model: EkfModel<B>, omega0: [f64; 3], p0: f64) -> Result<Self> {
        if !(p0.is_finite() && p0 > 0.0) {
            return Err(Error::OutOfRange {
                argument: "p0",
                requirement: "positive and finite",
                value: p0,
            });
        }
        Self::with_covariance(
            model,
            omega0,
            [[p0, 0.0, 0.0], [0.0, p0, 0.0], [0.0, 0.0, p0]],
        )
    }

    /// A filter with a full initial covariance `p0` ((rad/s)^2; the block of the state axes
    /// must be symmetric positive definite; rows of gyro axes are ignored).
    ///
    /// # Errors
    /// As [`Ekf::new`].
    pub fn with_covariance(
        model: EkfModel<B>,
        omega0: [f64; 3],
        p0: [[f64; 3]; 3],
    ) -> Result<Self> {
        let p = Matrix3::from_fn(|i, j| p0[i][j]);
        check_initial(&omega0, &p, model.header.gyro)?;
        let mask = model.header.state_mask();
        let p = Matrix3::from_fn(|i, j| p[(i, j)] * mask[i] * mask[j]);
        let omega0 = Vector3::from(omega0);
        Ok(Ekf {
            state: initial_state(&omega0, &p, model.header.options.reinit_after),
            model,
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

    /// Back to the initial state (prior `omega0`, `p0`, no history).
    pub fn reset(&mut self) {
        self.state = initial_state(
            &self.omega0,
            &self.p0,
            self.model.header.options.reinit_after,
        );
    }

    /// Replace the estimate: the next sample's prior is `omega`, `covariance` (as for
    /// [`Ekf::with_covariance`]); the process history is kept.
    ///
    /// # Errors
    /// As [`Ekf::with_covariance`].
    pub fn set_state(&mut self, omega: [f64; 3], covariance: [[f64; 3]; 3]) -> Result<()> {
        let p = Matrix3::from_fn(|i, j| covariance[i][j]);
        check_initial(&omega, &p, self.model.header.gyro)?;
        let mask = self.model.header.state_mask();
        self.state.omega = Vector3::from(omega);
        self.state.covariance = Matrix3::from_fn(|i, j| p[(i, j)] * mask[i] * mask[j]);
        self.state.started = false;
        self.state.exceed = 0;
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
        let h = &self.model.header;
        if y.len() != h.n {
            return Err(Error::ShapeMismatch {
                argument: "y (one value per accelerometer)",
                expected: h.n,
                got: y.len(),
            });
        }
        if gyro.len() != h.gyro.count() {
            return Err(Error::ShapeMismatch {
                argument: "gyro (one value per gyro axis)",
                expected: h.gyro.count(),
                got: gyro.len(),
            });
        }
        let mut flag = 0u8;
        // Gyro readings in axis order; a non-finite one holds the last estimate.
        let mut g3 = self.state.omega;
        let mut gyro_ok = true;
        if !h.gyro.is_empty() {
            let mut j = 0;
            for axis in 0..3 {
                if h.gyro.contains_index(axis) {
                    let v = gyro[j];
                    j += 1;
                    if v.is_finite() {
                        g3[axis] = v;
                    } else {
                        gyro_ok = false;
                    }
                }
            }
        }
        if !gyro_ok {
            flag |= flags::GYRO_MISSING;
        }
        let n_valid = y
            .iter()
            .zip(self.model.rows().chunks_exact(ROW_LEN))
            .filter(|(v, row)| v.is_finite() && v.abs() < row[1])
            .count();
        if n_valid < h.n {
            flag |= flags::DROPPED;
        }
        // This sample's differential equations (and, on the fast path, algebraic equations).
        let mut fast_alg = None;
        let mut gram = None;
        let mut owned_input = None;
        let u_now = if !gyro_ok || n_valid == 0 {
            None
        } else if n_valid == h.n {
            let (u, alg) = self.model.fast_pass(y);
            fast_alg = Some(alg);
            Some(u)
        } else {
            self.model.gram_pass(y).map(|(u, input, g)| {
                gram = Some(g);
                owned_input = Some(input);
                u
            })
        };
        let fresh = u_now.is_some();
        if !fresh {
            flag |= flags::HELD;
        }

        // Prior of this sample.
        let (mut mu, mut p) = if self.state.started {
            let st = &self.state;
            let now = u_now.map(|u| match &owned_input {
                Some(o) => ProcessInput {
                    u,
                    sc: &o.sc,
                    sst: &o.sst,
                },
                None => ProcessInput {
                    u,
                    sc: &h.sc,
                    sst: &h.sst,
                },
            });
            let last = st.has_input.then_some({
                if st.input_own {
                    ProcessInput {
                        u: st.input_u,
                        sc: &st.input_sc,
                        sst: &st.input_sst,
                    }
                } else {
                    ProcessInput {
                        u: st.input_u,
                        sc: &h.sc,
                        sst: &h.sst,
                    }
                }
            });
            let zero = ProcessInput {
                u: Vector3::zeros(),
                sc: &ZERO_SC,
                sst: &ZERO_SST,
            };
            let in0 = last.or(now).unwrap_or(zero);
            let in1 = now.unwrap_or(in0);
            let q_factor = if fresh && st.previous_fresh {
                1.0
            } else {
                h.options.hold_q_factor
            };
            predict(h, &st.omega, &st.covariance, &in0, &in1, &g3, q_factor)
        } else {
            let mask = h.state_mask();
            let mu = mix(&mask, &self.state.omega, &g3);
            let mut p = self.state.covariance;
            for i in 0..3 {
                if mask[i] == 0.0 {
                    for k in 0..3 {
                        p[(i, k)] = 0.0;
                        p[(k, i)] = 0.0;
                    }
                    p[(i, i)] = h.gyro_var[i];
                }
            }
            (mu, p)
        };
        if !(mu.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite())) {
            // Numerical breakdown (only with absurd inputs): start over.
            self.state = initial_state(
                &self.omega0,
                &self.p0,
                self.model.header.options.reinit_after,
            );
            mu = self.omega0;
            p = self.p0;
            flag |= flags::REINIT;
        }

        // The sample's algebraic equations at the prior.
        let owned = match (&fast_alg, &gram) {
            (None, Some(g)) => Some(self.model.algebraic_pass(y, g, &reference_q(h, &mu, &p))),
            _ => None,
        };
        let alg = fast_alg.or_else(|| owned.as_ref().map(OwnedAlgebraic::view));

        let mut nis = f64::NAN;
        let mut dof = 0;
        if let Some(alg) = alg.filter(|a| a.p > 0 && a.dof > 0) {
            if h.options.reinit_after > 0 && self.state.exceed >= self.state.patience {
                self.state.exceed = 0;
                if let Some(w) = reinit_candidate(h, &alg, &mu, &g3) {
                    self.state.patience = self.state.patience.saturating_mul(2).min(1 << 24);
                    mu = w;
                    p = self.p0;
                    for i in 0..3 {
                        if h.gyro.contains_index(i) {
                            p[(i, i)] = h.gyro_var[i];
                        }
                    }
                    flag |= flags::REINIT;
                }
            }
            if let Some((m, c, v)) = update(h, &mu, &p, &alg) {
                mu = m;
                p = c;
                nis = v;
                dof = alg.dof;
                flag |= flags::USED;
                if dof != self.state.gate_dof {
                    self.state.gate_dof = dof;
                    self.state.gate = chi2_gate(dof, h.options.nis_gate_z);
                }
                if nis > self.state.gate {
                    self.state.exceed = self.state.exceed.saturating_add(1);
                    self.state.within = 0;
                } else {
                    self.state.exceed = 0;
                    self.state.within = self.state.within.saturating_add(1);
                    if self.state.within >= self.state.patience.saturating_mul(16) {
                        self.state.patience = h.options.reinit_after;
                    }
                }
            }
        }

        self.state.omega = mu;
        self.state.covariance = p;
        self.state.started = true;
        if let Some(u) = u_now {
            self.state.has_input = true;
            self.state.input_u = u;
            self.state.input_own = owned_input.is_some();
            if let Some(o) = owned_input {
                self.state.input_sc = o.sc;
                self.state.input_sst = o.sst;
            }
        }
        self.state.previous_fresh = fresh;
        Ok(StepReport {
            omega: mu.into(),
            covariance: to_rows(&p),
            nis,
            dof,
            flags: flag,
        })
    }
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
    }
}

impl<B: AsRef<[f64]>> EkfModel<B> {
    /// All channels valid: constant matrices applied to `y`.
    fn fast_pass(&self, y: &[f64]) -> (Vector3<f64>, Algebraic<'_>) {
        let h = &self.header;
        let mut acc = [0.0f64; FAST_LEN];
        for (col, &v) in self.fast().chunks_exact(FAST_LEN).zip(y) {
            for i in 0..FAST_LEN {
                acc[i] += v * col[i];
            }
        }
        let mut e2 = 0.0;
        if h.extra > 0 {
            for row in self.extra_rows().chunks_exact(h.n) {
                let s: f64 = row.iter().zip(y).map(|(a, b)| a * b).sum();
                e2 += s * s;
            }
        }
        let alg = Algebraic {
            z: Vector6::new(acc[3], acc[4], acc[5], acc[6], acc[7], acc[8]),
            rm: &h.rm,
            mq: &h.mq,
            m_bound: h.m_bound,
            p: h.p,
            e2,
            dof: h.dof,
        };
        (Vector3::new(acc[0], acc[1], acc[2]), alg)
    }

    /// Some channels dropped: Gram matrices of the valid channels, and the differential
    /// equations from them. `None` if they no longer span the range of `A`.
    fn gram_pass(&self, y: &[f64]) -> Option<(Vector3<f64>, OwnedInput, Gram)> {
        let h = &self.header;
        let mut guu = Matrix6::<f64>::zeros();
        let mut guq = Matrix6::<f64>::zeros();
        let mut gqq = Matrix6::<f64>::zeros();
        let mut b = SMatrix::<f64, 6, 1>::zeros();
        let mut n_valid = 0;
        for (k, (row, &v)) in self.rows().chunks_exact(ROW_LEN).zip(y).enumerate() {
            if !self.channel_ok(k, v) {
                continue;
            }
            n_valid += 1;
            let yw = v * row[0];
            let a = &row[2..8];
            let c = &row[8..14];
            for i in 0..6 {
                b[i] += a[i] * yw;
                for j in 0..6 {
                    guu[(i, j)] += a[i] * a[j];
                    guq[(i, j)] += a[i] * c[j];
                    gqq[(i, j)] += c[i] * c[j];
                }
            }
        }
        for i in h.rank_a..6 {
            guu[(i, i)] = 1.0;
        }
        if n_valid <= h.rank_a {
            return None;
        }
        let l = cholesky(&guu, MIN_GRAM_PIVOT)?;
        let mut x = guq;
        l.solve_lower(&mut x);
        let m = symmetric(&(gqq - x.transpose() * x));
        let mut yt = h.es.transpose();
        l.solve_lower(&mut yt);
        l.solve_lower(&mut b);
        let input = OwnedInput {
            sc: yt.transpose() * x,
            sst: symmetric(&(yt.transpose() * yt)),
        };
        Some((yt.transpose() * b, input, Gram { l, m, n_valid }))
    }

    /// Some channels dropped: the algebraic equations of the valid channels, as residuals
    /// about the reference `q_ref` (pass 2; no cancellation of large outputs).
    fn algebraic_pass(&self, y: &[f64], g: &Gram, q_ref: &Vector6<f64>) -> OwnedAlgebraic {
        let h = &self.header;
        let mut br = SMatrix::<f64, 6, 1>::zeros();
        for (k, (row, &v)) in self.rows().chunks_exact(ROW_LEN).zip(y).enumerate() {
            if !self.channel_ok(k, v) {
                continue;
            }
            let r = v * row[0] - dot6(&row[8..14], q_ref);
            for i in 0..6 {
                br[i] += row[2 + i] * r;
            }
        }
        g.l.solve(&mut br);
        let mut nu2 = 0.0;
        let mut gr = Vector6::<f64>::zeros();
        for (k, (row, &v)) in self.rows().chunks_exact(ROW_LEN).zip(y).enumerate() {
            if !self.channel_ok(k, v) {
                continue;
            }
            let mut e = v * row[0] - dot6(&row[8..14], q_ref);
            for i in 0..6 {
                e -= row[2 + i] * br[i];
            }
            nu2 += e * e;
            for i in 0..6 {
                gr[i] += row[8 + i] * e;
            }
        }
        let (rm, p) = small::psd_factor6(&g.m, ALGEBRAIC_RANK_TOL);
        // nu' with rm^T nu' = gr: nu' = (rm rm^T)^{-1} rm gr (rm has full row rank p).
        let mut rrt = rm * rm.transpose();
        for i in p..6 {
            rrt[(i, i)] = 1.0;
        }
        let mut nu = SMatrix::<f64, 6, 1>::from(rm * gr);
        match cholesky(&rrt, 0.0) {
            Some(c) => c.solve(&mut nu),
            None => nu.fill(0.0),
        }
        let nu = Vector6::from(nu);
        let e2 = (nu2 - norm2_head(&nu, p)).max(0.0);
        let mut z = nu + rm * q_ref;
        for i in p..6 {
            z[i] = 0.0;
        }
        OwnedAlgebraic {
            z,
            rm,
            mq: symmetric(&(rm.transpose() * rm)),
            p,
            e2,
            dof: g.n_valid - h.rank_a,
        }
    }
}

#[inline]
fn dot6(a: &[f64], b: &Vector6<f64>) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]
}

fn to_rows(p: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [p[(0, 0)], p[(0, 1)], p[(0, 2)]],
        [p[(1, 0)], p[(1, 1)], p[(1, 2)]],
        [p[(2, 0)], p[(2, 1)], p[(2, 2)]],
    ]
}

/// The quadratic terms the measurement is linearised about: `E[q(w)]` (second order) or
/// `q(mu)`.
fn reference_q(h: &EkfHeader, mu: &Vector3<f64>, p: &Matrix3<f64>) -> Vector6<f64> {
    if h.options.second_order {
        quad(mu) + quad_bias(p)
    } else {
        quad(mu)
    }
}

/// State axes from `a`, gyro axes from `g`.
#[inline]
fn mix(mask: &Vector3<f64>, a: &Vector3<f64>, g: &Vector3<f64>) -> Vector3<f64> {
    Vector3::from_fn(|i, _| if mask[i] > 0.0 { a[i] } else { g[i] })
}

/// `a J(w)` for `J = dq/dw` without multiplying its zeros (each column of J has three
/// non-zero entries).
#[inline]
fn mul_dquad<const R: usize>(a: &SMatrix<f64, R, 6>, w: &Vector3<f64>) -> SMatrix<f64, R, 3> {
    let (x, y, z) = (2.0 * w.x, 2.0 * w.y, 2.0 * w.z);
    SMatrix::<f64, R, 3>::from_fn(|r, c| match c {
        0 => a[(r, 1)] * w.z + a[(r, 2)] * w.y + a[(r, 3)] * x,
        1 => a[(r, 0)] * w.z + a[(r, 2)] * w.x + a[(r, 4)] * y,
        _ => a[(r, 0)] * w.y + a[(r, 1)] * w.x + a[(r, 5)] * z,
    })
}

/// `J(w)^T v`.
#[inline]
fn dquad_t_mul(w: &Vector3<f64>, v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(
        v[1] * w.z + v[2] * w.y + 2.0 * v[3] * w.x,
        v[0] * w.z + v[2] * w.x + 2.0 * v[4] * w.y,
        v[0] * w.y + v[1] * w.x + 2.0 * v[5] * w.z,
    )
}

/// Propagate the joint posterior `(mu, p)` of sample k-1 to the prior of sample k, with the
/// process inputs of samples k-1 (`in0`) and k (`in1`) and the gyro readings `g3` of sample k.
pub(crate) fn predict(
    h: &EkfHeader,
    mu: &Vector3<f64>,
    p: &Matrix3<f64>,
    in0: &ProcessInput<'_>,
    in1: &ProcessInput<'_>,
    g3: &Vector3<f64>,
    q_factor: f64,
) -> (Vector3<f64>, Matrix3<f64>) {
    let dt = h.dt;
    let mask = h.state_mask();
    let e = Matrix3::from_diagonal(&mask);
    let d1 = in0.u - in0.sc * quad(mu);
    let a0 = mul_dquad(in0.sc, mu);
    let fe = e - a0 * dt;
    let euler = mix(&mask, &(mu + d1 * dt), g3);
    let (w, f, a1, q) = match h.options.integration {
        Integration::Euler => (euler, fe, None, in0.sst * (dt * dt)),
        Integration::Trapezoid => {
            let d2 = in1.u - in1.sc * quad(&euler);
            let a1 = mul_dquad(in1.sc, &euler);
            let w = mix(&mask, &(mu + (d1 + d2) * (0.5 * dt)), g3);
            let f = e - (a0 + a1 * fe) * (0.5 * dt);
            (w, f, Some(a1), (in0.sst + in1.sst) * (0.5 * dt * dt))
        }
    };
    let mut p_new = f * p * f.transpose() + q * (q_factor * h.options.q_scale);
    if !h.gyro.is_empty() {
        // The gyro readings of sample k: identity on their axes, and through the trapezoid's
        // second evaluation on the state axes.
        let ge = Matrix3::identity() - e;
        let gm = match a1 {
            Some(a1) => ge - a1 * ge * (0.5 * dt),
            None => ge,
        };
        p_new += gm * Matrix3::from_diagonal(&h.gyro_var) * gm.transpose();
    }
    (w, symmetric(&p_new))
}

/// Below this bound on `|R2|_2` (relative to the unit measurement noise) the second-order
/// covariance term is dropped and the update takes the 3 x 3 information form: the neglected
/// covariance is below 1e-9 of the accelerometer noise it is added to (in steady state the
/// term scales with `P^2` and is far smaller; it matters near `w = 0` and at start-up).
pub const SECOND_ORDER_NEGLIGIBLE: f64 = 1e-9;

/// The measurement update of the prior `(mu, p)` with the compressed algebraic equations
/// `alg`: returns the posterior and the NIS. Joseph form; gain from a Cholesky solve.
pub(crate) fn update(
    h: &EkfHeader,
    mu: &Vector3<f64>,
    p: &Matrix3<f64>,
    alg: &Algebraic<'_>,
) -> Option<(Vector3<f64>, Matrix3<f64>, f64)> {
    let out = if h.options.second_order
        // R2 = 2 rm Sym(P (x) P) rm^T, |Sym(P (x) P)|_2 = |P|_2^2: |R2|_2 <= 2 |mq|_2 |P|_2^2.
        && {
            let pb = small::gershgorin(p);
            2.0 * alg.m_bound * pb * pb > SECOND_ORDER_NEGLIGIBLE
        } {
        update_measurement_space(h, mu, p, alg)
    } else {
        update_information(h, mu, p, alg)
    };
    out.filter(|(m, c, _)| m.iter().all(|v| v.is_finite()) && c.iter().all(|v| v.is_finite()))
}

/// Update in the p-dimensional measurement space with `R = I + R2`,
/// `R2_ij = 2 tr(A_i P A_j P)` the second-order covariance (`row_i . q(w) = w^T A_i w`):
/// `S = H P H^T + R`, `K = P H^T S^{-1}` (Cholesky solve), Joseph form.
fn update_measurement_space(
    h: &EkfHeader,
    mu: &Vector3<f64>,
    p: &Matrix3<f64>,
    alg: &Algebraic<'_>,
) -> Option<(Vector3<f64>, Matrix3<f64>, f64)> {
    let nu = alg.z - alg.rm * reference_q(h, mu, p);
    let hm = mul_dquad(alg.rm, mu);
    let hp = hm * p;
    let mut r = Matrix6::<f64>::identity();
    let mut t = [Matrix3::<f64>::zeros(); 6];
    let terms = if h.options.second_order { alg.p } else { 0 };
    for i in 0..terms {
        let row: [f64; 6] = core::array::from_fn(|c| alg.rm[(i, c)]);
        t[i] = quadratic_form(&row) * p;
    }
    for i in 0..terms {
        for k in 0..=i {
            let mut tr = 0.0;
            for a in 0..3 {
                for b in 0..3 {
                    tr += t[i][(a, b)] * t[k][(b, a)];
                }
            }
            r[(i, k)] += 2.0 * tr;
            if k != i {
                r[(k, i)] += 2.0 * tr;
            }
        }
    }
    let s = hp * hm.transpose() + r;
    let l = cholesky(&s, 0.0)?;
    let mut kt = hp;
    l.solve(&mut kt);
    let k = kt.transpose();
    let mu_post = mu + k * nu;
    let ikh = Matrix3::identity() - k * hm;
    let p_post = symmetric(&(ikh * p * ikh.transpose() + k * r * k.transpose()));
    let mut w = SMatrix::<f64, 6, 1>::from(nu);
    l.solve_lower(&mut w);
    let nis = norm2_head(&Vector6::from(w), 6) + alg.e2;
    Some((mu_post, p_post, nis))
}

/// The same update with `R = I` in the 3 x 3 information form: with `Phi = H^T H =
/// J^T rm^T rm J`, `P L L^T` (P may be singular: exact gyro axes), `U = I + L^T Phi L = V V^T`
/// and `X = L V^{-T}`, the optimal posterior is `X X^T`, the gain is `K H = X X^T Phi`,
/// `K nu = X X^T J^T rm^T nu`, and the Joseph form is
/// `(I - K H) P (I - K H)^T + X X^T Phi X X^T` (`= K K^T`, R = I).
fn update_information(
    h: &EkfHeader,
    mu: &Vector3<f64>,
    p: &Matrix3<f64>,
    alg: &Algebraic<'_>,
) -> Option<(Vector3<f64>, Matrix3<f64>, f64)> {
    let nu = alg.z - alg.rm * reference_q(h, mu, p);
    let b = dquad_t_mul(mu, &(alg.rm.transpose() * nu));
    let mj = mul_dquad(alg.mq, mu);
    let phi = symmetric(&Matrix3::from_fn(|r, c| {
        let col = mj.column(c);
        let v = Vector6::new(col[0], col[1], col[2], col[3], col[4], col[5]);
        dquad_t_mul(mu, &v)[r]
    }));
    let l = small::psd_cholesky3(p);
    let u = Matrix3::identity() + l.transpose() * phi * l;
    let v = cholesky(&symmetric(&u), 0.0)?;
    let mut xt = l.transpose();
    v.solve_lower(&mut xt);
    let post = symmetric(&(xt.transpose() * xt));
    let kh = post * phi;
    let mu_post = mu + post * b;
    let ikh = Matrix3::identity() - kh;
    let p_post = symmetric(&(ikh * p * ikh.transpose() + kh * post));
    let xb = xt * b;
    let nis = norm2_head(&nu, alg.p) - xb.norm_squared() + alg.e2;
    Some((mu_post, p_post, nis))
}

/// Squared residual of the compressed algebraic equations at `w`.
fn algebraic_cost(alg: &Algebraic, w: &Vector3<f64>) -> f64 {
    norm2_head(&(alg.z - alg.rm * quad(w)), alg.p)
}

/// The algebraic solution of this sample near the prior `mu` (sign from `mu`; gyro axes from
/// `g3`), if it fits the algebraic equations significantly better than `mu` does.
fn reinit_candidate(
    h: &EkfHeader,
    alg: &Algebraic,
    mu: &Vector3<f64>,
    g3: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let mask = h.state_mask();
    let mut starts = [*mu; 5];
    let mut n_starts = 1;
    if h.gyro.is_empty() {
        // Quadratic terms from the data where the equations determine them, else from mu.
        let rm = *alg.rm;
        let mut rrt = rm * rm.transpose();
        for i in alg.p..6 {
            rrt[(i, i)] = 1.0;
        }
        let l = cholesky(&rrt, 0.0)?;
        let q_mu = quad(mu);
        let mut t = SMatrix::<f64, 6, 1>::from(alg.z - rm * q_mu);
        l.solve(&mut t);
        let q_hat = q_mu + rm.transpose() * Vector6::from(t);
        // A cross product is determined if its unit vector lies in the row space of rm.
        let mut proj = rm;
        l.solve(&mut proj);
        let proj = rm.transpose() * proj;
        let cross_known = (0..3).all(|i| proj[(i, i)] > 1.0 - 1e-6);
        let q: [f64; 6] = q_hat.into();
        starts[1] = Vector3::from(crate::model::omega_from_quadratic(
            &q,
            cross_known,
            &(*mu).into(),
        ));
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
    let mut best_cost = f64::INFINITY;
    for s in starts.iter().take(n_starts) {
        let w = gauss_newton(alg, &mix(&mask, s, g3), &mask);
        let c = algebraic_cost(alg, &w);
        if c < best_cost {
            best_cost = c;
            best = w;
        }
    }
    let old = algebraic_cost(alg, &mix(&mask, mu, g3));
    (best_cost.is_finite() && old - best_cost > chi2_gate(alg.p, h.options.nis_gate_z))
        .then_some(best)
}

/// A fixed number of damped Gauss-Newton steps on the algebraic equations over the state axes.
fn gauss_newton(alg: &Algebraic, start: &Vector3<f64>, mask: &Vector3<f64>) -> Vector3<f64> {
    let mut w = *start;
    let mut cost = algebraic_cost(alg, &w);
    let mut damping = 1e-6;
    for _ in 0..8 {
        let res = alg.z - alg.rm * quad(&w);
        let jac = alg.rm * dquad(&w) * Matrix3::from_diagonal(mask);
        let mut n = jac.transpose() * jac;
        let scale = n.trace().max(f64::MIN_POSITIVE);
        for i in 0..3 {
            n[(i, i)] += damping * scale + if mask[i] == 0.0 { 1.0 } else { 0.0 };
        }
        let Some(l) = cholesky(&n, 0.0) else {
            break;
        };
        let mut d = SMatrix::<f64, 3, 1>::from(jac.transpose() * res);
        l.solve(&mut d);
        let trial = w + Vector3::from(d);
        let c = algebraic_cost(alg, &trial);
        if c < cost {
            w = trial;
            cost = c;
            damping = (damping * 0.1).max(1e-12);
        } else {
            damping *= 100.0;
        }
    }
    w
}

#[cfg(all(test, feature = "alloc"))]
mod tests;
