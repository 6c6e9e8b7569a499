//! The ML estimate with sample ages against a rigid body simulated at each channel's own
//! sample time (Eq. (2) evaluated directly), and its properties.

use alloc::vec::Vec;

use nalgebra::Vector3;
use proptest::prelude::*;

use super::*;
use crate::model::{output, variables};

/// Eight triads at the corners of a 10 x 10 x 2 cm box, one clock (chip) each.
fn chips() -> (Vec<Sensor>, Vec<usize>) {
    let mut sensors = Vec::new();
    let mut clock = Vec::new();
    for c in 0..8 {
        let p = [
            if c & 1 == 0 { -0.05 } else { 0.05 },
            if c & 2 == 0 { -0.05 } else { 0.05 },
            if c & 4 == 0 { -0.01 } else { 0.01 },
        ];
        for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
            sensors.push(Sensor::new(p, d).unwrap());
            clock.push(c);
        }
    }
    (sensors, clock)
}

/// A smooth motion: the rate, its derivative and the specific force at the origin at `t`.
fn motion(t: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let (u, du) = (
        2.0 * core::f64::consts::PI * 1.5,
        2.0 * core::f64::consts::PI * 5.0,
    );
    let w = [
        3.0 + 2.0 * (u * t).sin(),
        -2.0 + 1.5 * (u * t + 1.0).cos(),
        12.0 + 2.0 * (u * t + 2.0).sin(),
    ];
    let wd = [
        2.0 * u * (u * t).cos(),
        -1.5 * u * (u * t + 1.0).sin(),
        2.0 * u * (u * t + 2.0).cos(),
    ];
    let f = [
        15.0 * (du * t).sin(),
        10.0 * (du * t + 0.5).cos(),
        -9.8 + 12.0 * (du * t + 1.3).sin(),
    ];
    (w, wd, f)
}

/// SplitMix64 uniform in [0, 1).
fn uniform(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    ((z >> 11) as f64) / ((1u64 << 53) as f64)
}

fn gaussian(state: &mut u64) -> f64 {
    let u1 = uniform(state).max(1e-300);
    let u2 = uniform(state);
    libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * core::f64::consts::PI * u2)
}

/// The per-chip sawtooth ages (s) of `records` records at 62.5 Hz, `(n, 8)`, and each record's
/// outputs, every channel evaluated by Eq. (2) at its own sample time `t - a_c(t)`.
fn recording(records: usize, sigma: f64, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<[f64; 3]>) {
    let (sensors, clock) = chips();
    let rate = [2.5, -1.3, 0.7, 1.9, -2.2, 0.4, 1.1, -0.6];
    // Generic phases: ages that are an affine function of the chips' positions would make `fdot`
    // stand in for part of the rate's equations.
    let phase = [0.13, 0.71, 0.42, 0.05, 0.88, 0.27, 0.59, 0.94];
    let model = crate::timing::ClockModel::new(1e-3, 0.0, rate.to_vec(), phase.to_vec()).unwrap();
    let mut state = seed;
    let mut ages = Vec::new();
    let mut y = Vec::new();
    let mut truth = Vec::new();
    for i in 0..records {
        let t = i as f64 / 62.5;
        let a: Vec<f64> = (0..8).map(|c| model.age(c, t)).collect();
        for (k, s) in sensors.iter().enumerate() {
            let (w, wd, f) = motion(t - a[clock[k]]);
            y.push(output(s, &variables(&w, &wd, &f)) + sigma * gaussian(&mut state));
        }
        ages.extend(a);
        truth.push(motion(t).0);
    }
    (ages, y, truth)
}

/// Per-axis mean error and the RMS of `|e|` over a series.
fn errors(out: &[MlSolution], truth: &[[f64; 3]]) -> ([f64; 3], [f64; 3], f64) {
    let n = out.len() as f64;
    let mut mean = [0.0; 3];
    let mut sq = [0.0; 3];
    for (s, w) in out.iter().zip(truth) {
        for a in 0..3 {
            let e = s.omega[a] - w[a];
            mean[a] += e / n;
            sq[a] += e * e / n;
        }
    }
    let sd: [f64; 3] = core::array::from_fn(|a| (sq[a] - mean[a] * mean[a]).max(0.0).sqrt());
    (mean, sd, sq.iter().sum::<f64>().sqrt())
}

