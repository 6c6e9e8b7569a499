//! Code compiled for the widest SIMD instruction set of the CPU it runs on.
//!
//! With `std`, [`widest`] runs its closure through pulp's safe runtime dispatch: on most x86-64
//! machines a copy compiled with AVX2 (three-operand instructions, four-wide vectors) where
//! the portable build has SSE2. Rust never fuses a multiply and an add on its own, so both
//! copies round alike: the same inputs give the same bits. Without `std` the closure runs as
//! compiled.

/// `f()`, compiled for the widest instruction set the CPU offers. What `f` calls is compiled
/// into that copy only where it is inlined (`#[inline(always)]`).
#[cfg(feature = "std")]
#[inline(always)]
pub(crate) fn widest<R>(f: impl FnOnce() -> R) -> R {
    struct Op<F>(F);
    impl<R, F: FnOnce() -> R> pulp::WithSimd for Op<F> {
        type Output = R;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _simd: S) -> R {
            (self.0)()
        }
    }
    pulp::Arch::new().dispatch(Op(f))
}

/// `f()` (no runtime dispatch without `std`).
#[cfg(not(feature = "std"))]
#[inline(always)]
pub(crate) fn widest<R>(f: impl FnOnce() -> R) -> R {
    f()
}
