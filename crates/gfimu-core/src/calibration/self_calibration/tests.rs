//! Self-calibration against simulated boards with known parameters.

use super::*;
use crate::calibration::gauge::impose;
use crate::interrupt::never;
use nalgebra::DVector;
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::SeedableRng;

const G: f64 = 9.81;
const DT: f64 = 0.016;

struct Opts {
    orientations: usize,
    per_interval: usize,
    n_dynamic: usize,
    static_sd: f64,
    dynamic_sd: f64,
    gyro_sd: f64,
    tau: f64,
    gyro_range: f64,
    holes: f64,
    seed: u64,
}

impl Default for Opts {
    fn default() -> Self {
        Opts {
            orientations: 14,
            per_interval: 150,
            n_dynamic: 2500,
            static_sd: 0.04,
            dynamic_sd: 0.05,
            gyro_sd: 0.005,
            tau: 4e-4,
            gyro_range: f64::INFINITY,
            holes: 0.0,
            seed: 1,
        }
    }
}

struct Sim {
    accel: Vec<f64>,
    gyro: Vec<f64>,
    truth: BoardParameters,
    setup: Setup,
    gyro_range: f64,
}

fn normal(rng: &mut Xoshiro256PlusPlus) -> f64 {
    StandardNormal.sample(rng)
}

fn nvec(rng: &mut Xoshiro256PlusPlus) -> Vec3 {
    Vec3::new(normal(rng), normal(rng), normal(rng))
}

/// The MIMU4444 geometry: 8 triads at (+-9.45, +-9.45, +-1) mm.
fn nominal() -> (Vec<Vec3>, Vec<Vec3>, Vec<usize>) {
    let l = 9.45e-3;
    let mut pos = Vec::new();
    for (x, y) in [(-l, l), (-l, -l), (l, l), (l, -l)] {
        pos.push(Vec3::new(x, y, 1e-3));
        pos.push(Vec3::new(x, y, -1e-3));
    }
    let mut dirs = Vec::new();
    let mut group = Vec::new();
    for p in 0..8 {
        for e in [Vec3::x(), Vec3::y(), Vec3::z()] {
            dirs.push(e);
            group.push(p);
        }
    }
    (pos, dirs, group)
}

/// Angular rate (sum of sinusoids) and its derivative.
struct Motion3 {
    amp: [[f64; 3]; 3],
    freq: [f64; 3],
    phase: [[f64; 3]; 3],
}

impl Motion3 {
    fn w(&self, t: f64) -> (Vec3, Vec3) {
        let mut w = Vec3::zeros();
        let mut a = Vec3::zeros();
        for c in 0..3 {
            let om = 2.0 * core::f64::consts::PI * self.freq[c];
            for ax in 0..3 {
                let arg = om * t + self.phase[c][ax];
                w[ax] += self.amp[c][ax] * arg.sin();
                a[ax] += self.amp[c][ax] * om * arg.cos();
            }
        }
        (w, a)
    }
}

