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

float_fn!(sin, cos, exp, sqrt, round);
