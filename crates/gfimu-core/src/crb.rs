//! Cramér-Rao bound for snapshot estimation of the angular rate, angular acceleration and
//! specific force from one sample of an accelerometer array (and optional gyros).
//!
//! The parameters are `theta = (w, wdot, f)` (9, in this order). Accelerometer `k` measures
//! `y_k = h_k(theta) + v_k`, `v_k ~ N(0, sigma_k^2)` independent (Eqs. 1-2), and a gyro on axis
//! `i` measures `g_i = w_i + n_i`, `n_i ~ N(0, sigma_g,i^2)`. The Jacobian rows are
//!
//! ```text
//! dy_k/dw    = (w.d) r + (w.r) d - 2 (r.d) w      (from d.(w x (w x r)) = (w.r)(w.d) - |w|^2 (r.d))
//! dy_k/dwdot = r x d,   dy_k/df = d
//! ```
//!
//! and the Fisher information is `I = sum_k j_k j_k^T / sigma_k^2 + sum_i e_i e_i^T / sigma_g,i^2`
//! (Skog et al. 2016, "Inertial sensor arrays, maximum likelihood, and Cramér-Rao bound").
//! The bound is `cov(theta_hat) >= I^{-1}`. Without gyros `dy/dw` vanishes at `w = 0`: the rate
//! is then not estimable and its bound is `inf`.
//!
//! Numerics: `I` is scaled to unit diagonal (`D^-1 I D^-1`), which removes the very different
//! scales of the `w` columns (they grow with `|w|`) and the `f` columns. A Cholesky inverse is
//! used when the scaled matrix is well conditioned; otherwise its symmetric eigen-decomposition
//! decides which parameters are estimable (`e_j` in the range of `I`) and gives
//! `e_i^T I^+ e_j` for those (a generalised inverse of `I`, whose value is the same for every
//! generalised inverse on estimable parameters). Fixed sizes, no allocation.

// Index loops over 9 x 9 buffers mirror the formulas.
#![allow(clippy::needless_range_loop)]

use nalgebra::{SMatrix, Vector3};

use crate::detail;
use crate::error::{Error, Result};
use crate::indices::IDENTIFIABLE_TOL;
use crate::layout::{GyroAxes, Sensor, SigmaRule};
use crate::math::sqrt;

/// Number of parameters: `w` (3), `wdot` (3), `f` (3).
pub const N_PARAMS: usize = 9;

/// Names of the parameters, in order.
pub const PARAM_NAMES: [&str; N_PARAMS] = [
    "w_x", "w_y", "w_z", "wdot_x", "wdot_y", "wdot_z", "f_x", "f_y", "f_z",
];

/// Largest condition number (1-norm) of the scaled information matrix for the Cholesky path.
const FAST_PATH_MAX_COND: f64 = 1e8;

/// A 9 x 9 matrix.
pub type Matrix9 = SMatrix<f64, N_PARAMS, N_PARAMS>;

/// The Cramér-Rao bound of one layout at one angular rate.
#[derive(Debug, Clone, PartialEq)]
pub struct CramerRao {
    /// Lower bound on the covariance of any unbiased snapshot estimate of `(w, wdot, f)`
    /// (rad/s, rad/s^2, m/s^2). Rows and columns of a non-estimable parameter hold `inf` on
    /// the diagonal and `NaN` elsewhere.
    pub covariance: Matrix9,
    /// Whether each parameter is estimable (its Fisher information is not degenerate).
    pub estimable: [bool; N_PARAMS],
}

impl CramerRao {
    /// Standard deviation bound of parameter `i` (`inf` if not estimable).
    pub fn sd(&self, i: usize) -> f64 {
        sqrt(self.covariance[(i, i)].max(0.0))
    }

    /// Standard deviation bounds of `w` (rad/s).
    pub fn omega_sd(&self) -> [f64; 3] {
        [self.sd(0), self.sd(1), self.sd(2)]
    }

    /// Standard deviation bounds of `wdot` (rad/s^2).
    pub fn omega_dot_sd(&self) -> [f64; 3] {
        [self.sd(3), self.sd(4), self.sd(5)]
    }

    /// Standard deviation bounds of `f` (m/s^2).
    pub fn f_sd(&self) -> [f64; 3] {
        [self.sd(6), self.sd(7), self.sd(8)]
    }
}

