//! Unit and property tests of the filter internals (the Python tests compare whole runs with
//! an independent numpy implementation).

use super::constants::{CONSTANTS_LEN, EkfConstants, FAST_LEN, RESIDUAL_LEN, ROW_LEN};
use super::model::ProcessInput;
use super::small::{self, dquad, quad};
use super::update::{
    SECOND_ORDER_NEGLIGIBLE, dquad_t_mul, mul_dquad, predict, update, update_information,
    update_measurement_space,
};
use super::{Ekf, EkfModel, EkfOptions, EkfSpec, Integration, flags};
use crate::error::Error;
use crate::layout::GyroAxes;
use crate::layout::Sensor;
use crate::model::{output, variables};
use crate::presets;
use alloc::vec;
use alloc::vec::Vec;
use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;

fn sensors(spec: &[([f64; 3], [f64; 3])]) -> Vec<Sensor> {
    spec.iter()
        .map(|(p, d)| Sensor::new(*p, *d).unwrap())
        .collect()
}

fn triad() -> Vec<([f64; 3], [f64; 3])> {
    presets::ORIGIN_TRIAD.rows(1.0).collect()
}

fn fig6(l: f64) -> Vec<Sensor> {
    presets::SON2026_FIG6.sensors(l).unwrap()
}

fn edwan(l: f64) -> Vec<Sensor> {
    presets::EDWAN2011.sensors(l).unwrap()
}

fn outputs(s: &[Sensor], w: [f64; 3], wd: [f64; 3]) -> Vec<f64> {
    let x = variables(&w, &wd, &[0.1, -0.2, -9.8]);
    s.iter().map(|k| output(k, &x)).collect()
}

fn model(s: &[Sensor], sigma: f64, options: EkfOptions) -> EkfModel<Vec<f64>> {
    let sig = vec![sigma; s.len()];
    let mut spec = EkfSpec::new(1000.0, &sig);
    spec.options = options;
    EkfModel::new(s, &spec).unwrap()
}

#[test]
fn converges_on_exact_data_for_fig6_and_edwan() {
    for (s, w) in [
        (fig6(1.0), [3.0, -4.0, 5.0]),
        (edwan(0.05), [20.0, -3.0, 5.0]),
    ] {
        let y = outputs(&s, w, [0.0; 3]);
        let mut ekf = Ekf::new(
            model(&s, 1e-3, EkfOptions::default()),
            [w[0] + 0.3, w[1] - 0.2, w[2] + 0.1],
            1.0,
        )
        .unwrap();
        let mut last = None;
        for _ in 0..300 {
            last = Some(ekf.step(&y, &[]).unwrap());
        }
        let r = last.unwrap();
        assert_eq!(r.flags, flags::USED);
        // On exact data the error is a small fraction of the filter's own uncertainty.
        for i in 0..3 {
            let sd = r.covariance[i][i].sqrt();
            assert!(
                (r.omega[i] - w[i]).abs() < 0.01 * sd,
                "{:?} vs {w:?} (sd {sd})",
                r.omega
            );
        }
    }
}

#[test]
fn information_and_measurement_space_updates_agree() {
    // With the second-order term off both forms are the same Kalman update.
    let s = edwan(0.05);
    let opts = EkfOptions {
        second_order: false,
        ..EkfOptions::default()
    };
    let m = model(&s, 4e-3, opts);
    let h = m.constants();
    let y = outputs(&s, [20.0, -3.0, 5.0], [0.0; 3]);
    let (_, alg) = m.fast_pass(&y);
    let mu = Vector3::new(19.9, -3.05, 5.02);
    for p in [
        Matrix3::new(1e-2, 2e-3, -1e-3, 2e-3, 3e-2, 5e-4, -1e-3, 5e-4, 2e-2),
        Matrix3::from_diagonal(&Vector3::new(1e-8, 2e-8, 3e-8)),
        // Singular (an exact axis).
        Matrix3::new(1e-3, 0.0, 2e-4, 0.0, 0.0, 0.0, 2e-4, 0.0, 4e-3),
    ] {
        let (m1, p1, n1) = update_information(h, &mu, &p, &alg).unwrap();
        let (m2, p2, n2) = update_measurement_space(h, &mu, &p, &alg).unwrap();
        assert!((m1 - m2).amax() < 1e-12 * (1.0 + m1.amax()), "{m1} {m2}");
        assert!((p1 - p2).amax() < 1e-10 * p.amax(), "{p1} {p2}");
        assert!((n1 - n2).abs() < 1e-8 * (1.0 + n1.abs()), "{n1} {n2}");
    }
}

