//! The tracker's sums against a direct computation from Eqs. 1-2, and its estimates on exact
//! and noisy data.

use alloc::vec::Vec;

use nalgebra::{Matrix3, Vector3, Vector6};
use proptest::prelude::*;

use super::filter::{NoiseModel, RateTracker, TrackerOptions, snapshot, track_flags};
use super::gyro::{gyro_information, gyro_row};
use super::model::{Matrix6, TrackingModel};
use super::profile::SampleProfile;
use super::series::{Samples, plane_mirror, snapshot_series, track};
use super::update::{FILTER_STEP_TOL, GyroInformation, Saturated, UpdateSetup, update};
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

/// A random 14-channel layout (within 5 cm, noise 0.02-0.04 m/s^2) and one noisy sample of a
/// random rigid-body motion, from Eqs. 1-2.
struct RandomSample {
    n: usize,
    pos: Vec<[f64; 3]>,
    dir: Vec<[f64; 3]>,
    sigma: Vec<f64>,
    model: TrackingModel<Vec<f64>>,
    w: Vector3<f64>,
    a: Vector3<f64>,
    s: Vector3<f64>,
    y: Vec<f64>,
}

fn random_sample(u: &mut impl FnMut() -> f64) -> RandomSample {
    let n = 14;
    let pos: Vec<[f64; 3]> = (0..n)
        .map(|_| [0.05 * u(), 0.05 * u(), 0.05 * u()])
        .collect();
    let dir: Vec<[f64; 3]> = (0..n).map(|_| [u(), u(), u() + 2.5]).collect();
    let sigma: Vec<f64> = (0..n).map(|_| 0.03 + 0.01 * u()).collect();
    let model = TrackingModel::new(&pos, &dir, &sigma).unwrap();
    let w = Vector3::new(5.0 * u(), 5.0 * u(), 5.0 * u());
    let a = Vector3::new(50.0 * u(), 50.0 * u(), 50.0 * u());
    let s = Vector3::new(3.0 * u(), 3.0 * u(), 9.8 + u());
    let y: Vec<f64> = (0..n)
        .map(|k| output(&pos[k], &dir[k], &w, &a, &s) + 0.05 * u())
        .collect();
    RandomSample {
        n,
        pos,
        dir,
        sigma,
        model,
        w,
        a,
        s,
        y,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The normal equations and the cost from the tensors equal the sums over the channels of
    /// the Jacobian rows and residuals of Eqs. 1-2 (derivatives by central differences).
    #[test]
    fn sufficient_statistics_match_the_channel_sums(seed in any::<u64>()) {
        let mut u = uniform(seed);
        let RandomSample { n, pos, dir, sigma, model, w, a, s, y } = random_sample(&mut u);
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
        let c = t.cost(&sums, &w, &theta);
        prop_assert!((c - cost).abs() < 1e-6 * (1.0 + cost), "{} vs {}", c, cost);
    }
}

/// The profile of one sample from first principles: the nuisance `theta = [a; s]` that
/// minimises `sum w_k (y_k - out_k)^2 / gamma + nu |a - u|^2` at `x = [w; u]` (solved from the
/// channels' outputs, Eqs. 1-2, which are linear in `theta`), the cost there and its data part.
pub(crate) fn direct_profile(
    pos: &[[f64; 3]],
    dir: &[[f64; 3]],
    weight: &[f64],
    y: &[f64],
    x: &Vector6<f64>,
    gamma: f64,
    nu: f64,
) -> (Vector6<f64>, f64, f64) {
    let w = Vector3::new(x[0], x[1], x[2]);
    let zero = Vector3::zeros();
    let mut h = Matrix6::zeros();
    let mut g = Vector6::zeros();
    for k in 0..y.len() {
        let base = output(&pos[k], &dir[k], &w, &zero, &zero);
        let c = Vector6::from_fn(|i, _| {
            let e = Vector3::from_fn(|j, _| if j == i % 3 { 1.0 } else { 0.0 });
            let (a, s) = if i < 3 { (e, zero) } else { (zero, e) };
            output(&pos[k], &dir[k], &w, &a, &s) - base
        });
        h += c * c.transpose() * (weight[k] / gamma);
        g += c * ((y[k] - base) * weight[k] / gamma);
    }
    for i in 0..3 {
        h[(i, i)] += nu;
        g[i] += nu * x[3 + i];
    }
    let theta = h.cholesky().unwrap().solve(&g);
    let (a, s) = (
        Vector3::new(theta[0], theta[1], theta[2]),
        Vector3::new(theta[3], theta[4], theta[5]),
    );
    let data: f64 = (0..y.len())
        .map(|k| weight[k] / gamma * (y[k] - output(&pos[k], &dir[k], &w, &a, &s)).powi(2))
        .sum();
    let tie = nu * (a - Vector3::new(x[3], x[4], x[5])).norm_squared();
    (theta, data + tie, data)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The profile (the cost with the nuisance eliminated, a quadratic form in the rate's
    /// products and wdot) against a direct computation from Eqs. 1-2: its value and data part
    /// are the minimum over the nuisance, its gradient the derivative of that minimum (central
    /// differences), its normal matrix the joint Gauss-Newton matrix in `[w, wdot, a, s]` (from
    /// the channels' derivatives) with the nuisance block eliminated.
    #[test]
    fn the_profile_is_the_cost_minimised_over_the_nuisance(seed in any::<u64>()) {
        let mut u = uniform(seed);
        let RandomSample { n, pos, dir, sigma, model, w, a, y, .. } = random_sample(&mut u);
        let weight: Vec<f64> = sigma.iter().map(|s| 1.0 / (s * s)).collect();
        let gamma = 1.0 + 50.0 * (u() + 1.0);
        let nu = 1.0 / (300.0 * (1.5 + u())).powi(2);
        // The state the profile is taken at: off the truth.
        let x = Vector6::new(w.x + u(), w.y + u(), w.z + u(), a.x + 20.0 * u(), a.y, a.z - 10.0);
        let sums = model.sums(&y, |_| true);
        let mut scratch = None;
        let channels = model.eliminated(true, |_| true, &mut scratch).unwrap();
        let profile = SampleProfile::new(channels, &sums, 1.0 / gamma, nu).unwrap();
        let (_, cost, data) = direct_profile(&pos, &dir, &weight, &y, &x, gamma, nu);
        prop_assert!((profile.cost(&x) - cost).abs() < 1e-9 * cost, "{} vs {}", profile.cost(&x), cost);
        prop_assert!((profile.data_cost(&x) - data).abs() < 1e-9 * cost, "{} vs {}", profile.data_cost(&x), data);
        let normal = profile.normal(&x);
        for i in 0..6 {
            let step = 1e-6 * (1.0 + x[i].abs());
            let mut e = Vector6::zeros();
            e[i] = step;
            let up = direct_profile(&pos, &dir, &weight, &y, &(x + e), gamma, nu).1;
            let down = direct_profile(&pos, &dir, &weight, &y, &(x - e), gamma, nu).1;
            // v is minus half the derivative.
            let v = -(up - down) / (4.0 * step);
            prop_assert!((normal.v[i] - v).abs() < 1e-5 * (1.0 + normal.v.amax()), "v {}: {} vs {}", i, normal.v[i], v);
        }
        // The joint Gauss-Newton matrix over [w, wdot, a, s] (the channels' derivatives in w by
        // central differences, exact for a quadratic; in a, s by unit steps, exact for a linear
        // output), then the nuisance block eliminated.
        let mut big = nalgebra::SMatrix::<f64, 12, 12>::zeros();
        let zero = Vector3::zeros();
        let xw = Vector3::new(x[0], x[1], x[2]);
        for k in 0..n {
            let f = |w: &Vector3<f64>, a: &Vector3<f64>, s: &Vector3<f64>| output(&pos[k], &dir[k], w, a, s);
            let mut row = nalgebra::SVector::<f64, 12>::zeros();
            for i in 0..3 {
                let mut e = Vector3::zeros();
                e[i] = 1e-3;
                row[i] = (f(&(xw + e), &zero, &zero) - f(&(xw - e), &zero, &zero)) / 2e-3;
                e[i] = 1.0;
                row[6 + i] = f(&xw, &e, &zero) - f(&xw, &zero, &zero);
                row[9 + i] = f(&xw, &zero, &e) - f(&xw, &zero, &zero);
            }
            big += row * row.transpose() * (weight[k] / gamma);
        }
        // The tie nu |a - wdot|^2.
        for i in 0..3 {
            big[(3 + i, 3 + i)] += nu;
            big[(6 + i, 6 + i)] += nu;
            big[(3 + i, 6 + i)] -= nu;
            big[(6 + i, 3 + i)] -= nu;
        }
        let htt = big.fixed_view::<6, 6>(6, 6).into_owned();
        let hxt = big.fixed_view::<6, 6>(0, 6).into_owned();
        let reduced = big.fixed_view::<6, 6>(0, 0).into_owned()
            - hxt * htt.cholesky().unwrap().solve(&hxt.transpose());
        let scale = reduced.amax();
        for i in 0..6 {
            for j in 0..6 {
                prop_assert!((normal.h[(i, j)] - reduced[(i, j)]).abs() < 1e-7 * scale, "H {} {}: {} vs {}", i, j, normal.h[(i, j)], reduced[(i, j)]);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The tracker's update stopped at [`FILTER_STEP_TOL`] is within that tolerance (in units
    /// of the posterior covariance) of the update iterated to round-off, from priors a
    /// fraction of a standard deviation to a few away, and its covariance is the converged
    /// one to a few per mille. The cap of 10 iterations does not bind: the tracker's default
    /// of 3 can end before the tolerance does (1.17e-4, 0.011 sd short, from a prior 2.5 sds
    /// off: the case in proptest-regressions/tracking/tests.txt).
    #[test]
    fn the_update_stopped_at_the_filter_tolerance_is_the_converged_one(
        seed in any::<u64>(),
        off in 0.1f64..3.0,
    ) {
        let mut u = uniform(seed);
        let (pos, dir) = corners([0.0095, 0.0095, 0.003]);
        let model = TrackingModel::new(&pos, &dir, &[0.04; 24]).unwrap();
        let w = Vector3::new(15.0 * u(), 15.0 * u(), 10.0 * u() + 12.0);
        let a = Vector3::new(300.0 * u(), 300.0 * u(), 300.0 * u());
        let s = Vector3::new(3.0 * u(), 3.0 * u(), -9.81);
        let y: Vec<f64> = (0..24).map(|k| output(&pos[k], &dir[k], &w, &a, &s) + 0.5 * u()).collect();
        let sums = model.sums(&y, |_| true);
        // A prior of sd 1 rad/s and 300 rad/s^2, its mean `off` sd from the truth.
        let sd = [1.0, 1.0, 1.0, 300.0, 300.0, 300.0];
        let mut prior_info = Matrix6::zeros();
        let mut x0 = Vector6::new(w.x, w.y, w.z, a.x, a.y, a.z);
        for i in 0..6 {
            prior_info[(i, i)] = 1.0 / (sd[i] * sd[i]);
            x0[i] += off * sd[i] * u();
        }
        let mut scratch = None;
        let channels = model.eliminated(true, |_| true, &mut scratch).unwrap();
        let profile = SampleProfile::new(channels, &sums, 1.0 / 150.0, 1.0 / (300.0 * 300.0)).unwrap();
        let setup = |step_tol: f64, iterations: u32| UpdateSetup {
            profile: &profile,
            gyro: &GyroInformation::NONE,
            iterations,
            damping: 0.0,
            step_tol,
        };
        let loose = update(&setup(FILTER_STEP_TOL, 10), &x0, &prior_info, &x0).unwrap();
        let exact = update(&setup(0.0, 60), &x0, &prior_info, &x0).unwrap();
        let info = cholesky(&exact.covariance, 0.0).unwrap().inverse();
        let e = loose.x - exact.x;
        let distance = (e.transpose() * info * e)[0];
        prop_assert!(distance <= FILTER_STEP_TOL, "{} (x {} vs {})", distance, loose.x, exact.x);
        let dp = (loose.covariance - exact.covariance).amax() / exact.covariance.amax();
        prop_assert!(dp < 5e-3, "{}", dp);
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

#[test]
fn a_saturated_gyro_is_a_bound_not_information() {
    let rows: Vec<f64> = [([0.0, 0.0, 2.0], 0.01), ([1.0, 0.0, 0.0], 0.02)]
        .iter()
        .flat_map(|(d, s)| gyro_row(d, *s, 10.0).unwrap())
        .collect();
    let (info, used) = gyro_information(&rows, &[-10.0, 3.0]);
    assert_eq!(used, 1);
    assert_eq!(info.information[(2, 2)], 0.0);
    assert_eq!(info.saturated.len, 1);
    // -z . w >= 10, weight 1 / 0.01^2.
    let r = info.saturated.rows[0];
    assert_eq!(&r[..6], &[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]);
    assert!((r[6] - 1e4).abs() < 1e-8 && r[7] == 10.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The bounds' normal matrix and gradient are half the Hessian and minus half the
    /// gradient of their cost `sum w max(0, r - e . x)^2` (central differences).
    #[test]
    fn the_bounds_rows_are_their_costs_derivatives(seed in any::<u64>()) {
        let mut u = uniform(seed);
        let mut bounds = Saturated::NONE;
        for _ in 0..5 {
            let e = Vector6::from_fn(|_, _| u());
            bounds.push(&e, 1.0 + u().abs(), 2.0 * u());
        }
        let x = Vector6::from_fn(|_, _| 2.0 * u());
        // The differences below are exact where no bound switches within their stencils (steps
        // of at most 1e-4 along two axes): a point that close to a bound's plane is another
        // case's.
        let s = 1e-4;
        prop_assume!(bounds.rows[..bounds.len].iter().all(|r| {
            let e = Vector6::from_column_slice(&r[..6]);
            (r[7] - e.dot(&x)).abs() > 4.0 * s * e.amax()
        }));
        let cost = |x: &Vector6<f64>| -> f64 {
            bounds.rows[..bounds.len]
                .iter()
                .map(|r| r[6] * (r[7] - Vector6::from_column_slice(&r[..6]).dot(x)).max(0.0).powi(2))
                .sum()
        };
        let (h, v) = bounds.active(&x).unwrap_or((Matrix6::zeros(), Vector6::zeros()));
        let d = 1e-6;
        for i in 0..6 {
            let mut e = Vector6::zeros();
            e[i] = d;
            let g = (cost(&(x + e)) - cost(&(x - e))) / (2.0 * d);
            prop_assert!((v[i] + 0.5 * g).abs() < 1e-6 * (1.0 + g.abs()), "{i}: {} {g}", v[i]);
            for j in 0..6 {
                // Half the mixed second difference of the cost (exact for the piecewise
                // quadratic where no bound switches within the stencil).
                let mut a = Vector6::zeros();
                a[i] = s;
                let mut b = Vector6::zeros();
                b[j] = s;
                let hij = (cost(&(x + a + b)) - cost(&(x + a - b)) - cost(&(x - a + b))
                    + cost(&(x - a - b)))
                    / (8.0 * s * s);
                prop_assert!((h[(i, j)] - hij).abs() < 1e-5 * (1.0 + hij.abs()), "{i} {j}: {} {hij}", h[(i, j)]);
            }
        }
    }
}

/// A near-planar board's channels at `w`: its mirror `(wx, wy, -wz)` fits them almost as well.
fn planar_sample(w: &Vector3<f64>) -> (TrackingModel<Vec<f64>>, Vec<f64>) {
    let (pos, dir) = corners([0.01, 0.01, 0.001]);
    let model = TrackingModel::new(&pos, &dir, &[0.001; 24]).unwrap();
    let a = Vector3::new(80.0, -30.0, 50.0);
    let s = Vector3::new(0.5, -1.0, -9.81);
    let y = (0..24)
        .map(|k| output(&pos[k], &dir[k], w, &a, &s))
        .collect();
    (model, y)
}

#[test]
fn a_clipped_gyro_keeps_the_rate_on_its_side_and_leaves_an_allowed_estimate_alone() {
    let w = Vector3::new(3.0, -7.0, 12.0);
    let (model, y) = planar_sample(&w);
    // The z gyro reads its range, +10 rad/s: the rate along z is beyond it.
    let rows = gyro_row(&[0.0, 0.0, 1.0], 0.05, 10.0).unwrap();
    let (clipped, _) = gyro_information(&rows, &[10.0]);
    let mirror = Vector6::new(3.2, -6.8, -11.5, 0.0, 0.0, 0.0);
    let free = snapshot(&model, &y, &GyroInformation::NONE, &mirror, 30)
        .unwrap()
        .unwrap()
        .0;
    assert!(
        free[2] < -10.0,
        "the accelerometers alone stay at the mirror: {free}"
    );
    let (bounded, cov_bounded, _) = snapshot(&model, &y, &clipped, &mirror, 30)
        .unwrap()
        .unwrap();
    for i in 0..3 {
        assert!((bounded[i] - w[i]).abs() < 1e-6, "{bounded}");
    }
    // Started on the allowed side the bound never acts: the same steps, bit for bit.
    let start = Vector6::new(3.2, -6.8, 11.5, 0.0, 0.0, 0.0);
    let a = snapshot(&model, &y, &GyroInformation::NONE, &start, 30)
        .unwrap()
        .unwrap();
    let b = snapshot(&model, &y, &clipped, &start, 30).unwrap().unwrap();
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    // The bound steered the estimate, not its covariance: the one of the free fit there.
    let c = snapshot(&model, &y, &GyroInformation::NONE, &bounded, 30)
        .unwrap()
        .unwrap();
    let rel = (cov_bounded - c.1).norm() / c.1.norm();
    assert!(rel < 1e-6, "{rel}");
}
