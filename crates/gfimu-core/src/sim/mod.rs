//! Simulation of an accelerometer array (and optional gyros) on a trajectory.
//!
//! [`simulate`] runs the whole sample loop: at `t_i = t_0 + i / fs` it evaluates the exact
//! motion ([`Trajectory`]), the 12 variables `x(t_i)` (the truth), and each accelerometer's output
//! `y_k = h'_k . x` through its error model ([`AccelErrors`], see [`noise`] for the equations),
//! where `h'_k` is the row of H for the sensor's *actual* (misaligned, displaced) geometry:
//! exactly Eq. (2) for that geometry. Noise comes from per-sensor, per-source seeded streams, so a
//! seed reproduces a run bit for bit. The loop writes into caller-provided buffers and allocates
//! only the per-sensor set-up.
//!
//! ```
//! use gfimu_core::layout::{GyroAxes, Sensor};
//! use gfimu_core::sim::{AccelErrors, SimConfig, SimOutput, Trajectory, simulate};
//! let sensors = [Sensor::new([0.0; 3], [0.0, 0.0, 1.0])?, Sensor::new([0.1, 0.0, 0.0], [-1.0, 0.0, 0.0])?];
//! let traj = Trajectory::spin(10.0, [0.0, 0.0, 1.0], [0.0, 0.0, -9.80665])?;
//! let n = 4;
//! let (mut t, mut y, mut x, mut w) = (vec![0.0; n], vec![0.0; 2 * n], vec![0.0; 12 * n], vec![0.0; 3 * n]);
//! let cfg = SimConfig { fs: 100.0, n_samples: n, seed: 1, accel: None, gyro_axes: GyroAxes::NONE, gyro: Default::default() };
//! simulate(&sensors, &traj, &cfg, SimOutput { t: &mut t, y: &mut y, truth: &mut x, omega: &mut w, gyro: None })?;
//! // The radial sensor at 0.1 m sees the centripetal acceleration l w^2 = 10 m/s^2.
//! assert!((y[1] - 10.0).abs() < 1e-12 && (y[0] + 9.80665).abs() < 1e-12);
//! # Ok::<(), gfimu_core::Error>(())
//! ```

mod fmath;
pub mod noise;
pub mod trajectory;

use alloc::vec::Vec;

use rand_xoshiro::Xoshiro256PlusPlus;

use crate::detail;
use crate::error::{Error, Result};
use crate::interrupt::{self, KeepGoing};
use crate::layout::{GyroAxes, Sensor};
use crate::model::{N_VARIABLES, h_row};

pub use noise::{AccelErrors, GyroErrors};
pub use trajectory::{AngleProfile, Motion, SampledMotion, Trajectory};

use noise::{Family, Source, normal, stream};

/// What to simulate besides the layout and the trajectory.
#[derive(Debug, Clone)]
pub struct SimConfig<'a> {
    /// Sampling rate (Hz), positive and finite.
    pub fs: f64,
    /// Number of samples (at least 1).
    pub n_samples: usize,
    /// Run seed: the same seed gives the same samples.
    pub seed: u64,
    /// Error model of each accelerometer (one per sensor); `None` for exact outputs.
    pub accel: Option<&'a [AccelErrors]>,
    /// Axes with a gyroscope (GR-IMU).
    pub gyro_axes: GyroAxes,
    /// Error model of the gyro on each axis (used for the axes in `gyro_axes`).
    pub gyro: [GyroErrors; 3],
}

/// Caller-provided output buffers, row-major, one row per sample.
#[derive(Debug)]
pub struct SimOutput<'a> {
    /// Sample times (s), `n`.
    pub t: &'a mut [f64],
    /// Accelerometer outputs (m/s^2), `n * N`.
    pub y: &'a mut [f64],
    /// The 12 true variables (in the order of Eq. 73), `n * 12`.
    pub truth: &'a mut [f64],
    /// True angular rate (rad/s), `n * 3`.
    pub omega: &'a mut [f64],
    /// Gyro outputs (rad/s), `n * 3`, NaN on axes without a gyro; `None` to skip.
    pub gyro: Option<&'a mut [f64]>,
}

