//! Snapshot estimators (DESIGN §7.1-7.3): least squares of the 12 variables per sample, the
//! algebraic recovery of `w` from the quadratic terms, and differential-only integration.
//!
//! **Least squares (§7.1).** With gyros on the axes G the variables split into unknowns `u`
//! (`VariableSet::unknown_for(G)`, DESIGN §4) and knowns `k` (computed from the gyro rates, and
//! `wdot_G` from their derivative); the known columns move to the measured side:
//!
//! ```text
//! y = H_u u + H_k k + v      =>   u_hat = pinv(W H_u) W (y - H_k k)      (W = diag(1/sigma))
//! ```
//!
//! `pinv` is the Moore-Penrose inverse with the rank tolerance of Eq. (81),
//! `max(N, m) eps s_max`: the minimum-norm solution, so a variable the layout cannot separate
//! (Fig. 11b) gets the minimum-norm share and a zero column gets 0. Unweighted (`W = I`) this
//! is `pinv(H) y` of the paper's Table 4, whose error covariance is `sigma^2 pinv(H^T H)` (Eq. 76).
//!
//! **Algebraic recovery (§7.2).** `w` from the estimated quadratic terms by
//! [`crate::model::omega_from_quadratic`]: magnitudes from the squares, relative signs from the
//! cross products, the global sign from a prior (the previous estimate when tracking).
//!
//! **Differential-only integration (§7.3).** Forward Euler on the differential equations of
//! [`crate::equations::Equations`] (Eqs. 25, 34-36):
//! `w_{k+1} = w_k + dt S (W y_k - C q(w_k) - K wdot_known)`. Noise integrates into a random walk
//! and the quadratic feedback makes errors grow: a baseline, not an estimator to use.

// Index loops over the small per-sample matrices read more clearly than iterator chains.
#![allow(clippy::needless_range_loop)]

use alloc::vec::Vec;

use nalgebra::DMatrix;

use crate::detail;
use crate::equations::ProjectedEquations;
use crate::error::{Error, Result};
use crate::indices::IDENTIFIABLE_TOL;
use crate::layout::{GyroAxes, Sensor};
use crate::model::{N_VARIABLES, VariableSet, h_row, omega_from_quadratic, quadratic_terms};

/// The pair of axes of each cross-product variable (3, 4, 5) and the axis of each square (6-8).
const PAIRS: [(usize, usize); 6] = [(1, 2), (0, 2), (0, 1), (0, 0), (1, 1), (2, 2)];

/// What a known (gyro) variable is computed from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum KnownFrom {
    /// `wdot_i` from the derivative of gyro axis i.
    GyroDot(usize),
    /// A product of two gyro rates (a square when equal).
    Gyro(usize, usize),
    /// A product of a gyro rate and a rate that is not measured: not computable per sample.
    Mixed,
}

fn known_from(var: usize, gyro: GyroAxes) -> KnownFrom {
    if var < 3 {
        return KnownFrom::GyroDot(var);
    }
    let (a, b) = PAIRS[var - 3];
    if gyro.contains_index(a) && gyro.contains_index(b) {
        KnownFrom::Gyro(a, b)
    } else {
        KnownFrom::Mixed
    }
}

/// Whitening factors `1 / sigma_k` (all 1 without sigmas).
/// Row weights `sigma_min / sigma_k` (in (0, 1]; 1 without sigmas): weighted least squares
/// depends only on the ratios of the sigmas, and relative weights neither overflow nor
/// underflow for sigmas anywhere in the floats.
fn whitening(n: usize, sigmas: Option<&[f64]>) -> Result<Vec<f64>> {
    let w: Vec<f64> = match sigmas {
        None => return Ok(alloc::vec![1.0; n]),
        Some(s) if s.len() != n => {
            return Err(Error::ShapeMismatch {
                argument: "accel_sigma (one per sensor)",
                expected: n,
                got: s.len(),
            });
        }
        Some(s) => s
            .iter()
            .map(|&v| {
                if v.is_finite() && v > 0.0 {
                    Ok(v)
                } else {
                    Err(Error::OutOfRange {
                        argument: "accel_sigma",
                        requirement: "positive and finite",
                        value: v,
                    })
                }
            })
            .collect::<Result<_>>()?,
    };
    let smallest = w.iter().copied().fold(f64::INFINITY, f64::min);
    Ok(w.iter().map(|&s| smallest / s).collect())
}

fn check_sensors(sensors: &[Sensor]) -> Result<()> {
    if sensors.is_empty() {
        return Err(Error::InvalidGeometry {
            argument: "positions",
            reason: "a layout needs at least one sensor".into(),
        });
    }
    Ok(())
}

/// Number of samples in a row-major buffer of `width` columns.
fn rows(argument: &'static str, len: usize, width: usize) -> Result<usize> {
    if len % width != 0 {
        return Err(Error::InvalidGeometry {
            argument,
            reason: detail!("{len} values are not a whole number of rows of {width}"),
        });
    }
    Ok(len / width)
}

fn check_buffer(argument: &'static str, got: usize, n: usize, width: usize) -> Result<()> {
    if got != n * width {
        return Err(Error::ShapeMismatch {
            argument,
            expected: n * width,
            got,
        });
    }
    Ok(())
}

/// Gyro rates and their derivative as checked row-major (n x 3) buffers.
type GyroData<'a> = (Option<&'a [f64]>, Option<&'a [f64]>);

