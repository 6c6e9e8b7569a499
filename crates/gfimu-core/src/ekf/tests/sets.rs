//! The equations of a channel set and of a sample with every channel used against a direct
//! least-squares computation, and a filter with a channel out against the filter of the layout
//! without that channel.

use super::*;
use crate::ekf::model::SetEquations;
use crate::ekf::state::{CHANNEL_STATE_LEN, WS_WEIGHT};
use nalgebra::{DMatrix, DVector, Vector6};

/// A random layout of `n` sensors in a 10 cm cube (the same draw for the same seed).
fn random_layout(n: usize, seed: u64) -> Vec<Sensor> {
    let mut uni = uniform(seed);
    random_triad_layout(&mut uni, n - 3, 0.3)
}

/// Noisy outputs of a spin with angular acceleration, sd `sigma`.
fn noisy(s: &[Sensor], sigma: f64, seed: u64) -> Vec<f64> {
    let mut uni = uniform(seed);
    let mut y = outputs(s, [2.0, -3.0, 5.0], [1.0, 0.5, -2.0]);
    for v in &mut y {
        *v += sigma * 1.7 * uni();
    }
    y
}

/// `(|r|^2, x)` of the weighted least-squares fit of `y` on the columns of `t` by the crate's
/// SVD (singular values below `1e-10` of the largest dropped).
fn lsq(t: &DMatrix<f64>, y: &DVector<f64>) -> (f64, DVector<f64>) {
    let d = crate::svd::svd(t).unwrap();
    let smax = d.singular_values[0];
    let mut x = DVector::zeros(t.ncols());
    for j in 0..d.singular_values.len() {
        let s = d.singular_values[j];
        if s > 1e-10 * smax {
            let c = d.u.column(j).dot(y) / s;
            x += d.v.column(j) * c;
        }
    }
    let r = y - t * &x;
    (r.norm_squared(), x)
}

/// The whitened rows `[a | c]` and outputs of the channels with weight `w_k > 0`, scaled by
/// `sqrt(w_k)`.
fn weighted_rows(
    m: &EkfModel<Vec<f64>>,
    y: &[f64],
    weight: &[f64],
) -> (DMatrix<f64>, DVector<f64>, DMatrix<f64>) {
    let used: Vec<usize> = (0..y.len()).filter(|&k| weight[k] > 0.0).collect();
    let row = |k: usize| &m.tables()[k * ROW_LEN..(k + 1) * ROW_LEN];
    let t = DMatrix::from_fn(used.len(), 12, |i, j| {
        weight[used[i]].sqrt() * row(used[i])[3 + j]
    });
    let yw = DVector::from_fn(used.len(), |i, _| {
        weight[used[i]].sqrt() * y[used[i]] * row(used[i])[0]
    });
    let a = t.columns(0, 6).into_owned();
    (t, yw, a)
}

/// The w-independent squared residual: the fit of the whitened outputs on `[U, C]`; and
/// `C^T (I - H) y` (what the compressed equations carry: `rm^T z`).
fn direct(m: &EkfModel<Vec<f64>>, y: &[f64], weight: &[f64]) -> (f64, Vector6<f64>) {
    let (t, yw, a) = weighted_rows(m, y, weight);
    let (e2, _) = lsq(&t, &yw);
    let (_, theta) = lsq(&a, &yw);
    let resid = &yw - &a * theta;
    let c = t.columns(6, 6);
    let g = c.transpose() * resid;
    (e2, Vector6::from_fn(|i, _| g[i]))
}

fn ws_of(weight: &[f64]) -> Vec<f64> {
    let mut ws = vec![0.0; weight.len() * CHANNEL_STATE_LEN];
    for (k, &w) in weight.iter().enumerate() {
        ws[k * CHANNEL_STATE_LEN + WS_WEIGHT] = w;
    }
    ws
}

