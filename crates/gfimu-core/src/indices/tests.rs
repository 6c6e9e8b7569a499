use super::*;
use nalgebra::{DMatrix, Rotation3, Vector3};
use proptest::prelude::*;

fn fig11() -> [Vec<Sensor>; 4] {
    crate::presets::FIG11.map(|p| p.sensors(1.0).unwrap())
}

/// pinv(H^T H) from the reference SVD ([`crate::reference`]) of the 12-column H, independent of
/// this module.
fn reference(sensors: &[Sensor], cols: &[usize]) -> (DMatrix<f64>, f64, usize) {
    let h = DMatrix::from_fn(sensors.len(), cols.len(), |k, j| {
        crate::model::h_row(&sensors[k])[cols[j]]
    });
    let svd = crate::reference::Svd::of(&h);
    let tol = svd.tolerance();
    let rank = svd.s.iter().filter(|&&s| s > tol).count();
    let s_min = svd.s[svd.s.len() - 1];
    let cond = if s_min <= tol {
        f64::INFINITY
    } else {
        svd.s[0] / s_min
    };
    // pinv(H^T H) = pinv(H) pinv(H)^T, better conditioned than the pinv of the Gram matrix.
    let ph = svd.pinv(tol);
    (&ph * ph.transpose(), cond, rank)
}

#[test]
fn table2_to_the_printed_digits() {
    let want = [
        ("a", "1.2247", "2.1213", "0.0000", "1.7321", "3.23", 9),
        ("b", "0.6124", "0.6124", "0.0000", "1.0000", "inf", 6),
        ("c", "1.7321", "1.7321", "0.0000", "1.7321", "3.23", 9),
        ("d", "1.2247", "1.2247", "2.1213", "1.7321", "4.22", 9),
    ];
    for (layout, w) in fig11().iter().zip(want) {
        let ix = indices(layout, GyroAxes::NONE).unwrap();
        let got = (
            w.0,
            format!("{:.4}", ix.wdot_dop.unwrap()),
            format!("{:.4}", ix.sq1_dop.unwrap()),
            format!("{:.4}", ix.sq2_dop.unwrap()),
            format!("{:.4}", ix.f_dop),
            format!("{:.2}", ix.cond),
            ix.rank,
        );
        assert_eq!(
            got,
            (
                w.0,
                w.1.into(),
                w.2.into(),
                w.3.into(),
                w.4.into(),
                w.5.into(),
                w.6
            ),
            "Fig. 11{}",
            w.0
        );
    }
}

#[test]
fn zero_columns_get_exactly_zero_variance_and_are_not_identifiable() {
    let ix = indices(&fig11()[0], GyroAxes::NONE).unwrap();
    for i in 6..9 {
        assert_eq!(ix.covariance[i][i], 0.0);
        assert!(!ix.identifiable.contains(i));
    }
    // Fig. 11b: wdot and omega_SQ1 columns coincide, so neither is identifiable on its own.
    let ix = indices(&fig11()[1], GyroAxes::NONE).unwrap();
    assert_eq!(ix.identifiable.iter().collect::<Vec<_>>(), vec![9, 10, 11]);
}

#[test]
fn gr_imu_groups_are_absent_not_zero() {
    let ix = indices(&fig11()[3], GyroAxes::parse("yz").unwrap()).unwrap();
    assert_eq!(ix.sq1_dop, None);
    assert!(ix.wdot_dop.is_some() && ix.sq2_dop.is_some());
    assert_eq!(ix.unknowns.count(), 5);
    let ix = indices(&fig11()[3], GyroAxes::parse("xyz").unwrap()).unwrap();
    assert_eq!((ix.wdot_dop, ix.sq1_dop, ix.sq2_dop), (None, None, None));
    // Only f is left: every axis is measured by three of the nine sensors, D^T D = 3 I.
    assert!((ix.f_dop - 1.0).abs() < 1e-12, "{}", ix.f_dop);
}

#[test]
fn hanson_cannot_tell_fig11a_from_fig11b() {
    // Section 5: J of Figs. 11a and 11b give the same Hanson indices (wdot_dop = sqrt(1.5),
    // f_dop = 1, cond = sqrt(1.5), computed by hand from J^T J), while H shows that 11b is
    // rank deficient.
    let [a, b, _, _] = fig11();
    let (ha, hb) = (hanson_indices(&a).unwrap(), hanson_indices(&b).unwrap());
    for h in [ha, hb] {
        assert!(
            (h.wdot_dop - 1.5f64.sqrt()).abs() < 1e-12 && (h.f_dop - 1.0).abs() < 1e-12,
            "{h:?}"
        );
        assert!((h.cond - 1.5f64.sqrt()).abs() < 1e-12 && h.rank == 6);
    }
    assert!(indices(&a, GyroAxes::NONE).unwrap().cond.is_finite());
    assert!(indices(&b, GyroAxes::NONE).unwrap().cond.is_infinite());
}

#[test]
fn degenerate_layouts_give_inf_not_errors() {
    let same: Vec<Sensor> = (0..5)
        .map(|_| Sensor::new([0.1, 0.2, 0.3], [1.0, 1.0, 0.0]).unwrap())
        .collect();
    let ix = indices(&same, GyroAxes::NONE).unwrap();
    assert!(ix.cond.is_infinite());
    assert_eq!(ix.rank, 1);
    assert!(indices(&[], GyroAxes::NONE).is_err());
}