#[test]
fn the_second_order_term_is_dropped_only_when_negligible() {
    // Second order on, P so small that R2 is below the threshold: the information form is
    // used, and it agrees with the full measurement-space update to the threshold.
    let s = edwan(0.05);
    let m = model(&s, 4e-3, EkfOptions::default());
    let h = m.constants();
    let y = outputs(&s, [20.0, -3.0, 5.0], [0.0; 3]);
    let (_, alg) = m.fast_pass(&y);
    let mu = Vector3::new(20.0001, -3.0001, 5.0002);
    let p = Matrix3::from_diagonal(&Vector3::new(1e-8, 2e-8, 1.5e-8));
    let pb = small::gershgorin(&p);
    assert!(2.0 * alg.m_bound * pb * pb <= SECOND_ORDER_NEGLIGIBLE);
    let (m1, p1, n1) = update(h, &mu, &p, &alg).unwrap();
    let (m2, p2, n2) = update_measurement_space(h, &mu, &p, &alg).unwrap();
    assert!((m1 - m2).amax() < 1e-12, "{m1} {m2}");
    assert!((p1 - p2).amax() < 1e-8 * p1.amax(), "{p1} {p2}");
    assert!((n1 - n2).abs() < 1e-7 * (1.0 + n1), "{n1} {n2}");
    // Large P: the full form is used (same result as calling it directly).
    let big = Matrix3::from_diagonal(&Vector3::new(1e-2, 2e-2, 1.5e-2));
    assert_eq!(
        update(h, &mu, &big, &alg),
        update_measurement_space(h, &mu, &big, &alg)
    );
}

#[test]
fn prediction_jacobian_matches_finite_differences() {
    for integration in [Integration::Euler, Integration::Trapezoid] {
        let s = fig6(0.5);
        let opts = EkfOptions {
            integration,
            ..EkfOptions::default()
        };
        let m = model(&s, 4e-3, opts);
        let h = *m.constants();
        let y0 = outputs(&s, [1.0, -2.0, 3.0], [0.5, 0.2, -0.3]);
        let y1 = outputs(&s, [1.001, -2.0, 3.0], [0.5, 0.2, -0.3]);
        let (u0, _) = m.fast_pass(&y0);
        let (u1, _) = m.fast_pass(&y1);
        let in0 = ProcessInput {
            u: u0,
            sc: &h.process_quadratic,
            sst: &h.process_noise,
        };
        let in1 = ProcessInput {
            u: u1,
            sc: &h.process_quadratic,
            sst: &h.process_noise,
        };
        let mu = Vector3::new(1.1, -1.9, 2.8);
        // P = e_j e_j^T picks column j of F: F P F^T = f_j f_j^T; so diag gives f_ij^2.
        let g = Vector3::zeros();
        let ones = Vector3::repeat(1.0);
        let zero_q = EkfConstants {
            options: EkfOptions {
                q_scale: 1e-300,
                ..h.options
            },
            ..h
        };
        let eps = 1e-6;
        for j in 0..3 {
            let mut e = Vector3::zeros();
            e[j] = eps;
            let (wp, _, _) = predict(
                &zero_q,
                integration,
                &(mu + e),
                &Matrix3::zeros(),
                &in0,
                &in1,
                &g,
                &ones,
                1.0,
            );
            let (wm, _, _) = predict(
                &zero_q,
                integration,
                &(mu - e),
                &Matrix3::zeros(),
                &in0,
                &in1,
                &g,
                &ones,
                1.0,
            );
            let col = (wp - wm) / (2.0 * eps);
            let mut pj = Matrix3::zeros();
            pj[(j, j)] = 1.0;
            let (_, fp, _) = predict(&zero_q, integration, &mu, &pj, &in0, &in1, &g, &ones, 1.0);
            for i in 0..3 {
                assert!(
                    (fp[(i, i)] - col[i] * col[i]).abs() < 1e-8,
                    "{integration:?} F[{i}{j}]"
                );
                assert!((fp[(i, j)] - col[i] * col[j]).abs() < 1e-8);
            }
        }
    }
}

