//! Maximum-likelihood snapshot estimation of `(w, wdot, f)` from one sample (Gauss-Newton).
//!
//! With white Gaussian accelerometer noise (sigma_k per sensor) and optional gyros on some
//! axes, the ML estimate minimises
//!
//! ```text
//! ||W (y - A [wdot; f] - C q(w))||^2 + sum_{i in G} (g_i - w_i)^2 / sigma_g,i^2
//! ```
//!
//! (`W = diag(1/sigma_k)`, `A` the `wdot` and `f` columns of H, `C` its quadratic columns).
//! The model is linear in `(wdot, f)`, so they are eliminated exactly (variable projection):
//! with `N` an orthonormal basis of the left null space of `W A` the cost in `w` alone is
//! `||N^T W y - N^T W C q(w)||^2 + gyro terms` — the algebraic equations of Section 2 — and
//! then `[wdot; f] = pinv(W A) W (y - C q(w))` — the differential equations. Gauss-Newton on
//! the three rates uses only 6 x 6 matrices built once per layout, so a sample costs
//! `O(N)` plus a few 3 x 3 solves, without allocation.
//!
//! `q(w) = q(-w)`: without gyros the likelihood cannot tell `w` from `-w` (and, when the
//! layout sees no cross product, from other sign patterns). The estimate is the ML solution
//! closest to the caller's `prior`.

use alloc::vec::Vec;

use nalgebra::{DMatrix, Matrix3, SMatrix, Vector3, Vector6};

use crate::crb::{check_inputs, check_sigmas};
use crate::detail;
use crate::equations::ProjectedEquations;
use crate::error::{Error, Result};
use crate::layout::{GyroAxes, Sensor};
use crate::model::{VariableSet, omega_from_quadratic, quadratic_terms};

type Matrix6 = SMatrix<f64, 6, 6>;

/// Largest number of Gauss-Newton iterations per start.
pub const MAX_ITERATIONS: u32 = 100;

/// Relative step size at which the iteration has converged.
pub const STEP_TOL: f64 = 1e-12;

/// One ML estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MlSolution {
    /// Angular rate (rad/s).
    pub omega: [f64; 3],
    /// Angular acceleration (rad/s^2); minimum-norm where the layout does not determine it.
    pub omega_dot: [f64; 3],
    /// Specific force at the origin (m/s^2); minimum-norm where not determined.
    pub f: [f64; 3],
    /// Whether Gauss-Newton met its step tolerance.
    pub converged: bool,
    /// Iterations used (both starts together).
    pub iterations: u32,
}

/// A layout's ML estimator: every layout-dependent matrix, built once.
#[derive(Debug, Clone)]
pub struct MlEstimator {
    n: usize,
    gyro: GyroAxes,
    /// 1 / sigma_g^2 per axis (0 for axes without a gyro).
    gyro_weight: [f64; 3],
    /// Per-sensor whitening 1/sigma_k.
    whitening: Vec<f64>,
    /// `C_w^T N N^T` (6 x N): `b = B (W y)`.
    b: DMatrix<f64>,
    /// `C_w^T N N^T C_w` (6 x 6).
    g: Matrix6,
    /// Moore-Penrose inverse of `g`, for the algebraic starting point.
    g_pinv: Matrix6,
    /// `pinv(W A)` (6 x N) and `pinv(W A) W C` (6 x 6).
    p: DMatrix<f64>,
    pc: Matrix6,
    /// Sign patterns `s` with `q(s * w) = q(w)` on every column the layout sees.
    symmetries: Vec<[f64; 3]>,
    cross_known: bool,
}

/// Jacobian of `q(w)` with respect to `w` (6 x 3).
#[inline]
fn dq_dw(w: &Vector3<f64>) -> SMatrix<f64, 6, 3> {
    crate::model::quadratic_jacobian(&[w.x, w.y, w.z])
}

