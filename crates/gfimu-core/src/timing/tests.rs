#![allow(clippy::needless_range_loop)]

use super::*;

/// A small deterministic noise stream (uniform in [-1, 1)).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

const RATES: [f64; 8] = [-2.546, -2.249, -0.333, -2.452, 0.828, -0.037, 1.120, -0.649];
const PHASES: [f64; 8] = [0.13, 0.35, 0.07, 0.56, 0.93, 0.76, 0.82, 0.63];

fn truth() -> ClockModel {
    ClockModel::new(1e-3, 0.0, RATES.to_vec(), PHASES.to_vec())
        .unwrap()
        .with_drift(vec![0.0, 30.0, 60.0], vec![0.0, 0.08, -0.02])
        .unwrap()
}

/// A rate with content up to 25 Hz, rad/s (and its derivative), in the body frame.
fn omega(t: f64) -> Vec3 {
    let mut w = Vec3::zeros();
    for (i, (f, a)) in [
        (0.7, 12.0),
        (2.3, 8.0),
        (5.1, 5.0),
        (11.0, 2.0),
        (23.0, 0.8),
    ]
    .iter()
    .enumerate()
    {
        for ax in 0..3 {
            let ph = 1.3 * i as f64 + 2.1 * ax as f64;
            w[ax] += a * (TAU * f * t + ph).sin() * (1.0 + 0.3 * ax as f64);
        }
    }
    w
}

/// A specific force with content up to 60 Hz (folded at 62.5 Hz), m/s^2.
fn force(t: f64) -> Vec3 {
    let mut s = Vec3::new(0.0, 0.0, 9.81);
    for (i, (f, a)) in [
        (0.9, 6.0),
        (3.7, 4.0),
        (13.0, 2.0),
        (41.0, 1.5),
        (57.0, 1.0),
    ]
    .iter()
    .enumerate()
    {
        for ax in 0..3 {
            let ph = 0.7 * i as f64 + 1.9 * ax as f64;
            s[ax] += a * (TAU * f * t + ph).cos();
        }
    }
    s
}

fn times(n: usize) -> Vec<f64> {
    (0..n).map(|i| i as f64 / 62.5).collect()
}

fn gyro_data(t: &[f64], model: &ClockModel, sd: f64) -> ClockData {
    let mut rng = Lcg(7);
    let m = 24;
    let mut y = vec![0.0; t.len() * m];
    for (r, &tt) in t.iter().enumerate() {
        for c in 0..8 {
            let w = omega(tt - model.age(c, tt));
            for a in 0..3 {
                y[r * m + 3 * c + a] = w[a] + sd * rng.next();
            }
        }
    }
    let mut common = vec![0.0; m * 3];
    let mut dirs = vec![0.0; m * 3];
    for j in 0..m {
        common[j * 3 + j % 3] = 1.0;
        dirs[j * 3 + j % 3] = 1.0;
    }
    let clock: Vec<usize> = (0..m).map(|j| j / 3).collect();
    let valid = vec![true; t.len()];
    ClockData::new(
        t,
        &y,
        &valid,
        m,
        &common,
        3,
        &dirs,
        &clock,
        0,
        (0.02f64 / 600.0).powi(2),
    )
    .unwrap()
}

const POS: [[f64; 3]; 8] = [
    [-0.00945, 0.00945, 0.001],
    [-0.00945, 0.00945, -0.001],
    [-0.00945, -0.00945, 0.001],
    [-0.00945, -0.00945, -0.001],
    [0.00945, 0.00945, 0.001],
    [0.00945, 0.00945, -0.001],
    [0.00945, -0.00945, 0.001],
    [0.00945, -0.00945, -0.001],
];

