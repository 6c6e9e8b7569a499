//! Algebraic recovery of `w` from the snapshot least-squares estimate of the quadratic terms
//! ([`crate::model::omega_from_quadratic`]).

// Index loops over the small per-sample matrices read more clearly than iterator chains.
#![allow(clippy::needless_range_loop)]

use alloc::vec::Vec;

use super::{SnapshotLs, check_buffer, rows};
use crate::detail;
use crate::error::{Error, Result};
use crate::model::{QUADRATIC_AXES, omega_from_quadratic};

/// The prior that fixes the global sign of the algebraically recovered rate.
#[derive(Debug, Clone, Copy)]
pub enum Prior<'a> {
    /// A prior for the first sample; each later sample uses the previous estimate (tracking).
    Tracking([f64; 3]),
    /// One prior per sample (n x 3, rad/s), e.g. a filter's prediction.
    PerSample(&'a [f64]),
}

/// Algebraic recovery of `w` from the snapshot LS estimate of the quadratic terms.
#[derive(Debug, Clone)]
pub struct AlgebraicRecovery {
    ls: SnapshotLs,
    cross_known: bool,
}

impl AlgebraicRecovery {
    /// The recovery for `ls`'s layout: needs the squares of the unmeasured axes identifiable.
    ///
    /// # Errors
    /// [`Error::RankDeficient`] when a square `wi2` of an axis without gyro is not identifiable.
    pub fn new(ls: SnapshotLs) -> Result<Self> {
        let free: Vec<usize> = (0..3).filter(|&i| !ls.gyro.contains_index(i)).collect();
        if free.iter().any(|&i| !ls.identifiable.contains(6 + i)) {
            return Err(Error::RankDeficient {
                what: "algebraic recovery of w",
                rank: ls.rank,
                expected: ls.unknowns.count(),
                advice: "the squares wi^2 of the axes without gyro must be identifiable; add centripetal accelerometers (Fig. 6 type)",
            });
        }
        let cross_known = (3..6).all(|var| {
            let (a, b) = QUADRATIC_AXES[var - 3];
            ls.gyro.contains_index(a) || ls.gyro.contains_index(b) || ls.identifiable.contains(var)
        });
        Ok(AlgebraicRecovery { ls, cross_known })
    }

    /// The least-squares solver it uses.
    pub fn ls(&self) -> &SnapshotLs {
        &self.ls
    }

    /// Whether the relative signs come from the cross products (otherwise each axis takes its
    /// sign from the prior).
    pub fn cross_known(&self) -> bool {
        self.cross_known
    }

    /// `w` (n x 3, rad/s) for `y` (n x N) into `out`. Gyro axes take the gyro rate. A sample
    /// with NaN gives NaN (and does not move the tracking prior).
    ///
    /// # Errors
    /// As [`SnapshotLs::solve`], plus [`Error::ShapeMismatch`] for a per-sample prior of the
    /// wrong length and [`Error::NotFinite`] for a non-finite tracking prior.
    pub fn recover(
        &self,
        y: &[f64],
        gyro: Option<&[f64]>,
        gyro_dot: Option<&[f64]>,
        prior: Prior<'_>,
        out: &mut [f64],
    ) -> Result<()> {
        let ls = &self.ls;
        let n = rows("y (one value per sensor per sample)", y.len(), ls.n_sensors)?;
        check_buffer("out", out.len(), n, 3)?;
        let (gyro, gyro_dot) = ls.check_gyro(n, gyro, gyro_dot)?;
        let mut tracked = match prior {
            Prior::Tracking(p) => {
                if p.iter().any(|v| !v.is_finite()) {
                    return Err(Error::NotFinite {
                        argument: "omega_prior",
                        detail: detail!("{p:?}"),
                    });
                }
                p
            }
            Prior::PerSample(p) => {
                check_buffer("omega_prior (n, 3)", p.len(), n, 3)?;
                [0.0; 3]
            }
        };
        let g3 =
            |buf: Option<&[f64]>, i: usize| buf.map(|b| [b[3 * i], b[3 * i + 1], b[3 * i + 2]]);
        for i in 0..n {
            let g = g3(gyro, i);
            let x = ls.solve_one(
                &y[i * ls.n_sensors..(i + 1) * ls.n_sensors],
                g.as_ref(),
                g3(gyro_dot, i).as_ref(),
            );
            let mut q = [0.0; 6];
            for (j, qj) in q.iter_mut().enumerate() {
                let (a, b) = QUADRATIC_AXES[j];
                if !(ls.gyro.contains_index(a) || ls.gyro.contains_index(b)) {
                    *qj = x[3 + j];
                }
            }
            let p = match prior {
                Prior::Tracking(_) => tracked,
                Prior::PerSample(buf) => [buf[3 * i], buf[3 * i + 1], buf[3 * i + 2]],
            };
            let mut w = if q.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite()) {
                omega_from_quadratic(&q, self.cross_known, &p)
            } else {
                [f64::NAN; 3]
            };
            if let Some(g) = g {
                for a in 0..3 {
                    if ls.gyro.contains_index(a) {
                        w[a] = g[a];
                    }
                }
            }
            if w.iter().all(|v| v.is_finite()) {
                tracked = w;
            }
            out[3 * i..3 * i + 3].copy_from_slice(&w);
        }
        Ok(())
    }
}