fn simulate(o: &Opts) -> Sim {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(o.seed);
    let (pos, dirs, group) = nominal();
    let n = dirs.len();
    let g = 24;
    let gdirs: Vec<Vec3> = (0..8)
        .flat_map(|_| [Vec3::x(), Vec3::y(), Vec3::z()])
        .collect();
    let truth = BoardParameters {
        accel_vector: dirs
            .iter()
            .map(|d| d * (1.0 + 0.005 * normal(&mut rng)) + nvec(&mut rng) * 0.005)
            .collect(),
        accel_bias: (0..n).map(|_| 0.2 * normal(&mut rng)).collect(),
        position: pos.iter().map(|p| p + nvec(&mut rng) * 2e-4).collect(),
        gyro_vector: gdirs
            .iter()
            .map(|d| d * (1.0 + 0.01 * normal(&mut rng)) + nvec(&mut rng) * 0.005)
            .collect(),
        gyro_bias: (0..g).map(|_| 0.01 * normal(&mut rng)).collect(),
        gyro_delay: vec![o.tau],
    };
    let mut accel = Vec::new();
    let mut gyro = Vec::new();
    let mut intervals = Vec::new();
    let mut t0 = 0;
    for _ in 0..o.orientations {
        let f = nvec(&mut rng).normalize() * G;
        for _ in 0..o.per_interval {
            for j in 0..n {
                accel.push(
                    truth.accel_vector[j].dot(&f)
                        + truth.accel_bias[j]
                        + o.static_sd * normal(&mut rng),
                );
            }
            for i in 0..g {
                gyro.push(truth.gyro_bias[i] + o.gyro_sd * normal(&mut rng));
            }
        }
        intervals.push((t0, t0 + o.per_interval));
        t0 += o.per_interval;
    }
    let mut amp = [[0.0; 3]; 3];
    let mut phase = [[0.0; 3]; 3];
    for c in 0..3 {
        for ax in 0..3 {
            amp[c][ax] = 4.0 * normal(&mut rng);
            phase[c][ax] = 3.0 * normal(&mut rng);
        }
    }
    let mo = Motion3 {
        amp,
        freq: [0.4, 1.1, 2.3],
        phase,
    };
    for k in 0..o.n_dynamic {
        let t = k as f64 * DT;
        let (w, a) = mo.w(t);
        let s = Vec3::new(
            3.0 * (1.3 * t).sin(),
            3.0 * (0.7 * t).cos(),
            G + 2.0 * (2.1 * t).sin(),
        );
        for j in 0..n {
            let r = &truth.position[group[j]];
            let u = s + a.cross(r) + w.cross(&w.cross(r));
            let mut y = truth.accel_vector[j].dot(&u)
                + truth.accel_bias[j]
                + o.dynamic_sd * normal(&mut rng);
            if o.holes > 0.0 && normal(&mut rng) > o.holes {
                y = f64::NAN;
            }
            accel.push(y);
        }
        let (wd, _) = mo.w(t - o.tau);
        for i in 0..g {
            let mut y =
                truth.gyro_vector[i].dot(&wd) + truth.gyro_bias[i] + o.gyro_sd * normal(&mut rng);
            if y.abs() >= o.gyro_range {
                y = o.gyro_range * y.signum();
            }
            if o.holes > 0.0 && normal(&mut rng) > o.holes {
                y = f64::NAN;
            }
            gyro.push(y);
        }
    }
    let setup = Setup {
        intervals,
        accel_group: group,
        gyro_delay_group: vec![0; g],
        start: BoardParameters {
            accel_vector: dirs.clone(),
            accel_bias: vec![0.0; n],
            position: pos.clone(),
            gyro_vector: gdirs.clone(),
            gyro_bias: vec![0.0; g],
            gyro_delay: vec![0.0],
        },
        reference: GaugeReference {
            accel_direction: dirs,
            position: pos,
            gyro_vector: gdirs,
            position_class: vec![0; 8],
        },
        estimate: Estimate {
            accel_vector: true,
            position: true,
            gyro_vector: true,
            gyro_delay: true,
            dynamic: true,
        },
        scale_gauge: ScaleGauge::GyroGain,
        gravity: G,
        max_iterations: 60,
        tolerance: 1e-12,
        variance_rounds: 6,
        min_rich_samples: 200,
    };
    Sim {
        accel,
        gyro,
        truth,
        setup,
        gyro_range: o.gyro_range,
    }
}

fn recording(sim: &Sim) -> Recording<'_> {
    Recording {
        accel: &sim.accel,
        n_accel: 24,
        accel_range: f64::INFINITY,
        gyro: &sim.gyro,
        n_gyro: 24,
        gyro_range: sim.gyro_range,
    }
}