/// The 24 accelerometer channels of the board at the ages of `model` (at the record time
/// with `None`), with noise `sd`; the free rigid-body model (12 columns), the directions and
/// the clocks.
#[allow(clippy::type_complexity)]
fn accel_samples(
    t: &[f64],
    model: Option<&ClockModel>,
    sd: f64,
) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<usize>) {
    let mut rng = Lcg(11);
    let m = 24;
    let h = 1e-6;
    let mut y = vec![0.0; t.len() * m];
    for (r, &tt) in t.iter().enumerate() {
        for c in 0..8 {
            let ts = tt - model.map_or(0.0, |md| md.age(c, tt));
            let w = omega(ts);
            let wd = (omega(ts + h) - omega(ts - h)) / (2.0 * h);
            let p = Vec3::new(POS[c][0], POS[c][1], POS[c][2]);
            let f = force(ts) + wd.cross(&p) + w.cross(&w.cross(&p));
            for a in 0..3 {
                y[r * m + 3 * c + a] = f[a] + sd * rng.next();
            }
        }
    }
    // The free rigid-body model d . (s + W r): 12 columns.
    let mut common = vec![0.0; m * 12];
    let mut dirs = vec![0.0; m * 3];
    for j in 0..m {
        let (c, a) = (j / 3, j % 3);
        common[j * 12 + a] = 1.0;
        for b in 0..3 {
            common[j * 12 + 3 + 3 * a + b] = POS[c][b];
        }
        dirs[j * 3 + a] = 1.0;
    }
    let clock: Vec<usize> = (0..m).map(|j| j / 3).collect();
    (y, common, dirs, clock)
}

fn accel_data(t: &[f64], model: &ClockModel, sd: f64) -> ClockData {
    let (y, common, dirs, clock) = accel_samples(t, Some(model), sd);
    let valid = vec![true; t.len()];
    ClockData::new(t, &y, &valid, 24, &common, 12, &dirs, &clock, 0, 0.0).unwrap()
}

fn age_error(fit: &ClockModel, truth: &ClockModel, t: &[f64]) -> f64 {
    let mut worst: f64 = 0.0;
    let mut s = 0.0;
    for &tt in t {
        for c in 0..8 {
            let d = age_difference(fit.age(c, tt), truth.age(c, tt), 1e-3);
            s += d * d;
            worst = worst.max(d.abs());
        }
    }
    (s / (8 * t.len()) as f64).sqrt()
}

#[test]
fn ages_follow_the_sawtooth_equation() {
    let m = truth();
    for &t in &[0.0, 0.37, 12.5, 29.9, 45.0, 75.0] {
        let d = if t <= 30.0 {
            0.08 * t / 30.0
        } else if t <= 60.0 {
            0.08 - 0.1 * (t - 30.0) / 30.0
        } else {
            -0.02
        };
        assert!((m.drift_at(t) - d).abs() < 1e-15);
        for c in 0..8 {
            let cyc = PHASES[c] + RATES[c] * t + d;
            let want = 1e-3 * (cyc - cyc.floor());
            assert!((m.age(c, t) - want).abs() < 1e-15, "{c} {t}");
            assert!((0.0..1e-3).contains(&m.age(c, t)));
        }
    }
    let t = [0.0, 1.0, 2.0];
    let mut out = vec![0.0; 24];
    m.ages_into(&t, &mut out).unwrap();
    assert_eq!(out[8 + 3], m.age(3, 1.0));
    assert!(m.ages_into(&t, &mut [0.0; 5]).is_err());
    assert!(ClockModel::new(0.0, 0.0, vec![1.0], vec![0.0]).is_err());
    assert!(ClockModel::new(1e-3, 0.0, vec![1.0], vec![0.0, 1.0]).is_err());
    assert!(
        ClockModel::new(1e-3, 0.0, vec![1.0], vec![0.0])
            .unwrap()
            .with_drift(vec![1.0, 1.0], vec![0.0, 0.0])
            .is_err()
    );
}

