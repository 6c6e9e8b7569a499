//! Strapdown navigation: from body rates and specific force to attitude, velocity and position,
//! so that an estimator's rate error can be seen as navigation error.
//!
//! ## Frames and conventions
//! - Navigation frame n: local level, **NED** (z down), treated as inertial and flat (no Earth
//!   rate, transport rate or gravity model): gravity is a constant vector `g^n`, by default
//!   `(0, 0, +9.80665)` m/s^2. The specific force is `f = a - g`, so a body at rest senses
//!   `f^b = -R^T g^n` (the conventions of `gfimu.trajectories`).
//! - Attitude: the unit quaternion `q = [w, x, y, z]` (scalar first, Hamilton) of the rotation
//!   body -> navigation, `v^n = R(q) v^b`. Body rates `omega^b_nb` (rad/s).
//!
//! ## Integration (second order)
//! From sample k to k+1 (`dt = t_{k+1} - t_k`, any spacing):
//! - attitude: `q_{k+1} = q_k (x) exp(theta / 2)`, `theta = (omega_k + omega_{k+1}) dt / 2`
//!   (exact for a constant rate), renormalised;
//! - velocity: `v_{k+1} = v_k + (R_k f_k + R_{k+1} f_{k+1}) dt / 2 + g dt`;
//! - position: `p_{k+1} = p_k + (v_k + v_{k+1}) dt / 2`.
//!
//! Allocation-free: the caller provides the output slices.
//!
//! ## Example
//! ```
//! use gfimu_core::nav::{STANDARD_GRAVITY, strapdown};
//! // At rest and level: f = (0, 0, -g), no rotation: nothing moves.
//! let t = [0.0, 0.5, 1.0];
//! let omega = [[0.0; 3]; 3];
//! let f = [[0.0, 0.0, -STANDARD_GRAVITY]; 3];
//! let (mut q, mut v, mut p) = ([[0.0; 4]; 3], [[0.0; 3]; 3], [[0.0; 3]; 3]);
//! strapdown(&t, &omega, &f, [1.0, 0.0, 0.0, 0.0], [0.0; 3], [0.0; 3],
//!           [0.0, 0.0, STANDARD_GRAVITY], &mut q, &mut v, &mut p)?;
//! assert!(v[2].iter().chain(&p[2]).all(|x| x.abs() < 1e-12));
//! # Ok::<(), gfimu_core::Error>(())
//! ```

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::detail;
use crate::error::{Error, Result};

/// Standard gravity (m/s^2).
pub const STANDARD_GRAVITY: f64 = 9.80665;

fn finite3(v: &[f64; 3], argument: &'static str, row: usize) -> Result<()> {
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(Error::NotFinite {
                argument,
                detail: detail!("row {row}, component {i} = {x}"),
            });
        }
    }
    Ok(())
}

/// The unit quaternion for `q` (scalar first), which must have a finite, non-zero norm.
///
/// # Errors
/// [`Error::NotFinite`] / [`Error::OutOfRange`].
pub fn unit_quaternion(q: [f64; 4], argument: &'static str) -> Result<UnitQuaternion<f64>> {
    if q.iter().any(|x| !x.is_finite()) {
        return Err(Error::NotFinite {
            argument,
            detail: detail!("{q:?}"),
        });
    }
    // Scaled by the largest component first, so that a norm beyond f64::MAX (e.g. an entry of
    // 1e308) or below the subnormals still normalises.
    let big = q.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    if big == 0.0 {
        return Err(Error::OutOfRange {
            argument,
            requirement: "a quaternion with non-zero norm",
            value: 0.0,
        });
    }
    let qq = Quaternion::new(q[0] / big, q[1] / big, q[2] / big, q[3] / big);
    Ok(UnitQuaternion::from_quaternion(qq))
}

