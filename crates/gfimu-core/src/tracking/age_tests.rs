//! The aged measurement model against a direct computation per channel, against the exact
//! output of a channel sampled early, and the tracker's estimates with and without the ages.

use alloc::vec::Vec;

use nalgebra::{SVector, Vector3, Vector6};
use proptest::prelude::*;

use super::age::{AgedOptions, SampleClocks, StateInformation, aged_gyro_information};
use super::filter::{NoiseModel, RateTracker, TrackerOptions, snapshot, snapshot_aged};
use super::gyro::gyro_row;
use super::model::{Matrix6, TrackingModel};
use super::series::{Samples, Timing, track};
use super::update::GyroInformation;

type Vector9 = SVector<f64, 9>;

fn output(r: &[f64; 3], d: &[f64; 3], w: &Vector3<f64>, a: &Vector3<f64>, s: &Vector3<f64>) -> f64 {
    let r = Vector3::from(*r);
    let d = Vector3::from(*d).normalize();
    d.dot(&(s + a.cross(&r) + w.cross(&w.cross(&r))))
}

/// The aged model of one channel (the module docs): `x = [w; wdot]`, `theta = [a; s; fdot]`.
fn aged_output(r: &[f64; 3], d: &[f64; 3], alpha: f64, x: &Vector6<f64>, th: &Vector9) -> f64 {
    let w = Vector3::new(x[0], x[1], x[2]) - Vector3::new(x[3], x[4], x[5]) * alpha;
    let a = Vector3::new(th[0], th[1], th[2]);
    let s = Vector3::new(th[3], th[4], th[5]) - Vector3::new(th[6], th[7], th[8]) * alpha;
    output(r, d, &w, &a, &s)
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

/// Eight triads at the corners of a box (half-sides `h`, m), triad `c` on clock `c`.
fn board(h: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<usize>) {
    let (mut pos, mut dir, mut clock) = (Vec::new(), Vec::new(), Vec::new());
    for c in 0..8 {
        let sgn = |b: usize| if c >> b & 1 == 0 { -1.0 } else { 1.0 };
        let p = [h[0] * sgn(0), h[1] * sgn(1), h[2] * sgn(2)];
        for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
            pos.push(p);
            dir.push(d);
            clock.push(c);
        }
    }
    (pos, dir, clock)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// The aged normal equations (gradient and Gauss-Newton matrix over `[x; theta]`) and cost
    /// equal the sums over the channels of the model's residuals and Jacobian rows, the rows by
    /// central differences of the channel's aged output.
    #[test]
    fn aged_normal_equations_match_the_channel_sums(seed in any::<u64>()) {
        let mut u = uniform(seed);
        let n = 15;
        let pos: Vec<[f64; 3]> = (0..n).map(|_| [0.05 * u(), 0.05 * u(), 0.05 * u()]).collect();
        let dir: Vec<[f64; 3]> = (0..n).map(|_| [u(), u(), u() + 2.5]).collect();
        let sigma: Vec<f64> = (0..n).map(|_| 0.03 + 0.01 * u()).collect();
        let clock: Vec<usize> = (0..n).map(|k| k % 4).collect();
        let ages: Vec<f64> = (0..4).map(|_| 5e-4 * (1.0 + u())).collect();
        let model = TrackingModel::new(&pos, &dir, &sigma).unwrap();
        let mut clocks = SampleClocks::new(&model, &clock, 4).unwrap();
        let x = Vector6::from_fn(|i, _| if i < 3 { 8.0 * u() } else { 500.0 * u() });
        let th = Vector9::from_fn(|i, _| match i { 0..3 => 400.0 * u(), 3..6 => 10.0 * u(), _ => 3000.0 * u() });
        let mut y: Vec<f64> = (0..n).map(|k| aged_output(&pos[k], &dir[k], ages[clock[k]], &x, &th) + 0.05 * u()).collect();
        y[3] = f64::NAN;
        let opts = AgedOptions { scale: 0.7, nuisance: 0.0, gyro: &StateInformation::NONE, iterations: 1, damping: 0.0, step_tol: 0.0 };
        let setup = clocks.setup(&model, &y, &ages, opts);
        let (hxx, hxt, vx, vt) = setup.normal(&Matrix6::zeros(), &x, &x, &th);
        let h = 1e-6;
        let mut nn = nalgebra::SMatrix::<f64, 15, 15>::zeros();
        let mut grad = SVector::<f64, 15>::zeros();
        let mut cost = 0.0;
        for k in (0..n).filter(|&k| y[k].is_finite()) {
            let wk = 0.7 / (sigma[k] * sigma[k]);
            let z = SVector::<f64, 15>::from_iterator(x.iter().chain(th.iter()).copied());
            let f = |z: &SVector<f64, 15>| {
                let xs = Vector6::from_fn(|i, _| z[i]);
                let ts = Vector9::from_fn(|i, _| z[6 + i]);
                aged_output(&pos[k], &dir[k], ages[clock[k]], &xs, &ts)
            };
            let mut g = SVector::<f64, 15>::zeros();
            for i in 0..15 {
                let mut e = SVector::<f64, 15>::zeros();
                e[i] = h * (1.0 + z[i].abs());
                g[i] = (f(&(z + e)) - f(&(z - e))) / (2.0 * e[i]);
            }
            let r = y[k] - f(&z);
            nn += g * g.transpose() * wk;
            grad += g * (wk * r);
            cost += wk * r * r;
        }
        let scale = nn.amax();
        for i in 0..6 {
            for j in 0..6 {
                prop_assert!((hxx[(i, j)] - nn[(i, j)]).abs() < 1e-6 * scale, "H_xx {} {}", i, j);
            }
            for j in 0..9 {
                prop_assert!((hxt[(i, j)] - nn[(i, 6 + j)]).abs() < 1e-6 * scale, "H_xt {} {}", i, j);
            }
            prop_assert!((vx[i] - grad[i]).abs() < 1e-6 * grad.amax(), "v_x {}", i);
        }
        let htt = setup.nuisance_block();
        let prior = 1.0 / (super::age::FDOT_PRIOR_SD * super::age::FDOT_PRIOR_SD);
        for i in 0..9 {
            for j in 0..9 {
                let extra = if i == j && i >= 6 { prior } else { 0.0 };
                prop_assert!((htt[(i, j)] - extra - nn[(6 + i, 6 + j)]).abs() < 1e-6 * scale, "H_tt {} {}", i, j);
            }
            let extra = if i >= 6 { -prior * th[i] } else { 0.0 };
            prop_assert!((vt[i] - extra - grad[6 + i]).abs() < 1e-6 * grad.amax(), "v_t {}", i);
        }
        let c = setup.data_cost(&x, &th);
        prop_assert!((c - cost).abs() < 1e-6 * (1.0 + cost), "{} vs {}", c, cost);
    }
}

