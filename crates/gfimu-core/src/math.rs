//! Float functions that work with and without `std` (libm when there is no std).

/// The float types the crate computes in: `f64` everywhere, `f32` in the single-precision
/// filter step (`ekf32`).
pub(crate) trait Float: Copy {
    /// The square root (`std`'s, or libm's without `std`).
    fn square_root(self) -> Self;
    /// `e^self` (`std`'s, or libm's without `std`).
    fn exponential(self) -> Self;
}

impl Float for f64 {
    #[inline]
    fn square_root(self) -> f64 {
        #[cfg(feature = "std")]
        {
            self.sqrt()
        }
        #[cfg(not(feature = "std"))]
        {
            libm::sqrt(self)
        }
    }
    #[inline]
    fn exponential(self) -> f64 {
        exp(self)
    }
}

impl Float for f32 {
    #[inline]
    fn square_root(self) -> f32 {
        #[cfg(feature = "std")]
        {
            self.sqrt()
        }
        #[cfg(not(feature = "std"))]
        {
            libm::sqrtf(self)
        }
    }
    #[inline]
    fn exponential(self) -> f32 {
        #[cfg(feature = "std")]
        {
            self.exp()
        }
        #[cfg(not(feature = "std"))]
        {
            libm::expf(self)
        }
    }
}

/// `sqrt(x)` in the precision of `x`.
#[inline]
pub(crate) fn sqrt<T: Float>(x: T) -> T {
    x.square_root()
}

/// `e^x` (std's where there is one: several times faster than libm's).
#[inline]
#[allow(dead_code)]
pub(crate) fn exp(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.exp()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::exp(x)
    }
}

/// The natural logarithm (std's where there is one).
#[inline]
#[allow(dead_code)]
pub(crate) fn ln(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.ln()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::log(x)
    }
}

#[inline]
#[allow(dead_code)]
pub(crate) fn hypot(a: f64, b: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        a.hypot(b)
    }
    #[cfg(not(feature = "std"))]
    {
        libm::hypot(a, b)
    }
}

/// `(mantissa, exponent)` with `x = mantissa * 2^exponent`, mantissa in [0.5, 1) (x > 0 finite).
pub(crate) fn frexp(x: f64) -> (f64, i32) {
    let bits = x.to_bits();
    let exp = ((bits >> 52) & 0x7ff) as i32;
    if exp == 0 || exp == 0x7ff {
        return (x, 0); // zero, subnormal or non-finite: no scaling
    }
    (
        f64::from_bits((bits & !(0x7ff << 52)) | (1022 << 52)),
        exp - 1022,
    )
}

/// `2^k` for |k| < 1023.
pub(crate) fn pow2(k: i32) -> f64 {
    f64::from_bits(((k + 1023).clamp(1, 2046) as u64) << 52)
}
