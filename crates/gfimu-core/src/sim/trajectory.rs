//! Trajectories: the exact body-frame motion at any time.
//!
//! A trajectory gives, at time `t` (s), the angular rate `w` (rad/s), the angular acceleration
//! `wdot` (rad/s^2, analytic, never a finite difference) and the specific force `f` at the
//! origin (m/s^2), all in the body frame: exactly the inputs of the measurement model (Eq. 2).
//!
//! Frames: the navigation frame n is treated as inertial (Earth rate ignored) with z pointing
//! down (NED), so gravity is `g_n = (0, 0, +g)` and a body at rest senses `f = -g e_z`
//! (`f = a - g`). The attitude `C_nb(t)` maps body to navigation coordinates; a nav-fixed
//! vector `v_n` is seen in the body as `C_nb^T v_n`, whose rate of change is `-w x v_b`.

use alloc::vec::Vec;
use core::f64::consts::PI;

use crate::detail;
use crate::error::{Error, Result};
use crate::model::{self, N_VARIABLES};

use super::fmath::{cos, sin, sin_cos, sqrt};

/// Standard gravity (m/s^2), the default magnitude of the reaction to gravity.
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// The body-frame motion at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Angular rate `w` (rad/s).
    pub omega: [f64; 3],
    /// Angular acceleration `wdot` (rad/s^2).
    pub omega_dot: [f64; 3],
    /// Specific force at the origin `f` (m/s^2).
    pub f: [f64; 3],
}

impl Motion {
    /// The 12 variables of the measurement model (in the order of Eq. 73).
    pub fn variables(&self) -> [f64; N_VARIABLES] {
        model::variables(&self.omega, &self.omega_dot, &self.f)
    }

    const NAN: Motion = Motion {
        omega: [f64::NAN; 3],
        omega_dot: [f64::NAN; 3],
        f: [f64::NAN; 3],
    };
}

/// One Euler angle as a function of time: `a(t) = offset + rate t + amplitude sin(2 pi frequency t + phase)`
/// (rad, rad/s, rad, Hz, rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AngleProfile {
    /// Value at t = 0 without the sinusoid (rad).
    pub offset: f64,
    /// Constant rate (rad/s).
    pub rate: f64,
    /// Amplitude of the sinusoid (rad).
    pub amplitude: f64,
    /// Frequency of the sinusoid (Hz).
    pub frequency: f64,
    /// Phase of the sinusoid (rad).
    pub phase: f64,
}

impl AngleProfile {
    /// The angle and its first and second time derivatives at `t`.
    #[inline]
    pub fn eval(&self, t: f64) -> [f64; 3] {
        if self.amplitude == 0.0 {
            return [self.offset + self.rate * t, self.rate, 0.0];
        }
        let w = 2.0 * PI * self.frequency;
        let (s, c) = sin_cos(w * t + self.phase);
        [
            self.offset + self.rate * t + self.amplitude * s,
            self.rate + self.amplitude * w * c,
            -self.amplitude * w * w * s,
        ]
    }

    fn values(&self) -> [f64; 5] {
        [
            self.offset,
            self.rate,
            self.amplitude,
            self.frequency,
            self.phase,
        ]
    }
}

/// Motion given as samples at increasing times, linearly interpolated in between.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledMotion {
    t: Vec<f64>,
    omega: Vec<[f64; 3]>,
    omega_dot: Vec<[f64; 3]>,
    f: Vec<[f64; 3]>,
}

