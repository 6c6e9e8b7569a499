//! The snapshot least-squares solver: `u_hat = pinv(W H_u) W (y - H_k k)` (Table 4, Eq. 76).

// Index loops over the small per-sample matrices read more clearly than iterator chains.
#![allow(clippy::needless_range_loop)]

use alloc::vec::Vec;

use nalgebra::DMatrix;

use super::{
    GyroData, KnownFrom, check_buffer, check_sensors, gyro_dots, gyro_rates, known_from, rows,
};
use crate::detail;
use crate::error::{Error, Result};
use crate::indices::IDENTIFIABLE_TOL;
use crate::layout::{GyroAxes, Sensor, SigmaRule, check_sigmas};
use crate::model::{N_VARIABLES, VariableSet, h_row};

/// The snapshot least-squares solver of a layout (built once, applied to any number of samples).
///
/// ```
/// use gfimu_core::estimators::SnapshotLs;
/// use gfimu_core::layout::GyroAxes;
/// use gfimu_core::model::{output, variables};
/// // Edwan et al. (2011): origin triad + triads at +l on each axis, H of rank 12.
/// let s = gfimu_core::presets::EDWAN2011.sensors(1.0)?;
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
    pub(super) n_sensors: usize,
    pub(super) gyro: GyroAxes,
    pub(super) unknowns: VariableSet,
    pub(super) identifiable: VariableSet,
    pub(super) rank: usize,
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
        check_sigmas(sigmas, self.n_sensors, &SigmaRule::NOISE_SD)?;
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
            pulp::Arch::new().dispatch(super::simd::BatchKernel {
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

    pub(super) fn check_gyro<'a>(
        &self,
        n: usize,
        gyro: Option<&'a [f64]>,
        gyro_dot: Option<&'a [f64]>,
    ) -> Result<GyroData<'a>> {
        let Some(g) = gyro_rates(self.gyro, n, gyro)? else {
            return Ok((None, None));
        };
        let reason = "the layout's H has a non-zero column for a gyro axis' wdot; pass its derivative (n, 3)";
        let d = gyro_dots(n, gyro_dot, self.needs_gyro_dot(), reason)?;
        Ok((Some(g), d))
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

/// Row weights `sigma_min / sigma_k` (in (0, 1]; 1 without sigmas): weighted least squares
/// depends only on the ratios of the sigmas, and relative weights neither overflow nor
/// underflow for sigmas anywhere in the floats.
fn whitening(n: usize, sigmas: Option<&[f64]>) -> Result<Vec<f64>> {
    let Some(w) = sigmas else {
        return Ok(alloc::vec![1.0; n]);
    };
    check_sigmas(w, n, &SigmaRule::WEIGHTS)?;
    let smallest = w.iter().copied().fold(f64::INFINITY, f64::min);
    Ok(w.iter().map(|&s| smallest / s).collect())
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