/// A smooth tumbling motion with angular acceleration: the rate, its derivative and the
/// specific force at the origin (and its derivative) at time `t`.
fn tumble(t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let w = Vector3::new(
        20.0 * (7.0 * t).sin() + 5.0,
        15.0 * (5.0 * t).cos(),
        10.0 * (3.0 * t).sin() - 8.0,
    );
    let a = Vector3::new(
        140.0 * (7.0 * t).cos(),
        -75.0 * (5.0 * t).sin(),
        30.0 * (3.0 * t).cos(),
    );
    let s = Vector3::new(
        30.0 * (11.0 * t).sin(),
        20.0 * (13.0 * t).cos(),
        -9.81 + 10.0 * (9.0 * t).sin(),
    );
    (w, a, s)
}

/// The channels of a board at record time `t`, each sampled `ages[clock]` earlier (exactly).
fn delayed(pos: &[[f64; 3]], dir: &[[f64; 3]], clock: &[usize], ages: &[f64], t: f64) -> Vec<f64> {
    (0..pos.len())
        .map(|k| {
            let (w, a, s) = tumble(t - ages[clock[k]]);
            output(&pos[k], &dir[k], &w, &a, &s)
        })
        .collect()
}

#[test]
fn the_aged_model_is_the_delayed_output_to_second_order() {
    // y_k(t - alpha) against the model at t with the exact w, wdot, a, s, fdot: the error
    // falls as alpha^2 (ages 1 ms and 0.5 ms), the age-free model's as alpha; and the first
    // order error the model keeps is the neglected wddot term (small: below 0.01 m/s^2 here).
    let (pos, dir, _) = board([0.0095, 0.0095, 0.001]);
    let t = 0.3;
    let (w, a, s) = tumble(t);
    let h = 1e-6;
    let fdot = (tumble(t + h).2 - tumble(t - h).2) / (2.0 * h);
    let x = Vector6::new(w.x, w.y, w.z, a.x, a.y, a.z);
    let th = Vector9::from_iterator(a.iter().chain(s.iter()).chain(fdot.iter()).copied());
    // The tangential term's age, alpha d . (wddot x r), is neglected by the model: added here,
    // what is left is second order.
    let wddot = (tumble(t + h).1 - tumble(t - h).1) / (2.0 * h);
    let err = |alpha: f64, aged: bool| {
        (0..pos.len())
            .map(|k| {
                let (wd, ad, sd) = tumble(t - alpha);
                let exact = output(&pos[k], &dir[k], &wd, &ad, &sd);
                let model = if aged {
                    let tangential =
                        Vector3::from(dir[k]).dot(&wddot.cross(&Vector3::from(pos[k])));
                    aged_output(&pos[k], &dir[k], alpha, &x, &th) - alpha * tangential
                } else {
                    output(&pos[k], &dir[k], &w, &a, &s)
                };
                (exact - model).abs()
            })
            .fold(0.0, f64::max)
    };
    let (e1, e2) = (err(1e-3, true), err(5e-4, true));
    let (p1, p2) = (err(1e-3, false), err(5e-4, false));
    assert!(e1 / e2 > 3.5 && e1 / e2 < 4.5, "aged: {e1} / {e2}");
    assert!(p1 / p2 > 1.8 && p1 / p2 < 2.2, "age-free: {p1} / {p2}");
    assert!(e1 < 0.02 * p1, "{e1} vs {p1}");
}

