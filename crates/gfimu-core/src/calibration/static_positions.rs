//! Multi-position static calibration: the statistics of the intervals at rest, the gravity
//! vector of one orientation, and the alternating least squares that starts the joint fit.
//!
//! At rest in orientation `m` channel `j` senses `ybar_mj = k_j . f_m + b_j` with the specific
//! force `f_m = -g` of magnitude `gravity`. Given the channels, `f_m` is the norm-constrained
//! least-squares solution ([`gravity_vector`]); given the `f_m`, each channel's `(k_j, b_j)` is
//! an ordinary least-squares fit over the orientations. Alternating the two converges to the
//! maximum-likelihood multi-position calibration up to a common rotation of all `k_j` and `f_m`
//! (the gauge of [`super::gauge`]).
//!
//! ```
//! use gfimu_core::calibration::{Vec3, static_positions::gravity_vector};
//! // Three orthogonal unit channels without bias see f = (0, 0, 9.81) exactly.
//! let k = [Vec3::x(), Vec3::y(), Vec3::z()];
//! let f = gravity_vector(&k, &[0.0, 0.0, 9.81], &[1.0; 3], 9.81).unwrap();
//! assert!((f - Vec3::new(0.0, 0.0, 9.81)).norm() < 1e-12);
//! ```

use alloc::vec;
use alloc::vec::Vec;

use nalgebra::{Matrix3, Matrix4, Vector4};

use super::Vec3;

/// Whether a sample value is usable: finite and below the saturation threshold.
#[inline]
pub fn usable(value: f64, range: f64) -> bool {
    value.is_finite() && value.abs() < range
}

/// Per-interval means of every channel, the number of usable samples behind each mean, and
/// the pooled within-interval standard deviation of each channel.
#[derive(Debug, Clone, PartialEq)]
pub struct IntervalStatistics {
    /// Channels (columns).
    pub width: usize,
    /// `(K, width)` row-major means (NaN where an interval has no usable sample).
    pub means: Vec<f64>,
    /// `(K, width)` counts of usable samples.
    pub counts: Vec<f64>,
    /// `(width,)` pooled standard deviation about the interval means (NaN without data).
    pub pooled_sd: Vec<f64>,
}

/// The statistics of the `intervals` (half-open sample ranges) of `data`, an `(n, width)`
/// row-major table; values that are not finite or have `|value| >= range` are left out.
pub fn interval_statistics(
    data: &[f64],
    width: usize,
    range: f64,
    intervals: &[(usize, usize)],
) -> IntervalStatistics {
    let k = intervals.len();
    if width == 0 {
        return IntervalStatistics {
            width,
            means: vec![],
            counts: vec![],
            pooled_sd: vec![],
        };
    }
    let mut means = vec![f64::NAN; k * width];
    let mut counts = vec![0.0; k * width];
    let mut ss = vec![0.0; width];
    let mut dof = vec![0.0; width];
    let mut sum = vec![0.0; width];
    let mut cnt = vec![0usize; width];
    for (m, &(a, b)) in intervals.iter().enumerate() {
        sum.iter_mut().for_each(|x| *x = 0.0);
        cnt.iter_mut().for_each(|x| *x = 0);
        for row in data[a * width..b * width].chunks_exact(width) {
            for (c, &v) in row.iter().enumerate() {
                if usable(v, range) {
                    sum[c] += v;
                    cnt[c] += 1;
                }
            }
        }
        for c in 0..width {
            if cnt[c] > 0 {
                let mean = sum[c] / cnt[c] as f64;
                means[m * width + c] = mean;
                counts[m * width + c] = cnt[c] as f64;
                dof[c] += (cnt[c] - 1) as f64;
            }
        }
        // Second pass for the scatter about the mean (no cancellation).
        for row in data[a * width..b * width].chunks_exact(width) {
            for (c, &v) in row.iter().enumerate() {
                if usable(v, range) {
                    let d = v - means[m * width + c];
                    ss[c] += d * d;
                }
            }
        }
    }
    let pooled_sd = (0..width)
        .map(|c| {
            if dof[c] > 0.0 {
                (ss[c] / dof[c]).sqrt()
            } else {
                f64::NAN
            }
        })
        .collect();
    IntervalStatistics {
        width,
        means,
        counts,
        pooled_sd,
    }
}

