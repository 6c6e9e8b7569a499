//! Differential-only integration of the angular rate (Eqs. 25, 34-36 by forward Euler): the
//! baseline that shows why the algebraic equations are needed.

// Index loops over the small per-sample matrices read more clearly than iterator chains.
#![allow(clippy::needless_range_loop)]

use alloc::vec::Vec;

use nalgebra::DMatrix;

use super::{check_buffer, check_sensors, gyro_dots, gyro_rates, rows};
use crate::detail;
use crate::equations::ProjectedEquations;
use crate::error::{Error, Result};
use crate::layout::{GyroAxes, Sensor};
use crate::model::{VariableSet, quadratic_terms};

/// Differential-only integration of the angular rate, the baseline.
#[derive(Debug, Clone)]
pub struct DifferentialIntegrator {
    n_sensors: usize,
    gyro: GyroAxes,
    /// The integrated axes (no gyro) and the known `wdot` axes (gyro).
    axes: Vec<usize>,
    known_axes: Vec<usize>,
    /// `S W` (|axes| x N), `S C` (|axes| x 6), `S K` (|axes| x |known_axes|).
    sw: DMatrix<f64>,
    sc: DMatrix<f64>,
    sk: DMatrix<f64>,
}

impl DifferentialIntegrator {
    /// The integrator for `sensors` with gyros on `gyro`, optionally weighted by `sigmas`.
    ///
    /// # Errors
    /// As [`ProjectedEquations::new`], plus [`Error::RankDeficient`] when the angular acceleration of an
    /// axis without gyro is not identifiable from `A = [J_wdot | J_f]`.
    pub fn new(sensors: &[Sensor], gyro: GyroAxes, sigmas: Option<&[f64]>) -> Result<Self> {
        check_sensors(sensors)?;
        let axes: Vec<usize> = (0..3).filter(|&i| !gyro.contains_index(i)).collect();
        let linear = VariableSet::linear_unknowns(gyro);
        let eq = ProjectedEquations::new(sensors, linear, sigmas)?;
        if axes.iter().any(|&i| !eq.a_identifiable.contains(i)) {
            return Err(Error::RankDeficient {
                what: "differential-only integration",
                rank: eq.a_rank,
                expected: linear.count(),
                advice: "every wdot of an axis without gyro must be identifiable from the tangential accelerometers and f",
            });
        }
        let (vars, s) = eq.differential_rows();
        debug_assert_eq!(vars, axes);
        // S W without forming the N x N diagonal W.
        let mut sw = s.clone();
        for (mut col, w) in sw.column_iter_mut().zip(&eq.whitening) {
            col *= *w;
        }
        let known_axes: Vec<usize> = eq.known.iter().collect();
        Ok(DifferentialIntegrator {
            n_sensors: sensors.len(),
            gyro,
            axes,
            known_axes,
            sw,
            sc: &s * &eq.c,
            sk: &s * &eq.k,
        })
    }

    /// Whether `gyro_dot` is needed (a known `wdot` column enters the differential equations).
    pub fn needs_gyro_dot(&self) -> bool {
        let tol = 1e-12 * self.sw.amax().max(1.0);
        self.sk.iter().any(|v| v.abs() > tol)
    }

    /// Integrate from `omega0` (rad/s) over `y` (n x N) sampled at `fs` (Hz) into `out` (n x 3):
    /// `out[0] = omega0`, and row k + 1 from row k and `y_k`. Gyro axes take the gyro rate.
    /// A sample with NaN in `y` (or the gyros) is skipped: the rate is held over it.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] for a bad `fs`, [`Error::NotFinite`] for a bad `omega0`, plus the
    /// shape and gyro errors of [`super::SnapshotLs::solve`].
    pub fn integrate(
        &self,
        y: &[f64],
        fs: f64,
        omega0: [f64; 3],
        gyro: Option<&[f64]>,
        gyro_dot: Option<&[f64]>,
        out: &mut [f64],
    ) -> Result<()> {
        if !(fs.is_finite() && fs > 0.0) {
            return Err(Error::OutOfRange {
                argument: "fs",
                requirement: "positive and finite (Hz)",
                value: fs,
            });
        }
        if omega0.iter().any(|v| !v.is_finite()) {
            return Err(Error::NotFinite {
                argument: "omega0",
                detail: detail!("{omega0:?}"),
            });
        }
        let n = rows(
            "y (one value per sensor per sample)",
            y.len(),
            self.n_sensors,
        )?;
        check_buffer("out", out.len(), n, 3)?;
        let g = gyro_rates(self.gyro, n, gyro)?;
        let reason =
            "the differential equations involve a gyro axis' wdot; pass its derivative (n, 3)";
        gyro_dots(n, gyro_dot, self.needs_gyro_dot(), reason)?;
        let dt = 1.0 / fs;
        let mut w = omega0;
        for i in 0..n {
            if let Some(g) = g {
                for a in 0..3 {
                    if self.gyro.contains_index(a) {
                        w[a] = g[3 * i + a];
                    }
                }
            }
            out[3 * i..3 * i + 3].copy_from_slice(&w);
            let yi = &y[i * self.n_sensors..(i + 1) * self.n_sensors];
            if !(yi.iter().all(|v| v.is_finite()) && w.iter().all(|v| v.is_finite())) {
                continue;
            }
            let q = quadratic_terms(&w);
            let mut wdot = [0.0; 3];
            for (r, &axis) in self.axes.iter().enumerate() {
                let mut acc = 0.0;
                for k in 0..self.n_sensors {
                    acc += self.sw[(r, k)] * yi[k];
                }
                for j in 0..6 {
                    acc -= self.sc[(r, j)] * q[j];
                }
                for (c, &ka) in self.known_axes.iter().enumerate() {
                    if let Some(d) = gyro_dot {
                        acc -= self.sk[(r, c)] * d[3 * i + ka];
                    }
                }
                wdot[axis] = acc;
            }
            if wdot.iter().all(|v| v.is_finite()) {
                for &axis in &self.axes {
                    w[axis] += dt * wdot[axis];
                }
            }
        }
        Ok(())
    }
}
