//! Runs `STEPS` EKF steps of one bench case, for instruction counts under valgrind
//! (`valgrind --tool=callgrind`; the difference of two step counts is the per-step cost,
//! independent of how busy the machine is).
//!
//! `cargo run --release -p gfimu-benches --bin ekf_steps -- LAYOUT MODE STEPS` with
//! LAYOUT `fig6 | edwan12 | random24`, MODE `default | dropped | isolated | glitch`. It prints
//! the sum of the rates' x components; with a fourth argument `dump` it prints every step's
//! rate, covariance, NIS, degrees of freedom and flags instead, one line per step (to compare
//! the estimates of two builds), and with `time` the wall time per step over batches of 1024
//! steps: the fastest batch, the 10th percentile and the median (the fastest is the one a busy
//! machine disturbs least). A fifth argument switches parts of the filter off to time them:
//! `no-monitor` (the branch monitor, `branch_evidence = inf`), `no-check` (the fault test and the
//! periodic residual check, `isolate_after = 0`), `bare` (both).
use gfimu_benches::{SplitMix, edwan, fig6};
use gfimu_core::ekf::{Ekf, EkfModel, EkfSpec};
use gfimu_core::model::{output, variables};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (layout, mode) = (args[1].as_str(), args[2].as_str());
    let steps: usize = args[3].parse().unwrap();
    let mut rng = SplitMix::new(7);
    let s = match layout {
        "fig6" => fig6(1.0),
        "edwan12" => edwan(0.05),
        _ => rng.layout(24, 0.05),
    };
    let w = [20.0, -3.0, 5.0];
    let sigma = vec![4e-3; s.len()];
    let x = variables(&w, &[0.0; 3], &[0.1, -0.2, 9.8]);
    let data: Vec<Vec<f64>> = (0..1024)
        .map(|i| {
            s.iter()
                .enumerate()
                .map(|(k, sensor)| {
                    let mut v = output(sensor, &x) + 4e-3 * 1.7 * rng.uniform();
                    match mode {
                        "dropped" if k == 1 => v = f64::NAN,
                        "isolated" if k == 1 => v += 1.0,
                        "glitch" if k == 3 && i % 100 == 0 => v += 50.0,
                        _ => {}
                    }
                    v
                })
                .collect()
        })
        .collect();
    let mut spec = EkfSpec::new(1000.0, &sigma);
    let variant = args.get(5).map_or("all", String::as_str);
    if matches!(variant, "no-monitor" | "bare") {
        spec.options.branch_evidence = f64::INFINITY;
    }
    if matches!(variant, "no-check" | "bare") {
        spec.options.isolate_after = 0;
    }
    let model = EkfModel::new(&s, &spec).unwrap();
    let mut ekf = Ekf::new(model, w, 1e-2).unwrap();
    if args.get(4).map(String::as_str) == Some("dump") {
        use std::io::Write;
        let mut out = std::io::BufWriter::new(std::io::stdout().lock());
        for k in 0..steps {
            let r = ekf.step(&data[k % data.len()], &[]).unwrap();
            let c = r.covariance.as_flattened();
            let values = r.omega.iter().chain(c).chain([&r.nis]);
            for v in values {
                write!(out, "{v:e} ").unwrap();
            }
            writeln!(out, "{} {}", r.dof, r.flags).unwrap();
        }
        return;
    }
    let mut sum = 0.0;
    if args.get(4).map(String::as_str) == Some("time") {
        let mut batches: Vec<f64> = (0..(steps / 1024).max(1))
            .map(|b| {
                let start = std::time::Instant::now();
                for k in b * 1024..(b + 1) * 1024 {
                    sum += ekf.step(&data[k % data.len()], &[]).unwrap().omega[0];
                }
                start.elapsed().as_secs_f64() * 1e9 / 1024.0
            })
            .collect();
        batches.sort_by(f64::total_cmp);
        let at = |share: f64| batches[((batches.len() - 1) as f64 * share) as usize];
        println!(
            "ns per step: fastest batch {:.1}, 10th percentile {:.1}, median {:.1} ({sum})",
            at(0.0),
            at(0.1),
            at(0.5)
        );
        return;
    }
    for k in 0..steps {
        sum += ekf.step(&data[k % data.len()], &[]).unwrap().omega[0];
    }
    println!("{sum}");
}