/// Row of the Jacobian of one accelerometer output with respect to `(w, wdot, f)`.
#[inline]
pub fn jacobian_row(sensor: &Sensor, omega: &Vector3<f64>) -> [f64; N_PARAMS] {
    let (r, d) = (sensor.position(), sensor.direction());
    let dw = r * omega.dot(d) + d * omega.dot(r) - omega * (2.0 * r.dot(d));
    let rxd = r.cross(d);
    [dw.x, dw.y, dw.z, rxd.x, rxd.y, rxd.z, d.x, d.y, d.z]
}

/// Check the noise and rate arguments shared by the bound and the ML estimator.
pub(crate) fn check_inputs(
    n: usize,
    omega: &[f64; 3],
    accel_sigma: &[f64],
    gyro: GyroAxes,
    gyro_sigma: &[f64; 3],
) -> Result<()> {
    if n == 0 {
        return Err(Error::InvalidGeometry {
            argument: "positions",
            reason: "a layout needs at least one sensor".into(),
        });
    }
    for (i, v) in omega.iter().enumerate() {
        if !v.is_finite() {
            return Err(Error::NotFinite {
                argument: "omega",
                detail: detail!("component {i}: {v}"),
            });
        }
    }
    check_sigmas(n, accel_sigma)?;
    for i in 0..3 {
        if gyro.contains_index(i) && !(gyro_sigma[i].is_finite() && gyro_sigma[i] > 0.0) {
            return Err(Error::OutOfRange {
                argument: "gyro_sigma",
                requirement: "positive and finite for every gyro axis",
                value: gyro_sigma[i],
            });
        }
    }
    Ok(())
}

/// `accel_sigma` is one value for every sensor or one per sensor, each positive and finite
/// ([`SigmaRule::ONE_OR_PER_SENSOR`]).
pub(crate) fn check_sigmas(n: usize, accel_sigma: &[f64]) -> Result<()> {
    crate::layout::check_sigmas(accel_sigma, n, &SigmaRule::ONE_OR_PER_SENSOR)
}

#[inline]
pub(crate) fn sigma_of(accel_sigma: &[f64], k: usize) -> f64 {
    if accel_sigma.len() == 1 {
        accel_sigma[0]
    } else {
        accel_sigma[k]
    }
}

/// The Fisher information `I` (9 x 9) of one sample at angular rate `omega` (rad/s).
///
/// `accel_sigma` (m/s^2) is one value for all sensors or one per sensor; `gyro_sigma[i]`
/// (rad/s) is the noise of the gyro on axis `i` (read only for axes in `gyro`).
///
/// # Errors
/// [`Error::NotFinite`] for a non-finite `omega`; [`Error::OutOfRange`] /
/// [`Error::ShapeMismatch`] for bad sigmas; [`Error::InvalidGeometry`] for an empty layout.
pub fn fisher_information(
    sensors: &[Sensor],
    omega: &[f64; 3],
    accel_sigma: &[f64],
    gyro: GyroAxes,
    gyro_sigma: &[f64; 3],
) -> Result<Matrix9> {
    check_inputs(sensors.len(), omega, accel_sigma, gyro, gyro_sigma)?;
    let w = Vector3::from(*omega);
    let mut info = [[0.0f64; N_PARAMS]; N_PARAMS];
    for (k, s) in sensors.iter().enumerate() {
        let j = jacobian_row(s, &w);
        let inv_var = 1.0 / (sigma_of(accel_sigma, k) * sigma_of(accel_sigma, k));
        for a in 0..N_PARAMS {
            let ja = j[a] * inv_var;
            if ja != 0.0 {
                for b in a..N_PARAMS {
                    info[a][b] += ja * j[b];
                }
            }
        }
    }
    for i in 0..3 {
        if gyro.contains_index(i) {
            info[i][i] += 1.0 / (gyro_sigma[i] * gyro_sigma[i]);
        }
    }
    Ok(Matrix9::from_fn(|a, b| {
        if a <= b { info[a][b] } else { info[b][a] }
    }))
}

