//! Image coverage as inline SVG: the sensor's rectangle with every observed line segment drawn,
//! over a grid whose cells are shaded when a segment crosses them. Calibration is only as good
//! as its coverage: a lens distortion estimated from the centre alone extrapolates badly to the
//! corners, and this plot shows where observations are missing.

use super::markup::escape;

/// Display width of the plot, CSS pixels (the height follows the aspect ratio).
const DISPLAY_WIDTH: f64 = 560.0;
/// Grid columns; rows follow the aspect ratio.
const GRID_COLUMNS: usize = 16;

/// The coverage of an image by line segments.
#[derive(Clone, Debug, PartialEq)]
pub struct Coverage {
    /// Grid columns and rows.
    pub grid: [usize; 2],
    /// Row-major: whether a segment crosses the cell.
    pub touched: Vec<bool>,
    /// Segments drawn (finite end points).
    pub segments: usize,
    /// Segments left out for non-finite end points.
    pub non_finite: usize,
}

impl Coverage {
    /// Fraction of grid cells crossed by at least one segment.
    pub fn fraction(&self) -> f64 {
        let n = self.touched.len().max(1);
        self.touched.iter().filter(|t| **t).count() as f64 / n as f64
    }
}

/// The grid coverage of a `width × height` image by `segments` (pixels, OpenCV convention:
/// the image spans `[-0.5, width - 0.5] × [-0.5, height - 0.5]`).
pub fn coverage(width: u32, height: u32, segments: &[[[f64; 2]; 2]]) -> Coverage {
    let (w, h) = (f64::from(width.max(1)), f64::from(height.max(1)));
    let cols = GRID_COLUMNS;
    let rows = ((cols as f64 * h / w).round() as usize).clamp(1, 4 * GRID_COLUMNS);
    let mut touched = vec![false; cols * rows];
    let mut drawn = 0;
    for [p, q] in segments {
        if ![p[0], p[1], q[0], q[1]].iter().all(|v| v.is_finite()) {
            continue;
        }
        drawn += 1;
        // Sample at a quarter cell, enough to hit every crossed cell.
        let cell = (w / cols as f64).min(h / rows as f64);
        let len = (q[0] - p[0]).hypot(q[1] - p[1]);
        let steps = ((4.0 * len / cell).ceil() as usize).clamp(1, 10_000);
        for k in 0..=steps {
            let f = k as f64 / steps as f64;
            let x = p[0] + f * (q[0] - p[0]) + 0.5;
            let y = p[1] + f * (q[1] - p[1]) + 0.5;
            if x < 0.0 || y < 0.0 || x >= w || y >= h {
                continue;
            }
            let c = ((x / w * cols as f64) as usize).min(cols - 1);
            let r = ((y / h * rows as f64) as usize).min(rows - 1);
            touched[r * cols + c] = true;
        }
    }
    Coverage {
        grid: [cols, rows],
        touched,
        segments: drawn,
        non_finite: segments.len() - drawn,
    }
}

/// The coverage plot of a `width × height` camera; `label` names it for screen readers.
pub fn coverage_svg(width: u32, height: u32, segments: &[[[f64; 2]; 2]], label: &str) -> String {
    let cov = coverage(width, height, segments);
    let (w, h) = (f64::from(width.max(1)), f64::from(height.max(1)));
    let display_h = (DISPLAY_WIDTH * h / w).round();
    let stroke = (w / DISPLAY_WIDTH).max(0.5);
    let mut svg = format!(
        "<svg class=\"image\" width=\"{DISPLAY_WIDTH}\" height=\"{display_h}\" viewBox=\"-0.5 -0.5 {w} {h}\" role=\"img\" aria-label=\"{}\">\n<rect x=\"-0.5\" y=\"-0.5\" width=\"{w}\" height=\"{h}\" class=\"sensor\"/>\n",
        escape(label)
    );
    let [cols, rows] = cov.grid;
    let (cw, ch) = (w / cols as f64, h / rows as f64);
    for r in 0..rows {
        for c in 0..cols {
            if cov.touched[r * cols + c] {
                svg.push_str(&format!(
                    "<rect class=\"cell\" x=\"{:.2}\" y=\"{:.2}\" width=\"{cw:.2}\" height=\"{ch:.2}\"/>\n",
                    c as f64 * cw - 0.5,
                    r as f64 * ch - 0.5
                ));
            }
        }
    }
    svg.push_str(&format!(
        "<g class=\"segments\" stroke-width=\"{stroke:.2}\">\n"
    ));
    for [p, q] in segments {
        if [p[0], p[1], q[0], q[1]].iter().all(|v| v.is_finite()) {
            svg.push_str(&format!(
                "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\"/>\n",
                p[0], p[1], q[0], q[1]
            ));
        }
    }
    svg.push_str("</g>\n</svg>\n");
    svg
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_diagonal_crosses_the_diagonal_cells() {
        // 1600 × 1600: a 16 × 16 grid of 100-px cells.
        let cov = coverage(1600, 1600, &[[[-0.5, -0.5], [1599.4, 1599.4]]]);
        assert_eq!(cov.grid, [16, 16]);
        for i in 0..16 {
            assert!(cov.touched[i * 16 + i], "cell {i}");
        }
        assert!(!cov.touched[15], "top-right corner untouched");
        // Only the diagonal and its immediate neighbours at the cell corners.
        assert!(cov.fraction() < 3.0 * 16.0 / 256.0, "{}", cov.fraction());
        let none = coverage(1280, 720, &[[[f64::NAN, 0.0], [1.0, 1.0]]]);
        assert_eq!(
            (none.segments, none.non_finite, none.fraction()),
            (0, 1, 0.0)
        );
        assert_eq!(none.grid, [16, 9]);
    }

    #[test]
    fn every_finite_segment_is_drawn() {
        let svg = coverage_svg(
            1280,
            720,
            &[
                [[0.0, 0.0], [100.0, 50.0]],
                [[5.0, 5.0], [f64::INFINITY, 1.0]],
            ],
            "cam",
        );
        assert_eq!(svg.matches("<line ").count(), 1);
        assert!(svg.contains("viewBox=\"-0.5 -0.5 1280 720\""));
        assert!(svg.contains("height=\"315\""));
    }
}
