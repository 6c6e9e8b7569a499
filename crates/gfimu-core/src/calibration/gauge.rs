//! The gauge freedoms of array self-calibration and how they are fixed.
//!
//! The likelihood of [`super::self_calibration`] does not change under
//!
//! - a **rotation** `R` of the array frame: every sensing vector `k_j`, gyro sensing vector
//!   `k^g_i`, position `r_p`, gravity vector `f_m` and motion `(w, a, s)` turned by `R`;
//! - a **translation** `c` of the origin: `r_p -> r_p - c` with
//!   `s_n -> s_n + a_n x c + w_n x (w_n x c)`;
//! - a **scale** `rho` of the positions against the gyro gains: `r -> rho r`,
//!   `w -> w / sqrt(rho)`, `a -> a / rho`, `k^g -> sqrt(rho) k^g`, `tau -> sqrt(rho) tau`.
//!
//! They are fixed against a reference (the nominal layout, or a previous calibration of the
//! board):
//!
//! - rotation: the sensing vectors as a whole are not turned against the reference directions,
//!   `sum_j k_j x d_ref_j = 0` (the orthogonal Procrustes condition);
//! - translation: the mean position of the groups equals the reference's,
//!   `sum_p (r_p - r_ref_p) = 0`, per class of groups when the groups are split into classes
//!   (see [`GaugeReference::position_class`]);
//! - scale: either the mean gyro gain equals the reference's ([`ScaleGauge::GyroGain`], as in
//!   Carlsson, Skog & Jaldén 2021) or the RMS distance of the positions from their mean does
//!   ([`ScaleGauge::Positions`]).
//!
//! A gauge exists only when every parameter it moves and the data use is free (a fixed gyro
//! direction, for instance, fixes the rotation). [`impose`] enforces the conditions exactly;
//! [`constraint_rows`] gives their Jacobian for the covariance.
//!
//! ```
//! use gfimu_core::calibration::{Vec3, gauge::procrustes};
//! let d = [Vec3::x(), Vec3::y(), Vec3::z()];
//! let r = nalgebra::Rotation3::from_euler_angles(0.1, -0.2, 0.3);
//! let k: Vec<Vec3> = d.iter().map(|v| r * v).collect();
//! let back = procrustes(&k, &d);
//! for (kj, dj) in k.iter().zip(&d) { assert!((back * kj - dj).norm() < 1e-12); }
//! ```

use alloc::vec;
use alloc::vec::Vec;

use nalgebra::{DMatrix, Matrix3};

use super::Vec3;
use super::self_calibration::{BoardParameters, Motion, ParameterIndex};

/// What fixes the scale of the positions against the gyro gains.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScaleGauge {
    /// The mean gyro gain `mean |k^g_i|` equals the reference's.
    GyroGain,
    /// The RMS distance of the positions from their mean equals the reference's.
    Positions,
}

/// The gauge freedoms present in a problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Gauges {
    /// A common rotation of the array frame.
    pub rotation: bool,
    /// A translation of the origin (per position class).
    pub translation: bool,
    /// Number of position classes with a translation condition each.
    pub classes: usize,
    /// A scale of positions against gyro gains, and how it is fixed.
    pub scale: Option<ScaleGauge>,
}

impl Gauges {
    /// Number of scalar conditions.
    pub fn count(&self) -> usize {
        3 * usize::from(self.rotation)
            + 3 * self.classes.max(1) * usize::from(self.translation)
            + usize::from(self.scale.is_some())
    }
}

/// What the gauges are fixed against.
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeReference {
    /// Reference unit direction of every accelerometer channel.
    pub accel_direction: Vec<Vec3>,
    /// Reference position of every position group.
    pub position: Vec<Vec3>,
    /// Reference sensing vector of every gyro channel.
    pub gyro_vector: Vec<Vec3>,
    /// Class of every position group for the translation condition (all 0: one condition on
    /// the mean of all groups). With one position per channel of a triad array, the channels
    /// along one axis form a class: a common shift of all of them changes only the specific
    /// force along that axis (to the order of the misalignments), so the data barely
    /// determine it and it is fixed like the origin.
    pub position_class: Vec<usize>,
}

impl GaugeReference {
    /// Number of position classes.
    pub fn n_classes(&self) -> usize {
        self.position_class.iter().max().map_or(1, |m| m + 1)
    }
}