impl SampledMotion {
    /// Motion from samples: times `t` (s, strictly increasing) and, at each, `omega` (rad/s),
    /// `omega_dot` (rad/s^2) and `f` (m/s^2).
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for arrays of unequal length, [`Error::InvalidGeometry`] for no
    /// samples or times that do not increase, [`Error::NotFinite`] for NaN/inf values.
    pub fn new(
        t: Vec<f64>,
        omega: Vec<[f64; 3]>,
        omega_dot: Vec<[f64; 3]>,
        f: Vec<[f64; 3]>,
    ) -> Result<Self> {
        for (name, len) in [
            ("omega (one row per time in t)", omega.len()),
            ("omega_dot (one row per time in t)", omega_dot.len()),
            ("f (one row per time in t)", f.len()),
        ] {
            if len != t.len() {
                return Err(Error::ShapeMismatch {
                    argument: name,
                    expected: t.len(),
                    got: len,
                });
            }
        }
        if t.is_empty() {
            return Err(Error::InvalidGeometry {
                argument: "t",
                reason: "a sampled trajectory needs at least one sample".into(),
            });
        }
        if let Some(i) = t.iter().position(|v| !v.is_finite()) {
            return Err(Error::NotFinite {
                argument: "t",
                detail: detail!("sample {i}: {}", t[i]),
            });
        }
        if let Some(i) = (1..t.len()).find(|&i| t[i] <= t[i - 1]) {
            return Err(Error::InvalidGeometry {
                argument: "t",
                reason: detail!(
                    "times must increase strictly; t[{i}] = {} after t[{}] = {}",
                    crate::error::G(t[i]),
                    i - 1,
                    crate::error::G(t[i - 1])
                ),
            });
        }
        for (name, rows) in [("omega", &omega), ("omega_dot", &omega_dot), ("f", &f)] {
            if let Some(i) = rows.iter().position(|r| r.iter().any(|v| !v.is_finite())) {
                return Err(Error::NotFinite {
                    argument: name,
                    detail: detail!("sample {i}: {:?}", rows[i]),
                });
            }
        }
        Ok(SampledMotion {
            t,
            omega,
            omega_dot,
            f,
        })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Always false (a sampled motion has at least one sample).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// First and last sample time (s).
    pub fn span(&self) -> (f64, f64) {
        (self.t[0], self.t[self.t.len() - 1])
    }

    /// Slack (s) allowed beyond the ends, for sample times computed in floating point.
    fn slack(&self) -> f64 {
        let (a, b) = self.span();
        1e-9 * (b - a).abs().max(a.abs()).max(b.abs()).max(1.0)
    }

    /// Motion at `t`, interpolated from the sample interval `hint` onwards (returns the interval
    /// used, so that monotone evaluation is linear in the number of samples). NaN outside the span.
    pub(crate) fn eval_from(&self, t: f64, hint: usize) -> (Motion, usize) {
        let (a, b) = self.span();
        let slack = self.slack();
        if !(t >= a - slack && t <= b + slack) {
            return (Motion::NAN, hint);
        }
        let last = self.t.len() - 1;
        if last == 0 {
            return (self.at(0), 0);
        }
        let mut i = hint.min(last - 1);
        if self.t[i] > t {
            // Going backwards: binary search.
            i = self
                .t
                .partition_point(|&ti| ti <= t)
                .saturating_sub(1)
                .min(last - 1);
        }
        while i + 1 < last && self.t[i + 1] <= t {
            i += 1;
        }
        let (t0, t1) = (self.t[i], self.t[i + 1]);
        let u = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let lerp = |p: &[f64; 3], q: &[f64; 3]| core::array::from_fn(|j| p[j] + u * (q[j] - p[j]));
        (
            Motion {
                omega: lerp(&self.omega[i], &self.omega[i + 1]),
                omega_dot: lerp(&self.omega_dot[i], &self.omega_dot[i + 1]),
                f: lerp(&self.f[i], &self.f[i + 1]),
            },
            i,
        )
    }

    fn at(&self, i: usize) -> Motion {
        Motion {
            omega: self.omega[i],
            omega_dot: self.omega_dot[i],
            f: self.f[i],
        }
    }
}

/// A rigid-body motion with exact body-frame `w`, `wdot` and `f` at any time.
///
/// ```
/// use gfimu_core::sim::Trajectory;
/// let cone = Trajectory::coning(2.0 * std::f64::consts::PI, 0.1, 9.80665).unwrap();
/// let m = cone.motion(0.25);
/// // Classical coning: the rate along the cone axis is constant, -Omega (1 - cos beta).
/// assert!((m.omega[2] + 2.0 * std::f64::consts::PI * (1.0 - 0.1f64.cos())).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory {
    /// At rest: `w = wdot = 0`, `f` constant (body frame).
    Stationary {
        /// Specific force (m/s^2); `(0, 0, -g)` is a body level in NED, z down.
        f: [f64; 3],
    },
    /// Constant rate `rate` (rad/s) about the fixed unit `axis` through the origin, origin at
    /// rest (a rate table): `w = rate axis`, `wdot = 0`, `f(t) = R(axis, -rate t) f0`.
    Spin {
        /// Rate (rad/s).
        rate: f64,
        /// Unit axis (body frame).
        axis: [f64; 3],
        /// Specific force at t = 0 (m/s^2), fixed in the navigation frame.
        f0: [f64; 3],
    },
    /// Classical coning (Savage): attitude quaternion `q(t) = [cos(b/2), sin(b/2) cos(W t),
    /// sin(b/2) sin(W t), 0]`, so the body z axis traces a cone of half-angle `b` about the
    /// vertical at `W` rad/s: `w = W [-sin b sin Wt, sin b cos Wt, -(1 - cos b)]`,
    /// `wdot = W^2 [-sin b cos Wt, -sin b sin Wt, 0]`; origin at rest, `f = C_nb^T (0, 0, -g)`.
    Coning {
        /// Cone rate `W` (rad/s).
        rate: f64,
        /// Cone half-angle `b` (rad).
        half_angle: f64,
        /// Gravity magnitude `g` (m/s^2).
        gravity: f64,
    },
    /// Euler angles (z-y-x: yaw, then pitch, then roll; `C_nb = Rz(yaw) Ry(pitch) Rx(roll)`),
    /// each an [`AngleProfile`]; `f = f_body + C_nb^T (0, 0, -gravity)`.
    Euler {
        /// Roll `phi` about body x.
        roll: AngleProfile,
        /// Pitch `theta`.
        pitch: AngleProfile,
        /// Yaw `psi`.
        yaw: AngleProfile,
        /// Body-frame part of the specific force (m/s^2), e.g. aerodynamic drag.
        f_body: [f64; 3],
        /// Magnitude of the sensed reaction to gravity (m/s^2; 0 in free flight).
        gravity: f64,
    },
    /// User samples, linearly interpolated (exact at the sample times).
    Sampled(SampledMotion),
}