impl MlEstimator {
    /// The estimator of `sensors` with accelerometer noise `accel_sigma` (m/s^2; one value or one
    /// per sensor) and gyros on `gyro` with noise `gyro_sigma[i]` (rad/s) on axis `i`.
    ///
    /// # Errors
    /// As [`crate::crb::cramer_rao_bound`] for the arguments, and [`Error::RankDeficient`] when
    /// the algebraic equations and gyros cannot determine all three rates at a generic rate
    /// (the likelihood would be flat along some axis).
    pub fn new(
        sensors: &[Sensor],
        accel_sigma: &[f64],
        gyro: GyroAxes,
        gyro_sigma: &[f64; 3],
    ) -> Result<Self> {
        let n = sensors.len();
        check_inputs(n, &[0.0; 3], accel_sigma, gyro, gyro_sigma)?;
        check_sigmas(n, accel_sigma)?;
        let sig: Vec<f64> = (0..n)
            .map(|k| {
                if accel_sigma.len() == 1 {
                    accel_sigma[0]
                } else {
                    accel_sigma[k]
                }
            })
            .collect();
        let eq = ProjectedEquations::new(sensors, VariableSet::LINEAR, Some(&sig))?;
        // C^T N N^T = (P C)^T, P = N N^T the projector onto the left null space of A.
        let b = eq.projected.transpose();
        let gd = &b * &eq.c;
        let g = Matrix6::from_fn(|i, j| 0.5 * (gd[(i, j)] + gd[(j, i)]));
        let pcd = &eq.a_pinv * &eq.c;
        let pc = Matrix6::from_fn(|i, j| pcd[(i, j)]);
        let mut gyro_weight = [0.0; 3];
        for (i, gw) in gyro_weight.iter_mut().enumerate() {
            if gyro.contains_index(i) {
                *gw = 1.0 / (gyro_sigma[i] * gyro_sigma[i]);
            }
        }
        // Pseudo-inverse of g from its eigen-decomposition.
        let eig = nalgebra::linalg::SymmetricEigen::new(g);
        let lmax = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
        let tol = 64.0 * f64::EPSILON * lmax;
        let mut g_pinv = Matrix6::zeros();
        for k in 0..6 {
            let l = eig.eigenvalues[k];
            if l > tol && lmax > 0.0 {
                let v = eig.eigenvectors.column(k);
                g_pinv += v * v.transpose() / l;
            }
        }
        let seen = |j: usize| lmax > 0.0 && g[(j, j)] > 1e-12 * lmax;
        // Generic local identifiability of w: rank of Q^T G Q + Lambda at a few "random" rates.
        let probes = [
            Vector3::new(0.8147, -0.9058, 0.1270),
            Vector3::new(-0.3162, 0.9134, 0.6324),
            Vector3::new(0.0975, 0.2785, -0.5469),
        ];
        let mut rank = 0;
        for w in probes {
            let q = dq_dw(&w);
            let mut m: Matrix3<f64> = q.transpose() * g * q;
            for i in 0..3 {
                m[(i, i)] += gyro_weight[i];
            }
            let sv = m.symmetric_eigenvalues();
            let smax = sv.iter().copied().fold(0.0, f64::max);
            let r = sv
                .iter()
                .filter(|&&v| smax > 0.0 && v > 1e-10 * smax)
                .count();
            rank = rank.max(r);
        }
        if rank < 3 {
            return Err(Error::RankDeficient {
                what: "maximum-likelihood estimation of omega",
                rank,
                expected: 3,
                advice: "the algebraic equations (and gyros) leave a rate axis undetermined; add accelerometers with a centripetal component or a gyro (gfimu.analyze says which axis)",
            });
        }
        let cross = [seen(0), seen(1), seen(2)];
        let pairs = [(1usize, 2usize), (0, 2), (0, 1)];
        let mut symmetries = Vec::new();
        for bits in 0..8u8 {
            let s: [f64; 3] =
                core::array::from_fn(|i| if bits & (1 << i) != 0 { -1.0 } else { 1.0 });
            let gyro_ok = (0..3).all(|i| !gyro.contains_index(i) || s[i] > 0.0);
            let cross_ok = (0..3).all(|j| !cross[j] || s[pairs[j].0] * s[pairs[j].1] > 0.0);
            if gyro_ok && cross_ok {
                symmetries.push(s);
            }
        }
        Ok(MlEstimator {
            n,
            gyro,
            gyro_weight,
            whitening: eq.whitening.clone(),
            b,
            g,
            g_pinv,
            p: eq.a_pinv.clone(),
            pc,
            symmetries,
            cross_known: cross.iter().all(|&c| c),
        })
    }

    /// Number of sensors.
    pub fn n_sensors(&self) -> usize {
        self.n
    }

    /// Cost (up to a constant) and its pieces at `w`.
    #[inline]
    fn cost(&self, w: &Vector3<f64>, bvec: &Vector6<f64>, gyro: &[f64; 3]) -> f64 {
        let q = Vector6::from(quadratic_terms(&[w.x, w.y, w.z]));
        let mut c = q.dot(&(self.g * q)) - 2.0 * q.dot(bvec);
        for i in 0..3 {
            if self.gyro_weight[i] > 0.0 {
                c += self.gyro_weight[i] * (gyro[i] - w[i]) * (gyro[i] - w[i]);
            }
        }
        c
    }

