//! The one error type of the core.

/// Everything that can go wrong in `gfimu-core`.
///
/// Every message names the offending argument and says what would fix it. The enum is
/// `#[non_exhaustive]`: new kinds may be added without a breaking change.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A value that must be finite is NaN or infinite.
    #[error("{argument} is not finite ({detail})")]
    NotFinite {
        /// The argument (and element) at fault, e.g. `positions[3]`.
        argument: &'static str,
        /// What was found, e.g. the index and value.
        detail: Detail,
    },
    /// A geometric input that cannot describe a sensor array.
    #[error("{argument}: {reason}")]
    InvalidGeometry {
        /// The argument at fault.
        argument: &'static str,
        /// Why it is invalid.
        reason: Detail,
    },
    /// Arrays whose lengths or shapes do not fit together.
    #[error("{argument}: expected {expected}, got {got}")]
    ShapeMismatch {
        /// The argument at fault.
        argument: &'static str,
        /// The expected length or shape.
        expected: usize,
        /// The length or shape passed.
        got: usize,
    },
    /// A scalar parameter outside its allowed range.
    #[error("{argument} must be {requirement}, got {}", G(*.value))]
    OutOfRange {
        /// The argument at fault.
        argument: &'static str,
        /// The requirement, e.g. "positive and finite".
        requirement: &'static str,
        /// The value passed.
        value: f64,
    },
    /// A gyro-axis string that is not a set of distinct axes from `x`, `y`, `z`.
    #[error(
        "gyro_axes: {reason} (use a string of distinct axes from 'x', 'y', 'z', e.g. \"yz\", or \"\" for none)"
    )]
    InvalidGyroAxes {
        /// What is wrong with it.
        reason: Detail,
    },
    /// A layout that cannot support the requested computation.
    #[error("{what} needs rank {expected}, the layout gives rank {rank}: {advice}")]
    RankDeficient {
        /// The computation that was asked for.
        what: &'static str,
        /// Rank found.
        rank: usize,
        /// Rank needed.
        expected: usize,
        /// What to add or change.
        advice: &'static str,
    },
    /// A layout the requested estimator cannot work with, and why.
    #[error("{0}")]
    Unsupported(Detail),
    /// An iterative decomposition that did not converge (only for pathological input).
    #[error("{what} did not converge; the input is numerically degenerate")]
    NoConvergence {
        /// The decomposition.
        what: &'static str,
    },
    /// A long computation stopped because its [`crate::interrupt::KeepGoing`] check said so.
    #[error("interrupted")]
    Interrupted,
}

/// A short, allocation-free detail string for error messages.
///
/// It holds up to 96 bytes of UTF-8 (longer text is cut at a character boundary), so errors
/// can carry specifics such as `"positions[3][1] = NaN"` even without `alloc`.
#[derive(Clone, PartialEq, Eq)]
pub struct Detail {
    buf: [u8; 96],
    len: u8,
}

impl Detail {
    /// An empty detail.
    pub const fn new() -> Self {
        Detail {
            buf: [0; 96],
            len: 0,
        }
    }

    /// The text.
    pub fn as_str(&self) -> &str {
        // Only whole characters are ever copied in, so this cannot fail.
        core::str::from_utf8(&self.buf[..self.len as usize]).unwrap_or("")
    }
}

impl Default for Detail {
    fn default() -> Self {
        Self::new()
    }
}

impl core::fmt::Write for Detail {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for ch in s.chars() {
            let mut tmp = [0u8; 4];
            let bytes = ch.encode_utf8(&mut tmp).as_bytes();
            let at = self.len as usize;
            if at + bytes.len() > self.buf.len() {
                break;
            }
            self.buf[at..at + bytes.len()].copy_from_slice(bytes);
            self.len += bytes.len() as u8;
        }
        Ok(())
    }
}

impl From<&str> for Detail {
    fn from(s: &str) -> Self {
        let mut d = Detail::new();
        let _ = core::fmt::Write::write_str(&mut d, s);
        d
    }
}

impl core::fmt::Display for Detail {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl core::fmt::Debug for Detail {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        core::fmt::Debug::fmt(self.as_str(), f)
    }
}