/// The vector `f` with `|f| = magnitude` that minimises `sum_j w_j (y_j - k_j . f)^2`.
///
/// The Lagrange condition is `(A + lambda I) f = c` with `A = sum w k k^T`, `c = sum w k y`;
/// at the global minimum `A + lambda I` is positive semi-definite and `|f(lambda)|` decreases
/// in `lambda`, so `lambda` is found by bisection (the "hard case", `c` orthogonal to the
/// smallest eigenvector, is completed along that eigenvector). `None` when no channel has
/// weight.
pub fn gravity_vector(k: &[Vec3], y: &[f64], w: &[f64], magnitude: f64) -> Option<Vec3> {
    let mut a = Matrix3::zeros();
    let mut c = Vec3::zeros();
    let mut any = false;
    for ((kj, &yj), &wj) in k.iter().zip(y).zip(w) {
        if wj > 0.0 && yj.is_finite() {
            a += kj * kj.transpose() * wj;
            c += kj * (wj * yj);
            any = true;
        }
    }
    if !any {
        return None;
    }
    let eig = a.symmetric_eigen();
    let lmin = eig.eigenvalues.min();
    let q = eig.eigenvectors;
    let qc = q.transpose() * c;
    let norm_at = |lambda: f64| -> f64 {
        (0..3)
            .map(|i| {
                let d = eig.eigenvalues[i] + lambda;
                (qc[i] / d).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    };
    let solve = |lambda: f64| -> Vec3 {
        let mut z = Vec3::zeros();
        for i in 0..3 {
            z[i] = qc[i] / (eig.eigenvalues[i] + lambda);
        }
        q * z
    };
    let scale = a.norm().max(f64::MIN_POSITIVE);
    let mut lo = -lmin + 1e-14 * scale;
    if norm_at(lo) <= magnitude {
        // Hard case: the minimum sits at lambda = -lmin; complete along the smallest
        // eigenvector to reach the magnitude.
        let imin = eig.eigenvalues.imin();
        let mut z = Vec3::zeros();
        for i in 0..3 {
            if i != imin {
                z[i] = qc[i] / (eig.eigenvalues[i] - lmin);
            }
        }
        let rest = (magnitude * magnitude - z.norm_squared()).max(0.0).sqrt();
        z[imin] = if qc[imin] < 0.0 { -rest } else { rest };
        return Some(q * z);
    }
    let mut hi = c.norm() / magnitude - lmin + scale * 1e-12;
    while norm_at(hi) > magnitude {
        hi = 2.0 * hi.abs() + scale;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if norm_at(mid) > magnitude {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let f = solve(0.5 * (lo + hi));
    // Remove the last bisection error exactly.
    Some(f * (magnitude / f.norm()))
}

/// The result of [`multi_position`].
#[derive(Debug, Clone, PartialEq)]
pub struct MultiPosition {
    /// Sensing vectors `k_j`.
    pub vector: Vec<Vec3>,
    /// Biases `b_j`.
    pub bias: Vec<f64>,
    /// Specific force of each orientation (`|f_m| = gravity`).
    pub force: Vec<Vec3>,
    /// Alternations used.
    pub iterations: usize,
}

/// Alternating least squares of the multi-position calibration over `K` orientations.
///
/// `means` and `weights` are `(K, N)` row-major (weight = usable samples / variance, 0 for
/// none). Channels whose `free_vector` is false keep their `k_j` (only the bias is fitted);
/// a channel with fewer than 4 weighted orientations keeps its starting values. Stops when no
/// parameter changes by more than `tol` (relative), or after `max_iterations`.
#[allow(clippy::too_many_arguments)]
pub fn multi_position(
    means: &[f64],
    weights: &[f64],
    n: usize,
    start_vector: &[Vec3],
    start_bias: &[f64],
    free_vector: &[bool],
    gravity: f64,
    max_iterations: usize,
    tol: f64,
) -> MultiPosition {
    let k_or = means.len().checked_div(n).unwrap_or(0);
    let mut vector = start_vector.to_vec();
    let mut bias = start_bias.to_vec();
    let mut force = vec![Vec3::zeros(); k_or];
    let mut y = vec![0.0; n];
    let mut iterations = 0;
    for it in 0..max_iterations.max(1) {
        iterations = it + 1;
        for m in 0..k_or {
            for j in 0..n {
                y[j] = means[m * n + j] - bias[j];
            }
            force[m] = gravity_vector(&vector, &y, &weights[m * n..(m + 1) * n], gravity)
                .unwrap_or(force[m]);
        }
        let mut change: f64 = 0.0;
        for j in 0..n {
            let used = (0..k_or)
                .filter(|&m| weights[m * n + j] > 0.0 && means[m * n + j].is_finite())
                .count();
            if free_vector[j] {
                if used < 4 {
                    continue;
                }
                let mut a = Matrix4::zeros();
                let mut c = Vector4::zeros();
                for m in 0..k_or {
                    let w = weights[m * n + j];
                    let yv = means[m * n + j];
                    if w > 0.0 && yv.is_finite() {
                        let x = Vector4::new(force[m].x, force[m].y, force[m].z, 1.0);
                        a += x * x.transpose() * w;
                        c += x * (w * yv);
                    }
                }
                if let Some(ch) = a.cholesky() {
                    let sol = ch.solve(&c);
                    let kn = Vec3::new(sol[0], sol[1], sol[2]);
                    change = change
                        .max((kn - vector[j]).norm() / (1.0 + kn.norm()))
                        .max((sol[3] - bias[j]).abs() / (gravity + sol[3].abs()));
                    vector[j] = kn;
                    bias[j] = sol[3];
                }
            } else if used > 0 {
                let (mut sw, mut swy) = (0.0, 0.0);
                for m in 0..k_or {
                    let w = weights[m * n + j];
                    let yv = means[m * n + j];
                    if w > 0.0 && yv.is_finite() {
                        sw += w;
                        swy += w * (yv - vector[j].dot(&force[m]));
                    }
                }
                let bn = swy / sw;
                change = change.max((bn - bias[j]).abs() / (gravity + bn.abs()));
                bias[j] = bn;
            }
        }
        if change < tol {
            break;
        }
    }
    MultiPosition {
        vector,
        bias,
        force,
        iterations,
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    fn rng(seed: &mut u64) -> f64 {
        // xorshift for small deterministic test data, uniform in (-1, 1)
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        (*seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    #[test]
    fn gravity_vector_is_the_constrained_minimum() {
        let mut s = 7u64;
        for _ in 0..50 {
            let k: Vec<Vec3> = (0..6)
                .map(|_| Vec3::new(rng(&mut s), rng(&mut s), rng(&mut s)))
                .collect();
            let y: Vec<f64> = (0..6).map(|_| 10.0 * rng(&mut s)).collect();
            let w: Vec<f64> = (0..6).map(|_| 1.0 + rng(&mut s).abs()).collect();
            let f = gravity_vector(&k, &y, &w, 9.81).unwrap();
            assert!((f.norm() - 9.81).abs() < 1e-9);
            let cost = |f: &Vec3| -> f64 {
                k.iter()
                    .zip(&y)
                    .zip(&w)
                    .map(|((k, y), w)| w * (y - k.dot(f)).powi(2))
                    .sum()
            };
            // No point of the sphere on a fine grid does better.
            let c0 = cost(&f);
            for i in 0..60 {
                for l in 0..120 {
                    let th = core::f64::consts::PI * (i as f64 + 0.5) / 60.0;
                    let ph = core::f64::consts::PI * l as f64 / 60.0;
                    let g = Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()) * 9.81;
                    assert!(cost(&g) >= c0 - 1e-9 * (1.0 + c0));
                }
            }
        }
    }

    #[test]
    fn interval_statistics_skip_missing_and_saturated() {
        // 2 channels, 6 samples; interval [0, 3) and [3, 6).
        let data = [
            1.0,
            10.0,
            3.0,
            f64::NAN,
            2.0,
            12.0,
            5.0,
            100.0,
            7.0,
            -100.0,
            6.0,
            0.0,
        ];
        let st = interval_statistics(&data, 2, 50.0, &[(0, 3), (3, 6)]);
        assert_eq!(st.counts, vec![3.0, 2.0, 3.0, 1.0]);
        assert_eq!(st.means[0], 2.0);
        assert_eq!(st.means[1], 11.0);
        assert_eq!(st.means[2], 6.0);
        assert_eq!(st.means[3], 0.0);
        // channel 0: deviations 1,1,0 and 1,1,0 -> ss 4 over dof 4
        assert!((st.pooled_sd[0] - 1.0).abs() < 1e-15);
        // channel 1: deviations 1,1 over dof 1 (+0 from the single sample)
        assert!((st.pooled_sd[1] - 2f64.sqrt()).abs() < 1e-15);
        // no channels (a recording without gyros): empty statistics
        let none = interval_statistics(&[], 0, 1.0, &[(0, 3)]);
        assert!(none.means.is_empty() && none.pooled_sd.is_empty());
    }

    #[test]
    fn multi_position_recovers_a_known_triad() {
        let mut s = 11u64;
        let kt = [
            Vec3::new(1.01, 0.003, -0.002),
            Vec3::new(0.0, 0.995, 0.004),
            Vec3::new(0.0, 0.0, 1.002),
        ];
        let bt = [0.3, -0.2, 0.5];
        let kk = 12;
        let mut means = vec![0.0; kk * 3];
        for m in 0..kk {
            let f = Vec3::new(rng(&mut s), rng(&mut s), rng(&mut s)).normalize() * 9.81;
            for j in 0..3 {
                means[m * 3 + j] = kt[j].dot(&f) + bt[j];
            }
        }
        let r = multi_position(
            &means,
            &vec![1.0; kk * 3],
            3,
            &[Vec3::x(), Vec3::y(), Vec3::z()],
            &[0.0; 3],
            &[true; 3],
            9.81,
            500,
            1e-14,
        );
        // The sensing vectors are recovered up to one common rotation: compare the
        // rotation-invariant Gram matrix, and the biases. Alternation converges linearly
        // (this starting point is refined by the joint Gauss-Newton of `self_calibration`).
        for i in 0..3 {
            assert!((r.bias[i] - bt[i]).abs() < 1e-5, "{:?}", r.bias);
            for j in 0..3 {
                let want = kt[i].dot(&kt[j]);
                assert!((r.vector[i].dot(&r.vector[j]) - want).abs() < 1e-6);
            }
        }
        let r2 = multi_position(
            &means,
            &vec![1.0; kk * 3],
            3,
            &r.vector,
            &r.bias,
            &[true; 3],
            9.81,
            5000,
            1e-15,
        );
        for (b, want) in r2.bias.iter().zip(bt) {
            assert!((b - want).abs() < 1e-9, "{:?}", r2.bias);
        }
    }
}