#[test]
fn zero_ages_give_the_age_free_solution() {
    let (pos, dir, clock) = board([0.0095, 0.0095, 0.001]);
    let model = TrackingModel::new(&pos, &dir, &[0.04; 24]).unwrap();
    let mut clocks = SampleClocks::new(&model, &clock, 8).unwrap();
    let zero = [0.0; 8];
    let mut u = uniform(5);
    let (w, a, s) = tumble(0.1);
    let mut y = delayed(&pos, &dir, &clock, &zero, 0.1);
    for v in y.iter_mut() {
        *v += 0.05 * u();
    }
    y[4] = f64::NAN;
    let start = Vector6::new(w.x + 0.5, w.y - 0.3, w.z, 0.0, 0.0, 0.0);
    let (x0, p0, r0) = snapshot(&model, &y, &GyroInformation::NONE, &start, 30)
        .unwrap()
        .unwrap();
    let (x1, p1, _) = snapshot_aged(
        &model,
        &y,
        &StateInformation::NONE,
        &mut clocks,
        &zero,
        &start,
        30,
    )
    .unwrap()
    .unwrap();
    assert!(
        (x0 - x1).fixed_rows::<3>(0).amax() < 1e-6 * w.norm(),
        "{x0} vs {x1}"
    );
    assert!((p0 - p1).fixed_view::<3, 3>(0, 0).amax() < 1e-6 * p0.amax());
    assert!(r0.is_finite());
    let _ = (a, s);
    // The tracker too, with gyros read at the record time.
    let rows: Vec<f64> = (0..3)
        .flat_map(|i| {
            let mut d = [0.0; 3];
            d[i] = 1.0;
            gyro_row(&d, 0.2, 30.0).unwrap()
        })
        .collect();
    let z = [w.x + 0.1, w.y, 40.0];
    let opts = TrackerOptions {
        fs: 62.5,
        jerk_psd: 1e7,
        rate_noise: 3.16,
        wdot_noise: 300.0,
        noise: NoiseModel::Motion {
            floor: 0.5,
            per_rate: 0.04,
        },
        iterations: 4,
    };
    let p = core::array::from_fn(|i| core::array::from_fn(|j| if i == j { 1.0 } else { 0.0 }));
    let x0 = [w.x, w.y, w.z, 0.0, 0.0, 0.0];
    let mut plain = RateTracker::new(model.clone(), opts, x0, p).unwrap();
    let mut aged = plain.clone();
    let g3 = super::gyro::gyro_information(&rows, &z).0;
    let (g6, used) = aged_gyro_information(&rows, &z, &[0, 1, 2], &zero);
    assert_eq!(used, 2);
    assert_eq!(StateInformation::from(g3), g6);
    for _ in 0..3 {
        let r0 = plain.step(&y, &g3).unwrap();
        let r1 = aged.step_aged(&y, &g6, &mut clocks, &zero).unwrap();
        assert!((r0.posterior - r1.posterior).amax() < 1e-6 * r0.posterior.amax());
        assert_eq!(r0.flags, r1.flags);
    }
    // Wrong shapes are named.
    let e = aged.step_aged(&y, &g6, &mut clocks, &[0.0; 3]).unwrap_err();
    assert!(e.to_string().contains("sample_age"), "{e}");
    let e = aged
        .step_aged(&y, &g6, &mut clocks, &[f64::NAN; 8])
        .unwrap_err();
    assert!(e.to_string().contains("sample_age"), "{e}");
    assert!(SampleClocks::new(&model, &clock[..20], 8).is_err());
    assert!(SampleClocks::new(&model, &clock, 7).is_err());
}