/// The snapshot least-squares solver of a layout (built once, applied to any number of samples).
///
/// ```
/// use gfimu_core::layout::{GyroAxes, Sensor};
/// use gfimu_core::ls::SnapshotLs;
/// use gfimu_core::model::{output, variables};
/// // Edwan et al. (2011): origin triad + triads at +l on each axis, H of rank 12.
/// let e = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
/// let mut s: Vec<Sensor> = e.iter().map(|d| Sensor::new([0.0; 3], *d).unwrap()).collect();
/// for p in e { for d in e { s.push(Sensor::new(p, d).unwrap()); } }
/// let ls = SnapshotLs::new(&s, GyroAxes::NONE, None)?;
/// let x = variables(&[1.0, -2.0, 0.5], &[0.1, 0.2, 0.3], &[0.0, 0.0, -9.8]);
/// let y: Vec<f64> = s.iter().map(|sk| output(sk, &x)).collect();
/// let mut est = [0.0; 12];
/// ls.solve(&y, None, None, &mut est)?;
/// assert!(est.iter().zip(&x).all(|(a, b)| (a - b).abs() < 1e-12));
/// # Ok::<(), gfimu_core::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct SnapshotLs {
    n_sensors: usize,
    gyro: GyroAxes,
    unknowns: VariableSet,
    identifiable: VariableSet,
    rank: usize,
    /// 12 x N: `u_hat = pinv y` on the unknown rows (whitening folded in); zero rows for knowns.
    pinv: DMatrix<f64>,
    /// Its columns, one 12-vector per sensor (the operands of the per-sample kernel).
    columns: Vec<[f64; N_VARIABLES]>,
    /// Known variables whose column of H is not zero.
    needed: Vec<usize>,
    /// `pinv * h_needed` (12 x |needed|): what the known columns contribute to the estimate.
    correction: DMatrix<f64>,
}

impl SnapshotLs {
    /// The solver for `sensors` with gyros on `gyro`, optionally weighted by per-sensor noise
    /// `sigmas` (m/s^2; unweighted `pinv(H)` without).
    ///
    /// # Errors
    /// [`Error::InvalidGeometry`] for an empty layout, [`Error::ShapeMismatch`] /
    /// [`Error::OutOfRange`] for bad `sigmas`, [`Error::Unsupported`] when a column of H holds a
    /// product of a gyro rate and an unmeasured rate (it cannot be moved to the measured side
    /// per sample), [`Error::NoConvergence`] for a pathological SVD.
    pub fn new(sensors: &[Sensor], gyro: GyroAxes, sigmas: Option<&[f64]>) -> Result<Self> {
        check_sensors(sensors)?;
        let n = sensors.len();
        let w = whitening(n, sigmas)?;
        let unknowns = VariableSet::unknown_for(gyro);
        let h: Vec<[f64; N_VARIABLES]> = sensors.iter().map(h_row).collect();
        // Zero columns (the rule of the indices: norm below max(N, m) eps times the largest)
        // get exactly 0, and stay out of the decomposition.
        let col_norm = |var: usize| crate::math::sqrt(h.iter().map(|r| r[var] * r[var]).sum());
        let max_norm = (0..N_VARIABLES).map(col_norm).fold(0.0, f64::max);
        let zero_col =
            |var: usize| col_norm(var) <= n.max(N_VARIABLES) as f64 * f64::EPSILON * max_norm;
        let cols: Vec<usize> = unknowns.iter().filter(|&v| !zero_col(v)).collect();
        let m = cols.len();
        let hu = DMatrix::from_fn(n, m, |k, j| h[k][cols[j]] * w[k]);

        // Known columns that matter (non-zero).
        let h_max = h.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
        let zero_tol = n.max(N_VARIABLES) as f64 * f64::EPSILON * h_max;
        let mut needed = Vec::new();
        for var in (0..N_VARIABLES).filter(|&v| !unknowns.contains(v)) {
            if h.iter().any(|row| row[var].abs() > zero_tol) {
                if known_from(var, gyro) == KnownFrom::Mixed {
                    return Err(Error::Unsupported(detail!(
                        "snapshot LS: column {} of H mixes a gyro rate with an unmeasured one (use the EKF)",
                        crate::model::VARIABLE_NAMES[var]
                    )));
                }
                needed.push(var);
            }
        }
        let h_needed = DMatrix::from_fn(n, needed.len(), |k, j| h[k][needed[j]]);

        // pinv of the whitened unknown columns, with the rank rule of Eq. (81).
        let (pu, rank, ident) = pinv_with_rank(&hu)?;
        let mut pinv = DMatrix::zeros(N_VARIABLES, n);
        let mut identifiable = VariableSet(0);
        for (a, &var) in cols.iter().enumerate() {
            for k in 0..n {
                pinv[(var, k)] = pu[(a, k)] * w[k];
            }
            if ident[a] {
                identifiable.0 |= 1 << var;
            }
        }
        let correction = &pinv * &h_needed;
        Ok(SnapshotLs {
            n_sensors: n,
            gyro,
            unknowns,
            identifiable,
            rank,
            columns: (0..n)
                .map(|k| core::array::from_fn(|j| pinv[(j, k)]))
                .collect(),
            pinv,
            needed,
            correction,
        })
    }

    /// Number of sensors N.
    pub fn n_sensors(&self) -> usize {
        self.n_sensors
    }

    /// The gyro axes.
    pub fn gyro_axes(&self) -> GyroAxes {
        self.gyro
    }

    /// The variables estimated from the accelerometers.
    pub fn unknowns(&self) -> VariableSet {
        self.unknowns
    }

    /// The unknown variables the layout determines (the others get the minimum-norm value).
    pub fn identifiable(&self) -> VariableSet {
        self.identifiable
    }

    /// Rank of the (whitened) unknown columns of H.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// The estimator matrix (12 x N, row-major): `x_hat = M y` for a GF-IMU.
    pub fn matrix(&self) -> &DMatrix<f64> {
        &self.pinv
    }

    /// Whether [`SnapshotLs::solve`] needs `gyro_dot` (a known `wdot` column of H is not zero).
    pub fn needs_gyro_dot(&self) -> bool {
        self.needed.iter().any(|&v| v < 3)
    }

    /// The known columns of H that enter the solution (variable indices).
    pub fn known_columns(&self) -> &[usize] {
        &self.needed
    }

