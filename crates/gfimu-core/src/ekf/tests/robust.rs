//! Screening, isolation, the branch monitor and saved states, on exact data plus a fault.

use super::{edwan, fig6, model, outputs};
use crate::ekf::{Ekf, EkfOptions, EkfState, STATE_LEN, flags};
use alloc::vec::Vec;
use proptest::prelude::*;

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

/// Exact outputs of a spin at `w` with the deterministic dither of [`samples`].
fn spin_samples(s: &[crate::layout::Sensor], w: [f64; 3], n: usize, sigma: f64) -> Vec<Vec<f64>> {
    let y = outputs(s, w, [0.0; 3]);
    (0..n)
        .map(|k| {
            y.iter()
                .enumerate()
                .map(|(j, v)| v + sigma * (((k * 7 + j * 13) % 11) as f64 / 5.0 - 1.0))
                .collect()
        })
        .collect()
}

#[test]
fn no_sample_after_a_huge_finite_glitch_is_valid_and_absurd() {
    // A glitch on a tangential channel drives the trapezoid's prior far off (|w| ~ 1e11); the
    // NIS of that prior must say so (it used to cancel to 0 and the sample was used, P ~ 1e-26).
    let s = edwan(0.05);
    let m = model(&s, 4e-3, EkfOptions::default());
    for w in [[10.0, 0.0, 0.0], [0.0, 0.0, 10.0], W] {
        let data = spin_samples(&s, w, 160, 4e-3);
        let speed = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        for channel in 0..12 {
            for e in [3, 8, 11, 14, 17, 20] {
                for sign in [1.0, -1.0] {
                    let mut ekf = Ekf::new(m.clone(), w, 1e-2).unwrap();
                    for (k, y) in data.iter().enumerate() {
                        let mut y = y.clone();
                        if k == 100 {
                            y[channel] = sign * 10f64.powi(e);
                        }
                        let r = ekf.step(&y, &[]).unwrap();
                        let size = r.omega.iter().map(|v| v * v).sum::<f64>().sqrt();
                        assert!(
                            r.flags & flags::USED == 0 || size < 10.0 * speed,
                            "w {w:?}, y[{channel}] = {}: sample {k} valid at {:?}",
                            sign * 10f64.powi(e),
                            r.omega
                        );
                        if k == 100 {
                            assert!(r.flags & flags::REINIT == 0, "re-initialised on the glitch");
                        }
                    }
                    assert!(close(ekf.omega(), w, 1e-2), "{:?}", ekf.omega());
                }
            }
        }
    }
}