fn check_finite(argument: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::NotFinite {
            argument,
            detail: detail!("component {i}: {}", values[i]),
        }),
    }
}

impl Trajectory {
    /// At rest with specific force `f` (m/s^2).
    ///
    /// # Errors
    /// [`Error::NotFinite`] for NaN/inf components.
    pub fn stationary(f: [f64; 3]) -> Result<Self> {
        check_finite("f", &f)?;
        Ok(Trajectory::Stationary { f })
    }

    /// Constant `rate` (rad/s) about `axis` (normalised) with specific force `f0` at t = 0.
    ///
    /// # Errors
    /// [`Error::NotFinite`] for NaN/inf, [`Error::InvalidGeometry`] for a zero axis.
    pub fn spin(rate: f64, axis: [f64; 3], f0: [f64; 3]) -> Result<Self> {
        check_finite("rate", &[rate])?;
        check_finite("axis", &axis)?;
        check_finite("f", &f0)?;
        let n = sqrt(axis.iter().map(|v| v * v).sum());
        if n <= 1e-9 || !n.is_finite() {
            return Err(Error::InvalidGeometry {
                argument: "axis",
                reason: detail!("the spin axis needs a non-zero length, got {axis:?}"),
            });
        }
        Ok(Trajectory::Spin {
            rate,
            axis: axis.map(|v| v / n),
            f0,
        })
    }

