//! Placement design: candidate scoring throughput (12 sensors), Cramér-Rao bound, ML estimate
//! (one sample of 12 sensors, and a series on the 24-channel MIMU4444 board).
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use gfimu_benches::{SplitMix, flatten, mimu4444_board};
use gfimu_core::crb::cramer_rao_bound;
use gfimu_core::design::{Metric, Objective, Requirement, score, score_batch};
use gfimu_core::estimators::Prior;
use gfimu_core::interrupt::never;
use gfimu_core::layout::{GyroAxes, Sensor};
use gfimu_core::ml::{MlEstimator, MlSolution};
use gfimu_core::model::{output, variables};
use gfimu_core::timing::{ClockModel, SampleAges};
use std::hint::black_box;

fn bench_design(c: &mut Criterion) {
    let mut group = c.benchmark_group("design");
    let mut rng = SplitMix::new(7);
    let layouts: Vec<_> = (0..1024).map(|_| rng.layout(12, 0.1)).collect();
    let objective = Objective::single(Metric::Gdop);
    group.throughput(Throughput::Elements(1));
    group.bench_function(BenchmarkId::new("score_gdop_full_rank", 12), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % layouts.len();
            black_box(
                score(
                    black_box(&layouts[i]),
                    GyroAxes::NONE,
                    &objective,
                    &Requirement::FULL_RANK,
                )
                .unwrap(),
            )
        })
    });
    // The batch entry point, as the Python `score` calls it (validation included).
    let (pos, dir) = flatten(&layouts);
    let mut out = vec![0.0; layouts.len()];
    group.throughput(Throughput::Elements(layouts.len() as u64));
    group.bench_function(BenchmarkId::new("score_batch_1024", 12), |b| {
        b.iter(|| {
            score_batch(
                &pos,
                &dir,
                12,
                GyroAxes::NONE,
                &objective,
                &Requirement::FULL_RANK,
                &mut out,
            )
            .unwrap();
            black_box(&out);
        })
    });
    group.throughput(Throughput::Elements(1));
    let w = [3.0, -1.0, 7.0];
    group.bench_function(BenchmarkId::new("crb", 12), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % layouts.len();
            black_box(
                cramer_rao_bound(
                    black_box(&layouts[i]),
                    &w,
                    &[0.01],
                    GyroAxes::NONE,
                    &[0.0; 3],
                )
                .unwrap(),
            )
        })
    });
    let lay = &layouts[0];
    let est = MlEstimator::new(lay, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap();
    let x = variables(&w, &[0.1, 0.2, 0.3], &[0.0, 0.0, -9.8]);
    let y: Vec<f64> = lay.iter().map(|s| output(s, &x)).collect();
    group.bench_function(BenchmarkId::new("ml_sample", 12), |b| {
        b.iter(|| {
            black_box(
                est.estimate(black_box(&y), &[0.0; 3], &[3.1, -1.0, 6.9])
                    .unwrap(),
            )
        })
    });
    // The MIMU4444 board (8 IMUs at the corners of a 18.9 mm square, +-1 mm thick): 24
    // channels, a gyro-free series with the sign carried, as `gfimu.MlEstimator` runs it.
    let (pos, dir) = mimu4444_board();
    let board: Vec<Sensor> = pos
        .iter()
        .zip(&dir)
        .map(|(&p, &d)| Sensor::new(p, d).unwrap())
        .collect();
    let est = MlEstimator::new(&board, &[0.04], GyroAxes::NONE, &[0.0; 3]).unwrap();
    let n = 1000;
    let mut ys = Vec::with_capacity(n * board.len());
    for i in 0..n {
        let a = 0.05 * i as f64;
        let w = [30.0 * a.sin(), 20.0 * a.cos(), 10.0 + 5.0 * a.sin()];
        let x = variables(&w, &[50.0 * a.cos(), 0.0, 20.0], &[0.0, 1.0, -9.8]);
        ys.extend(board.iter().map(|s| output(s, &x) + 0.04 * rng.uniform()));
    }
    let mut out = vec![MlSolution::ZERO; n];
    group.throughput(Throughput::Elements(n as u64));
    group.bench_function(BenchmarkId::new("ml_series_mimu4444", 24), |b| {
        b.iter(|| {
            est.estimate_series(
                black_box(&ys),
                &[],
                Prior::Tracking([0.0, 20.0, 10.0]),
                &mut out,
                &mut never(),
            )
            .unwrap();
            black_box(&out);
        })
    });
    // The same series with each chip's sample age (a 0-1 ms sawtooth per chip, three channels
    // per chip): `fdot` eliminated and the centripetal term's rate of change moved.
    let clock: Vec<usize> = (0..board.len()).map(|k| k / 3).collect();
    let clocks = ClockModel::new(
        1e-3,
        0.0,
        vec![2.5, -1.3, 0.7, 1.9, -2.2, 0.4, 1.1, -0.6],
        vec![0.13, 0.71, 0.42, 0.05, 0.88, 0.27, 0.59, 0.94],
    )
    .unwrap();
    let times: Vec<f64> = (0..n).map(|i| i as f64 / 62.5).collect();
    let mut ages = vec![0.0; n * 8];
    clocks.ages_into(&times, &mut ages).unwrap();
    group.bench_function(BenchmarkId::new("ml_series_mimu4444_aged", 24), |b| {
        b.iter(|| {
            est.estimate_series_with_ages(
                black_box(&ys),
                SampleAges::PerClock {
                    ages: &ages,
                    clock: &clock,
                },
                &[],
                Prior::Tracking([0.0, 20.0, 10.0]),
                &mut out,
                &mut never(),
            )
            .unwrap();
            black_box(&out);
        })
    });
    group.finish();
}

criterion_group!(benches, bench_design);
criterion_main!(benches);
