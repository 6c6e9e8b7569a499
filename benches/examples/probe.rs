use gfimu_benches::SplitMix;
use gfimu_core::indices::indices;
use gfimu_core::layout::GyroAxes;
fn main() {
    for l in [0.05, 1.0] {
        let mut rng = SplitMix::new(42);
        let mut conds: Vec<f64> = (0..2000)
            .map(|_| indices(&rng.layout(12, l), GyroAxes::NONE).unwrap().cond)
            .collect();
        conds.sort_by(f64::total_cmp);
        println!(
            "l={l} cond p10 {:.3e} p50 {:.3e} p90 {:.3e} p99 {:.3e} frac>1e4 {}",
            conds[200],
            conds[1000],
            conds[1800],
            conds[1980],
            conds.iter().filter(|&&c| c > 1e4).count() as f64 / 2000.0
        );
    }
}