/// Integrate attitude, velocity and position over the samples `t` (s, strictly increasing),
/// from body rates `omega` (rad/s) and specific force `f` (m/s^2, body frame), starting from
/// `q0` (body -> NED, scalar first; normalised), `v0` (m/s) and `p0` (m) at `t[0]`, with gravity
/// `gravity` (m/s^2, NED). Row k of `q_out`, `v_out`, `p_out` is the state at `t[k]`.
///
/// # Errors
/// [`Error::ShapeMismatch`] for unequal lengths, [`Error::NotFinite`] for non-finite inputs,
/// [`Error::OutOfRange`] for times that do not increase or a zero `q0`.
#[allow(clippy::too_many_arguments)]
pub fn strapdown(
    t: &[f64],
    omega: &[[f64; 3]],
    f: &[[f64; 3]],
    q0: [f64; 4],
    v0: [f64; 3],
    p0: [f64; 3],
    gravity: [f64; 3],
    q_out: &mut [[f64; 4]],
    v_out: &mut [[f64; 3]],
    p_out: &mut [[f64; 3]],
) -> Result<()> {
    let n = t.len();
    for (len, argument) in [
        (omega.len(), "omega (one row per time)"),
        (f.len(), "f (one row per time)"),
        (q_out.len(), "q_out"),
        (v_out.len(), "v_out"),
        (p_out.len(), "p_out"),
    ] {
        if len != n {
            return Err(Error::ShapeMismatch {
                argument,
                expected: n,
                got: len,
            });
        }
    }
    finite3(&v0, "v0", 0)?;
    finite3(&p0, "p0", 0)?;
    finite3(&gravity, "gravity", 0)?;
    let mut q = unit_quaternion(q0, "q0")?;
    for k in 0..n {
        if !t[k].is_finite() {
            return Err(Error::NotFinite {
                argument: "t",
                detail: detail!("t[{k}] = {}", t[k]),
            });
        }
        if k > 0 && t[k] <= t[k - 1] {
            return Err(Error::OutOfRange {
                argument: "t (strictly increasing times)",
                requirement: "greater than the previous time",
                value: t[k],
            });
        }
        finite3(&omega[k], "omega", k)?;
        finite3(&f[k], "f", k)?;
    }
    if n == 0 {
        return Ok(());
    }
    let g = Vector3::from(gravity);
    let mut v = Vector3::from(v0);
    let mut p = Vector3::from(p0);
    let mut a_prev = q * Vector3::from(f[0]);
    let put = |k: usize,
               q: &UnitQuaternion<f64>,
               v: &Vector3<f64>,
               p: &Vector3<f64>,
               qo: &mut [[f64; 4]],
               vo: &mut [[f64; 3]],
               po: &mut [[f64; 3]]| {
        let c = q.quaternion();
        qo[k] = [c.w, c.i, c.j, c.k];
        vo[k] = [v.x, v.y, v.z];
        po[k] = [p.x, p.y, p.z];
    };
    put(0, &q, &v, &p, q_out, v_out, p_out);
    for k in 1..n {
        let dt = t[k] - t[k - 1];
        let theta = (Vector3::from(omega[k - 1]) + Vector3::from(omega[k])) * (0.5 * dt);
        q = UnitQuaternion::new_normalize(
            (q * UnitQuaternion::from_scaled_axis(theta)).into_inner(),
        );
        let a_now = q * Vector3::from(f[k]);
        let v_next = v + (a_prev + a_now) * (0.5 * dt) + g * dt;
        p += (v + v_next) * (0.5 * dt);
        v = v_next;
        a_prev = a_now;
        put(k, &q, &v, &p, q_out, v_out, p_out);
    }
    Ok(())
}

/// The rotation angle (rad, in [0, pi]) between two attitudes `a` and `b` (scalar first).
///
/// # Errors
/// As [`unit_quaternion`].
pub fn attitude_error(a: [f64; 4], b: [f64; 4]) -> Result<f64> {
    let (qa, qb) = (unit_quaternion(a, "a")?, unit_quaternion(b, "b")?);
    Ok(qa.angle_to(&qb))
}