#[test]
fn quadratic_jacobian_is_consistent() {
    let w = Vector3::new(0.7, -1.3, 2.1);
    let j = dquad(&w);
    let a = nalgebra::SMatrix::<f64, 2, 6>::from_fn(|r, c| (r * 6 + c) as f64 * 0.3 - 1.0);
    assert!((mul_dquad(&a, &w) - a * j).amax() < 1e-14);
    let v = nalgebra::Vector6::new(0.3, -0.2, 1.0, 0.5, -1.5, 2.0);
    assert!((dquad_t_mul(&w, &v) - j.transpose() * v).amax() < 1e-14);
    assert!((quad(&w)[0] - w.y * w.z).abs() < 1e-15);
}

#[test]
fn layouts_the_filter_cannot_use_are_refused_with_reasons() {
    let sig = |n| vec![1e-3; n];
    // Fig. 5: one tangential sensor per plane: differential equations only.
    let mut t = triad();
    t.extend([
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
    ]);
    let s = sensors(&t);
    let e = EkfModel::new(&s, &EkfSpec::new(100.0, &sig(6))).unwrap_err();
    assert!(e.to_string().contains("no algebraic equations"), "{e}");
    assert!(
        e.to_string()
            .contains("centripetal accelerometers (Section 2.3)"),
        "{e}"
    );
    // Origin triad plus centripetal sensors only: no differential equations.
    let mut c = triad();
    c.extend([
        ([1.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ([0.0, 1.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, 1.0], [0.0, 0.0, 1.0]),
    ]);
    let s = sensors(&c);
    let e = EkfModel::new(&s, &EkfSpec::new(100.0, &sig(6))).unwrap_err();
    assert!(
        e.to_string().contains("no differential equation for w_x"),
        "{e}"
    );
    // All axes with gyros.
    let s = fig6(1.0);
    let mut spec = EkfSpec::new(100.0, &[1e-3; 9]);
    spec.gyro_axes = GyroAxes::parse("xyz").unwrap();
    assert!(
        EkfModel::new(&s, &spec)
            .unwrap_err()
            .to_string()
            .contains("all three axes")
    );
    // Bad numbers.
    let sg = sig(9);
    for fs in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            EkfModel::new(&s, &EkfSpec::new(fs, &sg)),
            Err(Error::OutOfRange { argument: "fs", .. })
        ));
    }
    assert!(EkfModel::new(&s, &EkfSpec::new(100.0, &sg[..4])).is_err());
    let m = EkfModel::new(&s, &EkfSpec::new(100.0, &sg)).unwrap();
    assert!(Ekf::new(m.clone(), [f64::NAN, 0.0, 0.0], 1.0).is_err());
    assert!(Ekf::new(m.clone(), [0.0; 3], 0.0).is_err());
    assert!(
        Ekf::with_covariance(
            m.clone(),
            [0.0; 3],
            [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        )
        .is_err()
    );
    let mut ekf = Ekf::new(m, [0.0; 3], 1.0).unwrap();
    assert!(matches!(
        ekf.step(&[0.0; 8], &[]),
        Err(Error::ShapeMismatch { .. })
    ));
    assert!(matches!(
        ekf.step(&[0.0; 9], &[1.0]),
        Err(Error::ShapeMismatch { .. })
    ));
}