#[test]
fn a_channel_sets_equations_are_its_least_squares_fit() {
    for (n, excluded, huber) in [
        (12, vec![1], false),
        (24, vec![1, 5], false),
        (40, vec![3], true),
    ] {
        let s = random_layout(n, 7 + n as u64);
        let m = model(&s, 1e-3, EkfOptions::default());
        let y = noisy(&s, 1e-3, 3);
        let mut weight = vec![1.0; n];
        for &k in &excluded {
            weight[k] = 0.0;
        }
        if huber {
            weight[7] = 0.4;
        }
        let g = m.gram(|k| weight[k]).unwrap();
        let set = SetEquations::new(g);
        let ws = ws_of(&weight);
        let (u, alg, _) = m.set_pass(&set, &y, &ws);
        let alg = set.gram.algebraic(&alg);
        let (e2, cg) = direct(&m, &y, &weight);
        let scale = cg.amax();
        // rm^T z = C^T (I - H) y: the compressed equations carry the projected outputs.
        let carried = alg.rm.transpose() * alg.z;
        assert!((carried - cg).amax() <= 1e-9 * scale, "{n}: {carried} {cg}");
        assert!(
            (alg.e2 - e2).abs() <= 1e-8 * (1.0 + e2),
            "{n}: {} {e2}",
            alg.e2
        );
        assert_eq!(alg.dof, n - excluded.len() - 6);
        // The process input of the same channels from the reference-residual pass.
        let (u_ref, own, _) = m.gram_pass(&g, &y, &ws, &Vector6::zeros(), &Vector6::zeros());
        let (u, u_ref) = (u.unwrap(), u_ref.unwrap());
        assert!((u - u_ref).amax() <= 1e-9 * u.amax(), "{u} {u_ref}");
        let own = g.algebraic(&own);
        assert!((own.rm.transpose() * own.z - carried).amax() <= 1e-9 * scale);
    }
}

#[test]
fn every_channel_used_the_residual_of_many_parity_rows_is_that_of_the_fit() {
    for n in [20, 40, 96] {
        let s = random_layout(n, n as u64);
        let m = model(&s, 1e-3, EkfOptions::default());
        let h = m.constants();
        let parity = h.dof() - h.algebraic_rank();
        assert_eq!(
            h.projected_parity,
            parity > super::super::model::DIRECT_PARITY_ROWS
        );
        let y = noisy(&s, 1e-3, 5);
        let (_, alg) = m.fast_pass(&y);
        // The parity rows of N^T applied to y, from the tables.
        let start = n * (ROW_LEN + FAST_LEN);
        let rows = &m.tables()[start..start + parity * n];
        let by_rows: f64 = rows
            .chunks_exact(n)
            .map(|r| r.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>().powi(2))
            .sum();
        let (e2, _) = direct(&m, &y, &vec![1.0; n]);
        assert!(
            (alg.e2 - e2).abs() <= 1e-8 * (1.0 + e2),
            "{n}: {} {e2}",
            alg.e2
        );
        assert!(
            (by_rows - e2).abs() <= 1e-8 * (1.0 + e2),
            "{n}: {by_rows} {e2}"
        );
        assert_eq!(alg.dof, n - 6);
    }
}

#[test]
fn a_channel_out_for_a_whole_run_is_the_layout_without_it() {
    for s in [edwan(0.05), random_layout(24, 11), random_layout(40, 12)] {
        let n = s.len();
        let mut fewer = s.clone();
        fewer.remove(1);
        let w0 = [2.2, -2.9, 4.8];
        let mut full = Ekf::new(model(&s, 1e-3, EkfOptions::default()), w0, 1e-2).unwrap();
        let mut without = Ekf::new(model(&fewer, 1e-3, EkfOptions::default()), w0, 1e-2).unwrap();
        for k in 0..300 {
            // A constant spin (the samples agree with the filter's process model, so the
            // fault test of the full channel set has nothing to find).
            let mut y = outputs(&s, [2.0, -3.0, 5.0], [0.0; 3]);
            let mut uni = uniform(100 + k);
            for v in &mut y {
                *v += 1e-3 * 1.7 * uni();
            }
            let mut y_fewer = y.clone();
            y_fewer.remove(1);
            y[1] = f64::NAN;
            let a = full.step(&y, &[]).unwrap();
            let b = without.step(&y_fewer, &[]).unwrap();
            assert_eq!(a.flags & !flags::DROPPED, b.flags, "{n} {k}");
            assert_eq!(a.dof, b.dof);
            for i in 0..3 {
                assert!(
                    (a.omega[i] - b.omega[i]).abs() <= 1e-9,
                    "{n} {k}: {a:?} {b:?}"
                );
            }
            assert!(
                (a.nis - b.nis).abs() <= 1e-7 * (1.0 + b.nis),
                "{n} {k}: {a:?} {b:?}"
            );
        }
    }
}
