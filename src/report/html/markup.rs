//! Text for the HTML report: escaping, element ids, and numbers printed to the precision their
//! uncertainty warrants (`1650.21 ± 0.21`), deterministically.

use crate::report::number_format::{VALUE_DIGITS, round_significant};

/// `text` with `& < > " '` escaped, safe in element content and quoted attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// An element id from a sensor name: ASCII letters, digits, `-` and `_` kept, anything else `-`.
pub fn slug(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// `x` with `digits` significant digits: positional for `1e-4 ≤ |x| < 1e9`, otherwise in
/// exponent form (`1.2e-7`). Non-finite values print as `NaN`, `inf`, `-inf`; `-0` as `0`.
pub fn significant(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".to_string();
    }
    let digits = digits.max(1);
    let magnitude = x.abs().log10().floor() as i64;
    let s = if (-4..9).contains(&magnitude) {
        let decimals = (digits as i64 - 1 - magnitude).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{:.*e}", digits - 1, x)
    };
    without_negative_zero(s)
}

/// `x` as the calib file holds it: rounded to [`VALUE_DIGITS`] significant digits and printed
/// in the shortest form that reads back the same (`0.5`, `1650.213457`).
pub fn full(x: f64) -> String {
    let r = round_significant(x, VALUE_DIGITS);
    if r == 0.0 || (r.is_finite() && (1e-4..1e9).contains(&r.abs())) {
        format!("{r}")
    } else {
        significant(r, VALUE_DIGITS as usize)
    }
}

/// [`significant`] without trailing zeros after the decimal point (`-90`, `0.3`, `1.5e-7`).
pub fn trimmed(x: f64, digits: usize) -> String {
    let s = significant(x, digits);
    if s.contains('e') || !s.contains('.') {
        return s;
    }
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// `x` with the decimals that show `sigma` to two significant digits; returns the value and
/// σ as text (`("1650.21", "0.21")`). A zero or non-finite σ gives the value in [`full`] and σ
/// as [`significant`] prints it.
pub fn value_and_sigma(x: f64, sigma: f64) -> (String, String) {
    if !(sigma.is_finite() && sigma > 0.0 && x.is_finite()) {
        return (full(x), significant(sigma, 2));
    }
    let magnitude = sigma.log10().floor() as i64;
    if !(-12..9).contains(&magnitude) {
        return (full(x), significant(sigma, 2));
    }
    let decimals = (1 - magnitude).max(0) as usize;
    (
        without_negative_zero(format!("{x:.decimals$}")),
        without_negative_zero(format!("{sigma:.decimals$}")),
    )
}

fn without_negative_zero(s: String) -> String {
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup_and_quotes() {
        assert_eq!(
            escape(r#"<a href="x">&'"#),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
        assert_eq!(slug("evk4 left/0"), "evk4-left-0");
    }

    #[test]
    fn prints_significant_digits_without_negative_zero() {
        assert_eq!(significant(1650.2134567, 6), "1650.21");
        assert_eq!(significant(0.00012345, 3), "0.000123");
        assert_eq!(significant(1.5e-7, 2), "1.5e-7");
        assert_eq!(significant(-0.0, 3), "0");
        assert_eq!(significant(-1e-20, 3), "-1.00e-20");
        assert_eq!(significant(f64::NAN, 3), "NaN");
        assert_eq!(full(1650.2134567891234), "1650.213457");
        assert_eq!(trimmed(-90.0000001, 7), "-90");
        assert_eq!(trimmed(0.30000, 7), "0.3");
        assert_eq!(trimmed(1200.0, 2), "1200");
        assert_eq!(full(-3.3e-7), "-3.300000000e-7");
    }

    #[test]
    fn values_take_the_precision_of_their_sigma() {
        assert_eq!(
            value_and_sigma(1650.2134567, 0.2123),
            ("1650.21".into(), "0.21".into())
        );
        assert_eq!(
            value_and_sigma(-0.1012345, 0.0011),
            ("-0.1012".into(), "0.0011".into())
        );
        assert_eq!(value_and_sigma(0.12, 2.5), ("0.1".into(), "2.5".into()));
        assert_eq!(
            value_and_sigma(-0.00001, 0.01),
            ("0.000".into(), "0.010".into())
        );
        assert_eq!(value_and_sigma(0.5, 0.0), ("0.5".into(), "0".into()));
    }
}
