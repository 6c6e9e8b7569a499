//! The measurement model of one accelerometer or gyro channel of a rigid array, with its
//! Jacobians (checked against central differences in the tests).
//!
//! ```text
//! accelerometer:  h = k . u(w, a, s, r),   u = s + a x r + w x (w x r)
//! gyroscope:      h = k . (w - tau a)
//! ```
//! (biases are added by the caller). `w` rad/s, `a` rad/s^2, `s` and `u` m/s^2, `r` m,
//! `tau` s. `k` is the sensing vector, gain times unit direction.
//!
//! ```
//! use gfimu_core::calibration::{Vec3, array_model::accel_model};
//! let m = accel_model(&Vec3::x(), &Vec3::new(0.0, 0.0, 2.0), &Vec3::zeros(), &Vec3::zeros(), &Vec3::new(0.1, 0.0, 0.0));
//! assert!((m.value + 0.4).abs() < 1e-15); // centripetal: -|w|^2 r_x
//! ```

use super::Vec3;

/// An accelerometer channel's prediction `k . u` and its partial derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelModel {
    /// `k . u`, m/s^2.
    pub value: f64,
    /// `u`, the specific force at the sensor (also the derivative by `k`).
    pub force: Vec3,
    /// Derivative by `w`: `k (w . r) + r (k . w) - 2 (k . r) w`.
    pub d_w: Vec3,
    /// Derivative by `a`: `r x k`.
    pub d_a: Vec3,
    /// Derivative by `s`: `k`.
    pub d_s: Vec3,
    /// Derivative by `r`: `k x a + (k . w) w - |w|^2 k`.
    pub d_r: Vec3,
}

/// The specific force at position `r` of a rigid body: `s + a x r + w x (w x r)`.
#[inline]
pub fn force_at(w: &Vec3, a: &Vec3, s: &Vec3, r: &Vec3) -> Vec3 {
    s + a.cross(r) + w.cross(&w.cross(r))
}

/// The accelerometer model of sensing vector `k` at `r` for the motion `(w, a, s)`.
#[inline]
pub fn accel_model(k: &Vec3, w: &Vec3, a: &Vec3, s: &Vec3, r: &Vec3) -> AccelModel {
    let u = force_at(w, a, s, r);
    let kw = k.dot(w);
    let kr = k.dot(r);
    let wr = w.dot(r);
    AccelModel {
        value: k.dot(&u),
        force: u,
        d_w: k * wr + r * kw - w * (2.0 * kr),
        d_a: r.cross(k),
        d_s: *k,
        d_r: k.cross(a) + w * kw - k * w.norm_squared(),
    }
}

/// A gyro channel's prediction `k . (w - tau a)` and its partial derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroModel {
    /// `k . (w - tau a)`, rad/s.
    pub value: f64,
    /// The rate at the gyro's sampling instant, `w - tau a` (also the derivative by `k`).
    pub rate: Vec3,
    /// Derivative by `w`: `k`.
    pub d_w: Vec3,
    /// Derivative by `a`: `-tau k`.
    pub d_a: Vec3,
    /// Derivative by `tau`: `-k . a`.
    pub d_tau: f64,
}

/// The gyro model of sensing vector `k` with delay `tau` for the motion `(w, a)`.
#[inline]
pub fn gyro_model(k: &Vec3, w: &Vec3, a: &Vec3, tau: f64) -> GyroModel {
    let rate = w - a * tau;
    GyroModel {
        value: k.dot(&rate),
        rate,
        d_w: *k,
        d_a: -k * tau,
        d_tau: -k.dot(a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn num_grad(f: impl Fn(&Vec3) -> f64, x: &Vec3) -> Vec3 {
        let mut g = Vec3::zeros();
        for i in 0..3 {
            let h = 1e-6 * (1.0 + x[i].abs());
            let mut xp = *x;
            let mut xm = *x;
            xp[i] += h;
            xm[i] -= h;
            g[i] = (f(&xp) - f(&xm)) / (2.0 * h);
        }
        g
    }

    fn assert_close(a: &Vec3, b: &Vec3, tol: f64) {
        assert!((a - b).norm() <= tol * (1.0 + b.norm()), "{a:?} vs {b:?}");
    }

    #[test]
    fn accel_jacobians_match_central_differences() {
        let k = Vec3::new(0.9, -0.2, 0.3);
        let w = Vec3::new(3.0, -7.0, 11.0);
        let a = Vec3::new(120.0, 40.0, -300.0);
        let s = Vec3::new(1.0, -9.0, 4.0);
        let r = Vec3::new(0.01, -0.02, 0.003);
        let m = accel_model(&k, &w, &a, &s, &r);
        assert_close(
            &num_grad(|x| accel_model(&k, x, &a, &s, &r).value, &w),
            &m.d_w,
            1e-7,
        );
        assert_close(
            &num_grad(|x| accel_model(&k, &w, x, &s, &r).value, &a),
            &m.d_a,
            1e-7,
        );
        assert_close(
            &num_grad(|x| accel_model(&k, &w, &a, x, &r).value, &s),
            &m.d_s,
            1e-7,
        );
        assert_close(
            &num_grad(|x| accel_model(&k, &w, &a, &s, x).value, &r),
            &m.d_r,
            1e-7,
        );
        assert_close(
            &num_grad(|x| accel_model(x, &w, &a, &s, &r).value, &k),
            &m.force,
            1e-7,
        );
    }

    #[test]
    fn accel_model_is_the_rigid_body_formula() {
        // w x (w x r) = w (w . r) - r |w|^2, written out.
        let w = Vec3::new(1.0, 2.0, 3.0);
        let r = Vec3::new(0.5, -0.25, 2.0);
        let a = Vec3::new(-1.0, 0.5, 0.25);
        let s = Vec3::new(0.0, 0.0, 9.81);
        let direct = s + a.cross(&r) + w * w.dot(&r) - r * w.norm_squared();
        assert_close(&force_at(&w, &a, &s, &r), &direct, 1e-15);
    }

    #[test]
    fn gyro_jacobians_match_central_differences() {
        let k = Vec3::new(1.01, 0.02, -0.01);
        let w = Vec3::new(3.0, -7.0, 11.0);
        let a = Vec3::new(120.0, 40.0, -300.0);
        let tau = 4e-4;
        let m = gyro_model(&k, &w, &a, tau);
        assert_close(
            &num_grad(|x| gyro_model(&k, x, &a, tau).value, &w),
            &m.d_w,
            1e-7,
        );
        assert_close(
            &num_grad(|x| gyro_model(&k, &w, x, tau).value, &a),
            &m.d_a,
            1e-7,
        );
        assert_close(
            &num_grad(|x| gyro_model(x, &w, &a, tau).value, &k),
            &m.rate,
            1e-7,
        );
        let h = 1e-7;
        let d = (gyro_model(&k, &w, &a, tau + h).value - gyro_model(&k, &w, &a, tau - h).value)
            / (2.0 * h);
        assert!((d - m.d_tau).abs() < 1e-6 * m.d_tau.abs());
    }
}