/// The parameter vector (free entries) of `p`.
fn flatten(ix: &ParameterIndex, p: &BoardParameters) -> DVector<f64> {
    let mut v = DVector::zeros(ix.len);
    let put3 = |v: &mut DVector<f64>, i: &Option<usize>, x: &Vec3| {
        if let Some(i) = *i {
            v[i] = x.x;
            v[i + 1] = x.y;
            v[i + 2] = x.z;
        }
    };
    for (i, x) in ix.accel_vector.iter().zip(&p.accel_vector) {
        put3(&mut v, i, x);
    }
    for (i, x) in ix.position.iter().zip(&p.position) {
        put3(&mut v, i, x);
    }
    for (i, x) in ix.gyro_vector.iter().zip(&p.gyro_vector) {
        put3(&mut v, i, x);
    }
    for (i, x) in ix.accel_bias.iter().zip(&p.accel_bias) {
        if let Some(i) = *i {
            v[i] = *x;
        }
    }
    for (i, x) in ix.gyro_bias.iter().zip(&p.gyro_bias) {
        if let Some(i) = *i {
            v[i] = *x;
        }
    }
    for (i, x) in ix.gyro_delay.iter().zip(&p.gyro_delay) {
        if let Some(i) = *i {
            v[i] = *x;
        }
    }
    v
}

/// Normalised errors and the Mahalanobis distance of the estimate from the truth (the truth
/// moved into the estimate's gauge).
fn check_against_truth(sim: &Sim, cal: &Calibration) -> (f64, usize, f64) {
    let mut truth = sim.truth.clone();
    impose(
        &cal.gauges,
        &sim.setup.reference,
        &cal.index,
        &mut truth,
        &mut [],
        &mut [],
    );
    let e = flatten(&cal.index, &cal.parameters) - flatten(&cal.index, &truth);
    let cov = &cal.fisher.covariance;
    assert!(cal.fisher.identifiable.iter().all(|&x| x));
    let mut zmax: f64 = 0.0;
    for i in 0..e.len() {
        zmax = zmax.max(e[i].abs() / cov[(i, i)].sqrt());
    }
    let eig = cov.clone().symmetric_eigen();
    let lmax = eig.eigenvalues.max();
    let (mut d2, mut dof) = (0.0, 0);
    for k in 0..e.len() {
        let l = eig.eigenvalues[k];
        if l > 1e-12 * lmax {
            d2 += eig.eigenvectors.column(k).dot(&e).powi(2) / l;
            dof += 1;
        }
    }
    (d2, dof, zmax)
}

#[test]
fn an_interrupted_calibration_stops_with_interrupted_at_every_stage() {
    let sim = simulate(&Opts {
        n_dynamic: 800,
        ..Opts::default()
    });
    let rec = recording(&sim);
    // Count the checks of a whole fit, then stop at the first and a middle one.
    let mut total = 0usize;
    calibrate_with(&rec, &sim.setup, &mut || {
        total += 1;
        true
    })
    .unwrap();
    // A check per iteration, and per 64 dynamic samples of each pass over them.
    let cal = calibrate(&rec, &sim.setup).unwrap();
    assert!(!cal.dynamic_samples.is_empty());
    assert!(
        total > cal.iterations * (cal.dynamic_samples.len() / 64),
        "{total} checks"
    );
    for stop_at in [1, total / 2] {
        let mut calls = 0usize;
        let e = calibrate_with(&rec, &sim.setup, &mut || {
            calls += 1;
            calls < stop_at
        })
        .unwrap_err();
        assert_eq!(e, crate::Error::Interrupted);
        assert_eq!(calls, stop_at, "the fit went on after its check said stop");
    }
}

#[test]
fn recovers_a_simulated_board_within_its_fisher_std() {
    let sim = simulate(&Opts::default());
    let cal = calibrate(&recording(&sim), &sim.setup).unwrap();
    assert!(cal.converged);
    assert!(cal.gauges.rotation && cal.gauges.translation);
    assert_eq!(cal.gauges.scale, Some(ScaleGauge::GyroGain));
    assert_eq!(cal.fisher.null_directions, 0);
    let (d2, dof, zmax) = check_against_truth(&sim, &cal);
    assert_eq!(dof, cal.index.len - cal.gauges.count());
    // chi-square with `dof` degrees of freedom: mean dof, sd sqrt(2 dof)
    let sd = (2.0 * dof as f64).sqrt();
    assert!(
        (d2 - dof as f64).abs() < 5.0 * sd,
        "Mahalanobis {d2} for {dof} dof"
    );
    assert!(zmax < 5.0, "largest normalised error {zmax}");
    // The variance components come out at the simulated noise.
    for &s in &cal.accel_dynamic_sd {
        assert!((s / 0.05 - 1.0).abs() < 0.1, "{s}");
    }
    for &s in &cal.gyro_dynamic_sd {
        assert!(
            (s / 0.005 - 1.0).abs() < 0.1,
            "{s} {:?}",
            cal.gyro_dynamic_sd
        );
    }
    assert!((cal.static_variance_factor - 1.0).abs() < 0.5);
}