#[test]
fn header_round_trip_gives_the_same_filter() {
    let s = edwan(0.05);
    let sig: Vec<f64> = (0..12).map(|k| 3e-3 + 1e-4 * k as f64).collect();
    let mut spec = EkfSpec::new(2000.0, &sig);
    spec.gyro_axes = GyroAxes::parse("z").unwrap();
    spec.gyro_sigma = Some(&[1e-3]);
    spec.options.integration = Integration::Euler;
    let a = EkfModel::new(&s, &spec).unwrap();
    let header = EkfConstants::from_array(&a.constants().to_array()).unwrap();
    let tables: [f64; 12 * (ROW_LEN + FAST_LEN + RESIDUAL_LEN)] = {
        let mut t = [0.0; 12 * (ROW_LEN + FAST_LEN + RESIDUAL_LEN)];
        assert_eq!(a.tables().len(), t.len() + header.parity_rows * 12);
        t.copy_from_slice(&a.tables()[..12 * (ROW_LEN + FAST_LEN + RESIDUAL_LEN)]);
        t
    };
    assert_eq!(header.parity_rows, 0);
    let b = EkfModel::from_parts(header, tables).unwrap();
    let mut ea = Ekf::new(a, [20.0, -3.0, 5.0], 0.1).unwrap();
    let mut eb = Ekf::new(b, [20.0, -3.0, 5.0], 0.1).unwrap();
    for k in 0..50 {
        let mut y = outputs(&s, [20.0, -3.0, 5.0 + 0.01 * k as f64], [0.0, 0.0, 10.0]);
        if k % 7 == 3 {
            y[4] = f64::NAN;
        }
        let g = [5.0 + 0.01 * k as f64];
        assert_eq!(ea.step(&y, &g).unwrap(), eb.step(&y, &g).unwrap());
    }
    assert!(EkfModel::from_parts(header, [0.0; 3]).is_err());
    let mut bad = a_header_array();
    bad[0] = 1.0; // the format before this one
    assert!(EkfConstants::from_array(&bad).is_err());
}

fn a_header_array() -> [f64; CONSTANTS_LEN] {
    model(&fig6(1.0), 1e-3, EkfOptions::default())
        .constants()
        .to_array()
}

#[test]
fn unusable_samples_hold_the_prediction() {
    let s = fig6(1.0);
    let w = [3.0, -4.0, 5.0];
    let y = outputs(&s, w, [0.0; 3]);
    let mut ekf = Ekf::new(model(&s, 1e-3, EkfOptions::default()), w, 1e-4).unwrap();
    for _ in 0..50 {
        ekf.step(&y, &[]).unwrap();
    }
    let before = ekf.covariance();
    let r = ekf.step(&[f64::NAN; 9], &[]).unwrap();
    assert_eq!(r.flags, flags::DROPPED | flags::HELD | flags::INPUT_HELD);
    assert!(r.nis.is_nan() && r.dof == 0);
    assert!(
        r.covariance[0][0] > before[0][0],
        "the covariance grows over a held sample"
    );
    for i in 0..3 {
        assert!(
            (r.omega[i] - w[i]).abs() < 1e-6,
            "the held prediction stays on the rate"
        );
    }
    // One tangential channel dropped: the differential equations are lost (the input is held),
    // the algebraic equations of the other eight channels still update.
    let mut y1 = y.clone();
    y1[4] = f64::INFINITY;
    let r = ekf.step(&y1, &[]).unwrap();
    assert_eq!(r.flags, flags::USED | flags::DROPPED | flags::INPUT_HELD);
    assert_eq!(r.dof, 3);
    // A centripetal channel dropped: still usable, with one equation fewer.
    let mut y2 = y.clone();
    y2[3] = f64::NAN;
    let r = ekf.step(&y2, &[]).unwrap();
    assert_eq!(r.flags, flags::USED | flags::DROPPED);
    assert_eq!(r.dof, 2);
    let r = ekf.step(&y, &[]).unwrap();
    assert_eq!((r.flags, r.dof), (flags::USED, 3));
}

#[test]
fn divergence_is_detected_and_reinitialised() {
    // An overconfident, wrong initial state on a fast spin: the NIS stays huge until the
    // algebraic solution replaces the state.
    let s = edwan(0.05);
    let w = [20.0, -3.0, 5.0];
    let y = outputs(&s, w, [0.0; 3]);
    let mut ekf = Ekf::new(
        model(&s, 4e-3, EkfOptions::default()),
        [35.0, 4.0, -1.0],
        1e-8,
    )
    .unwrap();
    let mut reinit_at = None;
    for k in 0..200 {
        let r = ekf.step(&y, &[]).unwrap();
        if r.flags & flags::REINIT != 0 && reinit_at.is_none() {
            reinit_at = Some(k);
        }
    }
    let k = reinit_at.expect("re-initialised");
    assert!(k >= 20, "not before the gate count: {k}");
    let est = ekf.omega();
    for i in 0..3 {
        assert!((est[i] - w[i]).abs() < 1e-6, "{est:?}");
    }
    // Disabled: it stays wrong for a while.
    let opts = EkfOptions {
        reinit_after: 0,
        ..EkfOptions::default()
    };
    let mut off = Ekf::new(model(&s, 4e-3, opts), [35.0, 4.0, -1.0], 1e-8).unwrap();
    let mut err = 0.0f64;
    for _ in 0..30 {
        let r = off.step(&y, &[]).unwrap();
        err = (r.omega[0] - w[0]).abs();
    }
    assert!(
        err > 1e-3,
        "without re-initialisation the overconfident filter is still off: {err}"
    );
}