    /// Covariance (12 x 12) of the estimate for independent accelerometer noise of sd `sigmas`
    /// (m/s^2, one per sensor): `M diag(sigma^2) M^T`. For equal sigmas and no weighting this is
    /// `sigma^2 pinv(H^T H)` (Eq. 76).
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] / [`Error::OutOfRange`] for a wrong length or a negative sd.
    pub fn covariance(&self, sigmas: &[f64]) -> Result<[[f64; N_VARIABLES]; N_VARIABLES]> {
        if sigmas.len() != self.n_sensors {
            return Err(Error::ShapeMismatch {
                argument: "accel_sd (one per sensor)",
                expected: self.n_sensors,
                got: sigmas.len(),
            });
        }
        if let Some(&value) = sigmas.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return Err(Error::OutOfRange {
                argument: "accel_sd",
                requirement: "non-negative and finite",
                value,
            });
        }
        let mut cov = [[0.0; N_VARIABLES]; N_VARIABLES];
        for i in 0..N_VARIABLES {
            for j in 0..N_VARIABLES {
                cov[i][j] = (0..self.n_sensors)
                    .map(|k| self.pinv[(i, k)] * self.pinv[(j, k)] * sigmas[k] * sigmas[k])
                    .sum();
            }
        }
        Ok(cov)
    }

    /// Estimates of the 12 variables for `y` (n x N, row-major) into `out` (n x 12).
    ///
    /// With gyros, `gyro` (n x 3, rad/s; only the gyro axes are read) is required, and
    /// `gyro_dot` (n x 3, rad/s^2) when [`SnapshotLs::needs_gyro_dot`]. Known variables are
    /// filled from the gyros where they can be (products of gyro rates; `wdot` from `gyro_dot`),
    /// NaN otherwise. A sample with NaN in `y` gives NaN estimates for that sample only.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for buffers of the wrong length, [`Error::InvalidGeometry`] for
    /// missing gyro data.
    pub fn solve(
        &self,
        y: &[f64],
        gyro: Option<&[f64]>,
        gyro_dot: Option<&[f64]>,
        out: &mut [f64],
    ) -> Result<()> {
        let n_sensors = self.n_sensors;
        let n = rows("y (one value per sensor per sample)", y.len(), n_sensors)?;
        check_buffer("out", out.len(), n, N_VARIABLES)?;
        let (gyro, gyro_dot) = self.check_gyro(n, gyro, gyro_dot)?;
        if n == 0 {
            return Ok(());
        }
        // All samples: out_i = sum_k y_ik M[:, k], over the columns of M in sensor order (the
        // same rounding as `solve_one`, bit for bit, whatever the SIMD width).
        self.apply_matrix_batch(y, out);
        if let Some(g) = gyro {
            for i in 0..n {
                let row: &mut [f64; N_VARIABLES] = (&mut out
                    [i * N_VARIABLES..(i + 1) * N_VARIABLES])
                    .try_into()
                    .map_err(|_| Error::NoConvergence { what: "row split" })?;
                self.apply_known(
                    row,
                    &g[i * 3..i * 3 + 3],
                    gyro_dot.map(|d| &d[i * 3..i * 3 + 3]),
                );
            }
        }
        Ok(())
    }

    /// [`SnapshotLs::solve`] on `threads` scoped threads, each on a contiguous block of samples
    /// (`threads <= 1`, or fewer than 16,384 samples per thread, runs on the calling thread).
    /// The result is bit-for-bit that of [`SnapshotLs::solve`]: every sample is the same dot
    /// products in the same order.
    ///
    /// # Errors
    /// As [`SnapshotLs::solve`].
    #[cfg(feature = "std")]
    pub fn solve_parallel(
        &self,
        y: &[f64],
        gyro: Option<&[f64]>,
        gyro_dot: Option<&[f64]>,
        out: &mut [f64],
        threads: usize,
    ) -> Result<()> {
        const MIN_ROWS: usize = 16_384;
        let n_sensors = self.n_sensors;
        let n = rows("y (one value per sensor per sample)", y.len(), n_sensors)?;
        check_buffer("out", out.len(), n, N_VARIABLES)?;
        let (gyro, gyro_dot) = self.check_gyro(n, gyro, gyro_dot)?;
        let threads = threads.min(n / MIN_ROWS).max(1);
        if threads == 1 {
            return self.solve(y, gyro, gyro_dot, out);
        }
        let per = n.div_ceil(threads);
        std::thread::scope(|scope| {
            let mut handles = Vec::with_capacity(threads);
            let (mut y_rest, mut out_rest) = (y, out);
            let (mut g_rest, mut gd_rest) = (gyro, gyro_dot);
            while !y_rest.is_empty() {
                let rows_here = per.min(y_rest.len() / n_sensors);
                let (yc, yr) = y_rest.split_at(rows_here * n_sensors);
                let (oc, or) = core::mem::take(&mut out_rest).split_at_mut(rows_here * N_VARIABLES);
                let (gc, gr) = g_rest.map(|b| b.split_at(rows_here * 3)).unzip();
                let (gdc, gdr) = gd_rest.map(|b| b.split_at(rows_here * 3)).unzip();
                (y_rest, out_rest, g_rest, gd_rest) = (yr, or, gr, gdr);
                handles.push(scope.spawn(move || self.solve(yc, gc, gdc, oc)));
            }
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or(Err(Error::NoConvergence {
                        what: "a worker thread",
                    }))
                })
                .collect::<Result<Vec<()>>>()
                .map(|_| ())
        })
    }

    /// As [`SnapshotLs::solve`] for one sample (no allocation).
    #[inline]
    pub fn solve_one(
        &self,
        y: &[f64],
        gyro: Option<&[f64; 3]>,
        gyro_dot: Option<&[f64; 3]>,
    ) -> [f64; N_VARIABLES] {
        let mut out = self.apply_matrix(y);
        if let Some(g) = gyro {
            self.apply_known(&mut out, g, gyro_dot.map(|d| &d[..]));
        }
        out
    }

    /// `out_i = M y_i` for every sample: with `std`, on the widest SIMD the CPU offers (pulp's
    /// runtime dispatch; separate multiply and add, so no fused rounding), else a plain loop.
    /// (nalgebra's gemm through matrixmultiply took twice as long on this shape: k = N is tiny.)
    fn apply_matrix_batch(&self, y: &[f64], out: &mut [f64]) {
        #[cfg(feature = "std")]
        {
            pulp::Arch::new().dispatch(BatchKernel {
                columns: &self.columns,
                y,
                out,
            });
        }
        #[cfg(not(feature = "std"))]
        for (yi, oi) in y
            .chunks_exact(self.n_sensors)
            .zip(out.chunks_exact_mut(N_VARIABLES))
        {
            oi.copy_from_slice(&self.apply_matrix(yi));
        }
    }

    /// `M y` for one sample, accumulated over the sensors in order.
    #[inline(always)]
    fn apply_matrix(&self, y: &[f64]) -> [f64; N_VARIABLES] {
        let mut acc = [0.0; N_VARIABLES];
        for (col, &yk) in self.columns.iter().zip(y) {
            for j in 0..N_VARIABLES {
                acc[j] += col[j] * yk;
            }
        }
        acc
    }

    fn check_gyro<'a>(
        &self,
        n: usize,
        gyro: Option<&'a [f64]>,
        gyro_dot: Option<&'a [f64]>,
    ) -> Result<GyroData<'a>> {
        if self.gyro.is_empty() {
            return Ok((None, None));
        }
        let g = gyro.ok_or(Error::InvalidGeometry {
            argument: "gyro",
            reason: detail!(
                "gyro_axes = {:?} names gyros, so their rates (n, 3) are needed",
                self.gyro
            ),
        })?;
        check_buffer("gyro (n, 3)", g.len(), n, 3)?;
        if let Some(d) = gyro_dot {
            check_buffer("gyro_dot (n, 3)", d.len(), n, 3)?;
        } else if self.needs_gyro_dot() {
            return Err(Error::InvalidGeometry {
                argument: "gyro_dot",
                reason: "the layout's H has a non-zero column for a gyro axis' wdot; pass its derivative (n, 3)".into(),
            });
        }
        Ok((Some(g), gyro_dot))
    }

    /// Move the known columns to the measured side and fill the known variables.
    #[inline]
    fn apply_known(&self, row: &mut [f64; N_VARIABLES], g: &[f64], gd: Option<&[f64]>) {
        let value = |var: usize| match known_from(var, self.gyro) {
            KnownFrom::GyroDot(i) => gd.map_or(f64::NAN, |d| d[i]),
            KnownFrom::Gyro(a, b) => g[a] * g[b],
            KnownFrom::Mixed => f64::NAN,
        };
        for (c, &var) in self.needed.iter().enumerate() {
            let k = value(var);
            for j in 0..N_VARIABLES {
                row[j] -= self.correction[(j, c)] * k;
            }
        }
        for var in (0..N_VARIABLES).filter(|&v| !self.unknowns.contains(v)) {
            row[var] = value(var);
        }
    }
}