/// The tracker and smoother on a tumbling board whose chips sample 0-1 ms early (a sawtooth
/// per chip), RMS error of `w` after the start, with the ages and without.
fn tracked_error(ages_for_model: &dyn Fn(usize, &[f64]) -> Vec<f64>, smooth: bool) -> f64 {
    // Not near-planar, so that no mirror image of the rate competes.
    let (pos, dir, clock) = board([0.0095, 0.0095, 0.006]);
    // Noise well below the timing error (up to about 0.1 m/s^2 here).
    let sigma = 0.003;
    let model = TrackingModel::new(&pos, &dir, &[sigma; 24]).unwrap();
    let fs = 62.5;
    let n = 600;
    let mut u = uniform(9);
    let phase: Vec<f64> = (0..8).map(|g| (g as f64 * 0.37) % 1.0).collect();
    let rate: Vec<f64> = (0..8).map(|g| 1e-3 * (g as f64 - 3.5)).collect();
    let mut accel = Vec::with_capacity(n * 24);
    let mut ages = Vec::with_capacity(n * 8);
    let mut truth = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 / fs;
        // Sawtooth: a_g = P frac(phase_g + rate_g * t / P), P = 1 ms.
        let true_ages: Vec<f64> = (0..8)
            .map(|g| {
                let v = phase[g] + rate[g] * t / 1e-3;
                1e-3 * (v - v.floor())
            })
            .collect();
        for (j, v) in delayed(&pos, &dir, &clock, &true_ages, t)
            .into_iter()
            .enumerate()
        {
            let _ = j;
            accel.push(v + sigma * 3f64.sqrt() * u());
        }
        ages.extend(ages_for_model(k, &true_ages));
        truth.push(tumble(t).0);
    }
    // A process model that fits the smooth motion, and iterations enough to converge where a
    // component of w crosses zero (a poor prior there: the rate noise of hand-held shaking, or
    // three iterations, let a few samples stop at another local fit).
    let opts = TrackerOptions {
        fs,
        jerk_psd: 1e7,
        rate_noise: 0.3,
        wdot_noise: 300.0,
        noise: NoiseModel::Static,
        iterations: 6,
    };
    let (w0, a0, _) = tumble(0.0);
    let p = core::array::from_fn(|i| core::array::from_fn(|j| if i == j { 1.0 } else { 0.0 }));
    let mut tracker =
        RateTracker::new(model, opts, [w0.x, w0.y, w0.z, a0.x, a0.y, a0.z], p).unwrap();
    let samples = Samples {
        accel: &accel,
        gyro: None,
        timing: Some(Timing {
            accel_clock: &clock,
            gyro_clock: None,
            ages: &ages,
            n_clocks: 8,
        }),
    };
    let out = track(&mut tracker, &samples, smooth, &mut || true).unwrap();
    let e: f64 = out
        .omega
        .iter()
        .zip(&truth)
        .skip(50)
        .map(|(e, w)| (Vector3::from(*e) - w).norm_squared())
        .sum();
    (e / (n - 50) as f64).sqrt()
}