/// [`attitude_error`] of each pair of `a` and `b` (scalar-first quaternions) into `out`.
///
/// # Errors
/// [`Error::ShapeMismatch`] for lengths that differ; as [`attitude_error`] (a non-finite
/// entry with its row).
pub fn attitude_errors(a: &[[f64; 4]], b: &[[f64; 4]], out: &mut [f64]) -> Result<()> {
    crate::error::check_rows(a.len(), &[("b", b.len(), 1), ("out", out.len(), 1)])?;
    for (i, ((x, y), o)) in a.iter().zip(b).zip(out.iter_mut()).enumerate() {
        *o = attitude_error(*x, *y).map_err(|e| e.at("row", i))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attitude_errors_are_the_angles_between_pairs() {
        let h = core::f64::consts::FRAC_1_SQRT_2;
        // Identity against itself, and against a quarter turn about z (angle pi/2).
        let a = [[1.0, 0.0, 0.0, 0.0]; 2];
        let b = [[1.0, 0.0, 0.0, 0.0], [h, 0.0, 0.0, h]];
        let mut out = [f64::NAN; 2];
        attitude_errors(&a, &b, &mut out).unwrap();
        assert!(out[0].abs() < 1e-15 && (out[1] - core::f64::consts::FRAC_PI_2).abs() < 1e-15);
        let bad = [[1.0, 0.0, 0.0, 0.0], [f64::NAN, 0.0, 0.0, 1.0]];
        let e = attitude_errors(&a, &bad, &mut out).unwrap_err();
        assert!(e.to_string().contains("row 1"), "{e}");
        let zero = [[1.0, 0.0, 0.0, 0.0], [0.0; 4]];
        let e = attitude_errors(&a, &zero, &mut out).unwrap_err();
        assert!(e.to_string().starts_with("b "), "{e}");
        assert!(attitude_errors(&a, &b[..1], &mut out).is_err());
    }

    #[test]
    fn constant_rate_is_exact() {
        // Spin about body z at w rad/s from identity: q(t) = [cos(wt/2), 0, 0, sin(wt/2)].
        let w = 3.0;
        let t: Vec<f64> = (0..101).map(|k| k as f64 * 0.01).collect();
        let omega = vec![[0.0, 0.0, w]; t.len()];
        let f = vec![[0.0; 3]; t.len()];
        let n = t.len();
        let (mut q, mut v, mut p) = (vec![[0.0; 4]; n], vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
        strapdown(
            &t,
            &omega,
            &f,
            [1.0, 0.0, 0.0, 0.0],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            &mut q,
            &mut v,
            &mut p,
        )
        .unwrap();
        for k in 0..n {
            let want = [(w * t[k] / 2.0).cos(), 0.0, 0.0, (w * t[k] / 2.0).sin()];
            for i in 0..4 {
                assert!(
                    (q[k][i] - want[i]).abs() < 1e-13,
                    "{k}: {:?} vs {want:?}",
                    q[k]
                );
            }
        }
    }

    #[test]
    fn rotating_thrust_draws_a_circle() {
        // Body thrust a along body x while yawing at w: a^n = a (cos wt, sin wt, 0),
        // v = (a/w)(sin wt, 1 - cos wt, 0), p = (a/w^2)(1 - cos wt, wt - sin wt, 0).
        let (a, w, dt) = (2.0, 1.5, 1e-3);
        let n = 2001;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        let omega = vec![[0.0, 0.0, w]; n];
        let f = vec![[a, 0.0, 0.0]; n];
        let (mut q, mut v, mut p) = (vec![[0.0; 4]; n], vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
        strapdown(
            &t,
            &omega,
            &f,
            [1.0, 0.0, 0.0, 0.0],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            &mut q,
            &mut v,
            &mut p,
        )
        .unwrap();
        let tt = t[n - 1];
        let vw = [a / w * (w * tt).sin(), a / w * (1.0 - (w * tt).cos())];
        let pw = [
            a / (w * w) * (1.0 - (w * tt).cos()),
            a / (w * w) * (w * tt - (w * tt).sin()),
        ];
        // Trapezoid: O(dt^2) global error.
        for i in 0..2 {
            assert!(
                (v[n - 1][i] - vw[i]).abs() < 1e-6,
                "v {:?} vs {vw:?}",
                v[n - 1]
            );
            assert!(
                (p[n - 1][i] - pw[i]).abs() < 1e-6,
                "p {:?} vs {pw:?}",
                p[n - 1]
            );
        }
    }

    #[test]
    fn bad_inputs_are_refused() {
        let (mut q, mut v, mut p) = ([[0.0; 4]; 2], [[0.0; 3]; 2], [[0.0; 3]; 2]);
        let om = [[0.0; 3]; 2];
        let f = [[0.0; 3]; 2];
        let g = [0.0, 0.0, STANDARD_GRAVITY];
        assert!(
            strapdown(
                &[0.0, 0.0],
                &om,
                &f,
                [1.0, 0.0, 0.0, 0.0],
                [0.0; 3],
                [0.0; 3],
                g,
                &mut q,
                &mut v,
                &mut p
            )
            .is_err()
        );
        assert!(
            strapdown(
                &[0.0, 1.0],
                &om,
                &f,
                [0.0; 4],
                [0.0; 3],
                [0.0; 3],
                g,
                &mut q,
                &mut v,
                &mut p
            )
            .is_err()
        );
        assert!(
            strapdown(
                &[0.0, 1.0],
                &[[f64::NAN; 3]; 2],
                &f,
                [1.0, 0.0, 0.0, 0.0],
                [0.0; 3],
                [0.0; 3],
                g,
                &mut q,
                &mut v,
                &mut p
            )
            .is_err()
        );
        assert!(
            strapdown(
                &[0.0, 1.0],
                &om[..1],
                &f,
                [1.0, 0.0, 0.0, 0.0],
                [0.0; 3],
                [0.0; 3],
                g,
                &mut q,
                &mut v,
                &mut p
            )
            .is_err()
        );
    }

    #[test]
    fn huge_and_tiny_quaternions_normalise() {
        let h = 2f64.sqrt().recip();
        for (q, want) in [
            ([1.0, 0.0, 1e308, 0.0], [0.0, 0.0, 1.0, 0.0]),
            ([1e308, 0.0, 1e308, 0.0], [h, 0.0, h, 0.0]),
            ([5e-324, 0.0, 0.0, 5e-324], [h, 0.0, 0.0, h]),
        ] {
            let u = unit_quaternion(q, "q0").unwrap();
            let c = u.quaternion();
            for (got, w) in [c.w, c.i, c.j, c.k].iter().zip(want) {
                assert!((got - w).abs() < 1e-15, "{q:?}: {c:?}");
            }
        }
        assert!(unit_quaternion([0.0; 4], "q0").is_err());
        assert!(unit_quaternion([f64::NAN, 0.0, 0.0, 1.0], "q0").is_err());
    }
}