/// The rotation `R` that maximises `sum_j d_j . (R k_j)` (proper): with
/// `M = sum_j k_j d_j^T = U S V^T`, `R = V F U^T`, `F` the identity but for `det(V U^T)` at the
/// smallest singular value. The SVD is the crate's one-sided Jacobi
/// ([`crate::linalg::jacobi_svd`]; [`crate::svd`] says why not nalgebra's). The identity when
/// fewer than two directions are independent (no rotation is determined).
pub fn procrustes(k: &[Vec3], d: &[Vec3]) -> Matrix3<f64> {
    let mut m = Matrix3::zeros();
    for (kj, dj) in k.iter().zip(d) {
        m += kj * dj.transpose();
    }
    // Column-major, as nalgebra stores it: on return column j of `us` is s_j u_j.
    let mut us: [f64; 9] = m.as_slice().try_into().unwrap_or([0.0; 9]);
    let (mut v, mut s) = ([0.0; 9], [0.0; 3]);
    if !crate::linalg::jacobi_svd(&mut us, 3, 3, &mut v, &mut s) {
        return Matrix3::identity();
    }
    let smax = s.iter().copied().fold(0.0, f64::max);
    let kept: Vec<usize> = (0..3).filter(|&j| s[j] > 1e-12 * smax).collect();
    let mut u = Matrix3::zeros();
    for &j in &kept {
        u.set_column(j, &(Vec3::from_column_slice(&us[3 * j..3 * j + 3]) / s[j]));
    }
    match kept.as_slice() {
        [_, _, _] => {}
        // One direction unseen: the third left singular vector completes the other two.
        [a, b] => {
            let c = 3 - a - b;
            let third = u.column(*a).cross(&u.column(*b));
            u.set_column(c, &third);
        }
        _ => return Matrix3::identity(),
    }
    let v = Matrix3::from_column_slice(&v);
    let smallest = (0..3).fold(0, |lo, j| if s[j] < s[lo] { j } else { lo });
    let mut f = Vec3::new(1.0, 1.0, 1.0);
    f[smallest] = (v * u.transpose()).determinant().signum();
    v * Matrix3::from_diagonal(&f) * u.transpose()
}

/// Enforce the gauge conditions exactly, moving the free parameters and the motion (the
/// likelihood is unchanged). Order: rotation, scale, translation.
pub fn impose(
    gauges: &Gauges,
    reference: &GaugeReference,
    index: &ParameterIndex,
    params: &mut BoardParameters,
    forces: &mut [Vec3],
    motion: &mut [Motion],
) {
    if gauges.rotation {
        let (k, d): (Vec<Vec3>, Vec<Vec3>) = params
            .accel_vector
            .iter()
            .zip(&reference.accel_direction)
            .zip(&index.accel_vector)
            .filter(|(_, i)| i.is_some())
            .map(|((k, d), _)| (*k, *d))
            .unzip();
        let r = procrustes(&k, &d);
        for (v, i) in params.accel_vector.iter_mut().zip(&index.accel_vector) {
            if i.is_some() {
                *v = r * *v;
            }
        }
        for (v, i) in params.position.iter_mut().zip(&index.position) {
            if i.is_some() {
                *v = r * *v;
            }
        }
        for (v, i) in params.gyro_vector.iter_mut().zip(&index.gyro_vector) {
            if i.is_some() {
                *v = r * *v;
            }
        }
        for f in forces.iter_mut() {
            *f = r * *f;
        }
        for m in motion.iter_mut() {
            m.w = r * m.w;
            m.a = r * m.a;
            m.s = r * m.s;
        }
    }
    if let Some(kind) = gauges.scale {
        let rho = match kind {
            ScaleGauge::GyroGain => {
                let (mut now, mut want, mut cnt) = (0.0, 0.0, 0.0);
                for ((k, kr), i) in params
                    .gyro_vector
                    .iter()
                    .zip(&reference.gyro_vector)
                    .zip(&index.gyro_vector)
                {
                    if i.is_some() {
                        now += k.norm();
                        want += kr.norm();
                        cnt += 1.0;
                    }
                }
                if cnt > 0.0 && now > 0.0 {
                    (want / now).powi(2)
                } else {
                    1.0
                }
            }
            ScaleGauge::Positions => {
                let now = rms_spread(&params.position, &index.position);
                let want = rms_spread(&reference.position, &index.position);
                if now > 0.0 { want / now } else { 1.0 }
            }
        };
        if rho.is_finite() && rho > 0.0 && rho != 1.0 {
            let sq = rho.sqrt();
            for (v, i) in params.position.iter_mut().zip(&index.position) {
                if i.is_some() {
                    *v *= rho;
                }
            }
            for (v, i) in params.gyro_vector.iter_mut().zip(&index.gyro_vector) {
                if i.is_some() {
                    *v *= sq;
                }
            }
            for (t, i) in params.gyro_delay.iter_mut().zip(&index.gyro_delay) {
                if i.is_some() {
                    *t *= sq;
                }
            }
            for m in motion.iter_mut() {
                m.w /= sq;
                m.a /= rho;
            }
        }
    }
    if gauges.translation {
        // The common part is an exact gauge (the specific force at the origin moves with it);
        // the differences between classes are fixed without compensation (the motion is
        // re-optimised by the caller).
        let nc = gauges.classes.max(1);
        let mut shift = vec![Vec3::zeros(); nc];
        let mut cnt = vec![0.0; nc];
        for (q, ((r, rr), i)) in params
            .position
            .iter()
            .zip(&reference.position)
            .zip(&index.position)
            .enumerate()
        {
            if i.is_some() {
                let k = reference
                    .position_class
                    .get(q)
                    .copied()
                    .unwrap_or(0)
                    .min(nc - 1);
                shift[k] += r - rr;
                cnt[k] += 1.0;
            }
        }
        let total: f64 = cnt.iter().sum();
        if total > 0.0 {
            let common = shift.iter().fold(Vec3::zeros(), |a, b| a + b) / total;
            for k in 0..nc {
                if cnt[k] > 0.0 {
                    shift[k] /= cnt[k];
                }
            }
            for (q, (r, i)) in params.position.iter_mut().zip(&index.position).enumerate() {
                if i.is_some() {
                    let k = reference
                        .position_class
                        .get(q)
                        .copied()
                        .unwrap_or(0)
                        .min(nc - 1);
                    *r -= shift[k];
                }
            }
            for m in motion.iter_mut() {
                m.s += m.a.cross(&common) + m.w.cross(&m.w.cross(&common));
            }
        }
    }
}