/// The batch product `out_i = M y_i` as a pulp SIMD operation.
#[cfg(feature = "std")]
struct BatchKernel<'a> {
    columns: &'a [[f64; N_VARIABLES]],
    y: &'a [f64],
    out: &'a mut [f64],
}

#[cfg(feature = "std")]
impl pulp::WithSimd for BatchKernel<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let BatchKernel { columns, y, out } = self;
        for (yi, oi) in y
            .chunks_exact(columns.len())
            .zip(out.chunks_exact_mut(N_VARIABLES))
        {
            let mut acc = [0.0f64; N_VARIABLES];
            {
                let (acc_v, acc_t) = S::as_mut_simd_f64s(&mut acc);
                for (col, &yk) in columns.iter().zip(yi) {
                    let (col_v, col_t) = S::as_simd_f64s(col);
                    let v = simd.splat_f64s(yk);
                    for (a, c) in acc_v.iter_mut().zip(col_v) {
                        *a = simd.add_f64s(*a, simd.mul_f64s(*c, v));
                    }
                    for (a, c) in acc_t.iter_mut().zip(col_t) {
                        *a += c * yk;
                    }
                }
            }
            oi.copy_from_slice(&acc);
        }
    }
}

/// Moore-Penrose inverse of `a` (rows x m) with the Eq. (81) tolerance; its rank and which
/// columns are identifiable (their unit vector lies in the row space).
fn pinv_with_rank(a: &DMatrix<f64>) -> Result<(DMatrix<f64>, usize, Vec<bool>)> {
    let d = crate::svd::svd(a).map_err(|e| match e {
        Error::NotFinite { .. } => Error::NotFinite {
            argument: "H",
            detail: "the layout's coordinates or sigmas overflow; rescale them".into(),
        },
        other => other,
    })?;
    let ident = (0..a.ncols())
        .map(|j| d.row_space_weight(j) >= 1.0 - IDENTIFIABLE_TOL)
        .collect();
    Ok((d.pinv(), d.rank(), ident))
}

/// The prior that fixes the global sign of the algebraically recovered rate.
#[derive(Debug, Clone, Copy)]
pub enum Prior<'a> {
    /// A prior for the first sample; each later sample uses the previous estimate (tracking).
    Tracking([f64; 3]),
    /// One prior per sample (n x 3, rad/s), e.g. a filter's prediction.
    PerSample(&'a [f64]),
}

/// Algebraic recovery of `w` from the snapshot LS estimate of the quadratic terms (DESIGN §7.2).
#[derive(Debug, Clone)]
pub struct AlgebraicRecovery {
    ls: SnapshotLs,
    cross_known: bool,
}

impl AlgebraicRecovery {
    /// The recovery for `ls`'s layout: needs the squares of the unmeasured axes identifiable.
    ///
    /// # Errors
    /// [`Error::RankDeficient`] when a square `wi2` of an axis without gyro is not identifiable.
    pub fn new(ls: SnapshotLs) -> Result<Self> {
        let free: Vec<usize> = (0..3).filter(|&i| !ls.gyro.contains_index(i)).collect();
        if free.iter().any(|&i| !ls.identifiable.contains(6 + i)) {
            return Err(Error::RankDeficient {
                what: "algebraic recovery of w",
                rank: ls.rank,
                expected: ls.unknowns.count(),
                advice: "the squares wi^2 of the axes without gyro must be identifiable; add centripetal accelerometers (Fig. 6 type)",
            });
        }
        let cross_known = (3..6).all(|var| {
            let (a, b) = PAIRS[var - 3];
            ls.gyro.contains_index(a) || ls.gyro.contains_index(b) || ls.identifiable.contains(var)
        });
        Ok(AlgebraicRecovery { ls, cross_known })
    }

    /// The least-squares solver it uses.
    pub fn ls(&self) -> &SnapshotLs {
        &self.ls
    }

    /// Whether the relative signs come from the cross products (otherwise each axis takes its
    /// sign from the prior).
    pub fn cross_known(&self) -> bool {
        self.cross_known
    }

