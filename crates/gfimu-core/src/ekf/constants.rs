//! The layout-dependent constants of a filter (fixed size), and their flat-array form for
//! firmware that embeds a filter built elsewhere.

use super::Real;
use nalgebra::{Matrix3, Matrix6, Vector3};

use super::options::{EkfOptions, Integration};
use super::precision::rounding_tol;
use super::small::{self, Matrix3x6, symmetric};
use crate::detail;
use crate::error::{Error, Result};
use crate::layout::GyroAxes;
use crate::model::QUADRATIC_AXES;

/// Values per sensor in the row table: `1/sigma`, range, isolable (0/1), `a` (6), `c` (6).
pub const ROW_LEN: usize = 15;
/// Offset of `a` (the sensor's row of an orthonormal basis of range(A)) in a row.
pub(crate) const ROW_A: usize = 3;
/// Offset of `c` (the sensor's row of the quadratic columns `C`) in a row.
pub(crate) const ROW_C: usize = 9;
/// Values per sensor in the fast table: `S` column (3) and compressed measurement column (6),
/// both multiplied by `1/sigma`.
pub const FAST_LEN: usize = 9;
/// Values per sensor in the residual table: `c - (U^T C)^T a` (6), the derivative of the
/// sensor's whitened residual with respect to the quadratic terms, and `1 - |a|^2`, its
/// variance for unit noise, both with every channel used.
pub const RESIDUAL_LEN: usize = 7;
/// Length of [`EkfConstants::to_array`].
pub const CONSTANTS_LEN: usize = 160;
/// The format version written by [`EkfConstants::to_array`].
const FORMAT_VERSION: Real = 2.0;
/// Entries of the array before the matrices (counts and options; the rest of them is spare).
const HEAD_LEN: usize = 32;

/// The layout-dependent constants of a filter (fixed size): sizes, the process model of the
/// differential equations and the compressed algebraic equations (see the [module
/// docs](super)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfConstants {
    pub(crate) n_sensors: usize,
    pub(crate) rank_a: usize,
    pub(crate) dof: usize,
    /// `p = rank(N^T C)`.
    pub(crate) algebraic_rank: usize,
    /// `dof - p`: rows of `N^T` that do not involve `w` (they only enter the NIS).
    pub(crate) parity_rows: usize,
    pub(crate) gyro_axes: GyroAxes,
    pub(crate) dt: Real,
    /// Per-axis gyro noise variance ((rad/s)^2 per sample; 0 for non-gyro axes).
    pub(crate) gyro_variance: Vector3<Real>,
    /// Angular accelerations from the coordinates of the linear fit in the orthonormal basis of
    /// range(A): `wdot = E_s t` (zero rows for axes whose `wdot` the layout does not determine).
    pub(crate) wdot_from_range: Matrix3x6,
    /// `U^T C`: the quadratic columns in the basis of range(A) (rows beyond rank A zero).
    pub(crate) quadratic_in_range: Matrix6<Real>,
    /// `S C`: the quadratic terms' part of the differential equations.
    pub(crate) process_quadratic: Matrix3x6,
    /// `S S^T`: the shape of the process noise (the whitened accelerometer noise through `S`).
    pub(crate) process_noise: Matrix3<Real>,
    /// `R` of the compressed algebraic equations `z' = R q(w) + v'` (rows beyond p zero).
    pub(crate) algebraic: Matrix6<Real>,
    /// `R^T R` (derived from `algebraic`).
    pub(crate) algebraic_information: Matrix6<Real>,
    /// Gershgorin bound on the largest eigenvalue of `algebraic_information` (derived).
    pub(crate) algebraic_bound: Real,
    /// `R^+ = R^T (R R^T)^{-1}` (columns beyond p zero; derived): the quadratic terms of the
    /// fit of the compressed measurement.
    pub(crate) algebraic_pinv: Matrix6<Real>,
    /// Whether the `w`-independent residual comes from the fit on `[U, C]` rather than from
    /// the parity rows (more than [`super::model::DIRECT_PARITY_ROWS`] of them; derived).
    pub(crate) projected_parity: bool,
    /// The sign flips `s` (bit i: axis i flipped) with `R q(s w) = R q(w)` for every `w`:
    /// mirror images of the rate that the algebraic equations cannot tell apart (derived).
    pub(crate) branch_images: [u8; 7],
    pub(crate) n_images: usize,
    pub(crate) options: EkfOptions,
}

