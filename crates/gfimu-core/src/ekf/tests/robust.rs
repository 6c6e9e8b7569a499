//! Screening, isolation, the branch monitor and saved states, on exact data plus a fault.

use super::{edwan, fig6, model, outputs};
use crate::ekf::{Ekf, EkfOptions, EkfState, STATE_LEN, flags};
use alloc::vec::Vec;

const W: [f64; 3] = [3.0, -4.0, 5.0];

/// Exact outputs with a deterministic dither (so that the NIS is not identically zero).
fn samples(s: &[crate::layout::Sensor], n: usize, sigma: f64) -> Vec<Vec<f64>> {
    let y = outputs(s, W, [0.0; 3]);
    (0..n)
        .map(|k| {
            y.iter()
                .enumerate()
                .map(|(j, v)| v + sigma * (((k * 7 + j * 13) % 11) as f64 / 5.0 - 1.0))
                .collect()
        })
        .collect()
}

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() < tol)
}

#[test]
fn a_glitch_is_rejected_and_reported() {
    let s = edwan(0.05);
    let data = samples(&s, 200, 4e-3);
    let mut ekf = Ekf::new(model(&s, 4e-3, EkfOptions::default()), W, 1e-4).unwrap();
    for (k, y) in data.iter().enumerate() {
        let mut y = y.clone();
        if k == 100 {
            y[3] += 1e3;
        }
        let r = ekf.step(&y, &[]).unwrap();
        if k == 100 {
            assert_eq!(r.flags, flags::USED | flags::GATED);
            assert!(ekf.excluded(3) && (0..12).filter(|&j| ekf.excluded(j)).count() == 1);
        } else if k > 100 {
            assert!(!ekf.excluded(3));
        }
    }
    assert!(close(ekf.omega(), W, 1e-3), "{:?}", ekf.omega());
}

#[test]
fn a_biased_channel_is_isolated_and_its_equations_kept() {
    let s = edwan(0.05);
    let data = samples(&s, 300, 4e-3);
    let mut ekf = Ekf::new(model(&s, 4e-3, EkfOptions::default()), W, 1e-4).unwrap();
    for y in &data {
        let mut y = y.clone();
        y[7] += 0.1; // 25 sd
        ekf.step(&y, &[]).unwrap();
    }
    assert!(ekf.isolated(7));
    assert!((0..12).filter(|&j| ekf.isolated(j)).count() == 1);
    assert!(close(ekf.omega(), W, 1e-3), "{:?}", ekf.omega());
    // Once the bias is gone the channel is used again.
    for y in &data {
        ekf.step(y, &[]).unwrap();
    }
    assert!(!ekf.isolated(7) && !ekf.excluded(7));
}

#[test]
fn branch_images_follow_the_algebraic_equations() {
    // Edwan's equations hold every cross product: only -w. Fig. 6's hold only squares: every
    // sign pattern.
    let images = |s: &[crate::layout::Sensor]| -> Vec<[f64; 3]> {
        model(s, 1e-3, EkfOptions::default())
            .constants()
            .branch_images()
            .collect()
    };
    assert_eq!(images(&edwan(0.05)), [[-1.0, -1.0, -1.0]]);
    assert_eq!(images(&fig6(1.0)).len(), 7);
}

#[test]
fn a_saved_state_carries_on_exactly() {
    let s = edwan(0.05);
    let data = samples(&s, 120, 4e-3);
    let mut a = Ekf::new(model(&s, 4e-3, EkfOptions::default()), W, 1e-3).unwrap();
    for y in &data[..60] {
        let mut y = y.clone();
        y[2] += 0.1;
        a.step(&y, &[]).unwrap();
    }
    let saved = a.state().to_array();
    let ws: Vec<f64> = a.workspace().to_vec();
    let mut b = Ekf::new(model(&s, 4e-3, EkfOptions::default()), [0.0; 3], 1.0).unwrap();
    b.restore(&saved, &ws).unwrap();
    for y in &data[60..] {
        assert_eq!(a.step(y, &[]).unwrap(), b.step(y, &[]).unwrap());
    }
    assert_eq!(EkfState::from_array(&saved).unwrap().to_array(), saved);
    // Not a state, or not this filter's.
    assert!(b.restore(&saved[..STATE_LEN - 1], &ws).is_err());
    let mut nan = saved;
    nan[0] = f64::NAN;
    assert!(b.restore(&nan, &ws).is_err());
    assert!(b.restore(&saved, &ws[1..]).is_err());
}