/// A number as C's `%g` prints it: six significant digits, an exponent outside `[1e-4, 1e6)`
/// (`1e+300`, not a 301-digit integer).
///
/// ```
/// use gfimu_core::error::G;
/// assert_eq!(format!("{}", G(1e300)), "1e+300");
/// assert_eq!(format!("{}", G(18446744073709551616.0)), "1.84467e+19");
/// assert_eq!(format!("{}", G(-0.25)), "-0.25");
/// assert_eq!(format!("{}", G(123456.0)), "123456");
/// assert_eq!(format!("{}", G(2.5e-7)), "2.5e-07");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct G(pub f64);

impl core::fmt::Display for G {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let x = self.0;
        if x == 0.0 || !x.is_finite() {
            return write!(f, "{x}");
        }
        // Round to six significant digits first: the exponent is that of the rounded value.
        let mut sci = Detail::new();
        let _ = core::fmt::Write::write_fmt(&mut sci, format_args!("{x:.5e}"));
        let text = sci.as_str();
        let (mantissa, exp) = text.split_once('e').unwrap_or((text, "0"));
        let exp: i32 = exp.parse().unwrap_or(0);
        let trim = |m: &str| -> (usize, bool) {
            // Length of `m` without trailing zeros (and a trailing dot).
            if !m.contains('.') {
                return (m.len(), false);
            }
            let t = m.trim_end_matches('0');
            let t = t.strip_suffix('.').unwrap_or(t);
            (t.len(), true)
        };
        if (-4..6).contains(&exp) {
            let decimals = (5 - exp).max(0) as usize;
            let mut fixed = Detail::new();
            let _ = core::fmt::Write::write_fmt(&mut fixed, format_args!("{x:.decimals$}"));
            let (len, _) = trim(fixed.as_str());
            f.write_str(&fixed.as_str()[..len])
        } else {
            let (len, _) = trim(mantissa);
            write!(
                f,
                "{}e{}{:02}",
                &mantissa[..len],
                if exp < 0 { '-' } else { '+' },
                exp.abs()
            )
        }
    }
}

/// Format a [`Detail`] like `format!`, without allocating.
#[macro_export]
macro_rules! detail {
    ($($arg:tt)*) => {{
        let mut d = $crate::error::Detail::new();
        let _ = core::fmt::Write::write_fmt(&mut d, core::format_args!($($arg)*));
        d
    }};
}

impl Error {
    /// The error with the detail of a non-finite or invalid input prefixed by where it is in a
    /// batch (`e.at("row", 5)`: "row 5, ..."), as the batch functions report it; other kinds
    /// are returned as they are.
    ///
    /// ```
    /// use gfimu_core::{Error, detail};
    /// let e = Error::NotFinite { argument: "y", detail: detail!("sensor 4: NaN") };
    /// assert_eq!(e.at("row", 7).to_string(), "y is not finite (row 7, sensor 4: NaN)");
    /// ```
    #[must_use]
    pub fn at(self, place: &str, index: usize) -> Error {
        match self {
            Error::NotFinite { argument, detail } => Error::NotFinite {
                argument,
                detail: crate::detail!("{place} {index}, {detail}"),
            },
            Error::InvalidGeometry { argument, reason } => Error::InvalidGeometry {
                argument,
                reason: crate::detail!("{place} {index}, {reason}"),
            },
            other => other,
        }
    }
}

/// Check that buffers hold `n` rows: each `(argument, length, width)` must have
/// `length == n * width`, else [`Error::ShapeMismatch`] names the first that does not.
pub(crate) fn check_rows(n: usize, buffers: &[(&'static str, usize, usize)]) -> Result<()> {
    for &(argument, got, width) in buffers {
        if got != n * width {
            return Err(Error::ShapeMismatch {
                argument,
                expected: n * width,
                got,
            });
        }
    }
    Ok(())
}

/// The core's result type.
pub type Result<T, E = Error> = core::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detail_truncates_at_a_char_boundary() {
        let long: &str = &"é".repeat(100);
        let d = Detail::from(long);
        assert!(d.as_str().len() <= 96);
        assert!(d.as_str().chars().all(|c| c == 'é'));
    }

    #[test]
    fn messages_name_the_argument() {
        let e = Error::NotFinite {
            argument: "positions",
            detail: detail!("row {} = {}", 3, f64::NAN),
        };
        assert_eq!(e.to_string(), "positions is not finite (row 3 = NaN)");
    }
}