    /// Gauss-Newton with step halving from `start`; returns the rate, cost, converged, iterations.
    fn gauss_newton(
        &self,
        start: Vector3<f64>,
        bvec: &Vector6<f64>,
        gyro: &[f64; 3],
    ) -> (Vector3<f64>, f64, bool, u32) {
        let mut w = start;
        let mut c = self.cost(&w, bvec, gyro);
        for it in 1..=MAX_ITERATIONS {
            let q = Vector6::from(quadratic_terms(&[w.x, w.y, w.z]));
            let jq = dq_dw(&w);
            let mut m: Matrix3<f64> = jq.transpose() * self.g * jq;
            let mut rhs: Vector3<f64> = jq.transpose() * (bvec - self.g * q);
            for i in 0..3 {
                m[(i, i)] += self.gyro_weight[i];
                rhs[i] += self.gyro_weight[i] * (gyro[i] - w[i]);
            }
            // A tiny Levenberg term keeps the solve defined where the Jacobian is singular.
            let damp = 1e-14 * m.trace().abs() + f64::MIN_POSITIVE;
            for i in 0..3 {
                m[(i, i)] += damp;
            }
            let Some(step) = m.cholesky().map(|ch| ch.solve(&rhs)) else {
                return (w, c, false, it);
            };
            let mut alpha = 1.0;
            let mut accepted = false;
            for _ in 0..30 {
                let cand = w + step * alpha;
                let cc = self.cost(&cand, bvec, gyro);
                if cc <= c {
                    w = cand;
                    c = cc;
                    accepted = true;
                    break;
                }
                alpha *= 0.5;
            }
            let size = (step * alpha).norm();
            if !accepted || size <= STEP_TOL * (1.0 + w.norm()) {
                return (w, c, true, it);
            }
        }
        (w, c, false, MAX_ITERATIONS)
    }

    /// The ML estimate from accelerometer outputs `y` (m/s^2, one per sensor), gyro outputs
    /// `gyro[i]` (rad/s, read for gyro axes only) and `prior` (rad/s), which starts the search
    /// and picks among equally likely sign patterns.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for a wrong `y` length, [`Error::NotFinite`] for non-finite
    /// inputs.
    pub fn estimate(&self, y: &[f64], gyro: &[f64; 3], prior: &[f64; 3]) -> Result<MlSolution> {
        if y.len() != self.n {
            return Err(Error::ShapeMismatch {
                argument: "y (one value per sensor)",
                expected: self.n,
                got: y.len(),
            });
        }
        if let Some((k, v)) = y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NotFinite {
                argument: "y",
                detail: detail!("sensor {k}: {v}"),
            });
        }
        for (name, v) in [("omega_prior", prior), ("gyro", gyro)] {
            for (i, x) in v.iter().enumerate() {
                if (name == "omega_prior" || self.gyro.contains_index(i)) && !x.is_finite() {
                    return Err(Error::NotFinite {
                        argument: name,
                        detail: detail!("component {i}: {x}"),
                    });
                }
            }
        }
        let mut bvec = Vector6::zeros();
        let mut lin = Vector6::zeros();
        for (k, (&yk, &wk)) in y.iter().zip(&self.whitening).enumerate() {
            let yw = yk * wk;
            for i in 0..6 {
                bvec[i] += self.b[(i, k)] * yw;
                lin[i] += self.p[(i, k)] * yw;
            }
        }
        // Start 1: the prior (gyro axes from the gyros). Start 2: the algebraic solution.
        let mut p = Vector3::from(*prior);
        for i in 0..3 {
            if self.gyro.contains_index(i) {
                p[i] = gyro[i];
            }
        }
        let q0 = self.g_pinv * bvec;
        let q0a: [f64; 6] = core::array::from_fn(|i| q0[i]);
        let mut w0 = Vector3::from(omega_from_quadratic(&q0a, self.cross_known, &p.into()));
        for i in 0..3 {
            if self.gyro.contains_index(i) {
                w0[i] = gyro[i];
            }
        }
        let (wa, ca, oka, ia) = self.gauss_newton(p, &bvec, gyro);
        let (wb, cb, okb, ib) = self.gauss_newton(w0, &bvec, gyro);
        let (w, converged) = if cb < ca { (wb, okb) } else { (wa, oka) };
        // Among equally likely sign patterns, the one closest to the prior.
        let mut best = w;
        let mut best_agree = f64::NEG_INFINITY;
        for s in &self.symmetries {
            let cand = Vector3::new(s[0] * w.x, s[1] * w.y, s[2] * w.z);
            let agree = cand.dot(&Vector3::from(*prior));
            if agree > best_agree {
                best_agree = agree;
                best = cand;
            }
        }
        let q = Vector6::from(quadratic_terms(&[best.x, best.y, best.z]));
        let x = lin - self.pc * q;
        Ok(MlSolution {
            omega: best.into(),
            omega_dot: [x[0], x[1], x[2]],
            f: [x[3], x[4], x[5]],
            converged,
            iterations: ia + ib,
        })
    }
}