impl EkfConstants {
    /// Number of accelerometers N.
    pub fn n_sensors(&self) -> usize {
        self.n_sensors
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
        self.algebraic_rank
    }

    /// The gyro axes.
    pub fn gyro_axes(&self) -> GyroAxes {
        self.gyro_axes
    }

    /// Sample interval (s).
    pub fn dt(&self) -> Real {
        self.dt
    }

    /// The tuning options.
    pub fn options(&self) -> &EkfOptions {
        &self.options
    }

    /// The mirror images of the rate the algebraic equations cannot tell apart, as sign
    /// patterns (`[sx, sy, sz]`, each +1 or -1): `w -> -w` for every GF-IMU, more for layouts
    /// whose algebraic equations miss some cross products. The process model tells them apart
    /// whenever the angular acceleration is not zero.
    pub fn branch_images(&self) -> impl Iterator<Item = [Real; 3]> + '_ {
        self.branch_images[..self.n_images]
            .iter()
            .map(|&b| signs(b))
    }

    /// Length of the tables these constants describe.
    pub fn tables_len(&self) -> usize {
        self.n_sensors * (ROW_LEN + FAST_LEN + RESIDUAL_LEN) + self.parity_rows * self.n_sensors
    }

    /// Whether the layout determines the angular acceleration of `axis` (so that a missing
    /// gyro reading of that axis can be replaced by the accelerometers).
    pub(crate) fn wdot_determined(&self, axis: usize) -> bool {
        self.wdot_from_range.row(axis).amax() > 0.0
    }

    /// Fill the derived matrices.
    pub(crate) fn with_derived(mut self) -> Self {
        self.algebraic_information = symmetric(&(self.algebraic.transpose() * self.algebraic));
        self.algebraic_bound = small::gershgorin(&self.algebraic_information);
        let p = self.algebraic_rank.min(6);
        let mut rrt = self.algebraic * self.algebraic.transpose();
        for i in p..6 {
            rrt[(i, i)] = 1.0;
        }
        let pinv = small::cholesky(&rrt, 0.0).map(|l| {
            let mut x = self.algebraic;
            l.solve(&mut x);
            x.transpose()
        });
        self.projected_parity =
            pinv.is_some() && self.parity_rows > super::model::DIRECT_PARITY_ROWS;
        self.algebraic_pinv = pinv.unwrap_or_else(Matrix6::zeros);
        // Mirror images: flipping the axes in `s` flips the cross product w_i w_j when exactly
        // one of i, j is flipped; the image is invisible when R has no such column. Gyro axes
        // are measured and never flipped.
        let scale = self.algebraic.amax();
        self.n_images = 0;
        for s in 1u8..8 {
            if s & self.gyro_axes.bits() != 0 {
                continue;
            }
            let flipped = |i: usize, j: usize| ((s >> i) ^ (s >> j)) & 1 == 1;
            // Columns 0, 1, 2 of q are wy wz, wx wz, wx wy.
            let invisible = QUADRATIC_AXES[..3].iter().enumerate().all(|(c, &(i, j))| {
                !flipped(i, j)
                    || self.algebraic.column(c).amax() <= rounding_tol(1e-12, 64.0) * scale
            });
            if invisible {
                self.branch_images[self.n_images] = s;
                self.n_images += 1;
            }
        }
        self
    }

    /// The per-axis mask of the state (1 for axes without a gyro, 0 for gyro axes).
    pub(crate) fn state_mask(&self) -> Vector3<Real> {
        Vector3::from_fn(|i, _| {
            if self.gyro_axes.contains_index(i) {
                0.0
            } else {
                1.0
            }
        })
    }

    /// The constants as a flat array (for firmware that embeds a precomputed filter).
    pub fn to_array(&self) -> [Real; CONSTANTS_LEN] {
        let mut a = [0.0; CONSTANTS_LEN];
        let o = &self.options;
        let head = [
            FORMAT_VERSION,
            self.n_sensors as Real,
            self.rank_a as Real,
            self.dof as Real,
            self.algebraic_rank as Real,
            self.parity_rows as Real,
            self.gyro_axes.bits() as Real,
            self.dt,
            o.q_scale,
            o.hold_q_factor,
            match o.integration {
                Integration::Euler => 0.0,
                Integration::Trapezoid => 1.0,
            },
            if o.second_order { 1.0 } else { 0.0 },
            o.reinit_after as Real,
            o.nis_gate_z,
            o.channel_gate_z,
            o.huber_k,
            o.reject_nis_factor,
            o.isolate_after as Real,
            o.isolate_window as Real,
            o.monitor_every as Real,
            o.readmit_after as Real,
            if o.branch_evidence.is_finite() {
                o.branch_evidence
            } else {
                -1.0
            },
        ];
        a[..head.len()].copy_from_slice(&head);
        let mut at = HEAD_LEN;
        for src in [
            self.gyro_variance.as_slice(),
            self.wdot_from_range.as_slice(),
            self.quadratic_in_range.as_slice(),
            self.process_quadratic.as_slice(),
            self.process_noise.as_slice(),
            self.algebraic.as_slice(),
        ] {
            a[at..at + src.len()].copy_from_slice(src);
            at += src.len();
        }
        a
    }

    /// Constants from [`EkfConstants::to_array`].
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] / [`Error::InvalidGeometry`] when `a` is not such an array.
    pub fn from_array(a: &[Real]) -> Result<Self> {
        if a.len() != CONSTANTS_LEN {
            return Err(Error::ShapeMismatch {
                argument: "constants",
                expected: CONSTANTS_LEN,
                got: a.len(),
            });
        }
        let bad = |why: &str| Error::InvalidGeometry {
            argument: "constants",
            reason: detail!("not a gfimu EKF constants array: {why}"),
        };
        if a[0] != FORMAT_VERSION || a.iter().any(|v| !v.is_finite()) {
            return Err(bad("wrong version or non-finite entries"));
        }
        let count = |v: Real| -> Result<usize> {
            if (0.0..=1e9).contains(&v) && v == (v as u64) as Real {
                Ok(v as usize)
            } else {
                Err(bad("a count is not a non-negative integer"))
            }
        };
        let small_count = |v: Real| -> Result<u32> { Ok(count(v)?.min(u32::MAX as usize) as u32) };
        let (n, rank_a, dof, p, parity) = (
            count(a[1])?,
            count(a[2])?,
            count(a[3])?,
            count(a[4])?,
            count(a[5])?,
        );
        if n == 0 || rank_a > 6 || p > 6 || rank_a + dof != n || p + parity != dof {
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
            reinit_after: small_count(a[12])?,
            nis_gate_z: a[13],
            channel_gate_z: a[14],
            huber_k: a[15],
            reject_nis_factor: a[16],
            isolate_after: small_count(a[17])?,
            isolate_window: small_count(a[18])?,
            monitor_every: small_count(a[19])?,
            readmit_after: small_count(a[20])?,
            branch_evidence: if a[21] < 0.0 { Real::INFINITY } else { a[21] },
        };
        options.validate()?;
        if a[7] <= 0.0 {
            return Err(bad("dt must be positive"));
        }
        let bits = count(a[6])?;
        if bits > 7 {
            return Err(bad("gyro axes are not a set of x, y, z"));
        }
        let mut at = HEAD_LEN;
        let mut take = |len: usize| {
            let s = &a[at..at + len];
            at += len;
            s
        };
        Ok(EkfConstants {
            n_sensors: n,
            rank_a,
            dof,
            algebraic_rank: p,
            parity_rows: parity,
            gyro_axes: GyroAxes::from_bits(bits as u8),
            dt: a[7],
            gyro_variance: Vector3::from_column_slice(take(3)),
            wdot_from_range: Matrix3x6::from_column_slice(take(18)),
            quadratic_in_range: Matrix6::from_column_slice(take(36)),
            process_quadratic: Matrix3x6::from_column_slice(take(18)),
            process_noise: Matrix3::from_column_slice(take(9)),
            algebraic: Matrix6::from_column_slice(take(36)),
            algebraic_information: Matrix6::zeros(),
            algebraic_bound: 0.0,
            algebraic_pinv: Matrix6::zeros(),
            projected_parity: false,
            branch_images: [0; 7],
            n_images: 0,
            options,
        }
        .with_derived())
    }
}

/// The sign pattern of an image bit set (bit i: axis i flipped).
#[inline]
pub(crate) fn signs(bits: u8) -> [Real; 3] {
    core::array::from_fn(|i| if bits >> i & 1 == 1 { -1.0 } else { 1.0 })
}
