//! The tracker's sums against a direct computation from Eqs. 1-2, and its estimates on exact
//! and noisy data.

use alloc::vec::Vec;

use nalgebra::{Matrix3, Vector3, Vector6};
use proptest::prelude::*;

use super::filter::{NoiseModel, RateTracker, TrackerOptions, snapshot, track_flags};
use super::gyro::{gyro_information, gyro_row};
use super::model::{Matrix6, TrackingModel};
use super::series::{Samples, plane_mirror, snapshot_series, track};
use super::update::{GyroInformation, UpdateSetup};
use crate::ekf::small::cholesky;

/// The output of a channel from Eqs. 1-2: `d . (s + a x r + w x (w x r))`.
fn output(r: &[f64; 3], d: &[f64; 3], w: &Vector3<f64>, a: &Vector3<f64>, s: &Vector3<f64>) -> f64 {
    let r = Vector3::from(*r);
    let d = Vector3::from(*d).normalize();
    d.dot(&(s + a.cross(&r) + w.cross(&w.cross(&r))))
}

/// Eight triads at the corners of a box of half-sides `h` (m).
fn corners(h: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let (mut pos, mut dir) = (Vec::new(), Vec::new());
    for c in 0..8 {
        let sgn = |b: usize| if c >> b & 1 == 0 { -1.0 } else { 1.0 };
        let p = [h[0] * sgn(0), h[1] * sgn(1), h[2] * sgn(2)];
        for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
            pos.push(p);
            dir.push(d);
        }
    }
    (pos, dir)
}

fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut st = seed | 1;
    move || {
        st ^= st << 13;
        st ^= st >> 7;
        st ^= st << 17;
        (st >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The normal equations and the cost from the tensors equal the sums over the channels of
    /// the Jacobian rows and residuals of Eqs. 1-2 (derivatives by central differences).
    #[test]
    fn sufficient_statistics_match_the_channel_sums(seed in any::<u64>()) {
        let mut u = uniform(seed);
        let n = 14;
        let pos: Vec<[f64; 3]> = (0..n).map(|_| [0.05 * u(), 0.05 * u(), 0.05 * u()]).collect();
        let dir: Vec<[f64; 3]> = (0..n).map(|_| [u(), u(), u() + 2.5]).collect();
        let sigma: Vec<f64> = (0..n).map(|_| 0.03 + 0.01 * u()).collect();
        let model = TrackingModel::new(&pos, &dir, &sigma).unwrap();
        let w = Vector3::new(5.0 * u(), 5.0 * u(), 5.0 * u());
        let a = Vector3::new(50.0 * u(), 50.0 * u(), 50.0 * u());
        let s = Vector3::new(3.0 * u(), 3.0 * u(), 9.8 + u());
        let y: Vec<f64> = (0..n).map(|k| output(&pos[k], &dir[k], &w, &a, &s) + 0.05 * u()).collect();
        let t = model.all();
        let sums = model.sums(&y, |_| true);
        // Direct: Jacobian rows of [w, a, s] by central differences.
        let h = 1e-6;
        let mut nn = nalgebra::SMatrix::<f64, 9, 9>::zeros();
        let mut cost = 0.0;
        for k in 0..n {
            let wk = 1.0 / (sigma[k] * sigma[k]);
            let f = |z: &nalgebra::SVector<f64, 9>| {
                output(&pos[k], &dir[k], &Vector3::new(z[0], z[1], z[2]), &Vector3::new(z[3], z[4], z[5]), &Vector3::new(z[6], z[7], z[8]))
            };
            let z = nalgebra::SVector::<f64, 9>::from_iterator(w.iter().chain(a.iter()).chain(s.iter()).copied());
            let mut g = nalgebra::SVector::<f64, 9>::zeros();
            for i in 0..9 {
                let mut e = nalgebra::SVector::<f64, 9>::zeros();
                e[i] = h;
                g[i] = (f(&(z + e)) - f(&(z - e))) / (2.0 * h);
            }
            nn += g * g.transpose() * wk;
            cost += wk * (y[k] - f(&z)).powi(2);
        }
        let nmm = t.nmm(&w);
        let nmc = t.nmc(&w);
        let scale = nn.amax();
        for i in 0..3 {
            for j in 0..3 {
                prop_assert!((nmm[(i, j)] - nn[(i, j)]).abs() < 1e-6 * scale);
            }
            for j in 0..6 {
                prop_assert!((nmc[(i, j)] - nn[(i, 3 + j)]).abs() < 1e-6 * scale);
            }
        }
        for i in 0..6 {
            for j in 0..6 {
                prop_assert!((t.ncc[(i, j)] - nn[(3 + i, 3 + j)]).abs() < 1e-6 * scale);
            }
        }
        let theta = Vector6::new(a.x, a.y, a.z, s.x, s.y, s.z);
        let setup = UpdateSetup {
            tensors: t,
            sums: &sums,
            scale: 1.0,
            nuisance: 1.0,
            gyro: &GyroInformation::NONE,
            iterations: 1,
            damping: 0.0,
        };
        let c = super::update::data_cost(&setup, &w, &theta);
        prop_assert!((c - cost).abs() < 1e-6 * (1.0 + cost), "{} vs {}", c, cost);
    }
}

#[test]
fn the_snapshot_solution_recovers_the_rate_on_exact_data() {
    let (pos, dir) = corners([0.01, 0.01, 0.01]);
    let model = TrackingModel::new(&pos, &dir, &[0.04; 24]).unwrap();
    let w = Vector3::new(3.0, -7.0, 12.0);
    let a = Vector3::new(200.0, -50.0, 30.0);
    let s = Vector3::new(1.0, 2.0, -9.8);
    let y: Vec<f64> = (0..24)
        .map(|k| output(&pos[k], &dir[k], &w, &a, &s))
        .collect();
    let start = Vector6::new(3.5, -6.0, 11.0, 0.0, 0.0, 0.0);
    let (x, _, res) = snapshot(&model, &y, &GyroInformation::NONE, &start, 30)
        .unwrap()
        .unwrap();
    for i in 0..3 {
        assert!((x[i] - w[i]).abs() < 1e-8, "{x}");
        assert!((x[3 + i] - a[i]).abs() < 1e-4, "{x}");
    }
    assert!(res < 1e-12);
}

fn options(noise: NoiseModel) -> TrackerOptions {
    TrackerOptions {
        fs: 200.0,
        jerk_psd: 1e3,
        rate_noise: 0.0,
        wdot_noise: 1.0,
        noise,
        iterations: 4,
    }
}

fn diag6(v: f64) -> [[f64; 6]; 6] {
    core::array::from_fn(|i| core::array::from_fn(|j| if i == j { v } else { 0.0 }))
}

/// A coning-like motion: `w(t) = (A sin(2 pi f t), A cos(2 pi f t), W)` and its derivative.
fn motion(t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (amp, f, wz) = (4.0, 1.5, 6.0);
    let ph = 2.0 * core::f64::consts::PI * f * t;
    let dph = 2.0 * core::f64::consts::PI * f;
    (
        Vector3::new(amp * ph.sin(), amp * ph.cos(), wz),
        Vector3::new(amp * dph * ph.cos(), -amp * dph * ph.sin(), 0.0),
    )
}

#[test]
fn the_tracker_follows_a_coning_motion_and_the_smoother_improves_it() {
    let (pos, dir) = corners([0.02, 0.02, 0.005]);
    let sigma = 0.02;
    let model = TrackingModel::new(&pos, &dir, &[sigma; 24]).unwrap();
    let n = 800;
    let mut u = uniform(3);
    let mut accel = Vec::with_capacity(n * 24);
    let mut truth = Vec::new();
    for k in 0..n {
        let (w, a) = motion(k as f64 / 200.0);
        truth.push(w);
        for j in 0..24 {
            // Uniform noise of the same variance as sigma.
            accel.push(
                output(&pos[j], &dir[j], &w, &a, &Vector3::new(0.0, 0.0, -9.81))
                    + sigma * 3f64.sqrt() * u(),
            );
        }
    }
    let (w0, a0) = motion(0.0);
    let x0 = [w0.x, w0.y, w0.z, a0.x, a0.y, a0.z];
    let mut tracker = RateTracker::new(model, options(NoiseModel::Static), x0, diag6(0.1)).unwrap();
    let samples = Samples {
        accel: &accel,
        gyro: None,
        timing: None,
    };
    let filtered = track(&mut tracker, &samples, false, &mut || true).unwrap();
    tracker.reset();
    let smoothed = track(&mut tracker, &samples, true, &mut || true).unwrap();
    let rms = |s: &[[f64; 3]]| {
        (s.iter()
            .zip(&truth)
            .skip(100)
            .map(|(e, w)| (Vector3::from(*e) - w).norm_squared())
            .sum::<f64>()
            / (n - 100) as f64)
            .sqrt()
    };
    let (ef, es) = (rms(&filtered.omega), rms(&smoothed.omega));
    assert!(ef < 0.03, "filter {ef}");
    assert!(es < ef, "smoother {es} vs filter {ef}");
    // Consistency: the error against the filter's own standard deviation.
    let nees: f64 = filtered
        .omega
        .iter()
        .zip(&filtered.covariance)
        .zip(&truth)
        .skip(100)
        .map(|((e, p), w)| {
            let d = Vector3::from(*e) - w;
            let p = Matrix3::from_fn(|i, j| p[i][j]);
            let c = cholesky(&p, 0.0).unwrap();
            let mut v = nalgebra::SMatrix::<f64, 3, 1>::from(d);
            c.solve_lower(&mut v);
            v.norm_squared()
        })
        .sum::<f64>()
        / (n - 100) as f64;
    assert!(nees > 0.5 && nees < 6.0, "mean NEES {nees} (3 expected)");
}

#[test]
fn gyro_information_is_the_sum_over_usable_channels() {
    let rows: Vec<f64> = [
        ([1.0, 0.0, 0.0], 0.01),
        ([0.0, 2.0, 0.0], 0.02),
        ([0.0, 0.0, 1.0], 0.01),
    ]
    .iter()
    .flat_map(|(d, s)| gyro_row(d, *s, 10.0).unwrap())
    .collect();
    let (info, used) = gyro_information(&rows, &[1.0, f64::NAN, 10.0]);
    assert_eq!(used, 1);
    assert!((info.information[(0, 0)] - 1e4).abs() < 1e-9);
    assert_eq!(info.information[(1, 1)], 0.0);
    assert_eq!(info.information[(2, 2)], 0.0, "saturated");
    assert!((info.weighted[0] - 1e4).abs() < 1e-9);
    assert!(gyro_row(&[0.0; 3], 0.01, 1.0).is_err());
    assert!(gyro_row(&[1.0, 0.0, 0.0], 0.0, 1.0).is_err());
}

#[test]
fn the_ml_series_keeps_the_branch_of_its_start() {
    let (pos, dir) = corners([0.01, 0.01, 0.001]);
    let model = TrackingModel::new(&pos, &dir, &[0.001; 24]).unwrap();
    let mirror = plane_mirror(&pos, 0.2).expect("near-planar");
    assert!((mirror - Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0))).amax() < 1e-12);
    assert!(plane_mirror(&corners([0.01, 0.01, 0.01]).0, 0.2).is_none());
    let n = 200;
    let mut accel = Vec::new();
    let mut truth = Vec::new();
    for k in 0..n {
        let (w, a) = motion(k as f64 / 200.0);
        truth.push(w);
        for j in 0..24 {
            accel.push(output(
                &pos[j],
                &dir[j],
                &w,
                &a,
                &Vector3::new(0.0, 0.0, -9.81),
            ));
        }
    }
    let w0 = truth[0];
    let out = snapshot_series(
        &model,
        &Samples {
            accel: &accel,
            gyro: None,
            timing: None,
        },
        [w0.x + 0.2, w0.y - 0.1, w0.z],
        1.0 / 200.0,
        &[mirror],
        None,
        20,
        &mut || true,
    )
    .unwrap();
    for (e, w) in out.omega.iter().zip(&truth) {
        assert!((Vector3::from(*e) - w).norm() < 1e-6, "{e:?} vs {w}");
    }
}

