//! H assembly + full indices per layout, and Hanson's indices, for N = 9, 12, 24.
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use gfimu_benches::{SplitMix, flatten};
use gfimu_core::indices::{Indices, hanson_indices, indices, indices_batch};
use gfimu_core::layout::GyroAxes;
use std::hint::black_box;

fn bench_indices(c: &mut Criterion) {
    let mut group = c.benchmark_group("indices");
    for n in [9usize, 12, 24] {
        let mut rng = SplitMix::new(42);
        let layouts: Vec<_> = (0..64).map(|_| rng.layout(n, 0.05)).collect();
        group.bench_with_input(BenchmarkId::new("extended", n), &layouts, |b, layouts| {
            let mut i = 0;
            b.iter(|| {
                i = (i + 1) % layouts.len();
                black_box(indices(black_box(&layouts[i]), GyroAxes::NONE).unwrap())
            })
        });
        group.bench_with_input(BenchmarkId::new("gr_yz", n), &layouts, |b, layouts| {
            let mut i = 0;
            b.iter(|| {
                i = (i + 1) % layouts.len();
                black_box(indices(black_box(&layouts[i]), GyroAxes::parse("yz").unwrap()).unwrap())
            })
        });
        group.bench_with_input(BenchmarkId::new("hanson", n), &layouts, |b, layouts| {
            let mut i = 0;
            b.iter(|| {
                i = (i + 1) % layouts.len();
                black_box(hanson_indices(black_box(&layouts[i])).unwrap())
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("indices_batch");
    let mut rng = SplitMix::new(7);
    let layouts: Vec<_> = (0..1000).map(|_| rng.layout(12, 0.05)).collect();
    let (pos, dir) = flatten(&layouts);
    group.throughput(criterion::Throughput::Elements(1000));
    group.bench_function("1000x12", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            indices_batch(
                black_box(&pos),
                black_box(&dir),
                12,
                GyroAxes::NONE,
                &mut |_: usize, ix: &Indices| acc += ix.cond,
            )
            .unwrap();
            black_box(acc)
        })
    });
    group.finish();
}

criterion_group!(benches, bench_indices);
criterion_main!(benches);
