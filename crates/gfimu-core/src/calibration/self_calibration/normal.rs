//! The Schur-complemented normal equations `S d = g` of the board parameters: rows of the
//! weighted least-squares problem, each sample's local block (its motion, or an orientation's
//! gravity direction) eliminated as it is added.

// Index loops over small fixed-size blocks read more clearly than iterator chains.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DMatrixView, DVector, SMatrix, SVector};

/// One row of the least-squares problem: weight, residual, Jacobian in the local block and
/// up to 7 entries in the board parameters.
#[derive(Clone, Copy)]
pub(super) struct Row<const L: usize> {
    /// Channel: accelerometer j as j, gyro i as n_accel + i.
    pub(super) tag: usize,
    pub(super) weight: f64,
    pub(super) residual: f64,
    pub(super) local: [f64; L],
    pub(super) global: [(usize, f64); 7],
    pub(super) n_global: usize,
}

impl<const L: usize> Row<L> {
    pub(super) fn new(tag: usize, weight: f64, residual: f64, local: [f64; L]) -> Self {
        Row {
            tag,
            weight,
            residual,
            local,
            global: [(0, 0.0); 7],
            n_global: 0,
        }
    }
    pub(super) fn push(&mut self, at: Option<usize>, values: &[f64]) {
        if let Some(i) = at {
            for (k, &v) in values.iter().enumerate() {
                self.global[self.n_global] = (i + k, v);
                self.n_global += 1;
            }
        }
    }
}

/// Samples per stacked update of the Schur complement.
pub(super) const BATCH: usize = 64;

/// Column block of the upper-triangular update.
pub(super) const GEMM_BLOCK: usize = 32;

/// Accumulates the Schur-complemented normal equations `S d = g` of the board parameters.
pub(super) struct Normal {
    pub(super) p: usize,
    pub(super) s: DMatrix<f64>,
    pub(super) g: DVector<f64>,
    pub(super) cost: f64,
    pub(super) batch: DMatrix<f64>,
    pub(super) batch_rows: usize,
}

impl Normal {
    pub(super) fn new(p: usize) -> Self {
        Normal {
            p,
            s: DMatrix::zeros(p, p),
            g: DVector::zeros(p),
            cost: 0.0,
            batch: DMatrix::zeros(BATCH * 9, p),
            batch_rows: 0,
        }
    }

    pub(super) fn flush(&mut self) {
        if self.batch_rows == 0 {
            return;
        }
        let (n, p) = (self.batch_rows, self.p);
        let rows = self.batch.rows(0, n);
        // L^T as a view of the same storage (strides swapped), so that the products below run
        // as packed matrix multiplications rather than a dot product per entry.
        let rows_t = DMatrixView::from_slice_with_strides(
            self.batch.as_slice(),
            p,
            n,
            self.batch.nrows(),
            1,
        );
        // S -= L^T L for the stacked L = C^-1 V of the eliminated blocks, upper block
        // triangle only (mirrored in `finish`).
        let mut j0 = 0;
        while j0 < p {
            let jw = GEMM_BLOCK.min(p - j0);
            let left = rows_t.rows(0, j0 + jw);
            let right = rows.columns(j0, jw);
            let mut target = self.s.view_mut((0, j0), (j0 + jw, jw));
            target.gemm(-1.0, &left, &right, 1.0);
            j0 += jw;
        }
        self.batch_rows = 0;
    }

    /// Flush and mirror the upper triangle into the lower one.
    pub(super) fn finish(&mut self) {
        self.flush();
        for i in 0..self.p {
            for k in 0..i {
                self.s[(i, k)] = self.s[(k, i)];
            }
        }
    }

    /// Add one block of rows sharing the local variables of dimension L, eliminating them.
    pub(super) fn add_block<const L: usize>(&mut self, rows: &[Row<L>], v: &mut DMatrix<f64>) {
        let p = self.p;
        let mut u = SMatrix::<f64, L, L>::zeros();
        let mut gl = SVector::<f64, L>::zeros();
        v.fill(0.0);
        for r in rows {
            let w = r.weight;
            self.cost += w * r.residual * r.residual;
            let jl = SVector::<f64, L>::from_column_slice(&r.local);
            u += jl * jl.transpose() * w;
            gl += jl * (w * r.residual);
            for a in 0..r.n_global {
                let (i, vi) = r.global[a];
                self.g[i] += w * vi * r.residual;
                for b in 0..r.n_global {
                    let (k, vk) = r.global[b];
                    self.s[(i, k)] += w * vi * vk;
                }
                if L > 0 {
                    for l in 0..L {
                        v[(l, i)] += w * jl[l] * vi;
                    }
                }
            }
        }
        if L == 0 || p == 0 {
            return;
        }
        // Eliminate: S -= V^T U^-1 V, g -= V^T U^-1 gl, with U = C C^T.
        for l in 0..L {
            u[(l, l)] *= 1.0 + 1e-12;
        }
        let Some(ch) = u.cholesky() else {
            return;
        };
        let c = ch.l();
        // y = C^-1 gl
        let y = c.solve_lower_triangular(&gl).unwrap_or_else(SVector::zeros);
        // L = C^-1 V, row by row (forward substitution over the L rows).
        if self.batch_rows + L > self.batch.nrows() {
            self.flush();
        }
        let base = self.batch_rows;
        for l in 0..L {
            for j in 0..p {
                let mut x = v[(l, j)];
                for m in 0..l {
                    x -= c[(l, m)] * self.batch[(base + m, j)];
                }
                self.batch[(base + l, j)] = x / c[(l, l)];
            }
        }
        for l in 0..L {
            for j in 0..p {
                self.g[j] -= self.batch[(base + l, j)] * y[l];
            }
        }
        self.batch_rows += L;
    }
}