#[test]
fn the_cost_is_the_least_squares_residual_of_a_direct_fit() {
    // One record, the cost against an explicit least squares over x of |e + sum a_c U_c x|^2.
    let model = truth();
    let t = times(40);
    let d = gyro_data(&t, &model, 0.0);
    let ages: Vec<f64> = (0..8).map(|c| model.age(c, t[20])).collect();
    let (cost, x) = d.record_cost(20, &ages);
    // Direct: e = y - mean per axis; column c of the design: chip c's axes times x, centred.
    let mut rng = Lcg(3);
    let mut best = f64::INFINITY;
    for _ in 0..200 {
        let xt = x + Vec3::new(rng.next(), rng.next(), rng.next()) * 5.0;
        let (nm, _) = d.normal(20, &ages);
        let mut ah = Vec3::zeros();
        for c in 0..8 {
            ah += d.h[20 * 8 + c] * ages[c];
        }
        let v = d.ee[20]
            + 2.0 * xt.dot(&ah)
            + xt.dot(&((nm - Mat3::identity() * d.ridge) * xt))
            + d.ridge * (xt - d.start[20]).norm_squared();
        best = best.min(v);
    }
    assert!(cost <= best + 1e-12);
    // x is the angular acceleration, to the model's first order in the ages (the second-order
    // term a^2 wddot / 2 of the 11 and 23 Hz content is a few per cent of a wdot here).
    let h = 1e-6;
    let wd = (omega(t[20] + h) - omega(t[20] - h)) / (2.0 * h);
    assert!((x - wd).norm() < 0.05 * wd.norm(), "{x} {wd}");
}

#[test]
fn gyros_give_the_ages_within_five_microseconds_of_a_tenth_of_a_period() {
    let model = truth();
    let t = times(62 * 60);
    let d = gyro_data(&t, &model, 0.01);
    let fit = fit_clocks(&d, &ClockOptions::default()).unwrap();
    let err = age_error(&fit.model, &model, &t);
    assert!(err < 0.05e-3, "age error {err}");
    for c in 0..8 {
        assert!(
            (fit.model.rate[c] - RATES[c]).abs() < 3.0 * fit.rate_std[c] + 1e-3,
            "{c}"
        );
        assert!(fit.rate_std[c] > 0.0 && fit.rate_std[c] < 0.01);
    }
    assert!(fit.residual.0 < 0.2 * fit.residual.1);
}

#[test]
fn accelerometers_track_the_phases_from_known_rate_offsets() {
    let model = truth();
    let t = times(62 * 40);
    let d = accel_data(&t, &model, 0.01);
    let mean = RATES.iter().sum::<f64>() / 8.0;
    let offsets: Vec<f64> = RATES.iter().map(|r| r - mean).collect();
    let fit = track_clocks(&d, &offsets, mean + 0.04, &ClockOptions::default()).unwrap();
    let err = age_error(&fit.model, &model, &t);
    assert!(err < 0.05e-3, "age error {err}");
    // Wrong phases do not explain the data.
    let wrong = ClockModel::new(
        1e-3,
        0.0,
        RATES.to_vec(),
        PHASES.iter().map(|p| p + 0.4).collect(),
    )
    .unwrap();
    let wa = model_ages(&wrong, &t);
    let ra = model_ages(&fit.model, &t);
    let (fitted, wrong) = (
        d.residual_power(&ra).unwrap(),
        d.residual_power(&wa).unwrap(),
    );
    let without = d.residual_power_without();
    assert!(
        fitted < 0.9 * wrong && fitted < 0.9 * without,
        "{fitted} {wrong} {without}"
    );
    let truth_ages = model_ages(&model, &t);
    assert!(fitted <= 1.05 * d.residual_power(&truth_ages).unwrap());
}