#[test]
fn the_prediction_is_the_transition_of_the_state_and_its_covariance() {
    let (pos, dir) = corners([0.01, 0.01, 0.01]);
    let model = TrackingModel::new(&pos, &dir, &[0.04; 24]).unwrap();
    let mut u = uniform(21);
    let a = Matrix6::from_fn(|_, _| u());
    let p0 = a * a.transpose() + Matrix6::identity();
    let x0: [f64; 6] = core::array::from_fn(|_| u());
    let o = options(NoiseModel::Static);
    let mut t = RateTracker::new(
        model,
        o,
        x0,
        core::array::from_fn(|i| core::array::from_fn(|j| p0[(i, j)])),
    )
    .unwrap();
    // Every channel missing: the step holds the prediction.
    let y = [f64::NAN; 24];
    let first = t.step(&y, &GyroInformation::NONE).unwrap();
    let second = t.step(&y, &GyroInformation::NONE).unwrap();
    let (f, q) = t.transition();
    let x = Vector6::from(x0);
    assert_eq!(first.prior, x);
    assert!((second.prior - f * x).amax() < 1e-14);
    let direct = f * p0 * f.transpose() + q;
    assert!((second.prior_covariance - direct).amax() < 1e-12 * direct.amax());
    assert_eq!(second.flags & track_flags::HELD, track_flags::HELD);
}