/// The Cramér-Rao bound of a snapshot estimate of `(w, wdot, f)` at angular rate `omega`.
///
/// ```
/// use gfimu_core::{crb::cramer_rao_bound, layout::{GyroAxes, Sensor}};
/// // Origin triad + radial and tangential sensors on a ring of radius l in the xy plane,
/// // spinning about z at W: sd(w_z) = sigma / (2 l W sqrt(M)) for M radial sensors.
/// let (l, w, sigma, m) = (0.1, 5.0, 0.01, 4usize);
/// let mut s = gfimu_core::presets::ORIGIN_TRIAD.sensors(1.0).unwrap();
/// for k in 0..m {
///     let a = 2.0 * std::f64::consts::PI * k as f64 / m as f64;
///     s.push(Sensor::new([l * a.cos(), l * a.sin(), 0.0], [-a.cos(), -a.sin(), 0.0]).unwrap());
/// }
/// let b = cramer_rao_bound(&s, &[0.0, 0.0, w], &[sigma], GyroAxes::NONE, &[0.0; 3]).unwrap();
/// assert!((b.omega_sd()[2] - sigma / (2.0 * l * w * (m as f64).sqrt())).abs() < 1e-12);
/// assert!(b.omega_sd()[0].is_infinite()); // no sensor sees w_x at this rate
/// ```
///
/// # Errors
/// As [`fisher_information`]; [`Error::NoConvergence`] only for pathological input.
pub fn cramer_rao_bound(
    sensors: &[Sensor],
    omega: &[f64; 3],
    accel_sigma: &[f64],
    gyro: GyroAxes,
    gyro_sigma: &[f64; 3],
) -> Result<CramerRao> {
    let info = fisher_information(sensors, omega, accel_sigma, gyro, gyro_sigma)?;
    if info.iter().any(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            argument: "Fisher information",
            detail: "the layout, rate or noise overflow; rescale them".into(),
        });
    }
    // Scale to unit diagonal; parameters without information are not estimable.
    let max_diag = (0..N_PARAMS).map(|i| info[(i, i)]).fold(0.0, f64::max);
    let mut scale = [0.0f64; N_PARAMS];
    let mut present = [false; N_PARAMS];
    for i in 0..N_PARAMS {
        let d = info[(i, i)];
        if max_diag > 0.0 && d > f64::EPSILON * f64::EPSILON * max_diag {
            present[i] = true;
            scale[i] = sqrt(d);
        }
    }
    let scaled = Matrix9::from_fn(|a, b| {
        if present[a] && present[b] {
            info[(a, b)] / (scale[a] * scale[b])
        } else if a == b {
            1.0
        } else {
            0.0
        }
    });
    let (g, estimable) = match fast_inverse(&scaled) {
        Some(g) => (g, present),
        None => exact_inverse(&scaled, &present),
    };
    let covariance = Matrix9::from_fn(|a, b| match (estimable[a], estimable[b]) {
        (true, true) => g[(a, b)] / (scale[a] * scale[b]),
        _ if a == b => f64::INFINITY,
        _ => f64::NAN,
    });
    Ok(CramerRao {
        covariance,
        estimable,
    })
}

/// [`cramer_rao_bound`] at `M` rates `omegas` (M x 3, row-major, rad/s) into caller buffers:
/// `covariance` (M x 9 x 9) and `estimable` (M x 9), row-major. A gyro saturates where the rate
/// of its axis reaches `gyro_range` (rad/s; `f64::INFINITY` for none) and then gives no
/// information: the bound at that rate is the one without it ([`GyroAxes::reading`]). No
/// allocation; `keep_going` is called before every rate.
///
/// # Errors
/// [`Error::ShapeMismatch`] for buffers that do not hold M rows, else as [`cramer_rao_bound`]
/// (with more than one rate, a non-finite input is reported with its row).
#[allow(clippy::too_many_arguments)]
pub fn cramer_rao_bound_batch(
    sensors: &[Sensor],
    omegas: &[f64],
    accel_sigma: &[f64],
    gyro: GyroAxes,
    gyro_sigma: &[f64; 3],
    gyro_range: f64,
    covariance: &mut [f64],
    estimable: &mut [bool],
    keep_going: crate::interrupt::KeepGoing<'_>,
) -> Result<()> {
    let m = omegas.len() / 3;
    // The noise once, for every gyro (whether or not it reads at a given rate).
    check_inputs(sensors.len(), &[0.0; 3], accel_sigma, gyro, gyro_sigma)?;
    crate::error::check_rows(
        m,
        &[
            ("omega (M, 3)", omegas.len(), 3),
            (
                "covariance (M, 9, 9)",
                covariance.len(),
                N_PARAMS * N_PARAMS,
            ),
            ("estimable (M, 9)", estimable.len(), N_PARAMS),
        ],
    )?;
    let rows = omegas
        .chunks_exact(3)
        .zip(covariance.chunks_exact_mut(N_PARAMS * N_PARAMS))
        .zip(estimable.chunks_exact_mut(N_PARAMS));
    for (i, ((w, cov), est)) in rows.enumerate() {
        crate::interrupt::check(keep_going)?;
        let w = [w[0], w[1], w[2]];
        let reading = gyro.reading(&w, gyro_range);
        let b = cramer_rao_bound(sensors, &w, accel_sigma, reading, gyro_sigma)
            .map_err(|e| e.at("row", i))?;
        est.copy_from_slice(&b.estimable);
        for a in 0..N_PARAMS {
            for c in 0..N_PARAMS {
                cov[a * N_PARAMS + c] = b.covariance[(a, c)];
            }
        }
    }
    Ok(())
}

