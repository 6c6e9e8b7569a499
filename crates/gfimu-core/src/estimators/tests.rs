use super::*;
use crate::model::{output, variables};
use crate::presets;
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;

fn layout(spec: &[([f64; 3], [f64; 3])]) -> Vec<Sensor> {
    spec.iter()
        .map(|(p, d)| Sensor::new(*p, *d).unwrap())
        .collect()
}

const Y: [f64; 3] = [0.0, 1.0, 0.0];

fn triad() -> Vec<([f64; 3], [f64; 3])> {
    presets::ORIGIN_TRIAD.rows(1.0).collect()
}

fn fig6(l: f64) -> Vec<Sensor> {
    presets::SON2026_FIG6.sensors(l).unwrap()
}

fn vaknin(l: f64) -> Vec<Sensor> {
    presets::VAKNIN2016.sensors(l).unwrap()
}

fn outputs(s: &[Sensor], x: &[f64; 12]) -> Vec<f64> {
    s.iter().map(|sk| output(sk, x)).collect()
}

fn h_dense(s: &[Sensor]) -> DMatrix<f64> {
    crate::model::h_matrix(s)
}

#[test]
fn min_norm_solution_for_the_rank_deficient_fig_11b() {
    let s = vaknin(1.0);
    let ls = SnapshotLs::new(&s, GyroAxes::NONE, None).unwrap();
    assert_eq!(ls.rank(), 6);
    let x = variables(&[0.3, -0.2, 0.1], &[1.0, 2.0, 3.0], &[0.1, 0.2, -9.8]);
    let mut est = [0.0; 12];
    ls.solve(&outputs(&s, &x), None, None, &mut est).unwrap();
    // It reproduces the data, and lies in the row space of H (orthogonal to its null space).
    let h = h_dense(&s);
    let fit = &h * DVector::from_row_slice(&est) - DVector::from_vec(outputs(&s, &x));
    assert!(fit.amax() < 1e-12);
    // The null space of H is known in closed form: each tangential pair sees wdot_i plus a
    // cross product only as their sum (e_wdot - e_cross), and the square columns are zero
    // (e_6, e_7, e_8). The minimum-norm solution is orthogonal to all six.
    for (wd, cross) in [(0, 3), (1, 4), (2, 5)] {
        assert!((est[wd] - est[cross]).abs() < 1e-12);
    }
    assert!(est[6..9].iter().all(|v| v.abs() < 1e-12));
    // (Not nalgebra's pseudo_inverse, inaccurate for this wide rank-deficient H: see crate::svd.)
    // wdot_z and wx_wy enter only as their sum: the min-norm split is half each.
    assert!((est[2] - (x[2] + x[5]) / 2.0).abs() < 1e-12 && (est[5] - est[2]).abs() < 1e-12);
    assert!(!ls.identifiable().contains(2) && ls.identifiable().contains(9));
}