    /// Classical coning at `rate` (rad/s) with half-angle `half_angle` (rad) under `gravity`.
    ///
    /// # Errors
    /// [`Error::NotFinite`] for NaN/inf, [`Error::OutOfRange`] for a negative gravity.
    pub fn coning(rate: f64, half_angle: f64, gravity: f64) -> Result<Self> {
        check_finite("rate", &[rate])?;
        check_finite("half_angle", &[half_angle])?;
        check_gravity(gravity)?;
        Ok(Trajectory::Coning {
            rate,
            half_angle,
            gravity,
        })
    }

    /// Euler-angle motion (see [`Trajectory::Euler`]).
    ///
    /// # Errors
    /// [`Error::NotFinite`] for NaN/inf, [`Error::OutOfRange`] for a negative gravity.
    pub fn euler(
        roll: AngleProfile,
        pitch: AngleProfile,
        yaw: AngleProfile,
        f_body: [f64; 3],
        gravity: f64,
    ) -> Result<Self> {
        check_finite("roll", &roll.values())?;
        check_finite("pitch", &pitch.values())?;
        check_finite("yaw", &yaw.values())?;
        check_finite("f", &f_body)?;
        check_gravity(gravity)?;
        Ok(Trajectory::Euler {
            roll,
            pitch,
            yaw,
            f_body,
            gravity,
        })
    }

    /// Time of the first sample the trajectory defines (0 for analytic ones).
    pub fn start_time(&self) -> f64 {
        match self {
            Trajectory::Sampled(s) => s.span().0,
            _ => 0.0,
        }
    }

    /// Last time the trajectory defines (`inf` for analytic ones).
    pub fn end_time(&self) -> f64 {
        match self {
            Trajectory::Sampled(s) => s.span().1 + s.slack(),
            _ => f64::INFINITY,
        }
    }

    /// The motion at time `t` (s). Sampled trajectories give NaN outside their span.
    pub fn motion(&self, t: f64) -> Motion {
        self.motion_from(t, 0).0
    }

