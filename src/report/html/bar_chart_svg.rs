//! Uncertainty bars as inline SVG: one horizontal bar per parameter, its length the parameter's
//! 1-σ, all in one unit so the bars compare (intrinsics in px, translations in mm, rotations in
//! degrees).

use super::markup::{escape, significant};

const WIDTH: f64 = 540.0;
const ROW: f64 = 22.0;
const LABEL: f64 = 90.0;
const VALUE: f64 = 90.0;
const TOP: f64 = 22.0;

/// Horizontal bars of `bars` (`(label, σ)`), scaled to the largest, titled `title (unit)`.
/// Non-finite σ are drawn as empty rows marked `n/a`; `None` when `bars` is empty. With unit
/// `unitless` the values are printed bare.
pub fn bar_chart_svg(title: &str, unit: &str, bars: &[(String, f64)]) -> Option<String> {
    if bars.is_empty() {
        return None;
    }
    let largest = bars
        .iter()
        .map(|b| b.1)
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold(0.0, f64::max);
    let height = TOP + ROW * bars.len() as f64 + 6.0;
    let track = WIDTH - LABEL - VALUE;
    let mut svg = format!(
        "<svg class=\"plot\" width=\"{WIDTH}\" height=\"{height}\" viewBox=\"0 0 {WIDTH} {height}\" role=\"img\" aria-label=\"{}\">\n<text x=\"0\" y=\"14\" class=\"title\">{}</text>\n",
        escape(title),
        escape(&format!("{title} ({unit})"))
    );
    for (i, (label, sigma)) in bars.iter().enumerate() {
        let y = TOP + ROW * i as f64;
        svg.push_str(&format!(
            "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"end\">{}</text>\n",
            LABEL - 6.0,
            y + 15.0,
            escape(label)
        ));
        let text = if sigma.is_finite() {
            let len = if largest > 0.0 {
                (sigma.max(0.0) / largest * track).max(0.0)
            } else {
                0.0
            };
            svg.push_str(&format!(
                "<rect class=\"sigma\" x=\"{LABEL}\" y=\"{:.2}\" width=\"{len:.2}\" height=\"{:.2}\"/>\n",
                y + 3.0,
                ROW - 6.0
            ));
            if unit == "unitless" {
                significant(*sigma, 2)
            } else {
                format!("{} {}", significant(*sigma, 2), unit)
            }
        } else {
            "n/a".to_string()
        };
        svg.push_str(&format!(
            "<text x=\"{:.2}\" y=\"{:.2}\">{}</text>\n",
            LABEL + track + 6.0,
            y + 15.0,
            escape(&text)
        ));
    }
    svg.push_str("</svg>\n");
    Some(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bars_are_proportional_to_sigma() {
        let svg = bar_chart_svg(
            "σ of intrinsics",
            "px",
            &[
                ("fx".into(), 0.2),
                ("cx".into(), 0.1),
                ("cy".into(), f64::NAN),
            ],
        )
        .unwrap();
        let track = WIDTH - LABEL - VALUE;
        assert!(svg.contains(&format!("width=\"{track:.2}\"")), "{svg}");
        assert!(
            svg.contains(&format!("width=\"{:.2}\"", track / 2.0)),
            "{svg}"
        );
        assert!(svg.contains(">0.20 px<") && svg.contains(">n/a<"), "{svg}");
        assert!(bar_chart_svg("x", "px", &[]).is_none());
    }
}