#[test]
fn weights_depend_only_on_the_ratios_of_the_sigmas() {
    let s = fig6(0.5);
    let base: Vec<f64> = (0..9).map(|k| 1.0 + k as f64 / 4.0).collect();
    let reference = SnapshotLs::new(&s, GyroAxes::NONE, Some(&base)).unwrap();
    let x = crate::model::variables(&[0.3, -1.2, 2.0], &[0.1, 0.2, -0.3], &[0.0, 0.1, -9.8]);
    let y = outputs(&s, &x);
    let want = reference.solve_one(&y, None, None);
    // Scaled to the ends of the floats, the whitening 1 / sigma would over- or underflow.
    for scale in [1e-300, 1e-100, 1e100, 1e300] {
        let sig: Vec<f64> = base.iter().map(|v| v * scale).collect();
        let ls = SnapshotLs::new(&s, GyroAxes::NONE, Some(&sig)).unwrap();
        let got = ls.solve_one(&y, None, None);
        for (a, b) in got.iter().zip(&want) {
            assert!(
                (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                "scale {scale:e}: {got:?}"
            );
        }
    }
}

#[test]
fn covariance_is_sigma2_pinv_hth() {
    let s = fig6(0.5);
    let ls = SnapshotLs::new(&s, GyroAxes::NONE, None).unwrap();
    let cov = ls.covariance(&[2.0; 9]).unwrap();
    let h = h_dense(&s);
    let p = crate::reference::Svd::of(&(h.transpose() * &h)).pinv(1e-10) * 4.0;
    for i in 0..12 {
        for j in 0..12 {
            assert!((cov[i][j] - p[(i, j)]).abs() < 1e-10, "{i} {j}");
        }
    }
}

proptest! {
    #[test]
    fn batch_equals_pinv_per_sample(seed in 0u64..1000, n in 1usize..40) {
        let mut rng = crate::sim::noise::stream(seed, crate::sim::noise::Family::Accel, 0, crate::sim::noise::Source::White);
        let mut u = || crate::sim::noise::normal(&mut rng);
        let s: Vec<Sensor> = (0..12).map(|_| Sensor::new([u(), u(), u()], [u(), u(), u() + 3.0]).unwrap()).collect();
        let ls = SnapshotLs::new(&s, GyroAxes::NONE, None).unwrap();
        let y: Vec<f64> = (0..n * 12).map(|_| u()).collect();
        let mut out = vec![0.0; n * 12];
        ls.solve(&y, None, None, &mut out).unwrap();
        let p = crate::reference::Svd::of(&h_dense(&s)).pinv(1e-12);
        for i in 0..n {
            let want = &p * DVector::from_row_slice(&y[i * 12..(i + 1) * 12]);
            for j in 0..12 {
                prop_assert!((out[i * 12 + j] - want[j]).abs() < 1e-8 * (1.0 + want[j].abs()));
            }
            // The batch kernel (SIMD) rounds exactly as the one-sample loop.
            let one = ls.solve_one(&y[i * 12..(i + 1) * 12], None, None);
            for j in 0..12 {
                prop_assert_eq!(one[j].to_bits(), out[i * 12 + j].to_bits());
            }
        }
    }
}

#[test]
fn parallel_solve_is_bitwise_the_serial_one() {
    let (fig10, s) = (presets::GR_FIG10.sensors(0.5).unwrap(), fig6(0.5));
    let g = GyroAxes::parse("yz").unwrap();
    for (ls, gyro) in [
        (SnapshotLs::new(&s, GyroAxes::NONE, None).unwrap(), false),
        (
            SnapshotLs::new(&fig10, g, Some(&[1.0, 2.0, 3.0, 1.0, 2.0])).unwrap(),
            true,
        ),
    ] {
        let (n, ns) = (70_001, ls.n_sensors());
        let y: Vec<f64> = (0..n * ns)
            .map(|i| ((i * 7919) % 1000) as f64 / 77.0 - 6.0)
            .collect();
        let gy: Vec<f64> = (0..n * 3).map(|i| (i % 13) as f64 / 5.0).collect();
        let gyro = gyro.then_some(&gy[..]);
        let (mut a, mut b) = (vec![0.0; n * 12], vec![0.0; n * 12]);
        ls.solve(&y, gyro, None, &mut a).unwrap();
        for threads in [1, 2, 3, 8] {
            ls.solve_parallel(&y, gyro, None, &mut b, threads).unwrap();
            assert!(
                a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()),
                "{threads}"
            );
        }
    }
}

#[test]
fn nan_affects_its_sample_only() {
    let s = fig6(0.5);
    let ls = SnapshotLs::new(&s, GyroAxes::NONE, None).unwrap();
    let x = variables(&[0.3, -0.2, 0.1], &[1.0, 2.0, 3.0], &[0.1, 0.2, -9.8]);
    let mut y = outputs(&s, &x);
    y.extend(outputs(&s, &x));
    y.extend(outputs(&s, &x));
    y[9 + 4] = f64::NAN;
    let mut out = vec![0.0; 36];
    ls.solve(&y, None, None, &mut out).unwrap();
    assert!(out[12..24].iter().all(|v| v.is_nan()));
    assert!(out[..12].iter().chain(&out[24..]).all(|v| v.is_finite()));
}

#[test]
fn gyro_columns_move_to_the_measured_side() {
    // Fig. 10 (gyros y, z): tangential +l e_y along e_z and centripetal +l e_y along e_y.
    let l = 0.5;
    let s = presets::GR_FIG10.sensors(l).unwrap();
    let g = GyroAxes::parse("yz").unwrap();
    let ls = SnapshotLs::new(&s, g, None).unwrap();
    assert_eq!(ls.known_columns(), &[3, 8]); // wy_wz and wz2 have non-zero columns
    assert!(!ls.needs_gyro_dot());
    let w = [2.0, -0.7, 0.4];
    let x = variables(&w, &[0.5, 0.0, 0.0], &[0.0, 0.1, -9.8]);
    let mut est = [0.0; 12];
    ls.solve(&outputs(&s, &x), Some(&w), None, &mut est)
        .unwrap();
    for var in [0, 6, 9, 10, 11, 3, 7, 8] {
        assert!(
            (est[var] - x[var]).abs() < 1e-12,
            "{var}: {} vs {}",
            est[var],
            x[var]
        );
    }
    assert!(est[1].is_nan() && est[4].is_nan() && est[5].is_nan());
    assert!(
        ls.solve(&outputs(&s, &x), None, None, &mut est)
            .unwrap_err()
            .to_string()
            .contains("gyro")
    );
}

#[test]
fn mixed_gyro_columns_are_refused() {
    // A sensor at +l e_x along e_y carries wx_wy: with a gyro on y only it is mixed.
    let mut spec = triad();
    spec.push(([1.0, 0.0, 0.0], Y));
    let e = SnapshotLs::new(&layout(&spec), GyroAxes::parse("y").unwrap(), None).unwrap_err();
    assert!(e.to_string().contains("wx_wy"), "{e}");
}