#[test]
fn a_glitch_of_any_size_excludes_its_own_channel() {
    // A tangential pair (the two channels that alone measure one angular acceleration) cannot be
    // told apart and goes together; no other channel is excluded, whatever the size (rounding
    // used to pick the partner alone from 1e9 on).
    let s = edwan(0.05);
    let m = model(&s, 4e-3, EkfOptions::default());
    let data = samples(&s, 120, 4e-3);
    for channel in 0..12 {
        for e in 3..=11 {
            for sign in [1.0, -1.0] {
                let v = sign * 10f64.powi(e);
                let mut ekf = Ekf::new(m.clone(), W, 1e-2).unwrap();
                for (k, y) in data.iter().enumerate() {
                    let mut y = y.clone();
                    if k == 100 {
                        y[channel] = v;
                    }
                    let r = ekf.step(&y, &[]).unwrap();
                    if k == 100 {
                        assert!(
                            r.flags & flags::GATED != 0,
                            "y[{channel}] = {v}: {}",
                            r.flags
                        );
                        assert!(ekf.excluded(channel), "y[{channel}] = {v}");
                        for j in (0..12).filter(|&j| j != channel && ekf.excluded(j)) {
                            assert!(
                                crate::ekf::robust::parallel_faults(ekf.model(), channel, j),
                                "y[{channel}] = {v} excludes {j} too"
                            );
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn an_euler_filter_survives_a_glitch_only_its_differential_equations_see() {
    // Fig. 6's tangential channels enter the differential equations only: with Euler the
    // glitch drove the next prediction, and the filter stayed about 14 rad/s off.
    let s = fig6(0.05);
    let opts = EkfOptions {
        integration: crate::ekf::Integration::Euler,
        ..EkfOptions::default()
    };
    let m = model(&s, 4e-3, opts);
    let n = (W[0] * W[0] + W[1] * W[1] + W[2] * W[2]).sqrt();
    let w = [10.0 * W[0] / n, 10.0 * W[1] / n, 10.0 * W[2] / n];
    let data = spin_samples(&s, w, 400, 4e-3);
    for channel in 0..9 {
        for v in [3e3, -3e3, 3e1, 1e5] {
            let mut ekf = Ekf::new(m.clone(), w, 1e-2).unwrap();
            for (k, y) in data.iter().enumerate() {
                let mut y = y.clone();
                if k == 100 {
                    y[channel] = v;
                }
                ekf.step(&y, &[]).unwrap();
            }
            assert!(
                close(ekf.omega(), w, 1e-2),
                "y[{channel}] = {v}: {:?}",
                ekf.omega()
            );
        }
    }
}

#[test]
fn tan2001_isolates_a_bias_of_ten_sd_on_any_channel() {
    // Three algebraic equations for three rate axes: nothing is left to check a sample with the
    // rate free, but with the rate known (the prediction) every channel is isolable.
    let s = crate::presets::TAN2001.sensors(1.0).unwrap();
    let sigma = 3.9e-3;
    let m = model(&s, sigma, EkfOptions::default());
    let cap = crate::faults::fault_capability(&s, crate::layout::GyroAxes::NONE).unwrap();
    assert!(cap.isolable.iter().all(|&i| i));
    let data = samples(&s, 1400, sigma);
    for channel in 0..9 {
        let mut ekf = Ekf::new(m.clone(), W, 1e-2).unwrap();
        let mut excluded = 0;
        for (k, y) in data.iter().enumerate() {
            let mut y = y.clone();
            if k >= 100 {
                y[channel] += 10.0 * sigma;
            }
            ekf.step(&y, &[]).unwrap();
            if k >= 1100 && ekf.excluded(channel) {
                excluded += 1;
            }
        }
        assert!(
            excluded >= 270,
            "channel {channel}: excluded {excluded} of 300"
        );
        assert!(
            close(ekf.omega(), W, 1e-3),
            "channel {channel}: {:?}",
            ekf.omega()
        );
    }
}

/// The first sample at or after `start` whose flags hold `bit`, over `n` samples with a bias of
/// `bias` on `channel` from `start` on (`None`: never).
fn first_flagged(
    s: &[crate::layout::Sensor],
    sigma: f64,
    channel: usize,
    bias: f64,
    start: usize,
    n: usize,
    bit: u16,
) -> (Option<usize>, usize, Ekf<Vec<f64>, Vec<f64>>) {
    let data = samples(s, n, sigma);
    let mut ekf = Ekf::new(model(s, sigma, EkfOptions::default()), W, 1e-4).unwrap();
    let (mut first, mut count) = (None, 0);
    for (k, y) in data.iter().enumerate() {
        let mut y = y.clone();
        if k >= start {
            y[channel] += bias;
        }
        let r = ekf.step(&y, &[]).unwrap();
        if r.flags & bit != 0 {
            count += 1;
            first = first.or(Some(k));
        }
    }
    (first, count, ekf)
}

#[test]
fn a_fault_the_layout_only_detects_is_flagged_not_isolated() {
    // Fig. 6: channel 0 (the origin's x) leaves a residual that another channel's fault
    // leaves too.
    let s = fig6(1.0);
    let caps = crate::faults::fault_capability(&s, crate::layout::GyroAxes::NONE).unwrap();
    assert!(caps.detectable[0] && !caps.isolable[0]);
    let sigma = 4e-3;
    let (start, n) = (200, 1400);
    let (first, count, ekf) =
        first_flagged(&s, sigma, 0, 10.0 * sigma, start, n, flags::FAULT_DETECTED);
    let first = first.expect("the fault is flagged");
    assert!(
        (start..start + 1000).contains(&first),
        "first flag at {first}"
    );
    assert!(count > 0);
    assert!((0..9).all(|j| !ekf.isolated(j)));
    // The clean run flags nothing.
    let (clean, clean_count, _) = first_flagged(&s, sigma, 0, 0.0, start, n, flags::FAULT_DETECTED);
    assert_eq!((clean, clean_count), (None, 0));
}

#[test]
fn a_fault_the_layout_isolates_is_isolated_rather_than_flagged() {
    let s = edwan(0.05);
    let caps = crate::faults::fault_capability(&s, crate::layout::GyroAxes::NONE).unwrap();
    assert!(caps.isolable[0]);
    let sigma = 4e-3;
    let (start, n) = (200, 1400);
    let (first, _, ekf) = first_flagged(&s, sigma, 0, 10.0 * sigma, start, n, flags::ISOLATED);
    let first = first.expect("the channel is isolated");
    assert!(
        (start..start + 1000).contains(&first),
        "isolated at {first}"
    );
    assert!(ekf.isolated(0));
    let (_, unattributed, _) =
        first_flagged(&s, sigma, 0, 10.0 * sigma, start, n, flags::FAULT_DETECTED);
    assert_eq!(unattributed, 0);
}

/// Samples gated in a row after which a channel's exponential count of them,
/// `sum_{i<n} exp(-i dt / T) = (1 - r^n) / (1 - r)` (`r = exp(-dt / T)`, `T` =
/// [`crate::ekf::robust::FAULT_WINDOW`]), exceeds `PERSISTENT_SHARE T / dt`.
fn persistent_after(dt: f64) -> usize {
    use crate::ekf::robust::{FAULT_WINDOW, PERSISTENT_SHARE};
    let r = (-dt / FAULT_WINDOW).exp();
    (1..)
        .find(|&n| (1.0 - r.powi(n as i32)) / (1.0 - r) * dt > PERSISTENT_SHARE * FAULT_WINDOW)
        .unwrap()
}

/// Channel `k` of the dithered spin biased by `bias` from sample `onset`: the flags of every
/// sample and the filter at the end.
fn biased_run(
    k: usize,
    bias: f64,
    onset: usize,
    n: usize,
    options: EkfOptions,
) -> (Vec<u16>, Ekf<Vec<f64>, Vec<f64>>) {
    let s = edwan(0.05);
    let data = samples(&s, n, 4e-3);
    let mut ekf = Ekf::new(model(&s, 4e-3, options), W, 1e-4).unwrap();
    let flags = data
        .iter()
        .enumerate()
        .map(|(i, y)| {
            let mut y = y.clone();
            if i >= onset {
                y[k] += bias;
            }
            ekf.step(&y, &[]).unwrap().flags
        })
        .collect();
    (flags, ekf)
}

#[test]
fn a_channel_rejected_on_every_sample_is_isolated_where_the_layout_can() {
    // O:x off by 250 sd with the strike count out of reach: isolated at the sample where the
    // count of its rejections crosses, and never flagged as unattributed.
    let options = EkfOptions {
        isolate_after: 1_000_000,
        ..EkfOptions::default()
    };
    let (onset, n) = (100, 1200);
    let (flags, ekf) = biased_run(0, 1.0, onset, n, options);
    let cross = onset + persistent_after(1e-3) - 1;
    assert!(flags[onset..cross].iter().all(|f| f & flags::ISOLATED == 0));
    assert!(flags[onset..cross].iter().all(|f| f & flags::GATED != 0));
    assert!(flags[cross..].iter().all(|f| f & flags::ISOLATED != 0));
    assert!(flags.iter().all(|f| f & flags::FAULT_DETECTED == 0));
    assert!(ekf.isolated(0) && (1..12).all(|j| !ekf.isolated(j)));
    assert!(close(ekf.omega(), W, 1e-3), "{:?}", ekf.omega());
}

#[test]
fn a_channel_rejected_on_every_sample_is_a_detected_fault_where_the_layout_cannot() {
    // +x:y (whose fault looks like +y:x's) off by 250 sd: the pair is rejected on every sample,
    // the fault test never runs (it needs every channel), and the persistent rejection flags
    // the fault from the sample where the count crosses; nothing is isolated.
    let s = edwan(0.05);
    let m = model(&s, 4e-3, EkfOptions::default());
    assert!(!m.isolable(4) && crate::ekf::robust::parallel_faults(&m, 4, 6));
    let (onset, n) = (100, 1200);
    let (flags, ekf) = biased_run(4, 1.0, onset, n, EkfOptions::default());
    let cross = onset + persistent_after(1e-3) - 1;
    assert!(
        flags[..cross]
            .iter()
            .all(|f| f & flags::FAULT_DETECTED == 0)
    );
    assert!(
        flags[cross..]
            .iter()
            .all(|f| f & flags::FAULT_DETECTED != 0)
    );
    assert!(flags[onset..].iter().all(|f| f & flags::GATED != 0));
    assert!(flags.iter().all(|f| f & flags::ISOLATED == 0));
    assert!((0..12).all(|j| !ekf.isolated(j)));
    assert!(ekf.excluded(4) && ekf.excluded(6));
    assert!(close(ekf.omega(), W, 1e-2), "{:?}", ekf.omega());
}

/// The channels whose faults leave residuals parallel to channel `k`'s (and `k`), from the
/// residual projector computed directly ([`crate::reference::residual_projector`]):
/// `|P_kj| >= (1 - 1e-6) sqrt(P_kk P_jj)`.
fn parallel_group(s: &[crate::layout::Sensor], k: usize) -> Vec<usize> {
    let p = crate::reference::residual_projector(s);
    (0..s.len())
        .filter(|&j| {
            j == k
                || (p[(k, k)] > 1e-9
                    && p[(j, j)] > 1e-9
                    && p[(k, j)].abs() >= (1.0 - 1e-6) * (p[(k, k)] * p[(j, j)]).sqrt())
        })
        .collect()
}

#[test]
fn a_fault_the_layout_only_detects_withholds_the_channels_it_cannot_be_told_from() {
    // +x:y biased by 10 sd: the fault test picks the pair (+x:y, +y:x), which alone measures
    // wdot_z, and withholds it for WITHHOLD_TIME at a time; no other channel is left out and
    // the rate does not drift.
    use crate::ekf::robust::WITHHOLD_TIME;
    let s = edwan(0.05);
    let group = parallel_group(&s, 4);
    assert_eq!(group, [4, 6]);
    let sigma = 4e-3;
    let (onset, n) = (200, 1400);
    let data = samples(&s, n, sigma);
    let mut ekf = Ekf::new(model(&s, sigma, EkfOptions::default()), W, 1e-4).unwrap();
    let mut runs: Vec<usize> = Vec::new();
    let mut first = None;
    for (i, y) in data.iter().enumerate() {
        let mut y = y.clone();
        if i >= onset {
            y[4] += 10.0 * sigma;
        }
        let r = ekf.step(&y, &[]).unwrap();
        let held = ekf.state().withheld;
        if let Some(k) = held {
            assert!(group.contains(&k), "sample {i}: withheld {k}");
            assert!(r.flags & flags::FAULT_DETECTED != 0, "sample {i}");
            assert!(r.flags & flags::ISOLATED == 0, "sample {i}");
            if first.is_some() {
                // Left out: the group, and nothing else.
                for j in 0..12 {
                    assert_eq!(ekf.excluded(j), group.contains(&j), "sample {i}, {j}");
                }
            }
            first = first.or(Some(i));
            match runs.last_mut() {
                Some(len) if i > 0 && *len > 0 => *len += 1,
                _ => runs.push(1),
            }
        } else if runs.last().is_some_and(|&len| len > 0) {
            runs.push(0);
        }
        if i >= onset {
            assert!(close(r.omega, W, 2e-2), "sample {i}: {:?}", r.omega);
        }
    }
    let first = first.expect("the group is withheld");
    assert!(
        (onset..onset + 1000).contains(&first),
        "withheld at {first}"
    );
    // The sample that withholds the group, then WITHHOLD_TIME / dt samples left out; the last
    // run may be cut short by the end of the data.
    let samples_withheld = (WITHHOLD_TIME / 1e-3) as usize + 1;
    let runs: Vec<usize> = runs.into_iter().filter(|&len| len > 0).collect();
    assert!(runs.len() >= 2, "{runs:?}");
    for &len in &runs[..runs.len() - 1] {
        assert_eq!(len, samples_withheld, "{runs:?}");
    }
    assert!((0..12).all(|j| !ekf.isolated(j)));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn the_withheld_group_is_the_channels_with_parallel_fault_residuals(
        extra in proptest::collection::vec(
            (proptest::array::uniform3(-0.1f64..0.1), proptest::array::uniform3(-1.0f64..1.0)),
            4..8,
        ),
        pick in 0usize..32,
        pair in proptest::bool::ANY,
    ) {
        // A triad, random channels and (optionally) a tangential pair, which alone measures
        // wdot_z: the faults of the pair leave parallel residuals.
        let mut s = super::sensors(&super::triad());
        if pair {
            s.push(crate::layout::Sensor::new([0.1, 0.0, 0.0], [0.0, 1.0, 0.0]).unwrap());
            s.push(crate::layout::Sensor::new([0.0, 0.1, 0.0], [1.0, 0.0, 0.0]).unwrap());
        }
        for (p, d) in &extra {
            prop_assume!(d.iter().map(|v| v * v).sum::<f64>() > 0.01);
            s.push(crate::layout::Sensor::new(*p, *d).unwrap());
        }
        let sig = vec![4e-3; s.len()];
        let Ok(m) = crate::ekf::EkfModel::new(&s, &crate::ekf::EkfSpec::new(1000.0, &sig)) else {
            return Ok(());
        };
        let k = pick % s.len();
        let mut state = crate::ekf::state::initial_state(
            &nalgebra::Vector3::zeros(),
            &nalgebra::Matrix3::identity(),
            20,
        );
        state.withheld = Some(k);
        let want = parallel_group(&s, k);
        let got: Vec<usize> =
            (0..s.len()).filter(|&j| crate::ekf::robust::withheld(&m, &state, j)).collect();
        prop_assert_eq!(got, want);
        state.withheld = None;
        prop_assert!((0..s.len()).all(|j| !crate::ekf::robust::withheld(&m, &state, j)));
    }
}

#[test]
fn the_fault_test_keeps_the_evidence_of_an_alarm_it_cannot_attribute() {
    // tan2001 (3 algebraic equations, all compressed: p = dof), at the exact rate. Equal biases
    // on channels 7 and 4 for 12 samples leave equal GLRs (an unclear pick), then the bias of
    // channel 7 alone. With the rate known the whitened innovation of a bias `v` (in sds, one
    // per channel) has `c_j . nu = (P v)_j` and `|c_j|^2 = P_jj`, so the CUSUM and the GLR of
    // every alarm follow from P: each alarm is replayed here from the projector.
    use crate::ekf::robust::{
        CUSUM_ALARM, CUSUM_SLACK, FaultAlarm, GLR_MARGIN, GLR_SHARE, fault_test,
    };
    use nalgebra::{DVector, Matrix3, Vector3};
    let s = crate::presets::TAN2001.sensors(1.0).unwrap();
    let n = s.len();
    let sigma = 4e-3;
    let m = model(&s, sigma, EkfOptions::default());
    let p_proj = crate::reference::residual_projector(&s);
    let dof = n - 6;
    assert_eq!(m.constants().algebraic_rank(), dof);
    let exact = outputs(&s, W, [0.0; 3]);
    let mut ws = vec![0.0; m.workspace_len()];
    crate::ekf::state::clear_workspace(&mut ws);
    let mut state = crate::ekf::state::initial_state(&Vector3::zeros(), &Matrix3::zeros(), 20);
    let (mu, p) = (Vector3::from(W), Matrix3::zeros());
    let (k, j, sds) = (7, 4, 8.0);
    let reference = (1.0 + CUSUM_SLACK) * dof as f64;
    let (mut cusum, mut count, mut sum) = (0.0, 0usize, DVector::<f64>::zeros(n));
    let mut alarms = Vec::new();
    for i in 0..400 {
        let mut v = DVector::<f64>::zeros(n);
        v[k] = sds;
        if i < 12 {
            v[j] = sds;
        }
        let y: Vec<f64> = (0..n).map(|c| exact[c] + v[c] * sigma).collect();
        let pv = &p_proj * &v;
        let nis = v.dot(&pv);
        let (_, alg) = m.fast_pass(&y);
        let got = fault_test(&m, &mut ws, &mut state, nis, &alg, &mu, &p);
        // The rule from first principles.
        cusum = f64::max(cusum + nis - reference, 0.0);
        let mut want = FaultAlarm::None;
        if cusum > dof as f64 {
            sum += &pv;
            count += 1;
            if cusum >= CUSUM_ALARM {
                let glr = |c: usize| sum[c] * sum[c] / (count as f64 * p_proj[(c, c)]);
                let best = (0..n).max_by(|&a, &b| glr(a).total_cmp(&glr(b))).unwrap();
                let group = parallel_group(&s, best);
                let second = (0..n)
                    .filter(|c| !group.contains(c))
                    .map(glr)
                    .fold(0.0, f64::max);
                let total = sum.dot(&(&p_proj * &sum)) / count as f64;
                if glr(best) - second > GLR_MARGIN && glr(best) >= GLR_SHARE * total {
                    assert_eq!(best, k);
                    want = FaultAlarm::Isolated;
                    cusum = 0.0;
                    count = 0;
                    sum.fill(0.0);
                } else {
                    want = FaultAlarm::Unattributed;
                    cusum = dof as f64;
                }
                alarms.push((i, want));
            }
        }
        assert_eq!(got, want, "sample {i}");
        if want == FaultAlarm::Isolated {
            break;
        }
    }
    // At least one unclear alarm before the one that isolates channel 7.
    assert!(alarms.len() >= 2, "{alarms:?}");
    assert!(
        alarms[..alarms.len() - 1]
            .iter()
            .all(|a| a.1 == FaultAlarm::Unattributed)
    );
    assert_eq!(alarms.last().unwrap().1, FaultAlarm::Isolated, "{alarms:?}");
    assert!(state.n_isolated == 1 && ws[k * crate::ekf::CHANNEL_STATE_LEN + 1] > 0.5);
}