#[test]
fn saturated_and_missing_samples_are_left_out() {
    let sim = simulate(&Opts {
        gyro_range: 9.0,
        holes: 2.5, // about 0.6 % of the samples missing
        seed: 2,
        ..Opts::default()
    });
    let sat = sim.gyro.iter().filter(|v| v.abs() >= 9.0).count();
    assert!(sat > 1000, "{sat} saturated");
    let cal = calibrate(&recording(&sim), &sim.setup).unwrap();
    assert!(cal.converged);
    let (d2, dof, zmax) = check_against_truth(&sim, &cal);
    let sd = (2.0 * dof as f64).sqrt();
    assert!((d2 - dof as f64).abs() < 5.0 * sd, "{d2} {dof}");
    assert!(zmax < 5.0, "{zmax}");
}

#[test]
fn static_only_calibrates_the_accelerometers_and_gyro_biases() {
    let mut sim = simulate(&Opts {
        n_dynamic: 0,
        seed: 3,
        ..Opts::default()
    });
    sim.setup.estimate.dynamic = false;
    let cal = calibrate(&recording(&sim), &sim.setup).unwrap();
    assert!(cal.gauges.rotation && !cal.gauges.translation && cal.gauges.scale.is_none());
    assert!(cal.index.position.iter().all(|i| i.is_none()));
    assert!(cal.index.gyro_vector.iter().all(|i| i.is_none()));
    assert!(cal.dynamic_samples.is_empty());
    assert_eq!(cal.parameters.position, sim.setup.start.position);
    let (d2, dof, zmax) = check_against_truth(&sim, &cal);
    let sd = (2.0 * dof as f64).sqrt();
    assert!((d2 - dof as f64).abs() < 5.0 * sd, "{d2} {dof}");
    assert!(zmax < 5.0, "{zmax}");
}

#[test]
fn gradient_is_that_of_the_reduced_cost() {
    // d/dtheta of min_locals cost = -2 g (the Schur-complemented gradient), checked by
    // central differences at a point away from the optimum.
    let sim = simulate(&Opts {
        n_dynamic: 400,
        seed: 4,
        ..Opts::default()
    });
    let rec = recording(&sim);
    let Prepared {
        prob,
        params,
        mut forces,
        mut motion,
    } = prepare(&rec, &sim.setup, &mut never()).unwrap();
    let ne = prob
        .normal_equations(&params, &forces, &motion, &mut never())
        .unwrap();
    let reduced = |delta: &DVector<f64>, f: &mut Vec<Vec3>, m: &mut Vec<Motion>| -> f64 {
        let q = prob.apply_step(&params, delta);
        let mut f2 = f.clone();
        let mut m2 = m.clone();
        prob.refine_locals(&q, &mut f2, &mut m2, &mut never())
            .unwrap();
        prob.cost(&q, &f2, &m2, &mut never()).unwrap()
    };
    let p = prob.index.len;
    let picks = [
        prob.index.accel_vector[5].unwrap(),
        prob.index.accel_bias[7].unwrap(),
        prob.index.position[3].unwrap() + 2,
        prob.index.position[6].unwrap(),
        prob.index.gyro_vector[4].unwrap() + 1,
        prob.index.gyro_bias[9].unwrap(),
        prob.index.gyro_delay[0].unwrap(),
    ];
    for &i in &picks {
        let h = 1e-4 / ne.s[(i, i)].sqrt();
        let mut d = DVector::zeros(p);
        d[i] = h;
        let cp = reduced(&d, &mut forces, &mut motion);
        d[i] = -h;
        let cm = reduced(&d, &mut forces, &mut motion);
        let num = (cp - cm) / (2.0 * h);
        let want = -2.0 * ne.g[i];
        assert!(
            (num - want).abs() < 1e-4 * want.abs().max(1.0),
            "parameter {i}: numerical {num}, Schur {want}"
        );
    }
}