/// Cholesky inverse of the unit-diagonal matrix if it is well conditioned.
fn fast_inverse(scaled: &Matrix9) -> Option<Matrix9> {
    let chol = nalgebra::linalg::Cholesky::new(*scaled)?;
    let inv = chol.inverse();
    let norm1 = |m: &Matrix9| {
        (0..N_PARAMS)
            .map(|j| m.column(j).iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max)
    };
    let cond = norm1(scaled) * norm1(&inv);
    (cond.is_finite() && cond <= FAST_PATH_MAX_COND).then_some(inv)
}

/// Eigen-decomposition of the scaled information: eigenvalues at or below `64 * 9 * eps`
/// times the largest count as zero (a parameter known to worse than about 1e-7 of the best
/// determined combination is reported as not estimable); `e_j^T I^+ e_j` for the others.
fn exact_inverse(scaled: &Matrix9, present: &[bool; N_PARAMS]) -> (Matrix9, [bool; N_PARAMS]) {
    let eig = nalgebra::linalg::SymmetricEigen::new(*scaled);
    let lmax = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
    let tol = 64.0 * N_PARAMS as f64 * f64::EPSILON * lmax;
    let mut g = Matrix9::zeros();
    let mut in_range = [0.0f64; N_PARAMS];
    for k in 0..N_PARAMS {
        let l = eig.eigenvalues[k];
        if lmax > 0.0 && l > tol {
            let v = eig.eigenvectors.column(k);
            for a in 0..N_PARAMS {
                in_range[a] += v[a] * v[a];
            }
            g += v * v.transpose() / l;
        }
    }
    let mut estimable = [false; N_PARAMS];
    for a in 0..N_PARAMS {
        estimable[a] = present[a] && in_range[a] >= 1.0 - IDENTIFIABLE_TOL;
    }
    (g, estimable)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Origin triad + M radial (inward) and M tangential sensors on a ring of radius l (xy).
    fn ring(l: f64, m: usize) -> Vec<Sensor> {
        let mut s = crate::presets::ORIGIN_TRIAD.sensors(1.0).unwrap();
        for k in 0..m {
            let a = 2.0 * core::f64::consts::PI * k as f64 / m as f64;
            let (c, sn) = (a.cos(), a.sin());
            s.push(Sensor::new([l * c, l * sn, 0.0], [-c, -sn, 0.0]).unwrap());
            s.push(Sensor::new([l * c, l * sn, 0.0], [-sn, c, 0.0]).unwrap());
        }
        s
    }

    #[test]
    fn ring_spinning_about_z_matches_the_hand_derived_bound() {
        // Radial sensor: y = -d.f... + l |w|^2 - (w.r)^2 / l, so dy/dw_z = 2 l W at w = W e_z;
        // tangential: y = d.f + l wdot_z + (w.r)(w.d), so dy/dwdot_z = l. Sum d = 0 decouples f.
        let (l, w, sigma, m) = (0.2, 7.0, 0.003, 6);
        let b = cramer_rao_bound(
            &ring(l, m),
            &[0.0, 0.0, w],
            &[sigma],
            GyroAxes::NONE,
            &[0.0; 3],
        )
        .unwrap();
        let mf = m as f64;
        assert!((b.omega_sd()[2] - sigma / (2.0 * l * w * mf.sqrt())).abs() < 1e-13);
        assert!((b.omega_dot_sd()[2] - sigma / (l * mf.sqrt())).abs() < 1e-13);
        // f_x: the origin sensor plus sum of d_x^2 over 2M ring sensors = M.
        assert!((b.f_sd()[0] - sigma / (1.0 + mf).sqrt()).abs() < 1e-13);
        assert!((b.f_sd()[2] - sigma).abs() < 1e-13);
        for i in [0, 1, 3, 4] {
            assert!(!b.estimable[i] && b.covariance[(i, i)].is_infinite());
        }
        assert!(b.covariance[(0, 2)].is_nan());
    }

    #[test]
    fn a_gyro_adds_its_information() {
        let (l, w, sigma, m, sg) = (0.2, 7.0, 0.003, 6, 0.01);
        let b = cramer_rao_bound(
            &ring(l, m),
            &[0.0, 0.0, w],
            &[sigma],
            GyroAxes::parse("xz").unwrap(),
            &[sg, 99.0, sg],
        )
        .unwrap();
        let info_z = 4.0 * m as f64 * (l * w / sigma).powi(2) + 1.0 / (sg * sg);
        assert!((b.omega_sd()[2] - 1.0 / info_z.sqrt()).abs() < 1e-15);
        assert!((b.omega_sd()[0] - sg).abs() < 1e-15);
        assert!(b.omega_sd()[1].is_infinite());
    }

    #[test]
    fn rate_is_not_estimable_at_rest_without_gyros() {
        let b =
            cramer_rao_bound(&ring(0.1, 4), &[0.0; 3], &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap();
        assert!(b.omega_sd().iter().all(|v| v.is_infinite()));
        assert!(b.f_sd().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn bad_inputs_are_named() {
        let s = ring(0.1, 4);
        let e = cramer_rao_bound(
            &s,
            &[0.0, f64::NAN, 1.0],
            &[0.01],
            GyroAxes::NONE,
            &[0.0; 3],
        )
        .unwrap_err();
        assert!(e.to_string().contains("omega"), "{e}");
        let e = cramer_rao_bound(&s, &[0.0; 3], &[0.0], GyroAxes::NONE, &[0.0; 3]).unwrap_err();
        assert!(e.to_string().contains("accel_sigma"), "{e}");
        let e =
            cramer_rao_bound(&s, &[0.0; 3], &[1.0, 2.0], GyroAxes::NONE, &[0.0; 3]).unwrap_err();
        assert!(matches!(e, Error::ShapeMismatch { .. }));
        let e = cramer_rao_bound(
            &s,
            &[0.0; 3],
            &[1.0],
            GyroAxes::parse("y").unwrap(),
            &[0.0; 3],
        )
        .unwrap_err();
        assert!(e.to_string().contains("gyro_sigma"), "{e}");
    }

    #[test]
    fn batch_equals_one_by_one_and_names_the_row() {
        let s = ring(0.2, 6);
        let w = [0.0, 0.0, 7.0, 1.0, -2.0, 3.0];
        let (mut cov, mut est) = (vec![0.0; 2 * 81], vec![false; 2 * 9]);
        let mut go = crate::interrupt::never();
        cramer_rao_bound_batch(
            &s,
            &w,
            &[0.003],
            GyroAxes::NONE,
            &[0.0; 3],
            f64::INFINITY,
            &mut cov,
            &mut est,
            &mut go,
        )
        .unwrap();
        for (i, wi) in w.chunks(3).enumerate() {
            let b = cramer_rao_bound(
                &s,
                &[wi[0], wi[1], wi[2]],
                &[0.003],
                GyroAxes::NONE,
                &[0.0; 3],
            )
            .unwrap();
            assert_eq!(&est[9 * i..9 * i + 9], &b.estimable);
            for a in 0..81 {
                let want = b.covariance[(a / 9, a % 9)];
                assert!(cov[81 * i + a] == want || (want.is_nan() && cov[81 * i + a].is_nan()));
            }
        }
        let bad = [0.0, 0.0, 7.0, 1.0, f64::NAN, 3.0];
        let e = cramer_rao_bound_batch(
            &s,
            &bad,
            &[0.003],
            GyroAxes::NONE,
            &[0.0; 3],
            f64::INFINITY,
            &mut cov,
            &mut est,
            &mut go,
        )
        .unwrap_err();
        assert!(e.to_string().contains("row 1, "), "{e}");
        assert!(
            cramer_rao_bound_batch(
                &s,
                &w,
                &[0.003],
                GyroAxes::NONE,
                &[0.0; 3],
                f64::INFINITY,
                &mut cov[..80],
                &mut est,
                &mut go
            )
            .is_err()
        );
    }

    #[test]
    fn a_saturated_gyro_gives_no_information() {
        let s = ring(0.2, 6);
        let z = GyroAxes::parse("z").unwrap();
        let gs = [0.0, 0.0, 0.01];
        // Below the range the z gyro reads; at or beyond it the bound is the gyro-free one.
        let w = [1.0, -2.0, 20.0, 1.0, -2.0, 40.0, 1.0, -2.0, -30.0];
        let (mut cov, mut est) = (vec![0.0; 3 * 81], vec![false; 3 * 9]);
        cramer_rao_bound_batch(
            &s,
            &w,
            &[0.003],
            z,
            &gs,
            30.0,
            &mut cov,
            &mut est,
            &mut crate::interrupt::never(),
        )
        .unwrap();
        for (i, gyro) in [z, GyroAxes::NONE, GyroAxes::NONE].into_iter().enumerate() {
            let wi = [w[3 * i], w[3 * i + 1], w[3 * i + 2]];
            let b = cramer_rao_bound(&s, &wi, &[0.003], gyro, &gs).unwrap();
            assert_eq!(&est[9 * i..9 * i + 9], &b.estimable);
            for a in 0..81 {
                let want = b.covariance[(a / 9, a % 9)];
                assert!(cov[81 * i + a] == want || (want.is_nan() && cov[81 * i + a].is_nan()));
            }
        }
        // The reading gyro makes the z rate better known than without it, at the same rate.
        let free = cramer_rao_bound(&s, &[1.0, -2.0, 20.0], &[0.003], GyroAxes::NONE, &gs).unwrap();
        assert!(cov[2 * 9 + 2] < free.covariance[(2, 2)]);
    }

    fn direct_output(s: &Sensor, th: &[f64; 9]) -> f64 {
        let (r, d) = (*s.position(), *s.direction());
        let w = Vector3::new(th[0], th[1], th[2]);
        let wd = Vector3::new(th[3], th[4], th[5]);
        let f = Vector3::new(th[6], th[7], th[8]);
        d.dot(&(f + wd.cross(&r) + w.cross(&w.cross(&r))))
    }

    fn sensor_strategy() -> impl Strategy<Value = Sensor> {
        (
            prop::array::uniform3(-1.0..1.0f64),
            prop::array::uniform3(-1.0..1.0f64),
        )
            .prop_filter("direction", |(_, d)| Vector3::from(*d).norm() > 0.1)
            .prop_map(|(p, d)| Sensor::new(p, d).unwrap())
    }

    proptest! {
        #[test]
        fn jacobian_matches_central_differences(s in sensor_strategy(), th in prop::array::uniform9(-2.0..2.0f64)) {
            let j = jacobian_row(&s, &Vector3::new(th[0], th[1], th[2]));
            for a in 0..9 {
                let h = 1e-5;
                let (mut p, mut m) = (th, th);
                p[a] += h;
                m[a] -= h;
                let num = (direct_output(&s, &p) - direct_output(&s, &m)) / (2.0 * h);
                prop_assert!((num - j[a]).abs() < 1e-8, "{} {} {}", a, num, j[a]);
            }
        }

        #[test]
        fn bound_inverts_the_information(layout in prop::collection::vec(sensor_strategy(), 12..20),
                                         w in prop::array::uniform3(-3.0..3.0f64)) {
            let info = fisher_information(&layout, &w, &[0.5], GyroAxes::NONE, &[0.0; 3]).unwrap();
            let b = cramer_rao_bound(&layout, &w, &[0.5], GyroAxes::NONE, &[0.0; 3]).unwrap();
            prop_assume!(b.estimable.iter().all(|&e| e));
            let prod = b.covariance * info;
            prop_assume!(info.symmetric_eigenvalues().min() > 1e-6 * info.norm());
            prop_assert!((prod - Matrix9::identity()).amax() < 1e-6, "{}", prod);
        }
    }
}
