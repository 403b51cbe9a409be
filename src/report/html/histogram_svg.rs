//! A residual histogram as inline SVG: bin counts as bars, the RMS and median marked, the axes
//! labelled with their unit. Used for camera line residuals (px) and lidar residuals (m).

use super::markup::{escape, significant, trimmed};

/// Plot width and height in CSS pixels.
const WIDTH: f64 = 560.0;
const HEIGHT: f64 = 220.0;
/// Margins: left (count labels), right, top, bottom (value labels).
const LEFT: f64 = 48.0;
const RIGHT: f64 = 12.0;
const TOP: f64 = 30.0;
const BOTTOM: f64 = 40.0;

/// Summary numbers of a set of residuals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResidualSummary {
    /// Finite values.
    pub count: usize,
    /// Non-finite values (left out of the plot).
    pub non_finite: usize,
    /// Root mean square.
    pub rms: f64,
    /// Median.
    pub median: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

/// The summary of `values`' finite entries, or `None` when there are none.
pub fn summarize(values: &[f64]) -> Option<ResidualSummary> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    let rms = (v.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
    Some(ResidualSummary {
        count: n,
        non_finite: values.len() - n,
        rms,
        median,
        min: v[0],
        max: v[n - 1],
    })
}

/// The histogram of `values` (non-finite entries left out), `unit` on the value axis; `None`
/// when there is no finite value. Bins: `⌈√n⌉` clamped to 5–40, over `[0, max]` for
/// non-negative data, `[min, max]` otherwise.
pub fn histogram_svg(values: &[f64], unit: &str, label: &str) -> Option<String> {
    let s = summarize(values)?;
    let lo = if s.min >= 0.0 { 0.0 } else { s.min };
    let hi = if s.max > lo { s.max } else { lo + 1.0 };
    let bins = ((s.count as f64).sqrt().ceil() as usize).clamp(5, 40);
    let mut counts = vec![0u64; bins];
    for &x in values.iter().filter(|x| x.is_finite()) {
        let b = (((x - lo) / (hi - lo)) * bins as f64).floor();
        counts[(b.max(0.0) as usize).min(bins - 1)] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1);
    let pw = WIDTH - LEFT - RIGHT;
    let ph = HEIGHT - TOP - BOTTOM;
    let x_of = |v: f64| LEFT + (v - lo) / (hi - lo) * pw;
    let mut svg = format!(
        "<svg class=\"plot\" width=\"{WIDTH}\" height=\"{HEIGHT}\" viewBox=\"0 0 {WIDTH} {HEIGHT}\" role=\"img\" aria-label=\"{}\">\n",
        escape(label)
    );
    svg.push_str(&format!(
        "<rect x=\"{LEFT}\" y=\"{TOP}\" width=\"{pw}\" height=\"{ph}\" class=\"frame\"/>\n"
    ));
    let bw = pw / bins as f64;
    for (i, &c) in counts.iter().enumerate() {
        if c == 0 {
            continue;
        }
        let h = c as f64 / top as f64 * ph;
        svg.push_str(&format!(
            "<rect class=\"bar\" x=\"{:.2}\" y=\"{:.2}\" width=\"{:.2}\" height=\"{:.2}\"><title>{} – {} {}: {c}</title></rect>\n",
            LEFT + i as f64 * bw + 0.5,
            TOP + ph - h,
            (bw - 1.0).max(0.5),
            h,
            significant(lo + i as f64 * (hi - lo) / bins as f64, 3),
            significant(lo + (i + 1) as f64 * (hi - lo) / bins as f64, 3),
            escape(unit),
        ));
    }
    // Labels above the frame, one row each (median, then RMS), left of their line when the
    // text would run past the plot's right edge.
    for (row, (name, v, class)) in [("median", s.median, "median"), ("RMS", s.rms, "rms")]
        .into_iter()
        .enumerate()
    {
        if v >= lo && v <= hi {
            let x = x_of(v);
            let (tx, anchor) = if x > WIDTH - 90.0 {
                (x - 3.0, "end")
            } else {
                (x + 3.0, "start")
            };
            let y = 11.0 + 12.0 * row as f64;
            svg.push_str(&format!(
                "<line class=\"{class}\" x1=\"{x:.2}\" y1=\"{:.2}\" x2=\"{x:.2}\" y2=\"{:.2}\"/>\n<text class=\"{class}\" x=\"{tx:.2}\" y=\"{y:.2}\" text-anchor=\"{anchor}\">{name} {}</text>\n",
                y - 9.0,
                TOP + ph,
                significant(v, 3),
            ));
        }
    }
    let base = TOP + ph;
    for (v, anchor) in [(lo, "start"), (0.5 * (lo + hi), "middle"), (hi, "end")] {
        svg.push_str(&format!(
            "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"{anchor}\">{}</text>\n",
            x_of(v),
            base + 15.0,
            trimmed(v, 3)
        ));
    }
    svg.push_str(&format!(
        "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"middle\">{}</text>\n",
        LEFT + 0.5 * pw,
        HEIGHT - 4.0,
        escape(&format!("{label} ({unit})"))
    ));
    svg.push_str(&format!(
        "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"end\">{top}</text>\n<text x=\"{:.2}\" y=\"{base:.2}\" text-anchor=\"end\">0</text>\n",
        LEFT - 4.0,
        TOP + 9.0,
        LEFT - 4.0,
    ));
    svg.push_str("</svg>\n");
    Some(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summarizes_finite_values_only() {
        let s = summarize(&[3.0, f64::NAN, 4.0, 0.0, f64::INFINITY]).unwrap();
        assert_eq!((s.count, s.non_finite), (3, 2));
        assert_eq!(s.median, 3.0);
        assert!((s.rms - (25.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!((s.min, s.max), (0.0, 4.0));
        assert!(summarize(&[f64::NAN]).is_none());
    }

    #[test]
    fn bars_count_every_value() {
        let values: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
        let svg = histogram_svg(&values, "px", "line RMS").unwrap();
        // 10 bins of 10 values each: every bar's tooltip ends in ": 10".
        assert_eq!(svg.matches("class=\"bar\"").count(), 10);
        assert_eq!(svg.matches(": 10</title>").count(), 10);
        assert!(svg.contains("line RMS (px)"));
        // A constant set still plots (one bar).
        let svg = histogram_svg(&[0.5; 4], "m", "x").unwrap();
        assert_eq!(svg.matches("class=\"bar\"").count(), 1);
    }
}