/// The per-run constants a simulation drew (the "truth" of the sensor errors).
#[derive(Debug, Clone, PartialEq)]
pub struct Realization {
    /// Actual sensor positions (m): nominal plus position error.
    pub positions: Vec<[f64; 3]>,
    /// Actual unit sensing directions: nominal rotated by the misalignment.
    pub directions: Vec<[f64; 3]>,
    /// Constant bias of each accelerometer (m/s^2): fixed plus drawn.
    pub bias: Vec<f64>,
    /// Scale-factor error of each accelerometer: fixed plus drawn.
    pub scale_factor: Vec<f64>,
    /// White-noise sd per sample of each accelerometer (m/s^2): `vrw * sqrt(fs)`.
    pub white_sd: Vec<f64>,
    /// Constant bias of each gyro axis (rad/s); 0 on axes without a gyro.
    pub gyro_bias: [f64; 3],
}

/// One accelerometer's state during the sample loop.
struct Channel {
    h: [f64; N_VARIABLES],
    gain: f64,
    bias: f64,
    white_sd: f64,
    white: Option<Xoshiro256PlusPlus>,
    gm: f64,
    gm_phi: f64,
    gm_q: f64,
    gm_rng: Option<Xoshiro256PlusPlus>,
    quantization: f64,
    inv_quantization: f64,
    range: f64,
}

/// `|y / quantization|` from which a quantisation step is below the float resolution of `y`.
const QUANTIZATION_MAX_STEPS: f64 = 4_503_599_627_370_496.0; // 2^52

impl Channel {
    #[inline]
    fn output(&mut self, x: &[f64; N_VARIABLES]) -> f64 {
        let mut clean = 0.0;
        for (h, v) in self.h.iter().zip(x) {
            clean += h * v;
        }
        let mut y = self.gain * clean + self.bias;
        if let Some(rng) = self.white.as_mut() {
            y += self.white_sd * normal(rng);
        }
        if let Some(rng) = self.gm_rng.as_mut() {
            y += self.gm;
            self.gm = self.gm_phi * self.gm + self.gm_q * normal(rng);
        }
        y = y.clamp(-self.range, self.range);
        if self.quantization > 0.0 {
            // Multiplying by the reciprocal (a division here cost 13 % of the whole loop) can move
            // a value within an ulp of a rounding boundary to the other code: immaterial.
            let steps = y * self.inv_quantization;
            // A step finer than the resolution of y itself (|y / q| >= 2^52, or 1/q overflowing
            // for a subnormal q) leaves y as it is: rounding it would give inf or NaN.
            if steps.abs() < QUANTIZATION_MAX_STEPS {
                y = self.quantization * fmath::round(steps);
            }
        }
        y
    }
}

