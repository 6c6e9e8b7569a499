//! The batch product `out_i = M y_i` of [`super::SnapshotLs::solve`] on the widest SIMD the
//! CPU offers (pulp's runtime dispatch), with separate multiply and add: every sample rounds as
//! the one-sample loop does.

use crate::model::N_VARIABLES;

/// The batch product `out_i = M y_i` as a pulp SIMD operation.
pub(super) struct BatchKernel<'a> {
    /// The columns of M, one 12-vector per sensor.
    pub columns: &'a [[f64; N_VARIABLES]],
    /// Samples, row-major (n x N).
    pub y: &'a [f64],
    /// Estimates, row-major (n x 12).
    pub out: &'a mut [f64],
}

impl pulp::WithSimd for BatchKernel<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let BatchKernel { columns, y, out } = self;
        for (yi, oi) in y
            .chunks_exact(columns.len())
            .zip(out.chunks_exact_mut(N_VARIABLES))
        {
            let mut acc = [0.0f64; N_VARIABLES];
            {
                let (acc_v, acc_t) = S::as_mut_simd_f64s(&mut acc);
                for (col, &yk) in columns.iter().zip(yi) {
                    let (col_v, col_t) = S::as_simd_f64s(col);
                    let v = simd.splat_f64s(yk);
                    for (a, c) in acc_v.iter_mut().zip(col_v) {
                        *a = simd.add_f64s(*a, simd.mul_f64s(*c, v));
                    }
                    for (a, c) in acc_t.iter_mut().zip(col_t) {
                        *a += c * yk;
                    }
                }
            }
            oi.copy_from_slice(&acc);
        }
    }
}