fn sensor_strategy() -> impl Strategy<Value = Sensor> {
    (
        prop::array::uniform3(-1.0..1.0f64),
        prop::array::uniform3(-1.0..1.0f64),
    )
        .prop_filter("direction", |(_, d)| Vector3::from(*d).norm() > 0.1)
        .prop_map(|(p, d)| Sensor::new(p, d).unwrap())
}

proptest! {
    #[test]
    fn matches_an_independent_svd(layout in prop::collection::vec(sensor_strategy(), 1..24), g in 0u8..8, l in 1e-3..1.0f64) {
        // Lever arms from 1 mm to 1 m grade the columns of H over several decades.
        let layout: Vec<Sensor> = layout.iter().map(|s| s.scaled(l)).collect();
        let gyro = GyroAxes::from_bits(g);
        let unknowns = VariableSet::unknown_for(gyro);
        let cols: Vec<usize> = unknowns.iter().collect();
        let ix = indices(&layout, gyro).unwrap();
        let (p, cond, rank) = reference(&layout, &cols);
        prop_assert_eq!(ix.rank, rank);
        if cond.is_finite() && cond < 1e6 {
            prop_assert!((ix.cond - cond).abs() <= 1e-7 * cond, "{} vs {}", ix.cond, cond);
            for (a, &i) in cols.iter().enumerate() {
                for (b, &j) in cols.iter().enumerate() {
                    let scale = (p[(a, a)] * p[(b, b)]).sqrt().max(1e-300);
                    prop_assert!((ix.covariance[i][j] - p[(a, b)]).abs() <= 1e-6 * scale);
                }
            }
        } else if cond.is_infinite() {
            prop_assert!(ix.cond.is_infinite() || ix.cond > 1e12);
        }
    }

    #[test]
    fn wdot_and_f_dops_are_invariant_under_rotation(layout in prop::collection::vec(sensor_strategy(), 12..20),
                                                   axis in prop::array::uniform3(-1.0..1.0f64), angle in -3.0..3.0f64) {
        let ix = indices(&layout, GyroAxes::NONE).unwrap();
        prop_assume!(ix.rank == 12 && ix.cond < 1e3);
        prop_assume!(Vector3::from(axis).norm() > 0.1);
        let rot = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::from(axis)), angle);
        let turned: Vec<Sensor> = layout.iter().map(|s| s.rotated(rot.matrix())).collect();
        let jx = indices(&turned, GyroAxes::NONE).unwrap();
        let (a, b) = (ix.wdot_dop.unwrap(), jx.wdot_dop.unwrap());
        prop_assert!((a - b).abs() <= 1e-9 * a, "{} vs {}", a, b);
        prop_assert!((ix.f_dop - jx.f_dop).abs() <= 1e-9 * ix.f_dop);
    }

    #[test]
    fn dops_scale_with_the_lever_arm(layout in prop::collection::vec(sensor_strategy(), 12..20), l in 0.01..10.0f64) {
        let ix = indices(&layout, GyroAxes::NONE).unwrap();
        prop_assume!(ix.rank == 12 && ix.cond < 1e3);
        let scaled: Vec<Sensor> = layout.iter().map(|s| s.scaled(l)).collect();
        let jx = indices(&scaled, GyroAxes::NONE).unwrap();
        // H's wdot and quadratic columns scale with l, f columns do not: wdot_dop ~ 1/l.
        let (a, b) = (ix.wdot_dop.unwrap(), jx.wdot_dop.unwrap());
        prop_assert!((a / l - b).abs() <= 1e-8 * b, "{} vs {}", a / l, b);
        let (a, b) = (ix.sq1_dop.unwrap(), jx.sq1_dop.unwrap());
        prop_assert!((a / l - b).abs() <= 1e-8 * b);
        prop_assert!((ix.f_dop - jx.f_dop).abs() <= 1e-8 * ix.f_dop);
    }
}

#[test]
fn batch_equals_one_by_one_and_names_the_bad_layout() {
    let layouts = fig11();
    let pos: Vec<[f64; 3]> = layouts
        .iter()
        .flatten()
        .map(|s| (*s.position()).into())
        .collect();
    let dir: Vec<[f64; 3]> = layouts
        .iter()
        .flatten()
        .map(|s| (*s.direction()).into())
        .collect();
    let mut got = vec![];
    indices_batch(
        &pos,
        &dir,
        9,
        GyroAxes::NONE,
        &mut |_b: usize, ix: &Indices| got.push(ix.clone()),
    )
    .unwrap();
    assert_eq!(got.len(), 4);
    for (l, g) in layouts.iter().zip(&got) {
        let one = indices(l, GyroAxes::NONE).unwrap();
        assert_eq!((one.rank, one.identifiable), (g.rank, g.identifiable));
        for i in 0..12 {
            for j in 0..12 {
                assert!((one.covariance[i][j] - g.covariance[i][j]).abs() < 1e-14);
            }
        }
    }
    let mut bad = pos.clone();
    bad[2 * 9 + 4][1] = f64::NAN;
    let mut calls = 0;
    let e = indices_batch(
        &bad,
        &dir,
        9,
        GyroAxes::NONE,
        &mut |_b: usize, _: &Indices| calls += 1,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("layout 2, sensor 4, component 1"),
        "{e}"
    );
    assert_eq!(calls, 0);
    assert!(
        indices_batch(
            &pos,
            &dir,
            7,
            GyroAxes::NONE,
            &mut |_b: usize, _: &Indices| {}
        )
        .is_err()
    );
}