#[test]
fn algebraic_recovery_of_a_spin() {
    // Edwan et al. (2011), rank 12: the cross products give the relative signs.
    let edwan = presets::EDWAN2011.sensors(1.0).unwrap();
    let rec =
        AlgebraicRecovery::new(SnapshotLs::new(&edwan, GyroAxes::NONE, None).unwrap()).unwrap();
    assert!(rec.cross_known());
    let w = [3.0, -1.5, 0.7];
    let y = outputs(&edwan, &variables(&w, &[0.0; 3], &[0.0, 0.0, -9.8]));
    let y2: Vec<f64> = y.iter().chain(&y).copied().collect();
    let mut out = [0.0; 6];
    rec.recover(&y2, None, None, Prior::Tracking([1.0, 0.0, 0.0]), &mut out)
        .unwrap();
    for i in 0..3 {
        assert!((out[i] - w[i]).abs() < 1e-9 && (out[3 + i] - w[i]).abs() < 1e-9);
    }
    rec.recover(
        &y2,
        None,
        None,
        Prior::PerSample(&[-1.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
        &mut out,
    )
    .unwrap();
    assert!((out[0] + w[0]).abs() < 1e-9 && (out[3] - w[0]).abs() < 1e-9);
    // Fig. 6 (rank 9): squares identifiable, cross products not; signs per axis from the prior.
    let s = fig6(0.3);
    let rec = AlgebraicRecovery::new(SnapshotLs::new(&s, GyroAxes::NONE, None).unwrap()).unwrap();
    assert!(!rec.cross_known());
    let y = outputs(&s, &variables(&w, &[0.0; 3], &[0.0, 0.0, -9.8]));
    let mut out = [0.0; 3];
    rec.recover(&y, None, None, Prior::Tracking([0.1, -0.1, 0.1]), &mut out)
        .unwrap();
    assert!((0..3).all(|i| (out[i] - w[i]).abs() < 1e-9), "{out:?}");
    // Tan et al. (Fig. 11a) has zero square columns: no algebraic recovery.
    let tan = presets::TAN2001.sensors(1.0).unwrap();
    let ls = SnapshotLs::new(&tan, GyroAxes::NONE, None).unwrap();
    assert!(matches!(
        AlgebraicRecovery::new(ls),
        Err(Error::RankDeficient { .. })
    ));
}

#[test]
fn differential_integration_holds_a_spin_and_is_first_order_on_a_changing_rate() {
    let s = fig6(0.3);
    let di = DifferentialIntegrator::new(&s, GyroAxes::NONE, None).unwrap();
    // A constant spin is a fixed point of the exact differential equations.
    let w = [3.0, -1.5, 0.7];
    let y = outputs(&s, &variables(&w, &[0.0; 3], &[0.0, 0.0, -9.8]));
    let ys: Vec<f64> = (0..100).flat_map(|_| y.clone()).collect();
    let mut out = vec![0.0; 300];
    di.integrate(&ys, 100.0, w, None, None, &mut out).unwrap();
    assert!(
        out.chunks(3)
            .all(|r| (0..3).all(|i| (r[i] - w[i]).abs() < 1e-10))
    );
    // A uniformly accelerating rate about z with w x w-terms: error halves with dt (Euler).
    let err = |fs: f64| {
        let n = (fs * 0.5) as usize + 1;
        let mut ys = vec![];
        let wz = |t: f64| 1.0 + 2.0 * t * t;
        for i in 0..n {
            let t = i as f64 / fs;
            let x = variables(&[0.2, 0.0, wz(t)], &[0.0, 0.0, 4.0 * t], &[0.0, 0.0, -9.8]);
            ys.extend(outputs(&s, &x));
        }
        let mut out = vec![0.0; 3 * n];
        di.integrate(&ys, fs, [0.2, 0.0, 1.0], None, None, &mut out)
            .unwrap();
        (out[3 * n - 1] - wz((n - 1) as f64 / fs)).abs()
    };
    let (e1, e2) = (err(200.0), err(400.0));
    assert!(e1 > 1e-6 && (e1 / e2 - 2.0).abs() < 0.1, "{e1} {e2}");
}

#[test]
fn differential_integration_needs_identifiable_wdot() {
    // Fig. 11b: tangential pairs leave wdot confounded with the cross products in H, but A
    // alone (wdot, f) is full rank: differential-only integration is possible.
    assert!(DifferentialIntegrator::new(&vaknin(1.0), GyroAxes::NONE, None).is_ok());
    // The origin triad alone has no tangential information.
    let t = presets::ORIGIN_TRIAD.sensors(1.0).unwrap();
    assert!(matches!(
        DifferentialIntegrator::new(&t, GyroAxes::NONE, None),
        Err(Error::RankDeficient { .. })
    ));
}