#[test]
fn the_tracker_with_the_ages_removes_the_timing_error() {
    for smooth in [false, true] {
        let with = tracked_error(&|_, a| a.to_vec(), smooth);
        let without = tracked_error(&|_, _| alloc::vec![0.0; 8], smooth);
        // The ages of another sample (shuffled in time): the right sawtooth values, wrong phase.
        let shuffled = tracked_error(
            &|k, a| {
                let mut v = a.to_vec();
                v.rotate_left(1 + k % 7);
                v
            },
            smooth,
        );
        assert!(
            with < 0.4 * without,
            "smooth {smooth}: with {with}, without {without}"
        );
        assert!(
            with < 0.6 * shuffled,
            "smooth {smooth}: with {with}, shuffled {shuffled}"
        );
        assert!(with < 0.05, "smooth {smooth}: with {with}");
    }
}

#[test]
fn a_clipped_gyro_read_at_its_age_keeps_the_rate_on_its_side() {
    // A near-planar board: the mirror (wx, wy, -wz) fits its channels almost as well as w.
    let (pos, dir, clock) = board([0.0095, 0.0095, 0.001]);
    let model = TrackingModel::new(&pos, &dir, &[0.01; 24]).unwrap();
    let mut clocks = SampleClocks::new(&model, &clock, 8).unwrap();
    let ages: Vec<f64> = (0..8).map(|c| 1.2e-4 * c as f64).collect();
    let t = 1.57;
    let (w, a, _) = tumble(t);
    assert!(w.z.abs() > 12.0, "{w}");
    let y = delayed(&pos, &dir, &clock, &ages, t);
    // Clock 5's z gyro reads its 10 rad/s range on the side of w.z.
    let rows = gyro_row(&[0.0, 0.0, 1.0], 0.05, 10.0).unwrap();
    let (gyro, used) = aged_gyro_information(&rows, &[10.0 * w.z.signum()], &[5], &ages);
    assert_eq!((used, gyro.saturated.len), (0, 1));
    let mirror = Vector6::new(w.x + 0.3, w.y - 0.2, -w.z, a.x, a.y, -a.z);
    let fit = |g: &StateInformation, clocks: &mut SampleClocks| {
        snapshot_aged(&model, &y, g, clocks, &ages, &mirror, 30)
            .unwrap()
            .unwrap()
            .0
    };
    let free = fit(&StateInformation::NONE, &mut clocks);
    assert!(
        free[2] * w.z < 0.0,
        "the channels alone keep the mirror: {free}"
    );
    let bounded = fit(&gyro, &mut clocks);
    // The aged model holds to second order in the ages: within 1e-3 of the rate.
    assert!(
        (bounded.fixed_rows::<3>(0) - w).amax() < 1e-3 * w.norm(),
        "{bounded} vs {w}"
    );
}