    /// [`Trajectory::motion`] at every time of `t` (s) into `out`, one sweep that carries the
    /// search position of sampled motion from time to time (fastest for increasing times).
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] unless `out` has one entry per time.
    pub fn motions(&self, t: &[f64], out: &mut [Motion]) -> Result<()> {
        crate::error::check_rows(t.len(), &[("out (one motion per time)", out.len(), 1)])?;
        let mut hint = 0;
        for (o, &ti) in out.iter_mut().zip(t) {
            (*o, hint) = self.motion_from(ti, hint);
        }
        Ok(())
    }

    /// [`Trajectory::motion`] with a search hint for sampled motion (monotone sweeps).
    #[inline]
    pub(crate) fn motion_from(&self, t: f64, hint: usize) -> (Motion, usize) {
        let m = match self {
            Trajectory::Stationary { f } => Motion {
                omega: [0.0; 3],
                omega_dot: [0.0; 3],
                f: *f,
            },
            Trajectory::Spin { rate, axis, f0 } => Motion {
                omega: axis.map(|a| rate * a),
                omega_dot: [0.0; 3],
                f: rotate(axis, -rate * t, f0),
            },
            Trajectory::Coning {
                rate,
                half_angle,
                gravity,
            } => coning_motion(*rate, sin_cos(*half_angle), *gravity, t),
            Trajectory::Euler {
                roll,
                pitch,
                yaw,
                f_body,
                gravity,
            } => euler_motion(roll, pitch, yaw, f_body, *gravity, t),
            Trajectory::Sampled(s) => return s.eval_from(t, hint),
        };
        (m, hint)
    }

    /// Attitude `C_nb(t)` (body to navigation, row-major) of an analytic trajectory; `None` for
    /// sampled motion. Stationary and spin attitudes are relative to the body at t = 0.
    pub fn attitude(&self, t: f64) -> Option<[[f64; 3]; 3]> {
        match self {
            Trajectory::Stationary { .. } => {
                Some([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
            }
            Trajectory::Spin { rate, axis, .. } => {
                let e = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
                // Columns of C_nb are the body axes rotated by R(axis, rate t).
                let cols = e.map(|v| rotate(axis, rate * t, &v));
                Some(core::array::from_fn(|i| {
                    core::array::from_fn(|j| cols[j][i])
                }))
            }
            Trajectory::Coning {
                rate, half_angle, ..
            } => {
                let (c, s) = (cos(half_angle / 2.0), sin(half_angle / 2.0));
                Some(quaternion_to_dcm([
                    c,
                    s * cos(rate * t),
                    s * sin(rate * t),
                    0.0,
                ]))
            }
            Trajectory::Euler {
                roll, pitch, yaw, ..
            } => {
                let (p, th, ps) = (roll.eval(t)[0], pitch.eval(t)[0], yaw.eval(t)[0]);
                let (sp, cp, st, ct, ss, cs) = (sin(p), cos(p), sin(th), cos(th), sin(ps), cos(ps));
                Some([
                    [ct * cs, sp * st * cs - cp * ss, cp * st * cs + sp * ss],
                    [ct * ss, sp * st * ss + cp * cs, cp * st * ss - sp * cs],
                    [-st, sp * ct, cp * ct],
                ])
            }
            Trajectory::Sampled(_) => None,
        }
    }
}

fn check_gravity(gravity: f64) -> Result<()> {
    if gravity.is_finite() && gravity >= 0.0 {
        Ok(())
    } else {
        Err(Error::OutOfRange {
            argument: "gravity",
            requirement: "non-negative and finite (m/s^2)",
            value: gravity,
        })
    }
}

/// `v` rotated by `angle` (rad) about the unit `axis` (Rodrigues).
#[inline]
pub(crate) fn rotate(axis: &[f64; 3], angle: f64, v: &[f64; 3]) -> [f64; 3] {
    let (s, c) = (sin(angle), cos(angle));
    let [a, b, d] = *axis;
    let dot = a * v[0] + b * v[1] + d * v[2];
    let cross = [
        b * v[2] - d * v[1],
        d * v[0] - a * v[2],
        a * v[1] - b * v[0],
    ];
    core::array::from_fn(|i| v[i] * c + cross[i] * s + axis[i] * dot * (1.0 - c))
}

/// Direction cosine matrix (body to navigation) of a unit quaternion `[w, x, y, z]`.
fn quaternion_to_dcm(q: [f64; 4]) -> [[f64; 3]; 3] {
    let [w, x, y, z] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Classical coning at `t` with `(sin b, cos b)` of the half-angle precomputed.
#[inline]
fn coning_motion(rate: f64, (sb, cb): (f64, f64), gravity: f64, t: f64) -> Motion {
    let (s, c) = sin_cos(rate * t);
    Motion {
        omega: [-rate * sb * s, rate * sb * c, -rate * (1.0 - cb)],
        omega_dot: [-rate * rate * sb * c, -rate * rate * sb * s, 0.0],
        f: [gravity * sb * s, -gravity * sb * c, -gravity * cb],
    }
}

/// Evaluates a trajectory at increasing times with its constants computed once.
pub(crate) struct Evaluator<'a> {
    traj: &'a Trajectory,
    half_angle: (f64, f64),
    hint: usize,
}

impl<'a> Evaluator<'a> {
    pub(crate) fn new(traj: &'a Trajectory) -> Self {
        let half_angle = match traj {
            Trajectory::Coning { half_angle, .. } => sin_cos(*half_angle),
            _ => (0.0, 1.0),
        };
        Evaluator {
            traj,
            half_angle,
            hint: 0,
        }
    }

    #[inline]
    pub(crate) fn motion(&mut self, t: f64) -> Motion {
        match self.traj {
            Trajectory::Coning { rate, gravity, .. } => {
                coning_motion(*rate, self.half_angle, *gravity, t)
            }
            other => {
                let (m, hint) = other.motion_from(t, self.hint);
                self.hint = hint;
                m
            }
        }
    }
}

/// Body rate and its derivative from z-y-x Euler angles, and the specific force.
#[inline]
fn euler_motion(
    roll: &AngleProfile,
    pitch: &AngleProfile,
    yaw: &AngleProfile,
    f_body: &[f64; 3],
    gravity: f64,
    t: f64,
) -> Motion {
    let [p, pd, pdd] = roll.eval(t);
    let [th, thd, thdd] = pitch.eval(t);
    let [_, psd, psdd] = yaw.eval(t);
    let ((sp, cp), (st, ct)) = (sin_cos(p), sin_cos(th));
    // w = [phi' - psi' s_th, th' c_phi + psi' c_th s_phi, psi' c_th c_phi - th' s_phi]
    let omega = [
        pd - psd * st,
        thd * cp + psd * ct * sp,
        psd * ct * cp - thd * sp,
    ];
    let omega_dot = [
        pdd - psdd * st - psd * thd * ct,
        thdd * cp - thd * pd * sp + psdd * ct * sp - psd * thd * st * sp + psd * pd * ct * cp,
        psdd * ct * cp - psd * thd * st * cp - psd * pd * ct * sp - thdd * sp - thd * pd * cp,
    ];
    // C_nb^T (0, 0, -g) = -g * (third row of C_nb) = g [s_th, -c_th s_phi, -c_th c_phi].
    let f = [
        f_body[0] + gravity * st,
        f_body[1] - gravity * ct * sp,
        f_body[2] - gravity * ct * cp,
    ];
    Motion {
        omega,
        omega_dot,
        f,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    fn analytic() -> Vec<Trajectory> {
        let prof = |offset, rate, amplitude, frequency, phase| AngleProfile {
            offset,
            rate,
            amplitude,
            frequency,
            phase,
        };
        vec![
            Trajectory::stationary([0.1, -0.2, -9.8]).unwrap(),
            Trajectory::spin(7.0, [1.0, 2.0, -0.5], [0.3, 0.0, -9.80665]).unwrap(),
            Trajectory::coning(3.0, 0.2, 9.80665).unwrap(),
            Trajectory::euler(
                prof(0.1, 40.0, 0.05, 3.0, 0.2),
                prof(0.2, -0.1, 0.3, 0.7, 1.0),
                prof(-0.4, 0.05, 0.2, 0.5, -0.3),
                [-20.0, 0.5, 0.1],
                9.80665,
            )
            .unwrap(),
        ]
    }

    fn mat(c: [[f64; 3]; 3]) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| c[i][j])
    }

    #[test]
    fn omega_dot_is_the_derivative_of_omega() {
        let h = 1e-5;
        for traj in analytic() {
            for t in [0.0, 0.37, 1.9, 12.3] {
                let (a, b, m) = (traj.motion(t - h), traj.motion(t + h), traj.motion(t));
                for i in 0..3 {
                    let fd = (b.omega[i] - a.omega[i]) / (2.0 * h);
                    let tol = 1e-6 * (1.0 + m.omega_dot[i].abs() + m.omega[i].abs().powi(2));
                    assert!(
                        (fd - m.omega_dot[i]).abs() < tol,
                        "{traj:?} t={t} axis {i}: {fd} vs {}",
                        m.omega_dot[i]
                    );
                }
            }
        }
    }

    #[test]
    fn omega_is_the_body_rate_of_the_attitude() {
        // dC_nb/dt = C_nb [w x], checked by central differences of the attitude alone.
        let h = 1e-6;
        for traj in analytic() {
            for t in [0.0, 0.8, 5.5] {
                let c = mat(traj.attitude(t).unwrap());
                assert!((c.transpose() * c - Matrix3::identity()).amax() < 1e-12);
                let dc = (mat(traj.attitude(t + h).unwrap()) - mat(traj.attitude(t - h).unwrap()))
                    / (2.0 * h);
                let w = Vector3::from(traj.motion(t).omega);
                let want = c * w.cross_matrix();
                assert!(
                    (dc - want).amax() < 1e-6 * (1.0 + w.norm()),
                    "{traj:?} t={t}\n{dc}\n{want}"
                );
            }
        }
    }

    #[test]
    fn specific_force_is_gravity_reaction_seen_in_the_body() {
        let g = Vector3::new(0.0, 0.0, -9.80665);
        for traj in analytic() {
            for t in [0.0, 0.8, 5.5] {
                let c = mat(traj.attitude(t).unwrap());
                let f = Vector3::from(traj.motion(t).f);
                let want = match &traj {
                    Trajectory::Stationary { f } => Vector3::from(*f),
                    Trajectory::Spin { f0, .. } => c.transpose() * Vector3::from(*f0),
                    Trajectory::Euler { f_body, .. } => Vector3::from(*f_body) + c.transpose() * g,
                    _ => c.transpose() * g,
                };
                assert!((f - want).amax() < 1e-12, "{traj:?} t={t}: {f} vs {want}");
            }
        }
    }

    #[test]
    fn sampled_motion_interpolates_and_validates() {
        let s = SampledMotion::new(
            vec![0.0, 1.0, 3.0],
            vec![[0.0; 3], [1.0, 2.0, 3.0], [3.0, 2.0, 1.0]],
            vec![[1.0; 3]; 3],
            vec![[0.0, 0.0, -9.8]; 3],
        )
        .unwrap();
        let traj = Trajectory::Sampled(s.clone());
        assert_eq!(traj.motion(1.0).omega, [1.0, 2.0, 3.0]);
        assert_eq!(traj.motion(2.0).omega, [2.0, 2.0, 2.0]);
        assert_eq!(traj.motion(0.5).omega, [0.5, 1.0, 1.5]);
        assert!(traj.motion(3.5).omega[0].is_nan() && traj.motion(-0.1).f[2].is_nan());
        // Monotone sweeps and backward jumps agree with fresh evaluation.
        let (m, hint) = s.eval_from(2.5, 0);
        assert_eq!((m.omega, hint), ([2.5, 2.0, 1.5], 1));
        assert_eq!(s.eval_from(0.25, hint).0.omega, [0.25, 0.5, 0.75]);
        // A sweep over times in any order: the linear interpolation of the samples.
        let times = [0.5, 2.0, 0.25, 3.0, 1.0];
        let mut out = [Motion::default(); 5];
        traj.motions(&times, &mut out).unwrap();
        let want = [
            [0.5, 1.0, 1.5],
            [2.0; 3],
            [0.25, 0.5, 0.75],
            [3.0, 2.0, 1.0],
            [1.0, 2.0, 3.0],
        ];
        for (o, w) in out.iter().zip(want) {
            assert_eq!(o.omega, w);
        }
        assert!(traj.motions(&times, &mut out[..4]).is_err());
        assert!(matches!(
            SampledMotion::new(
                vec![0.0, 1.0],
                vec![[0.0; 3]],
                vec![[0.0; 3]; 2],
                vec![[0.0; 3]; 2]
            ),
            Err(Error::ShapeMismatch { .. })
        ));
        assert!(
            SampledMotion::new(
                vec![0.0, 0.0],
                vec![[0.0; 3]; 2],
                vec![[0.0; 3]; 2],
                vec![[0.0; 3]; 2]
            )
            .is_err()
        );
        assert!(
            SampledMotion::new(
                vec![0.0],
                vec![[f64::NAN; 3]],
                vec![[0.0; 3]],
                vec![[0.0; 3]]
            )
            .is_err()
        );
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(Trajectory::spin(1.0, [0.0; 3], [0.0; 3]).is_err());
        assert!(Trajectory::stationary([f64::NAN, 0.0, 0.0]).is_err());
        assert!(Trajectory::coning(1.0, 0.1, -1.0).is_err());
    }
}