/// The process model of the built filter against pinv(A) from the test-only reference SVD:
/// `sc = S C` and `sst = S S^T` for `S` the state rows of pinv(A) (whitened).
fn check_process_model(s: &[Sensor], sigma: f64) {
    let sig = vec![sigma; s.len()];
    let m = EkfModel::new(s, &EkfSpec::new(1000.0, &sig)).unwrap();
    let h = m.constants();
    let rows: Vec<[f64; 12]> = s.iter().map(crate::model::h_row).collect();
    let take = |cols: &[usize]| {
        nalgebra::DMatrix::from_fn(s.len(), cols.len(), |k, j| rows[k][cols[j]] / sigma)
    };
    let (a, c) = (take(&[0, 1, 2, 9, 10, 11]), take(&[3, 4, 5, 6, 7, 8]));
    let d = crate::reference::Svd::of(&a);
    let pinv = d.pinv(d.tolerance());
    let st = pinv.rows(0, 3).into_owned();
    let (sc, sst) = (&st * c, &st * st.transpose());
    for i in 0..3 {
        for j in 0..6 {
            let want = sc[(i, j)];
            assert!(
                (h.process_quadratic[(i, j)] - want).abs() <= 1e-10 * sc.amax(),
                "sc[{i},{j}] {} vs {want}",
                h.process_quadratic[(i, j)]
            );
        }
        for j in 0..3 {
            let want = sst[(i, j)];
            assert!(
                (h.process_noise[(i, j)] - want).abs() <= 1e-10 * sst.amax(),
                "sst[{i},{j}] {} vs {want}",
                h.process_noise[(i, j)]
            );
        }
    }
}

#[test]
fn process_model_is_pinv_a_where_nalgebra_svd_was_off() {
    // A layout on which nalgebra's SVD of A is off by 1e-5 relative (numpy seed 982 of the
    // Python property tests; see crate::svd): so would be every prediction built from it.
    let mut spec = triad();
    spec.extend([
        (
            [
                -0.005743276902379902,
                -0.026617833052022324,
                0.09224519409598027,
            ],
            [
                0.19871808144833114,
                0.27471209447944545,
                0.24940672073662817,
            ],
        ),
        (
            [
                -0.026886668074911513,
                -0.04255986470339366,
                -0.055816400658283194,
            ],
            [
                -0.5230423001068012,
                0.7731321147820898,
                -0.07601244194528545,
            ],
        ),
        (
            [
                0.0810431507768009,
                -0.050046253005106595,
                -0.024862859543160233,
            ],
            [
                -0.23690203656736442,
                0.21832074905333343,
                -0.2537010683249632,
            ],
        ),
        (
            [
                -0.0673765986438087,
                0.026200526660896475,
                -0.03208311839713081,
            ],
            [
                -0.7303420316423674,
                0.32185227622310664,
                -0.09127323534424048,
            ],
        ),
        (
            [
                -0.06347355026647881,
                -0.0333574154096592,
                0.047823639058362004,
            ],
            [
                -0.48673438018691595,
                -0.06662971617007352,
                -0.4456253053411976,
            ],
        ),
        (
            [
                -0.024050265207298163,
                -0.02861093425712609,
                0.08888273434572236,
            ],
            [
                0.035898804263909456,
                -0.19470085435524065,
                0.37732978563676123,
            ],
        ),
        (
            [
                -0.019930585550462857,
                0.024705047594838714,
                -0.012673858020589446,
            ],
            [0.25571727144852896, -0.11254878870399176, 1.415349996893965],
        ),
        (
            [
                -0.021317634723244973,
                -0.07494823442620138,
                0.01271405525023841,
            ],
            [
                0.1393046247633909,
                -0.8187185697029098,
                -0.17603794007264528,
            ],
        ),
        (
            [
                0.061522956339371264,
                0.08582027923353404,
                0.036512403881150936,
            ],
            [0.892599091485831, 0.5126814955680785, -0.3357512541679355],
        ),
    ]);
    check_process_model(&sensors(&spec), 3e-3);
    check_process_model(&fig6(1.0), 1e-2);
    check_process_model(&edwan(0.05), 2e-3);
}