    /// `w` (n x 3, rad/s) for `y` (n x N) into `out`. Gyro axes take the gyro rate. A sample
    /// with NaN gives NaN (and does not move the tracking prior).
    ///
    /// # Errors
    /// As [`SnapshotLs::solve`], plus [`Error::ShapeMismatch`] for a per-sample prior of the
    /// wrong length and [`Error::NotFinite`] for a non-finite tracking prior.
    pub fn recover(
        &self,
        y: &[f64],
        gyro: Option<&[f64]>,
        gyro_dot: Option<&[f64]>,
        prior: Prior<'_>,
        out: &mut [f64],
    ) -> Result<()> {
        let ls = &self.ls;
        let n = rows("y (one value per sensor per sample)", y.len(), ls.n_sensors)?;
        check_buffer("out", out.len(), n, 3)?;
        let (gyro, gyro_dot) = ls.check_gyro(n, gyro, gyro_dot)?;
        let mut tracked = match prior {
            Prior::Tracking(p) => {
                if p.iter().any(|v| !v.is_finite()) {
                    return Err(Error::NotFinite {
                        argument: "omega_prior",
                        detail: detail!("{p:?}"),
                    });
                }
                p
            }
            Prior::PerSample(p) => {
                check_buffer("omega_prior (n, 3)", p.len(), n, 3)?;
                [0.0; 3]
            }
        };
        let g3 =
            |buf: Option<&[f64]>, i: usize| buf.map(|b| [b[3 * i], b[3 * i + 1], b[3 * i + 2]]);
        for i in 0..n {
            let g = g3(gyro, i);
            let x = ls.solve_one(
                &y[i * ls.n_sensors..(i + 1) * ls.n_sensors],
                g.as_ref(),
                g3(gyro_dot, i).as_ref(),
            );
            let mut q = [0.0; 6];
            for (j, qj) in q.iter_mut().enumerate() {
                let (a, b) = PAIRS[j];
                if !(ls.gyro.contains_index(a) || ls.gyro.contains_index(b)) {
                    *qj = x[3 + j];
                }
            }
            let p = match prior {
                Prior::Tracking(_) => tracked,
                Prior::PerSample(buf) => [buf[3 * i], buf[3 * i + 1], buf[3 * i + 2]],
            };
            let mut w = if q.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite()) {
                omega_from_quadratic(&q, self.cross_known, &p)
            } else {
                [f64::NAN; 3]
            };
            if let Some(g) = g {
                for a in 0..3 {
                    if ls.gyro.contains_index(a) {
                        w[a] = g[a];
                    }
                }
            }
            if w.iter().all(|v| v.is_finite()) {
                tracked = w;
            }
            out[3 * i..3 * i + 3].copy_from_slice(&w);
        }
        Ok(())
    }
}

/// Differential-only integration of the angular rate (DESIGN §7.3), the baseline.
#[derive(Debug, Clone)]
pub struct DifferentialIntegrator {
    n_sensors: usize,
    gyro: GyroAxes,
    /// The integrated axes (no gyro) and the known `wdot` axes (gyro).
    axes: Vec<usize>,
    known_axes: Vec<usize>,
    /// `S W` (|axes| x N), `S C` (|axes| x 6), `S K` (|axes| x |known_axes|).
    sw: DMatrix<f64>,
    sc: DMatrix<f64>,
    sk: DMatrix<f64>,
}

impl DifferentialIntegrator {
    /// The integrator for `sensors` with gyros on `gyro`, optionally weighted by `sigmas`.
    ///
    /// # Errors
    /// As [`ProjectedEquations::new`], plus [`Error::RankDeficient`] when the angular acceleration of an
    /// axis without gyro is not identifiable from `A = [J_wdot | J_f]`.
    pub fn new(sensors: &[Sensor], gyro: GyroAxes, sigmas: Option<&[f64]>) -> Result<Self> {
        check_sensors(sensors)?;
        let axes: Vec<usize> = (0..3).filter(|&i| !gyro.contains_index(i)).collect();
        let linear = VariableSet(VariableSet::LINEAR.0 & VariableSet::unknown_for(gyro).0);
        let eq = ProjectedEquations::new(sensors, linear, sigmas)?;
        if axes.iter().any(|&i| !eq.a_identifiable.contains(i)) {
            return Err(Error::RankDeficient {
                what: "differential-only integration",
                rank: eq.a_rank,
                expected: linear.count(),
                advice: "every wdot of an axis without gyro must be identifiable from the tangential accelerometers and f",
            });
        }
        let (vars, s) = eq.differential_rows();
        debug_assert_eq!(vars, axes);
        // S W without forming the N x N diagonal W.
        let mut sw = s.clone();
        for (mut col, w) in sw.column_iter_mut().zip(&eq.whitening) {
            col *= *w;
        }
        let known_axes: Vec<usize> = eq.known.iter().collect();
        Ok(DifferentialIntegrator {
            n_sensors: sensors.len(),
            gyro,
            axes,
            known_axes,
            sw,
            sc: &s * &eq.c,
            sk: &s * &eq.k,
        })
    }

    /// Whether `gyro_dot` is needed (a known `wdot` column enters the differential equations).
    pub fn needs_gyro_dot(&self) -> bool {
        let tol = 1e-12 * self.sw.amax().max(1.0);
        self.sk.iter().any(|v| v.abs() > tol)
    }

