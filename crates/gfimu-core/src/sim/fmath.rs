//! Float functions of the simulator that work with and without `std` (libm without it).

macro_rules! float_fn {
    ($($name:ident),*) => {$(
        #[inline]
        pub(crate) fn $name(x: f64) -> f64 {
            #[cfg(feature = "std")]
            {
                x.$name()
            }
            #[cfg(not(feature = "std"))]
            {
                libm::$name(x)
            }
        }
    )*};
}

float_fn!(sin, cos, exp, sqrt);

/// `(sin x, cos x)` in one call where the platform has it.
#[inline]
pub(crate) fn sin_cos(x: f64) -> (f64, f64) {
    #[cfg(feature = "std")]
    {
        x.sin_cos()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sincos(x)
    }
}

/// `x` rounded to the nearest integer, halfway cases away from zero (as `f64::round`), with
/// SSE2-only instructions (`f64::round` is a library call on baseline x86-64).
#[inline]
pub(crate) fn round(x: f64) -> f64 {
    // Beyond 2^52 every f64 is an integer (and NaN/inf fall through unchanged).
    if x.is_nan() || x.abs() >= 4_503_599_627_370_496.0 {
        return x;
    }
    let t = x as i64 as f64; // truncation toward zero
    let frac = x - t; // exact for |x| < 2^52
    // Branch-free: the fraction of noisy data is random, so a branch would be mispredicted.
    t + f64::from(u8::from(frac >= 0.5)) - f64::from(u8::from(frac <= -0.5))
}

#[cfg(test)]
mod tests {
    #[test]
    fn round_is_f64_round() {
        let cases = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
            1e15 + 0.5,
            4503599627370495.5,
            4503599627370497.0,
            1e300,
            -7.3,
            f64::INFINITY,
        ];
        for x in cases {
            assert_eq!(
                super::round(x).to_bits() | (1 << 63),
                x.round().to_bits() | (1 << 63),
                "{x}"
            );
        }
        assert!(super::round(f64::NAN).is_nan());
        let mut v = -1000.0;
        while v < 1000.0 {
            assert_eq!(super::round(v), v.round(), "{v}");
            v += 0.0625 * 1.01;
        }
    }
}
