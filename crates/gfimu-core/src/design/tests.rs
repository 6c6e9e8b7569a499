// Index loops over sensor arrays mirror the formulas.
#![allow(clippy::needless_range_loop)]

use super::*;
use crate::analysis::analyze;
use crate::indices::indices;
use crate::layout::GyroAxes;
use crate::model::VariableSet;
use nalgebra::Vector3;

#[test]
fn rule_based_draws_have_the_predicted_rank_and_equations() {
    for seed in 0..40 {
        for (n_rot, alg) in [(3usize, 0usize), (6, 3), (9, 6)] {
            let s = rule_based(n_rot, 0.1, seed, GyroAxes::NONE, true).unwrap();
            let ix = indices(&s, GyroAxes::NONE).unwrap();
            assert_eq!(ix.rank, 3 + n_rot, "seed {seed} n_rot {n_rot}");
            let a = analyze(&s, GyroAxes::NONE).unwrap();
            assert_eq!(a.differential.len(), 3);
            assert_eq!(a.algebraic_rank(), alg, "seed {seed} n_rot {n_rot}");
            assert_eq!(a.kalman_filter, n_rot >= 6);
            for k in 3..s.len() {
                assert!((s[k].position().norm() - 0.1).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn rule_based_refuses_what_the_rule_does_not_define() {
    let e = rule_based(4, 0.1, 0, GyroAxes::NONE, true).unwrap_err();
    assert!(e.to_string().contains("valid: 3, 6, 9"), "{e}");
    let e = rule_based(4, 0.1, 0, GyroAxes::parse("yz").unwrap(), true).unwrap_err();
    assert!(e.to_string().contains("valid: 1, 2, 3"), "{e}");
    assert!(rule_based(3, -1.0, 0, GyroAxes::NONE, true).is_err());
    assert!(rule_based(3, 1.0, 0, GyroAxes::parse("xyz").unwrap(), true).is_err());
}

#[test]
fn optimizer_is_reproducible_and_feasible() {
    let settings = OptimizeSettings {
        n_accel: 6,
        l: 1.0,
        surface: Surface::Sphere,
        objective: Objective::single(Metric::WdotDop),
        requirement: Requirement::FULL_RANK,
        gyro: GyroAxes::NONE,
        include_origin_triad: true,
        seed: 3,
        budget: 3000,
        starts: 4,
    };
    let a = optimize(&settings).unwrap();
    let b = optimize(&settings).unwrap();
    assert_eq!(a.sensors, b.sensors);
    assert!(a.score.feasible());
    assert!(a.evaluations <= 3000);
    let ix = indices(&a.sensors, GyroAxes::NONE).unwrap();
    assert_eq!(ix.rank, 9);
    assert!((ix.wdot_dop.unwrap() - a.score.value).abs() < 1e-12);
}

#[test]
fn impossible_requests_are_errors() {
    let mut settings = OptimizeSettings {
        n_accel: 6,
        l: 1.0,
        surface: Surface::Sphere,
        objective: Objective::single(Metric::WdotDop),
        requirement: Requirement::ALL,
        gyro: GyroAxes::NONE,
        include_origin_triad: true,
        seed: 0,
        budget: 100,
        starts: 2,
    };
    let e = optimize(&settings).unwrap_err();
    assert!(e.to_string().contains("only 9 sensors"), "{e}");
    // The three squares asked of three free accelerometers: their f parts would have to
    // cancel, which a random search never meets.
    settings.requirement = Requirement {
        variables: VariableSet(0b111 << 6),
        ..Requirement::NOTHING
    };
    settings.n_accel = 3;
    settings.include_origin_triad = false;
    settings.surface = Surface::Circles;
    let e = optimize(&settings).unwrap_err();
    assert!(e.to_string().contains("no feasible layout"), "{e}");
    settings.budget = 0;
    assert!(optimize(&settings).is_err());
    assert!(
        Metric::parse("nope")
            .unwrap_err()
            .to_string()
            .contains("wdot_dop")
    );
    assert!(
        Surface::parse("torus")
            .unwrap_err()
            .to_string()
            .contains("circles")
    );
}

#[test]
fn perturbation_statistics() {
    let s = rule_based(6, 0.1, 1, GyroAxes::NONE, true).unwrap();
    let count = 2000;
    let mut p = vec![[0.0; 3]; count * s.len()];
    let mut d = p.clone();
    perturbed_layouts(&s, 0.002, 0.01, 5, 0, &mut p, &mut d).unwrap();
    let (mut sp, mut sa) = (0.0, 0.0);
    for (i, (pp, dd)) in p.iter().zip(&d).enumerate() {
        let k = i % s.len();
        sp += (Vector3::from(*pp) - s[k].position()).norm_squared();
        let c = Vector3::from(*dd).dot(s[k].direction()).clamp(-1.0, 1.0);
        sa += c.acos().powi(2);
        assert!((Vector3::from(*dd).norm() - 1.0).abs() < 1e-12);
    }
    let m = (count * s.len()) as f64;
    // E|dp|^2 = 3 sd^2; E(tilt^2) = 2 sd^2 (two independent small angles).
    assert!((sp / m / (3.0 * 0.002f64.powi(2)) - 1.0).abs() < 0.05);
    assert!((sa / m / (2.0 * 0.01f64.powi(2)) - 1.0).abs() < 0.05);
}
