//! Float functions that work with and without `std` (libm when there is no std).

#[inline]
pub(crate) fn sqrt(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.sqrt()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sqrt(x)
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
