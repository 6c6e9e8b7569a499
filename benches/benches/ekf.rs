//! EKF step (one sample) for the Fig. 6 layout (N = 9), Edwan et al.'s 12-accelerometer layout
//! and a random 24-accelerometer layout: default options (trapezoid, second order), the
//! first-order Euler filter of Eqs. 40-45, a channel dropped on every sample (the equations
//! rebuilt per sample), a channel isolated (its equations kept), and a glitch every 100th
//! sample (screening).
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use gfimu_benches::{SplitMix, edwan, fig6};
use gfimu_core::ekf::{Ekf, EkfModel, EkfOptions, EkfSpec, Integration};
use gfimu_core::layout::Sensor;
use gfimu_core::model::{output, variables};
use std::hint::black_box;

/// 1024 noisy samples of a constant spin.
fn samples(s: &[Sensor], w: [f64; 3], sigma: f64, rng: &mut SplitMix) -> Vec<Vec<f64>> {
    let x = variables(&w, &[0.0; 3], &[0.1, -0.2, 9.8]);
    (0..1024)
        .map(|_| {
            s.iter()
                .map(|k| output(k, &x) + sigma * 1.7 * rng.uniform())
                .collect()
        })
        .collect()
}

fn bench_ekf(c: &mut Criterion) {
    let mut group = c.benchmark_group("ekf_step");
    let mut rng = SplitMix::new(7);
    let layouts = [
        ("fig6", fig6(1.0)),
        ("edwan12", edwan(0.05)),
        ("random24", rng.layout(24, 0.05)),
    ];
    let first_order = EkfOptions {
        integration: Integration::Euler,
        second_order: false,
        ..EkfOptions::default()
    };
    let w = [20.0, -3.0, 5.0];
    for (name, s) in &layouts {
        let sigma = vec![4e-3; s.len()];
        let data = samples(s, w, 4e-3, &mut rng);
        for (label, options) in [
            ("default", EkfOptions::default()),
            ("first_order_euler", first_order),
        ] {
            let mut spec = EkfSpec::new(1000.0, &sigma);
            spec.options = options;
            let model = EkfModel::new(s, &spec).unwrap();
            let mut ekf = Ekf::new(model, w, 1e-2).unwrap();
            group.bench_with_input(
                BenchmarkId::new(label, format!("{name}/N={}", s.len())),
                &data,
                |b, data| {
                    let mut i = 0;
                    b.iter(|| {
                        i = (i + 1) % data.len();
                        black_box(ekf.step(black_box(&data[i]), &[]).unwrap())
                    })
                },
            );
        }
        // One channel dropped on every sample: the Gram matrices rebuilt per sample.
        let mut dropped = data.clone();
        for row in &mut dropped {
            row[1] = f64::NAN;
        }
        // One channel isolated: a large bias on it from the start (its equations are kept).
        let mut biased = data.clone();
        for row in &mut biased {
            row[1] += 1.0;
        }
        // A glitch every 100th sample: screened and rejected.
        let mut glitches = data.clone();
        for row in glitches.iter_mut().step_by(100) {
            row[3] += 50.0;
        }
        for (label, data) in [
            ("one_dropped", &dropped),
            ("one_isolated", &biased),
            ("glitch_every_100", &glitches),
        ] {
            let model = EkfModel::new(s, &EkfSpec::new(1000.0, &sigma)).unwrap();
            let mut ekf = Ekf::new(model, w, 1e-2).unwrap();
            if label == "one_isolated" {
                for row in data.iter().take(200) {
                    ekf.step(row, &[]).unwrap();
                }
                if !ekf.isolated(1) {
                    // Fig. 6 has as many algebraic equations as rate axes: no redundancy to
                    // isolate a fault with.
                    continue;
                }
            }
            group.bench_with_input(
                BenchmarkId::new(label, format!("{name}/N={}", s.len())),
                data,
                |b, data| {
                    let mut i = 0;
                    b.iter(|| {
                        i = (i + 1) % data.len();
                        black_box(ekf.step(black_box(&data[i]), &[]).unwrap())
                    })
                },
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench_ekf);
criterion_main!(benches);
