//! Deterministic, diff-friendly numbers.
//!
//! A calibrated rig file lives in git: re-running on the same data must give the same bytes,
//! and a real change should show as a change of a few digits, not of seventeen. Every number
//! is rounded to a fixed number of significant digits before it is written, then printed with
//! Rust's shortest round-trip representation (which is deterministic for a given `f64`).

/// Significant digits kept for estimates: 1e-10 relative, far below any calibration's σ.
pub const VALUE_DIGITS: i32 = 10;
/// Significant digits kept for uncertainties.
pub const SIGMA_DIGITS: i32 = 4;

/// `x` rounded to `digits` significant decimal digits; `0`, infinities and NaN unchanged.
/// Negative zero becomes zero, so `-0` never appears in a file.
pub fn round_significant(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return if x == 0.0 { 0.0 } else { x };
    }
    let magnitude = x.abs().log10().floor() as i32;
    let shift = digits - 1 - magnitude;
    // Scale by a power of ten that is exact in f64 (|shift| ≤ 22), or fall back to the
    // string round trip, which is correctly rounded.
    let rounded = if (0..=22).contains(&shift) {
        let p = 10f64.powi(shift);
        (x * p).round() / p
    } else if (-22..0).contains(&shift) {
        let p = 10f64.powi(-shift);
        (x / p).round() * p
    } else {
        format!("{:.*e}", (digits - 1).max(0) as usize, x)
            .parse()
            .unwrap_or(x)
    };
    if rounded == 0.0 { 0.0 } else { rounded }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_to_significant_digits_and_prints_short() {
        assert_eq!(round_significant(1650.2134567891234, 10), 1650.213457);
        assert_eq!(
            format!("{}", round_significant(1650.2134567891234, 10)),
            "1650.213457"
        );
        assert_eq!(round_significant(-0.123456789, 4), -0.1235);
        assert_eq!(round_significant(0.000123456, 2), 0.00012);
        assert_eq!(round_significant(123456.0, 2), 120000.0);
        assert_eq!(round_significant(-0.0, 4), 0.0);
        assert!(round_significant(-0.0, 4).is_sign_positive());
        assert_eq!(round_significant(1e-30, 3), 1e-30);
        assert!(round_significant(f64::NAN, 3).is_nan());
    }

    #[test]
    fn rounding_is_idempotent() {
        for &x in &[
            1650.2134567891234,
            -3.3e-7,
            0.5,
            1.0 / 3.0,
            2.0f64.sqrt() * 1e5,
        ] {
            let once = round_significant(x, VALUE_DIGITS);
            assert_eq!(round_significant(once, VALUE_DIGITS), once, "{x}");
        }
    }
}