fn series(est: &MlEstimator, y: &[f64], ages: Option<SampleAges<'_>>, n: usize) -> Vec<MlSolution> {
    let mut out = vec![MlSolution::ZERO; n];
    let prior = Prior::Tracking(motion(0.0).0);
    match ages {
        None => est.estimate_series(y, &[], prior, &mut out, &mut interrupt::never()),
        Some(a) => {
            est.estimate_series_with_ages(y, a, &[], prior, &mut out, &mut interrupt::never())
        }
    }
    .unwrap();
    out
}

#[test]
fn ml_with_the_chips_ages_is_unbiased_and_far_better_than_without() {
    let (sensors, clock) = chips();
    let sigma = 0.01;
    let n = 1500;
    let (ages, y, truth) = recording(n, sigma, 11);
    let est = MlEstimator::new(&sensors, &[sigma], GyroAxes::NONE, &[0.0; 3]).unwrap();
    let aged = series(
        &est,
        &y,
        Some(SampleAges::PerClock {
            ages: &ages,
            clock: &clock,
        }),
        n,
    );
    let plain = series(&est, &y, None, n);
    // Wrong ages: each chip takes another chip's sawtooth.
    let wrong: Vec<f64> = (0..n)
        .flat_map(|i| (0..8).map(move |c| (i, (c + 3) % 8)))
        .map(|(i, c)| ages[i * 8 + c])
        .collect();
    let control = series(
        &est,
        &y,
        Some(SampleAges::PerClock {
            ages: &wrong,
            clock: &clock,
        }),
        n,
    );
    let (mean, sd, rms) = errors(&aged, &truth);
    let (_, _, rms_plain) = errors(&plain, &truth);
    let (_, _, rms_wrong) = errors(&control, &truth);
    // Noise alone: the same noise on every channel read at the record time, estimated with
    // the same ages (what the ages' three more unknowns cost).
    let (_, y0, _) = {
        let (sensors, _) = chips();
        let mut state = 11u64;
        let mut y0 = Vec::new();
        for i in 0..n {
            let (w, wd, f) = motion(i as f64 / 62.5);
            for s in &sensors {
                y0.push(output(s, &variables(&w, &wd, &f)) + sigma * gaussian(&mut state));
            }
        }
        ((), y0, ())
    };
    let noise_only = series(
        &est,
        &y0,
        Some(SampleAges::PerClock {
            ages: &ages,
            clock: &clock,
        }),
        n,
    );
    let (_, _, rms_noise) = errors(&noise_only, &truth);
    for a in 0..3 {
        // Unbiased to within the noise of the mean.
        assert!(
            mean[a].abs() < 4.0 * sd[a] / (n as f64).sqrt(),
            "axis {a}: mean {:.2e}, sd {:.2e}",
            mean[a],
            sd[a]
        );
    }
    assert!(rms < 0.2 * rms_plain, "{rms} vs {rms_plain} without ages");
    assert!(
        rms < 1.5 * rms_noise,
        "{rms} vs {rms_noise} of the noise alone"
    );
    assert!(
        rms_wrong > 3.0 * rms,
        "{rms_wrong} with wrong ages vs {rms}"
    );
}