fn rms_spread(r: &[Vec3], index: &[Option<usize>]) -> f64 {
    let used: Vec<Vec3> = r
        .iter()
        .zip(index)
        .filter(|(_, i)| i.is_some())
        .map(|(r, _)| *r)
        .collect();
    if used.is_empty() {
        return 0.0;
    }
    let mean = used.iter().fold(Vec3::zeros(), |a, b| a + b) / used.len() as f64;
    (used.iter().map(|r| (r - mean).norm_squared()).sum::<f64>() / used.len() as f64).sqrt()
}

/// The Jacobian `C` (`count x index.len`) of the gauge conditions at `params`: a step `delta`
/// keeps them (to first order) when `C delta = 0`.
pub fn constraint_rows(
    gauges: &Gauges,
    reference: &GaugeReference,
    index: &ParameterIndex,
    params: &BoardParameters,
) -> DMatrix<f64> {
    let mut c = DMatrix::zeros(gauges.count(), index.len);
    let mut row = 0;
    if gauges.rotation {
        // d/dk (k x d) = -[d]x
        for (d, i) in reference.accel_direction.iter().zip(&index.accel_vector) {
            if let Some(i) = *i {
                let s = -d.cross_matrix();
                for a in 0..3 {
                    for b in 0..3 {
                        c[(row + a, i + b)] = s[(a, b)];
                    }
                }
            }
        }
        row += 3;
    }
    if let Some(kind) = gauges.scale {
        match kind {
            ScaleGauge::GyroGain => {
                for (k, i) in params.gyro_vector.iter().zip(&index.gyro_vector) {
                    if let Some(i) = *i {
                        let u = k.normalize();
                        for b in 0..3 {
                            c[(row, i + b)] = u[b];
                        }
                    }
                }
            }
            ScaleGauge::Positions => {
                let used: Vec<Vec3> = params
                    .position
                    .iter()
                    .zip(&index.position)
                    .filter(|(_, i)| i.is_some())
                    .map(|(r, _)| *r)
                    .collect();
                let mean =
                    used.iter().fold(Vec3::zeros(), |a, b| a + b) / (used.len().max(1) as f64);
                for (r, i) in params.position.iter().zip(&index.position) {
                    if let Some(i) = *i {
                        for b in 0..3 {
                            c[(row, i + b)] = r[b] - mean[b];
                        }
                    }
                }
            }
        }
        row += 1;
    }
    if gauges.translation {
        let nc = gauges.classes.max(1);
        for (q, i) in index.position.iter().enumerate() {
            if let Some(i) = *i {
                let k = reference
                    .position_class
                    .get(q)
                    .copied()
                    .unwrap_or(0)
                    .min(nc - 1);
                for b in 0..3 {
                    c[(row + 3 * k + b, i + b)] = 1.0;
                }
            }
        }
    }
    c
}
