//! Runs `STEPS` EKF steps of one bench case, for instruction counts under valgrind
//! (`valgrind --tool=callgrind`; the difference of two step counts is the per-step cost,
//! independent of how busy the machine is).
//!
//! `cargo run --release -p gfimu-benches --bin ekf_steps -- LAYOUT MODE STEPS` with
//! LAYOUT `fig6 | edwan12 | random24`, MODE `default | dropped | isolated | glitch`. It prints
//! the sum of the rates' x components; with a fourth argument `dump` it prints every step's
//! rate, covariance, NIS, degrees of freedom and flags instead, one line per step (to compare
//! the estimates of two builds).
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
    let model = EkfModel::new(&s, &EkfSpec::new(1000.0, &sigma)).unwrap();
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
    for k in 0..steps {
        sum += ekf.step(&data[k % data.len()], &[]).unwrap().omega[0];
    }
    println!("{sum}");
}