#[test]
fn ml_with_ages_leaves_an_error_of_second_order_in_the_ages() {
    // Noise-free, a rate linear in time (no wddot) and a specific force that is not: the error
    // without ages is O(a), with them O(a^2) (the terms left out).
    let motion = |t: f64| {
        let (_, _, f) = motion(t);
        let wd = [40.0, -25.0, 60.0];
        ([3.0 + wd[0] * t, -2.0 + wd[1] * t, 12.0 + wd[2] * t], wd, f)
    };
    let (sensors, clock) = chips();
    let est = MlEstimator::new(&sensors, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap();
    let t = 0.37;
    let base = [0.9e-3, 0.1e-3, 0.5e-3, 0.3e-3, 0.7e-3, 0.0, 0.8e-3, 0.2e-3];
    let err = |scale: f64, with: bool| {
        let a: Vec<f64> = base.iter().map(|v| v * scale).collect();
        let y: Vec<f64> = sensors
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let (w, wd, f) = motion(t - a[clock[k]]);
                output(s, &variables(&w, &wd, &f))
            })
            .collect();
        let prior = motion(t).0;
        let sol = if with {
            est.estimate_with_ages(
                &y,
                SampleAges::PerClock {
                    ages: &a,
                    clock: &clock,
                },
                &[0.0; 3],
                &prior,
            )
        } else {
            est.estimate(&y, &[0.0; 3], &prior)
        }
        .unwrap();
        (Vector3::from(sol.omega) - Vector3::from(prior)).norm()
    };
    let (with1, with2) = (err(1.0, true), err(0.5, true));
    let (without1, without2) = (err(1.0, false), err(0.5, false));
    assert!(
        (1.6..2.4).contains(&(without1 / without2)),
        "{without1} / {without2}"
    );
    assert!((3.0..5.0).contains(&(with1 / with2)), "{with1} / {with2}");
    assert!(with1 < 0.05 * without1, "{with1} vs {without1}");
}