/// Uniform draws on [-1, 1) from a xorshift64 stream (the property tests draw one seed).
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut st = seed | 1;
    move || {
        st ^= st << 13;
        st ^= st >> 7;
        st ^= st << 17;
        (st >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// The origin triad plus `extra` sensors in a 0.1 m cube, directions biased by `dz` along z.
fn random_triad_layout(uni: &mut impl FnMut() -> f64, extra: usize, dz: f64) -> Vec<Sensor> {
    let mut spec = triad();
    for _ in 0..extra {
        spec.push((
            [0.1 * uni(), 0.1 * uni(), 0.1 * uni()],
            [uni(), uni(), uni() + dz],
        ));
    }
    sensors(&spec)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The information form against the textbook Kalman update with `R = I`, formed directly:
    /// `H = rm J(mu)`, `S = H P H^T + I`, `K = P H^T S^-1`, `P+ = P - K H P`, NIS `nu^T S^-1 nu`,
    /// for random priors of every size from tight to loose, one axis exact (zero variance) or
    /// none.
    #[test]
    fn information_form_is_the_kalman_update(
        seed in any::<u64>(),
        log_scale in -9.0f64..-1.0,
        exact_axis in 0usize..4,
    ) {
        let mut uni = uniform(seed);
        let s = edwan(0.05);
        let opts = EkfOptions { second_order: false, ..EkfOptions::default() };
        let m = model(&s, 4e-3, opts);
        let h = m.constants();
        let w = [20.0 * uni(), 20.0 * uni(), 20.0 * uni()];
        let mut y = outputs(&s, w, [uni(), uni(), uni()]);
        for v in y.iter_mut() {
            *v += 4e-3 * uni();
        }
        let (_, alg) = m.fast_pass(&y);
        let mu = Vector3::new(w[0] + 0.01 * uni(), w[1] + 0.01 * uni(), w[2] + 0.01 * uni());
        let b = Matrix3::from_fn(|_, _| uni());
        let mut p = (b * b.transpose() + Matrix3::identity() * 0.1) * 10f64.powf(log_scale);
        if exact_axis < 3 {
            for k in 0..3 {
                p[(exact_axis, k)] = 0.0;
                p[(k, exact_axis)] = 0.0;
            }
        }
        let (m1, p1, n1) = update_information(h, &mu, &p, &alg).unwrap();
        let hm = alg.rm * dquad(&mu);
        let mut nu = alg.z - alg.rm * quad(&mu);
        for i in alg.p..6 {
            nu[i] = 0.0;
        }
        let s_inv = (hm * p * hm.transpose() + nalgebra::Matrix6::identity())
            .try_inverse()
            .unwrap();
        let k = p * hm.transpose() * s_inv;
        let mu_want = mu + k * nu;
        let p_want = p - k * hm * p;
        let nis_want = (nu.transpose() * s_inv * nu)[0] + alg.e2;
        prop_assert!((m1 - mu_want).amax() < 1e-12 * mu.amax(), "{m1} {mu_want}");
        prop_assert!((p1 - p_want).amax() < 1e-9 * p.amax(), "{p1} {p_want}");
        prop_assert!((p1 - p1.transpose()).amax() == 0.0);
        prop_assert!((n1 - nis_want).abs() < 1e-8 * (1.0 + nis_want), "{n1} {nis_want}");
        if exact_axis < 3 {
            prop_assert!(p1.row(exact_axis).amax() == 0.0 && m1[exact_axis] == mu[exact_axis]);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The mean the prediction gives for the mirror image `-mu` against the integration of
    /// the differential equations `wdot = u - S C q(w)` from `-mu` written out directly (Euler
    /// `-mu + f0(-mu) dt`, trapezoid `-mu + (f0(-mu) + f1(-mu + f0(-mu) dt)) dt / 2`), with
    /// random inputs and rates; none when the two evaluations have different input matrices
    /// (the same values held in two places are one input).
    #[test]
    fn mirror_prediction_integrates_from_the_mirror(seed in any::<u64>(), trapezoid in any::<bool>()) {
        let mut uni = uniform(seed);
        let s = edwan(0.05);
        let m = model(&s, 4e-3, EkfOptions::default());
        let h = m.constants();
        let sc: nalgebra::SMatrix<f64, 3, 6> = nalgebra::SMatrix::from_fn(|_, _| 20.0 * uni());
        let other = sc * 1.5;
        let u0 = Vector3::new(50.0 * uni(), 50.0 * uni(), 50.0 * uni());
        let u1 = u0 + Vector3::new(uni(), uni(), uni());
        let input = |u, sc| ProcessInput { u, sc, sst: &h.process_noise };
        let (in0, in1) = (input(u0, &sc), input(u1, &sc));
        let mu = Vector3::new(20.0 * uni(), 20.0 * uni(), 20.0 * uni());
        let dt = h.dt;
        let wdot = |u: Vector3<f64>, w: Vector3<f64>| {
            let q = [w.y * w.z, w.x * w.z, w.x * w.y, w.x * w.x, w.y * w.y, w.z * w.z];
            Vector3::from_fn(|i, _| u[i] - (0..6).map(|c| sc[(i, c)] * q[c]).sum::<f64>())
        };
        let from = -mu;
        let euler = from + wdot(u0, from) * dt;
        let (integration, want) = if trapezoid {
            (Integration::Trapezoid, from + (wdot(u0, from) + wdot(u1, euler)) * (0.5 * dt))
        } else {
            (Integration::Euler, euler)
        };
        let ones = Vector3::repeat(1.0);
        let p = Matrix3::identity() * 1e-4;
        let g = Vector3::zeros();
        let (_, _, mirror) =
            predict(h, integration, &mu, &p, &in0, &in1, &g, &ones, 1.0);
        let got = mirror.unwrap();
        prop_assert!((got - want).amax() <= 1e-12 * mu.amax(), "{got} {want}");
        let (_, _, none) = predict(
            h, Integration::Trapezoid, &mu, &p, &in0, &input(u1, &other), &g, &ones, 1.0,
        );
        prop_assert!(none.is_none());
        // The same matrix held elsewhere (a channel set's input, say) is the same input.
        let copy = sc;
        let (_, _, same) = predict(
            h, integration, &mu, &p, &in0, &input(u1, &copy), &g, &ones, 1.0,
        );
        let same = same.unwrap();
        prop_assert!((same - want).amax() <= 1e-12 * mu.amax(), "{same} {want}");
        // A GR-IMU's prediction (a gyro axis) gives none.
        let gyro_z = Vector3::new(1.0, 1.0, 0.0);
        let (_, _, gr) = predict(h, integration, &mu, &p, &in0, &in1, &g, &gyro_z, 1.0);
        prop_assert!(gr.is_none());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn process_model_is_pinv_a(seed in any::<u64>(), extra in 6usize..10) {
        let mut uni = uniform(seed);
        let s = random_triad_layout(&mut uni, extra, 0.5);
        let sig = vec![3e-3; s.len()];
        prop_assume!(EkfModel::new(&s, &EkfSpec::new(1000.0, &sig)).is_ok());
        check_process_model(&s, 3e-3);
    }

    /// Random layouts (origin triad plus 6-9 random sensors), random rates and garbage: the
    /// covariance stays symmetric positive semi-definite and finite, nothing panics.
    #[test]
    fn covariance_stays_symmetric_psd(seed in any::<u64>(), extra in 6usize..10, bad in 0u8..4) {
        let mut uni = uniform(seed);
        let s = random_triad_layout(&mut uni, extra, 2.5);
        let sig = vec![2e-3; s.len()];
        let Ok(m) = EkfModel::new(&s, &EkfSpec::new(1000.0, &sig)) else {
            return Ok(());
        };
        let w = [20.0 * uni(), 20.0 * uni(), 20.0 * uni()];
        let mut ekf = Ekf::new(m, [w[0] + uni(), w[1], w[2]], 1.0).unwrap();
        for k in 0..300 {
            let mut y = outputs(&s, w, [0.0; 3]);
            for v in y.iter_mut() {
                *v += 2e-3 * uni();
            }
            match bad {
                1 if k % 5 == 0 => y[k % s.len()] = f64::NAN,
                2 if k % 11 == 0 => y.iter_mut().for_each(|v| *v = f64::NAN),
                3 if k % 13 == 0 => y[0] = 1e300,
                _ => {}
            }
            let r = ekf.step(&y, &[]).unwrap();
            let p = Matrix3::from_fn(|i, j| r.covariance[i][j]);
            prop_assert!(p.iter().all(|v| v.is_finite()));
            prop_assert!((p - p.transpose()).amax() <= 1e-12 * p.amax());
            let eig = p.symmetric_eigenvalues();
            prop_assert!(eig.min() >= -1e-12 * eig.max(), "{eig}");
        }
    }
}

mod robust;

#[test]
fn run_is_step_by_step() {
    let s = fig6(1.0);
    let w = [3.0, -4.0, 5.0];
    let mut y: Vec<f64> = (0..40).flat_map(|_| outputs(&s, w, [0.0; 3])).collect();
    y[9 * 7 + 2] = f64::NAN;
    let n = 40;
    let mut a = Ekf::new(
        model(&s, 1e-3, EkfOptions::default()),
        [3.2, -3.9, 4.8],
        1.0,
    )
    .unwrap();
    let mut b = a.clone();
    let (mut omega, mut cov, mut nis) = (vec![0.0; 3 * n], vec![0.0; 9 * n], vec![0.0; n]);
    let (mut dof, mut fl, mut ex) = (vec![0; n], vec![0u16; n], vec![true; 9 * n]);
    let out = super::RunOutput {
        omega: &mut omega,
        covariance: &mut cov,
        nis: &mut nis,
        dof: &mut dof,
        flags: &mut fl,
        excluded: &mut ex,
    };
    a.run(&y, &[], out, &mut crate::interrupt::never()).unwrap();
    for k in 0..n {
        let r = b.step(&y[9 * k..9 * k + 9], &[]).unwrap();
        assert_eq!(&omega[3 * k..3 * k + 3], &r.omega);
        assert_eq!(cov[9 * k + 4], r.covariance[1][1]);
        assert_eq!((nis[k], dof[k], fl[k]), (r.nis, r.dof, r.flags));
        for j in 0..9 {
            // Only the NaN channel of sample 7 is left out of this clean spin.
            assert_eq!(ex[9 * k + j], k == 7 && j == 2, "{k} {j}");
        }
    }
    assert!(ex[9 * 7 + 2] && !ex[9 * 8 + 2]);
    assert_eq!(a.state(), b.state());
    let out = super::RunOutput {
        omega: &mut omega[..3],
        covariance: &mut cov,
        nis: &mut nis,
        dof: &mut dof,
        flags: &mut fl,
        excluded: &mut ex,
    };
    assert!(a.run(&y, &[], out, &mut crate::interrupt::never()).is_err());
}

#[test]
fn the_information_form_nis_does_not_cancel_for_a_prior_far_off() {
    // A prior driven to |w| ~ 1e4 (H P H^T ~ 1e8): nu^T S^-1 nu from the 6 x 6 measurement
    // space form (no cancellation there) and from the information form agree.
    let s = edwan(0.05);
    let opts = EkfOptions {
        second_order: false,
        ..EkfOptions::default()
    };
    let m = model(&s, 4e-3, opts);
    let h = m.constants();
    let y = outputs(&s, [20.0, -3.0, 5.0], [0.0; 3]);
    let (_, alg) = m.fast_pass(&y);
    for size in [1e3, 1e4, 1e5, 3e5] {
        let mu = Vector3::new(size, -0.5 * size, 0.3 * size);
        let p = Matrix3::from_diagonal(&Vector3::new(1e-3, 2e-3, 1.5e-3));
        let (_, _, n1) = update_information(h, &mu, &p, &alg).unwrap();
        let (_, _, n2) = update_measurement_space(h, &mu, &p, &alg).unwrap();
        assert!(n2 > 1e3, "{n2}");
        assert!((n1 - n2).abs() <= 1e-6 * n2, "{size}: {n1} vs {n2}");
    }
}

mod sets;