    /// Integrate from `omega0` (rad/s) over `y` (n x N) sampled at `fs` (Hz) into `out` (n x 3):
    /// `out[0] = omega0`, and row k + 1 from row k and `y_k`. Gyro axes take the gyro rate.
    /// A sample with NaN in `y` (or the gyros) is skipped: the rate is held over it.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] for a bad `fs`, [`Error::NotFinite`] for a bad `omega0`, plus the
    /// shape and gyro errors of [`SnapshotLs::solve`].
    pub fn integrate(
        &self,
        y: &[f64],
        fs: f64,
        omega0: [f64; 3],
        gyro: Option<&[f64]>,
        gyro_dot: Option<&[f64]>,
        out: &mut [f64],
    ) -> Result<()> {
        if !(fs.is_finite() && fs > 0.0) {
            return Err(Error::OutOfRange {
                argument: "fs",
                requirement: "positive and finite (Hz)",
                value: fs,
            });
        }
        if omega0.iter().any(|v| !v.is_finite()) {
            return Err(Error::NotFinite {
                argument: "omega0",
                detail: detail!("{omega0:?}"),
            });
        }
        let n = rows(
            "y (one value per sensor per sample)",
            y.len(),
            self.n_sensors,
        )?;
        check_buffer("out", out.len(), n, 3)?;
        let g = if self.gyro.is_empty() {
            None
        } else {
            let g = gyro.ok_or(Error::InvalidGeometry {
                argument: "gyro",
                reason: detail!(
                    "gyro_axes = {:?} names gyros, so their rates (n, 3) are needed",
                    self.gyro
                ),
            })?;
            check_buffer("gyro (n, 3)", g.len(), n, 3)?;
            Some(g)
        };
        match gyro_dot {
            Some(d) => check_buffer("gyro_dot (n, 3)", d.len(), n, 3)?,
            None if self.needs_gyro_dot() => {
                return Err(Error::InvalidGeometry {
                    argument: "gyro_dot",
                    reason: "the differential equations involve a gyro axis' wdot; pass its derivative (n, 3)".into(),
                });
            }
            None => {}
        }
        let dt = 1.0 / fs;
        let mut w = omega0;
        for i in 0..n {
            if let Some(g) = g {
                for a in 0..3 {
                    if self.gyro.contains_index(a) {
                        w[a] = g[3 * i + a];
                    }
                }
            }
            out[3 * i..3 * i + 3].copy_from_slice(&w);
            let yi = &y[i * self.n_sensors..(i + 1) * self.n_sensors];
            if !(yi.iter().all(|v| v.is_finite()) && w.iter().all(|v| v.is_finite())) {
                continue;
            }
            let q = quadratic_terms(&w);
            let mut wdot = [0.0; 3];
            for (r, &axis) in self.axes.iter().enumerate() {
                let mut acc = 0.0;
                for k in 0..self.n_sensors {
                    acc += self.sw[(r, k)] * yi[k];
                }
                for j in 0..6 {
                    acc -= self.sc[(r, j)] * q[j];
                }
                for (c, &ka) in self.known_axes.iter().enumerate() {
                    if let Some(d) = gyro_dot {
                        acc -= self.sk[(r, c)] * d[3 * i + ka];
                    }
                }
                wdot[axis] = acc;
            }
            if wdot.iter().all(|v| v.is_finite()) {
                for &axis in &self.axes {
                    w[axis] += dt * wdot[axis];
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{output, variables};
    use nalgebra::DVector;
    use proptest::prelude::*;

    fn layout(spec: &[([f64; 3], [f64; 3])]) -> Vec<Sensor> {
        spec.iter()
            .map(|(p, d)| Sensor::new(*p, *d).unwrap())
            .collect()
    }

    const X: [f64; 3] = [1.0, 0.0, 0.0];
    const Y: [f64; 3] = [0.0, 1.0, 0.0];
    const Z: [f64; 3] = [0.0, 0.0, 1.0];

    fn triad() -> Vec<([f64; 3], [f64; 3])> {
        vec![([0.0; 3], X), ([0.0; 3], Y), ([0.0; 3], Z)]
    }

    fn fig6(l: f64) -> Vec<Sensor> {
        let mut s = triad();
        s.extend([
            ([l, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            ([l, 0.0, 0.0], Y),
            ([0.0, l, 0.0], [0.0, -1.0, 0.0]),
            ([0.0, l, 0.0], Z),
            ([0.0, 0.0, l], X),
            ([0.0, 0.0, l], [0.0, 0.0, -1.0]),
        ]);
        layout(&s)
    }

    fn vaknin(l: f64) -> Vec<Sensor> {
        let mut s = triad();
        s.extend([
            ([l, 0.0, 0.0], Y),
            ([-l, 0.0, 0.0], Y),
            ([0.0, l, 0.0], Z),
            ([0.0, -l, 0.0], Z),
            ([0.0, 0.0, l], X),
            ([0.0, 0.0, -l], X),
        ]);
        layout(&s)
    }

    fn outputs(s: &[Sensor], x: &[f64; 12]) -> Vec<f64> {
        s.iter().map(|sk| output(sk, x)).collect()
    }

    fn h_dense(s: &[Sensor]) -> DMatrix<f64> {
        crate::model::h_matrix(s)
    }

    #[test]
    fn min_norm_solution_for_the_rank_deficient_fig_11b() {
        let s = vaknin(1.0);
        let ls = SnapshotLs::new(&s, GyroAxes::NONE, None).unwrap();
        assert_eq!(ls.rank(), 6);
        let x = variables(&[0.3, -0.2, 0.1], &[1.0, 2.0, 3.0], &[0.1, 0.2, -9.8]);
        let mut est = [0.0; 12];
        ls.solve(&outputs(&s, &x), None, None, &mut est).unwrap();
        // It reproduces the data, and lies in the row space of H (orthogonal to its null space).
        let h = h_dense(&s);
        let fit = &h * DVector::from_row_slice(&est) - DVector::from_vec(outputs(&s, &x));
        assert!(fit.amax() < 1e-12);
        // The null space of H is known in closed form: each tangential pair sees wdot_i plus a
        // cross product only as their sum (e_wdot - e_cross), and the square columns are zero
        // (e_6, e_7, e_8). The minimum-norm solution is orthogonal to all six.
        for (wd, cross) in [(0, 3), (1, 4), (2, 5)] {
            assert!((est[wd] - est[cross]).abs() < 1e-12);
        }
        assert!(est[6..9].iter().all(|v| v.abs() < 1e-12));
        // (nalgebra's own pseudo_inverse is not accurate for this wide rank-deficient H; ours
        // pads to a square before the SVD.)
        // wdot_z and wx_wy enter only as their sum: the min-norm split is half each.
        assert!((est[2] - (x[2] + x[5]) / 2.0).abs() < 1e-12 && (est[5] - est[2]).abs() < 1e-12);
        assert!(!ls.identifiable().contains(2) && ls.identifiable().contains(9));
    }

    #[test]
    fn weights_depend_only_on_the_ratios_of_the_sigmas() {
        let s = fig6(0.5);
        let base: Vec<f64> = (0..9).map(|k| 1.0 + k as f64 / 4.0).collect();
        let reference = SnapshotLs::new(&s, GyroAxes::NONE, Some(&base)).unwrap();
        let x = crate::model::variables(&[0.3, -1.2, 2.0], &[0.1, 0.2, -0.3], &[0.0, 0.1, -9.8]);
        let y = outputs(&s, &x);
        let want = reference.solve_one(&y, None, None);
        // Scaled to the ends of the floats, the whitening 1 / sigma would over- or underflow.
        for scale in [1e-300, 1e-100, 1e100, 1e300] {
            let sig: Vec<f64> = base.iter().map(|v| v * scale).collect();
            let ls = SnapshotLs::new(&s, GyroAxes::NONE, Some(&sig)).unwrap();
            let got = ls.solve_one(&y, None, None);
            for (a, b) in got.iter().zip(&want) {
                assert!(
                    (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                    "scale {scale:e}: {got:?}"
                );
            }
        }
    }

    #[test]
    fn covariance_is_sigma2_pinv_hth() {
        let s = fig6(0.5);
        let ls = SnapshotLs::new(&s, GyroAxes::NONE, None).unwrap();
        let cov = ls.covariance(&[2.0; 9]).unwrap();
        let h = h_dense(&s);
        let p = crate::reference::Svd::of(&(h.transpose() * &h)).pinv(1e-10) * 4.0;
        for i in 0..12 {
            for j in 0..12 {
                assert!((cov[i][j] - p[(i, j)]).abs() < 1e-10, "{i} {j}");
            }
        }
    }

    proptest! {
        #[test]
        fn batch_equals_pinv_per_sample(seed in 0u64..1000, n in 1usize..40) {
            let mut rng = crate::sim::noise::stream(seed, crate::sim::noise::Family::Accel, 0, crate::sim::noise::Source::White);
            let mut u = || crate::sim::noise::normal(&mut rng);
            let s: Vec<Sensor> = (0..12).map(|_| Sensor::new([u(), u(), u()], [u(), u(), u() + 3.0]).unwrap()).collect();
            let ls = SnapshotLs::new(&s, GyroAxes::NONE, None).unwrap();
            let y: Vec<f64> = (0..n * 12).map(|_| u()).collect();
            let mut out = vec![0.0; n * 12];
            ls.solve(&y, None, None, &mut out).unwrap();
            let p = crate::reference::Svd::of(&h_dense(&s)).pinv(1e-12);
            for i in 0..n {
                let want = &p * DVector::from_row_slice(&y[i * 12..(i + 1) * 12]);
                for j in 0..12 {
                    prop_assert!((out[i * 12 + j] - want[j]).abs() < 1e-8 * (1.0 + want[j].abs()));
                }
                // The batch kernel (SIMD) rounds exactly as the one-sample loop.
                let one = ls.solve_one(&y[i * 12..(i + 1) * 12], None, None);
                for j in 0..12 {
                    prop_assert_eq!(one[j].to_bits(), out[i * 12 + j].to_bits());
                }
            }
        }
    }

    #[test]
    fn parallel_solve_is_bitwise_the_serial_one() {
        let mut spec = triad();
        spec.extend([([0.0, 0.5, 0.0], Z), ([0.0, 0.5, 0.0], Y)]);
        let (fig10, s) = (layout(&spec), fig6(0.5));
        let g = GyroAxes::parse("yz").unwrap();
        for (ls, gyro) in [
            (SnapshotLs::new(&s, GyroAxes::NONE, None).unwrap(), false),
            (
                SnapshotLs::new(&fig10, g, Some(&[1.0, 2.0, 3.0, 1.0, 2.0])).unwrap(),
                true,
            ),
        ] {
            let (n, ns) = (70_001, ls.n_sensors());
            let y: Vec<f64> = (0..n * ns)
                .map(|i| ((i * 7919) % 1000) as f64 / 77.0 - 6.0)
                .collect();
            let gy: Vec<f64> = (0..n * 3).map(|i| (i % 13) as f64 / 5.0).collect();
            let gyro = gyro.then_some(&gy[..]);
            let (mut a, mut b) = (vec![0.0; n * 12], vec![0.0; n * 12]);
            ls.solve(&y, gyro, None, &mut a).unwrap();
            for threads in [1, 2, 3, 8] {
                ls.solve_parallel(&y, gyro, None, &mut b, threads).unwrap();
                assert!(
                    a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "{threads}"
                );
            }
        }
    }

    #[test]
    fn nan_affects_its_sample_only() {
        let s = fig6(0.5);
        let ls = SnapshotLs::new(&s, GyroAxes::NONE, None).unwrap();
        let x = variables(&[0.3, -0.2, 0.1], &[1.0, 2.0, 3.0], &[0.1, 0.2, -9.8]);
        let mut y = outputs(&s, &x);
        y.extend(outputs(&s, &x));
        y.extend(outputs(&s, &x));
        y[9 + 4] = f64::NAN;
        let mut out = vec![0.0; 36];
        ls.solve(&y, None, None, &mut out).unwrap();
        assert!(out[12..24].iter().all(|v| v.is_nan()));
        assert!(out[..12].iter().chain(&out[24..]).all(|v| v.is_finite()));
    }

    #[test]
    fn gyro_columns_move_to_the_measured_side() {
        // Fig. 10 (gyros y, z): tangential +l e_y along e_z and centripetal +l e_y along e_y.
        let l = 0.5;
        let mut spec = triad();
        spec.extend([([0.0, l, 0.0], Z), ([0.0, l, 0.0], Y)]);
        let s = layout(&spec);
        let g = GyroAxes::parse("yz").unwrap();
        let ls = SnapshotLs::new(&s, g, None).unwrap();
        assert_eq!(ls.known_columns(), &[3, 8]); // wy_wz and wz2 have non-zero columns
        assert!(!ls.needs_gyro_dot());
        let w = [2.0, -0.7, 0.4];
        let x = variables(&w, &[0.5, 0.0, 0.0], &[0.0, 0.1, -9.8]);
        let mut est = [0.0; 12];
        ls.solve(&outputs(&s, &x), Some(&w), None, &mut est)
            .unwrap();
        for var in [0, 6, 9, 10, 11, 3, 7, 8] {
            assert!(
                (est[var] - x[var]).abs() < 1e-12,
                "{var}: {} vs {}",
                est[var],
                x[var]
            );
        }
        assert!(est[1].is_nan() && est[4].is_nan() && est[5].is_nan());
        assert!(
            ls.solve(&outputs(&s, &x), None, None, &mut est)
                .unwrap_err()
                .to_string()
                .contains("gyro")
        );
    }

    #[test]
    fn mixed_gyro_columns_are_refused() {
        // A sensor at +l e_x along e_y carries wx_wy: with a gyro on y only it is mixed.
        let mut spec = triad();
        spec.push(([1.0, 0.0, 0.0], Y));
        let e = SnapshotLs::new(&layout(&spec), GyroAxes::parse("y").unwrap(), None).unwrap_err();
        assert!(e.to_string().contains("wx_wy"), "{e}");
    }

    #[test]
    fn algebraic_recovery_of_a_spin() {
        // Edwan et al. (2011), rank 12: the cross products give the relative signs.
        let mut spec = triad();
        for p in [X, Y, Z] {
            for d in [X, Y, Z] {
                spec.push((p, d));
            }
        }
        let edwan = layout(&spec);
        let rec =
            AlgebraicRecovery::new(SnapshotLs::new(&edwan, GyroAxes::NONE, None).unwrap()).unwrap();
        assert!(rec.cross_known());
        let w = [3.0, -1.5, 0.7];
        let y = outputs(&edwan, &variables(&w, &[0.0; 3], &[0.0, 0.0, -9.8]));
        let y2: Vec<f64> = y.iter().chain(&y).copied().collect();
        let mut out = [0.0; 6];
        rec.recover(&y2, None, None, Prior::Tracking([1.0, 0.0, 0.0]), &mut out)
            .unwrap();
        for i in 0..3 {
            assert!((out[i] - w[i]).abs() < 1e-9 && (out[3 + i] - w[i]).abs() < 1e-9);
        }
        rec.recover(
            &y2,
            None,
            None,
            Prior::PerSample(&[-1.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
            &mut out,
        )
        .unwrap();
        assert!((out[0] + w[0]).abs() < 1e-9 && (out[3] - w[0]).abs() < 1e-9);
        // Fig. 6 (rank 9): squares identifiable, cross products not; signs per axis from the prior.
        let s = fig6(0.3);
        let rec =
            AlgebraicRecovery::new(SnapshotLs::new(&s, GyroAxes::NONE, None).unwrap()).unwrap();
        assert!(!rec.cross_known());
        let y = outputs(&s, &variables(&w, &[0.0; 3], &[0.0, 0.0, -9.8]));
        let mut out = [0.0; 3];
        rec.recover(&y, None, None, Prior::Tracking([0.1, -0.1, 0.1]), &mut out)
            .unwrap();
        assert!((0..3).all(|i| (out[i] - w[i]).abs() < 1e-9), "{out:?}");
        // Tan et al. (Fig. 11a) has zero square columns: no algebraic recovery.
        let mut spec = triad();
        let c = 1.0 / 2f64.sqrt();
        spec.extend([
            (X, [0.0, c, c]),
            ([-1.0, 0.0, 0.0], [0.0, c, -c]),
            (Y, [c, 0.0, c]),
            ([0.0, -1.0, 0.0], [-c, 0.0, c]),
            (Z, [c, c, 0.0]),
            ([0.0, 0.0, -1.0], [c, -c, 0.0]),
        ]);
        let ls = SnapshotLs::new(&layout(&spec), GyroAxes::NONE, None).unwrap();
        assert!(matches!(
            AlgebraicRecovery::new(ls),
            Err(Error::RankDeficient { .. })
        ));
    }

    #[test]
    fn differential_integration_holds_a_spin_and_is_first_order_on_a_changing_rate() {
        let s = fig6(0.3);
        let di = DifferentialIntegrator::new(&s, GyroAxes::NONE, None).unwrap();
        // A constant spin is a fixed point of the exact differential equations.
        let w = [3.0, -1.5, 0.7];
        let y = outputs(&s, &variables(&w, &[0.0; 3], &[0.0, 0.0, -9.8]));
        let ys: Vec<f64> = (0..100).flat_map(|_| y.clone()).collect();
        let mut out = vec![0.0; 300];
        di.integrate(&ys, 100.0, w, None, None, &mut out).unwrap();
        assert!(
            out.chunks(3)
                .all(|r| (0..3).all(|i| (r[i] - w[i]).abs() < 1e-10))
        );
        // A uniformly accelerating rate about z with w x w-terms: error halves with dt (Euler).
        let err = |fs: f64| {
            let n = (fs * 0.5) as usize + 1;
            let mut ys = vec![];
            let wz = |t: f64| 1.0 + 2.0 * t * t;
            for i in 0..n {
                let t = i as f64 / fs;
                let x = variables(&[0.2, 0.0, wz(t)], &[0.0, 0.0, 4.0 * t], &[0.0, 0.0, -9.8]);
                ys.extend(outputs(&s, &x));
            }
            let mut out = vec![0.0; 3 * n];
            di.integrate(&ys, fs, [0.2, 0.0, 1.0], None, None, &mut out)
                .unwrap();
            (out[3 * n - 1] - wz((n - 1) as f64 / fs)).abs()
        };
        let (e1, e2) = (err(200.0), err(400.0));
        assert!(e1 > 1e-6 && (e1 / e2 - 2.0).abs() < 0.1, "{e1} {e2}");
    }

    #[test]
    fn differential_integration_needs_identifiable_wdot() {
        // Fig. 11b: tangential pairs leave wdot confounded with the cross products in H, but A
        // alone (wdot, f) is full rank: differential-only integration is possible.
        assert!(DifferentialIntegrator::new(&vaknin(1.0), GyroAxes::NONE, None).is_ok());
        // The origin triad alone has no tangential information.
        let t = layout(&triad());
        assert!(matches!(
            DifferentialIntegrator::new(&t, GyroAxes::NONE, None),
            Err(Error::RankDeficient { .. })
        ));
    }
}