#[test]
fn ml_ages_bad_input_is_named() {
    let (sensors, clock) = chips();
    let est = MlEstimator::new(&sensors, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap();
    let y = vec![0.0; 24];
    let p = [0.0, 0.0, 1.0];
    let g = [0.0; 3];
    let cases: [(SampleAges<'_>, &str); 6] = [
        (SampleAges::PerChannel(&[0.0; 23]), "ages"),
        (SampleAges::PerChannel(&[f64::NAN; 24]), "ages"),
        (SampleAges::PerChannel(&[-1e-4; 24]), "ages"),
        (
            SampleAges::PerClock {
                ages: &[0.0; 8],
                clock: &clock[..23],
            },
            "clock",
        ),
        (
            SampleAges::PerClock {
                ages: &[0.0; 7],
                clock: &clock,
            },
            "clock",
        ),
        (
            SampleAges::PerClock {
                ages: &[0.0, 0.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0],
                clock: &clock,
            },
            "ages",
        ),
    ];
    for (ages, name) in cases {
        let e = est.estimate_with_ages(&y, ages, &g, &p).unwrap_err();
        assert!(e.to_string().starts_with(name), "{e}");
    }
    // A series checks every record's ages, and their number.
    let mut out = vec![MlSolution::ZERO; 2];
    let mut ages = vec![0.5e-3; 16];
    ages[9] = -0.1;
    let e = est
        .estimate_series_with_ages(
            &[0.0; 48],
            SampleAges::PerClock {
                ages: &ages,
                clock: &clock,
            },
            &[],
            Prior::Tracking(p),
            &mut out,
            &mut interrupt::never(),
        )
        .unwrap_err();
    assert!(e.to_string().starts_with("ages"), "{e}");
    let e = est
        .estimate_series_with_ages(
            &[0.0; 48],
            SampleAges::PerChannel(&[0.0; 24]),
            &[],
            Prior::Tracking(p),
            &mut out,
            &mut interrupt::never(),
        )
        .unwrap_err();
    assert!(matches!(e, Error::ShapeMismatch { .. }), "{e}");
}

fn arb_state() -> impl Strategy<Value = ([f64; 3], [f64; 3], [f64; 3])> {
    (
        proptest::array::uniform3(-20.0..20.0f64),
        proptest::array::uniform3(-300.0..300.0f64),
        proptest::array::uniform3(-30.0..30.0f64),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn ml_zero_ages_are_the_estimate_without_ages((w, wd, f) in arb_state(), seed in 0u64..1000) {
        let (sensors, clock) = chips();
        let est = MlEstimator::new(&sensors, &[0.05], GyroAxes::NONE, &[0.0; 3]).unwrap();
        let mut state = seed;
        let y: Vec<f64> = sensors
            .iter()
            .map(|s| output(s, &variables(&w, &wd, &f)) + 0.05 * gaussian(&mut state))
            .collect();
        let plain = est.estimate(&y, &[0.0; 3], &w).unwrap();
        let zero = est
            .estimate_with_ages(&y, SampleAges::PerClock { ages: &[0.0; 8], clock: &clock }, &[0.0; 3], &w)
            .unwrap();
        prop_assert_eq!(plain, zero);
    }

    #[test]
    fn ml_ages_per_clock_are_the_ages_per_channel(
        (w, wd, f) in arb_state(),
        ages in proptest::array::uniform8(0.0..1e-3f64),
    ) {
        let (sensors, clock) = chips();
        let est = MlEstimator::new(&sensors, &[0.05], GyroAxes::NONE, &[0.0; 3]).unwrap();
        let y: Vec<f64> = sensors.iter().map(|s| output(s, &variables(&w, &wd, &f))).collect();
        let per_channel: Vec<f64> = clock.iter().map(|&c| ages[c]).collect();
        let a = est
            .estimate_with_ages(&y, SampleAges::PerClock { ages: &ages, clock: &clock }, &[0.0; 3], &w)
            .unwrap();
        let b = est
            .estimate_with_ages(&y, SampleAges::PerChannel(&per_channel), &[0.0; 3], &w)
            .unwrap();
        prop_assert_eq!(a, b);
    }

    #[test]
    fn ml_ages_recover_a_motion_with_constant_fdot_and_wdot(
        w in proptest::array::uniform3(-15.0..15.0f64),
        wd in proptest::array::uniform3(-100.0..100.0f64),
        f in proptest::array::uniform3(-20.0..20.0f64),
        fd in proptest::array::uniform3(-1000.0..1000.0f64),
        ages in proptest::array::uniform8(0.0..1e-3f64),
    ) {
        // Linear in time: f(t - a) = f - a fdot, w(t - a) = w - a wdot exactly; what the model
        // leaves out is the centripetal term's second order, a^2 wdot x (wdot x r).
        prop_assume!(Vector3::from(w).norm() > 3.0);
        let (sensors, clock) = chips();
        let est = MlEstimator::new(&sensors, &[0.05], GyroAxes::NONE, &[0.0; 3]).unwrap();
        let y: Vec<f64> = sensors
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let a = ages[clock[k]];
                let wa: [f64; 3] = core::array::from_fn(|i| w[i] - a * wd[i]);
                let fa: [f64; 3] = core::array::from_fn(|i| f[i] - a * fd[i]);
                output(s, &variables(&wa, &wd, &fa))
            })
            .collect();
        let sol = est
            .estimate_with_ages(&y, SampleAges::PerClock { ages: &ages, clock: &clock }, &[0.0; 3], &w)
            .unwrap();
        // The left-out term is a^2 d . (wdot x (wdot x r)) <= 1e-6 |wdot|^2 |r| (m/s^2), a rate
        // error of about that over |w| |r|, amplified where fdot takes part of the equations.
        let bound = 1e-9 + 2e-5 * Vector3::from(wd).norm_squared() / Vector3::from(w).norm();
        for i in 0..3 {
            prop_assert!((sol.omega[i] - w[i]).abs() < bound, "{:?} vs {:?}", sol.omega, w);
        }
        // fdot from the ages' spread: the same left-out term over the spread (s).
        let spread = ages.iter().cloned().fold(0.0, f64::max) - ages.iter().cloned().fold(1.0, f64::min);
        if spread > 2e-4 {
            let fbound = 1e-6 * (1.0 + Vector3::from(fd).norm() + Vector3::from(wd).norm_squared() / spread);
            for i in 0..3 {
                prop_assert!((sol.f_dot[i] - fd[i]).abs() < fbound, "{:?} vs {:?}", sol.f_dot, fd);
            }
        }
    }
}
