//! Tolerances that depend on the precision of [`Real`](super::Real): each is its double-precision
//! value where that is above the rounding error the check has to clear, and a multiple of the
//! unit roundoff `Real::EPSILON` in single precision, where it is not.

use super::Real;

/// `max(double, epsilons * Real::EPSILON)`: `double` in double precision, a multiple of the
/// unit roundoff where that is larger (single precision).
///
/// ```text
/// f64: rounding_tol(1e-9, 64.0) = 1e-9        (64 eps = 1.4e-14)
/// f32: rounding_tol(1e-9, 64.0) = 7.6e-6      (64 eps)
/// ```
#[inline]
pub(crate) const fn rounding_tol(double: Real, epsilons: Real) -> Real {
    let floor = epsilons * Real::EPSILON;
    if double > floor { double } else { floor }
}

/// `x` in double precision (error values and calls into the double-precision rest of the
/// crate).
#[inline]
#[allow(clippy::useless_conversion)] // the identity where `Real` is `f64`
pub(crate) fn to_f64(x: Real) -> f64 {
    x.into()
}