#[test]
fn information_is_the_curvature_of_the_reduced_cost() {
    // Nearly noise-free data at the true parameters: min_locals cost(theta + h v) - cost(theta)
    // = h^2 v^T S v to second order (the residual curvature terms are of the noise's size).
    let mut sim = simulate(&Opts {
        n_dynamic: 400,
        static_sd: 1e-7,
        dynamic_sd: 1e-7,
        gyro_sd: 1e-8,
        tau: 0.0,
        seed: 5,
        ..Opts::default()
    });
    sim.setup.start = sim.truth.clone();
    let rec = recording(&sim);
    let Prepared {
        prob,
        params,
        forces,
        motion,
    } = prepare(&rec, &sim.setup, &mut never()).unwrap();
    let ne = prob
        .normal_equations(&params, &forces, &motion, &mut never())
        .unwrap();
    let c0 = prob.cost(&params, &forces, &motion, &mut never()).unwrap();
    // The normal equations accumulate the same cost over the same rows.
    assert!((ne.cost - c0).abs() <= 1e-10 * c0, "{} vs {c0}", ne.cost);
    let p = prob.index.len;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
    for _ in 0..4 {
        let v = DVector::from_fn(p, |i, _| normal(&mut rng) / ne.s[(i, i)].sqrt().max(1e-300));
        let h = 100.0;
        let q = prob.apply_step(&params, &(&v * h));
        let mut f2 = forces.clone();
        let mut m2 = motion.clone();
        prob.refine_locals(&q, &mut f2, &mut m2, &mut never())
            .unwrap();
        let c = prob.cost(&q, &f2, &m2, &mut never()).unwrap() - c0;
        let quad = h * h * (v.transpose() * &ne.s * &v)[(0, 0)];
        assert!(
            (c - quad).abs() < 1e-2 * quad,
            "cost {c} vs quadratic form {quad}"
        );
    }
}

/// The simulated board with one position per channel, the channels of each axis one class.
fn per_channel(sim: &mut Sim) {
    let group = sim.setup.accel_group.clone();
    sim.setup.accel_group = (0..24).collect();
    sim.setup.start.position = group.iter().map(|&q| sim.setup.start.position[q]).collect();
    sim.setup.reference.position = group
        .iter()
        .map(|&q| sim.setup.reference.position[q])
        .collect();
    sim.setup.reference.position_class = (0..24).map(|j| j % 3).collect();
    sim.truth.position = group.iter().map(|&q| sim.truth.position[q]).collect();
}

#[test]
fn one_position_per_channel_with_an_origin_per_axis() {
    let mut sim = simulate(&Opts {
        seed: 6,
        ..Opts::default()
    });
    per_channel(&mut sim);
    let cal = calibrate(&recording(&sim), &sim.setup).unwrap();
    assert!(cal.converged);
    assert_eq!(cal.gauges.classes, 3);
    assert_eq!(cal.gauges.count(), 3 + 9 + 1);
    let (d2, dof, zmax) = check_against_truth(&sim, &cal);
    let sd = (2.0 * dof as f64).sqrt();
    assert!((d2 - dof as f64).abs() < 5.0 * sd, "{d2} {dof}");
    assert!(zmax < 5.0, "{zmax}");
}

#[test]
fn a_class_without_data_in_motion_falls_back_to_one_origin() {
    let mut sim = simulate(&Opts {
        seed: 7,
        n_dynamic: 800,
        ..Opts::default()
    });
    per_channel(&mut sim);
    let n_static = 14 * 150;
    for t in n_static..sim.accel.len() / 24 {
        for j in (2..24).step_by(3) {
            sim.accel[t * 24 + j] = f64::NAN;
        }
    }
    let cal = calibrate(&recording(&sim), &sim.setup).unwrap();
    assert_eq!(cal.gauges.classes, 1);
    assert!(
        cal.index
            .position
            .iter()
            .skip(2)
            .step_by(3)
            .all(|i| i.is_none())
    );
}