/// Calls of `keep_going` in a fit (it never stops), and the fit stopped at call `stop`.
fn checked<T: PartialEq + core::fmt::Debug>(
    fit: impl Fn(KeepGoing<'_>) -> Result<T>,
    plain: T,
) -> usize {
    let mut calls = 0;
    let all = fit(&mut || {
        calls += 1;
        true
    });
    assert_eq!(
        all.unwrap(),
        plain,
        "a check that never stops changes nothing"
    );
    for stop in [1, calls / 2] {
        let mut n = 0;
        let got = fit(&mut || {
            n += 1;
            n < stop
        });
        assert_eq!(
            got.err(),
            Some(Error::Interrupted),
            "stopped at call {stop} of {calls}"
        );
        assert_eq!(n, stop, "no check after the one that said stop");
    }
    calls
}

#[test]
fn the_fits_stop_when_told_and_check_often() {
    let model = truth();
    let t = times(62 * 10);
    let opts = ClockOptions::default();
    let d = gyro_data(&t, &model, 0.01);
    let calls = checked(
        |k| fit_clocks_with(&d, &opts, k),
        fit_clocks(&d, &opts).unwrap(),
    );
    // The first round's rate search alone is 5001 rates x 620 records x 8 clocks: checked at
    // least once per clock and round, and per window of the refinement.
    let windows = windows(&d, opts.window).len();
    assert!(calls >= 8 * opts.rounds + 2 * windows, "{calls}");
    let d = accel_data(&t, &model, 0.01);
    let mean = RATES.iter().sum::<f64>() / 8.0;
    let offsets: Vec<f64> = RATES.iter().map(|r| r - mean).collect();
    let calls = checked(
        |k| track_clocks_with(&d, &offsets, mean, &opts, k),
        track_clocks(&d, &offsets, mean, &opts).unwrap(),
    );
    assert!(calls >= ANCHORS * windows, "{calls}");
}

#[test]
fn bad_input_is_an_error() {
    let t = times(10);
    let y = vec![0.0; 10 * 3];
    let ok = vec![true; 10];
    let common = [1.0, 1.0, 1.0];
    let dirs = [1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0];
    assert!(ClockData::new(&t, &y[..29], &ok, 3, &common, 1, &dirs, &[0, 1, 2], 0, 0.0).is_err());
    assert!(ClockData::new(&t, &y, &ok, 3, &common, 1, &dirs, &[0, 1, 2], 0, 0.0).is_err()); // start_from
    assert!(ClockData::new(&t, &y, &ok, 3, &common, 1, &dirs, &[0, 1, 2], 0, -1.0).is_err());
    let opts = ClockOptions {
        window: 0.0,
        ..ClockOptions::default()
    };
    assert!(opts.check().is_err());
}

#[test]
fn tracking_follows_offsets_and_a_common_rate_that_moved() {
    // The recording's rate offsets differ from the given ones by up to 0.02 cycles/s (1.6
    // cycles over the 80 s) and its common rate by 0.15 cycles/s.
    const MOVED: [f64; 8] = [-0.018, -0.008, 0.013, 0.004, -0.008, -0.012, 0.011, 0.018];
    let rates: Vec<f64> = RATES.iter().zip(MOVED).map(|(r, m)| r + m).collect();
    let model = ClockModel::new(1e-3, 0.0, rates, PHASES.to_vec())
        .unwrap()
        .with_drift(vec![0.0, 40.0, 80.0], vec![0.0, 0.1, -0.05])
        .unwrap();
    let t = times(62 * 80);
    let d = accel_data(&t, &model, 0.01);
    let mean = RATES.iter().sum::<f64>() / 8.0;
    let offsets: Vec<f64> = RATES.iter().map(|r| r - mean).collect();
    let fit = track_clocks(&d, &offsets, mean - 0.15, &ClockOptions::default()).unwrap();
    let err = age_error(&fit.model, &model, &t);
    assert!(err < 0.05e-3, "age error {err}");
    // The given offsets held fixed (each clock's phase from the start, no rate of its own)
    // miss by much more.
    let held = ClockModel::new(
        1e-3,
        0.0,
        offsets.iter().map(|o| o + mean).collect(),
        PHASES.to_vec(),
    )
    .unwrap();
    assert!(age_error(&held, &model, &t) > 0.2e-3);
}

#[test]
fn clock_costs_are_the_record_costs() {
    let model = truth();
    let t = times(200);
    let d = accel_data(&t, &model, 0.01);
    let ages = model_ages(&model, &t);
    let records: Vec<usize> = (5..60).collect();
    let alt = |i: usize, j: usize| 1e-4 * ((i * 7 + j * 3) % 10) as f64;
    let mut out = vec![0.0; 4];
    for c in [0, 3, 7] {
        d.clock_costs(&records, &ages, c, alt, &mut out);
        for (j, &got) in out.iter().enumerate() {
            let direct: f64 = records
                .iter()
                .enumerate()
                .map(|(i, &r)| {
                    let mut a = ages[r * 8..(r + 1) * 8].to_vec();
                    a[c] = alt(i, j);
                    d.record_cost(r, &a).0
                })
                .sum();
            assert!(
                (got - direct).abs() <= 1e-9 * direct.abs().max(1e-12),
                "{c} {j}: {got} {direct}"
            );
        }
    }
}

#[test]
fn channels_moved_to_the_record_time() {
    let model = truth();
    let t = times(62 * 5);
    let (y, common, dirs, clock) = accel_samples(&t, Some(&model), 0.0);
    let (at_t, ..) = accel_samples(&t, None, 0.0);
    let valid = vec![true; t.len()];
    let d = ClockData::new(&t, &y, &valid, 24, &common, 12, &dirs, &clock, 0, 0.0).unwrap();
    let ages = model_ages(&model, &t);
    let moved = d.at_record_time(&y, &dirs, &clock, &ages).unwrap();
    let err = |v: &[f64]| {
        (v.iter()
            .zip(&at_t)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / v.len() as f64)
            .sqrt()
    };
    // The exact first-order correction of the specific force: what is left is the
    // rotational part's (a |d/dt (W r)|) and the second order.
    let h = 1e-6;
    let exact: Vec<f64> = (0..y.len())
        .map(|i| {
            let (r, j) = (i / 24, i % 24);
            let fdot = (force(t[r] + h) - force(t[r] - h)) / (2.0 * h);
            y[i] + ages[r * 8 + clock[j]] * fdot[j % 3]
        })
        .collect();
    let (before, after, best) = (err(&y), err(&moved), err(&exact));
    // Here 0.278 m/s^2 before, 0.149 with the exact specific force, 0.206 fitted: this
    // motion's rotational part is large (content up to 23 Hz at 1.3 cm), and part of it
    // leaks into the fitted rate of change.
    assert!(
        after < 0.8 * before && after < 1.5 * best,
        "{before} {after} {best}"
    );
    // Each channel moved by its own clock's age along its direction times one x per record.
    let x = d.rate_of_change(&ages).unwrap();
    for r in [3, 100, 250] {
        for j in [0, 7, 23] {
            let c = clock[j];
            let expected = y[r * 24 + j] + ages[r * 8 + c] * x[3 * r + j % 3];
            assert!((moved[r * 24 + j] - expected).abs() < 1e-12);
        }
    }
    // Wrong ages move them the wrong way.
    let wrong: Vec<f64> = ages.iter().map(|a| 1e-3 - a).collect();
    let x_wrong = d.at_record_time(&y, &dirs, &clock, &wrong).unwrap();
    assert!(err(&x_wrong) > 0.8 * before);
    assert!(d.at_record_time(&y[1..], &dirs, &clock, &ages).is_err());
}

#[test]
fn the_rotational_rate_of_change_is_the_centripetal_term_differenced() {
    let pos = [[0.01, -0.004, 0.002], [-0.007, 0.009, -0.001]];
    let dir = [[0.6, 0.0, 0.8], [0.0, 1.0, 0.0]];
    // w(t) = w0 + wd t exactly (no wddot): the derivative of d . (w x (w x r)) at t = 0.
    let (w0, wd) = (Vec3::new(3.0, -20.0, 7.0), Vec3::new(150.0, 40.0, -300.0));
    let centripetal = |t: f64, j: usize| {
        let w = w0 + wd * t;
        let p = Vec3::from(pos[j]);
        Vec3::from(dir[j]).dot(&w.cross(&w.cross(&p)))
    };
    let h = 1e-6;
    let v = rotational_rate_of_change(&pos, &dir, w0.as_slice(), wd.as_slice()).unwrap();
    for j in 0..2 {
        let numeric = (centripetal(h, j) - centripetal(-h, j)) / (2.0 * h);
        assert!(
            (v[j] - numeric).abs() < 1e-6 * numeric.abs().max(1.0),
            "{} {numeric}",
            v[j]
        );
    }
    let nan = rotational_rate_of_change(&pos, &dir, &[f64::NAN, 0.0, 0.0], &[0.0; 3]).unwrap();
    assert_eq!(nan, vec![0.0, 0.0]);
    assert!(rotational_rate_of_change(&pos, &dir[..1], w0.as_slice(), wd.as_slice()).is_err());
}