/// Two unit vectors completing `d` (unit) to an orthonormal basis.
fn perpendicular_basis(d: &[f64; 3]) -> ([f64; 3], [f64; 3]) {
    let cross = |a: &[f64; 3], b: &[f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    // The coordinate axis least aligned with d.
    let i = (0..3)
        .min_by(|&a, &b| d[a].abs().total_cmp(&d[b].abs()))
        .unwrap_or(0);
    let mut a = [0.0; 3];
    a[i] = 1.0;
    let e1 = cross(d, &a);
    let n = fmath::sqrt(e1.iter().map(|v| v * v).sum());
    let e1 = e1.map(|v| v / n);
    (e1, cross(d, &e1))
}

/// `v` rotated by the rotation vector `m` (rad).
fn rotate_by_vector(m: &[f64; 3], v: &[f64; 3]) -> [f64; 3] {
    let angle = fmath::sqrt(m.iter().map(|c| c * c).sum());
    if angle == 0.0 {
        return *v;
    }
    trajectory::rotate(&m.map(|c| c / angle), angle, v)
}

fn check_len(argument: &'static str, got: usize, expected: Option<usize>) -> Result<()> {
    match expected {
        Some(e) if e == got => Ok(()),
        Some(e) => Err(Error::ShapeMismatch {
            argument,
            expected: e,
            got,
        }),
        None => Err(Error::InvalidGeometry {
            argument,
            reason: "the requested number of samples does not fit in memory".into(),
        }),
    }
}

/// Simulate `cfg.n_samples` samples of `sensors` on `trajectory` into `out`.
///
/// # Errors
/// [`Error::OutOfRange`] for a bad `fs`, zero samples or a bad error parameter;
/// [`Error::ShapeMismatch`] for buffers or error lists of the wrong length;
/// [`Error::InvalidGeometry`] when a sampled trajectory does not cover the simulated time or a
/// perturbed sensor is invalid. Nothing is written on error.
pub fn simulate(
    sensors: &[Sensor],
    trajectory: &Trajectory,
    cfg: &SimConfig<'_>,
    out: SimOutput<'_>,
) -> Result<Realization> {
    simulate_with(sensors, trajectory, cfg, out, &mut interrupt::never())
}

/// [`simulate`], calling `keep_going` every [`interrupt::CHECK_EVERY`] samples (see
/// [`crate::interrupt`]).
///
/// # Errors
/// As [`simulate`], and [`Error::Interrupted`] when `keep_going` returns `false`.
pub fn simulate_with(
    sensors: &[Sensor],
    trajectory: &Trajectory,
    cfg: &SimConfig<'_>,
    out: SimOutput<'_>,
    keep_going: KeepGoing<'_>,
) -> Result<Realization> {
    let n_sensors = sensors.len();
    if n_sensors == 0 {
        return Err(Error::InvalidGeometry {
            argument: "positions",
            reason: "a layout needs at least one sensor".into(),
        });
    }
    if !(cfg.fs.is_finite() && cfg.fs > 0.0) {
        return Err(Error::OutOfRange {
            argument: "fs",
            requirement: "positive and finite (Hz)",
            value: cfg.fs,
        });
    }
    let n = cfg.n_samples;
    if n == 0 {
        return Err(Error::OutOfRange {
            argument: "duration",
            requirement: "long enough for at least one sample (duration * fs >= 0.5)",
            value: 0.0,
        });
    }
    check_len("t", out.t.len(), Some(n))?;
    check_len("y", out.y.len(), n.checked_mul(n_sensors))?;
    check_len("truth", out.truth.len(), n.checked_mul(N_VARIABLES))?;
    check_len("omega", out.omega.len(), n.checked_mul(3))?;
    if let Some(g) = out.gyro.as_ref() {
        check_len("gyro", g.len(), n.checked_mul(3))?;
    }
    let t0 = trajectory.start_time();
    let t_last = t0 + (n - 1) as f64 / cfg.fs;
    if t_last > trajectory.end_time() {
        return Err(Error::InvalidGeometry {
            argument: "duration",
            reason: detail!(
                "the trajectory ends at t = {} s but the simulation needs t = {} s",
                crate::error::G(trajectory.end_time()),
                crate::error::G(t_last)
            ),
        });
    }
    let perfect = AccelErrors::default();
    if let Some(list) = cfg.accel {
        check_len(
            "noise (one error model per sensor)",
            list.len(),
            Some(n_sensors),
        )?;
        for e in list {
            e.validate()?;
        }
    }
    for i in 0..3 {
        if cfg.gyro_axes.contains_index(i) {
            cfg.gyro[i].validate()?;
        }
    }

    // Per-run constants and the actual geometry of every sensor.
    let dt = 1.0 / cfg.fs;
    let mut real = Realization {
        positions: Vec::with_capacity(n_sensors),
        directions: Vec::with_capacity(n_sensors),
        bias: Vec::with_capacity(n_sensors),
        scale_factor: Vec::with_capacity(n_sensors),
        white_sd: Vec::with_capacity(n_sensors),
        gyro_bias: [0.0; 3],
    };
    let mut channels = Vec::with_capacity(n_sensors);
    for (k, s) in sensors.iter().enumerate() {
        let e = cfg.accel.map_or(&perfect, |list| &list[k]);
        let mut rng = stream(cfg.seed, Family::Accel, k, Source::PerRun);
        let draws: [f64; 7] = core::array::from_fn(|_| normal(&mut rng));
        let d: [f64; 3] = (*s.direction()).into();
        let (e1, e2) = perpendicular_basis(&d);
        let m: [f64; 3] = core::array::from_fn(|i| {
            e.misalignment[i] + e.misalignment_sd * (draws[2] * e1[i] + draws[3] * e2[i])
        });
        let r: [f64; 3] = core::array::from_fn(|i| {
            s.position()[i] + e.position_error[i] + e.position_error_sd * draws[4 + i]
        });
        let actual = Sensor::at_index(r, rotate_by_vector(&m, &d), k)?;
        let bias = e.bias + e.bias_sd * draws[0];
        let scale = e.scale_factor + e.scale_factor_sd * draws[1];
        let white_sd = e.white_sd(cfg.fs);
        let (mut gm, mut gm_phi, mut gm_q, mut gm_rng) = (0.0, 0.0, 0.0, None);
        if e.bias_instability > 0.0 {
            let mut g = stream(cfg.seed, Family::Accel, k, Source::GaussMarkov);
            gm = e.bias_instability * normal(&mut g);
            gm_phi = fmath::exp(-dt / e.bias_instability_tau);
            gm_q = e.bias_instability * fmath::sqrt((1.0 - gm_phi * gm_phi).max(0.0));
            gm_rng = Some(g);
        }
        real.positions.push((*actual.position()).into());
        real.directions.push((*actual.direction()).into());
        real.bias.push(bias);
        real.scale_factor.push(scale);
        real.white_sd.push(white_sd);
        channels.push(Channel {
            h: h_row(&actual),
            gain: 1.0 + scale,
            bias,
            white_sd,
            white: (white_sd > 0.0).then(|| stream(cfg.seed, Family::Accel, k, Source::White)),
            gm,
            gm_phi,
            gm_q,
            gm_rng,
            quantization: e.quantization,
            inv_quantization: if e.quantization > 0.0 {
                1.0 / e.quantization
            } else {
                0.0
            },
            range: e.range,
        });
    }
    let mut gyro_white: [Option<Xoshiro256PlusPlus>; 3] = [None, None, None];
    let mut gyro_sd = [0.0; 3];
    for i in 0..3 {
        if cfg.gyro_axes.contains_index(i) {
            let g = &cfg.gyro[i];
            let mut rng = stream(cfg.seed, Family::Gyro, i, Source::PerRun);
            real.gyro_bias[i] = g.bias + g.bias_sd * normal(&mut rng);
            gyro_sd[i] = g.arw * fmath::sqrt(cfg.fs);
            if gyro_sd[i] > 0.0 {
                gyro_white[i] = Some(stream(cfg.seed, Family::Gyro, i, Source::White));
            }
        }
    }

    // The sample loop.
    let SimOutput {
        t,
        y,
        truth,
        omega,
        mut gyro,
    } = out;
    let mut eval = trajectory::Evaluator::new(trajectory);
    for i in 0..n {
        if i % interrupt::CHECK_EVERY == 0 {
            interrupt::check(keep_going)?;
        }
        let ti = t0 + i as f64 * dt;
        let m = eval.motion(ti);
        let x = m.variables();
        t[i] = ti;
        truth[i * N_VARIABLES..(i + 1) * N_VARIABLES].copy_from_slice(&x);
        omega[i * 3..i * 3 + 3].copy_from_slice(&m.omega);
        for (yk, ch) in y[i * n_sensors..(i + 1) * n_sensors]
            .iter_mut()
            .zip(channels.iter_mut())
        {
            *yk = ch.output(&x);
        }
        if let Some(g) = gyro.as_deref_mut() {
            for a in 0..3 {
                g[i * 3 + a] = if cfg.gyro_axes.contains_index(a) {
                    let mut v = m.omega[a] + real.gyro_bias[a];
                    if let Some(rng) = gyro_white[a].as_mut() {
                        v += gyro_sd[a] * normal(rng);
                    }
                    v.clamp(-cfg.gyro[a].range, cfg.gyro[a].range)
                } else {
                    f64::NAN
                };
            }
        }
    }
    Ok(real)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn fig6(l: f64) -> Vec<Sensor> {
        crate::presets::SON2026_FIG6.sensors(l).unwrap()
    }

    #[derive(Debug)]
    struct Run {
        t: Vec<f64>,
        y: Vec<f64>,
        truth: Vec<f64>,
        omega: Vec<f64>,
        gyro: Vec<f64>,
        real: Realization,
    }

    fn run(sensors: &[Sensor], traj: &Trajectory, cfg: &SimConfig<'_>) -> Result<Run> {
        let n = cfg.n_samples;
        let mut r = Run {
            t: vec![0.0; n],
            y: vec![0.0; n * sensors.len()],
            truth: vec![0.0; n * 12],
            omega: vec![0.0; n * 3],
            gyro: vec![0.0; n * 3],
            real: Realization {
                positions: vec![],
                directions: vec![],
                bias: vec![],
                scale_factor: vec![],
                white_sd: vec![],
                gyro_bias: [0.0; 3],
            },
        };
        r.real = simulate(
            sensors,
            traj,
            cfg,
            SimOutput {
                t: &mut r.t,
                y: &mut r.y,
                truth: &mut r.truth,
                omega: &mut r.omega,
                gyro: Some(&mut r.gyro),
            },
        )?;
        Ok(r)
    }

    fn cfg(n: usize, accel: Option<&[AccelErrors]>) -> SimConfig<'_> {
        SimConfig {
            fs: 200.0,
            n_samples: n,
            seed: 42,
            accel,
            gyro_axes: GyroAxes::NONE,
            gyro: Default::default(),
        }
    }

    #[test]
    fn exact_outputs_are_eq_2_of_the_truth() {
        let s = fig6(0.3);
        let traj = Trajectory::coning(4.0, 0.3, 9.80665).unwrap();
        let r = run(&s, &traj, &cfg(50, None)).unwrap();
        for i in 0..50 {
            let m = traj.motion(r.t[i]);
            let (w, wd, f) = (
                Vector3::from(m.omega),
                Vector3::from(m.omega_dot),
                Vector3::from(m.f),
            );
            for (k, sk) in s.iter().enumerate() {
                let p = sk.position();
                let want = sk
                    .direction()
                    .dot(&(f + wd.cross(p) + w.cross(&w.cross(p))));
                assert!((r.y[i * 9 + k] - want).abs() < 1e-12, "{i} {k}");
            }
            assert_eq!(&r.omega[i * 3..i * 3 + 3], &m.omega);
            assert!((r.t[i] - i as f64 / 200.0).abs() < 1e-15);
        }
    }

    proptest::proptest! {
        #[test]
        fn exact_outputs_are_eq_2_for_random_layouts_and_motions(
            pos in proptest::collection::vec(proptest::array::uniform3(-2.0..2.0f64), 1..16),
            dirs in proptest::collection::vec(proptest::array::uniform3(-1.0..1.0f64), 16),
            angles in proptest::array::uniform5(-1.0..1.0f64),
            t0 in 0.0..5.0f64,
        ) {
            let s: Vec<Sensor> = pos
                .iter()
                .zip(&dirs)
                .map(|(p, d)| Sensor::new(*p, [d[0], d[1], d[2] + 1.5]).unwrap())
                .collect();
            let prof = |a: f64, f: f64| AngleProfile { offset: a, rate: 3.0 * a, amplitude: a, frequency: f, phase: t0 };
            let traj = Trajectory::euler(
                prof(angles[0], 2.0),
                prof(angles[1], 0.5),
                prof(angles[2], 1.5),
                [angles[3], angles[4], -9.8],
                9.80665,
            )
            .unwrap();
            let r = run(&s, &traj, &cfg(7, None)).unwrap();
            for i in 0..7 {
                let m = traj.motion(r.t[i]);
                let (w, wd, f) = (Vector3::from(m.omega), Vector3::from(m.omega_dot), Vector3::from(m.f));
                for (k, sk) in s.iter().enumerate() {
                    let p = sk.position();
                    let want = sk.direction().dot(&(f + wd.cross(p) + w.cross(&w.cross(p))));
                    proptest::prop_assert!((r.y[i * s.len() + k] - want).abs() < 1e-11 * (1.0 + want.abs()));
                }
            }
        }
    }

    #[test]
    fn same_seed_same_samples_and_sensor_streams_do_not_depend_on_n() {
        let e = AccelErrors {
            vrw: 1e-3,
            bias_sd: 1e-2,
            bias_instability: 1e-3,
            bias_instability_tau: 10.0,
            misalignment_sd: 1e-3,
            ..Default::default()
        };
        let s = fig6(0.1);
        let traj = Trajectory::spin(3.0, [0.2, 0.3, 1.0], [0.0, 0.0, -9.8]).unwrap();
        let all = [e; 9];
        let a = run(&s, &traj, &cfg(100, Some(&all))).unwrap();
        let b = run(&s, &traj, &cfg(100, Some(&all))).unwrap();
        assert_eq!(a.y, b.y);
        let sub = run(&s[..4], &traj, &cfg(100, Some(&all[..4]))).unwrap();
        for i in 0..100 {
            assert_eq!(&sub.y[i * 4..i * 4 + 4], &a.y[i * 9..i * 9 + 4]);
        }
        let mut other = cfg(100, Some(&all));
        other.seed = 43;
        assert_ne!(run(&s, &traj, &other).unwrap().y, a.y);
    }

    #[test]
    fn saturation_and_quantization() {
        let e = AccelErrors {
            range: 5.0,
            quantization: 0.25,
            ..Default::default()
        };
        let s = [
            Sensor::new([0.0; 3], [0.0, 0.0, 1.0]).unwrap(),
            Sensor::new([0.0; 3], [1.0, 0.0, 0.0]).unwrap(),
        ];
        let traj = Trajectory::stationary([1.1, 0.0, -9.8]).unwrap();
        let r = run(&s, &traj, &cfg(3, Some(&[e, e]))).unwrap();
        assert_eq!(&r.y[..2], &[-5.0, 1.0]);
    }

    #[test]
    fn a_step_below_the_float_resolution_leaves_the_output_exact() {
        let s = [Sensor::new([0.0; 3], [0.0, 0.0, 1.0]).unwrap()];
        let traj = Trajectory::stationary([0.0, 0.0, -9.8]).unwrap();
        for q in [5e-324, 1e-310, 1e-300, 1e-20] {
            let e = AccelErrors {
                quantization: q,
                ..Default::default()
            };
            let r = run(&s, &traj, &cfg(2, Some(&[e]))).unwrap();
            assert_eq!(r.y, [-9.8, -9.8], "q = {q:e}");
        }
        // A step just coarse enough still rounds: -9.8 / 2^-46 has a fractional part (2^-48
        // would divide it exactly), so the output moves to the nearest multiple of the step.
        let q = 2f64.powi(-46);
        assert_ne!((-9.8 / q).fract(), 0.0);
        let e = AccelErrors {
            quantization: q,
            ..Default::default()
        };
        let r = run(&s, &traj, &cfg(1, Some(&[e]))).unwrap();
        assert_ne!(r.y[0], -9.8);
        assert_eq!(r.y[0], q * (-9.8 / q).round());
    }

    #[test]
    fn an_interrupted_run_stops_with_interrupted() {
        let s = fig6(0.2);
        let traj = Trajectory::stationary([0.0, 0.0, -9.8]).unwrap();
        let c = cfg(5000, None);
        let n = c.n_samples;
        let (mut t, mut y, mut x, mut w) = (
            vec![0.0; n],
            vec![0.0; n * 9],
            vec![0.0; n * 12],
            vec![0.0; n * 3],
        );
        let mut calls = 0;
        let out = SimOutput {
            t: &mut t,
            y: &mut y,
            truth: &mut x,
            omega: &mut w,
            gyro: None,
        };
        let e = simulate_with(&s, &traj, &c, out, &mut || {
            calls += 1;
            calls < 3
        });
        assert_eq!(e.unwrap_err(), Error::Interrupted);
        assert_eq!(calls, 3);
    }

    #[test]
    fn gyros_measure_their_axes_only() {
        let s = fig6(0.2);
        let traj = Trajectory::spin(2.0, [1.0, 1.0, 0.0], [0.0, 0.0, -9.8]).unwrap();
        let mut c = cfg(5, None);
        c.gyro_axes = GyroAxes::parse("yz").unwrap();
        c.gyro[1].bias = 0.01;
        let r = run(&s, &traj, &c).unwrap();
        let w = 2.0 / 2f64.sqrt();
        assert!(r.gyro[0].is_nan());
        assert!((r.gyro[1] - (w + 0.01)).abs() < 1e-15 && r.gyro[2].abs() < 1e-15);
        assert_eq!(r.real.gyro_bias, [0.0, 0.01, 0.0]);
    }

    #[test]
    fn bad_configuration_is_refused_before_writing() {
        let s = fig6(0.2);
        let traj = Trajectory::stationary([0.0, 0.0, -9.8]).unwrap();
        let mut c = cfg(5, None);
        c.fs = 0.0;
        assert!(run(&s, &traj, &c).unwrap_err().to_string().contains("fs"));
        c.fs = f64::NAN;
        assert!(run(&s, &traj, &c).is_err());
        let short = [AccelErrors::default(); 3];
        assert!(matches!(
            run(&s, &traj, &cfg(5, Some(&short))),
            Err(Error::ShapeMismatch { .. })
        ));
        let sampled = Trajectory::Sampled(
            SampledMotion::new(
                vec![0.0, 0.01],
                vec![[0.0; 3]; 2],
                vec![[0.0; 3]; 2],
                vec![[0.0; 3]; 2],
            )
            .unwrap(),
        );
        assert!(run(&s, &sampled, &cfg(2, None)).is_ok());
        assert!(
            run(&s, &sampled, &cfg(4, None))
                .unwrap_err()
                .to_string()
                .contains("trajectory ends")
        );
    }
}