/// The aged normal equations assembled clock by clock (each clock's tensors of
/// [`super::model`] at its own `w_g = w - alpha_g wdot`, `theta_g = [a; s - alpha_g fdot]`,
/// carried through `E_g`, `A_g`): `(H_xx, H_x theta, v_x, v_theta, H_theta theta, cost)`.
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn normal_by_clock(
    model: &TrackingModel<Vec<f64>>,
    clock: &[usize],
    ages: &[f64],
    y: &[f64],
    o: &AgedOptions<'_>,
    prior_info: &Matrix6,
    x0: &Vector6<f64>,
    x: &Vector6<f64>,
    theta: &Vector9,
) -> (
    Matrix6,
    nalgebra::SMatrix<f64, 6, 9>,
    Vector6<f64>,
    Vector9,
    nalgebra::SMatrix<f64, 9, 9>,
    f64,
) {
    let w = Vector3::new(x[0], x[1], x[2]);
    let u = Vector3::new(x[3], x[4], x[5]);
    let mut hxx = prior_info + o.gyro.information;
    let mut hxt = nalgebra::SMatrix::<f64, 6, 9>::zeros();
    let mut htt = nalgebra::SMatrix::<f64, 9, 9>::zeros();
    let mut vx = o.gyro.weighted - o.gyro.information * x - prior_info * (x - x0);
    let mut vt = Vector9::zeros();
    let mut cost = 0.0;
    for (g, &alpha) in ages.iter().enumerate() {
        let used = |k: usize| clock[k] == g && y[k].is_finite();
        let t = model.tensors(used);
        let s = model.sums(y, used);
        let wg = w - u * alpha;
        let tg = Vector6::new(
            theta[0],
            theta[1],
            theta[2],
            theta[3] - alpha * theta[6],
            theta[4] - alpha * theta[7],
            theta[5] - alpha * theta[8],
        );
        // E_g = [I, -alpha I] (3 x 6), A_g = [I6, -alpha S] (6 x 9).
        let mut e = nalgebra::SMatrix::<f64, 3, 6>::zeros();
        let mut a = nalgebra::SMatrix::<f64, 6, 9>::zeros();
        for i in 0..3 {
            e[(i, i)] = 1.0;
            e[(i, 3 + i)] = -alpha;
            a[(3 + i, 6 + i)] = -alpha;
        }
        for i in 0..6 {
            a[(i, i)] = 1.0;
        }
        let nmc = t.nmc(&wg) * o.scale;
        let nmm = t.nmm(&wg) * o.scale;
        let vw = s.ym * wg * (2.0 * o.scale) - nmc * tg - nmm * wg * 0.5;
        let vtg = s.yc * o.scale - t.ncc * tg * o.scale - nmc.transpose() * wg * 0.5;
        vx += e.transpose() * vw;
        vt += a.transpose() * vtg;
        hxx += e.transpose() * nmm * e;
        hxt += e.transpose() * nmc * a;
        htt += a.transpose() * t.ncc * a * o.scale;
        cost += t.cost(&s, &wg, &tg) * o.scale;
    }
    let nu = o.nuisance;
    let prior = 1.0 / (super::age::FDOT_PRIOR_SD * super::age::FDOT_PRIOR_SD);
    for i in 0..3 {
        let d = (theta[i] - u[i]) * nu;
        vx[3 + i] += d;
        vt[i] -= d;
        vt[6 + i] -= prior * theta[6 + i];
        hxx[(3 + i, 3 + i)] += nu;
        hxt[(3 + i, i)] -= nu;
        htt[(i, i)] += nu;
        htt[(6 + i, 6 + i)] += prior;
    }
    if o.damping > 0.0 {
        for i in 0..3 {
            hxx[(i, i)] += o.damping * hxx[(i, i)].abs().max(1e-300);
        }
    }
    (hxx, hxt, vx, vt, htt, cost.max(0.0))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The normal equations from the moments of the ages equal the clock-by-clock assembly to
    /// round-off, for random layouts, numbers of clocks, ages (some equal, some zero), missing
    /// channels, gyro information, priors and states.
    #[test]
    fn the_moments_of_the_ages_give_the_clock_by_clock_normal_equations(
        seed in any::<u64>(),
        n in 10usize..30,
        n_clocks in 1usize..9,
        missing in 0usize..4,
        damped in any::<bool>(),
    ) {
        let mut u = uniform(seed);
        let pos: Vec<[f64; 3]> = (0..n).map(|_| [0.03 * u(), 0.03 * u(), 0.01 * u()]).collect();
        let dir: Vec<[f64; 3]> = (0..n).map(|_| [u(), u(), u() + 1.5]).collect();
        let sigma: Vec<f64> = (0..n).map(|_| 0.04 + 0.02 * u()).collect();
        let clock: Vec<usize> = (0..n).map(|k| (k + (seed as usize % 3)) % n_clocks).collect();
        let mut ages: Vec<f64> = (0..n_clocks).map(|_| 5e-4 * (1.0 + u())).collect();
        ages[0] = 0.0;
        if n_clocks > 2 {
            ages[2] = ages[1];
        }
        let model = TrackingModel::new(&pos, &dir, &sigma).unwrap();
        let mut clocks = SampleClocks::new(&model, &clock, n_clocks).unwrap();
        let mut y: Vec<f64> = (0..n).map(|_| 20.0 * u()).collect();
        for j in 0..missing {
            y[(7 * j + 3) % n] = f64::NAN;
        }
        let x = Vector6::from_fn(|i, _| if i < 3 { 30.0 * u() } else { 800.0 * u() });
        let x0 = x + Vector6::from_fn(|_, _| u());
        let th = Vector9::from_fn(|i, _| match i { 0..3 => 400.0 * u(), 3..6 => 20.0 * u(), _ => 3000.0 * u() });
        let b = Matrix6::from_fn(|_, _| u());
        let prior_info = b * b.transpose() + Matrix6::identity();
        let mut gyro = StateInformation::NONE;
        let e = Vector6::new(u(), u(), u(), -3e-4 * u(), -3e-4 * u(), -3e-4 * u());
        gyro.information = e * e.transpose() * 25.0;
        gyro.weighted = e * (25.0 * 7.0 * u());
        let opts = AgedOptions {
            scale: 0.3 + u().abs(),
            nuisance: 1e-5 * (1.0 + u().abs()),
            gyro: &gyro,
            iterations: 1,
            damping: if damped { 1e-9 } else { 0.0 },
            step_tol: 0.0,
        };
        let (hxx0, hxt0, vx0, vt0, htt0, cost0) =
            normal_by_clock(&model, &clock, &ages, &y, &opts, &prior_info, &x0, &x, &th);
        let setup = clocks.setup(&model, &y, &ages, opts);
        let (hxx, hxt, vx, vt) = setup.normal(&prior_info, &x0, &x, &th);
        let htt = setup.nuisance_block();
        let cost = setup.data_cost(&x, &th);
        let close = |a: &[f64], b: &[f64], what: &str| -> Result<(), TestCaseError> {
            let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (i, (p, q)) in a.iter().zip(b).enumerate() {
                prop_assert!((p - q).abs() <= 1e-12 * scale, "{} [{}]: {} vs {}", what, i, p, q);
            }
            Ok(())
        };
        close(hxx.as_slice(), hxx0.as_slice(), "H_xx")?;
        close(hxt.as_slice(), hxt0.as_slice(), "H_x theta")?;
        close(htt.as_slice(), htt0.as_slice(), "H_theta theta")?;
        close(vx.as_slice(), vx0.as_slice(), "v_x")?;
        close(vt.as_slice(), vt0.as_slice(), "v_theta")?;
        // The cost is a difference of large terms: round-off relative to its largest one.
        let big = y.iter().filter(|v| v.is_finite()).map(|v| v * v / (0.02 * 0.02)).sum::<f64>();
        prop_assert!((cost - cost0).abs() <= 1e-12 * big, "{} vs {}", cost, cost0);
    }
}