/// Where [`MlEstimator::estimate_batch`] writes its estimates: one row per sample, row-major.
#[derive(Debug)]
pub struct MlBatch<'a> {
    /// Angular rates (n x 3, rad/s).
    pub omega: &'a mut [f64],
    /// Angular accelerations (n x 3, rad/s^2).
    pub omega_dot: &'a mut [f64],
    /// Specific forces at the origin (n x 3, m/s^2).
    pub f: &'a mut [f64],
    /// Whether Gauss-Newton converged (n).
    pub converged: &'a mut [bool],
    /// Iterations used (n).
    pub iterations: &'a mut [u32],
}

impl MlEstimator {
    /// [`MlEstimator::estimate`] for `n` samples: `y` (n x N), `gyro` and `prior` (n x 3),
    /// row-major, into `out`. No allocation; `keep_going` is called every
    /// [`crate::interrupt::CHECK_EVERY`] samples.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for buffers that do not hold n rows, else as
    /// [`MlEstimator::estimate`] with the row of the sample.
    pub fn estimate_batch(
        &self,
        y: &[f64],
        gyro: &[f64],
        prior: &[f64],
        out: MlBatch<'_>,
        keep_going: crate::interrupt::KeepGoing<'_>,
    ) -> Result<()> {
        let n = y.len() / self.n.max(1);
        crate::error::check_rows(
            n,
            &[
                ("y (n, N)", y.len(), self.n),
                ("gyro (n, 3)", gyro.len(), 3),
                ("omega_prior (n, 3)", prior.len(), 3),
                ("omega (n, 3)", out.omega.len(), 3),
                ("omega_dot (n, 3)", out.omega_dot.len(), 3),
                ("f (n, 3)", out.f.len(), 3),
                ("converged (n)", out.converged.len(), 1),
                ("iterations (n)", out.iterations.len(), 1),
            ],
        )?;
        let three = |b: &[f64], i: usize| [b[3 * i], b[3 * i + 1], b[3 * i + 2]];
        for i in 0..n {
            if i % crate::interrupt::CHECK_EVERY == 0 {
                crate::interrupt::check(keep_going)?;
            }
            let s = self
                .estimate(
                    &y[i * self.n..(i + 1) * self.n],
                    &three(gyro, i),
                    &three(prior, i),
                )
                .map_err(|e| e.at("row", i))?;
            out.omega[3 * i..3 * i + 3].copy_from_slice(&s.omega);
            out.omega_dot[3 * i..3 * i + 3].copy_from_slice(&s.omega_dot);
            out.f[3 * i..3 * i + 3].copy_from_slice(&s.f);
            out.converged[i] = s.converged;
            out.iterations[i] = s.iterations;
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::model::{output, variables};

    fn edwan(l: f64) -> Vec<Sensor> {
        crate::presets::EDWAN2011.sensors(l).unwrap()
    }

    #[test]
    fn noise_free_samples_are_recovered_exactly() {
        let s = edwan(0.1);
        let est = MlEstimator::new(&s, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap();
        for (w, wd, f) in [
            ([3.0, -1.0, 0.5], [0.2, 0.3, -0.1], [0.0, 0.1, -9.8]),
            ([0.0, 0.0, 20.0], [1.0, 0.0, 0.0], [1.0, 2.0, 3.0]),
        ] {
            let x = variables(&w, &wd, &f);
            let y: Vec<f64> = s.iter().map(|k| output(k, &x)).collect();
            let prior = [w[0] + 0.3, w[1] - 0.2, w[2] + 0.1];
            let sol = est.estimate(&y, &[0.0; 3], &prior).unwrap();
            assert!(sol.converged);
            for i in 0..3 {
                assert!(
                    (sol.omega[i] - w[i]).abs() < 1e-7,
                    "{:?} vs {:?}",
                    sol.omega,
                    w
                );
                assert!((sol.omega_dot[i] - wd[i]).abs() < 1e-6);
                assert!((sol.f[i] - f[i]).abs() < 1e-8);
            }
            // The sign comes from the prior.
            let neg = est
                .estimate(&y, &[0.0; 3], &[-prior[0], -prior[1], -prior[2]])
                .unwrap();
            for i in 0..3 {
                assert!((neg.omega[i] + w[i]).abs() < 1e-7);
            }
        }
    }

    #[test]
    fn layouts_without_algebraic_equations_are_refused() {
        let s = crate::presets::TANGENTIAL3.sensors(0.1).unwrap();
        let e = MlEstimator::new(&s, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap_err();
        assert!(matches!(e, Error::RankDeficient { .. }), "{e}");
        // With gyros on every axis it is fine.
        assert!(MlEstimator::new(&s, &[0.01], GyroAxes::parse("xyz").unwrap(), &[0.01; 3]).is_ok());
    }

    #[test]
    fn bad_samples_are_named() {
        let s = edwan(0.1);
        let est = MlEstimator::new(&s, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap();
        let mut y = vec![0.0; 12];
        y[4] = f64::NAN;
        let e = est.estimate(&y, &[0.0; 3], &[1.0, 0.0, 0.0]).unwrap_err();
        assert!(e.to_string().contains("sensor 4"), "{e}");
        assert!(est.estimate(&y[..5], &[0.0; 3], &[1.0, 0.0, 0.0]).is_err());
        let e = est
            .estimate(&[0.0; 12], &[0.0; 3], &[f64::NAN, 0.0, 0.0])
            .unwrap_err();
        assert!(e.to_string().contains("omega_prior"), "{e}");
    }

    #[test]
    fn batch_equals_one_by_one_and_names_the_row() {
        let s = edwan(0.1);
        let est = MlEstimator::new(&s, &[0.01], GyroAxes::NONE, &[0.0; 3]).unwrap();
        let mut y = Vec::new();
        for w in [[3.0, -1.0, 0.5], [0.0, 0.0, 20.0]] {
            let x = variables(&w, &[0.2, 0.3, -0.1], &[0.0, 0.1, -9.8]);
            y.extend(s.iter().map(|k| output(k, &x)));
        }
        let prior = [3.2, -0.9, 0.4, 0.1, 0.0, 19.0];
        let (mut w, mut wd, mut f) = ([0.0; 6], [0.0; 6], [0.0; 6]);
        let (mut conv, mut it) = ([false; 2], [0u32; 2]);
        let mut go = crate::interrupt::never();
        let out = MlBatch {
            omega: &mut w,
            omega_dot: &mut wd,
            f: &mut f,
            converged: &mut conv,
            iterations: &mut it,
        };
        est.estimate_batch(&y, &[0.0; 6], &prior, out, &mut go)
            .unwrap();
        for i in 0..2 {
            let one = est
                .estimate(
                    &y[12 * i..12 * i + 12],
                    &[0.0; 3],
                    &[prior[3 * i], prior[3 * i + 1], prior[3 * i + 2]],
                )
                .unwrap();
            assert_eq!(
                (&w[3 * i..3 * i + 3], conv[i], it[i]),
                (&one.omega[..], one.converged, one.iterations)
            );
            assert_eq!(
                (&wd[3 * i..3 * i + 3], &f[3 * i..3 * i + 3]),
                (&one.omega_dot[..], &one.f[..])
            );
        }
        y[12 + 4] = f64::NAN;
        let out = MlBatch {
            omega: &mut w,
            omega_dot: &mut wd,
            f: &mut f,
            converged: &mut conv,
            iterations: &mut it,
        };
        let e = est
            .estimate_batch(&y, &[0.0; 6], &prior, out, &mut go)
            .unwrap_err();
        assert!(e.to_string().contains("row 1, sensor 4"), "{e}");
        let out = MlBatch {
            omega: &mut w[..3],
            omega_dot: &mut wd,
            f: &mut f,
            converged: &mut conv,
            iterations: &mut it,
        };
        assert!(
            est.estimate_batch(&y, &[0.0; 6], &prior, out, &mut go)
                .is_err()
        );
    }
}
